"""The results table (``results.csv``, one row per campaign run) and the campaign's figures.

Columns, in order (empty cell = not applicable or not available; booleans as 0/1):

- every campaign: ``key`` (content hash, the folder under ``runs/``), ``group``, ``index``
  (within the group), ``variation`` (the axis values, ``name=value`` separated by ``;``),
  ``kind``, ``seed``, ``status`` (ok | failed | missing = not run yet), ``success`` (ok and
  completed without collision), ``failure_cause`` (``error: <ExceptionType>``,
  ``collision: <obstacle>``, the illumination run's stop reason, or ``incomplete``),
  ``error_type``, ``error`` (first 300 characters);
- tilt parameters: ``solver``, ``wind_mode``, ``wind_force_n`` (N), ``wind_dir_deg``,
  ``wind_sigma_n`` (N), ``mass_scale``, ``inertia_scale``, ``cf_scale``, ``offset_{x,y,z}_m``
  (initial position minus the base's), ``noise_position_m``, ``noise_velocity_m_s``,
  ``noise_attitude_rad``, ``noise_rate_rad_s`` (sensor-noise sigmas);
- tilt results (``*_final`` = at the last sample: the collision time for a run that stopped
  early): ``completed``, ``collision``, ``collision_obstacle``, ``collision_time_s``,
  ``simulated_time_s``, ``position_error_at_20s_m``, ``position_error_final_m``,
  ``position_error_max_m``, ``position_error_max_after_1s_m``, ``position_error_rms_m``,
  ``min_clearance_m``, ``solver_failures``, ``solver_nonsuccess_samples``,
  ``solve_time_{median,p95,max}_ms``, ``max_tilt_rad``, ``max_speed_m_s``,
  ``max_disturbance_force_n``, ``wall_time_s``, ``real_time_factor``, ``worker``;
- illumination parameters: ``mode``, ``road_speed_m_s``, ``follow_height_m``,
  ``lamp_intensity_cd``, ``offset_{x,y,z}_m``;
- illumination results: ``completed``, ``simulated_time_s``, ``position_error_final_m``,
  ``illuminance_min_lx``, ``illumination_violation_max``, ``constraint_violation_max``,
  ``min_height_m``, ``max_height_m``, ``max_off_nadir_rad``, ``softened_steps``,
  ``solver_failures``, ``solve_time_{median,p95,max}_ms``, ``max_speed_m_s``, ``wall_time_s``,
  ``real_time_factor``, ``worker``.
"""

from __future__ import annotations

import csv
import io
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from tiltquad_drake.campaign.store import RunStore
from tiltquad_drake.core.io import write_json_atomic, write_text_atomic

COMMON = ("key", "group", "index", "variation", "kind", "seed", "status", "success",
          "failure_cause", "error_type", "error")  # fmt: skip
