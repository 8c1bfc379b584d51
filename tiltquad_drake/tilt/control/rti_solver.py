"""RtiSolver: the real-time-iteration SQP back end ('rti' mode) of the NMPC.

Each :meth:`RtiSolver.solve` is one Gauss–Newton SQP iteration of the multiple-shooting OCP of
:mod:`.ocp`: linearise the RK4 intervals about the warm-start plan (analytic Jacobians,
:func:`~.model.rk4_step_jacobians`), condense the states away (:mod:`.condensed_qp`), solve ONE
QP in the input increments, and return the updated plan. The cost is already quadratic in
(x, u), so its Hessian is exact; only the dynamics' curvature is dropped.

Decisions:

- **First interval linearised at the measured state.** The brief's point is the shifted plan
  (x̄_0 = warm_states[0]); since x_0 is known before linearising (no preparation/feedback split
  here), linearising interval 0 at x_0 removes the largest linearisation error for free. The
  other intervals use (warm_states[k], warm_inputs[k]); their defects x̄⁺_k − x̄_{k+1} enter the
  QP, as in multiple-shooting RTI.
- **Returned states are the QP's own (linearised-model) prediction** x_{k+1} = s_{k+1} +
  Σ G_kj δu_j, not a nonlinear re-simulation: this is the multiple-shooting SQP iterate, it
  satisfies the position bounds exactly, its cost is the QP's, and it costs no extra RK4 pass.
  Its remaining defects are closed by the next iteration (iterating converges to the NLP's KKT
  point, see tests).
- **Back ends** (``config.rti_qp_solver``): 'condensed' solves the dense QP exactly in numba
  (Cholesky shortcut, else a certified active-set pass), falling back to the OSQP program if that
  fails; 'osqp' / 'clarabel' always solve the program of :mod:`.qp_program`.
- ``iterations`` in the result counts linear solves of the dense solver (1 = shortcut) or the QP
  solver's own iterations. ``max_iterations == 0`` forces a failure (fault injection, as for the
  NLP back ends); ``time_limit_s`` > 0 turns a slower solve into ``STATUS_TIME_LIMIT``.

No BLAS: condensing and the dense solve are plain numba loops, so no thread pool needs pinning.
"""

from __future__ import annotations

import time

import numpy as np

from tiltquad_drake.core.qp_program import CondensedQpProgram
from tiltquad_drake.tilt.control import condensed_qp as cq
from tiltquad_drake.tilt.control.config import NmpcConfig
from tiltquad_drake.tilt.control.model import NU, NX, rk4_step_jacobians
from tiltquad_drake.tilt.control.ocp import OcpData, align_reference_quaternions
from tiltquad_drake.tilt.control.solvers import (
    STATUS_EXCEPTION,
    STATUS_FAILED,
    STATUS_SUCCESS,
    STATUS_TIME_LIMIT,
    SolveResult,
)
from tiltquad_drake.tilt.dynamics import hover_state
from tiltquad_drake.tilt.params import TiltQuadParams

# Keys of RtiSolver.path_counts: which QP path produced each step.
PATHS = ("shortcut", "active_set", "qp", "fallback", "failed")


