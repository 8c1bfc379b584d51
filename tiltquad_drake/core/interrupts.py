"""Stopping when asked: SIGINT (Ctrl-C) and SIGTERM, the same way in every command.

This module imports nothing heavy, so a command can guard its own imports (pydrake takes
seconds to load) with it.

- :class:`Interrupted`: the ``KeyboardInterrupt`` of a signal, naming it (``signum``, exit code
  128 + signum: 130 for SIGINT, 143 for SIGTERM) and what was kept (``note``).
- :func:`guarded`: what every ``tiltquad`` command runs its body in: SIGTERM raises
  :class:`Interrupted` like Ctrl-C raises ``KeyboardInterrupt``, and an interruption is one line
  on stderr and exit 130 / 143, never a traceback.
- :func:`deferred_interrupts`: a block that must finish once started (writing a finished run's
  log and metrics): the first signal is held until the block ends and raised then; a second one
  raises at once.
- :func:`noticed_interrupts`: a block that stops at once on a signal, even where code inside
  swallows the exception (an optional output: the figures, the replay).
- :func:`raise_if_interrupted`: a run stopped by a signal stops the command that ran it (a
  comparison, an in-process campaign), with the run's signal.
- :func:`interrupts_blocked`: SIGINT blocked in this thread for a block; threads started in it
  inherit the mask and so do the processes they spawn (a local Dask cluster's workers: the
  terminal's Ctrl-C reaches the whole process group, and a worker that is still importing would
  print a traceback).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Mapping
from typing import Any

#: The signals a command stops on.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM: ``signum`` says which, ``note`` what was kept (None: nothing)."""

    def __init__(self, signum: int, note: str | None = None) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)
        self.note = note

    @property
    def exit_code(self) -> int:
        """The shell's convention: 128 + the signal number (130 SIGINT, 143 SIGTERM)."""
        return 128 + self.signum


def signal_of(exc: BaseException) -> int:
    """The signal number of an interruption (a plain ``KeyboardInterrupt`` is SIGINT)."""
    return exc.signum if isinstance(exc, Interrupted) else int(signal.SIGINT)


def interrupt_exit_code(exc: BaseException) -> int:
    """130 for Ctrl-C, 143 for SIGTERM: the exit code of a command stopped by ``exc``."""
    return 128 + signal_of(exc)


def signal_label(signum: int) -> str:
    """``Ctrl-C`` for SIGINT, else the signal's name (``SIGTERM``)."""
    return "Ctrl-C" if signum == signal.SIGINT else signal.Signals(signum).name


def _raise_interrupted(signum: int, frame: object) -> None:
    raise Interrupted(signum)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM raises :class:`Interrupted` (in the main thread) while the block runs."""
    if not _main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_interrupted)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def report_interrupt(prog: str, exc: BaseException, what: str = "nothing was written") -> int:
    """Print the one line of a command stopped by ``exc``; return its exit code (130 / 143).

    The line says what was kept: ``exc.note`` when the code that was interrupted knows it,
    else ``what``.
    """
    note = getattr(exc, "note", None) or what
    sys.stderr.write(f"{prog}: interrupted ({signal_label(signal_of(exc))}); {note}\n")
    return interrupt_exit_code(exc)


def guarded(prog: str, body: Callable[[], int], what: str = "nothing was written") -> int:
    """Run a command's ``body`` with SIGTERM as an interruption; an interruption is one line
    (:func:`report_interrupt`) and exit 130 / 143. ``what`` says what an interruption keeps
    when the interrupted code does not say it."""
    try:
        with terminate_as_interrupt():
            return body()
    except KeyboardInterrupt as exc:
        return report_interrupt(prog, exc, what)


@contextlib.contextmanager
def recording_interrupts(received: list[int]) -> Iterator[None]:
    """Record the first SIGINT/SIGTERM in ``received`` instead of raising; a second signal
    raises :class:`Interrupted` at once (main thread only; elsewhere the block runs as it is:
    in a Dask worker thread signals are the worker process's business)."""
    if not _main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        if received:
            raise Interrupted(signum)
        received.append(int(signum))

    previous = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Hold the first SIGINT/SIGTERM until the block ends, then raise it as
    :class:`Interrupted`; a second signal raises at once (main thread only; elsewhere the
    block runs as it is)."""
    received: list[int] = []
    with recording_interrupts(received):
        yield
    if received:
        raise Interrupted(received[0])


@contextlib.contextmanager
def noticed_interrupts() -> Iterator[None]:
    """SIGINT/SIGTERM raise :class:`Interrupted` at once, and again when the block ends if code
    inside swallowed it: Python only reports an exception raised in a finaliser or a weakref
    callback (matplotlib's transforms have such callbacks), and the command would go on."""
    if not _main_thread():
        yield
        return
    received: list[int] = []

    def handler(signum: int, frame: object) -> None:
        received.append(int(signum))
        raise Interrupted(signum)

    previous = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    if received:
        raise Interrupted(received[0])


def raise_if_interrupted(metrics: Mapping[str, Any], note: str | None = None) -> None:
    """Raise :class:`Interrupted` with the run's signal if ``metrics`` say a signal stopped it
    (``interrupted: "SIGINT"``); the command that ran it stops too."""
    name = metrics.get("interrupted")
    if name:
        raise Interrupted(int(signal.Signals[name]), note)


@contextlib.contextmanager
def interrupts_blocked() -> Iterator[None]:
    """Block SIGINT in this thread for the block (a pending one is delivered at its end).

    Threads started inside inherit the blocked mask for their lifetime, and so do processes
    they spawn (through ``exec`` too): a local Dask cluster started here never sees the
    terminal's Ctrl-C in its loop thread or its worker processes, while the main thread gets
    it again when the block ends.
    """
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
