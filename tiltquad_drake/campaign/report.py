"""The campaign report: ``report.md`` with its PNG figures, from the results table.

Files (in the campaign folder): ``report.md``; ``hist_errors.png`` (one histogram per error
measure, successes and failures stacked); ``hist_solve_time.png`` (per-run median and p95 solve
times); ``scatter_error_vs_mismatch.png`` (tilt: max position error against the mass, inertia
and c_f scales); ``scatter_error_vs_parameters.png`` (the error against every other numeric
parameter the campaign varies). A figure whose data is empty is not written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from tiltquad_drake.core.io import write_text_atomic
from tiltquad_drake.core.plotting import (
    LEGEND_FONTSIZE,
    axis_label,
    figure_grid,
    save_figures,
    scenario_title,
)
from tiltquad_drake.vehicles import vehicle  # noqa: E402


def write_report(
    out_dir: str | Path,
    rows: list[dict[str, Any]],
    summary: dict[str, Any],
    *,
    title: str,
    description: str = "",
    execution: dict[str, Any] | None = None,
) -> list[Path]:
    """Write the figures and ``report.md`` into ``out_dir``; return the files written."""
    out = Path(out_dir)
    columns = vehicle(summary["kind"]).campaign_columns
    errors = dict(columns.errors)
    ok = [r for r in rows if r["status"] == "ok"]
    figures = [
        _histograms(ok, errors, out / "hist_errors.png", title),
        _solve_times(ok, out / "hist_solve_time.png", title),
    ]
    varying = [p for p in columns.parameters if _numeric_varies(ok, p)]
    y = columns.scatter_y
    for stem, group in columns.scatter_groups.items():
        members = [p for p in group if p in varying]
        figures.append(_scatter(ok, members, y, errors[y], out / f"{stem}.png", title))
        varying = [p for p in varying if p not in group]
    figures.append(
        _scatter(ok, varying, y, errors[y], out / "scatter_error_vs_parameters.png", title)
    )
    figures = [f for f in figures if f is not None]
    text = _markdown(summary, title, description, execution, figures)
    write_text_atomic(out / "report.md", text)
    return [*figures, out / "report.md"]


def _histograms(
    ok: list[dict[str, Any]], errors: dict[str, str], path: Path, title: str
) -> Path | None:
    cols = [c for c in errors if any(r[c] is not None for r in ok)]
    if not cols:
        return None
    fig, axes = _row_of_axes(len(cols), 4.2, scenario_title(title, "error distributions"))
    for ax, col in zip(axes, cols, strict=True):
        good = [r[col] for r in ok if r[col] is not None and r["success"]]
        bad = [r[col] for r in ok if r[col] is not None and not r["success"]]
        ax.hist([good, bad], bins=20, stacked=True, color=["tab:green", "tab:red"],
                label=[f"success ({len(good)})", f"failure ({len(bad)})"])  # fmt: skip
        ax.set_xlabel(errors[col])
        ax.set_ylabel(RUNS_LABEL)
        ax.legend(fontsize=LEGEND_FONTSIZE)
    return _save(fig, path)


def _solve_times(ok: list[dict[str, Any]], path: Path, title: str) -> Path | None:
    med = [r["solve_time_median_ms"] for r in ok if r["solve_time_median_ms"] is not None]
    p95 = [r["solve_time_p95_ms"] for r in ok if r["solve_time_p95_ms"] is not None]
    if not med:
        return None
    fig, (ax,) = _row_of_axes(1, 5.5, scenario_title(title, "solve times"))
    ax.hist([med, p95], bins=20, label=["per-run median", "per-run p95"])
    ax.set_xlabel(axis_label("solve time", "ms"))
    ax.set_ylabel(RUNS_LABEL)
    ax.legend(fontsize=LEGEND_FONTSIZE)
    return _save(fig, path)


def _scatter(
    ok: list[dict[str, Any]], params: list[str], y: str, y_label: str, path: Path, title: str
) -> Path | None:
    if not params:
        return None
    what = f"{y_label} vs parameters"
    fig, axes = _row_of_axes(len(params), 3.8, scenario_title(title, what))
    for ax, p in zip(axes, params, strict=True):
        for success, colour, label in (
            (True, "tab:green", "success"),
            (False, "tab:red", "failure"),
        ):
            pts = [(r[p], r[y]) for r in ok if r[p] is not None and r[y] is not None
                   and bool(r["success"]) == success]  # fmt: skip
            if pts:
                ax.scatter(*np.asarray(pts).T, s=14, color=colour, label=label, alpha=0.8)
        ax.set_xlabel(p)
        ax.set_ylabel(y_label)
    axes[0].legend(fontsize=LEGEND_FONTSIZE)
    return _save(fig, path)


RUNS_LABEL = "runs"


def _row_of_axes(n: int, width: float, title: str) -> tuple[Figure, list]:
    """``n`` gridded axes side by side, each ``width`` in wide, each with its own x axis."""
    return figure_grid(1, n, size=(width * n, 3.4), title=title, sharex=False, xlabel=None)


def _save(fig: Figure, path: Path) -> Path:
    (saved,) = save_figures({path.name: fig}, path.parent)
    return saved


def _numeric_varies(rows: list[dict[str, Any]], column: str) -> bool:
    values = {r[column] for r in rows if isinstance(r[column], int | float)}
    return len(values) > 1


def _markdown(
    s: dict[str, Any],
    title: str,
    description: str,
    execution: dict[str, Any] | None,
    figures: list[Path],
) -> str:
    rate = s["success_rate"]
    ci = s["success_rate_ci95"]
    lines = [f"# Campaign report: {title}", ""]
    if description:
        lines += [description.strip(), ""]
    lines += [
        f"- runs: {s['runs']} ({s['runs_stored']} stored, {s['runs_errored']} ended in an error)",
        f"- success (completed without collision): {s['successes']}/{s['runs_stored']}"
        + (f" = {100 * rate:.1f} % (95 % CI {100 * ci[0]:.1f}–{100 * ci[1]:.1f} %)" if ci else ""),
        f"- NMPC/MPC solver failures: {s['solver_failures_total']} in "
        f"{s['runs_with_solver_failures']} runs",
    ]
    if s.get("illumination_held_rate") is not None:
        lines.append(
            f"- illumination constraint held within 5 % all run long: "
            f"{100 * s['illumination_held_rate']:.1f} % of finished runs"
        )
    if execution:
        rpm = execution.get("runs_per_minute")
        lines.append(
            f"- last execution: {execution['executed']} runs executed, {execution['skipped']} "
            f"already stored, {execution['workers']} workers ({execution['scheduler']}), "
            f"{execution['wall_time_s']:.1f} s"
            + (f", {rpm:.1f} runs/min, concurrency {execution['concurrency']:.2f}" if rpm else "")
        )
    lines += [
        "",
        "## Success by group",
        "",
        "| group | runs | successes | rate |",
        "|---|---:|---:|---:|",
    ]
    for name, g in s["groups"].items():
        lines.append(
            f"| {name} | {g['runs']} | {g['successes']} | {100 * g['success_rate']:.0f} % |"
        )
    lines += ["", "## Distributions (runs that finished)", "",
              "| measure | n | min | p5 | median | mean | p95 | max |",
              "|---|---:|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    for col, d in s["distributions"].items():
        if d["n"]:
            vals = " | ".join(f"{d[k]:.4g}" for k in ("min", "p5", "median", "mean", "p95", "max"))
            lines.append(f"| {col} | {d['n']} | {vals} |")
    st = s["solve_time_ms"]
    lines += ["", "## Solve time (ms)", ""]
    lines += [
        f"- {k.replace('_', ' ')}: {'n/a' if v is None else f'{v:.3f}'}" for k, v in st.items()
    ]
    lines += ["", "## Failures by cause", ""]
    if not s["failures_by_cause"]:
        lines.append("none")
    for cause, n in s["failures_by_cause"].items():
        lines.append(f"- {cause}: {n} (e.g. {s['failure_examples'].get(cause)})")
    lines += ["", "## Figures", ""]
    lines += [f"![{f.stem}]({f.name})" for f in figures]
    lines += [
        "",
        "Per-run values: `results.csv` (columns in `tiltquad_drake.campaign.results`).",
        "",
    ]
    return "\n".join(lines)
