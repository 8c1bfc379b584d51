"""The illumination scene in Meshcat: ground, road, vehicle, drone, light cone, lit spot.

Paths under ``prefix`` (default ``/illumination``):

========================  =====================================================================
``ground``                opaque plane, top face at z = 0 (it also hides the cone below ground)
``road/{surface,dashes}``  the road strip and its dashed centre line
``vehicle``               X_WV = (x, y, 0, Rz(ψ)) of ``vehicle_pose``; ``body``, ``cabin``
``drone``                 X_WB from the Euler state; the :func:`add_drone` parts, rotors level
``drone/beam``            the lamp mount, −z along the beam axis (−z_body tilted forward by β)
``drone/beam/cone``       a unit-length cone of half-angle α, scaled uniformly to reach the ground
``spot``                  centre and azimuth of the lit ellipse (hidden when it is invalid)
``spot/{lit,dim}``        flat unit ellipses scaled to the semi-axes; ``dim`` (warning colour) is
                          shown instead of ``lit`` while the illuminance is below E0
``target/{pole,ball}``     the desired illumination point l_d (a pole that shows above the car)
========================  =====================================================================

Attitude: :class:`EulerQuadrotorPlant` uses R = Rz(ψ)Ry(θ)Rx(φ) in ENU/FLU (θ > 0 nose down),
which is Drake's ``RollPitchYaw(φ, θ, ψ)``. The cone is a right circular cone about the beam
axis: made long enough that its rim lies wholly below z = 0, the opaque ground cuts it exactly
along the lit ellipse, so only a uniform scale (which the StaticHtml player animates) is needed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from pydrake.geometry import Box, Cylinder, Ellipsoid, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from tiltquad_drake.illumination.road import Road
from tiltquad_drake.viz.drone_model import ROTOR_NAMES, DroneLook, add_drone, rotor_transforms

RGBA = tuple[float, float, float, float]
MAX_BEAM_LENGTH_M = 60.0
"""Cone length (m) drawn when the beam's far edge reaches the horizon."""
ROAD_Z_M, DASH_Z_M, SPOT_Z_M = 0.03, 0.06, 0.09
"""Heights (m) of road, centre line and spot over the ground: a few cm, or the depth buffer
(about 1.5 cm resolution 50 m from the camera) lets the ground show through far away."""


@dataclasses.dataclass(frozen=True)
class IlluminationLook:
    """Colours (RGBA in [0, 1]) and sizes (m) of the illumination scene."""

    ground_rgba: RGBA = (0.36, 0.45, 0.32, 1.0)
    ground_margin_m: float = 15.0
    road_width_m: float = 6.0
    road_rgba: RGBA = (0.22, 0.22, 0.24, 1.0)
    dash_rgba: RGBA = (0.95, 0.95, 0.9, 1.0)
    vehicle_size_m: tuple[float, float, float] = (4.2, 1.8, 0.8)
    vehicle_rgba: RGBA = (0.1, 0.35, 0.8, 1.0)
    cabin_rgba: RGBA = (0.15, 0.18, 0.22, 1.0)
    beam_rgba: RGBA = (1.0, 0.95, 0.55, 0.22)
    spot_rgba: RGBA = (1.0, 0.88, 0.2, 1.0)  # opaque: drawn before the translucent cone
    dim_rgba: RGBA = (0.95, 0.15, 0.1, 1.0)
    target_rgba: RGBA = (0.1, 0.85, 0.25, 1.0)
    target_height_m: float = 2.5
    ambient_intensity: float = 2.5
    fill_intensity: float = 1.5


def drone_transform(state: np.ndarray) -> RigidTransform:
    """X_WB from χ = [x, ẋ, y, ẏ, z, ż, φ, φ̇, θ, θ̇, ψ, ψ̇] (m, rad)."""
    return RigidTransform(
        RollPitchYaw(state[6], state[8], state[10]), [state[0], state[2], state[4]]
    )


