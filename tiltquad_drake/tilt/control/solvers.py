"""The interface every NMPC back end implements, and the factory that picks one by name.

Three layers (as in rpg_mpc): the OCP's math (:mod:`.ocp`), a back end that solves it
(:mod:`.nlp_solver` for SNOPT/IPOPT, :mod:`.rti_solver` for the real-time iteration), and the
LeafSystem (:mod:`.nmpc`) that decides when to solve and what to do when a solve fails. The
LeafSystem sees only :class:`OcpSolver` and :class:`SolveResult`.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np

from tiltquad_drake.tilt.control.config import NmpcConfig
from tiltquad_drake.tilt.params import TiltQuadParams

# Status codes carried on the NMPC's ``solver_stats`` port.
STATUS_SUCCESS = 0
STATUS_FAILED = 1  # solver reported failure or infeasibility
STATUS_TIME_LIMIT = 2  # exceeded NmpcConfig.time_limit_s
STATUS_EXCEPTION = 3  # the back end raised; caught by the controller
STATUS_FALLBACK = 4  # controller applied the previous plan / hover instead


@dataclasses.dataclass
class SolveResult:
    """One solve: the plan and what it cost.

    ``inputs`` (N, 6) are u_0..u_{N−1}; ``states`` (N+1, 13) are x_0..x_N of the plan.
    """

    success: bool
    status: int
    inputs: np.ndarray
    states: np.ndarray
    cost: float
    iterations: int
    solve_time_s: float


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
        Must not raise for a numerical failure: report it in the result.
        """
        ...


def make_solver(config: NmpcConfig, params: TiltQuadParams) -> OcpSolver:
    """Build the back end named by ``config.solver``; the program is built here, once."""
    if config.solver in ("snopt", "ipopt"):
        from tiltquad_drake.tilt.control.nlp_solver import NlpSolver

        return NlpSolver(config, params)
    if config.solver == "rti":
        from tiltquad_drake.tilt.control.rti_solver import RtiSolver

        return RtiSolver(config, params)
    raise ValueError(f"solver must be one of snopt, ipopt, rti; got {config.solver!r}")
