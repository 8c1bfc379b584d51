"""Generic Meshcat recording: a frame schedule, sequences of poses and visibilities, HTML export.

Any scene (the room flight, the illumination scenario) records the same way::

    schedule = frame_schedule(times_s, fps=None)          # one frame per sample by default
    start_recording(meshcat, schedule)
    record_transforms(meshcat, schedule, {"/drone": poses})  # one pose per frame
    record_visibility(meshcat, schedule, "/drone/alert", flags)
    finish_recording(meshcat)
    write_static_html(meshcat, "replay.html")

Frames are written at the *middle* of their frame interval, t = (k + ½)/fps: Meshcat maps a
recording time to ``floor(t · fps)``, and k/fps · fps can round to k − 1 in floating point, which
would silently merge two samples into one frame.

Colours: Meshcat's ``SetProperty(path, "color", …, t)`` records a ``.color`` track that the
StaticHtml player cannot bind (Drake's GitHub issue #20879, reproduced on pydrake 1.51.1: the
browser logs "THREE.PropertyBinding: Trying to update property for track: undefined.color but it
wasn't found" and the colour never changes). Animated colour is therefore done by switching
``visible`` between pre-built variants (:func:`record_visibility`); ``visible`` tracks play
correctly.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams
from pydrake.math import RigidTransform

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.io import write_text_atomic

#: The tag every HTML file this package writes carries in its ``<head>``: how ``replay --html``
#: tells a file it may replace from a user's (:func:`~tiltquad_drake.core.output.
#: check_output_file`).
GENERATOR_TAG = '<meta name="generator" content="tiltquad-drake replay">'


@dataclasses.dataclass(frozen=True)
class RecordingSummary:
    """What a scene recorded: frames, rate (1/s), length (s), the collision shown (a vehicle's
    own record, or None) and the HTML path written (None when no HTML was asked for)."""

    n_frames: int
    fps: float
    duration_s: float
    collision: Any = None
    html_path: str | None = None


def make_meshcat(port: int | None = None, host: str = "localhost") -> Meshcat:
    """A Meshcat server bound to ``host`` (loopback by default; Drake's default is every
    interface) on ``port`` (None: the first free port from 7000)."""
    return Meshcat(MeshcatParams(host=host, port=port))


@dataclasses.dataclass(frozen=True)
class FrameSchedule:
    """Which log sample each animation frame shows.

    ``fps`` (frames/s) is the playback rate; frame k shows sample ``sample_indices[k]``, the one
    nearest to t0 + k/fps, where t0 = ``start_time_s`` is the log's first time (s).
    """

    fps: float
    start_time_s: float
    sample_indices: np.ndarray

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.sample_indices.size)

    @property
    def duration_s(self) -> float:
        """Time of the last frame from the first (s): the animation's length."""
        return (self.n_frames - 1) / self.fps

    def recording_time(self, frame: int) -> float:
        """The ``time_in_recording`` (s) that Meshcat files under ``frame`` without rounding."""
        return (frame + 0.5) / self.fps

    def frame_of_time(self, time_s: float) -> int:
        """The frame showing log time ``time_s`` (s), clamped to the schedule."""
        k = int(np.floor((time_s - self.start_time_s) * self.fps + 0.5))
        return min(max(k, 0), self.n_frames - 1)


def frame_schedule(times_s: np.ndarray, fps: float | None = None) -> FrameSchedule:
    """Frames for a log sampled at ``times_s`` (s, increasing).

    ``fps`` None gives one frame per sample at the log's rate (1 / median step); a lower ``fps``
    decimates to the nearest sample of each frame time. A higher one repeats samples.
    """
    t = np.asarray(times_s, dtype=float)
    if t.ndim != 1 or t.size == 0 or np.any(np.diff(t) <= 0):
        raise ConfigError("times_s must be a non-empty increasing 1-D array")
    if fps is None:
        fps = 1.0 / float(np.median(np.diff(t))) if t.size > 1 else 1.0
        fps = float(np.round(fps, 6))
    if not np.isfinite(fps) or fps <= 0:
        raise ConfigError(f"fps must be a positive frame rate (1/s), got {fps}")
    n = int(np.floor((t[-1] - t[0]) * fps + 1e-6)) + 1
    wanted = t[0] + np.arange(n) / fps
    right = np.clip(np.searchsorted(t, wanted), 1, max(t.size - 1, 1))
    left = right - 1
    if t.size == 1:
        idx = np.zeros(n, dtype=int)
    else:
        idx = np.where(np.abs(t[left] - wanted) <= np.abs(t[right] - wanted), left, right)
    return FrameSchedule(float(fps), float(t[0]), idx.astype(int))


def start_recording(meshcat: Meshcat, schedule: FrameSchedule) -> None:
    """Drop any earlier recording and record at ``schedule.fps`` without live updates."""
    meshcat.DeleteRecording()
    meshcat.StartRecording(frames_per_second=schedule.fps, set_visualizations_while_recording=False)


def record_transforms(
    meshcat: Meshcat, schedule: FrameSchedule, poses: Mapping[str, Sequence[RigidTransform]]
) -> None:
    """Record, for each path, one pose (relative to its parent) per frame."""
    for path, seq in poses.items():
        if len(seq) != schedule.n_frames:
            raise ConfigError(f"{path}: {len(seq)} poses for {schedule.n_frames} frames")
        for k, X in enumerate(seq):
            meshcat.SetTransform(path, X, schedule.recording_time(k))


def record_visibility(
    meshcat: Meshcat, schedule: FrameSchedule, path: str, visible: Sequence[bool] | np.ndarray
) -> int:
    """Record ``path``'s visibility per frame (keys only at frame 0 and at changes, as the
    player holds boolean keys); return the number of keys written."""
    flags = np.asarray(visible, dtype=bool)
    if flags.shape != (schedule.n_frames,):
        raise ConfigError(f"{path}: {flags.shape} visibility flags for {schedule.n_frames} frames")
    keys = np.flatnonzero(np.concatenate([[True], flags[1:] != flags[:-1]]))
    for k in keys:
        meshcat.SetProperty(path, "visible", bool(flags[k]), schedule.recording_time(int(k)))
    return int(keys.size)


def finish_recording(meshcat: Meshcat, *, loop: bool = False) -> None:
    """Stop recording and send the animation to the viewer (and so into StaticHtml).

    ``loop`` False plays once and holds the last frame.
    """
    meshcat.StopRecording()
    animation = meshcat.get_mutable_recording()
    animation.set_clamp_when_finished(True)
    animation.set_repetitions(1_000_000 if loop else 1)
    meshcat.PublishRecording()


def write_static_html(meshcat: Meshcat, path: str | os.PathLike[str], extra_html: str = "") -> str:
    """Write ``meshcat.StaticHtml()`` atomically to ``path`` (offline, self-contained).

    ``extra_html`` (e.g. :func:`tiltquad_drake.viz.hud.hud_html`) goes before ``</body>``;
    :data:`GENERATOR_TAG` opens the ``<head>``. Returns the path as a string.
    """
    html = meshcat.StaticHtml()
    head = html.find("<head>")
    at = head + len("<head>") if head >= 0 else 0
    html = html[:at] + "\n  " + GENERATOR_TAG + html[at:]
    if extra_html:
        cut = html.rfind("</body>")
        html = html[:cut] + extra_html + html[cut:] if cut >= 0 else html + extra_html
    write_text_atomic(path, html)
    return os.fspath(path)