def vehicle_transform(pose: np.ndarray) -> RigidTransform:
    """X_WV from ``vehicle_pose`` = [x, y, z, ψ] (m, rad), on the ground."""
    return RigidTransform(RotationMatrix.MakeZRotation(pose[3]), [pose[0], pose[1], 0.0])


def spot_transform(ellipse: np.ndarray, height_m: float = SPOT_Z_M) -> RigidTransform:
    """Pose of the lit ellipse [cx, cy, a, b, azimuth, valid]: x along the semi-major axis."""
    return RigidTransform(
        RotationMatrix.MakeZRotation(ellipse[4]), [ellipse[0], ellipse[1], height_m]
    )


def spot_scale(ellipse: np.ndarray) -> list[float]:
    """Scale of the unit ellipse: the semi-axes (m), kept > 0 so three.js stays finite."""
    return [max(float(ellipse[2]), 1e-3), max(float(ellipse[3]), 1e-3), 1.0]


def beam_length_m(height_m: float, off_nadir_rad: float, half_angle_rad: float) -> float:
    """Axial length L whose rim lies wholly below the ground: h / (cos γ − tan α sin γ) (m)."""
    c = math.cos(off_nadir_rad) - math.tan(half_angle_rad) * math.sin(off_nadir_rad)
    if height_m <= 0.0 or c <= height_m / MAX_BEAM_LENGTH_M:
        return MAX_BEAM_LENGTH_M
    return height_m / c


