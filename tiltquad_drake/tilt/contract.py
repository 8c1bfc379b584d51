"""The tilting quadrotor's vehicle contract (registered in :mod:`tiltquad_drake.vehicles`)."""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.vehicle import Progress, RunResult, Vehicle
from tiltquad_drake.tilt import campaign

#: Signals every tilting-quadrotor log has, with their widths (``docs/formats.md``).
LOG_SIGNALS: dict[str, int] = {
    "state": 13,
    "reference": 13,
    "wrench_command": 6,
    "wrench_rotors": 6,
    "wrench_actual": 6,
    "rotor_speed_squared": 4,
    "tilt_angles": 4,
    "allocator_saturated": 4,
    "disturbance_force": 3,
    "solver_stats": 4,
    "safety": 3,
}


class TiltVehicle(Vehicle):
    """The tilting quadrotor with NMPC in the room."""

    name = "tilt"
    rendered_diagrams = {"tilt_open_loop": "tilt_open_loop", "tilt_nmpc": "tilt_nominal"}
    commands = {"compare": "tiltquad_drake.tilt.compare:main"}
    campaign_columns = campaign.CAMPAIGN_COLUMNS

    def build_diagram(self, scenario: Any, *, meshcat: Any = None) -> Any:
        from tiltquad_drake.tilt.diagram import build_tilt_diagram

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the path's clearance note: the run reports it
            return build_tilt_diagram(scenario.tilt, seed=scenario.random_seed, meshcat=meshcat)

    def run(
        self,
        scenario: Any,
        out_dir: Path,
        *,
        duration_s: float | None = None,
        progress: Progress | None = None,
        figures: bool = True,
        replay: bool = True,
        meshcat: Any = None,
    ) -> RunResult:
        from tiltquad_drake.tilt.run import run_tilt

        return run_tilt(
            scenario,
            out_dir,
            duration_s=duration_s,
            progress=progress,
            figures=figures,
            replay=replay,
            meshcat=meshcat,
        )

    def check_log(self, signals: Mapping[str, np.ndarray], where: str) -> None:
        n = signals["time"].size
        for key, width in LOG_SIGNALS.items():
            arr = signals.get(key)
            if arr is None:
                raise ConfigError(f"{where}: missing signal {key!r}")
            if arr.shape != (n, width):
                raise ConfigError(
                    f"{where}: signal {key!r} must have shape ({n}, {width}), got {arr.shape}"
                )

    def summarize_log(
        self, log: Mapping[str, np.ndarray], timing: Mapping[str, np.ndarray]
    ) -> dict[str, Any]:
        return campaign.summarize_log(log, timing)

    def campaign_parameters(self, scenario: Any, base: Any) -> dict[str, Any]:
        return campaign.parameters(scenario, base)

    def campaign_axes(self) -> Mapping[str, Any]:
        return campaign.AXES

    def publish(
        self,
        meshcat: Any,
        signals: Mapping[str, np.ndarray],
        meta: Mapping[str, Any],
        *,
        html_path: str | Path | None = None,
        fps: float | None = None,
    ) -> Any:
        from tiltquad_drake.tilt.scene.animation import publish_run

        return publish_run(meshcat, signals, meta, html_path=html_path, fps=fps)

    def play_live(
        self,
        meshcat: Any,
        signals: Mapping[str, np.ndarray],
        meta: Mapping[str, Any],
        *,
        speed: float = 1.0,
    ) -> int:
        from tiltquad_drake.tilt.scene.replay import play_live

        return play_live(meshcat, signals, meta, speed=speed)


VEHICLE = TiltVehicle()
