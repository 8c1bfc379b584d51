"""The report's figure set for one tilting-quadrotor run (PNG files, one question each).

Reference dashed, actual solid, units on every axis, titles that name the scenario.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tiltquad_drake.core.io import save_figure_atomic  # noqa: E402
from tiltquad_drake.core.quaternion import euler_xyz  # noqa: E402
from tiltquad_drake.tilt import metrics  # noqa: E402
from tiltquad_drake.tilt.systems.voliro_allocator import wrap_to_window  # noqa: E402

AXES = ("x", "y", "z")
FIGURE_NAMES = (
    "position.png",
    "position_z.png",
    "velocity.png",
    "euler_angles.png",
    "angular_velocity.png",
    "errors.png",
    "wrench.png",
    "actuators.png",
)


def _readable_limits(ax, min_span: float = 0.1) -> None:  # noqa: ANN001
    """Widen a y-axis whose data span is rounding noise, so 1e-16 N does not fill the plot."""
    low, high = ax.get_ylim()
    if high - low < min_span * 1e-3:
        mid = 0.5 * (low + high)
        ax.set_ylim(mid - min_span / 2, mid + min_span / 2)


def _zoom_past_start(ax, t: np.ndarray, values: np.ndarray, after_s: float = 0.5) -> None:  # noqa: ANN001
    """Scale the y-axis to the data after ``after_s``: the first steps' transient (the vehicle
    at rest, the reference already moving) is ~10× larger than the rest and would hide it."""
    late = values[t >= after_s]
    if late.size == 0 or np.ptp(values) <= 1.5 * np.ptp(late):
        return
    lo, hi = float(np.min(late)), float(np.max(late))
    pad = 0.1 * max(hi - lo, 1e-3 * max(abs(lo), abs(hi), 1.0))
    ax.set_ylim(lo - pad, hi + pad)
    ax.text(0.01, 0.97, f"y zoomed to t ≥ {after_s} s", transform=ax.transAxes, fontsize=7,
            va="top", color="grey")  # fmt: skip


def _tracking(ax_row, t, actual, reference, labels, unit) -> None:  # noqa: ANN001
    for i, ax in enumerate(ax_row):
        ax.plot(t, actual[:, i], "-", lw=1.4, label="actual")
        ax.plot(t, reference[:, i], "--", lw=1.2, label="reference")
        ax.set_ylabel(f"{labels[i]} [{unit}]")
        ax.grid(alpha=0.3)
        _readable_limits(ax)
    ax_row[0].legend(loc="best")
    ax_row[-1].set_xlabel("time [s]")


def _save(fig, out_dir: Path, name: str) -> Path:  # noqa: ANN001
    fig.tight_layout()
    path = out_dir / name
    save_figure_atomic(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_tilt_run(log: dict[str, np.ndarray], title: str, out_dir: Path) -> list[Path]:
    """Write the report's figures (Figs. 6–13) for one run into ``out_dir``; return the paths."""
    t = log["time"]
    x, r = log["state"], log["reference"]
    paths = []

    fig, axs = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    _tracking(axs, t, x[:, 0:3], r[:, 0:3], [f"p_{a}" for a in AXES], "m")
    fig.suptitle(f"{title}: position tracking (Fig. 6a)")
    paths.append(_save(fig, out_dir, "position.png"))

    fig, ax = plt.subplots(figsize=(8, 4))
    _tracking([ax], t, x[:, 2:3], r[:, 2:3], ["p_z"], "m")
    for z_surface, label in ((0.28, "ground effect below 2ρ"), (3.72, "ceiling effect above")):
        ax.axhline(z_surface, color="grey", lw=0.8, ls=":", label=label)
    ax.legend(loc="best")
    ax.set_title(f"{title}: height and ground/ceiling effect (Fig. 6b)")
    paths.append(_save(fig, out_dir, "position_z.png"))

    fig, axs = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    _tracking(axs, t, x[:, 3:6], r[:, 3:6], [f"v_{a}" for a in AXES], "m/s")
    fig.suptitle(f"{title}: velocity tracking (Fig. 7a)")
    paths.append(_save(fig, out_dir, "velocity.png"))

    eul = np.array([euler_xyz(q) for q in x[:, 6:10]])
    eul_ref = np.array([euler_xyz(q) for q in r[:, 6:10]])
    fig, axs = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    _tracking(axs, t, eul, eul_ref, ["roll", "pitch", "yaw"], "rad")
    fig.suptitle(f"{title}: Euler angles XYZ (Fig. 7b)")
    paths.append(_save(fig, out_dir, "euler_angles.png"))

    fig, axs = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    _tracking(axs, t, x[:, 10:13], r[:, 10:13], [f"ω_{a}" for a in AXES], "rad/s")
    fig.suptitle(f"{title}: angular velocity tracking (Fig. 7c)")
    paths.append(_save(fig, out_dir, "angular_velocity.png"))

    errors = (
        (metrics.position_error(log), "position error [m]", "Fig. 8"),
        (metrics.velocity_error(log), "velocity error [m/s]", "Fig. 9"),
        (metrics.orientation_error(log), "orientation error [rad]", "Fig. 10"),
        (metrics.angular_velocity_error(log), "angular velocity error [rad/s]", "Fig. 11"),
    )
    fig, axs = plt.subplots(4, 1, sharex=True, figsize=(8, 9))
    for ax, (e, label, ref) in zip(axs, errors, strict=True):
        ax.plot(t, e, "-", lw=1.3)
        ax.set_ylabel(label)
        ax.set_title(f"norm ({ref})", fontsize=9)
        ax.grid(alpha=0.3)
    axs[-1].set_xlabel("time [s]")
    fig.suptitle(f"{title}: error norms")
    paths.append(_save(fig, out_dir, "errors.png"))

    fig, axs = plt.subplots(2, 3, sharex=True, figsize=(12, 6))
    names = ["f_x [N]", "f_y [N]", "f_z [N]", "τ_x [N·m]", "τ_y [N·m]", "τ_z [N·m]"]
    for i, ax in enumerate(axs.flat):
        ax.plot(t, log["wrench_actual"][:, i], "-", lw=1.3, label="actual (after aero effects)")
        ax.plot(t, log["wrench_command"][:, i], "--", lw=1.1, label="optimal (NMPC)")
        ax.set_ylabel(names[i])
        ax.grid(alpha=0.3)
        _readable_limits(ax)
        both = np.column_stack([log["wrench_actual"][:, i], log["wrench_command"][:, i]])
        _zoom_past_start(ax, t, both)
    axs[0, 0].legend(loc="best", fontsize=8)
    for ax in axs[1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"{title}: optimal vs actual body wrench (Fig. 12)")
    paths.append(_save(fig, out_dir, "wrench.png"))

    # Tilts near hover straddle atan2's ±π cut; show them in [0, 2π) around the hover tilt π.
    tilt = wrap_to_window(log["tilt_angles"], np.pi)
    fig, axs = plt.subplots(2, 1, sharex=True, figsize=(8, 7))
    for i in range(4):
        axs[0].plot(t, log["rotor_speed_squared"][:, i], lw=1.2, label=f"rotor {i + 1}")
        axs[1].plot(t, tilt[:, i], lw=1.2, label=f"rotor {i + 1}")
    _zoom_past_start(axs[0], t, log["rotor_speed_squared"])
    _zoom_past_start(axs[1], t, tilt)
    axs[0].set_ylabel("u_ω = |ω_r| ω_r [(rad/s)²]")
    axs[1].set_ylabel("tilt angle α [rad], wrapped to [0, 2π)")
    axs[1].set_xlabel("time [s]")
    for ax in axs:
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(f"{title}: actuator commands (Fig. 13)")
    paths.append(_save(fig, out_dir, "actuators.png"))
    return paths
