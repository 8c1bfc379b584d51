"""Every ``scripts/*.py`` wrapper run as a user runs it: ``python scripts/NAME.py ...``.

Each test starts the wrapper as a subprocess with cheap arguments, in a temporary working
folder, every output in ``tmp_path``. ``scripts/campaign.py --workers 2`` starts Dask worker
processes that re-import the script: without its ``__main__`` guard every worker dies while
bootstrapping. Its stored results are compared with those of ``tiltquad campaign --workers 0``
(the console script, all runs in that one process).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import pytest

from tests.helpers.commands import console_script
from tests.helpers.values import differences

REPO = Path(__file__).resolve().parents[2]
SCRIPTS = REPO / "scripts"
DIAGRAMS = REPO / "diagrams"
TILTQUAD = Path(console_script("tiltquad"))  # the console script of `pip install -e .`
#: Figures that depend on the machine's speed or the process: left out of the comparisons.
WALL_CLOCK = ("solve_time", "wall_time", "real_time_factor", "worker", "controller_step_ms")

Test = TypeVar("Test", bound=Callable[..., None])
#: script file name -> the test that runs it (filled by :func:`runs_script`).
TESTED: dict[str, str] = {}


def runs_script(script: str) -> Callable[[Test], Test]:
    """Mark a test as the subprocess test of ``scripts/<script>``."""

    def mark(test: Test) -> Test:
        TESTED[script] = test.__name__
        return test

    return mark


def start(
    command: list[str | Path], cwd: Path, env: dict[str, str] | None = None
) -> subprocess.Popen[str]:
    """Start ``command`` in ``cwd`` with its stdout and stderr captured.

    The command runs in Python's UTF-8 mode (``PYTHONUTF8=1``: its files and pipes are UTF-8
    whatever this machine's locale) and its output is read as UTF-8, unless ``env`` sets
    ``PYTHONIOENCODING`` (then its pipes are read in that encoding)."""
    env = {**(os.environ if env is None else env), "PYTHONUTF8": "1"}
    return subprocess.Popen(
        [str(part) for part in command],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        encoding=env.get("PYTHONIOENCODING", "utf-8").split(":")[0] or "utf-8",
    )


def finish(proc: subprocess.Popen[str]) -> subprocess.CompletedProcess[str]:
    """Wait for ``proc``: it must exit with 0 and no traceback (a stuck one fails at 10 min)."""
    try:
        stdout, stderr = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert "bootstrapping phase" not in stderr, stderr  # a Dask worker re-ran an unguarded script
    assert "Traceback" not in stderr, stderr
    assert proc.returncode == 0, stderr
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


def run(
    command: list[str | Path], cwd: Path, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """Run ``command`` in ``cwd`` to its end (see :func:`finish`)."""
    return finish(start(command, cwd, env))


def start_script(
    script: str, *args: str | Path, cwd: Path, env: dict[str, str] | None = None
) -> subprocess.Popen[str]:
    """Start ``python scripts/<script> ARGS`` in ``cwd``, as a user types it."""
    return start([sys.executable, SCRIPTS / script, *args], cwd, env)


def run_script(
    script: str, *args: str | Path, cwd: Path, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """Run ``python scripts/<script> ARGS`` in ``cwd`` to its end (see :func:`finish`)."""
    return finish(start_script(script, *args, cwd=cwd, env=env))


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """The output folder and stdout of a 0.2 s ``scripts/simulate.py`` of the nominal run."""
    cwd = tmp_path_factory.mktemp("simulate")
    out = cwd / "sim"
    flags = ("--duration", "0.2", "--no-figures", "--no-replay", "--quiet")
    return out, run_script("simulate.py", "--out", out, *flags, cwd=cwd).stdout


Compared = dict[str, tuple[Path, str]]


@pytest.fixture(scope="module")
def compared(tmp_path_factory: pytest.TempPathFactory) -> Compared:
    """script -> (--out folder, stdout) of the two comparison commands, 0.2 s per run.

    Each is one process that spends most of its time drawing figures: started together, the
    two take the time of one on two cores. ``compare.py`` prints its table to a stdout that is
    not UTF-8 (``PYTHONIOENCODING=latin-1``, as on a Latin-1 terminal): the table's "—" cannot
    be encoded there, and must not stop the command."""
    cwd = tmp_path_factory.mktemp("compare")
    # Not --quiet: that prints no table, and the printed table is what is tested.
    args = {"compare.py": ("--out", "tilt"), "compare_illumination.py": ("--out", "il")}
    envs = {"compare.py": {**os.environ, "PYTHONIOENCODING": "latin-1"}}
    procs: dict[str, subprocess.Popen[str]] = {}
    try:
        for script, extra in args.items():
            procs[script] = start_script(
                script, "--duration", "0.2", *extra, cwd=cwd, env=envs.get(script)
            )
        return {script: (cwd / args[script][1], finish(p).stdout) for script, p in procs.items()}
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.communicate()


@runs_script("simulate.py")
def test_simulate_writes_the_log_and_metrics_of_the_nominal_run(
    simulated: tuple[Path, str],
) -> None:
    out, stdout = simulated
    assert stdout == ""  # --quiet
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert metrics["completed"] and metrics["simulated_time_s"] == pytest.approx(0.2)
    assert (out / "log.npz").stat().st_size > 1000
    assert not list(out.glob("*.png")) and not (out / "replay.html").exists()


@runs_script("replay.py")
def test_replay_exports_the_html_of_a_simulated_log(
    simulated: tuple[Path, str], tmp_path: Path
) -> None:
    html = tmp_path / "replay.html"
    done = run_script("replay.py", simulated[0] / "log.npz", "--html", html, cwd=tmp_path)
    assert f"wrote {html}" in done.stdout and "0.20 s" in done.stdout
    text = html.read_text(encoding="utf-8")
    assert "tiltquad-hud" in text and len(text) > 100_000


@runs_script("compare.py")
def test_compare_runs_the_three_tilt_scenarios(compared: Compared) -> None:
    out, stdout = compared["compare.py"]
    names = ("tilt_nominal", "tilt_wind", "tilt_noise")
    assert "| metric | " + " | ".join(names) + " |" in stdout
    table = (out / "compare.md").read_text(encoding="utf-8")
    assert "—" in table  # a character Latin-1 has not: the fixture's stdout is Latin-1
    assert table.encode("latin-1", errors="replace").decode("latin-1") in stdout
    assert (out / "position_errors.png").is_file()
    for name in names:
        metrics = json.loads((out / name / "metrics.json").read_text(encoding="utf-8"))
        assert metrics["completed"] and metrics["simulated_time_s"] == pytest.approx(0.2)


@runs_script("compare_illumination.py")
def test_compare_illumination_runs_the_three_illumination_scenarios(compared: Compared) -> None:
    out, stdout = compared["compare_illumination.py"]
    names = ("illumination_constrained", "illumination_paper_bounds", "illumination_unconstrained")
    assert (out / "comparison.md").read_text(encoding="utf-8") in stdout
    comparison = json.loads((out / "comparison.json").read_text(encoding="utf-8"))
    assert sorted(comparison) == sorted(names)
    for name in names:
        metrics = json.loads((out / name / "metrics.json").read_text(encoding="utf-8"))
        assert metrics["completed"] and metrics["simulated_time_s"] == pytest.approx(0.2)


@runs_script("render_diagrams.py")
def test_render_diagrams_rewrites_the_stored_file_of_its_source_tree(tmp_path: Path) -> None:
    # The command writes diagrams/*.dot next to the package it imports: here a copy of the
    # package and diagrams/ (found first through PYTHONPATH), so the repository is not touched.
    tree = tmp_path / "tree"
    ignore = shutil.ignore_patterns("__pycache__")
    shutil.copytree(REPO / "tiltquad_drake", tree / "tiltquad_drake", ignore=ignore)
    shutil.copytree(DIAGRAMS, tree / "diagrams", ignore=ignore)
    written = tree / "diagrams" / "tilt_open_loop.dot"
    written.unlink()
    path = os.pathsep.join(p for p in (str(tree), os.environ.get("PYTHONPATH")) if p)
    env = {**os.environ, "PYTHONPATH": path}
    done = run_script("render_diagrams.py", "tilt_open_loop", cwd=tmp_path, env=env)
    assert done.stdout == f"wrote {written}\n"
    stored_file = (DIAGRAMS / "tilt_open_loop.dot").read_text(encoding="utf-8")
    assert written.read_text(encoding="utf-8") == stored_file


TINY_CAMPAIGN = f"""
campaign: tiny
scenario: {DIAGRAMS / "tilt_open_loop.yaml"}
duration_s: 0.3
groups:
  - name: seeds
    set: {{tilt.wind.mode: gaussian}}
    seeds: [3, 4]
  - name: mismatch
    mismatch: {{mass_scale: [0.9]}}
