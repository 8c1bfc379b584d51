"""A saved tilting-quadrotor log played in a live Meshcat: room, drone, trail, collision."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat

from tiltquad_drake.tilt.config.room import room_from_meta
from tiltquad_drake.tilt.room import Room
from tiltquad_drake.tilt.scene.animation import drone_look_from_meta, find_collision
from tiltquad_drake.tilt.scene.layout import TiltQuadScene
from tiltquad_drake.viz.drone_model import body_pose
from tiltquad_drake.viz.playback import paced_samples


def play_live(
    meshcat: Meshcat,
    signals: Mapping[str, np.ndarray],
    meta: Mapping[str, Any],
    room: Room | None = None,
    *,
    speed: float = 1.0,
    fps: float = 30.0,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """Move the drone through the log at ``speed`` × real time, ``fps`` updates per wall
    second at most (a frame is skipped when late); return the number of frames shown.
    ``room``: the log's own (``meta["room"]``) when None."""
    room = room_from_meta(meta).geometry() if room is None else room
    scene = TiltQuadScene(meshcat, room, look=drone_look_from_meta(meta))
    reference = signals.get("reference")
    scene.build(None if reference is None else reference[:, 0:3], None)
    collision = find_collision(signals, meta, room)
    if collision is not None:
        scene.add_collision(collision.point_m, collision.obstacle)
    time_s, state = signals["time"], signals["state"]
    estimate = signals.get("estimated_state")  # an ekf run: the estimated pose as a ghost
    if estimate is not None:
        scene.add_ghost()
    shown = 0
    for i in paced_samples(time_s, speed, fps, clock, sleep):
        scene.show(body_pose(state[i]), signals["tilt_angles"][i], signals["safety"][i, 1] > 0.5)
        if estimate is not None:
            scene.show_ghost(body_pose(estimate[i]), signals["tilt_angles"][i])
        scene.set_trail(state[: i + 1 : 4, 0:3])
        if collision is not None and i >= collision.index:
            scene.show_collision(True)
        meshcat.SetSimulationTime(float(time_s[i]))
        shown += 1
    return shown
