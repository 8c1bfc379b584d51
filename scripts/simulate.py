"""Simulate a scenario: `tiltquad simulate` (flags: `python scripts/simulate.py --help`).

python scripts/simulate.py                          # the nominal tilting-quadrotor run
python scripts/simulate.py diagrams/tilt_wind.yaml --solver rti --out out/wind
"""

from tiltquad_drake.core.cli import run_command

if __name__ == "__main__":  # not when Dask's spawned workers re-import this file
    raise SystemExit(run_command("simulate", prog="simulate.py"))
