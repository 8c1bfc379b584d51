"""A user's install: a fresh virtual environment, ``pip install .`` (not editable), then the
``tiltquad`` command from a directory outside the repository, for both vehicles.

The test is about installing THIS package, not about resolving its dependencies: pip would pick
the newest drake/numpy/scipy the requirements (``>=``) allow, and another NumPy or BLAS changes
the logs' last bits. So only this package is installed into the venv (``--no-deps``), and the
venv sees the running environment's packages through a ``.pth`` file listing its site-packages
folders as plain paths. ``python -m venv --system-site-packages`` cannot do this: run from a
virtual environment it exposes the base interpreter's site-packages (measured: no pydrake there),
not the running environment's. A plain path in a ``.pth`` file is only appended to ``sys.path``;
the ``.pth`` files inside that folder are not run, so the editable install's finder
(``__editable__.*.pth``) is not installed and cannot shadow the installed copy (checked below).

The package is built from a copy of its sources (not in the shared checkout, which pip would
write ``build/`` into), with pip's default build isolation: the running environment's
setuptools may be older than ``pyproject.toml``'s ``build-system.requires``, and the build tools
do not change what the package computes.

The installed package must find its shipped scenarios (``diagrams/`` inside the wheel) and
write the same log as this checkout does for the same scenario, compared with the golden
comparison (:mod:`tests.golden.compare`): the same code on the same libraries, but a process
that may run BLAS with another thread count than this one.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
from pathlib import Path

import pytest

from tests.golden.compare import deviations, moved, tolerance
from tests.golden.record import load_log
from tiltquad_drake.core.cli import simulate_main

REPO = Path(__file__).resolve().parents[2]
RUNS = {"tilt_nominal": "X", "illumination_constrained": "Y"}
#: What the build reads (pyproject.toml, setup.py and the readme it names) and ships.
SOURCES = ("pyproject.toml", "setup.py", "README.md", "tiltquad_drake", "diagrams")


def _clean_env() -> dict[str, str]:
    """This environment without what would put the checkout or this venv first."""
    drop = ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")
    return {**{k: v for k, v in os.environ.items() if k not in drop}, "PYTHONNOUSERSITE": "1"}


@pytest.fixture(scope="module")
def venv(tmp_path_factory) -> Path:
    """A fresh venv with this checkout installed from a built wheel (only this package)."""
    root = tmp_path_factory.mktemp("install")
    source = root / "source"
    source.mkdir()
    for name in SOURCES:
        if (REPO / name).is_dir():
            ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "build")
            shutil.copytree(REPO / name, source / name, ignore=ignore)
        else:
            shutil.copy2(REPO / name, source / name)
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    where = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
        capture_output=True, text=True, check=True, env=_clean_env(),
    ).stdout.strip()  # fmt: skip
    # After the venv's own site-packages: the running environment's packages, not its .pth files.
    running = [p for p in site.getsitepackages() if Path(p).is_dir()]
    Path(where, "_running_environment.pth").write_text("".join(f"{p}\n" for p in running))
    pip = [python, "-m", "pip", "install", "-q", "--disable-pip-version-check", "--no-deps"]
    # --ignore-installed: the running environment's tiltquad-drake (the editable install) is
    # visible on the venv's path; pip must neither uninstall it nor count it as installed.
    done = subprocess.run(
        [*pip, "--ignore-installed", str(source)], capture_output=True, text=True, timeout=900,
        cwd=root, env=_clean_env(),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    return venv


def _site_packages(venv: Path) -> Path:
    return next((venv / "lib").glob("python*/site-packages"))


def test_installed_package_is_not_the_checkout(venv: Path, tmp_path: Path) -> None:
    code = "import tiltquad_drake; print(tiltquad_drake.__file__)"
    where = subprocess.run(
        [str(venv / "bin" / "python"), "-c", code], capture_output=True, text=True, check=True,
        cwd=tmp_path, env=_clean_env(),
    ).stdout.strip()  # fmt: skip
    assert Path(where).is_relative_to(_site_packages(venv)), where
    assert not Path(where).is_relative_to(REPO), where
    # The console script runs the venv's interpreter, so it imports that same copy.
    script = (venv / "bin" / "tiltquad").read_text(encoding="utf-8")
    assert str(venv / "bin" / "python") in script[:1000], script[:1000]


@pytest.mark.parametrize("name", sorted(RUNS))
def test_tiltquad_simulate_from_outside_the_repository(venv: Path, tmp_path, name) -> None:
    work = tmp_path / "elsewhere"
    work.mkdir()
    out = RUNS[name]
    done = subprocess.run(
        [str(venv / "bin" / "tiltquad"), "simulate", name, "--duration", "2", "--out", out],
        cwd=work, capture_output=True, text=True, timeout=300, env=_clean_env(),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    folder = work / out
    for file in ("log.npz", "timing.npz", "metrics.json", "replay.html"):
        assert (folder / file).is_file(), file
    metrics = json.loads((folder / "metrics.json").read_text(encoding="utf-8"))
    assert metrics["completed"] is True
    here = tmp_path / "checkout"
    argv = [name, "--duration", "2", "--out", str(here), "--no-figures", "--no-replay", "--quiet"]
    assert simulate_main(argv) == 0
    devs = deviations(load_log(folder / "log.npz"), load_log(here / "log.npz"))
    assert not moved(devs, tolerance(name))


def test_tiltquad_lists_its_commands(venv: Path, tmp_path: Path) -> None:
    done = subprocess.run([str(venv / "bin" / "tiltquad"), "--help"], capture_output=True,
                          text=True, check=True, cwd=tmp_path, env=_clean_env())  # fmt: skip
    for command in ("simulate", "compare", "compare-illumination", "replay", "campaign",
                    "render-diagrams"):  # fmt: skip
        assert command in done.stdout