def road_strip(
    xy: np.ndarray, heading: np.ndarray, width_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (3 × 2N) and triangles (3 × 2(N−1)) of a strip along centre points ``xy``."""
    n = np.column_stack([-np.sin(heading), np.cos(heading)]) * (0.5 * width_m)
    left, right = xy + n, xy - n
    verts = np.zeros((2 * len(xy), 3))
    verts[0::2, :2], verts[1::2, :2] = left, right
    verts[:, 2] = ROAD_Z_M
    i = 2 * np.arange(len(xy) - 1)
    faces = np.concatenate([np.stack([i, i + 1, i + 2]), np.stack([i + 1, i + 3, i + 2])], axis=1)
    return np.ascontiguousarray(verts.T), np.ascontiguousarray(faces, dtype=np.int32)


def unit_cone(half_angle_rad: float, sides: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """Lateral surface of a cone with apex at 0, axis −z, length 1: (3 × V, 3 × F)."""
    phi = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    r = math.tan(half_angle_rad)
    rim = np.column_stack([r * np.cos(phi), r * np.sin(phi), -np.ones(sides)])
    verts = np.vstack([np.zeros(3), rim])
    k = np.arange(sides)
    faces = np.stack([np.zeros(sides, int), 1 + k, 1 + (k + 1) % sides])
    return np.ascontiguousarray(verts.T), np.ascontiguousarray(faces, dtype=np.int32)


class IlluminationParts:
    """Creates the scene (:meth:`build`) and poses it for one instant (:meth:`show`).

    ``half_angle_rad`` α and ``mounting_tilt_rad`` β are the lamp's; ``drone_look`` sizes the drone.
    """

    def __init__(
        self,
        meshcat: Meshcat,
        *,
        half_angle_rad: float,
        mounting_tilt_rad: float,
        drone_look: DroneLook | None = None,
        look: IlluminationLook | None = None,
        prefix: str = "/illumination",
    ) -> None:
        self.meshcat = meshcat
        self.half_angle_rad = float(half_angle_rad)
        self.mounting_tilt_rad = float(mounting_tilt_rad)
        self.drone_look = drone_look or DroneLook()
        self.look = look or IlluminationLook()
        p = self.prefix = prefix.rstrip("/")
        self.ground_path, self.road_path = f"{p}/ground", f"{p}/road"
        self.vehicle_path, self.drone_path = f"{p}/vehicle", f"{p}/drone"
        self.beam_path = f"{p}/drone/beam"
        self.cone_path = f"{self.beam_path}/cone"
        self.spot_path, self.target_path = f"{p}/spot", f"{p}/target"
        self.spot_variant_paths = (f"{p}/spot/lit", f"{p}/spot/dim")

    def build(self, road_xy: np.ndarray, road_heading: np.ndarray, extent_xy: np.ndarray) -> None:
        """Draw everything (replacing what ``prefix`` held): the road through ``road_xy`` (N × 2,
        m) with headings ψ (N, rad) and a ground covering it and ``extent_xy`` (K × 2, m)."""
        mc, look = self.meshcat, self.look
        mc.Delete(self.prefix)
        mc.SetProperty("/Grid", "visible", False)  # it would z-fight with the ground at z = 0
        # Meshcat's point lights reach ~10 m from the origin; a road scene needs more ambient.
        mc.SetProperty("/Lights/AmbientLight/<object>", "intensity", look.ambient_intensity)
        mc.SetProperty("/Lights/FillLight/<object>", "intensity", look.fill_intensity)
        pts = np.vstack([road_xy, np.asarray(extent_xy, float).reshape(-1, 2)])
        lo, hi = pts.min(axis=0) - look.ground_margin_m, pts.max(axis=0) + look.ground_margin_m
        mc.SetObject(self.ground_path, Box(*(hi - lo), 0.1), Rgba(*look.ground_rgba))
        mc.SetTransform(self.ground_path, RigidTransform([*(0.5 * (lo + hi)), -0.05]))
        verts, faces = road_strip(road_xy, road_heading, look.road_width_m)
        mc.SetTriangleMesh(f"{self.road_path}/surface", verts, faces, Rgba(*look.road_rgba))
        self._add_dashes(road_xy)
        length, width, height = look.vehicle_size_m
        body, cabin = f"{self.vehicle_path}/body", f"{self.vehicle_path}/cabin"
        mc.SetObject(body, Box(length, width, height), Rgba(*look.vehicle_rgba))
        mc.SetTransform(body, RigidTransform([0.0, 0.0, 0.2 + 0.5 * height]))
        mc.SetObject(cabin, Box(0.5 * length, 0.9 * width, 0.7 * height), Rgba(*look.cabin_rgba))
        mc.SetTransform(cabin, RigidTransform([-0.1 * length, 0.0, 0.2 + 1.35 * height]))
        add_drone(mc, self.drone_path, self.drone_look)
        level = rotor_transforms(np.full(4, np.pi), self.drone_look.arm_length_m)  # hubs up
        for name, X in zip(ROTOR_NAMES, level, strict=True):
            mc.SetTransform(f"{self.drone_path}/{name}", X)
        mount = RotationMatrix.MakeYRotation(-self.mounting_tilt_rad)  # −z → [sin β, 0, −cos β]
        mc.SetTransform(self.beam_path, RigidTransform(mount))
        cone_v, cone_f = unit_cone(self.half_angle_rad)
        mc.SetTriangleMesh(self.cone_path, cone_v, cone_f, Rgba(*look.beam_rgba))
        colours = (look.spot_rgba, look.dim_rgba)
        for path, rgba in zip(self.spot_variant_paths, colours, strict=True):
            mc.SetObject(path, Ellipsoid(1.0, 1.0, 0.005), Rgba(*rgba))
        mc.SetProperty(self.spot_variant_paths[1], "visible", False)
        h = look.target_height_m
        mc.SetObject(f"{self.target_path}/pole", Cylinder(0.04, h), Rgba(*look.target_rgba))
        mc.SetTransform(f"{self.target_path}/pole", RigidTransform([0.0, 0.0, 0.5 * h]))
        mc.SetObject(f"{self.target_path}/ball", Sphere(0.15), Rgba(*look.target_rgba))
        mc.SetTransform(f"{self.target_path}/ball", RigidTransform([0.0, 0.0, h]))

    def _add_dashes(self, road_xy: np.ndarray, dash_m: float = 3.0, gap_m: float = 3.0) -> None:
        seg = np.linalg.norm(np.diff(road_xy, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        starts = np.arange(0.0, s[-1] - dash_m, dash_m + gap_m)
        if starts.size == 0:
            return
        a = np.column_stack([np.interp(starts, s, road_xy[:, i]) for i in (0, 1)])
        b = np.column_stack([np.interp(starts + dash_m, s, road_xy[:, i]) for i in (0, 1)])
        z = np.full((len(a), 1), DASH_Z_M)
        self.meshcat.SetLineSegments(
            f"{self.road_path}/dashes",
            np.ascontiguousarray(np.hstack([a, z]).T),
            np.ascontiguousarray(np.hstack([b, z]).T),
            2.0,
            Rgba(*self.look.dash_rgba),
        )

    def set_camera(self, points_xy: np.ndarray, heading_rad: float) -> None:
        """Look at the middle of ``points_xy`` (K × 2, m) from the right of ``heading_rad``."""
        lo, hi = points_xy.min(axis=0), points_xy.max(axis=0)
        centre, size = 0.5 * (lo + hi), max(float(np.linalg.norm(hi - lo)), 20.0)
        right = np.array([math.sin(heading_rad), -math.cos(heading_rad)])
        back = -np.array([math.cos(heading_rad), math.sin(heading_rad)])
        eye = np.array([*(centre + size * (0.55 * right + 0.25 * back)), 0.35 * size])
        self.meshcat.SetCameraPose(eye, np.array([*centre, 0.0]))

    def show(
        self,
        state: np.ndarray,
        vehicle_pose: np.ndarray,
        target: np.ndarray,
        ellipse: np.ndarray,
        off_nadir_rad: float,
        dim: bool,
    ) -> None:
        """Pose everything for one instant, live (the recording uses the same functions)."""
        mc = self.meshcat
        mc.SetTransform(self.drone_path, drone_transform(state))
        mc.SetTransform(self.vehicle_path, vehicle_transform(vehicle_pose))
        mc.SetTransform(self.target_path, RigidTransform([target[0], target[1], 0.0]))
        length = beam_length_m(float(state[4]), off_nadir_rad, self.half_angle_rad)
        mc.SetProperty(self.cone_path, "scale", [length] * 3)
        mc.SetProperty(self.spot_path, "visible", bool(ellipse[5] > 0.5))
        mc.SetTransform(self.spot_path, spot_transform(ellipse))
        lit, dimmed = self.spot_variant_paths
        for path in self.spot_variant_paths:
            mc.SetProperty(path, "scale", spot_scale(ellipse))
        mc.SetProperty(lit, "visible", not dim)
        mc.SetProperty(dimmed, "visible", bool(dim))


# -- what to draw for a log ----------------------------------------------------------------------

ROAD_BEHIND_M = 30.0
"""Road drawn behind the vehicle's start (m): the default start is 8 m behind the car."""


def sample_road(
    road: Road, end_m: float, start_m: float = -ROAD_BEHIND_M
) -> tuple[np.ndarray, np.ndarray]:
    """Centre points (N × 2, m) and headings (N, rad) every metre of arc length."""
    s = np.linspace(start_m, end_m, max(int(math.ceil(end_m - start_m)), 1) + 1)
    poses = np.array([road.pose(float(si))[:3] for si in s])
    return poses[:, :2], poses[:, 2]


def parts_for_log(
    meshcat: Meshcat,
    signals: Mapping[str, np.ndarray],
    settings: Mapping[str, Any],
    prefix: str = "/illumination",
) -> IlluminationParts:
    """Build the scene of a log (road as far as the car drove, ground over both tracks)."""
    parts = IlluminationParts(
        meshcat,
        half_angle_rad=settings["half_angle_rad"],
        mounting_tilt_rad=settings["mounting_tilt_rad"],
        drone_look=DroneLook(arm_length_m=settings["arm_length_m"]),
        prefix=prefix,
    )
    state, pose = signals["state"], signals["vehicle_pose"]
    if settings.get("road") is not None:
        end = settings["speed_m_s"] * float(signals["time"][-1]) + 40.0
        road_xy, heading = sample_road(settings["road"], end)
    else:
        road_xy, heading = pose[:, :2], pose[:, 3]
    track = np.vstack([state[:, [0, 2]], pose[:, :2]])
    parts.build(road_xy, heading, track)
    parts.set_camera(track, float(np.median(pose[:, 3])))
    return parts
