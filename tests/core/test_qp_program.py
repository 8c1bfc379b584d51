"""QpProgram: one program built once, updated in place, solved by OSQP or Clarabel."""

from __future__ import annotations

import numpy as np
import pytest

from tiltquad_drake.core.qp_program import QpProgram

SOLVERS = ["osqp", "clarabel"]
TIGHT = {"osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9}, "clarabel": {}}


def box_qp(solver: str) -> QpProgram:
    """Two variables, one row block on both, the second variable ≥ 0."""
    return QpProgram(2, [(1, 2)], nonnegative=1, solver=solver, settings=TIGHT[solver])


@pytest.mark.parametrize("solver", SOLVERS)
def test_solutions_follow_the_updated_data(solver: str) -> None:
    qp = box_qp(solver)
    P = 2.0 * np.eye(2)
    free = np.array([[1.0, 1.0]]), np.array([-np.inf]), np.array([np.inf])
    # min (z0 − 1)² + (z1 + 1)²: the z1 ≥ 0 bound is active.
    sol = qp.solve(P, np.array([-2.0, 2.0]), [free], np.zeros(2))
    assert sol.success and sol.iterations > 0
    np.testing.assert_allclose(sol.z, [1.0, 0.0], atol=1e-6)
    assert sol.cost == pytest.approx(-1.0, abs=1e-6)  # ½zᵀPz + qᵀz, no constant
    # min (z0 − 1)² + (z1 − 2)² with z0 + z1 ≤ 1: the row is active.
    row = np.array([[1.0, 1.0]]), np.array([-np.inf]), np.array([1.0])
    sol = qp.solve(P, np.array([-2.0, -4.0]), [row], np.zeros(2))
    assert sol.success
    np.testing.assert_allclose(sol.z, [0.0, 1.0], atol=1e-6)


@pytest.mark.parametrize("solver", SOLVERS)
def test_program_is_built_once(solver: str) -> None:
    qp = box_qp(solver)
    prog = qp.program
    sizes = (prog.num_vars(), len(prog.GetAllCosts()), len(prog.GetAllConstraints()))
    for shift in (0.0, 1.0, 2.0):
        row = np.array([[1.0, shift]]), np.array([-1.0]), np.array([1.0])
        qp.solve(np.eye(2), np.array([shift, -1.0]), [row], np.zeros(2))
    assert (prog.num_vars(), len(prog.GetAllCosts()), len(prog.GetAllConstraints())) == sizes
    assert sizes == (2, 1, 2)


@pytest.mark.parametrize("solver", SOLVERS)
def test_infeasible_rows_report_no_solution(solver: str) -> None:
    qp = box_qp(solver)
    row = np.array([[0.0, 1.0]]), np.array([-np.inf]), np.array([-1.0])  # z1 ≤ −1 and z1 ≥ 0
    sol = qp.solve(np.eye(2), np.zeros(2), [row], np.zeros(2))
    assert not sol.success
    assert np.isnan(sol.z).all() and np.isnan(sol.cost)


def test_osqp_prints_nothing(capfd: pytest.CaptureFixture[str]) -> None:
    """Solution polishing is off: with it OSQP prints on a solve without active rows."""
    qp = QpProgram(2, [(1, 2)])
    row = np.array([[1.0, 0.0]]), np.array([-10.0]), np.array([10.0])
    assert qp.solve(np.eye(2), np.ones(2), [row], np.zeros(2)).success
    assert capfd.readouterr().out == ""


def test_unknown_solver_is_rejected() -> None:
    with pytest.raises(ValueError, match="osqp"):
        QpProgram(2, solver="gurobi")


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("where", ["hessian", "gradient", "matrix", "lower bound"])
def test_non_finite_data_is_a_failed_solve_not_a_crash(solver: str, where: str) -> None:
    # Drake's own check of a non-finite constraint matrix is an assertion that ends the
    # process (pydrake raises SystemExit); the program refuses such data as a failed solve,
    # and the next finite update solves as before.
    from tiltquad_drake.core.qp_program import STATUS_NOT_FINITE

    qp = box_qp(solver)
    P, q = 2.0 * np.eye(2), np.array([-2.0, 2.0])
    A, lower, upper = np.array([[1.0, 1.0]]), np.array([-np.inf]), np.array([np.inf])
    bad = {
        "hessian": P.copy(),
        "gradient": q.copy(),
        "matrix": A.copy(),
        "lower bound": lower.copy(),
    }
    bad[where].flat[0] = np.nan
    sol = qp.solve(bad["hessian"], bad["gradient"], [(bad["matrix"], bad["lower bound"], upper)],
                   np.zeros(2))  # fmt: skip
    assert not sol.success and sol.status == STATUS_NOT_FINITE and np.isnan(sol.z).all()
    sol = qp.solve(P, q, [(A, lower, upper)], np.zeros(2))  # infinite bounds stay allowed
    assert sol.success
    np.testing.assert_allclose(sol.z, [1.0, 0.0], atol=1e-6)
