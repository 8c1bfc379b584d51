"""The controllers' shared failure policy: time limit, exception, non-finite output."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tiltquad_drake.core.solve_guard import Attempt, Outcome, all_finite, guarded_solve
from tiltquad_drake.tilt.control import interface


class Result:
    def __init__(self, success: bool, plan: np.ndarray) -> None:
        self.success = success
        self.plan = plan


def run(result: Result, *, delay_s: float = 0.0, time_limit_s: float = 0.0) -> Attempt[Result]:
    def solve() -> Result:
        time.sleep(delay_s)
        return result

    return guarded_solve(
        solve,
        succeeded=lambda r: r.success,
        outputs=lambda r: (r.plan,),
        time_limit_s=time_limit_s,
    )


def test_a_finite_successful_solve_succeeds() -> None:
    result = Result(True, np.ones(3))
    attempt = run(result, time_limit_s=10.0)
    assert attempt.ok and attempt.outcome == Outcome.SUCCESS
    assert attempt.result is result and attempt.attempted and attempt.error == ""
    assert 0.0 <= attempt.wall_time_s < 10.0


@pytest.mark.parametrize("success", [True, False])
def test_a_solve_over_the_time_limit_is_a_time_out_whatever_it_returned(success: bool) -> None:
    attempt = run(Result(success, np.ones(3)), delay_s=0.05, time_limit_s=0.01)
    assert not attempt.ok and attempt.outcome == Outcome.TIME_LIMIT == 2
    assert attempt.wall_time_s >= 0.05 and attempt.result is not None


def test_without_a_limit_a_slow_solve_succeeds() -> None:
    assert run(Result(True, np.ones(3)), delay_s=0.02).ok


def test_an_exception_is_contained_and_reported() -> None:
    def solve() -> Result:
        raise RuntimeError("QP solver crashed")

    attempt = guarded_solve(solve, succeeded=lambda r: r.success)
    assert not attempt.ok and attempt.outcome == Outcome.EXCEPTION == 3
    assert attempt.result is None and attempt.attempted
    assert "QP solver crashed" in attempt.error


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_output_is_a_failure(bad: float) -> None:
    attempt = run(Result(True, np.array([1.0, bad, 0.0])))
    assert not attempt.ok and attempt.outcome == Outcome.FAILED == 1
    assert attempt.result is not None


def test_a_reported_failure_is_a_failure() -> None:
    assert run(Result(False, np.ones(3))).outcome == Outcome.FAILED


def test_a_skipped_solve_records_why_and_no_time() -> None:
    attempt = Attempt(Outcome.INVALID_INPUT)
    assert not attempt.ok and not attempt.attempted and attempt.wall_time_s == 0.0
    assert attempt.outcome == 4


def test_all_finite() -> None:
    assert all_finite(np.zeros(3), np.ones((2, 2)))
    assert all_finite()
    assert not all_finite(np.zeros(3), np.array([0.0, np.nan]))
    assert not all_finite(np.array([np.inf]))


def test_outcomes_are_the_logged_status_codes() -> None:
    codes = (
        interface.STATUS_SUCCESS,
        interface.STATUS_FAILED,
        interface.STATUS_TIME_LIMIT,
        interface.STATUS_EXCEPTION,
        interface.STATUS_FALLBACK,
    )
    assert codes == (0, 1, 2, 3, 4)


def test_a_failed_drake_assertion_is_a_contained_exception_and_sys_exit_is_not():
    # A real Drake assertion: a NaN constraint matrix handed to Drake directly (QpProgram
    # refuses it before Drake sees it). pydrake raises it as SystemExit("Failure at ...").
    import sys

    from pydrake.solvers import MathematicalProgram

    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(2)
    row = prog.AddLinearConstraint(np.eye(2), -np.ones(2), np.ones(2), z).evaluator()

    def solve():
        row.UpdateCoefficients(np.full((2, 2), np.nan), -np.ones(2), np.ones(2))

    attempt = guarded_solve(solve, succeeded=lambda _: True)
    assert attempt.outcome == Outcome.EXCEPTION and "Failure at" in attempt.error
    with pytest.raises(SystemExit):  # anything else that exits still exits
        guarded_solve(lambda: sys.exit(3), succeeded=lambda _: True)
