"""The point mass's vehicle contract: entry point ``pointmass`` of group ``tiltquad.vehicles``.

Only the contract is imported when tiltquad loads its registry: the section and the simulation
are imported inside the methods that need them.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.vehicle import Progress, RunResult, Vehicle

#: The log's signals besides ``time`` and ``meta``: shape per sample.
LOG_SIGNALS: dict[str, tuple[int, ...]] = {"state": (2,), "force": ()}


class PointMassVehicle(Vehicle):
    """A point mass on a line with a PD controller to a setpoint."""

    name = "pointmass"
    log_keys = frozenset(LOG_SIGNALS)
    summary_keys = ("controller_healthy", "position_error_final_m", "overshoot_m")

    @property
    def section_type(self) -> type:
        from tiltquad_pointmass.section import PointMassSection

        return PointMassSection

    def build_diagram(self, scenario: Any, *, meshcat: Any = None) -> Any:
        from tiltquad_pointmass.run import build_diagram

        return build_diagram(scenario.pointmass)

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
        from tiltquad_pointmass.run import run_pointmass

        return run_pointmass(scenario, Path(out_dir), duration_s=duration_s, progress=progress)

    def check_log(self, signals: Mapping[str, np.ndarray], where: str) -> None:
        n = signals["time"].size
        for key, shape in LOG_SIGNALS.items():
            arr = signals.get(key)
            if arr is None or arr.shape != (n, *shape):
                got = "nothing" if arr is None else arr.shape
                raise ConfigError(f"{where}: signal {key!r} must have shape {(n, *shape)}: {got}")


VEHICLE = PointMassVehicle()
