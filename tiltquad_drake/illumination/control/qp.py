"""The condensed MPC QP as a ``MathematicalProgram`` built once and solved with OSQP.

Variables z = [ΔU (4M), slack (one per constraint family, if soft)]. Each step only updates the
cost (``UpdateCoefficients``), the input-bound rows' bounds (``set_bounds``) and the state rows
(``UpdateCoefficients``), and passes the shifted previous plan as the initial guess. Soft rows
read rows·ΔU − slack_f ≤ ub with slack ≥ 0 at cost ρ(s + s²): an exact penalty, so the slack
stays 0 whenever the hard problem is feasible and the QP itself is never infeasible.

Drake 1.51's ``OsqpSolver`` sets OSQP up from scratch on every ``Solve`` (its workspace is not
kept), so only the primal initial guess carries over: no dual warm start, no cached
factorisation. Variables are scaled to a unit Hessian diagonal (the torque increments' columns
are 10⁴ times the thrust's). Settings fixed here: ``polishing`` off (it prints to stdout and is
not needed at eps 1e-4); iteration-based rho adaptation every 5 iterations, termination checked
every 5 and initial rho 0.5, which cut the worst steps with active illumination constraints from
~1400 to ~400 iterations on recorded QPs of the default scenario; an explicit interval also
keeps runs reproducible (OSQP's automatic interval depends on measured setup time).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from pydrake.solvers import MathematicalProgram, OsqpSolver, SolverOptions

#: Fixed OSQP settings (see the module docstring for why).
OSQP_INT_SETTINGS = (
    ("polishing", 0),
    ("adaptive_rho", 1),
    ("adaptive_rho_interval", 5),
)
OSQP_RHO = 0.5


@dataclasses.dataclass
class QpSolution:
    """Outcome of one solve: ``success`` False means no usable solution (caller falls back)."""

    success: bool
    du: np.ndarray
    slack: np.ndarray
    status: int
    iterations: int
    cost: float
    wall_time_s: float
    osqp_run_time_s: float


class CondensedQp:
    """min ½ zᵀPz + qᵀz s.t. input rows and (optional, soft) state rows; see module docstring."""

    def __init__(
        self,
        *,
        num_du: int,
        num_inputs: int,
        num_state_rows: int,
        num_families: int,
        soft: bool,
        slack_weight: float,
        max_iter: int,
        eps: float,
        check_termination: int = 5,
    ) -> None:
        self._n_du = num_du
        self._n_s = num_families if (soft and num_state_rows) else 0
        self._rho = slack_weight
        prog = MathematicalProgram()
        self._z = prog.NewContinuousVariables(num_du + self._n_s, "z")
        du = self._z[:num_du]
        n = num_du + self._n_s
        self._cost = prog.AddQuadraticCost(np.eye(n), np.zeros(n), self._z, is_convex=True)
        blocks = num_du // num_inputs
        lower = np.kron(np.tril(np.ones((blocks, blocks))), np.eye(num_inputs))
        self._lower = lower
        self._inputs = prog.AddLinearConstraint(lower, -np.ones(num_du), np.ones(num_du), du)
        self._state = None
        self._family_of_row = np.zeros(0, dtype=int)
        if num_state_rows:
            per = num_state_rows // num_families
            self._family_of_row = np.repeat(np.arange(num_families), per)
            self._state = prog.AddLinearConstraint(
                np.zeros((num_state_rows, n)),
                np.full(num_state_rows, -np.inf),
                np.full(num_state_rows, np.inf),
                self._z,
            )
        if self._n_s:
            prog.AddBoundingBoxConstraint(0.0, np.inf, self._z[num_du:])
        self._prog = prog
        self._solver = OsqpSolver()
        self._options = SolverOptions()
        sid = self._solver.id()
        ints = OSQP_INT_SETTINGS + (("max_iter", int(max_iter)),)
        for name, value in ints + (("check_termination", int(check_termination)),):
            self._options.SetOption(sid, name, value)
        self._options.SetOption(sid, "rho", OSQP_RHO)
        for name in ("eps_abs", "eps_rel"):
            self._options.SetOption(sid, name, float(eps))
        self._hessian = np.zeros((n, n))
        self._gradient = np.zeros(n)
        self._guess = np.zeros(n)

    @property
    def program(self) -> MathematicalProgram:
        """The underlying program (for inspection in tests and benchmarks)."""
        return self._prog

    def solve(
        self,
        H: np.ndarray,
        f: np.ndarray,
        input_lb: np.ndarray,
        input_ub: np.ndarray,
        state_rows: np.ndarray | None,
        state_ub: np.ndarray | None,
        guess_du: np.ndarray,
    ) -> QpSolution:
        """Minimise ΔUᵀHΔU + 2fᵀΔU (+ slack penalty) under the given rows; never raises."""
        n_du = self._n_du
        d = 1.0 / np.sqrt(np.diag(H))
        self._hessian[:n_du, :n_du] = 2.0 * (d[:, None] * H * d[None, :])
        self._gradient[:n_du] = 2.0 * d * f
        ds = 1.0 / np.sqrt(2.0 * self._rho)  # slack scaling: unit Hessian diagonal
        if self._n_s:
            self._hessian[n_du:, n_du:] = np.eye(self._n_s)
            self._gradient[n_du:] = self._rho * ds
        self._cost.evaluator().UpdateCoefficients(self._hessian, self._gradient, is_convex=True)
        self._inputs.evaluator().UpdateCoefficients(self._lower * d[None, :], input_lb, input_ub)
        if self._state is not None:
            full = np.zeros((len(state_ub), n_du + self._n_s))
            full[:, :n_du] = state_rows * d[None, :]
            if self._n_s:
                full[np.arange(len(state_ub)), n_du + self._family_of_row] = -ds
            lb = np.full(len(state_ub), -np.inf)
            self._state.evaluator().UpdateCoefficients(full, lb, state_ub)
        self._guess[:n_du] = guess_du / d
        self._guess[n_du:] = 0.0
        start = time.perf_counter()
        result = self._solver.Solve(self._prog, self._guess, self._options)
        wall = time.perf_counter() - start
        details = result.get_solver_details()
        z = (
            result.GetSolution(self._z)
            if result.is_success()
            else np.full(len(self._guess), np.nan)
        )
        ok = bool(result.is_success() and np.all(np.isfinite(z)))
        return QpSolution(
            success=ok,
            du=d * z[:n_du],
            slack=ds * z[n_du:],
            status=int(details.status_val),
            iterations=int(details.iter),
            cost=float(result.get_optimal_cost()) if ok else float("nan"),
            wall_time_s=wall,
            osqp_run_time_s=float(details.run_time),
        )
