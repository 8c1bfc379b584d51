"""The NMPC's plan in the replay: the predicted positions and the obstacle rows that bind.

Drawn from a log with the obstacle rows on (``predicted_positions``, ``obstacle_constraints``;
``docs/formats.md``), under ``prefix`` (default ``/tiltquad``):

=====================================  ========================================================
``prediction/seg_k``                   the polyline p_0..p_N of the plan, one segment per
                                       interval (blue): a unit cylinder moved, turned and
                                       stretched each frame (Meshcat records a ``scale``
                                       property; it cannot redraw a line's vertices)
``prediction/stage_k``                 a bead at each predicted position p_k
``constraints/row_j/{binding,slack}``  for each of the K rows per stage, the obstacle's point
                                       nearest the first stage at which that row binds: orange
                                       while it binds with zero slack, red while its slack is
                                       nonzero, hidden while no stage binds it
=====================================  ========================================================

Frame k shows the plan solved at the time of its sample: a log sample holds the plan of the
update before it (the loggers publish before the update at the same time), so frame k reads
sample k + 1, whose p_0 is the drone's position at frame k.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix

from tiltquad_drake.tilt.control.interface import ROW_BINDING, ROW_SLACK
from tiltquad_drake.viz.recording import FrameSchedule, record_visibility

PREDICTION_RGBA = (0.1, 0.45, 0.95, 1.0)
"""Colour of the predicted positions (blue)."""
BINDING_RGBA = (1.0, 0.6, 0.0, 1.0)
"""Colour of a binding obstacle row's nearest point (orange)."""
SLACK_RGBA = (0.9, 0.08, 0.08, 1.0)
"""Colour of an obstacle row with a nonzero slack (red)."""
SEGMENT_RADIUS_M = 0.008
BEAD_RADIUS_M = 0.02
MARKER_RADIUS_M = 0.06


def _plan_shape(signals: Mapping[str, np.ndarray]) -> tuple[int, int] | None:
    """(N, K) of a log with the plan signals, None without them."""
    pred = signals.get("predicted_positions")
    if pred is None or pred.ndim != 2 or pred.shape[1] < 6 or pred.shape[1] % 3:
        return None
    stages = pred.shape[1] // 3 - 1
    rows = signals.get("obstacle_constraints")
    k = 0 if rows is None or rows.shape[1] % (4 * stages) else rows.shape[1] // (4 * stages)
    return stages, k


def add_prediction(meshcat: Meshcat, prefix: str, signals: Mapping[str, np.ndarray]) -> bool:
    """Create the prediction's objects (before recording); False when the log has no plan."""
    shape = _plan_shape(signals)
    if shape is None:
        return False
    N, K = shape
    for stale in ("prediction", "constraints"):  # left by an earlier run in this Meshcat
        meshcat.Delete(f"{prefix}/{stale}")
    blue = Rgba(*PREDICTION_RGBA)
    for k in range(N):
        meshcat.SetObject(f"{prefix}/prediction/seg_{k}", Cylinder(SEGMENT_RADIUS_M, 1.0), blue)
    for k in range(N + 1):
        meshcat.SetObject(f"{prefix}/prediction/stage_{k}", Sphere(BEAD_RADIUS_M), blue)
    for j in range(K):
        for variant, rgba in (("binding", BINDING_RGBA), ("slack", SLACK_RGBA)):
            path = f"{prefix}/constraints/row_{j}/{variant}"
            meshcat.SetObject(path, Sphere(MARKER_RADIUS_M), Rgba(*rgba))
            meshcat.SetProperty(path, "visible", False)
    return True


def _segment(a: np.ndarray, b: np.ndarray) -> tuple[RigidTransform, float]:
    """Pose of a unit cylinder (axis z, centred) laid from a to b, and its length (m)."""
    d = b - a
    length = float(np.linalg.norm(d))
    if length < 1e-9:
        return RigidTransform(0.5 * (a + b)), 1e-6
    R = RotationMatrix.MakeFromOneVector(d, 2)
    return RigidTransform(R, 0.5 * (a + b)), length


def record_prediction(
    meshcat: Meshcat, prefix: str, signals: Mapping[str, np.ndarray], schedule: FrameSchedule
) -> None:
    """Record the polyline, the beads and the binding rows' markers, one pose per frame."""
    shape = _plan_shape(signals)
    if shape is None:
        return
    N, K = shape
    n = signals["time"].size
    idx = np.minimum(schedule.sample_indices + 1, n - 1)
    plan = signals["predicted_positions"][idx].reshape(-1, N + 1, 3)
    for f in range(schedule.n_frames):
        t = schedule.recording_time(f)
        for k in range(N):
            X, length = _segment(plan[f, k], plan[f, k + 1])
            meshcat.SetTransform(f"{prefix}/prediction/seg_{k}", X, t)
            meshcat.SetProperty(f"{prefix}/prediction/seg_{k}", "scale", [1.0, 1.0, length], t)
        for k in range(N + 1):
            meshcat.SetTransform(f"{prefix}/prediction/stage_{k}", RigidTransform(plan[f, k]), t)
    if K == 0:
        return
    rows = signals["obstacle_constraints"][idx].reshape(-1, N, K, 4)
    status = np.rint(rows[..., 3]).astype(int)
    for j in range(K):
        binds = status[:, :, j] >= ROW_BINDING  # (frames, N)
        first = np.argmax(binds, axis=1)
        shown = binds.any(axis=1)
        frames = np.arange(schedule.n_frames)
        points = rows[frames, first, j, 0:3]
        slack = shown & (status[frames, first, j] == ROW_SLACK)
        base = f"{prefix}/constraints/row_{j}"
        last = np.zeros(3)
        for f in range(schedule.n_frames):
            if shown[f]:
                last = points[f]
            meshcat.SetTransform(base, RigidTransform(last), schedule.recording_time(f))
        record_visibility(meshcat, schedule, f"{base}/binding", shown & ~slack)
        record_visibility(meshcat, schedule, f"{base}/slack", slack)
