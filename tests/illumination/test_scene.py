"""The illumination scene in Meshcat: paths, live view, recorded animation vs the log, replay.

One short real run (the unconstrained scenario for 2 s, whose catch-up drops the illuminance
below E0 so the warning spot switches) feeds every test. The recorded animation is read back
from the exported StaticHtml's ``set_animation`` message, i.e. what a browser would play.
"""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.log_format import load_log
from tiltquad_drake.core.simulation import make_simulator
from tiltquad_drake.illumination.diagram import build_illumination_diagram
from tiltquad_drake.illumination.run import run_illumination
from tiltquad_drake.illumination.scene.animation import (
    add_illumination_scene,
    publish_illumination_run,
)
from tiltquad_drake.illumination.scene.parts import beam_length_m, spot_scale
from tiltquad_drake.illumination.scene.replay import play_live
from tiltquad_drake.vehicles import load_scenario
from tiltquad_drake.viz.recording import make_meshcat
from tiltquad_drake.viz.replay import main

msgpack = pytest.importorskip("msgpack", reason="msgpack decodes Meshcat's messages")

ROOT = Path(__file__).resolve().parents[2]
P = "/illumination"
PARTS = [
    "ground", "road/surface", "road/dashes", "vehicle/body", "vehicle/cabin", "drone/body",
    "drone/arm_1", "drone/rotor_4/disc", "drone/beam/cone", "spot/lit", "spot/dim", "target/pole",
]  # fmt: skip


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A 2 s unconstrained run written with its replay.html; (folder, signals, meta, config)."""
    scenario = load_scenario(ROOT / "diagrams" / "illumination_unconstrained.yaml")
    folder = tmp_path_factory.mktemp("illum")
    run_illumination(scenario, folder, duration_s=2.0, figures=False)
    signals, meta = load_log(folder / "log.npz")
    return folder, signals, meta, scenario.illumination


def _animation(html: str) -> dict[str, dict[str, dict[int, object]]]:
    """{path: {track name: {frame: value}}} of the page's set_animation message."""
    for blob in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html):
        msg = msgpack.unpackb(base64.b64decode(blob))
        if msg.get("type") == "set_animation":
            return {
                a["path"]: {
                    t["name"]: {k["time"]: k["value"] for k in t["keys"]}
                    for t in a["clip"]["tracks"]
                }
                for a in msg["animations"]
            }
    raise AssertionError("no set_animation message in the HTML")


def _assert_pose(track: dict, X: RigidTransform, frame: int) -> None:
    np.testing.assert_allclose(track[".position"][frame], X.translation(), atol=1e-9)
    q = X.rotation().ToQuaternion()
    expected = np.array([q.x(), q.y(), q.z(), q.w()])
    got = np.array(track[".quaternion"][frame])
    assert min(np.abs(got - expected).max(), np.abs(got + expected).max()) < 1e-9


def _held(keys: dict[int, bool], n: int) -> list[bool]:
    """Boolean keys as the player holds them, one value per frame."""
    return [keys[max(t for t in keys if t <= f)] for f in range(n)]


def test_run_writes_replay_html_and_kind(run) -> None:
    folder, signals, meta, _ = run
    assert meta["kind"] == "illumination"
    text = (folder / "replay.html").read_text()
    assert "tiltquad-hud" in text and len(text) > 100_000
    assert "BELOW E0" in text  # the HUD flags the dim samples


def test_scene_paths_present(run) -> None:
    _, signals, meta, _ = run
    meshcat = make_meshcat()
    summary = publish_illumination_run(meshcat, signals, meta)
    assert summary.html_path is None and summary.n_frames == signals["time"].size
    for part in PARTS:
        assert meshcat.HasPath(f"{P}/{part}"), part


def test_recording_matches_the_log(run, tmp_path) -> None:
    _, signals, meta, config = run
    html = tmp_path / "replay.html"
    summary = publish_illumination_run(make_meshcat(), signals, meta, html_path=html, fps=None)
    n = signals["time"].size
    assert summary.n_frames == n == 41 and summary.fps == pytest.approx(20.0)
    anim = _animation(html.read_text())
    assert sorted(anim[f"{P}/drone"][".position"]) == list(range(n))
    state, pose, ellipse = signals["state"], signals["vehicle_pose"], signals["lit_ellipse"]
    alpha = np.radians(config.lamp.half_angle_deg)
    for k in (0, 13, n - 1):
        x = state[k]
        X_WB = RigidTransform(RollPitchYaw(x[6], x[8], x[10]), [x[0], x[2], x[4]])
        _assert_pose(anim[f"{P}/drone"], X_WB, k)
        X_WV = RigidTransform(RollPitchYaw(0.0, 0.0, pose[k, 3]), [pose[k, 0], pose[k, 1], 0.0])
        _assert_pose(anim[f"{P}/vehicle"], X_WV, k)
        np.testing.assert_allclose(anim[f"{P}/spot"][".position"][k][:2], ellipse[k, :2])
        np.testing.assert_allclose(anim[f"{P}/spot/lit"][".scale"][k], spot_scale(ellipse[k]))
        length = beam_length_m(x[4], signals["off_nadir_angle"][k], alpha)
        np.testing.assert_allclose(anim[f"{P}/drone/beam/cone"][".scale"][k], [length] * 3)
    dim = signals["illuminance"] < config.task.min_illuminance_lx
    assert dim.any() and not dim.all()  # the warning colour switches in this run
    assert _held(anim[f"{P}/spot/dim"][".visible"], n) == dim.tolist()
    assert _held(anim[f"{P}/spot/lit"][".visible"], n) == (~dim).tolist()
    assert all(".color" not in tracks for tracks in anim.values())  # Drake #20879


