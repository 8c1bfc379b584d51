"""Class 5: campaigns on a real Dask cluster, with its faults.

A real ``dask scheduler`` and two ``dask worker`` processes, started as subprocesses on the
loopback interface (127.0.0.1 only, :mod:`tests.campaign.dask_cluster`); the campaign runs
through the command line with ``--scheduler tcp://127.0.0.1:PORT``. Faults: a worker killed with
SIGKILL mid-run, the scheduler killed mid-campaign (then a resume against a new one), a closed,
malformed or silent scheduler address, Ctrl-C. Every wait is bounded; the campaigns are a few
short RTI runs.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from tests.campaign.dask_cluster import HOST, Cluster, free_port, kill  # noqa: E402
from tests.helpers.commands import console_script  # noqa: E402
from tests.helpers.values import differences  # noqa: E402
from tiltquad_drake.campaign import load_campaign, run_campaign  # noqa: E402
from tiltquad_drake.campaign.execute import CONNECT_TIMEOUT_S, local_cluster  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
DIAGRAMS = REPO / "diagrams"
TILTQUAD = console_script("tiltquad")
#: metrics.json keys that are wall-clock figures (they differ between two runs of one scenario).
WALL_CLOCK = ("solve_time_ms", "controller_step_ms", "wall_time_s", "real_time_factor")


def campaign_file(tmp_path: Path, runs: int, duration_s: float) -> Path:
    """``runs`` Gaussian-wind seeds of the nominal flight with the RTI NMPC."""
    path = tmp_path / f"campaign_{runs}x{duration_s:g}.yaml"
    path.write_text(
        f"campaign: dask_faults\nscenario: {DIAGRAMS / 'tilt_nominal.yaml'}\n"
        f"duration_s: {duration_s}\nset: {{tilt.nmpc.solver: rti, tilt.wind.mode: gaussian, "
        f"tilt.wind.sigma_n: 0.2}}\ngroups:\n  - name: seeds\n    seeds: {{first: 0, count: "
        f"{runs}}}\n"
    )
    return path


def campaign_cli(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run(
        [TILTQUAD, "campaign", *args, "--quiet"], capture_output=True, text=True,
        timeout=timeout, cwd=REPO,
    )  # fmt: skip


def stored(out: Path) -> dict[str, dict]:
    """key -> summary.json of every stored run."""
    return {p.parent.name: json.loads(p.read_text()) for p in out.glob("runs/*/summary.json")}


def physics(out: Path, key: str) -> dict:
    """What must not depend on where a run ran: status, log summary, metrics (no wall clock)."""
    summary = json.loads((out / "runs" / key / "summary.json").read_text())
    metrics = json.loads((out / "runs" / key / "metrics.json").read_text())
    return {
        "status": summary["status"],
        "log_summary": {k: v for k, v in summary["log_summary"].items() if k not in WALL_CLOCK},
        "metrics": {k: v for k, v in metrics.items() if k not in WALL_CLOCK},
    }


def wait_until(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """One scheduler and two workers on 127.0.0.1, shared by the tests that do not kill it."""
    with Cluster(2, log_dir=tmp_path_factory.mktemp("dask-logs")) as running:
        yield running


def test_class5_real_cluster_results_equal_the_local_cluster(cluster, tmp_path):
    """Class 5: a campaign through ``--scheduler tcp://127.0.0.1:PORT`` on a real scheduler and
    two worker processes stores the same results as the same campaign on the LocalCluster, and
    both worker processes ran runs."""
    path = campaign_file(tmp_path, runs=4, duration_s=1.0)
    remote = tmp_path / "remote"
    done = campaign_cli(str(path), "--scheduler", cluster.address, "--out", str(remote))
    assert done.returncode == 0, done.stderr
    execution = json.loads((remote / "execution.json").read_text())
    assert execution["scheduler"] == cluster.address and execution["executed"] == 4
    assert len(execution["worker_ids"]) == 2  # both dask worker processes did work
    campaign = load_campaign(path)
    with local_cluster(2) as client:
        run_campaign(campaign, tmp_path / "local", client=client)
    for key in campaign.unique_keys():  # floats to a tolerance: see tests/helpers/values.py
        assert differences(physics(remote, key), physics(tmp_path / "local", key)) == {}, key


def test_class5_a_worker_killed_mid_run_loses_nothing(cluster, tmp_path):
    """Class 5: SIGKILL of a worker process while it runs a task: the scheduler runs the task
    again, the campaign completes, every run is stored once and ok."""
    campaign = load_campaign(campaign_file(tmp_path, runs=4, duration_s=40.0))
    from distributed import Client

    killed: list[int] = []

    def killer() -> None:
        with Client(cluster.address, timeout="10s") as watcher:
            pids = watcher.run(os.getpid)
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline and not killed:
                busy = [w for w, keys in watcher.processing().items() if keys and w in pids]
                if busy:
                    time.sleep(0.5)  # well inside the run (each takes seconds)
                    os.kill(pids[busy[0]], signal.SIGKILL)
                    killed.append(pids[busy[0]])
                time.sleep(0.05)

    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    execution = run_campaign(campaign, tmp_path / "out", scheduler=cluster.address)
    thread.join(timeout=30)
    assert killed, "no worker was killed"
    assert execution.executed == 4 and execution.failed == 0
    runs = stored(tmp_path / "out")
    assert sorted(runs) == sorted(campaign.unique_keys())
    assert all(r["status"] == "ok" for r in runs.values())
    cluster.wait_for_workers(2, timeout=60)  # the nanny restarted it


def test_class5_scheduler_killed_mid_campaign_then_resume(tmp_path):
    """Class 5: the scheduler killed mid-campaign stops the client with one clear line (exit 1)
    and stores no run as failed; the same command against a new scheduler runs exactly the
    missing runs: nothing lost, nothing run twice."""
    path = campaign_file(tmp_path, runs=6, duration_s=25.0)
    out = tmp_path / "out"
    keys = load_campaign(path).unique_keys()
    with Cluster(2, log_dir=tmp_path) as first:
        process = subprocess.Popen(
            [TILTQUAD, "campaign", str(path), "--scheduler", first.address, "--out", str(out),
             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
        )  # fmt: skip
        try:
            wait_until(lambda: len(stored(out)) >= 2, 120, "two stored runs")
            kill(first.scheduler)
            _, stderr = process.communicate(timeout=60)
        finally:
            if process.poll() is None:
                process.kill()
    assert process.returncode == 1
    line = stderr.strip()
    assert len(line.splitlines()) == 1 and "Traceback" not in stderr, stderr
    assert "scheduler" in line and "went away" in line and "resume" in line
    before = stored(out)
    assert 2 <= len(before) < len(keys)
    assert all(r["status"] == "ok" for r in before.values())
    with Cluster(2, log_dir=tmp_path) as second:
        done = campaign_cli(str(path), "--scheduler", second.address, "--out", str(out))
    assert done.returncode == 0, done.stderr
    after = stored(out)
    assert sorted(after) == sorted(keys)
    assert {k: after[k] for k in before} == before  # the stored runs were not run again
    execution = json.loads((out / "execution.json").read_text())
    assert execution["skipped"] == len(before)
    assert execution["executed"] == len(keys) - len(before)


@pytest.fixture
def silent_listener():
    """A TCP listener on 127.0.0.1 that accepts and never answers (not a scheduler)."""
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind((HOST, 0))
    server.listen(8)
    held: list[socket.socket] = []
    stop = threading.Event()

    def accept() -> None:
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(server.accept()[0])
            except OSError:
                continue

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    yield f"tcp://{HOST}:{server.getsockname()[1]}"
    stop.set()
    thread.join(timeout=5)
    for conn in held:
        conn.close()
    server.close()


@pytest.mark.parametrize("kind", ["closed port", "malformed", "no port", "silent listener"])
def test_class5_bad_scheduler_address_fails_fast_with_one_line(kind, tmp_path, request):
    """Class 5: a closed, malformed or silent scheduler address fails with one line and exit 2,
    and leaves nothing behind; a silent one after the connect timeout, which the line states.

    The time is only a hang guard: the command's start-up (imports: ~2-4 s here) is in it, and
    a loaded machine takes longer."""
    address = {
        "closed port": f"tcp://{HOST}:{free_port()}",
        "malformed": f"tcp://{HOST}:notaport",
        "no port": HOST,
    }.get(kind) or request.getfixturevalue("silent_listener")
    path = campaign_file(tmp_path, runs=2, duration_s=1.0)
    out = tmp_path / "out"
    start = time.monotonic()
    done = campaign_cli(str(path), "--scheduler", address, "--out", str(out), timeout=120)
    elapsed = time.monotonic() - start
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr
    assert "scheduler" in done.stderr
    if kind == "silent listener":
        assert f"no Dask handshake within {CONNECT_TIMEOUT_S:g} s" in done.stderr, done.stderr
    assert elapsed < 60.0, elapsed  # hang guard (the probe waits CONNECT_TIMEOUT_S at most)
    assert not out.exists()


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_class5_ctrl_c_is_one_line_without_a_distributed_traceback(sig, code, cluster, tmp_path):
    """Class 5: Ctrl-C (SIGTERM) during a campaign on the real cluster prints one line, exits 130
    (143), shows no ``distributed`` traceback, and cancels the queued runs on the shared
    cluster."""
    path = campaign_file(tmp_path, runs=6, duration_s=25.0)
    out = tmp_path / "out"
    process = subprocess.Popen(
        [TILTQUAD, "campaign", str(path), "--scheduler", cluster.address, "--out", str(out),
         "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
    )  # fmt: skip
    try:
        wait_until(lambda: len(stored(out)) >= 1, 120, "a stored run")
        process.send_signal(sig)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == code
    assert len(stderr.strip().splitlines()) == 1, stderr
    assert "interrupted" in stderr and "resume" in stderr
    assert "Traceback" not in stderr and "distributed" not in stderr
    from distributed import Client

    with Client(cluster.address, timeout="10s") as client:
        wait_until(lambda: not any(client.processing().values()), 60, "the cluster to idle")


def test_class5_recycled_workers_lose_and_repeat_nothing(cluster, tmp_path):
    """Class 5: worker recycling (``recycle_runs``) on the LocalCluster and on a real cluster's
    nanny-managed workers: batches of one run per worker, the workers restarted between them,
    every run stored once with the same results as without recycling, and the runs spread over
    fresh processes."""
    campaign = load_campaign(campaign_file(tmp_path, runs=5, duration_s=0.5))
    plain = run_campaign(campaign, tmp_path / "plain", workers=0)
    with local_cluster(2) as client:
        local = run_campaign(campaign, tmp_path / "local", client=client, recycle_runs=1)
    remote = run_campaign(campaign, tmp_path / "remote", scheduler=cluster.address,
                          recycle_runs=1)  # fmt: skip
    assert plain.workers_recycled == 0 and plain.recycle_runs == 0
    for execution, out in ((local, "local"), (remote, "remote")):
        # 5 runs in batches of 2 (one per worker): 3 batches, 2 restarts of 2 workers.
        assert execution.executed == 5 and execution.failed == 0
        assert execution.recycle_runs == 1 and execution.workers_recycled == 4
        assert len(execution.worker_ids) >= 4  # runs on at least 4 distinct processes
        runs = stored(tmp_path / out)
        assert sorted(runs) == sorted(campaign.unique_keys())
        for key in campaign.unique_keys():  # workers vs this process: tests/helpers/values.py
            got, want = physics(tmp_path / out, key), physics(tmp_path / "plain", key)
            assert differences(got, want) == {}, key
    cluster.wait_for_workers(2, timeout=60)


def test_class5_recycling_is_off_on_a_given_cluster_and_checked(cluster, tmp_path):
    """Class 5: a cluster the campaign did not start is not restarted unless asked, and a bad
    ``recycle_runs`` names the field."""
    from tiltquad_drake.core.errors import ConfigError

    campaign = load_campaign(campaign_file(tmp_path, runs=2, duration_s=0.5))
    remote = run_campaign(campaign, tmp_path / "remote", scheduler=cluster.address)
    assert remote.recycle_runs == 0 and remote.workers_recycled == 0
    for bad in (-1, 1.5, "10"):
        with pytest.raises(ConfigError, match="recycle_runs"):
            run_campaign(campaign, tmp_path / "bad", workers=0, recycle_runs=bad)


def test_class5_local_workers_survive_restarts_past_the_lost_worker_timeout(tmp_path):
    """Class 5: a LocalCluster hard-closes the nanny of a worker still missing 15 s after it
    left (``distributed.deploy.lost-worker-timeout``), and a recycled worker leaves too: a
    restart 15 s after an earlier one lost both workers for good and the campaign hung (found
    with 1000 runs of 2 s). 20 runs in batches of one per worker: 9 restarts over ~25 s."""
    path = campaign_file(tmp_path, runs=20, duration_s=0.1)
    out = tmp_path / "out"
    script = (
        "from tiltquad_drake.campaign import load_campaign, run_campaign\n"
        "from tiltquad_drake.campaign.execute import local_cluster\n"
        "if __name__ == '__main__':\n"
        f"    campaign = load_campaign({str(path)!r})\n"
        "    with local_cluster(2) as client:\n"
        f"        e = run_campaign(campaign, {str(out)!r}, client=client, recycle_runs=1)\n"
        "    print(e.executed, e.failed, e.workers_recycled)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=240, cwd=REPO)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["20", "0", "18"]
    assert len(stored(out)) == 20


def test_class5_a_cluster_left_without_workers_stops_the_campaign(tmp_path, monkeypatch):
    """Class 5: the only worker and its nanny killed mid-campaign (nothing starts them again):
    the campaign stops with one clear error once the cluster has had no worker for the limit
    (here 2 s), instead of waiting for ever, and the finished runs are stored. A worker without
    a nanny is never restarted between batches: its campaign completes on it."""
    from tiltquad_drake.campaign import execute

    campaign = load_campaign(campaign_file(tmp_path, runs=4, duration_s=1.0))
    monkeypatch.setattr(execute, "RESTART_TIMEOUT_S", 2.0)
    out = tmp_path / "out"
    with Cluster(workers=1) as doomed:
        nanny = doomed.workers[0]

        def kill_after_first_run() -> None:
            wait_until(lambda: len(stored(out)) >= 1, 120, "the first stored run")
            os.killpg(nanny.pid, signal.SIGKILL)  # the nanny and its worker process

        killer = threading.Thread(target=kill_after_first_run, daemon=True)
        killer.start()
        start = time.monotonic()
        with pytest.raises(execute.WorkersLostError, match="has had no worker for 2 s"):
            run_campaign(campaign, out, scheduler=doomed.address)
        killer.join(timeout=10)
    assert 1 <= len(stored(out)) < 4
    assert time.monotonic() - start < 60
    alone = Cluster(workers=0)
    try:
        alone.start_scheduler()
        alone.start_worker(nanny=False)
        alone.wait_for_workers(1)
        kept = run_campaign(campaign, tmp_path / "alone", scheduler=alone.address, recycle_runs=1)
    finally:
        alone.stop()
    assert kept.executed == 4 and kept.workers_recycled == 0 and len(kept.worker_ids) == 1


def test_class5_a_restart_timeout_is_lost_workers_not_a_lost_scheduler():
    """Class 5: workers not back in time after a restart (distributed raises a TimeoutError,
    which is an OSError too) stop the campaign as lost workers; a closed connection as a lost
    scheduler."""
    from tiltquad_drake.campaign import execute

    class Client:
        scheduler = type("Scheduler", (), {"address": "tcp://127.0.0.1:1"})()

        def __init__(self, error: Exception) -> None:
            self.error = error

        def scheduler_info(self) -> dict:
            return {"workers": {"tcp://127.0.0.1:2": {"nanny": "tcp://127.0.0.1:3"}}}

        def restart_workers(self, *args: object, **kwargs: object) -> dict:
            return {"tcp://127.0.0.1:2": "timed out"}

        def wait_for_workers(self, *args: object, **kwargs: object) -> None:
            raise self.error

    with pytest.raises(execute.WorkersLostError, match="no Dask worker came back"):
        execute._restart(Client(TimeoutError("no worker")), ["tcp://127.0.0.1:2"])
    with pytest.raises(execute.SchedulerLostError, match="went away while restarting"):
        execute._restart(Client(ConnectionResetError("closed")), ["tcp://127.0.0.1:2"])
