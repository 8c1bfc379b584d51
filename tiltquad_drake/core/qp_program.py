"""A convex QP as a Drake ``MathematicalProgram``, built once and updated in place.

Both controllers solve one small dense QP per control step through :class:`QpProgram`: the
tilting quadrotor's RTI back end (its condensed QP, for ``rti_qp_solver`` 'osqp' and
'clarabel' and as the fallback of the 'condensed' exact solver) and ``IlluminationMpc``. The
structure — the variables, one quadratic cost, blocks of linear rows, z ≥ 0 on trailing
variables — is fixed when the program is built; each solve only updates numbers: the cost and
each row block (``UpdateCoefficients``: matrix and bounds) and the initial guess.

Drake 1.51's ``OsqpSolver`` sets OSQP up afresh on every ``Solve`` (its workspace is not kept),
so only the primal initial guess carries over (no dual warm start, no cached factorisation),
and the setup cost grows with the number of variables and rows: the condensed form, with only
the input increments as variables, is about twice as fast through OSQP as the sparse
multiple-shooting form (0.45–0.5 ms per step for the tilting quadrotor's NMPC). OSQP's solution
polishing is always off: Drake's wrapper rejects the pre-1.0 option name 'polish', and with
'polishing' on OSQP prints a line to stdout on every solve without active rows (even with
verbose off).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions

from tiltquad_drake.core.solve_guard import all_finite

QP_SOLVERS = ("osqp", "clarabel")


#: :attr:`QpSolution.status` of a solve refused for non-finite data (no solver uses it).
STATUS_NOT_FINITE = -1000


def _finite_data(
    hessian: np.ndarray,
    gradient: np.ndarray,
    rows: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
) -> bool:
    # Infinite bounds are allowed (a free side); NaN bounds are not.
    return all_finite(hessian, gradient, *(A for A, _, _ in rows)) and not any(
        np.isnan(lower).any() or np.isnan(upper).any() for _, lower, upper in rows
    )


@dataclasses.dataclass
class QpSolution:
    """Outcome of one :meth:`QpProgram.solve`.

    ``success``: the solver reported success and ``z`` is finite; otherwise ``z`` and ``cost``
    are NaN. ``status``: OSQP's ``status_val`` (1 solved), or for Clarabel Drake's
    ``SolutionResult`` code (0 solved). ``wall_time_s``: Drake's ``Solve`` call;
    ``solver_time_s``: the solver's own run time.
    """

    success: bool
    z: np.ndarray
    status: int
    iterations: int
    cost: float
    wall_time_s: float
    solver_time_s: float


class QpProgram:
    """min ½ zᵀ P z + qᵀ z s.t. lower_b ≤ A_b z[:columns_b] ≤ upper_b per row block b, z_tail ≥ 0.

    ``row_blocks``: (rows, columns) of each block of linear rows, in order; a block acts on the
    first ``columns`` variables. ``nonnegative``: how many trailing variables are bounded below
    by 0. ``solver``: 'osqp' or 'clarabel'. ``settings``: solver options (name → int or float,
    the type the solver expects; e.g. OSQP's eps_abs/eps_rel, whose default 1e-3 is too coarse
    for an NMPC whose cost gradients are ~1e-2); Clarabel otherwise keeps its defaults (1e-8).
    """

    def __init__(
        self,
        num_variables: int,
        row_blocks: Sequence[tuple[int, int]] = (),
        *,
        nonnegative: int = 0,
        solver: str = "osqp",
        settings: Mapping[str, int | float] | None = None,
    ) -> None:
        if solver not in QP_SOLVERS:
            raise ValueError(f"solver must be 'osqp' or 'clarabel', got {solver!r}")
        self.solver_name = solver
        n = int(num_variables)
        prog = self._prog = MathematicalProgram()
        self._z = z = prog.NewContinuousVariables(n, "z")
        self._cost = prog.AddQuadraticCost(np.eye(n), np.zeros(n), z, is_convex=True).evaluator()
        self._rows = []
        for rows, columns in row_blocks:
            inf = np.full(rows, np.inf)
            binding = prog.AddLinearConstraint(np.zeros((rows, columns)), -inf, inf, z[:columns])
            self._rows.append(binding.evaluator())
        if nonnegative:
            prog.AddBoundingBoxConstraint(0.0, np.inf, z[n - nonnegative :])
        self._options = SolverOptions()
        if solver == "osqp":
            self._solver = OsqpSolver()
            self._options.SetOption(self._solver.solver_id(), "polishing", 0)
        else:
            self._solver = ClarabelSolver()
        for name, value in (settings or {}).items():
            self._options.SetOption(self._solver.solver_id(), name, value)

    @property
    def program(self) -> MathematicalProgram:
        """The underlying program (for inspection in tests and benchmarks)."""
        return self._prog

    def solve(
        self,
        hessian: np.ndarray,
        gradient: np.ndarray,
        rows: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
        guess: np.ndarray,
    ) -> QpSolution:
        """Update P = ``hessian``, q = ``gradient`` and each row block's (A, lower, upper) in
        place, then solve from ``guess``. Non-finite P, q or A, or a NaN bound, is a failed
        solve (status :data:`STATUS_NOT_FINITE`), not handed to Drake: its check of a
        non-finite constraint matrix is an assertion that ends the Python process."""
        if not _finite_data(hessian, gradient, rows):
            return QpSolution(False, np.full(len(guess), np.nan), STATUS_NOT_FINITE, 0,
                              float("nan"), 0.0, 0.0)  # fmt: skip
        self._cost.UpdateCoefficients(hessian, gradient, 0.0, True)
        for evaluator, (A, lower, upper) in zip(self._rows, rows, strict=True):
            evaluator.UpdateCoefficients(A, lower, upper)
        start = time.perf_counter()
        result = self._solver.Solve(self._prog, guess, self._options)
        wall = time.perf_counter() - start
        details = result.get_solver_details()
        if self.solver_name == "osqp":
            status, iterations, run_time = details.status_val, details.iter, details.run_time
        else:
            status = int(result.get_solution_result())
            iterations, run_time = details.iterations, details.solve_time
        z = result.GetSolution(self._z)
        ok = bool(result.is_success()) and bool(np.all(np.isfinite(z)))
        return QpSolution(
            success=ok,
            z=z if ok else np.full(len(guess), np.nan),
            status=int(status),
            iterations=int(iterations),
            cost=float(result.get_optimal_cost()) if ok else float("nan"),
            wall_time_s=wall,
            solver_time_s=float(run_time),
        )
