"""The report's nominal, constant-wind and Gaussian-wind runs side by side: `tiltquad compare`.

python scripts/compare.py [--solver rti] [--out out/compare] [--duration S]
"""

from tiltquad_drake.core.cli import run_command

if __name__ == "__main__":  # not when Dask's spawned workers re-import this file
    raise SystemExit(run_command("compare", prog="compare.py"))
