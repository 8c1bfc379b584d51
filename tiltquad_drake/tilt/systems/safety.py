"""SafetyMonitor: clearance of the vehicle to the room, for the collision stop and the logs."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from tiltquad_drake.tilt.dynamics import POSITION, STATE_SIZE
from tiltquad_drake.tilt.room import DEFAULT_ROOM, Room, near_surface_from_distances
from tiltquad_drake.tilt.safety_config import SafetyConfig

CLEARANCE = 0
NEAR_SURFACE = 1
TIP_CLEARANCE = 2


class SafetyMonitor(LeafSystem):
    """Clearance of the collision cylinder and of the physical tip radius; near-surface flag.

    .. pydrake_system::

        name: SafetyMonitor
        input_ports:
        - state
        output_ports:
        - safety

    - ``state`` (13): the plant state; only the position p (world, m) is used.
    - ``safety`` (3): [clearance (m) of the vertical collision cylinder (radius r, half-height h
      of :class:`SafetyConfig`; ≤ 0 is a collision), near-surface flag (1 when within 0.5 m of a
      wall laterally or 0.25 m of floor/ceiling, else 0), clearance (m) of a cylinder of the tip
      radius l + ρ (reported, never stops the run)].

    The simulator's monitor (see :func:`tiltquad_drake.tilt.run.collision_monitor`) reads this port;
    :meth:`obstacle_at` names the nearest obstacle for the log.
    """

    def __init__(self, config: SafetyConfig, tip_radius_m: float, room: Room = DEFAULT_ROOM):
        super().__init__()
        self._config = config.validate()
        self._room = room
        self._tip_radius = tip_radius_m
        self._radii = np.array([config.collision_radius_m, tip_radius_m, 0.0])
        self._half_heights = np.array([config.collision_half_height_m] * 2 + [0.0])
        self._state = self.DeclareVectorInputPort("state", STATE_SIZE)
        self.DeclareVectorOutputPort("safety", 3, self._calc_safety)

    def _clearances(self, p: np.ndarray) -> tuple[float, bool, float]:
        # One vectorised call for the three shapes (collision cylinder, tip cylinder, point):
        # this runs at every integrator step, and each call has a fixed NumPy overhead.
        c = self._config
        d = self._room.distances(np.tile(p, (3, 1)), self._radii, self._half_heights)
        near = near_surface_from_distances(d[2], c.near_lateral_m, c.near_vertical_m)
        return float(d[0].min()), bool(near), float(d[1].min())

    def _calc_safety(self, context: Context, output: BasicVector) -> None:
        p = self._state.Eval(context)[POSITION]
        if not np.all(np.isfinite(p)):
            output.SetFromVector([-np.inf, 1.0, -np.inf])
            return
        clearance, near, tip = self._clearances(p)
        output.SetFromVector([clearance, 1.0 if near else 0.0, tip])

    def obstacle_at(self, position_m: np.ndarray) -> str:
        """Name of the obstacle nearest to the collision cylinder at ``position_m``."""
        c = self._config
        return self._room.cylinder_clearance(
            position_m, c.collision_radius_m, c.collision_half_height_m
        ).obstacle
