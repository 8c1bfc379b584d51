"""What every NMPC back end implements: :class:`OcpSolver`, its :class:`SolveResult`, the codes.

Three layers (as in rpg_mpc): the OCP's math (:mod:`.ocp`), a back end that solves it
(:mod:`.nlp_solver` for SNOPT/IPOPT, :mod:`.rti_solver` for the real-time iteration), and the
LeafSystem (:mod:`.nmpc`) that decides when to solve and what to do when a solve fails. The
LeafSystem sees only this module; :mod:`.factory` builds a back end by name. This module imports
no back end, so the back ends can import it.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np

from tiltquad_drake.core.solve_guard import Outcome

# Status codes carried on the NMPC's ``solver_stats`` port. A back end reports only the first
# two; the controller (:class:`~.nmpc.TiltQuadNmpc`) decides the others.
STATUS_SUCCESS = int(Outcome.SUCCESS)
STATUS_FAILED = int(Outcome.FAILED)  # solver reported failure, or its input was not finite
STATUS_TIME_LIMIT = int(Outcome.TIME_LIMIT)  # the solve took longer than NmpcConfig.time_limit_s
STATUS_EXCEPTION = int(Outcome.EXCEPTION)  # the back end raised; caught by the controller
STATUS_FALLBACK = int(Outcome.INVALID_INPUT)  # measured state or references not finite


SLACK_TOL_M = 1e-5
"""An obstacle slack above this (m) counts as nonzero (the NLP back ends solve to ~1e-6)."""

# Status of one obstacle row on the ``obstacle_constraints`` port.
ROW_INACTIVE = 0  # not in the problem: farther than the activation distance
ROW_ENTERED = 1  # in the problem, not binding
ROW_BINDING = 2  # binding at the solution (residual below 1e-6 m), slack zero
ROW_SLACK = 3  # violated by a nonzero slack


@dataclasses.dataclass
class ObstacleRows:
    """The obstacle rows of one solve, stage-major (N stages × K rows).

    Row (k, j) reads ``normal[k, j]`` · p_{k+1} ≥ ``lower[k, j]`` where ``active[k, j]``;
    ``obstacle[k, j]`` indexes ``Room.obstacle_names``, ``distance[k, j]`` is the shape's
    clearance at the linearisation point and ``nearest[k, j]`` the obstacle's point nearest to
    it (m). After a solve ``slack`` (m) and ``status`` (``ROW_*``) describe the plan.
    """

    normal: np.ndarray
    lower: np.ndarray
    active: np.ndarray
    obstacle: np.ndarray
    distance: np.ndarray
    nearest: np.ndarray
    slack: np.ndarray
    status: np.ndarray

    @classmethod
    def empty(cls, stages: int, rows: int) -> ObstacleRows:
        n, k = stages, rows
        return cls(
            np.zeros((n, k, 3)),
            np.full((n, k), -np.inf),
            np.zeros((n, k), dtype=np.bool_),
            np.zeros((n, k), dtype=np.int64),
            np.full((n, k), np.inf),
            np.zeros((n, k, 3)),
            np.zeros((n, k)),
            np.zeros((n, k), dtype=np.int64),
        )

    def copy(self) -> ObstacleRows:
        return ObstacleRows(*(np.array(getattr(self, f.name)) for f in dataclasses.fields(self)))

    @property
    def max_slack_m(self) -> float:
        """The largest slack of the plan (m)."""
        return float(self.slack.max()) if self.slack.size else 0.0


@dataclasses.dataclass
class SolveResult:
    """One solve: the plan, its cost and the back end's numerical status.

    ``inputs`` (N, 6) are u_0..u_{N−1}; ``states`` (N+1, 13) are x_0..x_N of the plan.
    ``status`` is ``STATUS_SUCCESS`` or ``STATUS_FAILED``. The wall time of the solve is
    measured by the controller, not reported here. ``obstacles`` are the obstacle rows the
    solve used with the plan's slacks (None when the OCP has none); ``cost`` includes the slack
    penalty.
    """

    success: bool
    status: int
    inputs: np.ndarray
    states: np.ndarray
    cost: float
    iterations: int
    obstacles: ObstacleRows | None = None


class OcpSolver(Protocol):
    """Solves the NMPC's OCP for one control step."""

    def solve(
        self,
        x0: np.ndarray,
        references: np.ndarray,
        previous_input: np.ndarray,
        warm_inputs: np.ndarray,
        warm_states: np.ndarray,
    ) -> SolveResult:
        """Solve from state ``x0`` (13) for ``references`` (N, 13) at t+Ts..t+N·Ts.

        ``previous_input`` (6) is u_{−1} of the rate term; ``warm_inputs`` (N, 6) and
        ``warm_states`` (N+1, 13) are the initial guess (the previous plan shifted by one step).
        A numerical failure is reported in the result (``success`` False); an exception may
        propagate: the controller catches it, and also applies the time limit.
        """
        ...
