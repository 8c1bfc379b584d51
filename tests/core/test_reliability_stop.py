"""Reliability of stopping, class 2: every command stops when asked.

Every test here belongs to class 2 (its docstring starts with its part). Each one runs the
command in a subprocess and sends a real signal once the process has printed a known line or a
file has appeared; the waits are bounded, no test asserts on a duration.

- **Comparisons**: ``compare`` and ``compare-illumination`` stop on Ctrl-C / SIGTERM with exit
  130 / 143, keep the runs so far and write no table (never a table with the interrupted run).
- **Real-time pacing**: a scenario with ``simulator: {target_realtime_rate: 1e-6}`` stops on
  SIGINT and SIGTERM (the pacing sleeps in slices a signal ends, not in Drake's C++ sleep).
- **Campaigns**: SIGTERM names itself and exits 143 (in process and on a local cluster);
  Ctrl-C of a local-cluster campaign is one line, whenever it comes, also while the workers
  start.
- **Start-up and replay**: Ctrl-C or SIGTERM while the command is still importing is one line;
  Ctrl-C in a live replay's "serving until Ctrl-C" says it stopped and exits 130 (SIGTERM 143),
  and while recording ``--html`` writes nothing.
"""

from __future__ import annotations

import contextlib
import glob
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers.commands import console_script
from tiltquad_drake.core.cli import simulate_main

REPO = Path(__file__).resolve().parents[2]
DIAGRAMS = REPO / "diagrams"
TILTQUAD = console_script("tiltquad")
#: Longest wait for a known line or file, and for a process to end once signalled (s).
WAIT_S = 240.0
NAMES = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM"}
SIGNALS = pytest.mark.parametrize(
    "sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"]
)


class Command:
    """A ``tiltquad`` (or Python) subprocess whose stdout and stderr are read as they come."""

    def __init__(self, args: list[str], *, python: bool = False, group: bool = False) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-c", *args] if python else [TILTQUAD, *args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO,
            start_new_session=group,  # its own process group: signalled as a terminal does
        )  # fmt: skip
        for stream in (self.process.stdout, self.process.stderr):
            os.set_blocking(stream.fileno(), False)
        self.out, self.err = b"", b""
        self.grouped = group
        self.deadline = time.monotonic() + WAIT_S

    def _read(self) -> None:
        self.out += self.process.stdout.read() or b""
        self.err += self.process.stderr.read() or b""

    def wait_for(self, text: str = "", path: str = "") -> None:
        """Until stdout or stderr holds ``text``, or a file matches the glob ``path``."""
        while time.monotonic() < self.deadline:
            self._read()
            if text and text.encode() in self.out + self.err:
                return
            if path and glob.glob(path):
                return
            assert self.process.poll() is None, self.stderr
            time.sleep(0.01)
        raise AssertionError(f"never saw {text or path!r}: {self.stderr[-500:]!r}")

    def signal(self, sig: int, group: bool = False) -> None:
        (os.killpg if group else os.kill)(self.process.pid, sig)

    def finish(self) -> int:
        """Wait for the exit (bounded); return the exit code. What is left of the process (or
        of its group) is killed."""
        try:
            while self.process.poll() is None and time.monotonic() < self.deadline + 60:
                self._read()
                time.sleep(0.02)
        finally:
            if self.process.poll() is None:
                self.process.kill()
            self.process.wait()
            if self.grouped:  # a worker the command left behind (none should be)
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.process.pid, signal.SIGKILL)
        self._read()
        return self.process.returncode

    @property
    def stderr(self) -> str:
        return self.err.decode(errors="replace").replace("\r", "\n")

    def lines(self) -> list[str]:
        """stderr's lines, the progress bar's and Meshcat's INFO line aside."""
        return [
            ln
            for ln in self.stderr.splitlines()
            if ln.strip() and not ln.startswith("INFO:drake:Meshcat") and "|" not in ln
        ]


def stage_of(out: Path) -> str:
    """The glob of ``out``'s temporary folder (where a command writes before the swap)."""
    return f"{glob.escape(str(out.parent))}/.{glob.escape(out.name)}.tmp-*"


def scenario_copy(tmp_path: Path, source: str, name: str, duration: float, extra: str = "") -> Path:
    """A copy of a shipped scenario, renamed, with its own duration."""
    text = (DIAGRAMS / f"{source}.yaml").read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith(("name:", "simulation_duration:"))]
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"name: {name}\nsimulation_duration: {duration}\n{extra}" + "\n".join(lines))
    return path


