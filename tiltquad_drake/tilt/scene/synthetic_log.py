"""A short made-up tilting-quadrotor flight in the log.npz format, for viewer tests and demos.

Independent of the controller: the drone glides from (2, 2, 1.5) down towards wall 2 and back
(so the near-surface flag switches on, then off), yawing and rolling a little while its rotors
sweep about the hover tilt π. With ``collide`` the flight ends in wall 1 and ``meta`` records
the collision as the run's monitor would.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from tiltquad_drake.core.io import write_npz_atomic
from tiltquad_drake.core.log_format import pack_meta
from tiltquad_drake.core.quaternion import quat_from_axis_angle, quat_multiply
from tiltquad_drake.tilt.contract import LOG_SIGNALS as TILT_SIGNALS
from tiltquad_drake.tilt.room import DEFAULT_ROOM, Room


def synthetic_tilt_log(
    duration_s: float = 3.0,
    dt_s: float = 0.025,
    *,
    collide: bool = False,
    room: Room = DEFAULT_ROOM,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Signals (every key of :data:`~tiltquad_drake.tilt.contract.LOG_SIGNALS` plus ``time``) and
    meta of a made-up flight."""
    n = int(round(duration_s / dt_s)) + 1
    t = np.arange(n) * dt_s
    s = t / t[-1]
    start, end = np.array([2.0, 2.0, 1.5]), np.array([2.6, 2.45, 0.6])
    blend = np.sin(np.pi * s) ** 2  # there and back: the near flag switches on, then off
    if collide:
        end = np.array([1.5, 3.2, 1.2])  # through wall 1 (y = 3)
        blend = 3 * s**2 - 2 * s**3
    p = start + (end - start) * blend[:, None]
    p[:, 2] += 0.15 * np.sin(np.pi * s)
    v = np.gradient(p, dt_s, axis=0)
    q = np.array(
        [
            quat_multiply(
                quat_from_axis_angle([0, 0, 1], 0.6 * si),
                quat_from_axis_angle([1, 0, 0], 0.25 * np.sin(2 * np.pi * si)),
            )
            for si in s
        ]
    )
    omega = np.zeros((n, 3))
    omega[:, 0] = 0.25 * 2 * np.pi / t[-1] * np.cos(2 * np.pi * s)
    state = np.hstack([p, v, q, omega])
    reference = state.copy()
    reference[:, 0:3] += 0.03 * np.sin(3 * np.pi * s)[:, None]
    reference[:, 6:10] = [1.0, 0.0, 0.0, 0.0]
    phase = np.arange(4) * np.pi / 2
    tilt = np.pi - 0.4 * np.sin(2 * np.pi * s[:, None] + phase)
    clearance, _ = room.cylinder_clearances(p)
    near = np.asarray(room.near_surface(p), dtype=float)
    tip, _ = room.cylinder_clearances(p, 0.59, 0.05)
    signals = {
        "time": t,
        "state": state,
        "reference": reference,
        "tilt_angles": tilt,
        "safety": np.column_stack([clearance, near, tip]),
        "solver_stats": np.column_stack([np.zeros(n), np.zeros(n), np.ones(n), 3 * np.ones(n)]),
    }
    for key, width in TILT_SIGNALS.items():
        signals.setdefault(key, np.zeros((n, width)))
    collision = None
    hits = np.flatnonzero(clearance <= 0.0)
    if collide and hits.size:
        k = int(hits[0])
        signals = {key: value[: k + 1] for key, value in signals.items()}
        collision = {"time": float(t[k]), "obstacle": room.cylinder_clearance(p[k]).obstacle}
    meta = {
        "name": "synthetic",
        "kind": "tilt",
        "seed": 0,
        "solver": "none",
        "duration_s": float(signals["time"][-1]),
        "waypoints": [start.tolist(), end.tolist()],
        "arm_length_m": 0.45,
        "rotor_radius_m": 0.14,
        "collision": collision,
    }
    return signals, meta


def write_synthetic_log(path: str | os.PathLike[str], **options: Any) -> str:
    """Write :func:`synthetic_tilt_log` as a log.npz at ``path``; return the path."""
    signals, meta = synthetic_tilt_log(**options)
    write_npz_atomic(path, {**signals, "meta": pack_meta(meta)})
    return os.fspath(path)
