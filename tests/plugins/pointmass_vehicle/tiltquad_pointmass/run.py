"""The point mass's diagram (Drake primitives) and its run, written with tiltquad's helpers.

``log.npz``: ``time`` (T), ``state`` (T×2: position m, velocity m/s), ``force`` (T, N) and
``meta``; ``metrics.json``: the run's outcome and the step response's figures.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.systems.controllers import PidController
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource,
    LinearSystem,
    LogVectorOutput,
    VectorLogSink,
)

from tiltquad_drake.core.io import write_json_atomic, write_npz_atomic
from tiltquad_drake.core.log_format import pack_meta
from tiltquad_drake.core.output import output_folder
from tiltquad_drake.core.simulation import collect_logs, simulate
from tiltquad_drake.core.vehicle import Progress, RunResult
from tiltquad_drake.vehicles import simulator_settings
from tiltquad_pointmass.section import PointMassSection


@dataclasses.dataclass
class PointMassSystems:
    """The closed loop and the systems a run reads."""

    diagram: Diagram
    plant: LinearSystem
    loggers: dict[str, VectorLogSink]


def build_diagram(config: PointMassSection) -> PointMassSystems:
    """Plant ẍ = u / m (a ``LinearSystem``, output the state) under Drake's ``PidController``
    (ki = 0) towards the constant desired state [setpoint, 0]."""
    builder = DiagramBuilder()
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    b = np.array([[0.0], [1.0 / config.mass_kg]])
    plant = builder.AddSystem(LinearSystem(a, b, np.eye(2), np.zeros((2, 1))))
    plant.set_name("point_mass")
    pid = builder.AddSystem(
        PidController(kp=[config.stiffness_n_per_m], ki=[0.0], kd=[config.damping_n_s_per_m])
    )
    setpoint = builder.AddSystem(ConstantVectorSource([config.setpoint_m, 0.0]))
    builder.Connect(plant.get_output_port(), pid.get_input_port_estimated_state())
    builder.Connect(setpoint.get_output_port(), pid.get_input_port_desired_state())
    builder.Connect(pid.get_output_port_control(), plant.get_input_port())
    loggers = {
        "state": LogVectorOutput(plant.get_output_port(), builder, config.log_period_s),
        "force": LogVectorOutput(pid.get_output_port_control(), builder, config.log_period_s),
    }
    return PointMassSystems(builder.Build(), plant, loggers)


def step_metrics(log: dict[str, np.ndarray], config: PointMassSection) -> dict[str, Any]:
    """Final error, overshoot past the setpoint, and the time after which the position stays
    within 2 % of the step."""
    position = log["state"][:, 0]
    step = config.setpoint_m - config.initial_position_m
    error = position - config.setpoint_m
    outside = np.flatnonzero(np.abs(error) > 0.02 * abs(step))
    if outside.size == 0:
        settling: float | None = 0.0
    elif outside[-1] + 1 < position.size:
        settling = float(log["time"][outside[-1] + 1])
    else:
        settling = None  # still outside the band at the end
    return {
        "controller_healthy": bool(np.all(np.isfinite(log["state"]))),
        "position_error_final_m": float(abs(error[-1])),
        "overshoot_m": float(max(0.0, np.max(np.sign(step) * error))),
        "settling_time_s": settling,
    }


def run_pointmass(
    scenario: Any,
    out_dir: Path,
    *,
    duration_s: float | None = None,
    progress: Progress | None = None,
) -> RunResult:
    """Simulate a ``pointmass:`` scenario; write ``log.npz`` and ``metrics.json`` into
    ``out_dir`` (checked, locked and swapped in as one run by tiltquad's ``output_folder``)."""
    config = scenario.pointmass
    config.validate()
    duration = scenario.simulation_duration if duration_s is None else duration_s
    with output_folder(out_dir) as output:
        systems = build_diagram(config)

        def initialize(root: Context) -> None:
            context = systems.plant.GetMyMutableContextFromRoot(root)
            context.SetContinuousState([config.initial_position_m, 0.0])

        outcome = simulate(
            systems.diagram,
            duration_s=duration,
            settings=simulator_settings(scenario),
            initialize=initialize,
            progress=progress,
        )
        with output.essentials():
            log = collect_logs(systems.loggers, outcome.context, flatten_scalars=True)
            failure = outcome.stopped or outcome.failure or outcome.interruption
            meta = {
                "name": scenario.name,
                "kind": "pointmass",
                "seed": int(scenario.random_seed),
                "duration_s": float(duration),
                "failure": failure,
                "scenario": dataclasses.asdict(config),
                "state_names": ["position_m", "velocity_m_s"],
            }
            wall = outcome.wall_time_s
            simulated = float(log["time"][-1]) if log["time"].size else 0.0
            metrics = {
                "name": scenario.name,
                "seed": int(scenario.random_seed),
                "completed": failure is None,
                "failure": failure,
                "interrupted": outcome.interrupted,
                "simulated_time_s": simulated,
                "wall_time_s": wall,
                "real_time_factor": simulated / wall if wall > 0 else None,
                **step_metrics(log, config),
            }
            write_npz_atomic(output.stage / "log.npz", {**log, "meta": pack_meta(meta)})
            write_json_atomic(output.stage / "metrics.json", metrics)
    files = [Path(out_dir) / "log.npz", Path(out_dir) / "metrics.json"]
    return RunResult(log, meta, metrics, files, output.unwritten)
