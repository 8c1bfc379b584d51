"""Run several illumination scenarios and put them side by side: a markdown table of metrics and
figures like the paper's (inputs, states, pitch and height with bounds, lit-spot path).
"""

import math
import pathlib
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from tiltquad_drake.core.io import save_figure_atomic, write_json_atomic, write_text_atomic
from tiltquad_drake.illumination.control.constraints import paper_bounds
from tiltquad_drake.illumination.run import run_illumination
from tiltquad_drake.illumination.scenario import IlluminationScenario
from tiltquad_drake.illumination.scenario_file import load_illumination_file

#: (metric key, label, scale, format, what the paper reports for its constrained run)
ROWS = (
    ("u1_settling_time", "u1 settling time (s, ±2 %)", 1.0, "{:.2f}", "2.3 (unconstrained ≈ 1)"),
    ("u4_settling_time", "u4 settling time (s, ±2 %)", 1.0, "{:.2f}", "2.3"),
    ("control_effort", "control effort Σ‖u − u_h‖²Δt", 1.0, "{:.1f}", "lower than unconstrained"),
    ("max_height", "max height (m)", 1.0, "{:.2f}", ""),
    ("height_bound", "height bound enforced (m)", 1.0, "{:.2f}", "6.36 (printed)"),
    ("max_pitch", "max abs pitch (deg)", 180 / math.pi, "{:.1f}", "≤ θ0"),
    ("pitch_bound", "pitch bound enforced (deg)", 180 / math.pi, "{:.1f}", "θ0 undefined"),
    ("max_roll", "max abs roll (deg)", 180 / math.pi, "{:.1f}", ""),
    ("max_off_nadir", "max beam off-nadir γ (deg)", 180 / math.pi, "{:.1f}", ""),
    ("constraint_violation_max", "mode's constraint violation (rel.)", 1.0, "{:.3g}", "0"),
    ("illumination_violation_max", "E ≥ E0 / ld_max violation (rel.)", 1.0, "{:.3g}", ""),
    ("illuminance_min", "min illuminance at spot (lx)", 1.0, "{:.1f}", "≥ E0 = 250"),
    ("spot_ahead_min", "spot ahead of car, min (m)", 1.0, "{:.2f}", ""),
    ("spot_ahead_max", "spot ahead of car, max (m)", 1.0, "{:.2f}", ""),
    ("spot_ahead_final", "spot ahead of car, final (m)", 1.0, "{:.2f}", ""),
    ("spot_distance_max", "max spot–car distance (m)", 1.0, "{:.2f}", "within 12.3"),
    ("spot_speed_rms", "spot speed rel. car, RMS (m/s)", 1.0, "{:.2f}", "smooth"),
    ("spot_jerk_rms", "spot jerk rel. car, RMS (m/s³)", 1.0, "{:.0f}", ""),
    ("yaw_final", "final yaw (deg)", 180 / math.pi, "{:.2f}", "90"),
    ("solver_failures", "QP failures", 1.0, "{:.0f}", ""),
)


#: Runs drawn over each other: the second wide and pale so identical runs stay visible.
STYLES = ({"lw": 1.6}, {"lw": 3.2, "alpha": 0.45}, {"lw": 1.1})


def _style(index: int) -> dict:
    return STYLES[index % len(STYLES)]


def _cell(value, scale: float, fmt: str) -> str:
    return "—" if value is None else fmt.format(value * scale)


def markdown_table(results: dict[str, dict]) -> str:
    """Metrics of each run in a column (plus the paper's numbers where it gives them)."""
    names = list(results)
    lines = [
        "| metric | " + " | ".join(names) + " | paper (constrained) |",
        "|---" * (len(names) + 2) + "|",
    ]
    for key, label, scale, fmt, paper in ROWS:
        cells = [_cell(results[n].get(key), scale, fmt) for n in names]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {paper} |")
    timing = [
        "{median:.3f} / {p95:.3f} / {max:.2f}".format(**results[n]["solve_time_ms"]) for n in names
    ]
    lines.append("| QP solve ms (median / p95 / max) | " + " | ".join(timing) + " | |")
    return "\n".join(lines) + "\n"


def _axes(rows: int, title: str) -> tuple[Figure, list]:
    fig = Figure(figsize=(9, 2.1 * rows + 0.6), constrained_layout=True)
    axes = list(fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0])
    fig.suptitle(title)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    return fig, axes


