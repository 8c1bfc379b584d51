#!/usr/bin/env python3
"""Run the three illumination scenarios (constrained, paper bounds, unconstrained) and write a
side-by-side table (comparison.md) and paper-like figures into --out DIR.

    python scripts/compare_illumination.py                 # 15 s each, out/illumination_compare
    python scripts/compare_illumination.py --duration 5 --out /tmp/cmp
"""

import argparse
import pathlib
import sys
import warnings

from tiltquad_drake.errors import ConfigError
from tiltquad_drake.illumination.compare import compare_illumination

ROOT = pathlib.Path(__file__).resolve().parents[1]
DEFAULT_FILES = [
    ROOT / "diagrams" / f"illumination_{stem}.yaml"
    for stem in ("constrained", "paper_bounds", "unconstrained")
]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=pathlib.Path, default=pathlib.Path("out/illumination_compare")
    )
    parser.add_argument("--duration", type=float, default=None, help="override each run's s")
    parser.add_argument("--scenarios", type=pathlib.Path, nargs="+", default=DEFAULT_FILES)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    if args.duration is not None and not args.duration > 0:
        parser.exit(2, f"error: --duration must be > 0, got {args.duration}\n")
    try:
        with warnings.catch_warnings():
            if args.quiet:
                warnings.simplefilter("ignore")
            results = compare_illumination(
                args.scenarios, args.out, duration_s=args.duration, quiet=args.quiet
            )
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print((args.out / "comparison.md").read_text())
    failed = [name for name, m in results.items() if not m["completed"]]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
