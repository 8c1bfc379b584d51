#!/usr/bin/env python3
"""Benchmark the illumination MPC on its scenario files; prints one JSON document.

Per mode (default horizon P = 20, M = 5, Ts = 0.05 s, whole 15 s run): QP solve time per step
(Drake ``Solve`` wall time and OSQP's own run time), the whole controller step, iterations,
closed-loop wall time; then every recorded QP replayed with termination checked at every
iteration, warm (the last plan, shifted) and cold (zeros), to see what the warm start buys;
the first applied input against a 1e-9 solve (exact mode); the cost of one prediction model;
peak memory. Target: median QP solve ≤ 0.5 ms. The figures go to
``benchmarks/records/illumination.json`` (``record.py``: with the command, machine and code).

    python benchmarks/bench_illumination.py [--modes exact none paper] [--duration S]
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # tiny matrices: threaded BLAS only adds spikes

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import math  # noqa: E402
import pathlib  # noqa: E402
import resource  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402
from record import add_record_arguments, begin, finish  # noqa: E402

from tiltquad_drake.core.simulation import make_simulator  # noqa: E402
from tiltquad_drake.illumination.control.linear_model import ModelCache  # noqa: E402
from tiltquad_drake.illumination.control.mpc import (  # noqa: E402
    TIMING_FIELDS,
    input_map,
    make_qp,
)
from tiltquad_drake.illumination.diagram import build_illumination_diagram  # noqa: E402
from tiltquad_drake.illumination.run import collect_log  # noqa: E402
from tiltquad_drake.vehicles import load_scenario  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
FILES = {"exact": "constrained", "paper": "paper_bounds", "none": "unconstrained"}


def stats_ms(values_s) -> dict:
    v = 1e3 * np.asarray(values_s, dtype=float)
    return {
        "median": round(float(np.median(v)), 4),
        "p95": round(float(np.percentile(v, 95)), 4),
        "max": round(float(v.max()), 4),
    }


def replay(config, recorded) -> dict:
    """Re-solve every recorded QP warm and cold, termination checked every iteration."""
    rows = input_map(config.quadrotor, config.mpc)
    qp = make_qp(config.mpc, soft=False, check_termination=1, input_rows=rows)
    out = {}
    for label in ("warm", "cold"):
        iters, times, sols = [], [], []
        for args in recorded:
            guess = args[-1] if label == "warm" else np.zeros_like(args[-1])
            sol = qp.solve(*args[:-1], guess)
            iters.append(sol.iterations)
            times.append(sol.wall_time_s)
            sols.append(sol.z)
        out[label] = {
            "iterations_median": float(np.median(iters)),
            "iterations_max": int(np.max(iters)),
            "solve_ms": stats_ms(times),
        }
        out[f"_{label}_du"] = np.array(sols)
    first = np.abs(out.pop("_warm_du")[:, :4] - out.pop("_cold_du")[:, :4])
    out["warm_cold_first_input_difference_max"] = [float(v) for v in first.max(axis=0)]
    return out


def accuracy(config, recorded) -> dict:
    """First applied increment at the controller's eps against a 1e-9 solve of the same QP."""
    tight = dataclasses.replace(config.mpc, osqp_eps=1e-9, osqp_max_iter=20000)
    rows = input_map(config.quadrotor, config.mpc)
    qp = make_qp(tight, soft=False, input_rows=rows)
    loose = make_qp(config.mpc, soft=False, input_rows=rows)
    errors, unsolved = [], 0
    for args in recorded:
        ref, sol = qp.solve(*args), loose.solve(*args)
        if not (ref.success and sol.success):
            unsolved += 1
            continue
        errors.append(np.abs(ref.z[:4] - sol.z[:4]))
    errors = np.array(errors)
    return {
        "median": [float(v) for v in np.median(errors, axis=0)],
        "max": [float(v) for v in errors.max(axis=0)],
        "tight_solve_failed": unsolved,
    }


def _copy_args(args: tuple) -> tuple:
    return tuple(None if a is None else np.copy(a) for a in args)


def bench_mode(mode: str, duration_s: float | None) -> dict:
    scenario = load_scenario(ROOT / "diagrams" / f"illumination_{FILES[mode]}.yaml")
    spec = scenario.illumination
    duration = duration_s or scenario.simulation_duration
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper mode's undefined-θ0 warning
        systems = build_illumination_diagram(spec)
    recorded = []
    systems.mpc.set_qp_observer(
        lambda args, sol: recorded.append(
            tuple(np.copy(a) if a is not None else None for a in args)
        )
    )
    simulator = make_simulator(systems.diagram, spec.default_simulator())
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - start
    log = collect_log(systems, simulator.get_context(), spec)
    timing = log["timing"][1:]
    iters = log["solver_stats"][1:, 1]
    return {
        "steps": int(len(timing)),
        "qp_solve_ms": stats_ms(timing[:, TIMING_FIELDS.index("qp_wall_s")]),
        "osqp_run_ms": stats_ms(timing[:, TIMING_FIELDS.index("osqp_run_s")]),
        "controller_step_ms": stats_ms(timing[:, TIMING_FIELDS.index("step_wall_s")]),
        "qp_iterations": {"median": float(np.median(iters)), "max": int(iters.max())},
        "closed_loop_wall_s": round(wall, 3),
        "real_time_factor": round(duration / wall, 2),
        "warm_vs_cold_replay": replay(spec, recorded),
        "first_input_error_vs_eps_1e-9": accuracy(spec, recorded) if mode == "exact" else None,
    }


def model_build_ms(config) -> float:
    cache = ModelCache(config.quadrotor, config.mpc.period_s, 20, 5, math.radians(5))
    start = time.perf_counter()
    cache.prebuild()
    return round(1e3 * (time.perf_counter() - start) / 72, 3)


def python_heap_peak_mb(duration_s: float) -> float:
    spec = load_scenario(ROOT / "diagrams" / "illumination_constrained.yaml").illumination
    tracemalloc.start()
    systems = build_illumination_diagram(spec)
    make_simulator(systems.diagram, spec.default_simulator()).AdvanceTo(duration_s)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return round(peak / 2**20, 2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", nargs="+", default=["exact", "none", "paper"], choices=FILES)
    parser.add_argument("--duration", type=float, default=None, help="override the 15 s runs")
    add_record_arguments(parser, "illumination")
    args = parser.parse_args()
    started = begin()
    modes = {mode: bench_mode(mode, args.duration) for mode in args.modes}
    spec = load_scenario(ROOT / "diagrams" / "illumination_constrained.yaml").illumination
    result = {
        "horizon": {
            "P": spec.mpc.prediction_horizon,
            "M": spec.mpc.control_horizon,
            "Ts_s": spec.mpc.period_s,
        },
        "modes": modes,
        "model_build_ms_each": model_build_ms(spec),
        "python_heap_peak_mb_5s_exact_run": python_heap_peak_mb(5.0),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "target_qp_median_ms": 0.5,
        "target_met": all(m["qp_solve_ms"]["median"] <= 0.5 for m in modes.values()),
    }
    finish(args, result, started)


if __name__ == "__main__":
    main()