# ---------------------------------------------------------------------------------------------
# Comparisons
# ---------------------------------------------------------------------------------------------


@SIGNALS
def test_class2_compare_illumination_stops_and_keeps_the_finished_runs(sig, code, tmp_path):
    """Class 2, comparisons: a signal once the first run is in the comparison's folder (the
    second, 300 s long, is starting or running) ends compare-illumination with 130 / 143 and one
    line naming the runs kept; no comparison table is written, no temporary folder left."""
    first = scenario_copy(tmp_path, "illumination_constrained", "first", 1.0)
    second = scenario_copy(tmp_path, "illumination_unconstrained", "second", 300.0)
    out = tmp_path / "cmp"
    command = Command(["compare-illumination", "--scenarios", str(first), str(second),
                       "--out", str(out), "--quiet"])  # fmt: skip
    command.wait_for(path=f"{stage_of(out)}/first/metrics.json")
    command.signal(sig)
    assert command.finish() == code, command.stderr
    lines = command.lines()
    assert len(lines) == 1 and "Traceback" not in command.stderr, command.stderr
    assert lines[0].startswith(f"tiltquad compare-illumination: interrupted ({NAMES[sig]}); the ")
    assert lines[0].endswith(f"in {out}; no table was written")
    kept = sorted(p.name for p in out.iterdir())
    assert "first" in kept and not {"comparison.md", "comparison.json"} & set(kept)
    assert json.loads((out / "first" / "metrics.json").read_text())["completed"] is True
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cmp", "first.yaml", "second.yaml"]


def test_class2_compare_stops_and_keeps_the_finished_runs(tmp_path):
    """Class 2, comparisons: Ctrl-C once tilt_nominal is in the comparison's folder ends
    ``tiltquad compare`` with 130 and one line; tilt_nominal is kept, no compare.md."""
    out = tmp_path / "cmp"
    command = Command(["compare", "--solver", "rti", "--duration", "4", "--out", str(out)])
    command.wait_for(path=f"{stage_of(out)}/tilt_nominal/metrics.json")
    command.signal(signal.SIGINT)
    assert command.finish() == 130, command.stderr
    lines = command.lines()
    assert len(lines) == 1 and lines[0].startswith("tiltquad compare: interrupted (Ctrl-C); the")
    assert "tilt_nominal" in lines[0] and lines[0].endswith("no table was written")
    kept = sorted(p.name for p in out.iterdir())
    assert "tilt_nominal" in kept and "compare.md" not in kept


# ---------------------------------------------------------------------------------------------
# Real-time pacing
# ---------------------------------------------------------------------------------------------


@SIGNALS
def test_class2_a_paced_simulation_stops_when_asked(sig, code, tmp_path):
    """Class 2, real-time pacing: at target_realtime_rate 1e-6 (the first step alone would take
    minutes), a signal once the simulation has started (the bar shows t = 0.0) stops it: exit
    130 / 143, one line, the partial log and metrics written, marked interrupted."""
    path = scenario_copy(tmp_path, "tilt_open_loop", "slow", 2.0,
                         "simulator: {target_realtime_rate: 1.0e-6}\n")  # fmt: skip
    out = tmp_path / "run"
    command = Command(["simulate", str(path), "--out", str(out), "--no-figures", "--no-replay"])
    command.wait_for("0.0/2.0")  # the bar's first update, from inside the simulation
    command.signal(sig)
    assert command.finish() == code, command.stderr
    lines = [ln for ln in command.lines() if "Warning" not in ln and "WaypointPlanner" not in ln]
    assert lines[-1] == (
        f"tiltquad simulate: interrupted ({NAMES[sig]}) at t = 0.000 s; the partial log and "
        f"metrics are in {out}"
    )
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] == signal.Signals(sig).name and not metrics["completed"]


def test_class2_a_paced_campaign_stops_when_asked(tmp_path):
    """Class 2, real-time pacing: an in-process campaign of paced runs stops on SIGTERM (exit
    143, one line naming SIGTERM); nothing half-stored."""
    slow = scenario_copy(tmp_path, "tilt_open_loop", "slow", 2.0,
                         "simulator: {target_realtime_rate: 1.0e-6}\n")  # fmt: skip
    campaign = tmp_path / "c.yaml"
    campaign.write_text(f"campaign: paced\nscenario: {slow}\ngroups:\n  - name: g\n"
                        "    seeds: [0, 1]\n")  # fmt: skip
    out = tmp_path / "camp"
    command = Command(["campaign", str(campaign), "--workers", "0", "--out", str(out)])
    command.wait_for("0/2")  # the run-count bar: the first run is starting
    command.signal(signal.SIGTERM)
    assert command.finish() == 143, command.stderr
    assert command.lines()[-1] == (
        f"tiltquad campaign: interrupted (SIGTERM); finished runs are stored in {out}; run the "
        "same command to resume"
    )
    assert not list(out.glob("runs/*/summary.json"))


