"""The results table (``results.csv``, one row per campaign run) and ``summary.json``.

Columns, in order (empty cell = not applicable or not available; booleans as 0/1): the common
ones below, then the vehicle's parameters and results (``Vehicle.campaign_columns``; every
column is listed in ``docs/formats.md``).

``key`` (content hash, the folder under ``runs/``), ``group``, ``index`` (within the group),
``variation`` (the axis values, ``name=value`` separated by ``;``), ``kind``, ``seed``,
``status`` (ok | failed | missing = not run yet), ``success`` (ok and completed without
collision, with a healthy controller), ``failure_cause`` (``error: <ExceptionType>``,
``collision: <obstacle>``, the illumination run's stop reason, ``state not finite``,
``incomplete``, or ``controller unhealthy``: the run finished but its controller fell back on
too many steps, ``controller_healthy`` false by the rule of :mod:`tiltquad_drake.core.health`,
or ``estimator unhealthy``: its state estimator failed the rule of the same module),
``error_type``, ``error`` (first 300 characters).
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
from tiltquad_drake.vehicles import vehicle

COMMON = ("key", "group", "index", "variation", "kind", "seed", "status", "success",
          "failure_cause", "error_type", "error")  # fmt: skip


def columns(kind: str) -> list[str]:
    """The CSV header of a campaign of ``kind``."""
    cols = vehicle(kind).campaign_columns
    return [*COMMON, *cols.parameters, *cols.results]


def table(out_dir: str | Path) -> list[dict[str, Any]]:
    """One row per run of the campaign stored in ``out_dir`` (campaign order)."""
    store = RunStore(out_dir)
    manifest = store.read_manifest()
    kind = manifest["kind"]
    cols = vehicle(kind).campaign_columns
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
        row.update({k: run["parameters"].get(k) for k in cols.parameters})
        row.update({col: _lookup(sources[src], key) for col, (src, key) in cols.results.items()})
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
    if not m.get("completed"):
        return "incomplete"
    if m.get("controller_healthy") is False:  # absent (a result stored before it): healthy
        return "controller unhealthy"
    if m.get("estimator_healthy") is False:  # absent: no estimator (or stored before the rule)
        return "estimator unhealthy"
    return None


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
    contract = vehicle(kind)
    columns_ = contract.campaign_columns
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
        "distributions": {c: describe([r[c] for r in ok]) for c in columns_.errors},
        "solve_time_ms": {
            "median_of_run_medians": _stat(ok, "solve_time_median_ms", np.median),
            "median_of_run_p95": _stat(ok, "solve_time_p95_ms", np.median),
            "max_of_run_p95": _stat(ok, "solve_time_p95_ms", np.max),
            "max": _stat(ok, "solve_time_max_ms", np.max),
        },
        "solver_failures_total": int(sum(_count(r["solver_failures"]) for r in ok)),
        "runs_with_solver_failures": sum(_count(r["solver_failures"]) > 0 for r in ok),
        **contract.campaign_summary(ok),
        "failures_by_cause": dict(causes.most_common()),
        "failure_examples": examples,
    }


def write_summary(summary: dict[str, Any], path: str | Path) -> None:
    """Write :func:`summarize`'s figures as ``summary.json`` (atomically)."""
    write_json_atomic(path, summary)


def describe(values: list[Any]) -> dict[str, Any]:
    """n, min, p5, median, mean, p95, max of the finite values (None entries skipped)."""
    x = np.asarray([v for v in values if _is_number(v) and math.isfinite(v)], float)
    if x.size == 0:
        return {"n": 0}
    q = np.percentile(x, [5, 50, 95])
    return {"n": int(x.size), "min": float(x.min()), "p5": float(q[0]), "median": float(q[1]),
            "mean": float(x.mean()), "p95": float(q[2]), "max": float(x.max())}  # fmt: skip


def _stat(rows: list[dict[str, Any]], column: str, fn: Any) -> float | None:
    x = [r[column] for r in rows if _is_number(r[column])]
    return float(fn(x)) if x else None


def _count(value: Any) -> int:
    return int(value) if _is_number(value) and math.isfinite(value) else 0


def _is_number(value: Any) -> bool:
    """A stored value the summary can compute with (a hand-edited metrics.json may hold any
    JSON value)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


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
