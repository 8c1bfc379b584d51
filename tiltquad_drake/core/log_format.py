"""The ``log.npz`` format written by every run, and its validating loader.

A log is an uncompressed NumPy ``.npz`` archive, reproducible bit for bit for a given scenario
and seed (wall-clock figures live in the run's ``timing.npz`` and ``metrics.json`` instead).
Every signal is sampled at the controller period on one shared time grid, just before that
time's controller update: ``state[k]`` is the state at ``time[k]``, while ``wrench_command[k]``
and ``solver_stats[k]`` are the values held over the interval ending at ``time[k]`` (the update
at ``time[k-1]``; row 0 holds the initial hover wrench, status 0, before any solve). The
grid is ``time``, shape (T,); a signal of width n has shape (T, n).
``meta`` is a JSON string (0-d unicode array) describing the run.

Tilting-quadrotor runs (``meta["kind"] == "tilt"``):

============================  ======  ==========================================================
key                           width   meaning (units)
============================  ======  ==========================================================
time                          —       simulation time (s)
state                         13      plant state p (m), v (m/s), q = [w,x,y,z], ω (rad/s)
reference                     13      planner reference at the same time
wrench_command                6       NMPC output: body force (N), body torque (N·m)
wrench_rotors                 6       RotorWrench output G_q(α) u_ω (after allocation limits)
wrench_actual                 6       wrench applied to the body (after ground/ceiling effect)
rotor_speed_squared           4       u_ω,i = |ω_r,i| ω_r,i ((rad/s)²)
tilt_angles                   4       α_i (rad)
allocator_saturated           4       1 where the allocator clipped rotor i
disturbance_force             3       wind force on the body, world frame (N)
solver_stats                  4       [0, status code, cost, iterations]; column 0 (solve
                                       time) is zeroed here and kept in ``timing.npz``
safety                        3       [clearance of the collision cylinder (m),
                                       near-surface flag (0/1), clearance of the tip radius (m)]
meta                          —       JSON: name, kind, seed, solver, duration_s, waypoints, …
============================  ======  ==========================================================

The illumination runs (``meta["kind"] == "illumination"``) use their own signal keys, listed in
:mod:`tiltquad_drake.illumination.run`; ``time`` and ``meta`` are common to both.
"""

from __future__ import annotations

import json
import os
import zipfile
from typing import Any

import numpy as np

from tiltquad_drake.core.errors import ConfigError

TILT_SIGNALS: dict[str, int] = {
    "state": 13,
    "reference": 13,
    "wrench_command": 6,
    "wrench_rotors": 6,
    "wrench_actual": 6,
    "rotor_speed_squared": 4,
    "tilt_angles": 4,
    "allocator_saturated": 4,
    "disturbance_force": 3,
    "solver_stats": 4,
    "safety": 3,
}

KINDS = ("tilt", "illumination")


def pack_meta(meta: dict[str, Any]) -> np.ndarray:
    """Encode run metadata for the ``meta`` entry (sorted keys: reproducible bytes)."""
    return np.array(json.dumps(meta, sort_keys=True))


def load_log(path: str | os.PathLike[str]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Load and validate a ``log.npz``; return (signals incl. ``time``, meta).

    Raises :class:`ConfigError` for a missing, truncated or foreign file, naming what is wrong.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ConfigError(f"log file {path!r} does not exist")
    try:
        with np.load(path, allow_pickle=False) as archive:
            data = {key: archive[key] for key in archive.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise ConfigError(f"log file {path!r} is not a readable .npz archive ({exc})") from None
    if "meta" not in data or "time" not in data:
        raise ConfigError(f"log file {path!r} is not a tiltquad-drake log: needs 'time' and 'meta'")
    try:
        meta = json.loads(str(data.pop("meta")))
    except json.JSONDecodeError as exc:
        raise ConfigError(f"log file {path!r}: 'meta' is not valid JSON ({exc})") from None
    kind = meta.get("kind") if isinstance(meta, dict) else None
    if kind not in KINDS:
        raise ConfigError(
            f"log file {path!r}: meta.kind must be one of {list(KINDS)}, got {kind!r}"
        )
    time = data["time"]
    if time.ndim != 1 or time.size == 0 or not np.all(np.diff(time) > 0):
        raise ConfigError(f"log file {path!r}: 'time' must be a non-empty increasing 1-D array")
    if kind == "tilt":
        for key, width in TILT_SIGNALS.items():
            arr = data.get(key)
            if arr is None:
                raise ConfigError(f"log file {path!r}: missing signal {key!r}")
            if arr.shape != (time.size, width):
                raise ConfigError(
                    f"log file {path!r}: signal {key!r} must have shape ({time.size}, {width}), "
                    f"got {arr.shape}"
                )
    return data, meta
