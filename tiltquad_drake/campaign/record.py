"""One campaign run as a worker executes it: simulate, summarise the log, never raise.

:func:`run_spec` is the Dask task. It builds the diagram inside the worker from the picklable
scenario (Drake systems, contexts and programs never cross a process boundary), with Meshcat,
figures and replay off, in a temporary folder local to the worker, and returns a plain record
(JSON-able dict, plus the log's bytes on request). The client writes the record, so workers need
no shared file system with the client: a remote cluster runs the same campaign unchanged.
"""

from __future__ import annotations

import os
import socket
import tempfile
import time
import traceback
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from tiltquad_drake.campaign.spec import RunSpec

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def run_spec(spec: RunSpec, keep_log: bool = False) -> dict[str, Any]:
    """Run ``spec``; return its record. An exception becomes a ``failed`` record."""
    for name in THREAD_VARIABLES:  # one core per worker: BLAS threads only add contention
        os.environ.setdefault(name, "1")
    record = _new_record(spec)
    start = time.perf_counter()
    with (
        tempfile.TemporaryDirectory(prefix="campaign-run-") as tmp,
        warnings.catch_warnings(record=True) as caught,
    ):
        warnings.simplefilter("always")
        try:
            metrics = _simulate(spec, Path(tmp))
            log = dict(np.load(Path(tmp) / "log.npz", allow_pickle=False))
            timing = Path(tmp) / "timing.npz"
            solve = None  # tilt runs: per-step solve times (s); illumination keeps its own
            if timing.exists():
                with np.load(timing) as archive:
                    solve = archive["solve_time_s"] if "solve_time_s" in archive else None
            record["metrics"] = metrics
            record["log_summary"] = summarize_log(spec.scenario.kind, log, solve)
            if keep_log:
                record["log_npz"] = (Path(tmp) / "log.npz").read_bytes()
        except Exception as exc:  # a failed run is a result, never the end of the campaign
            record.update(_failure(exc))
        record["warnings"] = sorted({f"{w.category.__name__}: {w.message}" for w in caught})[:10]
    record["run_wall_time_s"] = time.perf_counter() - start
    return record


def failure_record(spec: RunSpec, exc: BaseException) -> dict[str, Any]:
    """The record of a run whose task died outside :func:`run_spec` (e.g. a killed worker)."""
    return {**_new_record(spec), **_failure(exc), "worker": None}


def _new_record(spec: RunSpec) -> dict[str, Any]:
    return {
        "key": spec.key,
        "kind": spec.scenario.kind,
        "seed": spec.scenario.random_seed,
        "group": spec.group,
        "index": spec.index,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "status": "ok",
        "error": None,
        "error_type": None,
        "traceback": None,
        "metrics": None,
        "log_summary": None,
        "warnings": [],
        "log_npz": None,
        "run_wall_time_s": None,
    }


def _failure(exc: BaseException) -> dict[str, Any]:
    return {
        "status": "failed",
        "error": str(exc).strip() or repr(exc),
        "error_type": type(exc).__name__,
        "traceback": "".join(traceback.format_exception(exc)[-6:]),
    }


def _simulate(spec: RunSpec, out_dir: Path) -> dict[str, Any]:
    scenario = spec.scenario
    if scenario.kind == "illumination":
        from tiltquad_drake.illumination.run import run_illumination

        return run_illumination(
            scenario.illumination,
            name=scenario.name,
            seed=scenario.random_seed,
            duration_s=spec.duration_s,
            out_dir=out_dir,
            quiet=True,
            meshcat=None,
            figures=False,
            replay=False,
        )
    from tiltquad_drake.tilt.run import run_tilt

    result = run_tilt(scenario, out_dir, duration_s=spec.duration_s, figures=False, replay=False)
    return result.metrics


def summarize_log(
    kind: str, log: dict[str, np.ndarray], solve_time_s: np.ndarray | None = None
) -> dict[str, Any]:
    """A few numbers of the log that metrics.json lacks (the log itself is not kept).

    Both kinds: samples, final time, whether the state stayed finite. Tilt: final position and
    reference (m), peak speed (m/s), peak wind force (N), peak rotor speed² ((rad/s)²), peak
    tilt |α − π| (rad), saturated fraction, solve-time quantiles over the solved steps (ms).
    Illumination: final position (m), peak speed (m/s).
    """
    state = np.asarray(log["state"], float)
    out: dict[str, Any] = {
        "samples": int(log["time"].size),
        "final_time_s": float(log["time"][-1]),
        "state_finite": bool(np.all(np.isfinite(state))),
    }
    if kind == "tilt":
        out.update(
            final_position_m=state[-1, 0:3].tolist(),
            final_reference_m=np.asarray(log["reference"])[-1, 0:3].tolist(),
            max_speed_m_s=float(np.max(np.linalg.norm(state[:, 3:6], axis=1))),
            max_disturbance_force_n=float(np.max(np.linalg.norm(log["disturbance_force"], axis=1))),
            max_rotor_speed_squared=float(np.max(np.abs(log["rotor_speed_squared"]))),
            max_tilt_rad=float(np.max(np.abs(_wrap(np.asarray(log["tilt_angles"]) - np.pi)))),
            saturated_fraction=float(np.mean(np.any(log["allocator_saturated"] > 0.5, axis=1))),
        )
        solved = None if solve_time_s is None else 1e3 * solve_time_s[solve_time_s > 0]
        if solved is not None and solved.size:
            q = np.percentile(solved, [50, 90, 95, 99])
            out["solve_time_ms"] = {
                "count": int(solved.size),
                "mean": float(np.mean(solved)),
                "p50": float(q[0]),
                "p90": float(q[1]),
                "p95": float(q[2]),
                "p99": float(q[3]),
                "max": float(np.max(solved)),
            }
    else:
        out.update(
            final_position_m=state[-1, [0, 2, 4]].tolist(),
            max_speed_m_s=float(np.max(np.linalg.norm(state[:, [1, 3, 5]], axis=1))),
        )
    return out


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles into [−π, π)."""
    return (angle + np.pi) % (2 * np.pi) - np.pi
