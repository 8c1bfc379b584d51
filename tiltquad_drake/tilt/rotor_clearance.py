"""Clearance of the rotor discs themselves, at the tilt each rotor had, from a run's log.

The ``physical`` collision shape is a fixed cylinder whose height covers rotor tilts up to 25°
from hover (docs/corrections.md, R9); in short force bursts the rotors tilt further and a disc
can reach beyond it vertically. This module measures what the shape bounds: every rotor disc
(radius ρ, at l·e_i on its arm, tilted by the logged α_i, with the body's attitude) sampled on
rings and its centre, its signed distance to every obstacle of the room.
"""

from __future__ import annotations

import numpy as np

from tiltquad_drake.tilt.room import DEFAULT_ROOM, Room
from tiltquad_drake.viz.drone_model import body_pose, rotor_transforms

#: Points per ring and ring radii (fractions of ρ) that sample each disc: the nearest point of a
#: flat disc to a box lies on its rim, or inside it where the box faces the disc.
RIM_POINTS = 72
RINGS = (1.0, 0.75, 0.5, 0.25)


def disc_points(rotor_radius_m: float) -> np.ndarray:
    """Sample points (M, 3) of a disc of ``rotor_radius_m`` in its rotor frame (plane z = 0)."""
    phi = np.linspace(0.0, 2.0 * np.pi, RIM_POINTS, endpoint=False)
    rings = [np.stack([s * np.cos(phi), s * np.sin(phi), 0.0 * phi], axis=1) for s in RINGS]
    return rotor_radius_m * np.vstack([*rings, np.zeros((1, 3))])


def rotor_disc_clearance(
    state: np.ndarray,
    tilt_angles_rad: np.ndarray,
    *,
    arm_length_m: float,
    rotor_radius_m: float,
    room: Room = DEFAULT_ROOM,
) -> tuple[np.ndarray, np.ndarray]:
    """Per sample (T states of 13, T × 4 tilt angles): the smallest signed distance (m) of any
    rotor disc to any obstacle, and the index of that obstacle in ``room.obstacle_names``."""
    state = np.atleast_2d(np.asarray(state, float))
    tilt = np.atleast_2d(np.asarray(tilt_angles_rad, float))
    if state.shape[0] != tilt.shape[0] or state.shape[1] < 10 or tilt.shape[1] != 4:
        raise ValueError(
            f"state (T, 13) and tilt_angles_rad (T, 4) must match, got {state.shape}, {tilt.shape}"
        )
    disc = disc_points(rotor_radius_m)
    points = np.empty((state.shape[0], 4 * disc.shape[0], 3))
    for k in range(state.shape[0]):
        X_WB = body_pose(state[k])
        for i, X_BR in enumerate(rotor_transforms(tilt[k], arm_length_m)):
            X_WR = X_WB.multiply(X_BR)
            rows = slice(i * disc.shape[0], (i + 1) * disc.shape[0])
            points[k, rows] = disc @ X_WR.rotation().matrix().T + X_WR.translation()
    per_obstacle = room.distances(points).min(axis=1)  # (T, obstacles)
    return per_obstacle.min(axis=1), per_obstacle.argmin(axis=1)