"""


def flat(value: Any, prefix: str = "") -> dict[str, Any]:
    """A JSON value as {dotted.key: leaf}, numbers in text (a CSV cell) read as floats."""
    if isinstance(value, dict):
        return {
            k: v for key, item in value.items() for k, v in flat(item, f"{prefix}{key}.").items()
        }
    if isinstance(value, list):
        return {
            k: v for i, item in enumerate(value) for k, v in flat(item, f"{prefix}{i}.").items()
        }
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            pass
    return {prefix.rstrip("."): value}


def physics(value: Any) -> dict[str, Any]:
    """:func:`flat` without the wall-clock figures."""
    return {k: v for k, v in flat(value).items() if not any(w in k for w in WALL_CLOCK)}


def stored(out: Path) -> dict[str, Any]:
    """A campaign folder's results: results.csv rows, summary.json, each run's two records."""
    with open(out / "results.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    runs = {
        f"{folder.name}/{name}": json.loads((folder / name).read_text(encoding="utf-8"))
        for folder in sorted((out / "runs").iterdir())
        for name in ("summary.json", "metrics.json")
    }
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    return {"rows": rows, "summary": summary, "runs": runs}


@runs_script("campaign.py")
def test_campaign_on_two_dask_workers_matches_the_tiltquad_command(tmp_path: Path) -> None:
    spec = tmp_path / "tiny.yaml"
    spec.write_text(TINY_CAMPAIGN)
    done = run_script("campaign.py", spec, "--workers", "2", "--out", "dask", cwd=tmp_path)
    assert "table dask/results.csv" in done.stdout
    assert TILTQUAD.is_file(), "`pip install -e .` installs the tiltquad command"
    run([TILTQUAD, "campaign", spec, "--workers", "0", "--out", "inline", "--quiet"], tmp_path)
    dask, inline = stored(tmp_path / "dask"), stored(tmp_path / "inline")
    execution = json.loads((tmp_path / "dask" / "execution.json").read_text(encoding="utf-8"))
    # --workers is capped to the machine's cores (campaign.cli.workers_for_machine).
    assert execution["workers"] == min(2, os.cpu_count() or 1)
    assert len(dask["rows"]) == 3 and [r["status"] for r in dask["rows"]] == ["ok"] * 3
    assert dask["summary"]["successes"] == 3
    a, b = physics(dask), physics(inline)
    assert a.keys() == b.keys()
    # Dask workers run BLAS at one thread, the command at this environment's count.
    assert differences(a, b) == {}
    # Each run was executed in a Dask worker process, not in the command's own process.
    for d, i in zip(dask["rows"], inline["rows"], strict=True):
        assert d["worker"] != i["worker"]


@runs_script("scenarios.py")
def test_scenarios_lists_the_shipped_files(tmp_path: Path) -> None:
    stdout = run_script("scenarios.py", cwd=tmp_path).stdout
    for path in DIAGRAMS.glob("*.yaml"):
        assert f"  {path.stem} " in stdout, path.name


def test_every_script_has_a_subprocess_test() -> None:
    scripts = sorted(path.name for path in SCRIPTS.glob("*.py"))
    assert scripts == sorted(TESTED)
    for name in TESTED.values():
        assert name.startswith("test_") and callable(globals()[name])  # collected by pytest
