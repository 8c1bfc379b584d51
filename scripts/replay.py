"""Replay a saved log.npz in Meshcat, or export its replay.html: `tiltquad replay`.

python scripts/replay.py out/tilt_nominal/log.npz              # live, real speed (URL printed)
python scripts/replay.py out/tilt_nominal/log.npz --speed 4    # four times faster
python scripts/replay.py out/tilt_nominal/log.npz --html out/tilt_nominal/replay.html
"""

from tiltquad_drake.core.cli import run_command

if __name__ == "__main__":  # not when Dask's spawned workers re-import this file
    raise SystemExit(run_command("replay", prog="replay.py"))
