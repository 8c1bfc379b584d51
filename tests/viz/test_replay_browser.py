"""An exported replay.html opened in headless Chromium (Debian's ``chromium``) via Playwright.

Checks what a person would see: the page loads without console errors, the Meshcat scene tree
holds the room and the drone, the animation has one frame per log sample and the log's
duration, the drone turns red exactly while the near-surface flag is set (the visibility
workaround for Drake #20879, played by the real viewer), the HUD follows the clock, and a
screenshot (saved to ``test-artifacts/replay_browser.png``) is not blank.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from tiltquad_drake.tilt.room import DEFAULT_ROOM
from tiltquad_drake.tilt.scene.animation import publish_run
from tiltquad_drake.tilt.scene.synthetic_log import synthetic_tilt_log
from tiltquad_drake.viz.recording import make_meshcat

CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"
ARGS = [
    "--no-sandbox",  # Chromium refuses to run as root without it
    "--headless",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
    "--enable-unsafe-swiftshader",  # software WebGL, with no GPU, in newer Chromium too
]

pytestmark = pytest.mark.skipif(
    shutil.which(CHROMIUM) is None,
    reason=f"Chromium not found at {CHROMIUM} (apt-get install chromium chromium-driver)",
)

# Every path in the viewer's scene tree that carries an object (meshes, lines).
SCENE_PATHS_JS = """() => {
  const out = [];
  function walk(node, path) {
    if (node.object && node.object.children.some(c => c.isMesh || c.isLine)) out.push(path);
    for (const [name, child] of Object.entries(node.children)) walk(child, path + "/" + name);
  }
  walk(viewer.scene_tree, "");
  return out;
}"""

ANIMATION_JS = """() => {
  const a = viewer.animator;
  const tracks = a.actions.flatMap(x => x.getClip().tracks);
  const pos = tracks.filter(t => t.name.endsWith(".position")).map(t => t.times.length);
  return {duration: a.duration, actions: a.actions.length, position_keys: Math.max(...pos)};
}"""

SEEK_JS = """async (t) => {
  const a = viewer.animator; a.pause(); a.seek(t); viewer.render();
  await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)));  // HUD tick
  const node = p => viewer.scene_tree.children["tiltquad"].children["drone"].children[p].object;
  return {normal: node("normal").visible, alert: node("alert").visible,
          hud: document.getElementById("tiltquad-hud").textContent};
}"""


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    signals, meta = synthetic_tilt_log(duration_s=3.0)
    html = tmp_path_factory.mktemp("replay") / "replay.html"
    summary = publish_run(make_meshcat(), signals, meta, html_path=html)
    return html, signals, summary


def test_replay_html_in_chromium(replay, tmp_path) -> None:
    from PIL import Image
    from playwright.sync_api import sync_playwright

    html, signals, summary = replay
    errors: list[str] = []
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "replay_browser.png"
    with sync_playwright() as pw:
        browser = pw.chromium.launch_persistent_context(
            str(tmp_path / "profile"),
            executable_path=CHROMIUM,
            args=ARGS,
            headless=True,
            viewport={"width": 1000, "height": 700},
        )
        try:
            page = browser.new_page()
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.goto(html.as_uri())
            page.wait_for_function(
                "typeof viewer !== 'undefined' && viewer.animator.actions.length > 0",
                timeout=30_000,
            )
            paths = set(page.evaluate(SCENE_PATHS_JS))
            anim = page.evaluate(ANIMATION_JS)
            near = signals["safety"][:, 1] > 0.5
            k_near = int(np.flatnonzero(near)[len(np.flatnonzero(near)) // 2])
            states = {k: page.evaluate(SEEK_JS, k / summary.fps) for k in (0, k_near)}
            page.wait_for_timeout(300)
            page.screenshot(path=str(shot))
        finally:
            browser.close()

    assert errors == [], errors
    for box in DEFAULT_ROOM.boxes:
        assert f"/tiltquad/room/{box.name}" in paths, box.name
    for part in ("body", "arm_1", "rotor_1/disc", "rotor_4/hub"):
        for variant in ("normal", "alert"):
            assert f"/tiltquad/drone/{variant}/{part}" in paths, (variant, part)
    assert {"/tiltquad/target/bar_x", "/tiltquad/reference", "/tiltquad/waypoints/wp_0"} <= paths
    assert anim["position_keys"] == signals["time"].size == summary.n_frames
    assert anim["duration"] == pytest.approx(signals["time"][-1] - signals["time"][0])
    assert states[0]["normal"] and not states[0]["alert"]
    assert states[k_near]["alert"] and not states[k_near]["normal"]
    assert states[k_near]["hud"].startswith(f"t = {signals['time'][k_near]:6.2f} s")
    assert "NEAR SURFACE" in states[k_near]["hud"]
    pixels = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert pixels.std() > 10.0, f"screenshot looks blank (pixel std {pixels.std():.1f})"
    assert np.unique(pixels).size > 50
