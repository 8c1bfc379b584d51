"""A user's install: a fresh virtual environment, ``pip install .`` (not editable), then the
``tiltquad`` command from a directory outside the repository, for both vehicles.

The installed package must find its shipped scenarios (``diagrams/`` inside the wheel) and
write the same log, byte for byte, as this checkout does for the same scenario.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tiltquad_drake.core.cli import simulate_main

REPO = Path(__file__).resolve().parents[2]
RUNS = {"tilt_nominal": "X", "illumination_constrained": "Y"}


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The ``bin/`` folder of a fresh venv with this checkout installed from a built wheel."""
    root = tmp_path_factory.mktemp("install")
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    pip = [
        str(venv / "bin" / "python"),
        "-m",
        "pip",
        "install",
        "-q",
        "--disable-pip-version-check",
    ]
    done = subprocess.run([*pip, str(REPO)], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    return venv / "bin"


def test_installed_package_is_not_the_checkout(installed: Path) -> None:
    code = "import tiltquad_drake, sys; print(tiltquad_drake.__file__)"
    where = subprocess.run([str(installed / "python"), "-c", code], capture_output=True,
                           text=True, check=True, cwd="/").stdout.strip()  # fmt: skip
    assert "site-packages" in where and not where.startswith(str(REPO))


@pytest.mark.parametrize("name", sorted(RUNS))
def test_tiltquad_simulate_from_outside_the_repository(installed: Path, tmp_path, name) -> None:
    work = tmp_path / "elsewhere"
    work.mkdir()
    out = RUNS[name]
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    done = subprocess.run(
        [str(installed / "tiltquad"), "simulate", name, "--duration", "2", "--out", out],
        cwd=work, capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    folder = work / out
    for file in ("log.npz", "timing.npz", "metrics.json", "replay.html"):
        assert (folder / file).is_file(), file
    assert json.loads((folder / "metrics.json").read_text())["completed"] is True
    here = tmp_path / "checkout"
    argv = [name, "--duration", "2", "--out", str(here), "--no-figures", "--no-replay", "--quiet"]
    assert simulate_main(argv) == 0
    digest = [hashlib.sha256((d / "log.npz").read_bytes()).hexdigest() for d in (folder, here)]
    assert digest[0] == digest[1]


def test_tiltquad_lists_its_commands(installed: Path) -> None:
    done = subprocess.run([str(installed / "tiltquad"), "--help"], capture_output=True,
                          text=True, check=True, cwd="/")  # fmt: skip
    for command in ("simulate", "compare", "compare-illumination", "replay", "campaign",
                    "render-diagrams"):  # fmt: skip
        assert command in done.stdout
