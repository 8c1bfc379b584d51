#!/usr/bin/env python3
"""Run the three illumination scenarios (constrained, paper bounds, unconstrained) and write a
side-by-side table (comparison.md) and paper-like figures into --out DIR.

    python scripts/compare_illumination.py                 # 15 s each, out/illumination_compare
    python scripts/compare_illumination.py --duration 5 --out /tmp/cmp
"""

import pathlib
import sys
import warnings

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent))

from tiltquad_drake.core.cli import REPO, OneLineParser, positive_float  # noqa: E402
from tiltquad_drake.core.errors import ConfigError  # noqa: E402
from tiltquad_drake.illumination.compare import compare_illumination  # noqa: E402

DEFAULT_FILES = [
    REPO / "diagrams" / f"illumination_{stem}.yaml"
    for stem in ("constrained", "paper_bounds", "unconstrained")
]


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="compare_illumination.py", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, default=REPO / "out" / "illumination_compare")
    parser.add_argument("--duration", type=positive_float, help="override each run's length (s)")
    parser.add_argument("--scenarios", type=pathlib.Path, nargs="+", default=DEFAULT_FILES)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            if args.quiet:
                warnings.simplefilter("ignore")
            results = compare_illumination(
                args.scenarios, args.out, duration_s=args.duration, quiet=args.quiet
            )
    except ConfigError as err:
        print(f"compare_illumination.py: error: {err}", file=sys.stderr)
        return 2
    print((args.out / "comparison.md").read_text())
    failed = [name for name, m in results.items() if not m["completed"]]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