# ---------------------------------------------------------------------------------------------
# Campaigns
# ---------------------------------------------------------------------------------------------


def campaign_file(tmp_path: Path, duration: float = 30.0, count: int = 6) -> Path:
    path = tmp_path / "c.yaml"
    path.write_text(
        f"campaign: stop\nscenario: {DIAGRAMS}/tilt_open_loop.yaml\nduration_s: {duration}\n"
        f"groups:\n  - name: g\n    seeds: {{first: 0, count: {count}}}\n"
    )
    return path


@pytest.mark.parametrize("workers", ["0", "2"])
def test_class2_sigterm_to_a_campaign_names_it(workers, tmp_path):
    """Class 2, campaigns: SIGTERM once a run is stored (in process, and on a local cluster of
    two workers) prints "interrupted (SIGTERM)" and exits 143; the same command resumes."""
    out = tmp_path / "camp"
    command = Command(["campaign", str(campaign_file(tmp_path)), "--workers", workers,
                       "--out", str(out), "--quiet"])  # fmt: skip
    command.wait_for(path=f"{glob.escape(str(out))}/runs/*/summary.json")
    command.signal(signal.SIGTERM)
    assert command.finish() == 143, command.stderr
    assert command.lines() == [
        f"tiltquad campaign: interrupted (SIGTERM); finished runs are stored in {out}; run the "
        "same command to resume"
    ]
    stored = len(list(out.glob("runs/*/summary.json")))
    assert 1 <= stored < 6


@pytest.mark.parametrize(
    "when", ["as the folder is claimed", "as the workers start", "with runs in flight"]
)
def test_class2_ctrl_c_of_a_local_cluster_campaign_is_one_line(when, tmp_path):
    """Class 2, campaigns: Ctrl-C sent to the whole process group (as a terminal does) of a
    campaign on a local cluster prints one line and exits 130, whether it comes as the folder's
    lock appears, while the worker processes start (one is seen), or with runs in flight (the
    campaign's manifest written): never a worker's traceback."""
    out = tmp_path / "camp"
    command = Command(["campaign", str(campaign_file(tmp_path)), "--workers", "2",
                       "--out", str(out), "--quiet"], group=True)  # fmt: skip
    if when == "as the folder is claimed":
        command.wait_for(path=f"{glob.escape(str(tmp_path))}/.camp.lock")
    elif when == "as the workers start":
        command.wait_for(path=f"{glob.escape(str(tmp_path))}/.camp.lock")
        while not _workers(command.process.pid) and time.monotonic() < command.deadline:
            time.sleep(0.005)
        assert _workers(command.process.pid), "no worker process was seen starting"
    else:
        command.wait_for(path=f"{glob.escape(str(out))}/campaign.json")
    command.signal(signal.SIGINT, group=True)
    assert command.finish() == 130, command.stderr
    assert len(command.lines()) == 1 and "Traceback" not in command.stderr, command.stderr
    assert command.lines()[0].startswith("tiltquad campaign: interrupted (Ctrl-C); ")


def _workers(pid: int) -> list[int]:
    """The worker processes ``pid`` has spawned (multiprocessing's ``spawn_main``; its resource
    tracker is not one), from /proc."""
    found = []
    for stat in glob.glob("/proc/[0-9]*/stat"):
        folder = Path(stat).parent
        try:
            parent = int(Path(stat).read_text().rsplit(")", 1)[1].split()[1])
            spawned = b"spawn_main" in (folder / "cmdline").read_bytes()
        except (OSError, ValueError, IndexError):
            continue
        if parent == pid and spawned:
            found.append(int(folder.name))
    return found


# ---------------------------------------------------------------------------------------------
# Start-up and replay
# ---------------------------------------------------------------------------------------------


