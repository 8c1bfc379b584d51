"""The illumination quadrotor's vehicle contract (registered in :mod:`tiltquad_drake.vehicles`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.vehicle import Vehicle

#: The signals of an illumination log: the loggers of ``illumination/diagram.py``, the
#: reference the run adds and its ``completed`` flag (0-d).
LOG_SIGNALS = (
    "state", "u", "u_applied", "rotor_speed_squared", "rotor_saturated", "solver_stats",
    "timing", "vehicle_pose", "vehicle_velocity", "illumination_target", "spot", "spot_offset",
    "illuminance", "off_nadir_angle", "lit_ellipse", "illuminance_edge", "far_edge",
    "reference", "completed",
)  # fmt: skip


class IlluminationVehicle(Vehicle):
    """The quadrotor that follows a car and lights the road ahead of it."""

    name = "illumination"
    rendered_diagrams = {"illumination_mpc": "illumination_constrained"}
    log_keys = frozenset(LOG_SIGNALS)
    runner = "tiltquad_drake.illumination.run:run_illumination"
    publisher = "tiltquad_drake.illumination.scene.animation:publish_illumination_run"
    player = "tiltquad_drake.illumination.scene.replay:play_live"
    commands = {"compare-illumination": "tiltquad_drake.illumination.compare:main"}
    summary_keys = (
        "controller_healthy", "control_effort", "illuminance_min", "constraint_violation_max",
        "spot_speed_rms", "solver_failures",
    )  # fmt: skip
    campaign_module = "tiltquad_drake.illumination.campaign"

    def build_diagram(self, scenario: Any, *, meshcat: Any = None) -> Any:
        from tiltquad_drake.illumination.diagram import build_illumination_diagram
        from tiltquad_drake.illumination.run import meshcat_decorator

        config = scenario.illumination
        decorate = meshcat_decorator(meshcat, config.task.min_illuminance_lx)
        return build_illumination_diagram(config, decorate=decorate)

    def check_log(self, signals: Mapping[str, np.ndarray], where: str) -> None:
        from tiltquad_drake.illumination.scene.animation import check_signals

        try:
            check_signals(signals)
        except ConfigError as exc:
            raise ConfigError(f"{where}: unreadable 'illumination' log: {exc}") from None


VEHICLE = IlluminationVehicle()
