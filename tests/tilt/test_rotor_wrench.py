"""RotorWrench and allocation_matrix: hand-computed cases, symmetries, input checks."""

from __future__ import annotations

import numpy as np
import pytest

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.quaternion import skew
from tiltquad_drake.tilt.params import TiltQuadParams
from tiltquad_drake.tilt.systems.rotor_wrench import RotorWrench, allocation_matrix

P = TiltQuadParams()
CF, CM, L = P.thrust_coefficient, P.drag_coefficient, P.arm_length_m
U = np.array([1.0e5, 2.0e5, 3.0e5, 4.0e5])  # (rad/s)²


def system_wrench(u: np.ndarray, alpha: np.ndarray, params: TiltQuadParams = P) -> np.ndarray:
    system = RotorWrench(params)
    ctx = system.CreateDefaultContext()
    system.get_rotor_speed_squared_input_port().FixValue(ctx, u)
    system.get_tilt_angles_input_port().FixValue(ctx, alpha)
    return system.get_wrench_output_port().Eval(ctx)


def test_ports() -> None:
    system = RotorWrench()
    assert system.get_rotor_speed_squared_input_port().get_name() == "rotor_speed_squared"
    assert system.get_tilt_angles_input_port().get_name() == "tilt_angles"
    assert system.get_wrench_output_port().get_name() == "wrench"
    assert system.get_wrench_output_port().size() == 6


def test_zero_tilt_is_pure_downward_thrust_with_lever_and_drag_torques() -> None:
    u1, u2, u3, u4 = U
    expected = [
        0.0,
        0.0,
        -CF * (u1 + u2 + u3 + u4),  # thrust along −z of every rotor frame
        L * CF * (u4 - u2),  # rotors 2 (+y arm) and 4 (−y arm)
        L * CF * (u1 - u3),  # rotors 1 (+x arm) and 3 (−x arm)
        CM * (-u1 + u2 - u3 + u4),  # drag: 1, 3 and 2, 4 spin in opposite senses
    ]
    np.testing.assert_allclose(system_wrench(U, np.zeros(4)), expected, rtol=1e-15, atol=1e-15)


def test_tilt_pi_flips_thrust_up() -> None:
    u1, u2, u3, u4 = U
    expected = [0.0, 0.0, CF * U.sum(), -L * CF * (u4 - u2), -L * CF * (u1 - u3), 0.0]
    expected[5] = CM * (u1 - u2 + u3 - u4)
    np.testing.assert_allclose(system_wrench(U, np.full(4, np.pi)), expected, atol=1e-12)


def test_single_rotor_tilted_ninety_degrees_is_lateral() -> None:
    u = np.array([2.0e5, 0.0, 0.0, 0.0])
    w = system_wrench(u, np.array([np.pi / 2, 0.0, 0.0, 0.0]))
    # Rotor 1 (on the +x arm) pushes along +y: side force, drag torque along +y, yaw l·F.
    np.testing.assert_allclose(w, [0, CF * 2e5, 0, 0, CM * 2e5, L * CF * 2e5], atol=1e-12)


def test_system_equals_matrix_times_speeds() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        u = rng.uniform(-5e5, 5e5, 4)
        alpha = rng.uniform(-7.0, 7.0, 4)
        np.testing.assert_allclose(
            system_wrench(u, alpha), allocation_matrix(alpha, P) @ u, rtol=1e-13, atol=1e-12
        )
        # Only sin and cos enter: a full turn on any rotor changes nothing.
        np.testing.assert_allclose(
            allocation_matrix(alpha + 2 * np.pi * np.array([1, -1, 2, 0]), P),
            allocation_matrix(alpha, P),
            atol=1e-15,
        )


def test_equal_hover_speeds_give_pure_lift() -> None:
    u = np.full(4, P.hover_thrust_n / (4 * CF))
    np.testing.assert_allclose(
        system_wrench(u, np.full(4, np.pi)), P.hover_wrench(), rtol=1e-14, atol=1e-14
    )


def test_antisymmetric_tilt_gives_pure_yaw() -> None:
    delta = 0.2
    u = np.full(4, 1.5e5)
    w = system_wrench(u, np.pi + np.array([delta, -delta, delta, -delta]))
    np.testing.assert_allclose(w[[0, 1, 3, 4]], 0.0, atol=1e-12)
    np.testing.assert_allclose(w[2], 4 * CF * 1.5e5 * np.cos(delta), rtol=1e-14)
    np.testing.assert_allclose(w[5], -4 * L * CF * 1.5e5 * np.sin(delta), rtol=1e-14)


def test_opposite_rotors_are_half_turn_images() -> None:
    # Rotor 3 is rotor 1 turned by π about z (same spin), rotor 4 likewise of rotor 2.
    rz = np.diag([-1.0, -1.0, 1.0])
    for a in np.linspace(-np.pi, np.pi, 9):
        G = allocation_matrix(np.full(4, a), P)
        for i, j in ((0, 2), (1, 3)):
            np.testing.assert_allclose(G[0:3, j], rz @ G[0:3, i], atol=1e-18)
            np.testing.assert_allclose(G[3:6, j], rz @ G[3:6, i], atol=1e-18)


def test_rotors_1_and_3_are_rigid_body_consistent() -> None:
    # τ_i = r_i × f_i + κ f_i for rotors 1 and 3 with r = (±l, 0, 0), κ = c_m/c_f (drag torque
    # along the thrust axis). Rotors 2 and 4 are not, as printed in eq. (4): the sign of their
    # l c_f s_i yaw term disagrees with r × f (documented in RotorWrench). This records it.
    for a in np.linspace(-3.0, 3.0, 7):
        G = allocation_matrix(np.full(4, a), P)
        for i, r in ((0, [L, 0, 0]), (2, [-L, 0, 0])):
            f = G[0:3, i]
            np.testing.assert_allclose(G[3:6, i], skew(np.array(r)) @ f + CM / CF * f, atol=1e-18)
    G = allocation_matrix(np.full(4, np.pi / 2), P)  # cos α = 0: no drag in τ_z
    lever_yaw_rotor2 = (skew(np.array([0.0, L, 0.0])) @ G[0:3, 1])[2]
    assert lever_yaw_rotor2 == pytest.approx(L * CF)
    assert G[5, 1] == pytest.approx(-L * CF)  # the report's sign


def test_nan_inputs_raise_config_error() -> None:
    system = RotorWrench()
    ctx = system.CreateDefaultContext()
    system.get_rotor_speed_squared_input_port().FixValue(ctx, [1.0, np.nan, 1.0, 1.0])
    system.get_tilt_angles_input_port().FixValue(ctx, np.zeros(4))
    with pytest.raises(ConfigError, match="'rotor_speed_squared' is not finite"):
        system.get_wrench_output_port().Eval(ctx)
    system.get_rotor_speed_squared_input_port().FixValue(ctx, np.ones(4))
    system.get_tilt_angles_input_port().FixValue(ctx, [0.0, 0.0, np.inf, 0.0])
    with pytest.raises(ConfigError, match="'tilt_angles' is not finite"):
        system.get_wrench_output_port().Eval(ctx)


def test_wrong_sizes_are_rejected() -> None:
    system = RotorWrench()
    ctx = system.CreateDefaultContext()
    with pytest.raises(RuntimeError, match="tilt_angles"):
        system.get_tilt_angles_input_port().FixValue(ctx, np.zeros(3))
    with pytest.raises(ConfigError, match="alpha"):
        allocation_matrix(np.zeros(5), P)
