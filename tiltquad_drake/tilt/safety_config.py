"""Collision shape and safety thresholds of the tilting quadrotor."""

import dataclasses
from typing import Self

from tiltquad_drake.core.validation import require_nonnegative, require_positive
from tiltquad_drake.tilt.room import (
    DRONE_HALF_HEIGHT_M,
    DRONE_RADIUS_M,
    NEAR_LATERAL_M,
    NEAR_VERTICAL_M,
)


@dataclasses.dataclass
class SafetyConfig:
    """The vehicle's collision shape and the near-surface warning thresholds.

    The collision shape is a vertical cylinder of horizontal radius ``collision_radius_m`` and
    half-height ``collision_half_height_m``: flat, not a sphere, because the report's run flies
    within 0.28 m of the floor to show the ground effect. The default radius 0.28 m is the wall
    inflation of the authors' code, so the report's runs are reproduced. ``tip_radius_m`` (None
    = arm length + rotor radius, 0.59 m) is the vehicle's physical extent, for which clearance
    is reported but which does not stop the run.
    """

    collision_radius_m: float = DRONE_RADIUS_M
    collision_half_height_m: float = DRONE_HALF_HEIGHT_M
    tip_radius_m: float | None = None
    near_lateral_m: float = NEAR_LATERAL_M
    near_vertical_m: float = NEAR_VERTICAL_M
    stop_on_collision: bool = True

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> Self:
        require_positive("collision_radius_m", self.collision_radius_m)
        require_nonnegative("collision_half_height_m", self.collision_half_height_m)
        if self.tip_radius_m is not None:
            require_positive("tip_radius_m", self.tip_radius_m)
        require_nonnegative("near_lateral_m", self.near_lateral_m)
        require_nonnegative("near_vertical_m", self.near_vertical_m)
        return self