def startup_script(out: Path, entry: str) -> str:
    """Python that imports the light modules, prints "ready", then runs ``entry`` (which imports
    pydrake and the vehicles: seconds)."""
    campaign = str(DIAGRAMS / "campaign_illumination.yaml")
    return (
        "import sys\nimport tiltquad_drake.core.interrupts\nfrom tiltquad_drake.core import cli\n"
        f"OUT = {str(out)!r}\nsys.argv = ['campaign.py', {campaign!r}, '--out', OUT]\n"
        f"print('ready', flush=True)\nsys.exit({entry})\n"
    )


@pytest.mark.parametrize(
    "entry, sig, code",
    [
        ("cli.main(['simulate', 'tilt_nominal', '--out', OUT])", signal.SIGINT, 130),
        ("cli.main(['simulate', 'tilt_nominal', '--out', OUT])", signal.SIGTERM, 143),
        ("cli.run_command('campaign', 'campaign.py')", signal.SIGINT, 130),
    ],
    ids=["tiltquad SIGINT", "tiltquad SIGTERM", "scripts/campaign.py SIGINT"],
)
def test_class2_a_signal_while_importing_is_one_line(entry, sig, code, tmp_path):
    """Class 2, start-up: Ctrl-C or SIGTERM while the command imports pydrake and the vehicles
    (``tiltquad``, and a script's ``run_command``) is one line, exit 130 / 143, nothing
    written."""
    out = tmp_path / "never"
    command = Command([startup_script(out, entry)], python=True)
    command.wait_for("ready")
    command.signal(sig)
    assert command.finish() == code, command.stderr
    prog = "campaign.py" if "run_command" in entry else "tiltquad simulate"
    assert command.lines() == [f"{prog}: interrupted ({NAMES[sig]}); nothing was written"]
    assert not out.exists()


@pytest.fixture(scope="module")
def log_path(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("replay") / "run"
    argv = ["tilt_open_loop", "--duration", "4", "--out", str(out), "--quiet", "--no-figures",
            "--no-replay"]  # fmt: skip
    assert simulate_main(argv) == 0
    return out / "log.npz"


@SIGNALS
def test_class2_a_live_replay_says_it_stopped(sig, code, log_path):
    """Class 2, replay: a signal while a live replay is "serving until Ctrl-C" ends it with one
    line saying it stopped serving, exit 130 / 143 (never a silent 0)."""
    command = Command(["replay", str(log_path), "--wait", "0", "--speed", "100"])
    command.wait_for("serving until Ctrl-C")
    command.signal(sig)
    assert command.finish() == code, command.stderr
    assert command.lines() == [
        f"tiltquad replay: interrupted ({NAMES[sig]}); stopped serving the replay"
    ]


def test_class2_ctrl_c_while_recording_html_writes_nothing(log_path, tmp_path):
    """Class 2, replay: Ctrl-C while --html is recorded (Meshcat has started) is one line and
    exit 130; no HTML file and no temporary file is left."""
    html = tmp_path / "replay.html"
    command = Command(["replay", str(log_path), "--html", str(html), "--fps", "240"])
    command.wait_for("Meshcat listening")
    command.signal(signal.SIGINT)
    assert command.finish() == 130, command.stderr
    assert command.lines() == ["tiltquad replay: interrupted (Ctrl-C); nothing was written"]
    assert list(tmp_path.iterdir()) == []


# The finaliser's exception is what Python only reports: that report is the point of the test.
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_class2_a_signal_swallowed_inside_a_finaliser_still_stops_the_block() -> None:
    """Class 2: Python only reports an exception raised in a finaliser or a weakref callback
    (matplotlib's transforms have such callbacks, so a Ctrl-C while the figures were drawn
    could be lost and the command exit 0); the optional outputs are written inside
    ``noticed_interrupts``, which raises the signal again when the block ends."""
    from tiltquad_drake.core.interrupts import Interrupted, noticed_interrupts

    class SignalsWhenDeleted:
        def __del__(self) -> None:
            os.kill(os.getpid(), signal.SIGINT)

    went_on = []
    with pytest.raises(Interrupted) as info:
        with noticed_interrupts():
            SignalsWhenDeleted()  # deleted at once: its exception is only reported
            went_on.append(True)  # the swallowed signal did not stop the block here...
    assert went_on and info.value.signum == signal.SIGINT  # ...but its end
    with pytest.raises(Interrupted) as info:  # a signal that is not swallowed stops at once
        with noticed_interrupts():
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):
                pass
            went_on.append(False)
    assert went_on == [True] and info.value.signum == signal.SIGTERM
