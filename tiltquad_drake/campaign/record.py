"""One campaign run as a worker executes it: simulate, summarise the log, never raise.

:func:`run_spec` is the Dask task. It builds the diagram inside the worker from the picklable
scenario (Drake systems, contexts and programs never cross a process boundary), with Meshcat,
figures and replay off, in a temporary folder local to the worker, and returns a plain record
(JSON-able dict, plus the log's bytes on request). The client writes the record, so workers need
no shared file system with the client: a remote cluster runs the same campaign unchanged.
"""

from __future__ import annotations

import contextlib
import os
import socket
import tempfile
import time
import traceback
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from tiltquad_drake.campaign.spec import RunSpec
from tiltquad_drake.core.interrupts import raise_if_interrupted
from tiltquad_drake.core.native_output import native_stdout_silenced
from tiltquad_drake.core.vehicle import Vehicle
from tiltquad_drake.vehicles import vehicle_of

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def one_thread_each() -> Iterator[None]:
    """The unset :data:`THREAD_VARIABLES` set to 1 while a run executes, then removed again.

    One core per worker: BLAS threads only add contention. A library first loaded during the
    run (in a fresh remote worker) reads them; a loaded one has read them already (a
    ``LocalCluster``'s workers get them before they start). Removed afterwards, so that an
    in-process campaign (``workers=0``) leaves its caller's environment as it was: otherwise
    every later subprocess of the caller would run BLAS at one thread."""
    added = [name for name in THREAD_VARIABLES if name not in os.environ]
    for name in added:
        os.environ[name] = "1"
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


def run_spec(spec: RunSpec, keep_log: bool = False) -> dict[str, Any]:
    """Run ``spec``; return its record. An exception becomes a ``failed`` record."""
    record = _new_record(spec)
    start = time.perf_counter()
    with (
        one_thread_each(),
        tempfile.TemporaryDirectory(prefix="campaign-run-") as tmp,
        warnings.catch_warnings(record=True) as caught,
        native_stdout_silenced(),  # a solver's C-level lines: the record counts its failures
    ):
        warnings.simplefilter("always")
        try:
            vehicle = vehicle_of(spec.scenario)
            result = vehicle.run(
                spec.scenario, Path(tmp), duration_s=spec.duration_s, figures=False, replay=False
            )
            # Ctrl-C / SIGTERM of an in-process campaign: not a result to store, the campaign
            # stops (and resumes), with the run's signal.
            raise_if_interrupted(result.metrics)
            with np.load(Path(tmp) / "timing.npz") as archive:
                timing = {k: archive[k] for k in archive.files}
            record["metrics"] = result.metrics
            record["log_summary"] = summarize_log(result.log, timing, vehicle)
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


def summarize_log(
    log: dict[str, np.ndarray], timing: dict[str, np.ndarray], vehicle: Vehicle
) -> dict[str, Any]:
    """A few numbers of the log that metrics.json lacks (the log itself is not kept): samples,
    final time, whether the state stayed finite, and the vehicle's own summary."""
    state = np.asarray(log["state"], float)
    return {
        "samples": int(log["time"].size),
        "final_time_s": float(log["time"][-1]),
        "state_finite": bool(np.all(np.isfinite(state))),
        **vehicle.summarize_log(log, timing),
    }
