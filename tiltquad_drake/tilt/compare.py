"""Side-by-side comparison of the report's three tilting-quadrotor scenarios."""

import warnings
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from tiltquad_drake.core.io import save_figure_atomic, write_text_atomic  # noqa: E402
from tiltquad_drake.core.scenario import load_scenario  # noqa: E402
from tiltquad_drake.tilt import metrics  # noqa: E402
from tiltquad_drake.tilt.run import RunResult, run_tilt  # noqa: E402

SCENARIOS = ("tilt_nominal", "tilt_wind", "tilt_noise")
DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"

# (metric key, column label, format); a list value is printed element-wise.
ROWS = (
    ("completed", "completed", "{}"),
    ("collision", "collision", "{}"),
    ("min_clearance", "min clearance [m]", "{:.3f}"),
    ("position_error_at_20s", "position error at 20 s [m]", "{:.4f}"),
    ("position_error_final", "position error final [m]", "{:.4f}"),
    ("position_error_max_after_1s", "position error max after 1 s [m]", "{:.4f}"),
    ("position_error_rms", "position error RMS [m]", "{:.4f}"),
    ("orientation_error_final", "orientation error final [rad]", "{:.2e}"),
    ("body_force_final", "body force final (mean of last 1 s) [N]", "{:.3f}"),
    ("solver_failures", "solver failures", "{}"),
    ("real_time_factor", "real-time factor", "{:.2f}"),
)


def _cell(value: Any, fmt: str) -> str:
    if value is None:
        return "—"
    if isinstance(value, list):
        return "[" + ", ".join(fmt.format(v) for v in value) + "]"
    if isinstance(value, dict):
        return ", ".join(f"{k} {v:.3g}" for k, v in value.items() if v is not None)
    return fmt.format(value)


def metrics_table(results: dict[str, dict[str, Any]]) -> str:
    """A markdown table: one row per metric, one column per scenario."""
    names = list(results)
    lines = ["| metric | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    rows = (*ROWS, ("solve_time_ms", "solve time [ms]", "{:.3g}"))
    for key, label, fmt in rows:
        cells = [_cell(results[n].get(key), fmt) for n in names]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def compare_tilt(
    out_dir: Path, *, solver: str | None = None, duration_s: float | None = None
) -> dict[str, RunResult]:
    """Run the three scenarios into ``out_dir/<name>/``; write compare.md and the error figure."""
    out_dir = Path(out_dir)
    runs: dict[str, RunResult] = {}
    for name in SCENARIOS:
        scenario = load_scenario(DIAGRAMS / f"{name}.yaml")
        if solver is not None:
            scenario.tilt.nmpc.solver = solver
            scenario.tilt.nmpc.validate()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the path's documented clearance warning
            runs[name] = run_tilt(scenario, out_dir / name, duration_s=duration_s)
    table = metrics_table({n: r.metrics for n, r in runs.items()})
    header = f"# Tilting quadrotor, the report's scenarios (solver: {solver or 'per scenario'})\n\n"
    write_text_atomic(out_dir / "compare.md", header + table)

    fig, ax = plt.subplots(figsize=(9, 4.5))
    for name, result in runs.items():
        ax.plot(result.log["time"], metrics.position_error(result.log), lw=1.3, label=name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("position error ‖p − p_ref‖ [m]")
    ax.set_title("Position error norm: nominal, constant wind, Gaussian wind (Figs. 8, 14b, 18b)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    save_figure_atomic(fig, out_dir / "position_errors.png", dpi=110)
    plt.close(fig)
    return runs
