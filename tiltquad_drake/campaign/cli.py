"""``scripts/campaign.py``: run a campaign file, then write its table and report.

Exit code 0 when the campaign ran (failed runs are results, not errors), 2 with one line on
stderr for a bad campaign file or flag, 130 when interrupted (finished runs are kept: run the
same command again to resume).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from tiltquad_drake.core.cli import REPO, OneLineParser
from tiltquad_drake.core.errors import ConfigError

PROG = "campaign.py"


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG, description="Run a robustness campaign (diagrams/campaign_*.yaml)."
    )
    p.add_argument("campaign", help="campaign YAML")
    p.add_argument("--out", type=Path, help="output folder (default out/campaigns/<campaign>)")
    p.add_argument("--workers", type=_count, help="local worker processes (default: all cores; "
                   "0 = no Dask, in this process)")  # fmt: skip
    p.add_argument("--scheduler", help="address of an existing Dask scheduler (tcp://HOST:PORT)")
    p.add_argument("--limit", type=_count, help="run only the first N runs of the campaign")
    p.add_argument("--duration", type=_seconds, help="simulated seconds per run (overrides)")
    p.add_argument("--retry-failed", action="store_true", help="run stored failures again")
    p.add_argument("--keep-logs", action="store_true", help="store each run's log.npz too")
    p.add_argument("--report-only", action="store_true", help="no runs: table and report only")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``scripts/campaign.py``."""
    args = parser().parse_args(argv)
    from tiltquad_drake.campaign import load_campaign, run_campaign, write_outputs

    try:
        if args.limit == 0:
            raise ConfigError("--limit must be >= 1")
        if args.scheduler is not None and args.workers is not None:
            raise ConfigError("--workers applies to the local cluster; not with --scheduler")
        campaign = load_campaign(args.campaign, duration_s=args.duration, limit=args.limit)
        out = args.out or REPO / "out" / "campaigns" / campaign.name
        if out.exists() and not out.is_dir():
            raise ConfigError(f"--out {str(out)!r} exists and is not a folder")
    except ConfigError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 2
    if not args.report_only:
        bar = _ProgressBar(campaign.name, disabled=args.quiet)
        try:
            run_campaign(
                campaign,
                out,
                workers=args.workers,
                scheduler=args.scheduler,
                progress=bar,
                retry_failed=args.retry_failed,
                keep_logs=args.keep_logs,
            )
        except KeyboardInterrupt:
            bar.close()
            sys.stderr.write(f"{PROG}: interrupted; finished runs are stored in {out}, "
                             "run the same command again to resume\n")  # fmt: skip
            return 130
        except OSError as exc:  # e.g. the scheduler cannot be reached
            bar.close()
            sys.stderr.write(f"{PROG}: error: {exc}\n")
            return 2
        bar.close()
    else:
        from tiltquad_drake.campaign.store import RunStore

        RunStore(out).write_manifest(campaign)
    summary, files = write_outputs(campaign, out)
    if not args.quiet:
        keys = ("runs", "runs_stored", "successes", "success_rate", "failures_by_cause")
        print(json.dumps({k: summary[k] for k in keys}, indent=2))
        print(f"table {files[0]}, report {files[-1]}")
    return 0


class _ProgressBar:
    """tqdm over the campaign's unique runs, with ok/failed counts."""

    def __init__(self, name: str, disabled: bool) -> None:
        self._name, self._disabled = name, disabled
        self._bar: Any = None
        self._failed = 0

    def __call__(self, done: int, total: int, record: dict[str, Any] | None) -> None:
        if self._disabled:
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=done, unit="run", desc=self._name)
            return
        self._failed += record is not None and record["status"] != "ok"
        self._bar.set_postfix(failed=self._failed, refresh=False)
        self._bar.update(done - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
