"""A real Dask cluster for the tests: ``dask scheduler`` and ``dask worker`` subprocesses.

Everything listens on the loopback interface only (127.0.0.1), on ports the kernel picks free;
every process is started in its own session and killed by its own id when the test ends, and
every wait is bounded in time.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import time
from pathlib import Path

from tests.helpers.commands import console_script

HOST = "127.0.0.1"  # loopback only: the tests never talk to any other address
DASK = console_script("dask")
#: Bound on starting a scheduler or a worker (s).
START_TIMEOUT_S = 60.0


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on (bound and released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["DASK_DISTRIBUTED__WORKER__DAEMON"] = "False"
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env[name] = "1"  # as a LocalCluster's workers (campaign.execute.local_cluster) run
    env["PYTHONWARNINGS"] = "ignore"
    return env


def _wait_port(port: int, process: subprocess.Popen, timeout: float = START_TIMEOUT_S) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"dask process exited with {process.returncode} while starting")
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.settimeout(0.2)
            if s.connect_ex((HOST, port)) == 0:
                return
        time.sleep(0.1)
    raise TimeoutError(f"nothing listens on {HOST}:{port} after {timeout} s")


def kill(process: subprocess.Popen, sig: int = signal.SIGKILL) -> None:
    """Send ``sig`` to the process group of ``process`` (it was started in its own session)
    and reap it."""
    if process.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, sig)
    with contextlib.suppress(subprocess.TimeoutExpired):
        process.wait(timeout=10)


class Cluster:
    """One ``dask scheduler`` and ``workers`` ``dask worker`` processes on 127.0.0.1."""

    def __init__(self, workers: int = 2, log_dir: Path | None = None) -> None:
        self.port = free_port()
        self.address = f"tcp://{HOST}:{self.port}"
        self.log_dir = log_dir
        self.scheduler: subprocess.Popen | None = None
        self.workers: list[subprocess.Popen] = []
        self.n_workers = workers

    def _popen(self, args: list[str], name: str) -> subprocess.Popen:
        log = (
            open(self.log_dir / f"{name}.log", "wb")  # noqa: SIM115 - closed with the process
            if self.log_dir is not None
            else subprocess.DEVNULL
        )
        return subprocess.Popen(
            [DASK, *args], stdout=log, stderr=subprocess.STDOUT, env=_env(),
            start_new_session=True,
        )  # fmt: skip

    def start_scheduler(self) -> None:
        self.scheduler = self._popen(
            ["scheduler", "--host", HOST, "--port", str(self.port), "--no-dashboard",
             "--no-show"],
            f"scheduler-{self.port}",
        )  # fmt: skip
        _wait_port(self.port, self.scheduler)

    def start_worker(self, nanny: bool = True) -> subprocess.Popen:
        """One worker process; ``nanny=False``: without its nanny (nothing restarts it)."""
        index = len(self.workers)
        worker = self._popen(
            ["worker", self.address, "--host", HOST, "--nthreads", "1", "--nworkers", "1",
             "--no-dashboard", "--death-timeout", "20", "--name", f"w{index}",
             *([] if nanny else ["--no-nanny"])],
            f"worker-{self.port}-{index}",
        )  # fmt: skip
        self.workers.append(worker)
        return worker

    def wait_for_workers(self, n: int, timeout: float = START_TIMEOUT_S) -> None:
        from distributed import Client

        with Client(self.address, timeout="10s") as client:
            client.wait_for_workers(n, timeout=timeout)

    def worker_pids(self) -> list[int]:
        """The pids of the worker processes proper (children of the nannies)."""
        from distributed import Client

        with Client(self.address, timeout="10s") as client:
            return sorted(client.run(os.getpid).values())

    def __enter__(self) -> Cluster:
        self.start_scheduler()
        for _ in range(self.n_workers):
            self.start_worker()
        self.wait_for_workers(self.n_workers)
        return self

    def stop(self) -> None:
        for worker in self.workers:
            kill(worker)
        if self.scheduler is not None:
            kill(self.scheduler)

    def __exit__(self, *exc: object) -> None:
        self.stop()
