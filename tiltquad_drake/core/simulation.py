"""The one simulation loop both vehicles run: settings, a stop rule, progress, survive errors.

:func:`simulate` builds a ``Simulator`` for a diagram, applies the scenario's
:class:`~.simulator_settings.SimulatorSettings`, reports progress every 0.25 s of simulated
time, asks the vehicle's ``stop`` rule at every step whether to end the run (a collision,
reaching the ground), and turns an exception inside the simulation (an integrator failure, a
non-finite signal caught by a system's input check) into a ``failure`` message instead of a
crash, so the caller still writes the log up to that point.

**Signals.** While a simulation runs in the main thread, SIGINT (Ctrl-C) and SIGTERM do not
kill it: the first one stops it at the end of the current step (:attr:`Outcome.interrupted`
names the signal), so the caller writes the partial log and metrics, marked interrupted, and the
command line exits with 128 + the signal number (130, 143). A second signal while the first is
being handled raises :class:`Interrupted` at once (nothing more is written). A scenario's
``target_realtime_rate`` is paced here, between steps, in slices a signal ends (Drake's own
pacing sleeps in C++, deaf to signals). Outside a simulation,
:func:`~tiltquad_drake.core.interrupts.terminate_as_interrupt` makes SIGTERM raise
:class:`Interrupted` like Ctrl-C raises ``KeyboardInterrupt``, so a command cleans up and prints
one line for both.
"""

from __future__ import annotations

import dataclasses
import gc
import signal
import time
from collections.abc import Callable, Mapping

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, Diagram, EventStatus
from pydrake.systems.primitives import VectorLogSink

from tiltquad_drake.core import interrupts as _interrupts
from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.simulator_settings import SimulatorSettings
from tiltquad_drake.core.vehicle import Progress

#: Simulated seconds between two progress reports.
PROGRESS_EVERY_S = 0.25
#: Exceptions of a simulation step that end the run with a ``failure`` (not a crash).
SIMULATION_ERRORS = (RuntimeError, ValueError, ArithmeticError)
#: The signals that stop a simulation cleanly at the next step.
STOP_SIGNALS = _interrupts.STOP_SIGNALS
#: Longest uninterrupted sleep (s) of the real-time pacing: how late a signal may be noticed.
PACING_SLICE_S = 0.05
# The stop-on-signal names, importable from here as well as from core.interrupts.
Interrupted = _interrupts.Interrupted
interrupt_exit_code = _interrupts.interrupt_exit_code
terminate_as_interrupt = _interrupts.terminate_as_interrupt
_raise_interrupted = _interrupts._raise_interrupted


#: Record SIGINT/SIGTERM instead of raising; a second signal raises :class:`Interrupted`.
_stop_on_signals = _interrupts.recording_interrupts


@dataclasses.dataclass
class Outcome:
    """How a simulation ended: its root context, the stop reason, the failure, wall time."""

    simulator: Simulator
    stopped: str | None  # the stop rule's reason, or None
    failure: str | None  # "<ExceptionType> at t = … s: message", or None
    wall_time_s: float
    interrupted: str | None = None  # "SIGINT" or "SIGTERM" when a signal stopped the run

    @property
    def context(self) -> Context:
        return self.simulator.get_context()

    @property
    def time_s(self) -> float:
        return self.context.get_time()

    @property
    def interruption(self) -> str | None:
        """The run's failure message "interrupted by SIGINT at t = … s", or None."""
        if self.interrupted is None:
            return None
        return f"interrupted by {self.interrupted} at t = {self.time_s:.3f} s"


#: A full garbage collection before every FULL_COLLECT_EVERY-th simulation of a process.
FULL_COLLECT_EVERY = 8
_simulations = [0]


def _collect_before_freeze() -> None:
    """Collect the young generations, and everything every FULL_COLLECT_EVERY-th call."""
    gc.collect() if _simulations[0] % FULL_COLLECT_EVERY == 0 else gc.collect(1)
    _simulations[0] += 1


class _Pacing:
    """Real-time pacing: simulated time t is reached no sooner than t / rate wall seconds after
    the first step (what Drake's ``target_realtime_rate`` does), waiting in slices of at most
    :data:`PACING_SLICE_S` so that a signal is noticed within one slice."""

    def __init__(self, rate: float) -> None:
        self.rate = float(rate)
        self._origin: tuple[float, float] | None = None  # (simulated, wall) at the first step

    def wait(self, t: float, received: list[int]) -> bool:
        """Sleep until ``t`` is due; return True if a signal arrived (``received``)."""
        now = time.perf_counter()
        if self._origin is None:
            self._origin = (t, now)
            return bool(received)
        due = self._origin[1] + (t - self._origin[0]) / self.rate
        while now < due and not received:
            time.sleep(min(PACING_SLICE_S, due - now))
            now = time.perf_counter()
        return bool(received)


