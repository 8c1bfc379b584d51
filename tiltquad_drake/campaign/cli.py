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

from tiltquad_drake.core.cli import OUT_ROOT, OneLineParser, fail, nonnegative_int, positive_float
from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.progress import RunCountBar


def parser(prog: str = "tiltquad campaign") -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=prog, description="Run a robustness campaign (diagrams/campaign_*.yaml)."
    )
    p.add_argument("campaign", help="campaign YAML")
    p.add_argument("--out", type=Path, help="output folder (default out/campaigns/<campaign>)")
    p.add_argument("--workers", type=nonnegative_int,
                   help="local worker processes (default: all cores; 0: no Dask)")  # fmt: skip
    p.add_argument("--scheduler", help="address of an existing Dask scheduler (tcp://HOST:PORT)")
    p.add_argument("--limit", type=nonnegative_int, help="run only the first N runs")
    p.add_argument("--duration", type=positive_float, help="simulated seconds per run (overrides)")
    p.add_argument("--retry-failed", action="store_true", help="run stored failures again")
    p.add_argument("--keep-logs", action="store_true", help="store each run's log.npz too")
    p.add_argument("--report-only", action="store_true", help="no runs: table and report only")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    return p


def main(argv: list[str] | None = None, prog: str = "tiltquad campaign") -> int:
    """``tiltquad campaign``: run a campaign file, then write its table and report."""
    args = parser(prog).parse_args(argv)
    from tiltquad_drake.campaign import load_campaign, run_campaign, write_outputs

    try:
        if args.limit == 0:
            raise ConfigError("--limit must be >= 1")
        if args.scheduler is not None and args.workers is not None:
            raise ConfigError("--workers applies to the local cluster; not with --scheduler")
        campaign = load_campaign(args.campaign, duration_s=args.duration, limit=args.limit)
        out = args.out or OUT_ROOT / "campaigns" / campaign.name
        if out.exists() and not out.is_dir():
            raise ConfigError(f"--out {str(out)!r} exists and is not a folder")
    except ConfigError as exc:
        return fail(prog, str(exc))
    if not args.report_only:
        bar = RunCountBar(campaign.name, enabled=not args.quiet)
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
            sys.stderr.write(f"{prog}: interrupted; finished runs are stored in {out}, "
                             "run the same command again to resume\n")  # fmt: skip
            return 130
        except OSError as exc:  # e.g. the scheduler cannot be reached
            bar.close()
            return fail(prog, str(exc))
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