def test_cone_reaches_the_lit_ellipse() -> None:
    """The cone's rim is below ground: its highest rim point is at z ≤ 0 (to 1e-12 m)."""
    for h, gamma, alpha in ((5.0, 0.0, 0.1), (4.0, 0.5, 0.1), (6.0, 0.9, 0.3)):
        length = beam_length_m(h, gamma, alpha)
        top = h - length * np.cos(gamma) + length * np.tan(alpha) * np.sin(gamma)
        assert top == pytest.approx(0.0, abs=1e-12)
    assert beam_length_m(5.0, 1.5, 0.2) == 60.0  # the far edge above the horizon: capped


def test_live_view_poses_the_scene(run) -> None:
    *_, config = run
    meshcat = make_meshcat()
    views = []

    def decorate(builder, systems) -> None:
        views.append(add_illumination_scene(builder, systems, meshcat, min_illuminance_lx=250.0))

    systems = build_illumination_diagram(config, decorate=decorate)
    simulator = make_simulator(systems.diagram, config.default_simulator())
    simulator.AdvanceTo(0.4)
    root = simulator.get_context()
    x = systems.plant.get_output_port(0).Eval(systems.plant.GetMyContextFromRoot(root))
    views[0].ForcedPublish(views[0].GetMyContextFromRoot(root))
    packed = msgpack.unpackb(meshcat._GetPackedTransform(f"{P}/drone"))["matrix"]
    X_WB = RigidTransform(RollPitchYaw(x[6], x[8], x[10]), [x[0], x[2], x[4]])
    np.testing.assert_allclose(np.reshape(packed, (4, 4)).T, X_WB.GetAsMatrix4(), atol=1e-12)
    for part in PARTS:
        assert meshcat.HasPath(f"{P}/{part}"), part


def test_replay_script_exports_illumination_html(run, tmp_path) -> None:
    folder, signals, meta, _ = run
    html = tmp_path / "again.html"
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "replay.py"), str(folder / "log.npz"),
         "--html", str(html)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert f"{signals['time'].size} frames" in done.stdout
    assert "tiltquad-hud" in html.read_text()
    now = [0.0]

    def sleep(s: float) -> None:
        now[0] += s

    shown = play_live(
        make_meshcat(), signals, meta, speed=2.0, fps=5.0, clock=lambda: now[0], sleep=sleep
    )
    assert shown == 21 and now[0] == pytest.approx(1.0)  # 2 s at 2x, 5 frames per wall s


def test_incomplete_illumination_log_is_refused(run, tmp_path, capsys) -> None:
    folder, signals, meta, _ = run
    bad = tmp_path / "bad.npz"
    np.savez(bad, **{k: v for k, v in signals.items() if k != "lit_ellipse"}, meta=json.dumps(meta))
    assert main([str(bad), "--html", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert "'illumination' log" in err and "lit_ellipse" in err and err.count("\n") == 1
    with pytest.raises(ConfigError, match="lit_ellipse"):
        publish_illumination_run(None, {**signals, "lit_ellipse": signals["lit_ellipse"][:3]}, meta)


def test_replay_html_in_chromium(run, tmp_path) -> None:
    """The run's replay.html in headless Chromium: no console errors, the scene, not blank."""
    from tests.viz.test_replay_browser import (
        ANIMATION_JS,
        ARGS,
        ARTIFACTS,
        CHROMIUM,
        SCENE_PATHS_JS,
    )

    if shutil.which(CHROMIUM) is None:
        pytest.skip(f"Chromium not found at {CHROMIUM} (apt-get install chromium)")
    from PIL import Image
    from playwright.sync_api import sync_playwright

    folder, signals, *_ = run
    errors: list[str] = []
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "replay_illumination_browser.png"
    with sync_playwright() as pw:
        browser = pw.chromium.launch_persistent_context(
            str(tmp_path / "profile"), executable_path=CHROMIUM, args=ARGS, headless=True,
            viewport={"width": 1000, "height": 700},
        )  # fmt: skip
        try:
            page = browser.new_page()
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.goto((folder / "replay.html").as_uri())
            page.wait_for_function(
                "typeof viewer !== 'undefined' && viewer.animator.actions.length > 0",
                timeout=30_000,
            )
            paths = set(page.evaluate(SCENE_PATHS_JS))
            anim = page.evaluate(ANIMATION_JS)
            page.evaluate("() => { viewer.animator.pause(); viewer.animator.seek(1.0); }")
            page.wait_for_timeout(300)
            page.screenshot(path=str(shot))
        finally:
            browser.close()
    assert errors == [], errors
    assert {f"{P}/{part}" for part in PARTS} <= paths
    assert anim["position_keys"] == signals["time"].size
    assert anim["duration"] == pytest.approx(signals["time"][-1] - signals["time"][0])
    pixels = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert pixels.std() > 10.0, f"screenshot looks blank (pixel std {pixels.std():.1f})"