def make_simulator(diagram: Diagram, settings: SimulatorSettings) -> Simulator:
    """A ``Simulator`` of ``diagram`` with ``settings`` applied."""
    simulator = Simulator(diagram)
    settings.apply(simulator)
    return simulator


def simulate(
    diagram: Diagram,
    *,
    duration_s: float,
    settings: SimulatorSettings,
    initialize: Callable[[Context], None] | None = None,
    stop: Callable[[Context], str | None] | None = None,
    progress: Progress | None = None,
) -> Outcome:
    """Simulate ``diagram`` from t = 0 to ``duration_s`` (or until ``stop`` gives a reason).

    ``initialize(root_context)`` sets initial states before the run starts. SIGINT and SIGTERM
    stop the run at the next step (see the module docstring).
    """
    if not duration_s > 0:
        raise ConfigError(f"duration must be > 0 s, got {duration_s}")
    simulator = make_simulator(diagram, settings)
    # Drake paces a target real-time rate by sleeping in C++ between steps, where no Python
    # signal handler runs: at a rate of 1e-6 one step sleeps for minutes and Ctrl-C waits for
    # it. The run is paced here instead, in slices a signal can end (the steps are the same).
    pace = _Pacing(settings.target_realtime_rate)
    simulator.set_target_realtime_rate(0.0)
    root = simulator.get_mutable_context()
    if initialize is not None:
        initialize(root)
    stopped: list[str] = []
    received: list[int] = []
    next_report = [0.0]

    def monitor(context: Context) -> EventStatus:
        if received:
            return EventStatus.ReachedTermination(diagram, "interrupted")
        t = context.get_time()
        if pace.rate and pace.wait(t, received):
            return EventStatus.ReachedTermination(diagram, "interrupted")
        if progress is not None and t >= next_report[0]:
            progress(t)
            next_report[0] = t + PROGRESS_EVERY_S
        reason = None if stop is None else stop(context)
        if reason is None:
            return EventStatus.Succeeded()
        stopped.append(reason)
        return EventStatus.ReachedTermination(diagram, reason)

    simulator.set_monitor(monitor)
    # A full garbage collection over pydrake's ~1.5·10⁵ tracked objects stalls a control step by
    # ~30 ms; nothing built so far is garbage, so move it out of the collector's reach. The full
    # collection before freezing costs as much (35–50 ms, 5 % of a 25 s RTI run, measured in a
    # campaign worker), so a process running many simulations pays it only every
    # FULL_COLLECT_EVERY runs and collects the young generations otherwise.
    _collect_before_freeze()
    gc.freeze()
    start = time.perf_counter()
    failure = None
    with _stop_on_signals(received):
        try:
            simulator.Initialize()
            simulator.AdvanceTo(duration_s)
        except SIMULATION_ERRORS as exc:
            failure = f"{type(exc).__name__} at t = {root.get_time():.3f} s: {exc}"
            failure = failure.splitlines()[0]
        finally:
            gc.unfreeze()
    wall = time.perf_counter() - start
    if progress is not None:
        progress(root.get_time())
    interrupted = signal.Signals(received[0]).name if received else None
    return Outcome(simulator, stopped[0] if stopped else None, failure, wall, interrupted)


def release_systems(diagram: Diagram) -> None:
    """Drop what the diagram's Python systems hold, once a run is written and done with them.

    pydrake 1.51 cannot free a ``LeafSystem`` written in Python: the C++ system keeps its port
    callbacks (bound methods), which keep the Python system alive in a cycle the garbage
    collector cannot see (RobotLocomotion/drake#22515 and #24162 on GitHub). A process that
    runs many simulations (a campaign worker) grew ~3 MB per 2 s tilt run; emptying each Python
    system's attributes after the run frees its programs, tables and models, leaving ~0.4 MB
    per run (measured with ``benchmarks/bench_campaign.py --long 1000``). Do not use the
    diagram's systems afterwards.
    """
    for system in diagram.GetSystems():
        attributes = getattr(system, "__dict__", None)
        if attributes is not None:
            attributes.clear()


def collect_logs(
    loggers: Mapping[str, VectorLogSink], context: Context, *, flatten_scalars: bool = False
) -> dict[str, np.ndarray]:
    """Every logger's samples in the root ``context`` as (T, n) arrays, plus ``time`` (T,).

    All loggers sample on one grid; a run stopped by an exception can leave the logger that
    raised one sample short, so every signal is cut to the samples all of them have.
    ``flatten_scalars`` stores a 1-wide signal as (T,).
    """
    logs = {name: logger.FindLog(context) for name, logger in loggers.items()}
    count = min(log.num_samples() for log in logs.values())
    first = next(iter(logs.values()))
    out = {"time": np.array(first.sample_times()[:count])}
    for name, log in logs.items():
        values = np.array(log.data()[:, :count]).T
        out[name] = values[:, 0] if flatten_scalars and values.shape[1] == 1 else values
    return out
