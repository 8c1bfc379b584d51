"""The room of :class:`tiltquad_drake.tilt.room.Room` in Meshcat, plus target, path and waypoints.

Room's boxes are the only geometry source. Zero-thickness boxes (every boundary face and thin
wall) get a small visual thickness: outwards for the boundary faces (so the floor's top surface
is z = 0 and nothing covers the flight volume), centred on the plane for interior walls. Faces
the Room marks ``transparent`` (south wall, east wall, ceiling) are drawn semi-transparent.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from pydrake.geometry import Box as BoxShape
from pydrake.geometry import Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.tilt.room import Box, Room

RGBA = tuple[float, float, float, float]


@dataclasses.dataclass(frozen=True)
class RoomLook:
    """Colours (RGBA in [0, 1]) and visual sizes (m) of the room drawing."""

    thickness_m: float = 0.04
    floor_rgba: RGBA = (0.55, 0.5, 0.45, 1.0)
    outer_wall_rgba: RGBA = (0.85, 0.85, 0.82, 1.0)
    ceiling_rgba: RGBA = (0.9, 0.9, 0.9, 1.0)
    wall_rgba: RGBA = (0.7, 0.72, 0.78, 1.0)
    transparent_alpha: float = 0.15
    target_rgba: RGBA = (0.9, 0.05, 0.05, 1.0)
    target_size_m: float = 0.4
    path_rgba: RGBA = (0.1, 0.4, 0.9, 1.0)
    waypoint_rgba: RGBA = (0.1, 0.7, 0.2, 1.0)
    waypoint_radius_m: float = 0.06


def _rgba(values: RGBA, alpha: float | None = None) -> Rgba:
    return Rgba(values[0], values[1], values[2], values[3] if alpha is None else alpha)


def _visual_box(box: Box, room: Room, thickness_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre and size (m) of the drawn box: thin extents widened to ``thickness_m``."""
    center, size = box.center.copy(), box.size.copy()
    for axis in np.flatnonzero(size <= 0.0):
        size[axis] = thickness_m
        if box.kind != "wall":  # boundary face: grow outwards, away from the room's middle
            inward = 0.5 * room.bounds_max_m[axis] - center[axis]
            center[axis] -= np.copysign(0.5 * thickness_m, inward)
    return center, size


def add_room(
    meshcat: Meshcat, room: Room, prefix: str = "/room", look: RoomLook | None = None
) -> list[str]:
    """Draw every box of ``room.boxes`` at ``prefix/<box name>``; return the paths."""
    look = look or RoomLook()
    colours = {
        "floor": look.floor_rgba,
        "ceiling": look.ceiling_rgba,
        "outer_wall": look.outer_wall_rgba,
        "wall": look.wall_rgba,
    }
    paths = []
    for box in room.boxes:
        center, size = _visual_box(box, room, look.thickness_m)
        alpha = look.transparent_alpha if box.transparent else None
        path = f"{prefix}/{box.name}"
        meshcat.SetObject(path, BoxShape(*size), _rgba(colours[box.kind], alpha))
        meshcat.SetTransform(path, RigidTransform(center))
        paths.append(path)
    if room.window is not None:
        paths.append(add_outline(meshcat, f"{prefix}/window_frame", room.window, look.wall_rgba))
    return paths


def add_outline(meshcat: Meshcat, path: str, box: Box, rgba: RGBA) -> str:
    """The edge loop of a thin vertical rectangle (e.g. the window opening) as a line."""
    lo, hi = np.asarray(box.min_corner), np.asarray(box.max_corner)
    if hi[0] - lo[0] >= hi[1] - lo[1]:  # rectangle in the x-z plane
        corners = [(lo[0], lo[2]), (hi[0], lo[2]), (hi[0], hi[2]), (lo[0], hi[2]), (lo[0], lo[2])]
        pts = [(x, lo[1], z) for x, z in corners]
    else:
        corners = [(lo[1], lo[2]), (hi[1], lo[2]), (hi[1], hi[2]), (lo[1], hi[2]), (lo[1], lo[2])]
        pts = [(lo[0], y, z) for y, z in corners]
    meshcat.SetLine(path, np.asarray(pts, dtype=float).T, 2.0, _rgba(rgba))
    return path


def add_target(
    meshcat: Meshcat, path: str, position_m: Sequence[float], look: RoomLook | None = None
) -> list[str]:
    """A red 3-D cross (three thin bars) centred on ``position_m``; return the bar paths."""
    look = look or RoomLook()
    s, w = look.target_size_m, 0.03 * look.target_size_m / 0.4
    bars = {"bar_x": (s, w, w), "bar_y": (w, s, w), "bar_z": (w, w, s)}
    paths = []
    for name, size in bars.items():
        meshcat.SetObject(f"{path}/{name}", BoxShape(*size), _rgba(look.target_rgba))
        paths.append(f"{path}/{name}")
    meshcat.SetTransform(path, RigidTransform(np.asarray(position_m, dtype=float)))
    return paths


def add_polyline(
    meshcat: Meshcat, path: str, points_m: np.ndarray, rgba: RGBA, width_px: float = 2.0
) -> str:
    """A piecewise-linear line through ``points_m`` (N × 3, m), e.g. the reference path."""
    pts = np.asarray(points_m, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
        raise ConfigError(f"a polyline needs points of shape (N >= 2, 3), got {pts.shape}")
    meshcat.SetLine(path, np.ascontiguousarray(pts.T), width_px, _rgba(rgba))
    return path


def add_waypoints(
    meshcat: Meshcat, prefix: str, waypoints_m: np.ndarray, look: RoomLook | None = None
) -> list[str]:
    """Small spheres at ``prefix/wp_k`` for each waypoint (K × 3, m)."""
    look = look or RoomLook()
    paths = []
    for k, p in enumerate(np.asarray(waypoints_m, dtype=float).reshape(-1, 3)):
        path = f"{prefix}/wp_{k}"
        meshcat.SetObject(path, Sphere(look.waypoint_radius_m), _rgba(look.waypoint_rgba))
        meshcat.SetTransform(path, RigidTransform(p))
        paths.append(path)
    return paths
