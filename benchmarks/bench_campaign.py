"""Campaign throughput with 1 and 2 local Dask workers (and serial in-process), as JSON.

The first ``--runs`` runs of a campaign file (default: the tilt robustness campaign, whose first
50 runs are the 25 s Gaussian-wind seeds with the RTI NMPC) are executed into a fresh folder
per configuration, so nothing is skipped. Per configuration:

- ``runs_per_minute``: executed runs / time from the first submission to the last result
  (starting the cluster and importing the simulation modules in each worker are excluded:
  paid once per worker, they vanish in a campaign of hundreds of runs);
- ``concurrency``: Σ per-run wall time / that time (≈ runs in progress on average);
- ``worker_cpu_utilisation``: each worker process's CPU seconds / that time (1.0 = one core
  fully busy), from ``psutil`` inside the workers: the evidence that both cores work;
- ``machine_cpu_percent``: mean busy % per core over the run (includes anything else running);
  ``other_load_cores``: that minus this benchmark's processes, i.e. cores taken by others;
- ``distinct_workers``: how many worker processes executed runs.

``load_average_before`` says how busy the machine was before each configuration. The figures
go to ``benchmarks/records/campaign_throughput.json`` (``campaign_long.json`` with ``--long``;
``record.py`` adds the command, machine, load and code).

``--long N`` instead runs one long campaign of N short runs (default 1000 runs of
``--long-duration`` 2 s: the default campaign's base scenario, RTI, Gaussian wind, one seed per
run) on 2 local workers, and reports runs per minute, each worker process's resident memory
(RSS) after warm-up and at the end (and its peak among samples every 5 s), crashes (runs that
failed, worker processes replaced other than by recycling) and the load average before and
after. The workers are recycled every ``--recycle-runs`` runs each (default
:data:`~tiltquad_drake.campaign.execute.RECYCLE_RUNS`; 0: never), as a campaign's own
LocalCluster is; ``workers_recycled`` counts those restarts.

    python benchmarks/bench_campaign.py [--runs 20] [--workers 1,2] [--serial] [--campaign F]
    python benchmarks/bench_campaign.py --long 1000 [--long-duration 2.0] [--recycle-runs 100]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import threading
from pathlib import Path
from typing import Any

import psutil
from record import begin, finish

from tiltquad_drake.campaign import load_campaign, run_campaign
from tiltquad_drake.campaign.execute import RECYCLE_RUNS, local_cluster

REPO = Path(__file__).resolve().parent.parent
DEFAULT = REPO / "diagrams" / "campaign_tilt_robustness.yaml"


def _process_cpu_s() -> float:
    times = psutil.Process().cpu_times()
    return times.user + times.system


class _CpuSampler(threading.Thread):
    """Mean per-core busy % while running."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self._stop_event = threading.Event()
        self.samples: list[list[float]] = []

    def run(self) -> None:
        psutil.cpu_percent(percpu=True)
        while not self._stop_event.wait(0.5):
            self.samples.append(psutil.cpu_percent(percpu=True))

    def stop(self) -> list[float]:
        self._stop_event.set()
        self.join()
        n = max(len(self.samples), 1)
        return [round(sum(s[i] for s in self.samples) / n, 1) for i in range(psutil.cpu_count())]


def _warm_up() -> None:
    """Import the simulation modules (pydrake, numba caches): paid once per worker."""
    import tiltquad_drake.illumination.run  # noqa: F401
    import tiltquad_drake.tilt.control.nmpc  # noqa: F401
    import tiltquad_drake.tilt.run  # noqa: F401


def measure(campaign: Any, workers: int) -> dict[str, Any]:
    """Run ``campaign`` with ``workers`` local workers (0 = serial, in this process)."""
    load = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as out:
        sampler = _CpuSampler()
        client_cpu0 = _process_cpu_s()
        if workers == 0:
            _warm_up()
            cpu0 = {"in-process": _process_cpu_s()}
            sampler.start()
            ex = run_campaign(campaign, out, workers=0)
            cpu1 = {"in-process": _process_cpu_s()}
        else:
            with local_cluster(workers) as client:
                client.run(_warm_up)
                cpu0 = client.run(_process_cpu_s)
                sampler.start()
                ex = run_campaign(campaign, out, client=client)
                cpu1 = client.run(_process_cpu_s)
        machine = sampler.stop()
        client_cpu = (_process_cpu_s() - client_cpu0) / ex.wall_time_s
    utilisation = {w: round((cpu1[w] - cpu0[w]) / ex.wall_time_s, 3) for w in cpu0}
    ours = sum(utilisation.values()) + (client_cpu if workers else 0.0)
    return {
        "workers": workers,
        "runs": ex.executed,
        "failed": ex.failed,
        "wall_time_s": round(ex.wall_time_s, 2),
        "runs_per_minute": round(ex.runs_per_minute, 2),
        "mean_run_time_s": round(ex.run_time_sum_s / ex.executed, 3),
        "concurrency": round(ex.concurrency, 3),
        "worker_cpu_utilisation": sorted(utilisation.values()),
        "machine_cpu_percent": machine,
        "other_load_cores": round(max(sum(machine) / 100.0 - ours, 0.0), 2),
        "distinct_workers": len(ex.worker_ids),
        "load_average_before": [round(x, 2) for x in load],
    }


def _rss_mb() -> float:
    return psutil.Process().memory_info().rss / 2**20


def _pid() -> int:
    return os.getpid()


