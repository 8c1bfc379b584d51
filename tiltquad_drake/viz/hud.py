"""A text HUD (time, tracking error, solver status) overlaid on an exported replay.html.

Drake's Meshcat has no text object, and its controls (sliders, buttons) are left out of
StaticHtml, so the HUD is a small ``<div>`` plus a script appended to the exported page: each
browser frame it reads the animation clock (``viewer.animator.actions[0].time``) and shows the
precomputed line of the current frame. The live viewer gets no HUD (its time is shown by the
realtime-rate panel fed by ``Meshcat.SetSimulationTime``).
"""

from __future__ import annotations

import json
from collections.abc import Sequence

from tiltquad_drake.viz.recording import FrameSchedule

HUD_ELEMENT_ID = "tiltquad-hud"


def hud_html(schedule: FrameSchedule, lines: Sequence[str]) -> str:
    """The overlay for ``lines`` (one per frame of ``schedule``), to put before ``</body>``.

    The page exposes ``window.tiltquadHud = {fps, lines}`` for tests.
    """
    data = json.dumps({"fps": schedule.fps, "lines": list(lines)}).replace("</", "<\\/")
    style = (
        "position:fixed;left:8px;bottom:8px;z-index:10;font:13px monospace;white-space:pre;"
        "background:rgba(255,255,255,0.85);color:#111;padding:4px 8px;pointer-events:none"
    )
    return f"""
  <div id="{HUD_ELEMENT_ID}" style="{style}"></div>
  <script>
  (function () {{
    const hud = {data};
    window.tiltquadHud = hud;
    const el = document.getElementById("{HUD_ELEMENT_ID}");
    let shown = -1;
    function tick() {{
      const a = (typeof viewer !== "undefined") ? viewer.animator : null;
      const t = (a && a.actions.length) ? a.actions[0].time : 0;
      const k = Math.min(hud.lines.length - 1, Math.max(0, Math.floor(t * hud.fps + 1e-6)));
      if (k !== shown) {{ el.textContent = hud.lines[k]; shown = k; }}
      requestAnimationFrame(tick);
    }}
    requestAnimationFrame(tick);
  }})();
  </script>
"""
