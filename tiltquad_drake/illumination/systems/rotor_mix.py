"""The paper's rotor mix, mapped to this project's ENU/FLU frames, and a ``RotorMixer`` system.

Paper (body x forward, y right, z down): T = bΣω², τx = bl(ω4² − ω2²), τy = bl(ω3² − ω1²),
τz = d(−ω1² + ω2² − ω3² + ω4²). Turning y and z over (FLU body, z up) flips τy and τz:

    T = b(ω1² + ω2² + ω3² + ω4²)      τx = b l (ω4² − ω2²)
    τy = b l (ω1² − ω3²)              τz = d (ω1² − ω2² + ω3² − ω4²)

so rotor 3 is at +x (front), 1 at −x, 4 at +y (left), 2 at −y; a rotor's drag pushes the body
opposite to its spin, so 1 and 3 spin about −z_body and 2 and 4 about +z_body.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from tiltquad_drake.core.validation import check_input_vector
from tiltquad_drake.illumination.params import QuadrotorParams

#: Spin direction of each rotor about +z_body implied by the yaw mix (see module docstring);
#: ω_G = Σ s_i ω_i = −ω1 + ω2 − ω3 + ω4, the paper's gyroscopic rotor speed.
SPIN_DIRECTIONS = np.array([-1.0, 1.0, -1.0, 1.0])


def mixing_matrix(params: QuadrotorParams) -> np.ndarray:
    """4×4 matrix M with [T, τx, τy, τz] = M [ω1², ω2², ω3², ω4²] (ENU/FLU)."""
    b, d, arm = params.thrust_coefficient_n_s2, params.drag_coefficient_n_m_s2, params.arm_length_m
    return np.array(
        [
            [b, b, b, b],
            [0.0, -b * arm, 0.0, b * arm],
            [b * arm, 0.0, -b * arm, 0.0],
            [d, -d, d, -d],
        ]
    )


def rotor_speeds_squared(params: QuadrotorParams, u: np.ndarray) -> np.ndarray:
    """ω_i² (rad²/s²) that produce the wrench u = [T, τx, τy, τz]; negative where infeasible."""
    return np.linalg.solve(mixing_matrix(params), np.asarray(u, dtype=float))


class RotorMixer(LeafSystem):
    """Rotor speeds → wrench with the paper's mixing matrix (ENU/FLU, see module docstring).

    .. pydrake_system::

        name: RotorMixer
        input_ports:
        - rotor_speeds
        output_ports:
        - u

    - ``rotor_speeds`` (4): [ω1, ω2, ω3, ω4] (rad/s), squared as given (the sign is ignored).
    - ``u`` (4): [T (N), τx, τy, τz (N·m)], the input of
      :class:`~tiltquad_drake.illumination.systems.plant.EulerQuadrotorPlant`.
    """

    def __init__(self, params: QuadrotorParams) -> None:
        super().__init__()
        self._mix = mixing_matrix(params.validate())
        self._speeds = self.DeclareVectorInputPort("rotor_speeds", 4)
        self.DeclareVectorOutputPort("u", 4, self._calc_u)

    def _calc_u(self, context: Context, output: BasicVector) -> None:
        w = check_input_vector("RotorMixer", "rotor_speeds", self._speeds.Eval(context), 4)
        output.SetFromVector(self._mix @ (w * w))
