"""The condensed RTI QP as a Drake ``MathematicalProgram``, built once and updated in place.

Used as the QP back end for ``rti_qp_solver`` 'osqp' and 'clarabel', and as the fallback of the
'condensed' exact solver. The program has only the N·6 input increments as variables and the
position bounds as 3N linear rows: the condensed form is about twice as fast through OSQP as the
sparse multiple-shooting form (REFERENCE.md: 0.45–0.5 ms per step), because Drake sets OSQP up
afresh on every ``Solve`` and the setup cost grows with the number of variables and rows.
"""

from __future__ import annotations

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions


class CondensedQpProgram:
    """min ½ δUᵀ H δU + gᵀ δU s.t. lower ≤ C δU ≤ upper, solved by OSQP or Clarabel.

    ``tolerance`` sets OSQP's eps_abs/eps_rel (its default 1e-3 is too coarse for an NMPC whose
    cost gradients are ~1e-2); Clarabel keeps its own defaults (1e-8). OSQP's solution
    polishing is off: Drake's wrapper rejects the pre-1.0 name 'polish', and with 'polishing' on
    OSQP prints a line to stdout on every solve without active rows (even with verbose off).
    The initial guess is δU = 0, i.e. the warm-start plan: the previous solution shifted by one
    step.
    """

    def __init__(
        self, num_variables: int, num_rows: int, solver: str = "osqp", tolerance: float = 1e-6
    ) -> None:
        if solver not in ("osqp", "clarabel"):
            raise ValueError(f"solver must be 'osqp' or 'clarabel', got {solver!r}")
        self.solver_name = solver
        self._prog = MathematicalProgram()
        du = self._prog.NewContinuousVariables(num_variables, "du")
        self._vars = du
        self._cost = self._prog.AddQuadraticCost(
            np.eye(num_variables), np.zeros(num_variables), du, is_convex=True
        )
        inf = np.full(num_rows, np.inf)
        self._rows = self._prog.AddLinearConstraint(
            np.ones((num_rows, num_variables)), -inf, inf, du
        )
        self._guess = np.zeros(num_variables)
        self._options = SolverOptions()
        if solver == "osqp":
            self._solver = OsqpSolver()
            sid = self._solver.solver_id()
            self._options.SetOption(sid, "eps_abs", tolerance)
            self._options.SetOption(sid, "eps_rel", tolerance)
            self._options.SetOption(sid, "polishing", 0)
        else:
            self._solver = ClarabelSolver()

    def solve(
        self, H: np.ndarray, g: np.ndarray, C: np.ndarray, lower: np.ndarray, upper: np.ndarray
    ) -> tuple[bool, np.ndarray, int]:
        """Update the coefficients in place and solve: (success, δU, solver iterations).

        The data must be finite (Drake rejects a non-finite constraint matrix).
        """
        self._cost.evaluator().UpdateCoefficients(H, g, 0.0, True)
        self._rows.evaluator().UpdateCoefficients(C, lower, upper)
        result = self._solver.Solve(self._prog, self._guess, self._options)
        details = result.get_solver_details()
        iterations = int(details.iter if self.solver_name == "osqp" else details.iterations)
        du = result.GetSolution(self._vars)
        ok = bool(result.is_success()) and bool(np.all(np.isfinite(du)))
        return ok, du, iterations
