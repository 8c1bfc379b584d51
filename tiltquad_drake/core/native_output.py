"""native_stdout_silenced: what native libraries print to standard output, sent to /dev/null.

OSQP writes its factorization errors ("ERROR in LDL_factor: ... non-convex") with C's printf,
below Python, so neither ``warnings`` nor ``logging`` reaches them. A run that asked to be quiet
(``--quiet``), and every campaign run (its record keeps the solver failures), redirects file
descriptor 1 while it simulates. Python's own output is flushed before and after, and nothing
it prints inside is kept either, so the caller prints its results after the block.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def native_stdout_silenced(enabled: bool = True) -> Iterator[None]:
    """Inside the block, file descriptor 1 is /dev/null (nothing changes if not ``enabled``)."""
    saved = _duplicate_stdout() if enabled else None
    if saved is None:  # not asked, or no descriptor 1 to silence (a daemon's closed stdout)
        yield
        return
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 1)
        finally:
            os.close(devnull)
        try:
            yield
        finally:
            _flush()  # C's buffered text goes to /dev/null, not to the terminal after the block
            os.dup2(saved, 1)
    finally:
        os.close(saved)


def _duplicate_stdout() -> int | None:
    _flush()
    try:
        return os.dup(1)
    except OSError:
        return None


def _flush() -> None:
    with contextlib.suppress(OSError, ValueError, AttributeError):  # a closed or absent stdout
        sys.stdout.flush()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)