class RtiSolver:
    """One RTI step per :meth:`solve` (implements :class:`~.solvers.OcpSolver`).

    ``qp_tolerance``: OSQP's eps_abs/eps_rel. ``max_active_set_iterations``: working-set changes
    the dense solver may try before falling back to the QP program. After each call,
    ``last_path`` names the path taken (one of :data:`PATHS`), ``path_counts`` counts them, and
    ``last_error`` holds the repr of the exception behind a ``STATUS_EXCEPTION`` ('' otherwise).
    """

    def __init__(
        self,
        config: NmpcConfig,
        params: TiltQuadParams,
        *,
        qp_tolerance: float = 1e-6,
        max_active_set_iterations: int = 8,
    ) -> None:
        self._config = config
        self._data = data = OcpData.from_config(config, params)
        self._backend = config.rti_qp_solver
        self._max_active_set_iterations = int(max_active_set_iterations)
        N = data.horizon
        nv, nc = NU * N, 3 * N
        self._weights = tuple(
            np.ascontiguousarray(a, dtype=float)
            for a in (
                data.state_weight,
                data.input_weight,
                data.rate_weight,
                data.input_target,
                data.position_lower_m,
                data.position_upper_m,
            )
        )
        self._xlin = np.empty((N, NX))
        self._free = np.empty((N + 1, NX))
        self._gt = np.zeros((N, N, NU, NX))
        self._H = np.empty((nv, nv))
        self._g = np.empty(nv)
        self._C = np.empty((nc, nv))
        self._lo = np.empty(nc)
        self._hi = np.empty(nc)
        self._du = np.empty(nv)
        self._mu = np.empty(nc)
        self._side = np.zeros(nc, dtype=np.int64)
        program_solver = "clarabel" if self._backend == "clarabel" else "osqp"
        self._program = CondensedQpProgram(nv, nc, program_solver, qp_tolerance)
        self._warm_up(params)
        self.path_counts = dict.fromkeys(PATHS, 0)
        self.last_path = ""
        self.last_error = ""

    def _warm_up(self, params: TiltQuadParams) -> None:
        """Solve once at hover so loading the compiled kernels (~0.3 s, more on a first
        compile) happens here and not inside the first control step, where it would blow any
        time limit. A bound-active variant exercises the active-set kernel too."""
        N = self._data.horizon
        u = params.hover_wrench()
        for z in (1.0, self._data.position_lower_m[2]):
            x0 = hover_state(np.array([1.0, 1.0, z]))
            refs = np.tile(x0, (N, 1))
            refs[:, 2] -= 0.5  # below the floor for the second pass: the bound becomes active
            self._iterate(x0, refs, u, np.tile(u, (N, 1)), np.tile(x0, (N + 1, 1)))

    @property
    def data(self) -> OcpData:
        """The OCP's numbers (weights, targets, bounds, model)."""
        return self._data

    def solve(
        self,
        x0: np.ndarray,
        references: np.ndarray,
        previous_input: np.ndarray,
        warm_inputs: np.ndarray,
        warm_states: np.ndarray,
    ) -> SolveResult:
        """One RTI step; never raises (failures come back as ``success=False``)."""
        start = time.perf_counter()
        self.last_error = ""
        try:
            result = self._iterate(x0, references, previous_input, warm_inputs, warm_states)
        except Exception as exc:  # the OcpSolver contract: report, never raise
            self.last_error = repr(exc)
            result = self._failure(STATUS_EXCEPTION, warm_inputs, warm_states)
        result.solve_time_s = time.perf_counter() - start
        limit = self._config.time_limit_s
        if result.success and limit > 0 and result.solve_time_s > limit:
            result.success = False
            result.status = STATUS_TIME_LIMIT
        self.last_path = self.last_path if result.success else "failed"
        self.path_counts[self.last_path] += 1
        return result

    def _iterate(
        self,
        x0: np.ndarray,
        references: np.ndarray,
        previous_input: np.ndarray,
        warm_inputs: np.ndarray,
        warm_states: np.ndarray,
    ) -> SolveResult:
        self.last_path = "failed"
        if self._config.max_iterations == 0:
            return self._failure(STATUS_FAILED, warm_inputs, warm_states)
        data = self._data
        q, r, rd, ut, p_lo, p_hi = self._weights
        N = data.horizon
        x0 = np.ascontiguousarray(x0, dtype=float)
        u_prev = np.ascontiguousarray(previous_input, dtype=float)
        warm_states = np.asarray(warm_states, dtype=float)
        ulin = np.array(warm_inputs, dtype=float)
        # The kernels do not check bounds: a wrong shape must stop here.
        if (
            x0.shape != (NX,)
            or u_prev.shape != (NU,)
            or ulin.shape != (N, NU)
            or warm_states.shape != (N + 1, NX)
            or np.shape(references) != (N, NX)
        ):
            raise ValueError("RtiSolver.solve: argument shapes do not match the horizon")
        refs = align_reference_quaternions(references, x0[6:10])
        xlin = self._xlin
        xlin[:] = warm_states[:-1]
        xlin[0] = x0
        xnext, A, B = rk4_step_jacobians(data.model, xlin, ulin, data.step_s)
        S, Gt, H, g, C, lo, hi, du = (
            self._free,
            self._gt,
            self._H,
            self._g,
            self._C,
            self._lo,
            self._hi,
            self._du,
        )
        cq.condense(x0, xlin, ulin, xnext, A, B, refs, u_prev, q, r, rd, ut, p_lo, p_hi,
                    S, Gt, H, g, C, lo, hi)  # fmt: skip
        if self._backend == "condensed":
            code, iterations = cq.solve_dense_qp(
                H, g, C, lo, hi, self._max_active_set_iterations, du, self._mu, self._side
            )
            if code == cq.NOT_FINITE:
                return self._failure(STATUS_FAILED, warm_inputs, warm_states)
            if code >= 0:
                self.last_path = "shortcut" if code == cq.SHORTCUT else "active_set"
            else:
                ok, du, iterations = self._program.solve(H, g, C, lo, hi)
                if not ok:
                    return self._failure(STATUS_FAILED, warm_inputs, warm_states)
                self.last_path = "fallback"
        else:
            if not cq.qp_is_finite(H, g, C, lo, hi):
                return self._failure(STATUS_FAILED, warm_inputs, warm_states)
            ok, du, iterations = self._program.solve(H, g, C, lo, hi)
            if not ok:
                return self._failure(STATUS_FAILED, warm_inputs, warm_states)
            self.last_path = "qp"
        inputs = np.empty((N, NU))
        states = np.empty((N + 1, NX))
        cost = cq.expand_plan(S, Gt, ulin, du, refs, u_prev, q, r, rd, ut, inputs, states)
        if not np.isfinite(cost):
            self.last_path = "failed"
            return self._failure(STATUS_FAILED, warm_inputs, warm_states)
        return SolveResult(True, STATUS_SUCCESS, inputs, states, cost, iterations, 0.0)

    def _failure(
        self, status: int, warm_inputs: np.ndarray, warm_states: np.ndarray
    ) -> SolveResult:
        """A failed result carrying the warm start (the controller decides what to apply)."""
        N = self._data.horizon
        try:
            inputs = np.array(warm_inputs, dtype=float).reshape(N, NU)
            states = np.array(warm_states, dtype=float).reshape(N + 1, NX)
        except (TypeError, ValueError):
            inputs, states = np.full((N, NU), np.nan), np.full((N + 1, NX), np.nan)
        return SolveResult(False, status, inputs, states, float("nan"), 0, 0.0)
