"""Simulate one illumination scenario; write ``log.npz``, ``metrics.json``, figures, replay.html.

``log.npz`` arrays (one row per controller period, sampled just before each MPC update):
``time`` (N), ``state`` (N×12), ``reference`` (N×12, the follow reference at that instant),
``u`` (N×4), ``solver_stats`` (N×8, ``STATS_FIELDS``), ``vehicle_pose`` (N×4),
``vehicle_velocity`` (N×4), ``illumination_target`` (N×3), ``spot`` (N×3), ``spot_offset``
(N×2), ``illuminance`` (N), ``off_nadir_angle`` (N),
``lit_ellipse`` (N×6), and ``meta`` (a JSON string: name, kind, seed, duration, the whole
scenario, field names). The file is identical byte for byte between runs of the same scenario
(nothing is random; ``seed`` is recorded for the campaign tools). The wall-clock ``timing``
(N×3, ``TIMING_FIELDS``) is written to ``timing.npz`` beside it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import time
import warnings
from typing import Any

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from tiltquad_drake.core.io import write_json_atomic, write_npz_atomic
from tiltquad_drake.core.validation import require_positive
from tiltquad_drake.illumination.control.linear_model import grid_yaw
from tiltquad_drake.illumination.control.mpc import STATS_FIELDS, TIMING_FIELDS
from tiltquad_drake.illumination.control.reference import follow_reference
from tiltquad_drake.illumination.diagram import (
    Decorate,
    IlluminationSystems,
    build_illumination_diagram,
)
from tiltquad_drake.illumination.metrics import compute_metrics
from tiltquad_drake.illumination.scenario import IlluminationScenario
from tiltquad_drake.illumination.systems.plant import STATE_NAMES

#: Module and function a Meshcat scene must provide to be wired in by ``run_illumination``.
MESHCAT_HOOK = ("tiltquad_drake.illumination.scene.animation", "add_illumination_scene")


def run_illumination(
    config: IlluminationScenario,
    *,
    name: str,
    seed: int,
    duration_s: float,
    out_dir: pathlib.Path,
    quiet: bool = False,
    meshcat: Any = None,
    figures: bool = True,
    replay: bool = True,
) -> dict:
    """Simulate ``config`` for ``duration_s`` and write the run's files into ``out_dir``.

    The run stops early (``completed`` false) if the quadrotor reaches the ground or its state
    stops being finite. With ``meshcat``, the scene module named in ``MESHCAT_HOOK`` is called
    as ``add_illumination_scene(builder, systems, meshcat)`` when it exists. ``replay`` writes
    ``replay.html`` (recorded in ``meshcat``, or a short-lived loopback one). Returns the metrics.
    """
    config.validate()
    require_positive("duration_s", duration_s)
    out_dir = pathlib.Path(out_dir)
    decorate = _meshcat_decorator(meshcat, config.task.min_illuminance_lx)
    systems = build_illumination_diagram(config, decorate=decorate)
    simulator = make_simulator(systems, config)
    plant_context = systems.plant.GetMyContextFromRoot(simulator.get_mutable_context())
    failure: list[str] = []

    def monitor(root_context) -> EventStatus:
        x = plant_context.get_continuous_state_vector().CopyToVector()
        if not np.all(np.isfinite(x)):
            failure.append(f"state not finite at t = {root_context.get_time():.3f} s")
        elif x[4] <= 0.0:
            failure.append(f"reached the ground at t = {root_context.get_time():.3f} s")
        return (
            EventStatus.ReachedTermination(systems.plant, failure[-1])
            if failure
            else (EventStatus.Succeeded())
        )

    simulator.set_monitor(monitor)
    start = time.perf_counter()
    simulator.Initialize()
    for stop in _chunks(duration_s):
        simulator.AdvanceTo(stop)
        if failure:
            break
        if not quiet:
            print(f"[{name}] t = {stop:6.2f} s / {duration_s:g} s", flush=True)
    wall = time.perf_counter() - start
    log = collect_log(systems, simulator, config)
    log["completed"] = np.array(not failure)
    meta = {
        "name": name,
        "kind": "illumination",
        "seed": int(seed),
        "duration_s": float(duration_s),
        "mode": config.mpc.mode,
        "failure": failure[0] if failure else None,
        "scenario": dataclasses.asdict(config),
        "state_names": list(STATE_NAMES),
        "stats_fields": list(STATS_FIELDS),
        "timing_fields": list(TIMING_FIELDS),
    }
    log["meta"] = np.array(json.dumps(meta, sort_keys=True))
    metrics = compute_metrics(log, config)
    sim_time = float(log["time"][-1]) if len(log["time"]) else 0.0
    metrics.update(
        name=name,
        seed=int(seed),
        failure=meta["failure"],
        wall_time_s=wall,
        simulated_time_s=sim_time,
        real_time_factor=sim_time / wall if wall > 0 else None,
    )
    # Wall-clock solve times go to timing.npz so that log.npz is reproducible byte for byte.
    timing = log.pop("timing")
    write_npz_atomic(out_dir / "log.npz", log)
    write_npz_atomic(out_dir / "timing.npz", {"time": log["time"], "timing": timing})
    write_json_atomic(out_dir / "metrics.json", metrics)
    if figures:
        from tiltquad_drake.illumination.plots import save_run_figures

        save_run_figures(log, config, out_dir, title=f"{name} (mode {config.mpc.mode})")
    if replay:
        from tiltquad_drake.illumination.scene.animation import publish_illumination_run

        publish_illumination_run(meshcat, log, meta, html_path=out_dir / "replay.html")
    return metrics


def make_simulator(systems: IlluminationSystems, config: IlluminationScenario) -> Simulator:
    """Simulator with the run's integrator settings (RK3, error-controlled to 1e-7, step at
    most a fifth of the controller period, so the piecewise-constant input is resolved)."""
    simulator = Simulator(systems.diagram)
    integrator = simulator.get_mutable_integrator()
    integrator.set_maximum_step_size(config.mpc.period_s / 5)
    integrator.set_target_accuracy(1e-7)
    return simulator


def collect_log(
    systems: IlluminationSystems, simulator: Simulator, config: IlluminationScenario
) -> dict[str, np.ndarray]:
    """Logger contents as arrays (N×n; 1-wide signals flattened) plus the follow reference."""
    context = simulator.get_context()
    log: dict[str, np.ndarray] = {}
    for key, logger in systems.loggers.items():
        data = logger.FindLog(context)
        log.setdefault("time", np.array(data.sample_times()))
        values = np.array(data.data()).T
        log[key] = values[:, 0] if values.shape[1] == 1 else values
    step = math.radians(config.mpc.relinearize_yaw_step_deg)
    ref = np.zeros_like(log["state"])
    for k, (pose, vel, x) in enumerate(
        zip(log["vehicle_pose"], log["vehicle_velocity"], log["state"], strict=True)
    ):
        ref[k] = follow_reference(
            pose,
            vel,
            np.zeros(1),
            mpc=config.mpc,
            quad=config.quadrotor,
            model_yaw_rad=grid_yaw(x[10], step),
            current_yaw_rad=x[10],
        )[0][0]
    log["reference"] = ref
    return log


def _chunks(duration_s: float) -> list[float]:
    """Stop times every simulated second (progress and early stop), ending at ``duration_s``."""
    stops = list(np.arange(1.0, duration_s, 1.0)) + [duration_s]
    return [float(s) for s in stops]


def _meshcat_decorator(meshcat: Any, min_illuminance_lx: float) -> Decorate | None:
    if meshcat is None:
        return None
    import importlib

    module_name, func_name = MESHCAT_HOOK
    try:
        func = getattr(importlib.import_module(module_name), func_name)
    except (ImportError, AttributeError):
        warnings.warn(
            f"no Meshcat scene for the illumination run yet ({module_name}.{func_name}); "
            "running without visualisation",
            stacklevel=3,
        )
        return None
    return lambda builder, systems: func(
        builder, systems, meshcat, min_illuminance_lx=min_illuminance_lx
    )
