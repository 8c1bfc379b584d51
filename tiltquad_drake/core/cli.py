"""Command-line front ends (argparse); the scripts in ``scripts/`` are thin wrappers.

Every bad flag value or scenario gives one error line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from tiltquad_drake.core.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]
DEFAULT_SCENARIO = REPO / "diagrams" / "tilt_nominal.yaml"


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a bad flag in one line and exits with code 2."""

    def error(self, message: str) -> None:  # one line, exit 2
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _nonnegative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def positive_float(text: str) -> float:
    value = float(text)
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def simulate_parser() -> argparse.ArgumentParser:
    from tiltquad_drake.tilt.control.config import SOLVERS

    p = OneLineParser(prog="simulate.py", description="Simulate a scenario file from diagrams/.")
    p.add_argument("scenario", nargs="?", default=str(DEFAULT_SCENARIO), help="scenario YAML")
    p.add_argument("--out", type=Path, help="output folder (default out/<scenario name>/)")
    p.add_argument("--solver", choices=SOLVERS, help="override the NMPC back end")
    p.add_argument(
        "--input-target",
        choices=("zero", "hover"),
        help="override the NMPC's input-cost target (zero: the reference code's)",
    )
    p.add_argument("--seed", type=_nonnegative_int, help="override the scenario's random_seed")
    p.add_argument("--duration", type=positive_float, help="simulate only this long (s)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    p.add_argument("--meshcat", action="store_true", help="show the run live in Meshcat")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--no-replay",
        action="store_true",
        help="skip replay.html (recording it needs a short-lived Meshcat server on localhost)",
    )
    return p


def _silence() -> None:
    """--quiet: no Python warnings (the path's clearance note) and no Drake INFO lines."""
    import logging
    import warnings

    warnings.simplefilter("ignore")
    logging.getLogger("drake").setLevel(logging.WARNING)


def _fail(prog: str, message: str) -> int:
    sys.stderr.write(f"{prog}: error: {message}\n")
    return 2


def simulate_main(argv: list[str] | None = None) -> int:
    """Entry point of ``scripts/simulate.py``."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # tiny matrices: threads only add jitter
    args = simulate_parser().parse_args(argv)
    if args.quiet:
        _silence()
    from tiltquad_drake.core.scenario import load_scenario

    try:
        scenario = load_scenario(args.scenario)
        if args.seed is not None:
            scenario.random_seed = args.seed
            scenario.validate()
        for flag, field in (("solver", "solver"), ("input_target", "input_target")):
            value = getattr(args, flag)
            if value is None:
                continue
            if scenario.tilt is None:
                raise ConfigError(f"--{flag.replace('_', '-')} applies to tilt scenarios only")
            setattr(scenario.tilt.nmpc, field, value)
            scenario.tilt.nmpc.validate()
        out = args.out or REPO / "out" / scenario.name
        result = run_scenario(scenario, out, args)
    except ConfigError as exc:
        return _fail("simulate.py", str(exc))
    if not args.quiet:
        print(json.dumps(result, indent=2))
        print(f"outputs in {out}")
    return 0


def run_scenario(scenario: Any, out: Path, args: argparse.Namespace) -> dict[str, Any]:
    """Run either scenario kind with the command-line options; return its metrics."""
    meshcat = None
    if args.meshcat:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    duration = args.duration or scenario.simulation_duration
    if scenario.kind == "illumination":
        from tiltquad_drake.illumination.run import run_illumination

        return run_illumination(
            scenario.illumination,
            name=scenario.name,
            seed=scenario.random_seed,
            duration_s=duration,
            out_dir=Path(out),
            quiet=args.quiet,
            meshcat=meshcat,
            figures=not args.no_figures,
            replay=not args.no_replay,
        )
    from tiltquad_drake.tilt.run import run_tilt

    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=round(duration, 3), unit="sim s", desc=scenario.name, leave=False)

    def progress(t: float) -> None:
        if bar is not None:
            bar.n = round(min(t, duration), 3)
            bar.refresh()

    try:
        result = run_tilt(
            scenario,
            Path(out),
            duration_s=duration,
            progress=progress,
            figures=not args.no_figures,
            replay=not args.no_replay,
            meshcat=meshcat,
        )
    finally:
        if bar is not None:
            bar.close()
    return result.metrics
