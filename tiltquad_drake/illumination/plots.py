"""Figures of one illumination run (PNG; reference dashed, actual solid, bounds dotted).

Uses ``matplotlib.figure.Figure`` directly (no pyplot state), so it is safe in scripts and tests.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from tiltquad_drake.core.io import save_figure_atomic
from tiltquad_drake.illumination.beam import height_bound_m
from tiltquad_drake.illumination.control.constraints import paper_bounds
from tiltquad_drake.illumination.scenario import IlluminationScenario

DPI = 110


def _figure(rows: int, title: str, height: float = 2.2) -> tuple[Figure, list]:
    fig = Figure(figsize=(9, height * rows + 0.6), constrained_layout=True)
    axes = list(fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0])
    fig.suptitle(title)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    return fig, axes


def inputs_figure(log: dict, config: IlluminationScenario, title: str) -> Figure:
    """u1 … u4 (applied, piecewise constant) with hover and the input bounds."""
    fig, axes = _figure(4, f"Inputs — {title}")
    t, u = log["time"], log["u"]
    lo, hi = config.mpc.input_bounds(config.quadrotor.hover_input())
    labels = ["u1 = T (N)", "u2 = τx (N·m)", "u3 = τy (N·m)", "u4 = τz (N·m)"]
    for i, ax in enumerate(axes):
        ax.step(t, u[:, i], where="pre", color="C0", label="applied")
        ax.axhline(config.quadrotor.hover_input()[i], color="k", ls="--", lw=0.8, label="hover")
        pad = 0.1 * (np.ptp(u[:, i]) + 1e-3)
        ax.set_ylim(u[:, i].min() - pad, u[:, i].max() + pad)
        for bound in (lo[i], hi[i]):
            if u[:, i].min() - pad < bound < u[:, i].max() + pad:
                ax.axhline(bound, color="r", ls=":", label="bound")
        ax.set_ylabel(labels[i])
    axes[0].legend(loc="upper right", fontsize=8)
    return fig


def position_figure(log: dict, title: str) -> Figure:
    """x, y, z against the follow reference."""
    fig, axes = _figure(3, f"Position — {title}")
    for ax, i, name in zip(axes, (0, 2, 4), "xyz", strict=True):
        ax.plot(log["time"], log["reference"][:, i], "k--", label="reference")
        ax.plot(log["time"], log["state"][:, i], "C0", label="actual")
        ax.set_ylabel(f"{name} (m)")
    axes[0].legend(loc="best", fontsize=8)
    return fig


def attitude_figure(log: dict, config: IlluminationScenario, title: str) -> Figure:
    """Roll, pitch (with the paper's θ0 in mode paper) and yaw against the road heading."""
    fig, axes = _figure(3, f"Attitude — {title}")
    t, x, ref = log["time"], log["state"], log["reference"]
    for ax, i, name in zip(axes, (6, 8, 10), ("roll φ", "pitch θ", "yaw ψ"), strict=True):
        ax.plot(t, np.degrees(ref[:, i]), "k--", label="reference")
        ax.plot(t, np.degrees(x[:, i]), "C0", label="actual")
        ax.set_ylabel(f"{name} (deg)")
    if config.mpc.mode == "paper":
        theta0 = math.degrees(paper_bounds(config.task, config.lamp, warn=False).pitch_max_rad)
        for sign in (1, -1):
            axes[1].axhline(
                sign * theta0, color="r", ls=":", label="θ0 bound" if sign > 0 else None
            )
    axes[2].axhline(90.0, color="0.5", lw=0.6)
    axes[1].legend(loc="best", fontsize=8)
    return fig


def height_figure(log: dict, config: IlluminationScenario, title: str) -> Figure:
    """Height with the illuminance bound sqrt(I0/E0)·cos^{3/2}γ (and the paper's printed one)."""
    fig, axes = _figure(1, f"Height — {title}", height=3.2)
    ax, t = axes[0], log["time"]
    bound = height_bound_m(
        config.lamp.intensity_cd, config.task.min_illuminance_lx, np.cos(log["off_nadir_angle"])
    )
    ax.plot(t, log["reference"][:, 4], "k--", label="reference")
    ax.plot(t, log["state"][:, 4], "C0", label="actual")
    ax.plot(t, bound, "r:", label="E ≥ E0 bound sqrt(I0/E0)·cos^1.5 γ")
    if config.mpc.mode == "paper":
        z_max = paper_bounds(config.task, config.lamp, warn=False).height_max_m
        ax.axhline(z_max, color="m", ls=":", label=f"paper bound {z_max:.2f} m")
    ax.set_ylabel("height z (m)")
    ax.legend(loc="best", fontsize=8)
    return fig


def illumination_figure(log: dict, config: IlluminationScenario, title: str) -> Figure:
    """Spot ahead of / beside the vehicle and the illuminance at the spot."""
    fig, axes = _figure(3, f"Illumination — {title}")
    t, off = log["time"], log["spot_offset"]
    axes[0].axhline(config.task.desired_illumination_distance_m, color="k", ls="--", label="l_d")
    axes[0].plot(t, off[:, 0], "C0", label="spot")
    axes[0].set_ylabel("spot ahead (m)")
    axes[1].axhline(0.0, color="k", ls="--")
    axes[1].plot(t, off[:, 1], "C0")
    axes[1].set_ylabel("spot left (m)")
    axes[2].axhline(config.task.min_illuminance_lx, color="r", ls=":", label="E0")
    axes[2].plot(t, np.maximum(log["illuminance"], 0.1), "C0", label="E at spot (floor 0.1)")
    axes[2].set_ylabel("illuminance (lx)")
    axes[2].set_yscale("log")
    for ax in (axes[0], axes[2]):
        ax.legend(loc="best", fontsize=8)
    return fig


def ground_track_figure(log: dict, title: str) -> Figure:
    """Top view: vehicle path, drone ground track, spot path and lit ellipses every second."""
    fig = Figure(figsize=(7, 7), constrained_layout=True)
    ax = fig.subplots()
    pose, x, spot = log["vehicle_pose"], log["state"], log["spot"]
    ax.plot(pose[:, 0], pose[:, 1], "k--", label="vehicle (reference)")
    ax.plot(x[:, 0], x[:, 2], "C0", label="quadrotor ground track")
    ax.plot(spot[:, 0], spot[:, 1], "C1", label="lit spot centre")
    step = max(1, int(round(1.0 / max(np.diff(log["time"]).mean(), 1e-9))))
    for e in log["lit_ellipse"][::step]:
        if e[5] > 0.5:
            ax.add_patch(
                Ellipse(
                    (e[0], e[1]),
                    2 * e[2],
                    2 * e[3],
                    angle=math.degrees(e[4]),
                    fill=False,
                    color="C1",
                    lw=0.7,
                )
            )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"Ground track — {title}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return fig


def save_run_figures(
    log: dict, config: IlluminationScenario, out_dir: pathlib.Path, *, title: str
) -> list[pathlib.Path]:
    """Write every figure of one run into ``out_dir``; return the paths."""
    figures = {
        "inputs": inputs_figure(log, config, title),
        "position": position_figure(log, title),
        "attitude": attitude_figure(log, config, title),
        "height": height_figure(log, config, title),
        "illumination": illumination_figure(log, config, title),
        "ground_track": ground_track_figure(log, title),
    }
    paths = []
    for name, fig in figures.items():
        path = pathlib.Path(out_dir) / f"{name}.png"
        save_figure_atomic(fig, path, dpi=DPI)
        paths.append(path)
    return paths
