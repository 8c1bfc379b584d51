"""Meshcat scene, drone model and recorded animation, checked against a pydrake Meshcat.

The recorded animation is read back from the exported StaticHtml: its ``set_animation`` message
(base64 msgpack) holds every track, so frame counts and poses are what a browser would play.
"""

from __future__ import annotations

import base64
import re

import numpy as np
import pytest
from pydrake.math import RigidTransform

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.tilt.room import Box, Room
from tiltquad_drake.tilt.scene.animation import publish_run
from tiltquad_drake.tilt.scene.layout import TiltQuadScene
from tiltquad_drake.tilt.scene.synthetic_log import synthetic_tilt_log
from tiltquad_drake.viz.drone_model import ARM_NAMES, ROTOR_NAMES, body_pose, rotor_transforms
from tiltquad_drake.viz.recording import frame_schedule, make_meshcat

msgpack = pytest.importorskip("msgpack", reason="msgpack decodes Meshcat's messages")

L = 0.45


@pytest.fixture(scope="module")
def meshcat():
    return make_meshcat()


def _rodrigues(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _packed_matrix(meshcat, path: str) -> np.ndarray:
    return np.array(msgpack.unpackb(meshcat._GetPackedTransform(path))["matrix"]).reshape(4, 4).T


def _animation(html: str) -> dict[str, dict[str, list]]:
    """{path: {track name: keys}} of the set_animation message in a StaticHtml page."""
    for blob in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html):
        msg = msgpack.unpackb(base64.b64decode(blob))
        if msg.get("type") == "set_animation":
            return {
                a["path"]: {t["name"]: t["keys"] for t in a["clip"]["tracks"]}
                for a in msg["animations"]
            }
    raise AssertionError("no set_animation message in the HTML")


