"""Reliability: no lost run, no traceback, no silent success, limits on what cannot finish,
input files. One section per class; each test's docstring starts with its class:

- **Class 1, nothing computed is lost**: output locations checked before a run, SIGINT/SIGTERM
  end a run cleanly with its partial log, an output folder never mixes two runs (fresh
  temporary folder swapped in, stale temporaries cleaned, a lock against two runs at once).
- **Class 2, a run that did not work is not called a success**: ``controller_healthy``.
- **Class 3, limits on what cannot finish**, and physically inconsistent inputs.
- **Class 4, input files**: binary, non-UTF-8, folders, duplicate keys, names used as paths,
  plain numbers and the user's field names in messages, ``--quiet``.

Class 5 (campaigns on a real Dask cluster) is ``tests/campaign/test_dask_cluster.py``.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.helpers.commands import console_script
from tiltquad_drake.campaign import parse_campaign, run_campaign, write_outputs
from tiltquad_drake.campaign.cli import workers_for_machine
from tiltquad_drake.campaign.results import failure_cause
from tiltquad_drake.core.cli import simulate_main
from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.health import (
    MAX_CONSECUTIVE_FALLBACKS,
    MAX_FALLBACK_FRACTION,
    controller_health,
    longest_run,
)
from tiltquad_drake.core.output import run_lock, staged_run_dir
from tiltquad_drake.core.scenario import parse_yaml
from tiltquad_drake.vehicles import load_scenario, parse_scenario, vehicle_of

REPO = Path(__file__).resolve().parents[2]
DIAGRAMS = REPO / "diagrams"
TILTQUAD = console_script("tiltquad")
QUICK = ["--no-figures", "--no-replay", "--quiet"]


def tiltquad(
    *args: str, timeout: float = 120, cwd: Path = REPO, **kwargs
) -> subprocess.CompletedProcess:
    """``tiltquad ARGS`` in a subprocess (bounded in time), text output captured."""
    return subprocess.run(
        [TILTQUAD, *args], capture_output=True, text=True, timeout=timeout, cwd=cwd, **kwargs
    )


def one_line(stderr: str) -> str:
    """The single line of stderr (asserting it is one, and no traceback)."""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    return lines[0]


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def short_tilt(tmp_path: Path, extra: str = "", duration: float = 1.0) -> Path:
    """A short RTI tilt scenario file on the nominal path."""
    nominal = (DIAGRAMS / "tilt_nominal.yaml").read_text()
    body = nominal.replace("simulation_duration: 25.0", f"simulation_duration: {duration}")
    body = body.replace("nmpc: {solver: snopt, input_target: hover}",
                        "nmpc: {solver: rti, input_target: hover" + extra + "}")  # fmt: skip
    return write(tmp_path / "short.yaml", body)


# ---------------------------------------------------------------------------------------------
# Class 1: nothing computed is lost
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "where, message",
    [
        ("README.md", "exists and is not a folder"),
        ("README.md/run", "lies below"),
        ("/dev/null", "is a device"),
        ("/proc/tiltquad-out", "cannot be written"),
    ],
    ids=["a file", "below a file", "a device", "not writable"],
)
def test_class1_bad_out_fails_before_simulating(where, message, tmp_path):
    """Class 1: an --out that is a file, below a file, a device or not writable is one line and
    exit 2 before anything is simulated (the run would take seconds; this takes less than the
    import), and nothing is written."""
    (tmp_path / "README.md").write_text("a user's file\n")  # run here: relative --out lands here
    start = time.perf_counter()
    done = tiltquad("simulate", "tilt_nominal", "--out", where, *QUICK, cwd=tmp_path)
    assert done.returncode == 2
    assert message in one_line(done.stderr)
    assert time.perf_counter() - start < 30  # the 25 s SNOPT run is never started
    assert [p.name for p in tmp_path.iterdir()] == ["README.md"]
    assert (tmp_path / "README.md").read_text() == "a user's file\n"


def test_class1_bad_html_fails_before_recording(tmp_path):
    """Class 1: replay --html that is a folder, or below a file, fails with one line before the
    log is recorded."""
    run = tmp_path / "run"
    assert simulate_main([str(short_tilt(tmp_path)), "--out", str(run), *QUICK]) == 0
    for html, message in ((tmp_path, "is a folder"), (run / "log.npz" / "x.html", "lies below")):
        done = tiltquad("replay", str(run / "log.npz"), "--html", str(html))
        assert done.returncode == 2 and message in one_line(done.stderr)


def _kill_self_at(t_kill: float, sig: int):
    """A progress callback that sends ``sig`` to this process once the run passes ``t_kill``."""
    sent = []

    def progress(t: float) -> None:
        if t >= t_kill and not sent:
            sent.append(t)
            os.kill(os.getpid(), sig)

    return progress


@pytest.mark.parametrize(
    "name, sig",
    [("tilt_nominal", signal.SIGINT), ("illumination_constrained", signal.SIGTERM)],
    ids=["tilt SIGINT", "illumination SIGTERM"],
)
def test_class1_signal_stops_at_the_next_step_and_writes_the_partial_run(name, sig, tmp_path):
    """Class 1: SIGINT / SIGTERM during a run stop it at the next step (the simulation core, for
    both vehicles): the partial log and metrics are written, marked interrupted, not completed;
    the previous signal handlers are back afterwards."""
    scenario = load_scenario(name)
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    result = vehicle_of(scenario).run(
        scenario, tmp_path / "run", duration_s=6.0, progress=_kill_self_at(1.0, sig),
        figures=False, replay=False,
    )  # fmt: skip
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["interrupted"] == signal.Signals(sig).name
    assert metrics["completed"] is False and "interrupted by" in metrics["failure"]
    with np.load(tmp_path / "run" / "log.npz") as log:
        t_end = float(log["time"][-1])
    # Progress is reported every 0.25 s of simulated time: the run stops within one report.
    assert 1.0 <= t_end <= 1.5, t_end
    assert result.metrics["interrupted"] == signal.Signals(sig).name


def _wait_for_progress(process: subprocess.Popen, timeout: float = 120) -> None:
    """Read the progress bar on stderr until the simulation has advanced (bounded)."""
    deadline = time.monotonic() + timeout
    seen = b""
    os.set_blocking(process.stderr.fileno(), False)
    while time.monotonic() < deadline:
        chunk = process.stderr.read() or b""
        seen += chunk
        done = [float(x) for x in re.findall(rb"([0-9]+(?:\.[0-9]+)?)/600", seen)]
        if done and max(done) > 0:  # the bar "t/600" past 0: inside the simulation
            return
        if process.poll() is not None:
            break
        time.sleep(0.05)
    raise AssertionError(f"no progress seen: {seen[-300:]!r}")


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_class1_cli_exits_130_or_143_with_one_line(sig, code, tmp_path):
    """Class 1: ``tiltquad simulate`` stopped by SIGINT / SIGTERM mid-run prints one line and
    exits 130 / 143, with the partial log and metrics in --out."""
    path = short_tilt(tmp_path, duration=600.0)
    out = tmp_path / "run"
    process = subprocess.Popen(
        [TILTQUAD, "simulate", str(path), "--out", str(out), "--no-figures", "--no-replay"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO,
    )  # fmt: skip
    try:
        _wait_for_progress(process)
        process.send_signal(sig)
        _, rest = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == code
    line = rest.decode().replace("\r", "\n").strip().splitlines()[-1]
    assert "interrupted" in line and str(out) in line
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] == signal.Signals(sig).name and not metrics["completed"]


def test_class1_ctrl_c_ends_a_live_replay_with_one_line(tmp_path):
    """Class 1: Ctrl-C during a live replay (Meshcat on localhost) ends it with one line and
    exit 130, no traceback."""
    run = tmp_path / "run"
    assert simulate_main([str(short_tilt(tmp_path)), "--out", str(run), *QUICK]) == 0
    process = subprocess.Popen(
        [TILTQUAD, "replay", str(run / "log.npz"), "--wait", "0", "--speed", "0.05",
         "--no-hold"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
    )  # fmt: skip
    try:
        first = process.stdout.readline()  # "Meshcat: http://localhost:PORT": playing now
        assert first.startswith("Meshcat:"), first
        time.sleep(1.0)
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130
    lines = [x for x in stderr.strip().splitlines() if not x.startswith("INFO:drake:Meshcat")]
    assert lines == ["tiltquad replay: interrupted (Ctrl-C)"], stderr


def test_class1_a_folder_never_mixes_two_runs(tmp_path):
    """Class 1: a second run into a folder replaces it whole (no figure of the first run is
    left beside the second run's log), and an exception while writing leaves the first run's
    folder exactly as it was."""
    out = tmp_path / "run"
    path = short_tilt(tmp_path)
    assert simulate_main([str(path), "--out", str(out), "--no-replay", "--quiet"]) == 0
    first = sorted(p.name for p in out.iterdir())
    assert any(name.endswith(".png") for name in first)
    assert simulate_main([str(path), "--out", str(out), *QUICK]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["log.npz", "metrics.json", "timing.npz"]
    snapshot = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(RuntimeError, match="disk full"), staged_run_dir(out) as stage:
        (stage / "log.npz").write_bytes(b"half a run")
        raise RuntimeError("disk full")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == snapshot
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "short.yaml"]


def test_class1_stale_temporaries_are_cleaned_and_foreign_folders_refused(tmp_path):
    """Class 1: the temporary folders of a killed run are removed by the next run; a folder
    holding anything but a run's outputs is refused, not replaced."""
    out = tmp_path / "run"
    (tmp_path / ".run.tmp-999-abc").mkdir()
    (tmp_path / ".run.tmp-999-abc" / "log.npz").write_bytes(b"killed mid-run")
    (tmp_path / ".run.old-998").mkdir()
    with staged_run_dir(out) as stage:
        (stage / "metrics.json").write_text("{}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match=r"holds files that are not a run's outputs \('notes"):
        with staged_run_dir(out):
            pass
    done = tiltquad("simulate", "tilt_nominal", "--out", str(REPO), *QUICK)
    assert done.returncode == 2 and "not a run's outputs" in one_line(done.stderr)


def test_class1_two_runs_into_one_folder_are_refused(tmp_path):
    """Class 1: while a run holds a folder's lock, a second run into it is refused with one
    clear line naming the holder; the lock is gone after the first run."""
    out = tmp_path / "run"
    with run_lock(out):
        done = tiltquad("simulate", str(short_tilt(tmp_path)), "--out", str(out), *QUICK)
        assert done.returncode == 2
        line = one_line(done.stderr)
        assert "being written by another run" in line and f"pid {os.getpid()}" in line
    assert not out.exists() and not (tmp_path / ".run.lock").exists()
    assert simulate_main([str(short_tilt(tmp_path)), "--out", str(out), *QUICK]) == 0


# ---------------------------------------------------------------------------------------------
# Class 2: a run that did not work is not called a success
# ---------------------------------------------------------------------------------------------


def test_class2_health_rule_against_a_direct_count():
    """Class 2: controller_healthy follows the documented rule (< 5 % fallback steps, at most
    10 in a row), checked against a brute-force count of runs on random and edge cases."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        flags = rng.random(int(rng.integers(0, 400))) < rng.choice([0.01, 0.04, 0.3])
        brute, run = 0, 0
        for f in flags:
            run = run + 1 if f else 0
            brute = max(brute, run)
        assert longest_run(flags) == brute
        health = controller_health(flags)
        fraction = flags.mean() if flags.size else 0.0
        assert health["controller_healthy"] == (
            fraction < MAX_FALLBACK_FRACTION and brute <= MAX_CONSECUTIVE_FALLBACKS
        )
    eleven = np.zeros(1000, bool)
    eleven[100:111] = True  # 1.1 %, but 11 in a row
    assert not controller_health(eleven)["controller_healthy"]
    ten = np.zeros(1000, bool)
    ten[100:110] = True
    assert controller_health(ten)["controller_healthy"]


@pytest.mark.parametrize(
    "text",
    [
        "tilt:\n  nmpc: {solver: rti, max_iterations: 0}\n",
        "tilt:\n  nmpc: {solver: rti, quaternion_stabilization: 1.0e9}\n",
        "illumination:\n  mpc: {osqp_max_iter: 1, soft_constraints: false}\n",
    ],
    ids=["tilt max_iterations 0", "tilt absurd gain", "illumination OSQP starved"],
)
def test_class2_a_failing_controller_is_unhealthy_and_warned(text, tmp_path):
    """Class 2: a run whose controller fails on most steps is completed (it reached its end) but
    ``controller_healthy`` false, and the command prints one warning line (even with --quiet)."""
    path = write(tmp_path / "bad.yaml", f"name: bad\nsimulation_duration: 1.5\n{text}")
    out = tmp_path / "run"
    done = tiltquad("simulate", str(path), "--out", str(out), *QUICK)
    if done.returncode == 2 and "unknown key" in done.stderr:
        pytest.fail(f"the scenario must load: {done.stderr}")
    assert done.returncode == 0, done.stderr
    line = one_line(done.stderr)
    assert line.startswith("tiltquad simulate: warning: the controller was not healthy")
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["controller_healthy"] is False
    assert metrics["controller_fallback_fraction"] >= MAX_FALLBACK_FRACTION or (
        metrics["controller_fallback_max_consecutive"] > MAX_CONSECUTIVE_FALLBACKS
    )


@pytest.mark.parametrize("name", ["tilt_nominal", "illumination_constrained"])
def test_class2_shipped_runs_are_healthy(name, tmp_path):
    """Class 2: the shipped scenarios' controllers are healthy (no fallback step)."""
    out = tmp_path / name
    assert simulate_main([name, "--duration", "2", "--out", str(out), *QUICK]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["controller_healthy"] is True
    assert metrics["controller_fallback_fraction"] == 0.0


def test_class2_campaigns_count_unhealthy_runs_as_failures(tmp_path):
    """Class 2: a campaign run with an unhealthy controller is not a success: its failure cause
    is ``controller unhealthy`` in results.csv and summary.json; results stored before the key
    existed stay successes."""
    campaign = parse_campaign(
        "campaign: health\nscenario: tilt_nominal.yaml\nduration_s: 1.0\n"
        "set: {tilt.nmpc.solver: rti}\n"
        "groups:\n  - name: ok\n    values: {tilt.nmpc.max_iterations: [10]}\n"
        "  - name: starved\n    values: {tilt.nmpc.max_iterations: [0]}\n",
        base_dir=DIAGRAMS,
    )
    run_campaign(campaign, tmp_path, workers=0)
    summary, _ = write_outputs(campaign, tmp_path)
    assert summary["successes"] == 1
    assert summary["failures_by_cause"] == {"controller unhealthy": 1}
    old = {"status": "ok", "metrics": {"completed": True}, "log_summary": {}}
    assert failure_cause(old) is None
    assert failure_cause({**old, "metrics": {"completed": True, "controller_healthy": False}})


# ---------------------------------------------------------------------------------------------
# Class 3: limits on what cannot finish; physically inconsistent inputs
# ---------------------------------------------------------------------------------------------

T = "name: t\ntilt:\n"
IL = "name: t\nillumination:\n"
LIMITS = {
    "duration": ("name: t\nsimulation_duration: 1.0e9\ntilt: {}\n",
                 r"simulation_duration must be <= 3600\.0, got 1000000000\.0 \(a judgement"),
    "tilt horizon": (T + "  nmpc: {horizon: 100000}\n", r"tilt\.nmpc\.horizon must be <= 100"),
    "tilt period": (T + "  nmpc: {sample_period_s: 1.0e-6}\n  planner: {sample_period_s: "
                    "1.0e-6}\n", r"sample_period_s must be >= 0\.001, got 1e-06"),
    "tilt mass": (T + "  vehicle: {mass_kg: 1.0e6}\n",
                  r"tilt\.vehicle\.mass_kg must be in \[0\.01, 100\.0\], got 1000000\.0"),
    "mismatch": (T + "  mismatch: {mass_scale: 1.0e9}\n", r"mismatch\.mass_scale must be in"),
    "lamp": (IL + "  lamp: {intensity_cd: 1.0e12}\n", r"illumination\.lamp\.intensity_cd must"),
    "illumination mass": (IL + "  quadrotor: {mass_kg: 1.0e5, max_thrust_n: 1.0e9}\n",
                          r"illumination\.quadrotor\.mass_kg must be in"),
    "illumination horizon": (IL + "  mpc: {prediction_horizon: 100000}\n",
                             r"mpc\.prediction_horizon must be <= 200"),
    # physically inconsistent
    "tilt inertia triangle": (T + "  vehicle: {inertia_diagonal_kg_m2: [0.01, 0.01, 0.05]}\n",
                              r"triangle inequality.*\[0\.01, 0\.01, 0\.05\]"),
    "illumination inertia triangle": (IL + "  quadrotor: {inertia_kg_m2: [0.01, 0.01, 0.1]}\n",
                                      r"illumination\.quadrotor\.inertia_kg_m2.*triangle"),
    "ceiling below a waypoint": (T + "  room: {size_m: [10, 10, 3.0], walls: [], window: null}\n",
                                 r"planner\.waypoints_m\[3\] = \[6\.5, 8\.5, 3\.75\] is "
                                 r"outside the room: .* z in \[0\.0, 3\.0\) m"),
    "ceiling below the start": (T + "  room: {size_m: [10, 10, 1.2], walls: [], window: null,"
                                " target_m: [9, 9, 1]}\n  initial_position_m: [2.0, 2.0, 1.5]\n",
                                r"initial_position_m = \[2\.0, 2\.0, 1\.5\] \(the start\) is in "
                                r"collision with ceiling"),
    "waypoint in a wall": (T + "  planner:\n    waypoints_m: [[2, 2, 1.5], [5, 5, 1.0], [9, 9, 1]]"
                           "\n    waypoint_times_s: [0, 10, 20]\n",
                           r"waypoints_m\[1\] = \[5\.0, 5\.0, 1\.0\] is inside window_sill or "
                           r"its inflation.*fly_into_obstacles"),
    "waypoint in a wall's inflation": (
        T + "  planner:\n    waypoints_m: [[2, 2, 1.5], [9.8, 2.0, 1.0], [9, 9, 1]]\n"
        "    waypoint_times_s: [0, 10, 20]\n", r"waypoints_m\[1\] .* is inside east_wall"),
}  # fmt: skip


@pytest.mark.parametrize("text, pattern", LIMITS.values(), ids=LIMITS.keys())
def test_class3_limits_and_inconsistent_inputs_are_rejected_up_front(text, pattern):
    """Class 3: a value that would make a run endless or describe no vehicle, or an input that is
    physically inconsistent, is one ConfigError with the allowed range and why."""
    with pytest.raises(ConfigError, match=pattern) as info:
        parse_scenario(text)
    assert "np.float" not in str(info.value)


def test_class3_the_opt_in_flies_into_an_obstacle(tmp_path):
    """Class 3: with planner.fly_into_obstacles a waypoint in a wall is accepted (the shipped
    tilt_seed_path.yaml opts in), and the run records the collision."""
    text = LIMITS["waypoint in a wall"][0]
    scenario = parse_scenario(text.replace("  planner:\n", "  planner:\n    fly_into_obstacles: "
                                           "true\n"))  # fmt: skip
    assert scenario.tilt.planner.fly_into_obstacles
    assert load_scenario("tilt_seed_path").tilt.planner.fly_into_obstacles


@pytest.mark.parametrize(
    "args, pattern",
    [
        (["simulate", "tilt_nominal", "--duration", "1e9"], r"--duration must be <= 3600"),
        (["replay", "README.md", "--fps", "1e9"], r"--fps must be in \[1\.0, 240\.0\]"),
        (["replay", "README.md", "--speed", "1e-9"], r"--speed must be in \[0\.01, 100\.0\]"),
    ],
    ids=["--duration", "--fps", "--speed"],
)
def test_class3_command_line_limits(args, pattern, tmp_path):
    """Class 3: flags that would never finish are one line and exit 2, at once."""
    never = tmp_path / "never"
    done = tiltquad(*args, *(["--out", str(never)] if args[0] == "simulate" else []))
    assert done.returncode == 2 and re.search(pattern, one_line(done.stderr))
    assert not never.exists()


def test_class3_campaign_sizes(tmp_path):
    """Class 3: a campaign of more runs than the bound fails at once (not after expanding a
    trillion seeds)."""
    huge = "campaign: big\nscenario: tilt_nominal.yaml\ngroups:\n  - name: s\n    seeds: {count: "
    start = time.perf_counter()
    with pytest.raises(ConfigError, match=r"count must be an integer in \[1, 10000\]"):
        parse_campaign(huge + "1000000000000}\n", base_dir=DIAGRAMS)
    with pytest.raises(ConfigError, match=r"more than 10000 "):
        parse_campaign(
            "campaign: big\nscenario: tilt_nominal.yaml\ngroups:\n  - name: v\n    values: "
            "{tilt.wind.sigma_n: "
            + str([0.1] * 400)
            + ", tilt.wind.seed: "
            + str([1] * 400)
            + "}\n",
            base_dir=DIAGRAMS,
        )
    assert time.perf_counter() - start < 10


def test_class3_workers_above_the_cores_are_capped_with_a_note(tmp_path, monkeypatch, capsys):
    """Class 3: --workers above the machine's cores is capped to them, with a note (not with
    --quiet); up to the cores, or unset (all cores), it is kept. The cores are monkeypatched:
    the test starts no worker on any machine."""
    monkeypatch.setattr(os, "cpu_count", lambda: 4)
    assert workers_for_machine(5, "tiltquad campaign", quiet=False) == 4
    note = "tiltquad campaign: note: --workers 5 is more than this machine's 4 cores; using 4\n"
    assert capsys.readouterr().err == note
    assert workers_for_machine(5, "tiltquad campaign", quiet=True) == 4
    for asked in (4, 1, 0, None):
        assert workers_for_machine(asked, "tiltquad campaign", quiet=False) == asked
    assert capsys.readouterr().err == ""
    monkeypatch.undo()
    # The command prints it too: --report-only runs nothing, so no worker is started.
    cores = os.cpu_count() or 1
    campaign = write(tmp_path / "c.yaml", f"campaign: tiny\nscenario: {DIAGRAMS}/tilt_open_loop"
                     ".yaml\nduration_s: 0.2\ngroups:\n  - name: g\n    seeds: [0]\n")  # fmt: skip
    done = tiltquad("campaign", str(campaign), "--workers", str(cores + 1), "--report-only",
                    "--out", str(tmp_path / "o"))  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert f"--workers {cores + 1} is more than this machine's {cores} cores" in done.stderr


# ---------------------------------------------------------------------------------------------
# Class 4: input files
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "content, pattern",
    [
        (b"\x00\x01\x02binary", "is a binary file"),
        (b"name: caf\xe9\ntilt: {}\n", r"is not UTF-8 text \(byte 9: 0xe9\)"),
        (None, "is a folder, not a file"),
    ],
    ids=["binary", "latin-1", "folder"],
)
@pytest.mark.parametrize("command", ["simulate", "campaign"])
def test_class4_unreadable_files_are_one_line(command, content, pattern, tmp_path):
    """Class 4: a binary or non-UTF-8 file, or a folder, as a scenario or a campaign: one line,
    exit 2, nothing written."""
    path = tmp_path / "in.yaml"
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    done = tiltquad(command, str(path), "--out", str(tmp_path / "out"))
    assert done.returncode == 2 and re.search(pattern, one_line(done.stderr))
    assert not (tmp_path / "out").exists()


DUPLICATES = {
    "top level": ("name: a\nname: b\ntilt: {}\n", r"key 'name' is given twice \(lines 1 and 2\)"),
    "a section": (T + "  vehicle: {mass_kg: 1.0}\n  nmpc: {}\n  vehicle: {}\n",
                  r"key 'tilt\.vehicle' is given twice \(lines 3 and 5\)"),
    "deep": (T + "  vehicle:\n    mass_kg: 1.0\n    mass_kg: 2.0\n",
             r"key 'tilt\.vehicle\.mass_kg' is given twice"),
}  # fmt: skip


@pytest.mark.parametrize("text, pattern", DUPLICATES.values(), ids=DUPLICATES.keys())
def test_class4_duplicate_keys_at_any_depth(text, pattern):
    """Class 4: a key given twice in one mapping, at any depth, is an error naming its path and
    lines (YAML's last-one-wins would hide the first)."""
    with pytest.raises(ConfigError, match=pattern):
        parse_scenario(text)


def test_class4_duplicate_keys_in_campaigns(tmp_path):
    """Class 4: the same for campaign files, in a group's axis and in the top level."""
    head = "campaign: c\nscenario: tilt_nominal.yaml\n"
    with pytest.raises(ConfigError, match=r"key 'groups\[0\]\.seeds\.count' is given twice"):
        parse_campaign(head + "groups:\n  - name: g\n    seeds: {count: 2, count: 3}\n",
                       base_dir=DIAGRAMS)  # fmt: skip
    with pytest.raises(ConfigError, match=r"key 'scenario' is given twice"):
        parse_campaign(head + "scenario: x.yaml\ngroups: []\n", base_dir=DIAGRAMS)
    assert parse_yaml("a: {b: 1}\nc: {b: 2}\n", "f") == {"a": {"b": 1}, "c": {"b": 2}}


@pytest.mark.parametrize("name", ["../../x", "ABSOLUTE/x", "a/b", ".hidden", ""])
def test_class4_names_must_be_plain_file_names(name, tmp_path):
    """Class 4: a scenario or campaign name used as a path is refused with one line (it names
    the output folder and would write outside out/). Run in tmp_path/work: out/../../x is
    tmp_path/x; ABSOLUTE stands for tmp_path."""
    name = name.replace("ABSOLUTE", str(tmp_path))
    work = tmp_path / "work"
    work.mkdir()
    scenario = write(tmp_path / "s.yaml", f"name: '{name}'\ntilt: {{}}\n")
    done = tiltquad("simulate", str(scenario), *QUICK, cwd=work)
    assert done.returncode == 2
    assert "name" in one_line(done.stderr)
    campaign = write(tmp_path / "c.yaml", f"campaign: '{name}'\nscenario: {DIAGRAMS}/"
                     "tilt_open_loop.yaml\ngroups:\n  - name: g\n    seeds: [0]\n")  # fmt: skip
    done = tiltquad("campaign", str(campaign), cwd=work)
    assert done.returncode == 2 and "campaign" in one_line(done.stderr)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml", "s.yaml", "work"]
    assert list(work.iterdir()) == []


@pytest.mark.parametrize(
    "text, wants, never",
    [
        (
            T + "  nmpc: {sample_period_s: 0.5}\n  planner: {sample_period_s: 0.5}\n",
            r"tilt\.planner\.sample_period_s = 0\.5 s leaves 50 reference samples",
            None,
        ),
        (
            T + "  vehicle: {inertia_diagonal_kg_m2: [0.02, 0.02, 0.02], inertia_products_kg_m2: "
            "[0.03, 0.0, 0.0]}\n",
            r"eigenvalues \[-0\.01, 0\.02, 0\.05\]",
            None,
        ),
        (
            T
            + "  planner: {waypoints_m: [[2, 2, 1.5], [20.0, 2, 1]], waypoint_times_s: [0, 20]}\n",
            r"waypoints_m\[1\] = \[20\.0, 2\.0, 1\.0\] is outside the room",
            None,
        ),
    ],
    ids=["Ts too long", "inertia", "waypoint outside"],
)
def test_class4_messages_plain_numbers_and_the_users_field(text, wants, never):
    """Class 4: messages print plain numbers (never ``np.float64(...)``), name the field the user
    wrote (a too-long Ts names sample_period_s, not filter_range_1based first), and no helper."""
    with pytest.raises(ConfigError) as info:
        parse_scenario(text)
    message = str(info.value)
    assert re.search(wants, message), message
    assert "np.float" not in message and "np.int" not in message and " _" not in message


def test_class4_quiet_is_quiet_and_the_summary_is_short(tmp_path):
    """Class 4: --quiet prints nothing (no Meshcat line while recording replay.html, no
    warning); the default summary is a few lines, the full metrics are in the file."""
    path = short_tilt(tmp_path)  # its path passes near the sill: a ClearanceWarning
    quiet = tiltquad("simulate", str(path), "--out", str(tmp_path / "q"), "--quiet",
                     "--no-figures")  # fmt: skip
    assert quiet.returncode == 0 and quiet.stdout == "" and quiet.stderr == ""
    assert (tmp_path / "q" / "replay.html").is_file()
    loud = tiltquad("simulate", str(path), "--out", str(tmp_path / "l"), "--no-figures",
                    "--no-replay")  # fmt: skip
    assert loud.returncode == 0
    lines = loud.stdout.strip().splitlines()
    assert len(lines) <= 5 and lines[0].startswith("tilt_nominal: completed")
    assert "metrics.json" in lines[-1] and "{" not in loud.stdout
    full = tiltquad("simulate", str(path), "--out", str(tmp_path / "f"), "--metrics", *QUICK)
    assert json.loads(full.stdout) == json.loads((tmp_path / "f" / "metrics.json").read_text())


def test_class4_quiet_silences_native_solver_lines(tmp_path):
    """Class 4: a solver's own C-level lines (OSQP's "ERROR in LDL_factor ... non-convex", 50
    of them in this 1 s run, printed below Python) are gone under --quiet; the run's one
    warning line stays. Without --quiet they are shown."""
    weights = "[1.0e12, 1.0e12, 1.0e12, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"
    nmpc = f"{{solver: rti, rti_qp_solver: osqp, state_weights: {weights}}}"
    text = f"name: absurd\nsimulation_duration: 1.0\ntilt:\n  nmpc: {nmpc}\n"
    path = write(tmp_path / "absurd.yaml", text)
    quiet = tiltquad("simulate", str(path), "--out", str(tmp_path / "q"), *QUICK)
    assert quiet.returncode == 0 and quiet.stdout == ""
    assert one_line(quiet.stderr).startswith("tiltquad simulate: warning: the controller was not")
    loud = tiltquad("simulate", str(path), "--out", str(tmp_path / "l"), "--no-figures",
                    "--no-replay")  # fmt: skip
    assert "ERROR in LDL_factor" in loud.stdout


def test_class4_native_silencing_keeps_python_output_around_it():
    """Class 4: inside ``native_stdout_silenced`` a write to file descriptor 1 (what C's
    printf does) is dropped; Python's output before and after it arrives, in order."""
    script = (
        "import os\nfrom tiltquad_drake.core.native_output import native_stdout_silenced\n"
        "print('before')\nwith native_stdout_silenced():\n    os.write(1, b'native\\n')\n"
        "    print('inside')\nprint('after')\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60)  # fmt: skip
    assert done.returncode == 0 and done.stdout == "before\nafter\n"
    closed = (  # a daemon's closed stdout: nothing to silence, and no error
        "import os, sys\nfrom tiltquad_drake.core.native_output import native_stdout_silenced\n"
        "os.close(1)\nsys.stdout = None\nwith native_stdout_silenced():\n    pass\n"
    )
    done = subprocess.run([sys.executable, "-c", closed], capture_output=True, text=True,
                          timeout=60)  # fmt: skip
    assert done.returncode == 0 and done.stderr == ""


def test_class4_native_silencing_nests_across_threads():
    """Class 4: descriptor 1 is process-wide and a Dask worker may run campaign runs in threads:
    overlapping blocks keep it silenced until the last one ends, then restore it once (two
    threads whose blocks overlap, then a print)."""
    script = (
        "import os, threading\n"
        "from tiltquad_drake.core.native_output import native_stdout_silenced\n"
        "a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()\n"
        "def a():\n    with native_stdout_silenced():\n        a_in.set(); b_in.wait()\n"
        "    a_out.set()\n"
        "def b():\n    a_in.wait()\n    with native_stdout_silenced():\n        b_in.set()\n"
        "        a_out.wait(); os.write(1, b'leak\\n')\n"
        "ts = [threading.Thread(target=f) for f in (a, b)]\n"
        "[t.start() for t in ts]; [t.join() for t in ts]\n"
        "print('restored', flush=True)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60)  # fmt: skip
    assert done.returncode == 0 and done.stdout == "restored\n", done.stderr
