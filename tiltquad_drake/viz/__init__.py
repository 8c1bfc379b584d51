"""Meshcat visualisation: room scene, tilting drone, recording, replay.html, live view.

Modules (one concept each): :mod:`~.room_scene` (Room → boxes, target, lines, waypoints),
:mod:`~.drone_model` (the drone and its rotor transforms), :mod:`~.recording` (generic frame
schedule, recorded transforms/visibility, StaticHtml export), :mod:`~.tilt_scene` (the
tilting-quadrotor scene and its paths), :mod:`~.tilt_animation` (a log → animation +
replay.html), :mod:`~.hud` (text overlay), :mod:`~.live_view` (DroneLiveView LeafSystem),
:mod:`~.replay` (scripts/replay.py), :mod:`~.synthetic_log` (a made-up flight for tests).
"""

from tiltquad_drake.viz.drone_model import DroneLook, add_drone, body_pose, rotor_transforms
from tiltquad_drake.viz.live_view import DroneLiveView
from tiltquad_drake.viz.recording import (
    FrameSchedule,
    finish_recording,
    frame_schedule,
    make_meshcat,
    record_transforms,
    record_visibility,
    start_recording,
    write_static_html,
    write_tilt_replay,
)
from tiltquad_drake.viz.tilt_animation import RecordingSummary, publish_run, record_log
from tiltquad_drake.viz.tilt_scene import TiltQuadScene

__all__ = [
    "DroneLiveView",
    "DroneLook",
    "FrameSchedule",
    "RecordingSummary",
    "TiltQuadScene",
    "add_drone",
    "body_pose",
    "finish_recording",
    "frame_schedule",
    "make_meshcat",
    "publish_run",
    "record_log",
    "record_transforms",
    "record_visibility",
    "rotor_transforms",
    "start_recording",
    "write_static_html",
    "write_tilt_replay",
]
