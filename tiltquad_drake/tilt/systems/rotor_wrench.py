"""Forward allocation: rotor speeds and tilt angles to the body wrench (report eq. 4)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from tiltquad_drake.core.validation import check_input_vector, require_length
from tiltquad_drake.tilt.params import TiltQuadParams


def allocation_basis(params: TiltQuadParams) -> tuple[np.ndarray, np.ndarray]:
    """The two constant 6×4 matrices (A_c, A_s) with G_q(α) = A_c diag(cos α) + A_s diag(sin α).

    Rows are (f_x, f_y, f_z, τ_x, τ_y, τ_z), columns rotors 1–4, entries exactly those of the
    report's eq. (4): rotor i's thrust c_f u_ω,i points along −z of its frame at α_i = 0, rotors
    1–4 sit on the +x, +y, −x, −y arms, and rotors 1, 3 and 2, 4 spin in opposite senses
    (drag torque ∓c_m u_ω,i along the thrust axis).
    """
    cf = float(params.thrust_coefficient)
    cm = float(params.drag_coefficient)
    lcf = float(params.arm_length_m) * cf
    a_c = np.array(
        [
            [0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0],
            [-cf, -cf, -cf, -cf],
            [0.0, -lcf, 0.0, lcf],
            [lcf, 0.0, -lcf, 0.0],
            [-cm, cm, -cm, cm],
        ]
    )
    a_s = np.array(
        [
            [0.0, -cf, 0.0, cf],
            [cf, 0.0, -cf, 0.0],
            [0.0, 0.0, 0.0, 0.0],
            [0.0, -cm, 0.0, cm],
            [cm, 0.0, -cm, 0.0],
            [lcf, -lcf, lcf, -lcf],
        ]
    )
    return a_c, a_s


def allocation_matrix(alpha: np.ndarray, params: TiltQuadParams) -> np.ndarray:
    """G_q(α) (6×4) of eq. (4): wrench [f (N); τ (N·m)] = G_q(α) u_ω, α the tilt angles (rad).

    u_ω,i = |ω_r,i| ω_r,i in (rad/s)².
    """
    alpha = require_length("alpha", alpha, 4)
    a_c, a_s = allocation_basis(params)
    return a_c * np.cos(alpha) + a_s * np.sin(alpha)


class RotorWrench(LeafSystem):
    """Body wrench produced by the four tilting rotors, the report's eq. (4).

    .. pydrake_system::

        name: RotorWrench
        input_ports:
        - rotor_speed_squared
        - tilt_angles
        output_ports:
        - wrench

    - ``rotor_speed_squared`` (4): u_ω,i = |ω_r,i| ω_r,i, (rad/s)²; negative means reversed.
    - ``tilt_angles`` (4): α_i, rad; any real value (only sin and cos are used).
    - ``wrench`` (6): body force (N) and torque (N·m), G_q(α) u_ω, see :func:`allocation_matrix`.

    The report's eq. (4) is used as printed, which is consistent with its inverse eq. (16). Note
    that it is not exactly the wrench of a rigid layout: for rotors 2 and 4 the sign of the
    lateral force in f_x and of its lever-arm yaw term l c_f s_i disagree with r_i × f_i (with
    the +y and −y arm positions that the τ_x row implies, r × f gives +l c_f s_2 and +l c_f s_4
    in τ_z, the matrix has −). It only matters when those rotors tilt away from ±π, and the
    model is kept for fidelity to the report and its reference code.

    NaN or infinite inputs raise :class:`~tiltquad_drake.core.errors.ConfigError` naming the port.
    """

    def __init__(self, params: TiltQuadParams | None = None) -> None:
        super().__init__()
        self._params = (params if params is not None else TiltQuadParams()).validate()
        self._a_c, self._a_s = allocation_basis(self._params)
        self._speed_port = self.DeclareVectorInputPort("rotor_speed_squared", 4)
        self._tilt_port = self.DeclareVectorInputPort("tilt_angles", 4)
        self._wrench_port = self.DeclareVectorOutputPort("wrench", 6, self._calc_wrench)

    def get_rotor_speed_squared_input_port(self):
        """Input ``rotor_speed_squared`` (4), (rad/s)²."""
        return self._speed_port

    def get_tilt_angles_input_port(self):
        """Input ``tilt_angles`` (4), rad."""
        return self._tilt_port

    def get_wrench_output_port(self):
        """Output ``wrench`` (6): body force (N), body torque (N·m)."""
        return self._wrench_port

    def _calc_wrench(self, context: Context, output: BasicVector) -> None:
        u = check_input_vector(
            "RotorWrench", "rotor_speed_squared", self._speed_port.Eval(context), 4
        )
        alpha = check_input_vector("RotorWrench", "tilt_angles", self._tilt_port.Eval(context), 4)
        output.SetFromVector(self._a_c @ (np.cos(alpha) * u) + self._a_s @ (np.sin(alpha) * u))
