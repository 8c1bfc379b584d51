"""Side-by-side comparison of the report's three tilting-quadrotor scenarios."""

import warnings
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from tiltquad_drake.core.io import write_text_atomic
from tiltquad_drake.core.plotting import axis_label, figure_grid, plot_actual, save_figures
from tiltquad_drake.tilt import metrics
from tiltquad_drake.tilt.metrics import position_error_max_away_from_rows as away_peak
from tiltquad_drake.tilt.run import RunResult, run_tilt
from tiltquad_drake.vehicles import load_scenario

SCENARIOS = ("tilt_nominal", "tilt_wind", "tilt_noise")

# (metric key, column label, format); a list value is printed element-wise.
ROWS = (
    ("completed", "completed", "{}"),
    ("collision", "collision", "{}"),
    ("min_clearance", "min clearance [m]", "{:.3f}"),
    ("position_error_at_20s", "position error at 20 s [m]", "{:.4f}"),
    ("position_error_final", "position error final [m]", "{:.4f}"),
    ("position_error_max_after_1s", "position error max after 1 s [m]", "{:.4f}"),
    # From the log, not metrics.json: see metrics.away_from_rows.
    ("position_error_max_away_from_rows", "… away from the obstacle rows [m]", "{:.4f}"),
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
        scenario = load_scenario(name)
        if solver is not None:
            scenario.tilt.nmpc.solver = solver
            scenario.tilt.nmpc.validate()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the path's documented clearance warning
            runs[name] = run_tilt(scenario, out_dir / name, duration_s=duration_s)
    table = metrics_table(
        {
            n: {**r.metrics, "position_error_max_away_from_rows": away_peak(r.log)}
            for n, r in runs.items()
        }
    )
    header = f"# Tilting quadrotor, the report's scenarios (solver: {solver or 'per scenario'})\n\n"
    write_text_atomic(out_dir / "compare.md", header + table)

    save_figures({"position_errors.png": position_errors_figure(runs)}, out_dir)
    return runs


def position_errors_figure(runs: dict[str, RunResult]) -> Figure:
    """The position error norm of every run over time, one line each."""
    fig, (ax,) = figure_grid(size=(9.0, 4.5))
    for name, result in runs.items():
        plot_actual(ax, result.log["time"], metrics.position_error(result.log), label=name, lw=1.3)
    ax.set_ylabel(axis_label("position error ‖p − p_ref‖", "m"))
    ax.set_title("Position error norm: nominal, constant wind, Gaussian wind (Figs. 8, 14b, 18b)")
    ax.legend()
    return fig


def main(argv: list[str] | None = None, prog: str = "tiltquad compare") -> int:
    """``tiltquad compare``: the nominal, constant-wind and Gaussian-wind runs side by side in
    ``--out`` (default ``out/compare``): compare.md, position_errors.png and each run."""
    from tiltquad_drake.core.cli import OUT_ROOT, OneLineParser, fail, positive_float
    from tiltquad_drake.core.errors import ConfigError
    from tiltquad_drake.tilt.control.config import SOLVERS

    parser = OneLineParser(prog=prog, description=main.__doc__.splitlines()[0])
    parser.add_argument("--solver", choices=SOLVERS, help="override every scenario's solver")
    parser.add_argument("--out", type=Path, default=OUT_ROOT / "compare")
    parser.add_argument("--duration", type=positive_float, help="shorten every run (s)")
    args = parser.parse_args(argv)
    try:
        compare_tilt(args.out, solver=args.solver, duration_s=args.duration)
    except ConfigError as exc:
        return fail(prog, str(exc))
    print((args.out / "compare.md").read_text())
    return 0
