"""DroneLiveView in a small diagram: ports, live pose, colour switch and collision mark."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from tiltquad_drake.tilt.scene.live_view import DroneLiveView
from tiltquad_drake.viz.drone_model import ROTOR_NAMES, rotor_transforms
from tiltquad_drake.viz.recording import make_meshcat

msgpack = pytest.importorskip("msgpack", reason="msgpack decodes Meshcat's messages")


def _run(meshcat, state, tilt, safety, prefix):
    builder = DiagramBuilder()
    view = builder.AddSystem(DroneLiveView(meshcat, publish_period_s=0.05, prefix=prefix))
    for name, value in (("state", state), ("tilt_angles", tilt), ("safety", safety)):
        source = builder.AddSystem(ConstantVectorSource(np.asarray(value, dtype=float)))
        builder.Connect(source.get_output_port(), view.GetInputPort(name))
    Simulator(builder.Build()).AdvanceTo(0.3)
    return view


def _matrix(meshcat, path):
    return np.array(msgpack.unpackb(meshcat._GetPackedTransform(path))["matrix"]).reshape(4, 4).T


def _visible(meshcat, path):
    return msgpack.unpackb(meshcat._GetPackedProperty(path, "visible"))["value"]


def test_live_view_ports_and_updates() -> None:
    meshcat = make_meshcat()
    state = np.zeros(13)
    state[0:3], state[6] = [5.0, 5.5, 2.5], 1.0
    tilt = np.array([2.9, 3.0, 3.1, 3.2])
    view = _run(meshcat, state, tilt, [0.4, 1.0, 0.1], "/lv")
    assert [view.get_input_port(i).get_name() for i in range(3)] == [
        "state",
        "tilt_angles",
        "safety",
    ]
    assert [view.get_input_port(i).size() for i in range(3)] == [13, 4, 3]
    np.testing.assert_allclose(_matrix(meshcat, "/lv/drone")[:3, 3], state[0:3])
    for name, X in zip(ROTOR_NAMES, rotor_transforms(tilt), strict=True):
        np.testing.assert_allclose(
            _matrix(meshcat, f"/lv/drone/alert/{name}"), X.GetAsMatrix4(), atol=1e-9
        )
    assert _visible(meshcat, "/lv/drone/alert") and not _visible(meshcat, "/lv/drone/normal")
    assert meshcat.HasPath("/lv/trail")
    assert not _visible(meshcat, "/lv/collision/marker")


def test_live_view_marks_a_collision() -> None:
    meshcat = make_meshcat()
    state = np.zeros(13)
    state[0:3], state[6] = [1.5, 3.0, 1.0], 1.0  # on wall 1
    _run(meshcat, state, np.full(4, np.pi), [-0.2, 1.0, -0.5], "/hit")
    assert _visible(meshcat, "/hit/collision/marker")
    assert _visible(meshcat, "/hit/collision/obstacle")
    np.testing.assert_allclose(_matrix(meshcat, "/hit/collision/marker")[:3, 3], state[0:3])


def test_recording_after_live_view_clears_the_live_trail(tmp_path) -> None:
    from tiltquad_drake.tilt.scene.animation import publish_run
    from tiltquad_drake.tilt.scene.synthetic_log import synthetic_tilt_log

    meshcat = make_meshcat()
    state = np.zeros(13)
    state[0:3], state[6] = [5.0, 5.5, 2.5], 1.0
    _run(meshcat, state, np.full(4, np.pi), [0.4, 0.0, 0.1], "/tiltquad")
    assert len(meshcat._GetPackedObject("/tiltquad/trail")) > 0
    signals, meta = synthetic_tilt_log(duration_s=1.0)
    publish_run(meshcat, signals, meta, html_path=tmp_path / "replay.html")
    assert len(meshcat._GetPackedObject("/tiltquad/trail")) == 0  # the whole live path is gone
    assert meshcat.HasPath("/tiltquad/trail/seg_000")  # replaced by the timed pieces