PARAMETERS = {
    "tilt": ("solver", "wind_mode", "wind_force_n", "wind_dir_deg", "wind_sigma_n", "mass_scale",
             "inertia_scale", "cf_scale", "offset_x_m", "offset_y_m", "offset_z_m",
             "noise_position_m", "noise_velocity_m_s", "noise_attitude_rad", "noise_rate_rad_s"),
    "illumination": ("mode", "road_speed_m_s", "follow_height_m", "lamp_intensity_cd",
                     "offset_x_m", "offset_y_m", "offset_z_m"),
}  # fmt: skip
# column -> (source, key): source "m" metrics.json, "s" the log summary, "r" the record.
RESULTS = {
    "tilt": {
        "completed": ("m", "completed"), "collision": ("m", "collision"),
        "collision_obstacle": ("m", "collision_obstacle"),
        "collision_time_s": ("m", "collision_time"),
        "simulated_time_s": ("m", "simulated_time_s"),
        "position_error_at_20s_m": ("m", "position_error_at_20s"),
        "position_error_final_m": ("m", "position_error_final"),
        "position_error_max_m": ("m", "position_error_max"),
        "position_error_max_after_1s_m": ("m", "position_error_max_after_1s"),
        "position_error_rms_m": ("m", "position_error_rms"),
        "min_clearance_m": ("m", "min_clearance"), "solver_failures": ("m", "solver_failures"),
        "solver_nonsuccess_samples": ("m", "solver_nonsuccess_samples"),
        "solve_time_median_ms": ("m", "solve_time_ms.median"),
        "solve_time_p95_ms": ("m", "solve_time_ms.p95"),
        "solve_time_max_ms": ("m", "solve_time_ms.max"),
        "max_tilt_rad": ("s", "max_tilt_rad"), "max_speed_m_s": ("s", "max_speed_m_s"),
        "max_disturbance_force_n": ("s", "max_disturbance_force_n"),
        "wall_time_s": ("m", "wall_time_s"), "real_time_factor": ("m", "real_time_factor"),
        "worker": ("r", "worker"),
    },
    "illumination": {
        "completed": ("m", "completed"), "simulated_time_s": ("m", "simulated_time_s"),
        "position_error_final_m": ("m", "position_error_final"),
        "illuminance_min_lx": ("m", "illuminance_min"),
        "illumination_violation_max": ("m", "illumination_violation_max"),
        "constraint_violation_max": ("m", "constraint_violation_max"),
        "min_height_m": ("m", "min_height"), "max_height_m": ("m", "max_height"),
        "max_off_nadir_rad": ("m", "max_off_nadir"), "softened_steps": ("m", "softened_steps"),
        "solver_failures": ("m", "solver_failures"),
        "solve_time_median_ms": ("m", "solve_time_ms.median"),
        "solve_time_p95_ms": ("m", "solve_time_ms.p95"),
        "solve_time_max_ms": ("m", "solve_time_ms.max"),
        "max_speed_m_s": ("s", "max_speed_m_s"),
        "wall_time_s": ("m", "wall_time_s"), "real_time_factor": ("m", "real_time_factor"),
        "worker": ("r", "worker"),
    },
}  # fmt: skip
# Distributions reported per kind: column -> label.
ERROR_COLUMNS = {
    "tilt": {
        "position_error_at_20s_m": "position error at 20 s (m)",
        "position_error_final_m": "final position error (m)",
        "position_error_max_m": "max position error (m)",
    },
    "illumination": {
        "position_error_final_m": "final position error (m)",
        "illuminance_min_lx": "min illuminance (lx)",
        "illumination_violation_max": "max illumination violation (-)",
    },
}


def columns(kind: str) -> list[str]:
    """The CSV header of a campaign of ``kind``."""
    return [*COMMON, *PARAMETERS[kind], *RESULTS[kind]]


def table(out_dir: str | Path) -> list[dict[str, Any]]:
    """One row per run of the campaign stored in ``out_dir`` (campaign order)."""
    store = RunStore(out_dir)
    manifest = store.read_manifest()
    kind = manifest["kind"]
    rows = []
    for run in manifest["runs"]:
        record = store.read(run["key"]) or {"status": "missing"}
        metrics = record.get("metrics") or {}
        sources = {"m": metrics, "s": record.get("log_summary") or {}, "r": record}
        row = {
            "key": run["key"], "group": run["group"], "index": run["index"],
            "variation": ";".join(f"{k}={_text(v)}" for k, v in run["variation"].items()),
            "kind": kind, "seed": record.get("seed"), "status": record["status"],
            "error_type": record.get("error_type"),
            "error": (record.get("error") or "")[:300] or None,
        }  # fmt: skip
        row.update({k: run["parameters"].get(k) for k in PARAMETERS[kind]})
        row.update({col: _lookup(sources[src], key) for col, (src, key) in RESULTS[kind].items()})
        row["failure_cause"] = failure_cause(record)
        row["success"] = record["status"] == "ok" and row["failure_cause"] is None
        rows.append({c: row.get(c) for c in columns(kind)})
    return rows


def failure_cause(record: dict[str, Any]) -> str | None:
    """Why a run did not succeed (None when it did); see the module docstring."""
    if record["status"] == "missing":
        return "missing"
    if record["status"] != "ok":
        return f"error: {record.get('error_type')}"
    m = record.get("metrics") or {}
    if m.get("collision"):
        return f"collision: {m.get('collision_obstacle')}"
    if m.get("failure"):  # illumination: "reached the ground at t = 3.2 s"
        return str(m["failure"]).split(" at t =")[0]
    if not (record.get("log_summary") or {}).get("state_finite", True):
        return "state not finite"
    return None if m.get("completed") else "incomplete"


