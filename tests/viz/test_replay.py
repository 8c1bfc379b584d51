"""scripts/replay.py logic: log validation and exit codes, HTML export, paced live playback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.log_format import pack_meta
from tiltquad_drake.tilt.scene.replay import play_live
from tiltquad_drake.tilt.scene.synthetic_log import synthetic_tilt_log, write_synthetic_log
from tiltquad_drake.viz.recording import make_meshcat
from tiltquad_drake.viz.replay import main

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "replay.py"


def test_missing_and_foreign_logs_exit_2(tmp_path, capsys) -> None:
    assert main([str(tmp_path / "nope.npz")]) == 2
    assert "does not exist" in capsys.readouterr().err
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    assert main([str(tmp_path / "other.npz")]) == 2
    assert "not a tiltquad-drake log" in capsys.readouterr().err
    meta = pack_meta({"kind": "illumination"})
    np.savez(tmp_path / "illum.npz", time=np.arange(3.0), meta=meta)
    assert main([str(tmp_path / "illum.npz"), "--html", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'illumination' log" in err and "missing signal 'state'" in err
    log = write_synthetic_log(tmp_path / "log.npz")
    assert main([log, "--speed", "0"]) == 2


def test_script_exports_html(tmp_path) -> None:
    log = write_synthetic_log(tmp_path / "log.npz", duration_s=1.0)
    html = tmp_path / "again.html"
    done = subprocess.run(
        [sys.executable, str(SCRIPT), log, "--html", str(html)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "41 frames" in done.stdout
    text = html.read_text()
    assert "tiltquad-hud" in text and len(text) > 100_000


def test_play_live_paces_to_the_log_time() -> None:
    signals, meta = synthetic_tilt_log(duration_s=2.0)
    now = [0.0]
    sleeps = []

    def sleep(s: float) -> None:
        sleeps.append(s)
        now[0] += s

    shown = play_live(
        make_meshcat(), signals, meta, speed=2.0, fps=10.0, clock=lambda: now[0], sleep=sleep
    )
    assert shown == 41  # 10 frames/s of wall time at 2x: one frame per 0.05 s of log
    assert now[0] == pytest.approx(1.0)  # 2 s of log at twice real speed
    with pytest.raises(ConfigError):
        play_live(make_meshcat(), signals, meta, speed=-1.0)
