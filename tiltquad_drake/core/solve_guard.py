"""The controllers' failure policy: time one solve, contain its exception, check its output.

A controller LeafSystem (``TiltQuadNmpc``, ``IlluminationMpc``) runs one optimisation per
control update and must never let it stop the flight. :func:`guarded_solve` runs the solve and
classifies what came back as one :class:`Outcome`; the LeafSystem then applies its result or
falls back. The back ends behind it only solve and report their own numerical success.
"""

from __future__ import annotations

import dataclasses
import enum
import time
from collections.abc import Callable, Iterable
from typing import Generic, TypeVar

import numpy as np

T = TypeVar("T")


class Outcome(enum.IntEnum):
    """How one control update's solve ended; the values are the tilt NMPC's log codes."""

    SUCCESS = 0
    FAILED = 1  # the solver reported failure, or its output is not finite
    TIME_LIMIT = 2  # the solve took longer than the time limit (its result is not used)
    EXCEPTION = 3  # the solve raised
    INVALID_INPUT = 4  # a measurement was not finite: the solve was not attempted


@dataclasses.dataclass
class Attempt(Generic[T]):
    """One solve as the controller sees it.

    ``result`` is what the solve returned (``None`` if it raised or was not attempted);
    ``wall_time_s`` the wall time of the call (0 if not attempted); ``error`` the ``repr`` of
    the exception behind ``Outcome.EXCEPTION`` ('' otherwise).
    """

    outcome: Outcome
    result: T | None = None
    wall_time_s: float = 0.0
    attempted: bool = False
    error: str = ""

    @property
    def ok(self) -> bool:
        """True when the result may be applied."""
        return self.outcome == Outcome.SUCCESS


def all_finite(*arrays: np.ndarray) -> bool:
    """True if every entry of every array is finite (no NaN, no ±inf)."""
    return all(bool(np.isfinite(a).all()) for a in arrays)


def is_drake_assertion(exc: BaseException) -> bool:
    """Whether ``exc`` is a failed Drake assertion (DRAKE_DEMAND), which pydrake raises as
    ``SystemExit("Failure at FILE:LINE in FUNCTION(): condition '...' failed.")``."""
    return isinstance(exc, SystemExit) and str(exc).startswith("Failure at ")


def guarded_solve(
    solve: Callable[[], T],
    *,
    succeeded: Callable[[T], bool],
    outputs: Callable[[T], Iterable[np.ndarray]] = lambda _result: (),
    time_limit_s: float = 0.0,
) -> Attempt[T]:
    """Call ``solve()`` once and classify it; never raises an ``Exception`` (nor a failed
    Drake assertion).

    In order: ``solve`` raised → ``EXCEPTION``; it took longer than ``time_limit_s`` (> 0) of
    wall time, whatever it returned → ``TIME_LIMIT``; ``succeeded(result)`` is false or an
    array of ``outputs(result)`` is not finite → ``FAILED``; otherwise ``SUCCESS``.
    """
    start = time.perf_counter()
    try:
        result = solve()
    except Exception as exc:  # noqa: BLE001 - a solver error must never stop the flight
        return Attempt(Outcome.EXCEPTION, None, time.perf_counter() - start, True, repr(exc))
    except SystemExit as exc:  # pydrake raises a failed Drake assertion as SystemExit
        if not is_drake_assertion(exc):
            raise
        return Attempt(Outcome.EXCEPTION, None, time.perf_counter() - start, True, repr(exc))
    elapsed = time.perf_counter() - start
    if time_limit_s > 0 and elapsed > time_limit_s:
        outcome = Outcome.TIME_LIMIT
    elif succeeded(result) and all_finite(*outputs(result)):
        outcome = Outcome.SUCCESS
    else:
        outcome = Outcome.FAILED
    return Attempt(outcome, result, elapsed, True)