def _warm_run(scenario: Any) -> None:
    """One short run in the worker: its first run builds caches that stay (not a leak)."""
    from tiltquad_drake.campaign.record import run_spec

    _warm_up()
    run_spec(scenario)


def long_campaign(
    runs: int, duration_s: float, workers: int = 2, recycle_runs: int = RECYCLE_RUNS
) -> dict[str, Any]:
    """One campaign of ``runs`` short runs: throughput, worker memory, crashes."""
    from tiltquad_drake.campaign import parse_campaign

    spec = (REPO / "diagrams" / "campaign_tilt_robustness.yaml").read_text()
    scenario = next(line.split(":", 1)[1].strip() for line in spec.splitlines()
                    if line.startswith("scenario:"))  # fmt: skip
    text = (
        f"campaign: long_{runs}\nscenario: {REPO / 'diagrams' / scenario}\n"
        f"duration_s: {duration_s}\nset: {{tilt.nmpc.solver: rti, tilt.wind.mode: gaussian, "
        f"tilt.wind.sigma_n: 0.2}}\ngroups:\n  - name: seeds\n    seeds: {{first: 0, count: "
        f"{runs}}}\n"
    )
    campaign = parse_campaign(text, source="<long campaign>")
    load_before = os.getloadavg()
    samples: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory(prefix="bench-campaign-long-") as out:
        with local_cluster(workers) as client:
            warm = campaign.runs[0]
            client.run(_warm_run, warm)
            client.run(_warm_run, warm)  # twice: the second run's caches settle too
            pids_start = client.run(_pid)
            rss_start = client.run(_rss_mb)
            stop = threading.Event()

            def sample() -> None:
                while not stop.wait(5.0):
                    try:
                        for w, mb in client.run(_rss_mb).items():
                            samples.setdefault(w, []).append(mb)
                    except Exception:  # noqa: BLE001 - a sample lost to a restarting worker
                        continue

            sampler = threading.Thread(target=sample, daemon=True)
            sampler.start()
            ex = run_campaign(campaign, out, client=client, recycle_runs=recycle_runs)
            stop.set()
            sampler.join()
            rss_end = client.run(_rss_mb)
    # Processes that ran runs beyond the first ones and their planned replacements: crashes.
    replaced = max(len(ex.worker_ids) - len(pids_start) - ex.workers_recycled, 0)
    return {
        "benchmark": "campaign_long",
        "runs": ex.executed,
        "run_duration_s": duration_s,
        "workers": ex.workers,
        "wall_time_s": round(ex.wall_time_s, 1),
        "runs_per_minute": round(ex.runs_per_minute, 1),
        "mean_run_time_s": round(ex.run_time_sum_s / ex.executed, 3),
        "failed_runs": ex.failed,
        "recycle_runs": ex.recycle_runs,
        "workers_recycled": ex.workers_recycled,
        "worker_processes_replaced": replaced,
        "crashes": ex.failed + replaced,
        "worker_rss_mb_start": sorted(round(v, 1) for v in rss_start.values()),
        "worker_rss_mb_end": sorted(round(v, 1) for v in rss_end.values()),
        # Recycled workers have new addresses: the highest sample of any worker process.
        "worker_rss_mb_peak": round(max((max(v) for v in samples.values()), default=0.0), 1),
        # The i-th largest at the end less the i-th largest at the start.
        "worker_rss_growth_mb": [
            round(b - a, 1)
            for a, b in zip(sorted(rss_start.values()), sorted(rss_end.values()), strict=False)
        ],
        "load_average_before": [round(x, 2) for x in load_before],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--campaign", type=Path, default=DEFAULT)
    p.add_argument("--runs", type=int, default=20, help="first N runs of the campaign")
    p.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    p.add_argument("--serial", action="store_true", help="also run in-process (no Dask)")
    p.add_argument("--duration", type=float, default=None, help="override the run duration (s)")
    p.add_argument("--long", type=int, default=None, metavar="N",
                   help="one long campaign of N short runs (e.g. 1000) on 2 workers")  # fmt: skip
    p.add_argument("--long-duration", type=float, default=2.0, help="seconds per long-run run")
    p.add_argument("--recycle-runs", type=int, default=RECYCLE_RUNS,
                   help="long campaign: runs per worker between restarts (0: never)")  # fmt: skip
    p.add_argument(
        "--record",
        default=None,
        help="record name or path (campaign_throughput, or campaign_long with --long)",
    )
    p.add_argument("--no-record", action="store_true", help="print only")  # fmt: skip
    args = p.parse_args()
    started = begin()
    if args.long is not None:
        args.record = args.record or "campaign_long"
        report = long_campaign(args.long, args.long_duration, recycle_runs=args.recycle_runs)
        finish(args, report, started)
        return
    args.record = args.record or "campaign_throughput"
    campaign = load_campaign(args.campaign, limit=args.runs, duration_s=args.duration)
    counts = ([0] if args.serial else []) + [int(w) for w in args.workers.split(",")]
    results = [measure(campaign, n) for n in counts]
    by_workers = {r["workers"]: r["runs_per_minute"] for r in results}
    report = {
        "benchmark": "campaign_throughput",
        "campaign": campaign.name,
        "runs_per_configuration": len(campaign.unique_keys()),
        "run_duration_s": campaign.runs[0].duration_s,
        "results": results,
    }
    if 1 in by_workers and 2 in by_workers:
        report["speedup_2_vs_1"] = round(by_workers[2] / by_workers[1], 3)
    finish(args, report, started)


if __name__ == "__main__":
    main()
