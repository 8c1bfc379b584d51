"""The ``pointmass:`` section of a scenario file.

No ``from __future__ import annotations``: ``yaml_load_typed`` reads the field types.
"""

import dataclasses
import math
from typing import Self

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.simulator_settings import SimulatorSettings
from tiltquad_drake.core.validation import require_positive


@dataclasses.dataclass
class PointMassSection:
    """A point mass m on a line, force u = k (setpoint - x) - c ẋ, starting at rest."""

    mass_kg: float = 1.0
    setpoint_m: float = 1.0
    initial_position_m: float = 0.0
    stiffness_n_per_m: float = 4.0  # k, the proportional gain
    damping_n_s_per_m: float = 2.0  # c, the derivative gain
    log_period_s: float = 0.01

    def validate(self) -> Self:
        require_positive("mass_kg", self.mass_kg)
        require_positive("stiffness_n_per_m", self.stiffness_n_per_m)
        require_positive("log_period_s", self.log_period_s)
        if not (math.isfinite(self.damping_n_s_per_m) and self.damping_n_s_per_m >= 0):
            raise ConfigError(f"damping_n_s_per_m must be >= 0, got {self.damping_n_s_per_m}")
        for name in ("setpoint_m", "initial_position_m"):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f"{name} must be finite, got {getattr(self, name)}")
        return self

    def default_simulator(self) -> SimulatorSettings:
        """Error-controlled RK3, tight enough to match the analytic response to 1e-6 m."""
        return SimulatorSettings(accuracy=1e-8, max_step_size=self.log_period_s)
