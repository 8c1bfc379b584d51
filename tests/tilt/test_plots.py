"""The figures: matplotlib Figure objects, no backend switched at import, files written whole."""

from __future__ import annotations

import pathlib
import subprocess
import sys

import numpy as np

from tiltquad_drake.tilt.dynamics import TiltState, hover_state
from tiltquad_drake.tilt.plots import FIGURE_NAMES, plot_tilt_run, tilt_figures

REPO = pathlib.Path(__file__).resolve().parents[2]
PLOTTING_MODULES = (
    "tiltquad_drake.core.plotting",
    "tiltquad_drake.tilt.plots",
    "tiltquad_drake.tilt.compare",
    "tiltquad_drake.illumination.plots",
    "tiltquad_drake.illumination.compare",
    "tiltquad_drake.campaign.report",
)


def _log(n: int = 81, dt: float = 0.025) -> dict[str, np.ndarray]:
    """A made-up run in the log's layout: a slow climb with a small yaw, the reference ahead."""
    t = dt * np.arange(n)
    state = np.tile(hover_state(np.array([2.0, 2.0, 1.0])), (n, 1))
    x = TiltState(state.T)
    x.p_z = 1.0 + 0.1 * t
    x.v_z = 0.1
    x.q_w, x.q_z = np.cos(0.05 * t), np.sin(0.05 * t)
    reference = state.copy()
    TiltState(reference.T).p_z += 0.01
    wrench = np.tile([0.0, 0.0, 13.5, 0.0, 0.0, 0.0], (n, 1))
    return {
        "time": t,
        "state": state,
        "reference": reference,
        "wrench_command": wrench,
        "wrench_actual": 1.01 * wrench,
        "rotor_speed_squared": np.full((n, 4), 2.0e5),
        "tilt_angles": np.full((n, 4), np.pi),
    }


def test_importing_the_plotting_modules_switches_no_backend() -> None:
    code = "\n".join(
        [
            "import sys, matplotlib",
            "matplotlib.use('svg')",
            *(f"import {module}" for module in PLOTTING_MODULES),
            "assert matplotlib.get_backend() == 'svg', matplotlib.get_backend()",
            "assert 'matplotlib.pyplot' not in sys.modules",
        ]
    )
    subprocess.run([sys.executable, "-c", code], cwd=REPO, check=True)


def test_every_run_figure_is_written(tmp_path: pathlib.Path) -> None:
    log = _log()
    figures = tilt_figures(log, "made_up")
    assert tuple(figures) == FIGURE_NAMES
    assert figures["position.png"].texts[0].get_text() == "made_up: position tracking (Fig. 6a)"
    paths = plot_tilt_run(log, "made_up", tmp_path)
    assert [p.name for p in paths] == list(FIGURE_NAMES)
    for path in paths:
        assert path.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(FIGURE_NAMES)  # no temp files
