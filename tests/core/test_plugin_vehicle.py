"""A third vehicle from another package, ``tests/plugins/pointmass_vehicle``, installed into a
fresh virtual environment, registers itself through its entry point (``tiltquad_pointmass``), and
``tiltquad simulate`` flies its scenario with no edit of this project.

The environment is made with ``--system-site-packages`` and a ``.pth`` file that adds this
interpreter's site-packages, so that drake, pip, setuptools and this project (as installed
here, editable or not) are importable in it without a download; the plugin is installed with
``pip install --no-deps --no-build-isolation --no-index`` from a copy in ``tmp_path`` (a build
writes ``build/`` and ``*.egg-info`` beside its sources).
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
PLUGIN = REPO / "tests" / "plugins" / "pointmass_vehicle"
#: A step of 1.5 m: natural frequency 2 rad/s, damping ratio 0.5 (underdamped).
MASS, STIFFNESS, DAMPING, SETPOINT = 2.0, 8.0, 4.0, 1.5
SCENARIO = f"""# A point mass stepped from 0 to {SETPOINT} m by its PD controller.
name: pointmass_step
simulation_duration: 5.0
pointmass:
  mass_kg: {MASS}
  setpoint_m: {SETPOINT}
  stiffness_n_per_m: {STIFFNESS}
  damping_n_s_per_m: {DAMPING}
"""


def _env() -> dict[str, str]:
    """This environment without another venv's variables; no ``.pyc`` written anywhere."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return {**env, "PYTHONDONTWRITEBYTECODE": "1", "PYTHONUTF8": "1"}


def _snapshot() -> dict[str, tuple[int, int]]:
    """The repository's top-level entries and every file of the plugin's source folder
    (path -> (size, mtime)): what building, installing or running the plugin could change."""
    entries = {p.name: (0, 0) for p in REPO.iterdir()}
    files = {
        str(p.relative_to(REPO)): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in sorted(PLUGIN.rglob("*"))
    }
    return {**entries, **files}


@pytest.fixture(scope="module")
def plugin_python(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The python of a fresh venv with the point-mass plugin installed (and nothing else)."""
    root = tmp_path_factory.mktemp("plugin")
    venv = root / "venv"
    subprocess.run(
        [sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(venv)],
        check=True,
    )
    python = venv / "bin" / "python"
    purelib = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
        capture_output=True, text=True, check=True, env=_env(),
    ).stdout.strip()  # fmt: skip
    outer = [*site.getsitepackages(), site.getusersitepackages()]
    lines = [f"import site; site.addsitedir({path!r})" for path in outer if Path(path).is_dir()]
    (Path(purelib) / "_tiltquad_outer.pth").write_text("\n".join(lines) + "\n")
    source = shutil.copytree(PLUGIN, root / "pointmass_vehicle")
    pip = [str(python), "-m", "pip", "install", "-q", "--disable-pip-version-check", "--no-deps",
           "--no-build-isolation", "--no-index", str(source)]  # fmt: skip
    done = subprocess.run(pip, capture_output=True, text=True, timeout=300, env=_env())
    assert done.returncode == 0, done.stderr[-2000:]
    return python


def test_the_plugin_vehicle_flies_its_scenario_through_tiltquad_simulate(
    plugin_python: Path, tmp_path: Path
) -> None:
    before = _snapshot()
    (tmp_path / "step.yaml").write_text(SCENARIO)
    (tmp_path / "none.yaml").write_text("name: no_vehicle\n")
    tiltquad = [str(plugin_python), "-m", "tiltquad_drake"]
    runs = {  # started together: the two take the time of one on two cores
        name: subprocess.Popen(
            [*tiltquad, "simulate", f"{name}.yaml", "--out", name],
            cwd=tmp_path,
            env=_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in ("step", "none")
    }
    done = {}
    for name, proc in runs.items():
        stdout, stderr = proc.communicate(timeout=300)
        done[name] = (proc.returncode, stdout, stderr)

    code, stdout, stderr = done["step"]
    assert code == 0, stderr[-2000:]
    assert "pointmass_step: completed, 5 s simulated" in stdout
    assert "position_error_final_m" in stdout  # the plugin's summary keys
    out = tmp_path / "step"
    assert sorted(p.name for p in out.iterdir()) == ["log.npz", "metrics.json"]
    with np.load(out / "log.npz", allow_pickle=False) as log:
        t, state, force, meta = log["time"], log["state"], log["force"], json.loads(log["meta"][()])
    assert meta["kind"] == "pointmass" and meta["scenario"]["mass_kg"] == MASS
    assert t[0] == 0.0 and t[-1] == pytest.approx(5.0) and state.shape == (t.size, 2)
    # The analytic step response of m x'' + c x' + k x = k r from rest at 0.
    wn = np.sqrt(STIFFNESS / MASS)
    zeta = DAMPING / (2.0 * np.sqrt(STIFFNESS * MASS))
    wd = wn * np.sqrt(1.0 - zeta**2)
    decay = np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))
    np.testing.assert_allclose(state[:, 0], SETPOINT * (1.0 - decay), atol=1e-6)
    np.testing.assert_allclose(force, STIFFNESS * (SETPOINT - state[:, 0]) - DAMPING * state[:, 1])
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert metrics["completed"] and metrics["controller_healthy"]
    overshoot = SETPOINT * np.exp(-np.pi * zeta / np.sqrt(1.0 - zeta**2))  # 16.3 %
    assert metrics["overshoot_m"] == pytest.approx(overshoot, rel=1e-3)
    assert metrics["position_error_final_m"] < 0.02 * SETPOINT

    code, stdout, stderr = done["none"]  # the schema knows the plugin's section
    assert code == 2 and stderr.count("\n") == 1, stderr
    assert "exactly one of 'illumination' or 'pointmass' or 'tilt' is required" in stderr
    assert not (tmp_path / "none").exists()

    assert _snapshot() == before  # nothing built, written or compiled in the source tree