def write_csv(rows: list[dict[str, Any]], path: str | Path, kind: str) -> None:
    """Write ``rows`` atomically as CSV with :func:`columns` as header."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns(kind), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _text(v) for k, v in row.items()})
    write_text_atomic(path, buffer.getvalue())


def summarize(rows: list[dict[str, Any]], kind: str) -> dict[str, Any]:
    """The campaign's robustness figures (``summary.json``), over the runs that exist."""
    ran = [r for r in rows if r["status"] != "missing"]
    ok = [r for r in ran if r["status"] == "ok"]
    successes = sum(bool(r["success"]) for r in ran)
    causes = Counter(r["failure_cause"] for r in ran if r["failure_cause"])
    examples = {}
    for r in ran:
        if r["failure_cause"] and r["failure_cause"] not in examples:
            examples[r["failure_cause"]] = r["error"] or r["variation"]
    groups = {}
    for name in dict.fromkeys(r["group"] for r in ran):
        members = [r for r in ran if r["group"] == name]
        good = sum(bool(r["success"]) for r in members)
        groups[name] = {
            "runs": len(members),
            "successes": good,
            "success_rate": good / len(members),
        }
    return {
        "kind": kind,
        "runs": len(rows),
        "runs_stored": len(ran),
        "runs_ok": len(ok),
        "runs_errored": len(ran) - len(ok),
        "successes": successes,
        "success_rate": successes / len(ran) if ran else None,
        "success_rate_ci95": _wilson(successes, len(ran)),
        "groups": groups,
        "distributions": {c: describe([r[c] for r in ok]) for c in ERROR_COLUMNS[kind]},
        "solve_time_ms": {
            "median_of_run_medians": _stat(ok, "solve_time_median_ms", np.median),
            "median_of_run_p95": _stat(ok, "solve_time_p95_ms", np.median),
            "max_of_run_p95": _stat(ok, "solve_time_p95_ms", np.max),
            "max": _stat(ok, "solve_time_max_ms", np.max),
        },
        "solver_failures_total": int(sum(r["solver_failures"] or 0 for r in ok)),
        "runs_with_solver_failures": sum(bool(r["solver_failures"]) for r in ok),
        **_illumination_kept(ok, kind),
        "failures_by_cause": dict(causes.most_common()),
        "failure_examples": examples,
    }


def _illumination_kept(ok: list[dict[str, Any]], kind: str) -> dict[str, Any]:
    """Illumination: the share of finished runs whose illuminance/distance constraint held
    within 5 % (the MPC's own margin) at every sample."""
    if kind != "illumination":
        return {}
    held = [
        r["illumination_violation_max"] <= 0.05
        for r in ok
        if r["illumination_violation_max"] is not None
    ]
    return {"illumination_held_rate": sum(held) / len(held) if held else None}


def write_summary(summary: dict[str, Any], path: str | Path) -> None:
    """Write :func:`summarize`'s figures as ``summary.json`` (atomically)."""
    write_json_atomic(path, summary)


def describe(values: list[Any]) -> dict[str, Any]:
    """n, min, p5, median, mean, p95, max of the finite values (None entries skipped)."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], float)
    if x.size == 0:
        return {"n": 0}
    q = np.percentile(x, [5, 50, 95])
    return {"n": int(x.size), "min": float(x.min()), "p5": float(q[0]), "median": float(q[1]),
            "mean": float(x.mean()), "p95": float(q[2]), "max": float(x.max())}  # fmt: skip


def _stat(rows: list[dict[str, Any]], column: str, fn: Any) -> float | None:
    x = [r[column] for r in rows if r[column] is not None]
    return float(fn(x)) if x else None


def _wilson(k: int, n: int, z: float = 1.96) -> list[float] | None:
    """95 % Wilson score interval of a success rate k/n."""
    if n == 0:
        return None
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [max(0.0, centre - half), min(1.0, centre + half)]


def _lookup(source: dict[str, Any], dotted: str) -> Any:
    value: Any = source
    for part in dotted.split("."):
        value = value.get(part) if isinstance(value, dict) else None
    return value


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, list):
        return "[" + ",".join(_text(v) for v in value) + "]"
    return str(value)
