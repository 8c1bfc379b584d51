"""A saved illumination log played in a live Meshcat: road, car, drone, light cone, lit spot."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat

from tiltquad_drake.illumination.scene.animation import scene_settings
from tiltquad_drake.illumination.scene.parts import parts_for_log
from tiltquad_drake.viz.playback import paced_samples


def play_live(
    meshcat: Meshcat,
    signals: Mapping[str, np.ndarray],
    meta: Mapping[str, Any],
    *,
    speed: float = 1.0,
    fps: float = 30.0,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """Move drone, car, cone and spot through the log at ``speed`` × real time, ``fps``
    updates per wall second at most; return the number of frames shown."""
    settings = scene_settings(meta)
    parts = parts_for_log(meshcat, signals, settings)
    state, pose, ellipse = signals["state"], signals["vehicle_pose"], signals["lit_ellipse"]
    gamma, lux = np.ravel(signals["off_nadir_angle"]), np.ravel(signals["illuminance"])
    target = signals.get("illumination_target", pose[:, :3])
    shown = 0
    for i in paced_samples(signals["time"], speed, fps, clock, sleep):
        dim = bool(lux[i] < settings["min_illuminance_lx"])
        parts.show(state[i], pose[i], target[i], ellipse[i], float(gamma[i]), dim)
        meshcat.SetSimulationTime(float(signals["time"][i]))
        shown += 1
    return shown
