"""List the shipped scenarios and campaigns: `tiltquad scenarios`, one line each.

python scripts/scenarios.py
"""

from tiltquad_drake.core.cli import run_command

if __name__ == "__main__":  # not when Dask's spawned workers re-import this file
    raise SystemExit(run_command("scenarios", prog="scenarios.py"))
