"""DroneLiveView: a LeafSystem that shows the drone in Meshcat while a simulation runs.

Every ``publish_period_s`` (default 1/30 s of simulated time) it poses the drone, tilts the
rotors, colours it red while the near flag is set, extends the trail (every
``trail_every`` publishes) and reports simulation time to Meshcat's realtime-rate panel. On
the first sample with clearance ≤ 0 it marks the collision. The static scene is drawn at
construction (``reference_m``, ``waypoints_m``). Nothing is recorded: after the run, record
the log with :func:`tiltquad_drake.tilt.scene.animation.publish_run` on the same Meshcat.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.framework import Context, EventStatus, LeafSystem

from tiltquad_drake.core.validation import require_positive
from tiltquad_drake.tilt.dynamics import STATE_SIZE, TiltState
from tiltquad_drake.tilt.room import DEFAULT_ROOM, Room
from tiltquad_drake.tilt.scene.layout import TiltQuadScene
from tiltquad_drake.viz.drone_model import DroneLook, body_pose


class DroneLiveView(LeafSystem):
    """Live Meshcat view of the tilting quadrotor (what it draws: the module docstring).

    .. pydrake_system::

        name: DroneLiveView
        input_ports:
        - state
        - tilt_angles
        - safety

    - ``state`` (13): the plant state [p (m), v (m/s), q = [w, x, y, z], ω (rad/s)].
    - ``tilt_angles`` (4): α_i of the rotors, rad.
    - ``safety`` (3): [clearance (m), near-surface flag (0/1), tip clearance (m)], as
      :class:`~tiltquad_drake.tilt.systems.safety.SafetyMonitor` gives it.
    """

    def __init__(
        self,
        meshcat: Meshcat,
        room: Room = DEFAULT_ROOM,
        *,
        publish_period_s: float = 1.0 / 30.0,
        look: DroneLook | None = None,
        reference_m: np.ndarray | None = None,
        waypoints_m: np.ndarray | None = None,
        trail_every: int = 3,
        prefix: str = "/tiltquad",
    ) -> None:
        super().__init__()
        require_positive("publish_period_s", publish_period_s)
        self.scene = TiltQuadScene(meshcat, room, prefix=prefix, look=look)
        self.scene.build(reference_m, waypoints_m)
        self._trail: list[np.ndarray] = []
        self._trail_every = max(int(trail_every), 1)
        self._publishes = 0
        self._collided = False
        self.DeclareVectorInputPort("state", STATE_SIZE)
        self.DeclareVectorInputPort("tilt_angles", 4)
        self.DeclareVectorInputPort("safety", 3)
        self.DeclarePeriodicPublishEvent(publish_period_s, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def _publish(self, context: Context) -> EventStatus:
        x = self.get_input_port(0).Eval(context)
        p = TiltState(x).position
        tilt = self.get_input_port(1).Eval(context)
        safety = self.get_input_port(2).Eval(context)
        scene, mc = self.scene, self.scene.meshcat
        scene.show(body_pose(x), tilt, bool(safety[1] > 0.5))
        self._trail.append(np.array(p))
        self._publishes += 1
        if self._publishes % self._trail_every == 0:
            scene.set_trail(np.asarray(self._trail))
        if safety[0] <= 0.0 and not self._collided:
            self._collided = True
            scene.add_collision(p, scene.room.cylinder_clearance(p).obstacle)
            scene.show_collision(True)
        mc.SetSimulationTime(context.get_time())
        return EventStatus.Succeeded()

    def reset(self) -> None:
        """Forget the trail and the collision before re-running a simulation."""
        self._trail.clear()
        self._publishes = 0
        self._collided = False
        self.scene.show_collision(False)
