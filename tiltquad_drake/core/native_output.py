"""native_stdout_silenced: what native libraries print to standard output, sent to /dev/null.

OSQP writes its factorization errors ("ERROR in LDL_factor: ... non-convex") with C's printf,
below Python, so neither ``warnings`` nor ``logging`` reaches them. A run that asked to be quiet
(``--quiet``), and every campaign run (its record keeps the solver failures), redirects file
descriptor 1 while it simulates. Python's own output is flushed before and after, and nothing
it prints inside is kept either, so the caller prints its results after the block.

Descriptor 1 belongs to the whole process, and a Dask worker may run several campaign runs in
threads at once: the first block entered redirects it and the last one left restores it.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import threading
from collections.abc import Iterator

_lock = threading.Lock()
_depth = 0  # blocks entered and not yet left, over all threads
_saved: int | None = None  # descriptor 1 as it was before the first block


@contextlib.contextmanager
def native_stdout_silenced(enabled: bool = True) -> Iterator[None]:
    """Inside the block, file descriptor 1 is /dev/null (nothing changes if not ``enabled``, or
    where there is no descriptor 1 to silence: a daemon's closed stdout)."""
    entered = False
    try:
        entered = enabled and _enter()
        yield
    finally:
        if entered:
            _leave()


def _enter() -> bool:
    global _depth, _saved
    with _lock:
        if _depth == 0:
            _flush()
            try:
                saved = os.dup(1)
            except OSError:
                return False
            try:
                devnull = os.open(os.devnull, os.O_WRONLY)
                try:
                    os.dup2(devnull, 1)
                finally:
                    os.close(devnull)
            except BaseException:
                os.close(saved)
                raise
            _saved = saved
        _depth += 1
        return True


def _leave() -> None:
    global _depth, _saved
    with _lock:
        _depth -= 1
        if _depth == 0 and _saved is not None:
            _flush()  # C's buffered text goes to /dev/null, not to the terminal after the block
            os.dup2(_saved, 1)
            os.close(_saved)
            _saved = None


def _flush() -> None:
    with contextlib.suppress(OSError, ValueError, AttributeError):  # a closed or absent stdout
        sys.stdout.flush()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)
