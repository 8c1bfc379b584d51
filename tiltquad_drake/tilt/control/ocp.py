"""The NMPC's optimal-control problem as math: weights, targets, bounds, cost, warm start.

Shared by every back end so that SNOPT, IPOPT and the RTI scheme solve the same problem.
Decision variables (multiple shooting): inputs u_0..u_{N−1} (6 each) and states x_1..x_N
(13 each); x_0 is the measured state. Dynamics: x_{k+1} = RK4(x_k, u_k, Ts), one step per
interval. Position bounds apply to x_1..x_N.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from tiltquad_drake.tilt.control.config import NmpcConfig
from tiltquad_drake.tilt.control.model import NU, NX, PredictionModel
from tiltquad_drake.tilt.params import TiltQuadParams


@dataclasses.dataclass(frozen=True)
class OcpData:
    """Everything numeric about the OCP, fixed for a run."""

    horizon: int
    step_s: float
    model: PredictionModel
    state_weight: np.ndarray  # diag Q (13)
    input_weight: np.ndarray  # diag R (6)
    rate_weight: np.ndarray  # diag Rd (6)
    input_target: np.ndarray  # u_target (6)
    position_lower_m: np.ndarray
    position_upper_m: np.ndarray

    @classmethod
    def from_config(cls, config: NmpcConfig, params: TiltQuadParams) -> OcpData:
        Q, R, Rd = config.quadratic_weights()
        target = params.hover_wrench() if config.input_target == "hover" else np.zeros(NU)
        return cls(
            horizon=config.horizon,
            step_s=config.sample_period_s,
            model=PredictionModel.from_params(params, config.quaternion_stabilization),
            state_weight=Q,
            input_weight=R,
            rate_weight=Rd,
            input_target=target,
            position_lower_m=np.asarray(config.position_lower_m, float),
            position_upper_m=np.asarray(config.position_upper_m, float),
        )


def align_reference_quaternions(references: np.ndarray, q_current: np.ndarray) -> np.ndarray:
    """Flip each reference quaternion to the hemisphere of ``q_current``.

    q and −q are the same attitude; without this a reference on the far hemisphere would
    ask the controller for a full turn. Returns a copy of ``references`` (N, 13).
    """
    refs = np.array(references, dtype=float)
    flip = refs[:, 6:10] @ q_current < 0.0
    refs[flip, 6:10] *= -1.0
    return refs


def evaluate_cost(
    data: OcpData,
    states: np.ndarray,
    inputs: np.ndarray,
    references: np.ndarray,
    previous_input: np.ndarray,
) -> float:
    """J of :class:`~tiltquad_drake.tilt.control.config.NmpcConfig` for a plan (states x_0..x_N)."""
    e = states[1:] - references
    du = np.diff(np.vstack([previous_input, inputs]), axis=0)
    eu = inputs - data.input_target
    return float(
        np.sum(e * e * data.state_weight)
        + np.sum(eu * eu * data.input_weight)
        + np.sum(du * du * data.rate_weight)
    )


def shift_plan(inputs: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Warm start for the next step: drop the first interval, repeat the last one."""
    u = np.vstack([inputs[1:], inputs[-1:]])
    x = np.vstack([states[1:], states[-1:]])
    return u, x


def initial_plan(data: OcpData, x0: np.ndarray, u0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A plan that holds ``u0`` and the state ``x0`` over the horizon (first warm start)."""
    inputs = np.tile(np.asarray(u0, float), (data.horizon, 1))
    states = np.tile(np.asarray(x0, float), (data.horizon + 1, 1))
    assert inputs.shape == (data.horizon, NU) and states.shape[1] == NX
    return inputs, states
