"""``scripts/campaign.py``: run a campaign file, then write its table and report.

Exit code 0 when the campaign ran (failed runs are results, not errors), 2 with one line on
stderr for a bad campaign file or flag, a scheduler that does not answer, or an ``--out`` that is
not new, empty or this campaign's own folder, or that another command is writing (nothing
written), 1 with one line when the scheduler went away mid-campaign, 130 / 143 when stopped by
Ctrl-C / SIGTERM (in every case the finished runs are kept: run the same command again to
resume).
``--workers`` above this machine's cores is capped to them, with a note.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from pathlib import Path
from typing import Any

from tiltquad_drake.core.cli import (
    OUT_ROOT,
    OneLineParser,
    fail,
    interrupted,
    nonnegative_int,
    positive_float,
)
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
    from tiltquad_drake.core.interrupts import guarded

    # Before or after the runs (during them: see _run_and_report).
    return guarded(
        prog, lambda: _main(args, prog), "finished runs are stored; run the same command to resume"
    )


def workers_for_machine(workers: int | None, prog: str, quiet: bool) -> int | None:
    """``--workers``, capped to this machine's cores (more only share them), with a note."""
    cores = os.cpu_count() or 1
    if workers is not None and workers > cores:
        if not quiet:
            sys.stderr.write(f"{prog}: note: --workers {workers} is more than this machine's "
                             f"{cores} cores; using {cores}\n")  # fmt: skip
        return cores
    return workers


def _main(args: argparse.Namespace, prog: str) -> int:
    from tiltquad_drake.campaign import load_campaign
    from tiltquad_drake.campaign.execute import SchedulerUnavailableError, probe_scheduler
    from tiltquad_drake.campaign.store import campaign_layout
    from tiltquad_drake.core.output import check_output_dir, claim_folder

    folder = contextlib.ExitStack()
    try:
        if args.limit == 0:
            raise ConfigError("--limit must be >= 1")
        if args.scheduler is not None and args.workers is not None:
            raise ConfigError("--workers applies to the local cluster; not with --scheduler")
        if args.scheduler is not None and not args.report_only:
            try:  # before loading anything: a closed or malformed address fails at once
                probe_scheduler(args.scheduler)
            except SchedulerUnavailableError as exc:
                raise ConfigError(str(exc)) from None
        if args.out is not None:
            check_output_dir(args.out)
        campaign = load_campaign(args.campaign, duration_s=args.duration, limit=args.limit)
        out = args.out or OUT_ROOT / "campaigns" / campaign.name
        check_output_dir(out)
        # Held over the runs and the report: a second command into it is refused meanwhile.
        folder.enter_context(claim_folder(out, campaign_layout(campaign)))
    except ConfigError as exc:
        return fail(prog, str(exc))
    with folder:
        return _run_and_report(args, prog, campaign, out)


def _run_and_report(args: argparse.Namespace, prog: str, campaign: Any, out: Path) -> int:
    from tiltquad_drake.campaign import run_campaign, write_outputs
    from tiltquad_drake.campaign.execute import (
        SchedulerLostError,
        SchedulerUnavailableError,
        WorkersLostError,
    )

    workers = workers_for_machine(args.workers, prog, args.quiet)
    if not args.report_only and workers != 0:
        # One line for every cluster fault (below), never distributed's own tracebacks.
        with contextlib.suppress(ImportError):
            from tiltquad_drake.campaign.execute import silence_distributed_logs

            silence_distributed_logs()
    if not args.report_only:
        bar = RunCountBar(campaign.name, enabled=not args.quiet)
        try:
            run_campaign(
                campaign,
                out,
                workers=workers,
                scheduler=args.scheduler,
                progress=bar,
                retry_failed=args.retry_failed,
                keep_logs=args.keep_logs,
            )
        except KeyboardInterrupt as exc:
            bar.close()
            return interrupted(
                prog, exc, f"finished runs are stored in {out}; run the same command to resume"
            )
        except SchedulerUnavailableError as exc:  # nothing was written
            bar.close()
            return fail(prog, str(exc))
        except (SchedulerLostError, WorkersLostError) as exc:  # the stored runs are kept
            bar.close()
            sys.stderr.write(f"{prog}: error: {exc}\n")
            return 1
        except OSError as exc:
            bar.close()
            return fail(prog, str(exc))
        bar.close()
    else:
        from tiltquad_drake.campaign.store import RunStore

        RunStore(out).write_manifest(campaign)
    try:
        summary, files = write_outputs(campaign, out)
    except OSError as exc:  # a full disk: the stored runs stay, the table and report can wait
        sys.stderr.write(
            f"{prog}: error: could not write the table and report into {out}: "
            f"{exc.strerror or exc}; the stored runs are kept: run the same command with "
            "--report-only to write them\n"
        )
        return 1
    if not args.quiet:
        keys = ("runs", "runs_stored", "successes", "success_rate", "failures_by_cause")
        print(json.dumps({k: summary[k] for k in keys}, indent=2))
        print(f"table {files[0]}, report {files[-1]}")
    return 0
