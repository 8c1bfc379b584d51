"""Constrained, paper-bounds and unconstrained illumination runs side by side:
`tiltquad compare-illumination`.

    python scripts/compare_illumination.py                 # 15 s each, out/illumination_compare
    python scripts/compare_illumination.py --duration 5 --out /tmp/cmp
"""

from tiltquad_drake.core.cli import run_command

if __name__ == "__main__":  # not when Dask's spawned workers re-import this file
    raise SystemExit(run_command("compare-illumination", prog="compare_illumination.py"))