def comparison_figures(logs: dict, configs: dict[str, IlluminationScenario]) -> dict:
    """Figures overlaying the runs (one colour per run; reference dashed, bounds dotted)."""
    names = list(logs)
    first = logs[names[0]]
    figs = {}
    fig, axes = _axes(4, "Inputs u1 … u4")
    for k, name in enumerate(names):
        for i, ax in enumerate(axes):
            t, u = logs[name]["time"], logs[name]["u"][:, i]
            ax.step(t, u, where="pre", label=name, **_style(k))
    for ax, label in zip(axes, ("u1 = T (N)", "u2 = τx (N·m)", "u3 = τy (N·m)", "u4 = τz (N·m)"),
                         strict=True):  # fmt: skip
        ax.set_ylabel(label)
    axes[0].legend(fontsize=8)
    figs["compare_inputs"] = fig
    fig, axes = _axes(4, "States x, y, z, ψ (reference dashed)")
    for ax, i, label in zip(
        axes, (0, 2, 4, 10), ("x (m)", "y (m)", "z (m)", "ψ (deg)"), strict=True
    ):
        scale = 180 / math.pi if i == 10 else 1.0
        ax.plot(first["time"], scale * first["reference"][:, i], "k--", label="reference")
        for k, name in enumerate(names):
            ax.plot(logs[name]["time"], scale * logs[name]["state"][:, i], label=name, **_style(k))
        ax.set_ylabel(label)
    axes[0].legend(fontsize=8)
    figs["compare_states"] = fig
    fig, axes = _axes(2, "Pitch and height with their bounds")
    config = configs[names[0]]
    pb = paper_bounds(config.task, config.lamp, warn=False)
    E0, I0 = config.task.min_illuminance_lx, config.lamp.intensity_cd
    for k, name in enumerate(names):
        t, x = logs[name]["time"], logs[name]["state"]
        axes[0].plot(t, np.degrees(x[:, 8]), label=name, **_style(k))
        line = axes[1].plot(t, x[:, 4], label=name, **_style(k))[0]
        if configs[name].mpc.mode == "exact":
            bound = math.sqrt(I0 / E0) * np.cos(logs[name]["off_nadir_angle"]) ** 1.5
            axes[1].plot(t, bound, ":", color=line.get_color(), label=f"{name}: E ≥ E0 bound")
    axes[0].axhline(math.degrees(pb.pitch_max_rad), color="m", ls=":", label="paper θ0 (repaired)")
    axes[0].set_ylabel("pitch θ (deg)")
    axes[1].axhline(pb.height_max_m, color="m", ls=":", label="paper height bound")
    axes[1].axhline(math.sqrt(I0 / E0), color="r", ls=":", label="sqrt(I0/E0), straight down")
    axes[1].plot(first["time"], first["reference"][:, 4], "k--", label="reference")
    axes[1].set_ylabel("height z (m)")
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=7, ncol=2, loc="lower right")
    figs["compare_pitch_height"] = fig
    fig, axes = _axes(3, "Illumination centre relative to the car")
    for k, name in enumerate(names):
        t, off = logs[name]["time"], logs[name]["spot_offset"]
        axes[0].plot(t, off[:, 0], label=name, **_style(k))
        axes[1].plot(t, off[:, 1], label=name, **_style(k))
        axes[2].plot(t, np.maximum(logs[name]["illuminance"], 0.1), label=name, **_style(k))
    axes[0].axhline(config.task.desired_illumination_distance_m, color="k", ls="--", label="l_d")
    axes[0].set_ylabel("ahead (m)")
    axes[1].set_ylabel("left (m)")
    axes[2].axhline(E0, color="r", ls=":", label="E0")
    axes[2].set_yscale("log")
    axes[2].set_ylabel("E at spot (lx)")
    for ax in (axes[0], axes[2]):
        ax.legend(fontsize=8)
    figs["compare_spot"] = fig
    fig = Figure(figsize=(7, 7), constrained_layout=True)
    ax = fig.subplots()
    ax.plot(first["vehicle_pose"][:, 0], first["vehicle_pose"][:, 1], "k--", label="car")
    for k, name in enumerate(names):
        spot = logs[name]["spot"]
        ax.plot(spot[:, 0], spot[:, 1], label=f"{name}: lit spot", **_style(k))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Illumination centre path (top view)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    figs["compare_spot_path"] = fig
    return figs


def compare_illumination(
    scenario_files: Sequence[pathlib.Path],
    out_dir: pathlib.Path,
    *,
    duration_s: float | None = None,
    quiet: bool = False,
) -> dict[str, dict]:
    """Run each file into ``out_dir/<name>/`` and write ``comparison.md``/``.json`` and the
    ``compare_*.png`` figures into ``out_dir``; return the metrics by run name."""
    out_dir = pathlib.Path(out_dir)
    results, logs, configs = {}, {}, {}
    for path in scenario_files:
        spec = load_illumination_file(path)
        run_dir = out_dir / spec.name
        results[spec.name] = run_illumination(
            spec.config, name=spec.name, seed=spec.seed, out_dir=run_dir, quiet=quiet,
            duration_s=duration_s if duration_s is not None else spec.duration_s,
        )  # fmt: skip
        with np.load(run_dir / "log.npz") as data:
            logs[spec.name] = {k: data[k] for k in data.files}
        configs[spec.name] = spec.config
    write_text_atomic(out_dir / "comparison.md", markdown_table(results))
    write_json_atomic(out_dir / "comparison.json", results)
    for name, fig in comparison_figures(logs, configs).items():
        save_figure_atomic(fig, out_dir / f"{name}.png", dpi=110)
    return results
