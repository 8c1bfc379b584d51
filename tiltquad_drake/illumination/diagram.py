"""Build the illumination closed loop: GroundVehicle → IlluminationMpc → EulerQuadrotorPlant,
with the Lamp reading the plant, and a logger on every signal at the controller period.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from tiltquad_drake.illumination.control.mpc import IlluminationMpc
from tiltquad_drake.illumination.scenario import IlluminationScenario
from tiltquad_drake.illumination.systems.lamp import Lamp
from tiltquad_drake.illumination.systems.plant import EulerQuadrotorPlant
from tiltquad_drake.illumination.systems.vehicle import GroundVehicle


@dataclasses.dataclass
class IlluminationSystems:
    """The built diagram, its systems and its loggers (keyed by the log.npz array name)."""

    diagram: Diagram
    plant: EulerQuadrotorPlant
    vehicle: GroundVehicle
    lamp: Lamp
    mpc: IlluminationMpc
    loggers: dict[str, VectorLogSink]


#: Hook for visualisation: called with the builder and the (not yet built) systems.
Decorate = Callable[[DiagramBuilder, dict], None]


def build_illumination_diagram(
    config: IlluminationScenario, *, decorate: Decorate | None = None
) -> IlluminationSystems:
    """Wire the closed loop of ``config`` (validated here) and log every signal.

    ``decorate(builder, systems)`` may add more systems (e.g. a Meshcat scene) before the
    diagram is built; ``systems`` maps names ("plant", "vehicle", "lamp", "mpc") to systems.
    """
    config.validate()
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem(
        "plant", EulerQuadrotorPlant(config.quadrotor, config.initial_state)
    )
    vehicle = builder.AddNamedSystem(
        "vehicle", GroundVehicle(config.road, config.task.desired_illumination_distance_m)
    )
    lamp = builder.AddNamedSystem("lamp", Lamp(config.lamp))
    mpc = builder.AddNamedSystem(
        "mpc",
        IlluminationMpc(
            quadrotor=config.quadrotor, lamp=config.lamp, task=config.task, mpc=config.mpc
        ),
    )
    state = plant.GetOutputPort("state")
    builder.Connect(state, mpc.GetInputPort("state"))
    builder.Connect(vehicle.GetOutputPort("pose"), mpc.GetInputPort("vehicle_pose"))
    builder.Connect(vehicle.GetOutputPort("velocity"), mpc.GetInputPort("vehicle_velocity"))
    builder.Connect(mpc.GetOutputPort("u"), plant.GetInputPort("u"))
    builder.Connect(state, lamp.GetInputPort("state"))
    builder.Connect(vehicle.GetOutputPort("pose"), lamp.GetInputPort("vehicle_pose"))
    period = config.mpc.period_s
    sources = {
        "state": state,
        "u": mpc.GetOutputPort("u"),
        "solver_stats": mpc.GetOutputPort("solver_stats"),
        "timing": mpc.GetOutputPort("timing"),
        "vehicle_pose": vehicle.GetOutputPort("pose"),
        "vehicle_velocity": vehicle.GetOutputPort("velocity"),
        "illumination_target": vehicle.GetOutputPort("illumination_target"),
        "spot": lamp.GetOutputPort("spot"),
        "spot_offset": lamp.GetOutputPort("spot_offset"),
        "illuminance": lamp.GetOutputPort("illuminance"),
        "off_nadir_angle": lamp.GetOutputPort("off_nadir_angle"),
        "lit_ellipse": lamp.GetOutputPort("lit_ellipse"),
    }
    loggers = {}
    for name, port in sources.items():
        logger = LogVectorOutput(port, builder, period)
        logger.set_name(f"log_{name}")
        loggers[name] = logger
    if decorate is not None:
        decorate(builder, {"plant": plant, "vehicle": vehicle, "lamp": lamp, "mpc": mpc})
    diagram = builder.Build()
    diagram.set_name("illumination_closed_loop")
    return IlluminationSystems(diagram, plant, vehicle, lamp, mpc, loggers)
