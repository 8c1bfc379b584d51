"""Test helper, independent of ``tiltquad_drake.illumination.beam``: the rays on a lamp cone's
boundary for a logged attitude, from Drake's roll-pitch-yaw rotation of the body beam axis."""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RollPitchYaw


def cone_boundary_rays(state: np.ndarray, tilt_rad: float, half_angle_rad: float, n: int):
    """Unit rays (n, 3), world frame, on the boundary of the cone of half-angle
    ``half_angle_rad`` about the beam axis, which is tilted ``tilt_rad`` forward in the body
    of the 12-state ``state`` ([x, ẋ, y, ẏ, z, ż, φ, φ̇, θ, θ̇, ψ, ψ̇])."""
    R = RollPitchYaw(state[6], state[8], state[10]).ToRotationMatrix().matrix()
    axis = R @ np.array([math.sin(tilt_rad), 0.0, -math.cos(tilt_rad)])
    u = np.cross(axis, [0.3, 0.5, 0.8])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    phase = np.linspace(0.0, 2 * math.pi, n)
    return math.cos(half_angle_rad) * axis + math.sin(half_angle_rad) * (
        np.cos(phase)[:, None] * u + np.sin(phase)[:, None] * v
    )
