"""Road geometry: a chain of straight segments and circular arcs on the ground plane z = 0.

A road is a start pose plus segments of given length and constant curvature κ (1/m, positive
turns left, 0 straight); heading ψ(s) = ψ_start + ∫κ ds is measured counter-clockwise from +x
(ENU), so the default road heading +y has ψ = π/2, the yaw the paper's quadrotor settles at.
Past the last segment the road continues straight, so a run never falls off its end.
"""

# No ``from __future__ import annotations``: yaml_load_typed reads the dataclass field types.

import dataclasses
import math

import numpy as np

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.validation import require_finite, require_length, require_positive


@dataclasses.dataclass
class RoadSegment:
    """One piece of road: ``length_m`` long with constant ``curvature_1_per_m`` (0 = straight)."""

    length_m: float = 1000.0
    curvature_1_per_m: float = 0.0


@dataclasses.dataclass
class RoadParams:
    """The road and how the vehicle drives it (constant ``speed_m_s`` from t = 0)."""

    start_xy_m: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0])
    start_heading_deg: float = 90.0
    speed_m_s: float = 5.0
    segments: list[RoadSegment] = dataclasses.field(default_factory=lambda: [RoadSegment()])

    def validate(self) -> "RoadParams":
        """Raise :class:`ConfigError` naming the first invalid field; return self."""
        require_length("road.start_xy_m", self.start_xy_m, 2)
        require_finite("road.start_heading_deg", self.start_heading_deg)
        require_positive("road.speed_m_s", self.speed_m_s)
        if not self.segments:
            raise ConfigError("road.segments must list at least one segment")
        for i, seg in enumerate(self.segments):
            require_positive(f"road.segments[{i}].length_m", seg.length_m)
            require_finite(f"road.segments[{i}].curvature_1_per_m", seg.curvature_1_per_m)
        return self


class Road:
    """Closed-form pose along a validated :class:`RoadParams` as a function of arc length."""

    def __init__(self, params: RoadParams) -> None:
        params.validate()
        self._kappa = np.array([seg.curvature_1_per_m for seg in params.segments], dtype=float)
        self._length = np.array([seg.length_m for seg in params.segments], dtype=float)
        self._s0 = np.concatenate([[0.0], np.cumsum(self._length)])
        starts = [(float(params.start_xy_m[0]), float(params.start_xy_m[1]))]
        headings = [math.radians(params.start_heading_deg)]
        for kappa, length in zip(self._kappa, self._length, strict=True):
            x, y, h = _advance(starts[-1][0], starts[-1][1], headings[-1], kappa, length)
            starts.append((x, y))
            headings.append(h)
        self._xy0 = np.array(starts)
        self._h0 = np.array(headings)

    @property
    def total_length_m(self) -> float:
        """Length of the listed segments (the road continues straight after it)."""
        return float(self._s0[-1])

    def pose(self, s_m: float) -> tuple[float, float, float, float]:
        """(x, y, heading, curvature) at arc length ``s_m`` ≥ 0 (m, m, rad, 1/m)."""
        i = int(np.searchsorted(self._s0, s_m, side="right")) - 1
        i = min(max(i, 0), len(self._length))
        kappa = float(self._kappa[i]) if i < len(self._length) else 0.0
        ds = s_m - float(self._s0[i])
        x, y, h = _advance(
            float(self._xy0[i, 0]), float(self._xy0[i, 1]), float(self._h0[i]), kappa, ds
        )
        return x, y, h, kappa


def _advance(
    x: float, y: float, heading: float, kappa: float, ds: float
) -> tuple[float, float, float]:
    """Move ``ds`` along a constant-curvature path (exact for arcs and straight lines)."""
    h1 = heading + kappa * ds
    if abs(kappa * ds) < 1e-9:
        return x + ds * math.cos(heading), y + ds * math.sin(heading), h1
    return (
        x + (math.sin(h1) - math.sin(heading)) / kappa,
        y - (math.cos(h1) - math.cos(heading)) / kappa,
        h1,
    )


def extrapolate_constant_turn(
    pose: np.ndarray, velocity: np.ndarray, times_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Predict vehicle positions and headings at ``times_s`` ahead assuming constant speed and
    turn rate (exact within one road segment).

    ``pose`` = [x, y, z, ψ], ``velocity`` = [vx, vy, vz, ψ̇]; returns (N×3 positions, N headings).
    """
    speed = math.hypot(velocity[0], velocity[1])
    rate = float(velocity[3])
    heading = pose[3] + rate * times_s
    if abs(rate) < 1e-9:
        dx = speed * times_s * math.cos(pose[3])
        dy = speed * times_s * math.sin(pose[3])
    else:
        radius = speed / rate
        dx = radius * (np.sin(heading) - math.sin(pose[3]))
        dy = -radius * (np.cos(heading) - math.cos(pose[3]))
    pos = np.column_stack([pose[0] + dx, pose[1] + dy, np.full_like(times_s, pose[2])])
    return pos, heading
