"""WorkerWatch: end a batch whose cluster has had no worker for too long, instead of waiting.

Dask keeps tasks queued while a cluster has no worker, for a worker that may join later. A
campaign whose workers are all gone (their nannies killed, or closed by the cluster) would wait
for ever with nothing on the screen; the watch cancels the batch's futures once the scheduler
has reported no worker for ``limit_s``, and the batch loop then stops with one clear line.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable
from typing import Any


class WorkerWatch:
    """A background thread, as a context manager, polling ``client``'s worker count every
    ``poll_s``; once a worker has been seen, ``futures`` are cancelled and ``lost`` turns True
    after ``limit_s`` without any."""

    def __init__(
        self, client: Any, futures: Iterable[Any], limit_s: float, poll_s: float = 0.5
    ) -> None:
        self._client = client
        self._futures = list(futures)  # a snapshot: the batch loop pops finished ones
        self._limit_s = limit_s
        self._poll_s = poll_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="worker-watch", daemon=True)
        self.lost = False

    def __enter__(self) -> WorkerWatch:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        # A daemon thread: do not wait out an RPC to a scheduler that is gone.
        self._thread.join(timeout=2 * self._poll_s)

    def _watch(self) -> None:
        # The clock starts only once a worker has been seen: a cluster whose workers have not
        # joined yet (a queue, adaptive scaling from zero) is waited for, as Dask does.
        seen = False
        empty_since: float | None = None
        while not self._stop.wait(self._poll_s):
            try:
                workers = len(self._client.nthreads())
            except Exception:  # noqa: BLE001 - a lost scheduler is the batch loop's to report
                continue
            if workers or not seen:
                seen = seen or bool(workers)
                empty_since = None
                continue
            now = time.monotonic()
            empty_since = now if empty_since is None else empty_since
            if now - empty_since >= self._limit_s:
                try:
                    self._client.cancel(self._futures)
                except Exception:  # noqa: BLE001 - try again at the next poll
                    continue
                self.lost = True  # after the cancel: the loop then sees cancelled futures
                return
