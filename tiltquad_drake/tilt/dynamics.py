"""Nominal rigid-body dynamics of the tilting quadrotor, shared by the plant and the NMPC.

State x (13) = [p (world, m), v (world, m/s), q = [w, x, y, z] (body→world), ω (body, rad/s)];
input u (6) = body force f (N) and body torque τ (N·m).

    ṗ = v
    m v̇ = R(q) f + m g + Δf
    q̇ = ½ q ⊗ [0, ω]
    J ω̇ = τ − ω × Jω

This is the physically correct form of the report's eq. (1). The report writes
m v̇ = −m[ω]× v + …, a Coriolis term that belongs to a velocity expressed in the rotating body
frame; with v in the inertial frame (as the report defines it) the term must not appear, and its
f must be rotated to the world frame by R(q). The report also writes +[Jω]× ω for the gyroscopic
term, which equals −ω × Jω: the same thing, kept here in the usual form.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.containers import namedview

from tiltquad_drake.core.quaternion import rotation_matrix

STATE_SIZE = 13
INPUT_SIZE = 6
POSITION = slice(0, 3)
VELOCITY = slice(3, 6)
QUATERNION = slice(6, 10)
ANGULAR_VELOCITY = slice(10, 13)
#: The 13 entries of x by name (ω written omega).
STATE_FIELDS = (
    "p_x", "p_y", "p_z",
    "v_x", "v_y", "v_z",
    "q_w", "q_x", "q_y", "q_z",
    "omega_x", "omega_y", "omega_z",
)  # fmt: skip


def _group(part: slice, doc: str) -> property:
    return property(
        lambda view: view[part], lambda view, value: view.__setitem__(part, value), doc=doc
    )


class TiltState(namedview("TiltStateFields", STATE_FIELDS)):
    """Named view of a 13-state x: one attribute per entry (``p_z``, ``q_w``, ``omega_x`` …, see
    :data:`STATE_FIELDS`) and one per group (``position``, ``velocity``, ``quaternion``,
    ``angular_velocity``).

    The view does not copy: reading gives the array's entries (a group is a NumPy view), writing
    writes the array. A log's ``state`` or ``reference`` (n × 13) is viewed transposed,
    ``TiltState(log["state"].T)``: each attribute is then a time series, a group 3 × n (4 × n).
    """

    position = _group(POSITION, "p (world, m).")
    velocity = _group(VELOCITY, "v (world, m/s).")
    quaternion = _group(QUATERNION, "q = [w, x, y, z] (body→world).")
    angular_velocity = _group(ANGULAR_VELOCITY, "ω (body, rad/s).")


def state_derivative(
    x: np.ndarray,
    u: np.ndarray,
    mass_kg: float,
    inertia: np.ndarray,
    inertia_inv: np.ndarray,
    gravity_m_s2: float,
    disturbance_force_n: np.ndarray | None = None,
    quaternion_stabilization: float = 0.0,
) -> np.ndarray:
    """Time derivative ẋ of the 13-state model.

    ``quaternion_stabilization`` λ (1/s) adds λ (1 − |q|²) q to q̇: zero on the unit sphere, it
    pulls the integrated quaternion back to unit norm (a Baumgarte-style correction), so
    integrator drift cannot accumulate over a long run.
    """
    q = x[QUATERNION]
    w = x[ANGULAR_VELOCITY]
    qw, qx, qy, qz = q
    wx, wy, wz = w
    accel = rotation_matrix(q) @ u[0:3] / mass_kg
    accel[2] -= gravity_m_s2
    if disturbance_force_n is not None:
        accel += disturbance_force_n / mass_kg
    qdot = 0.5 * np.array(
        [
            -qx * wx - qy * wy - qz * wz,
            qw * wx + qy * wz - qz * wy,
            qw * wy - qx * wz + qz * wx,
            qw * wz + qx * wy - qy * wx,
        ]
    )
    if quaternion_stabilization:
        qdot += quaternion_stabilization * (1.0 - q @ q) * q
    h = inertia @ w
    # ω × Jω written out: np.cross costs ~50 µs per call on 3-vectors here.
    gyro = np.array([wy * h[2] - wz * h[1], wz * h[0] - wx * h[2], wx * h[1] - wy * h[0]])
    wdot = inertia_inv @ (u[3:6] - gyro)
    f64 = np.float64
    dtype = float if x.dtype == f64 and u.dtype == f64 else np.result_type(x, u, float)
    out = np.empty(STATE_SIZE, dtype=dtype)  # object for AutoDiffXd
    out[POSITION] = x[VELOCITY]
    out[VELOCITY] = accel
    out[QUATERNION] = qdot
    out[ANGULAR_VELOCITY] = wdot
    return out


def hover_state(position_m: np.ndarray) -> np.ndarray:
    """The 13-state at rest at ``position_m`` with identity attitude."""
    x = np.zeros(STATE_SIZE)
    state = TiltState(x)
    state.position = position_m
    state.q_w = 1.0
    return x
