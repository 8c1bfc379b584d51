"""``IlluminationMpc``: the paper's linear Δu-MPC as a periodic discrete Drake system.

This file decides *when* to solve and what to do if a solve fails; the prediction model is in
:mod:`.linear_model`, the reference in :mod:`.reference`, the constraint rows in
:mod:`.constraints` and the solver in :mod:`.qp`.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, EventStatus, LeafSystem

from tiltquad_drake.illumination.control.constraints import (
    PaperBounds,
    exact_rows,
    paper_bounds,
    paper_rows,
)
from tiltquad_drake.illumination.control.linear_model import ModelCache
from tiltquad_drake.illumination.control.qp import CondensedQp, QpSolution
from tiltquad_drake.illumination.control.reference import follow_reference
from tiltquad_drake.illumination.params import LampParams, QuadrotorParams
from tiltquad_drake.illumination.scenario import IlluminationTask, MpcParams

#: Entries of the ``solver_stats`` output (all deterministic).
STATS_FIELDS = (
    "osqp_status",
    "iterations",
    "cost",
    "slack_max",
    "softened",
    "failures",
    "fallback",
    "model_yaw",
)
#: Entries of the ``timing`` output (wall clock, not reproducible).
TIMING_FIELDS = ("qp_wall_s", "osqp_run_s", "step_wall_s")


#: Constraint families (rows per horizon step) of each mode; each soft family has one slack.
CONSTRAINT_FAMILIES = {"none": 0, "paper": 3, "exact": 3}


def make_qp(mpc: MpcParams, *, soft: bool, check_termination: int = 5) -> CondensedQp:
    """The QP the controller solves for ``mpc`` (also used by the benchmark to replay steps)."""
    families = CONSTRAINT_FAMILIES[mpc.mode]
    return CondensedQp(
        num_du=4 * int(mpc.control_horizon),
        num_inputs=4,
        num_state_rows=families * int(mpc.prediction_horizon),
        num_families=max(families, 1),
        soft=soft,
        slack_weight=mpc.slack_weight,
        max_iter=mpc.osqp_max_iter,
        eps=mpc.osqp_eps,
        check_termination=check_termination,
    )


class IlluminationMpc(LeafSystem):
    """Linear MPC that keeps the quadrotor over the vehicle and its lamp on the road.

    .. code-block:: yaml

        name: IlluminationMpc
        input_ports:
        - state             # quadrotor χ (12): m, m/s, rad, rad/s
        - vehicle_pose      # [x, y, z, ψ] (m, rad)
        - vehicle_velocity  # [vx, vy, vz, ψ̇] (m/s, rad/s)
        output_ports:
        - u                 # [T (N), τx, τy, τz (N·m)], held between updates
        - solver_stats      # STATS_FIELDS: OSQP status, iterations, cost, max slack,
                            #   failures so far, 1 if this step fell back, model yaw (rad)
        - timing            # TIMING_FIELDS (s): QP solve wall time, OSQP run time, whole step

    Every ``mpc.period_s`` a discrete update solves one QP (cost Σ_k ‖χ_k − r_k‖²_Q + Σ_i
    ‖Δu_i‖²_R, terminal Q scaled by ``terminal_weight_scale``) and stores u and the plan; the
    outputs only read that state. A failed solve applies the previous plan's next increment
    (then holds u), counts the failure and never raises. The first u is hover.
    """

    def __init__(
        self,
        *,
        quadrotor: QuadrotorParams,
        lamp: LampParams,
        task: IlluminationTask,
        mpc: MpcParams,
    ) -> None:
        super().__init__()
        self._quad = quadrotor.validate()
        self._lamp = lamp.validate()
        self._task = task.validate()
        self._mpc = mpc.validate()
        P, M = int(mpc.prediction_horizon), int(mpc.control_horizon)
        self._P, self._M = P, M
        self._u_hover = quadrotor.hover_input()
        self._u_lo, self._u_hi = mpc.input_bounds(self._u_hover)
        self._times = mpc.period_s * np.arange(1, P + 1)
        weights = np.tile(np.asarray(mpc.state_weights, dtype=float), P)
        weights[-12:] *= mpc.terminal_weight_scale
        self._w = weights
        self._r = np.tile(np.asarray(mpc.input_rate_weights, dtype=float), M)
        self._models = ModelCache(
            quadrotor, mpc.period_s, P, M, np.radians(mpc.relinearize_yaw_step_deg)
        )
        # Every yaw model now (~1.5 ms each), so no control step pays for a Linearize.
        self._models.prebuild()
        self._hessians: dict[int, np.ndarray] = {}
        self._observer: Callable[[tuple, QpSolution], None] | None = None
        self._paper = paper_bounds(task, lamp) if mpc.mode == "paper" else None
        # Hard QP first (fast); the soft copy only when the hard one fails (see qp.py).
        self._qp = make_qp(mpc, soft=False)
        has_rows = CONSTRAINT_FAMILIES[mpc.mode] > 0
        self._qp_soft = make_qp(mpc, soft=True) if (has_rows and mpc.soft_constraints) else None
        self._state_in = self.DeclareVectorInputPort("state", 12)
        self._pose_in = self.DeclareVectorInputPort("vehicle_pose", 4)
        self._vel_in = self.DeclareVectorInputPort("vehicle_velocity", 4)
        self._u_index = u_index = self.DeclareDiscreteState(self._u_hover)
        self._plan_index = self.DeclareDiscreteState(4 * M)
        self._stats_index = stats_index = self.DeclareDiscreteState(len(STATS_FIELDS))
        self._timing_index = timing_index = self.DeclareDiscreteState(len(TIMING_FIELDS))
        self.DeclarePeriodicDiscreteUpdateEvent(mpc.period_s, 0.0, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._update)  # one step on demand (tests, bench)
        self.DeclareStateOutputPort("u", u_index)
        self.DeclareStateOutputPort("solver_stats", stats_index)
        self.DeclareStateOutputPort("timing", timing_index)

    @property
    def paper_bounds(self) -> PaperBounds | None:
        """The printed bounds in mode ``paper`` (``None`` otherwise)."""
        return self._paper

    def set_qp_observer(self, observer: Callable[[tuple, QpSolution], None] | None) -> None:
        """Diagnostics hook: ``observer(args, solution)`` after each hard QP solve, where
        ``args`` are the arguments of :meth:`CondensedQp.solve` (the benchmark replays them)."""
        self._observer = observer

    @property
    def input_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Absolute (u_lo, u_hi) the controller enforces."""
        return self._u_lo.copy(), self._u_hi.copy()

    def _hessian(self, key: int, theta: np.ndarray) -> np.ndarray:
        H = self._hessians.get(key)
        if H is None:
            H = theta.T @ (self._w[:, None] * theta) + np.diag(self._r)
            self._hessians[key] = H
        return H

    def _update(self, context: Context, discrete: DiscreteValues) -> EventStatus:
        start = time.perf_counter()
        x = np.asarray(self._state_in.Eval(context), dtype=float)
        pose = np.asarray(self._pose_in.Eval(context), dtype=float)
        vel = np.asarray(self._vel_in.Eval(context), dtype=float)
        u_prev = context.get_discrete_state(self._u_index).CopyToVector()
        plan = context.get_discrete_state(self._plan_index).CopyToVector()
        stats = context.get_discrete_state(self._stats_index)
        failures = stats.GetAtIndex(STATS_FIELDS.index("failures"))
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(pose)) and np.all(np.isfinite(vel))):
            # A bad measurement must not crash the flight: hold the input, count it.
            return self._record_fallback(discrete, stats, failures + 1.0, start)
        key = self._models.key(x[10])
        model = self._models.get(x[10])
        ref, vehicle_pos, headings = follow_reference(
            pose,
            vel,
            self._times,
            mpc=self._mpc,
            quad=self._quad,
            model_yaw_rad=model.yaw_rad,
            current_yaw_rad=x[10],
        )
        free = model.Phi @ x + model.G @ (u_prev - self._u_hover)
        f = model.Theta.T @ (self._w * (free - ref.ravel()))
        guess = np.concatenate([plan[4:], np.zeros(4)])
        tiles = self._M
        rows, ub = self._state_rows(model.Theta, free, guess, vehicle_pos, headings)
        args = (
            self._hessian(key, model.Theta),
            f,
            np.tile(self._u_lo - u_prev, tiles),
            np.tile(self._u_hi - u_prev, tiles),
            rows,
            ub,
            guess,
        )
        sol = self._qp.solve(*args)
        if self._observer is not None:
            self._observer(args, sol)
        softened = 0.0
        if not sol.success and self._qp_soft is not None:
            hard_time = sol.wall_time_s
            sol = self._qp_soft.solve(*args)
            sol.wall_time_s += hard_time
            softened = 1.0
        if sol.success:
            du, fallback = sol.du, 0.0
        else:
            du, fallback = guess, 1.0
            failures += 1.0
        u = np.clip(u_prev + du[:4], self._u_lo, self._u_hi)
        discrete.get_mutable_vector(self._u_index).SetFromVector(u)
        discrete.get_mutable_vector(self._plan_index).SetFromVector(du)
        slack = float(np.max(sol.slack)) if sol.success and sol.slack.size else 0.0
        discrete.get_mutable_vector(self._stats_index).SetFromVector(
            [
                sol.status,
                sol.iterations,
                sol.cost,
                slack,
                softened,
                failures,
                fallback,
                model.yaw_rad,
            ]
        )
        discrete.get_mutable_vector(self._timing_index).SetFromVector(
            [sol.wall_time_s, sol.osqp_run_time_s, time.perf_counter() - start]
        )
        return EventStatus.Succeeded()

    def _record_fallback(
        self, discrete: DiscreteValues, stats: object, failures: float, start: float
    ) -> EventStatus:
        """Keep the applied input and plan; mark the step as a counted fallback."""
        values = stats.CopyToVector()
        values[STATS_FIELDS.index("failures")] = failures
        values[STATS_FIELDS.index("fallback")] = 1.0
        discrete.get_mutable_vector(self._stats_index).SetFromVector(values)
        discrete.get_mutable_vector(self._timing_index).SetFromVector(
            [0.0, 0.0, time.perf_counter() - start]
        )
        return EventStatus.Succeeded()

    def _state_rows(self, theta, free, guess, vehicle_pos, headings):
        mode = self._mpc.mode
        if mode == "none":
            return None, None
        theta3 = theta.reshape(self._P, 12, -1)
        if mode == "paper":
            return paper_rows(theta3, free.reshape(self._P, 12), self._paper)
        margin = self._mpc.constraint_margin
        x_bar = (free + theta @ guess).reshape(self._P, 12)
        return exact_rows(
            theta3,
            x_bar,
            guess,
            vehicle_pos[:, :2],
            headings,
            intensity_cd=self._lamp.intensity_cd,
            min_lx=self._task.min_illuminance_lx * (1.0 + margin),
            max_distance_m=self._task.max_illumination_distance_m * (1.0 - margin),
            tilt_rad=self._lamp.mounting_tilt_rad,
        )
