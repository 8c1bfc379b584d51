"""Pacing a saved log for a live Meshcat: which sample to show at each wall-clock moment."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.viz.recording import frame_schedule


def paced_samples(
    time_s: np.ndarray,
    speed: float,
    fps: float,
    clock: Callable[[], float],
    sleep: Callable[[float], None],
) -> Iterator[int]:
    """Log sample indices to show now, at ``speed`` × real time and at most ``fps`` per wall
    second: each sample waits for its time; a late one is skipped, except the last."""
    if not (np.isfinite(speed) and speed > 0 and np.isfinite(fps) and fps > 0):
        raise ConfigError(f"speed and fps must be positive, got {speed}, {fps}")
    schedule = frame_schedule(time_s)  # every sample, unless that is too fast:
    if fps * speed < schedule.fps:
        schedule = frame_schedule(time_s, fps * speed)
    start = clock()
    for k, i in enumerate(schedule.sample_indices):
        due = start + (time_s[i] - time_s[0]) / speed
        late = clock() - due
        if late < 0:
            sleep(-late)
        elif late > 1.0 / fps and k < schedule.n_frames - 1:
            continue
        yield int(i)
