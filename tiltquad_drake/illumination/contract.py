"""The illumination quadrotor's vehicle contract (registered in :mod:`tiltquad_drake.vehicles`)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.vehicle import Progress, RunResult, Vehicle
from tiltquad_drake.illumination import campaign


class IlluminationVehicle(Vehicle):
    """The quadrotor that follows a car and lights the road ahead of it."""

    name = "illumination"
    rendered_diagrams = {"illumination_mpc": "illumination_constrained"}
    commands = {"compare-illumination": "tiltquad_drake.illumination.compare:main"}
    campaign_columns = campaign.CAMPAIGN_COLUMNS

    def build_diagram(self, scenario: Any, *, meshcat: Any = None) -> Any:
        from tiltquad_drake.illumination.diagram import build_illumination_diagram
        from tiltquad_drake.illumination.run import meshcat_decorator

        config = scenario.illumination
        decorate = meshcat_decorator(meshcat, config.task.min_illuminance_lx)
        return build_illumination_diagram(config, decorate=decorate)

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
        from tiltquad_drake.illumination.run import run_illumination

        return run_illumination(
            scenario,
            out_dir,
            duration_s=duration_s,
            progress=progress,
            figures=figures,
            replay=replay,
            meshcat=meshcat,
        )

    def check_log(self, signals: Mapping[str, np.ndarray], where: str) -> None:
        from tiltquad_drake.illumination.scene.animation import check_signals

        try:
            check_signals(signals)
        except ConfigError as exc:
            raise ConfigError(f"{where}: unreadable 'illumination' log: {exc}") from None

    def summarize_log(
        self, log: Mapping[str, np.ndarray], timing: Mapping[str, np.ndarray]
    ) -> dict[str, Any]:
        return campaign.summarize_log(log, timing)

    def campaign_parameters(self, scenario: Any, base: Any) -> dict[str, Any]:
        return campaign.parameters(scenario, base)

    def campaign_axes(self) -> Mapping[str, Any]:
        return campaign.AXES

    def campaign_summary(self, ok_rows: list[dict[str, Any]]) -> dict[str, Any]:
        return campaign.summary(ok_rows)

    def publish(
        self,
        meshcat: Any,
        signals: Mapping[str, np.ndarray],
        meta: Mapping[str, Any],
        *,
        html_path: str | Path | None = None,
        fps: float | None = None,
    ) -> Any:
        from tiltquad_drake.illumination.scene.animation import publish_illumination_run

        return publish_illumination_run(meshcat, signals, meta, html_path=html_path, fps=fps)

    def play_live(
        self,
        meshcat: Any,
        signals: Mapping[str, np.ndarray],
        meta: Mapping[str, Any],
        *,
        speed: float = 1.0,
    ) -> int:
        from tiltquad_drake.illumination.scene.replay import play_live

        return play_live(meshcat, signals, meta, speed=speed)


VEHICLE = IlluminationVehicle()
