"""The illumination quadrotor's campaign parts: its variation axis, table columns, summary.

Axis: ``initial_offset_m`` (added to x, y, z of the initial state); the run has nothing
random, so there is no ``seeds`` axis. The columns are documented in ``docs/formats.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from tiltquad_drake.campaign.variations import Choice, clean, offsets
from tiltquad_drake.core.vehicle import CampaignColumns
from tiltquad_drake.vehicles import Scenario

CAMPAIGN_COLUMNS = CampaignColumns(
    parameters=(
        "mode",
        "road_speed_m_s",
        "follow_height_m",
        "lamp_intensity_cd",
        "offset_x_m",
        "offset_y_m",
        "offset_z_m",
    ),
    results={
        "completed": ("m", "completed"),
        "simulated_time_s": ("m", "simulated_time_s"),
        "position_error_final_m": ("m", "position_error_final"),
        "illuminance_min_lx": ("m", "illuminance_min"),
        "illuminance_edge_min_lx": ("m", "illuminance_edge_min"),
        "spot_far_edge_max_m": ("m", "spot_far_edge_max"),
        "illumination_violation_max": ("m", "illumination_violation_max"),
        "constraint_violation_max": ("m", "constraint_violation_max"),
        "min_height_m": ("m", "min_height"),
        "max_height_m": ("m", "max_height"),
        "max_off_nadir_rad": ("m", "max_off_nadir"),
        "softened_steps": ("m", "softened_steps"),
        "solver_failures": ("m", "solver_failures"),
        "rotor_saturation_steps": ("m", "rotor_saturation_steps"),
        "solve_time_median_ms": ("m", "solve_time_ms.median"),
        "solve_time_p95_ms": ("m", "solve_time_ms.p95"),
        "solve_time_max_ms": ("m", "solve_time_ms.max"),
        "max_speed_m_s": ("s", "max_speed_m_s"),
        "wall_time_s": ("m", "wall_time_s"),
        "real_time_factor": ("m", "real_time_factor"),
        "worker": ("r", "worker"),
    },
    errors={
        "position_error_final_m": "final position error (m)",
        "illuminance_min_lx": "min illuminance at the spot (lx)",
        "illuminance_edge_min_lx": "min illuminance on the lit footprint (lx)",
        "illumination_violation_max": "max illumination violation (-)",
    },
    scatter_y="position_error_final_m",
)


def _initial_offset(value: Any, base: Scenario) -> list[Choice]:
    choices = []
    for d in offsets(value):
        x0 = list(map(float, base.illumination.initial_state))
        for j, k in enumerate((0, 2, 4)):  # χ = [x, ẋ, y, ẏ, z, ż, ...]
            x0[k] = clean(x0[k] + d[j])
        choices.append(Choice({"illumination.initial_state": x0}, {"offset_m": d}))
    return choices


AXES = {"initial_offset_m": _initial_offset}


def parameters(scenario: Scenario, base: Scenario) -> dict[str, Any]:
    """The physical values a run varies, as flat table columns; offsets relative to ``base``."""
    c, b = scenario.illumination, base.illumination
    return {
        "mode": c.mpc.mode,
        "road_speed_m_s": c.road.speed_m_s,
        "follow_height_m": c.mpc.follow_height_m,
        "lamp_intensity_cd": c.lamp.intensity_cd,
        **{
            f"offset_{a}_m": clean(c.initial_state[k] - b.initial_state[k])
            for a, k in zip("xyz", (0, 2, 4), strict=True)
        },
    }


def summarize_log(log: Mapping[str, np.ndarray], timing: Mapping[str, np.ndarray]) -> dict:
    """Final position (m) and peak speed (m/s)."""
    state = np.asarray(log["state"], float)
    return {
        "final_position_m": state[-1, [0, 2, 4]].tolist(),
        "max_speed_m_s": float(np.max(np.linalg.norm(state[:, [1, 3, 5]], axis=1))),
    }


def summary(ok_rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The share of finished runs whose footprint illuminance/distance constraint held within
    5 % (the MPC's own margin) at every sample."""
    held = [
        r["illumination_violation_max"] <= 0.05
        for r in ok_rows
        if r["illumination_violation_max"] is not None
    ]
    return {"illumination_held_rate": sum(held) / len(held) if held else None}