@pytest.mark.parametrize("layout", ["rigid", "printed"])
@pytest.mark.parametrize("alpha", [np.zeros(4), [0.3, -0.2, 1.1, np.pi], [np.pi - 0.1] * 4])
def test_rotor_transforms_follow_allocation_matrix(alpha, layout) -> None:
    """Positions from the lever arms and thrust axes from the force rows of eq. (4)."""
    a = np.asarray(alpha, float)
    s, c = np.sin(a), np.cos(a)
    sign = 1.0 if layout == "rigid" else -1.0  # f_x of rotors 2 and 4 (docs/corrections.md R6)
    thrust = [
        (0, s[0], -c[0]),
        (sign * s[1], 0, -c[1]),
        (0, -s[2], -c[2]),
        (-sign * s[3], 0, -c[3]),
    ]
    arms = np.array([[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], float)
    axes = arms * np.array([[1.0], [-1.0], [1.0], [-1.0]]) if layout == "rigid" else arms
    # τ_x, τ_y lever terms of eq. (4) per rotor (c_f = 1, c_m = 0): r × f must match them.
    lever_xy = [(0, L * c[0]), (-L * c[1], 0), (0, -L * c[2]), (L * c[3], 0)]
    for i, X in enumerate(rotor_transforms(a, L, layout)):
        R = X.rotation().matrix()
        np.testing.assert_allclose(X.translation(), L * arms[i], atol=1e-9)
        np.testing.assert_allclose(-R[:, 2], thrust[i], atol=1e-9)
        np.testing.assert_allclose(R, _rodrigues(axes[i], a[i]), atol=1e-9)
        np.testing.assert_allclose(np.cross(X.translation(), -R[:, 2])[:2], lever_xy[i], atol=1e-9)
    if layout == "rigid":  # the default, as in TiltQuadParams
        for X, Y in zip(rotor_transforms(a, L), rotor_transforms(a, L, layout), strict=True):
            np.testing.assert_array_equal(X.GetAsMatrix4(), Y.GetAsMatrix4())


def test_rotor_transforms_scale_with_arm_and_reject_bad_input() -> None:
    X = rotor_transforms([0.1, 0.2, 0.3, 0.4], arm_length_m=0.25)
    np.testing.assert_allclose(X[2].translation(), [-0.25, 0, 0], atol=1e-12)
    with pytest.raises(ConfigError, match="4 finite"):
        rotor_transforms([0.0, 0.0, 0.0])


def test_scene_has_room_drone_and_markers(meshcat) -> None:
    room = Room.default()
    scene = TiltQuadScene(meshcat, room)
    path = np.array([[2, 2, 1.5], [4, 3, 1], [5, 6, 2.5]], float)
    scene.build(path, path)
    p = scene.prefix
    for box in room.boxes:
        assert meshcat.HasPath(f"{p}/room/{box.name}"), box.name
    for extra in ("room/window_frame", "target/bar_x", "target/bar_z", "reference"):
        assert meshcat.HasPath(f"{p}/{extra}"), extra
    assert all(meshcat.HasPath(f"{p}/waypoints/wp_{k}") for k in range(3))
    for variant in scene.variant_paths:
        parts = ["body", *ARM_NAMES] + [f"{r}/{s}" for r in ROTOR_NAMES for s in ("disc", "hub")]
        for part in parts:
            assert meshcat.HasPath(f"{variant}/{part}"), f"{variant}/{part}"
    south = msgpack.unpackb(meshcat._GetPackedObject(f"{p}/room/south_wall"))
    floor = msgpack.unpackb(meshcat._GetPackedObject(f"{p}/room/floor"))
    assert south["object"]["materials"][0]["opacity"] < 0.5
    assert floor["object"]["materials"][0]["opacity"] == 1.0


def test_scene_geometry_comes_from_room(meshcat) -> None:
    walls = (Box("pillar", (4.0, 4.0, 0.0), (4.5, 4.5, 4.0)),)
    scene = TiltQuadScene(meshcat, Room(walls=walls, window=None), prefix="/custom")
    scene.build()
    assert meshcat.HasPath("/custom/room/pillar")
    assert not meshcat.HasPath("/custom/room/wall_1")
    np.testing.assert_allclose(
        _packed_matrix(meshcat, "/custom/room/pillar")[:3, 3], [4.25, 4.25, 2]
    )


def test_show_poses_drone_and_rotors_live(meshcat) -> None:
    scene = TiltQuadScene(meshcat, prefix="/live")
    scene.build()
    state = np.zeros(13)
    state[0:3] = [3.0, 4.0, 1.0]
    state[6:10] = [np.cos(0.2), 0.0, 0.0, np.sin(0.2)]
    alpha = np.array([3.0, -2.9, 3.1, 2.8])
    scene.show(body_pose(state), alpha, near_surface=True)
    np.testing.assert_allclose(
        _packed_matrix(meshcat, scene.drone_path), body_pose(state).GetAsMatrix4(), atol=1e-12
    )
    for variant in scene.variant_paths:
        for name, X in zip(ROTOR_NAMES, rotor_transforms(alpha, L), strict=True):
            got = _packed_matrix(meshcat, f"{variant}/{name}")
            np.testing.assert_allclose(got, X.GetAsMatrix4(), atol=1e-9)
    normal, alert = scene.variant_paths
    visible = [
        msgpack.unpackb(meshcat._GetPackedProperty(v, "visible"))["value"] for v in (normal, alert)
    ]
    assert visible == [False, True]


def test_frame_schedule_keeps_every_sample_and_decimates() -> None:
    t = np.arange(1001) * 0.025
    sched = frame_schedule(t)
    assert sched.fps == 40.0 and sched.n_frames == 1001
    np.testing.assert_array_equal(sched.sample_indices, np.arange(1001))
    frames = np.floor(np.array([sched.recording_time(k) for k in range(1001)]) * sched.fps)
    np.testing.assert_array_equal(frames, np.arange(1001))  # no two samples share a frame
    slow = frame_schedule(t, fps=10.0)
    assert slow.n_frames == 251 and slow.duration_s == pytest.approx(25.0)
    np.testing.assert_array_equal(slow.sample_indices, np.arange(0, 1001, 4))
    with pytest.raises(ConfigError):
        frame_schedule(t, fps=0.0)


def _assert_pose_track(track: dict, X: RigidTransform, frame: int) -> None:
    pos = {k["time"]: k["value"] for k in track[".position"]}[frame]
    quat = np.array({k["time"]: k["value"] for k in track[".quaternion"]}[frame])  # x, y, z, w
    np.testing.assert_allclose(pos, X.translation(), atol=1e-9)
    q = X.rotation().ToQuaternion()
    expected = np.array([q.x(), q.y(), q.z(), q.w()])
    assert min(np.abs(quat - expected).max(), np.abs(quat + expected).max()) < 1e-9


@pytest.mark.parametrize("fps", [None, 10.0])
def test_recording_frames_and_poses_match_log(meshcat, tmp_path, fps) -> None:
    signals, meta = synthetic_tilt_log(duration_s=3.0)
    html = tmp_path / "replay.html"
    summary = publish_run(meshcat, signals, meta, html_path=html, fps=fps)
    expected_frames = 121 if fps is None else 31
    assert summary.n_frames == expected_frames
    anim = _animation(html.read_text())
    drone = anim["/tiltquad/drone"]
    assert [k["time"] for k in drone[".position"]] == list(range(expected_frames))
    step = 1 if fps is None else 4
    for frame in (0, 17, expected_frames - 1):
        i = frame * step
        _assert_pose_track(drone, body_pose(signals["state"][i]), frame)
        rotors = rotor_transforms(signals["tilt_angles"][i], L)
        for variant in ("normal", "alert"):
            for name, X in zip(ROTOR_NAMES, rotors, strict=True):
                _assert_pose_track(anim[f"/tiltquad/drone/{variant}/{name}"], X, frame)
    near = signals["safety"][::step, 1] > 0.5
    assert near.any() and not near[0] and not near[-1]  # the flag switches on and off
    alert = {k["time"]: k["value"] for k in anim["/tiltquad/drone/alert"][".visible"]}
    shown = [alert[max(t for t in alert if t <= f)] for f in range(expected_frames)]
    assert shown == near.tolist()
    assert all(".color" not in tracks for tracks in anim.values())  # Drake #20879: not playable


def test_collision_is_marked_from_its_time(meshcat, tmp_path) -> None:
    signals, meta = synthetic_tilt_log(collide=True)
    assert meta["collision"]["obstacle"] == "wall_1"
    html = tmp_path / "hit.html"
    summary = publish_run(meshcat, signals, meta, html_path=html)
    assert summary.collision is not None and summary.collision.index == signals["time"].size - 1
    anim = _animation(html.read_text())
    for path in ("/tiltquad/collision/marker", "/tiltquad/collision/obstacle"):
        keys = anim[path][".visible"]
        assert [k["value"] for k in keys] == [False, True]
        assert keys[1]["time"] == summary.n_frames - 1
    np.testing.assert_allclose(
        _packed_matrix(meshcat, "/tiltquad/collision/marker")[:3, 3], signals["state"][-1, 0:3]
    )
    assert "COLLISION (wall_1)" in html.read_text()
