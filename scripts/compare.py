#!/usr/bin/env python3
"""Run the nominal, constant-wind and Gaussian-wind scenarios and compare them.

    python scripts/compare.py [--solver rti] [--out out/compare] [--duration S]

Writes out/compare/compare.md (metrics table), position_errors.png, and each run's outputs.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tiltquad_drake.core.cli import REPO, OneLineParser, positive_float  # noqa: E402
from tiltquad_drake.tilt.compare import compare_tilt  # noqa: E402
from tiltquad_drake.tilt.control.config import SOLVERS  # noqa: E402


def main() -> int:
    parser: argparse.ArgumentParser = OneLineParser(prog="compare.py", description=__doc__)
    parser.add_argument("--solver", choices=SOLVERS, help="override every scenario's solver")
    parser.add_argument("--out", type=Path, default=REPO / "out" / "compare")
    parser.add_argument("--duration", type=positive_float, help="shorten every run (s)")
    args = parser.parse_args()
    compare_tilt(args.out, solver=args.solver, duration_s=args.duration)
    print((args.out / "compare.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
