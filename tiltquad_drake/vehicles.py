"""The vehicle registry and the scenario file's schema, which is made of the vehicles' sections.

A scenario file is YAML with ``name``, ``random_seed``, ``simulation_duration``, optional
integrator settings ``simulator:`` (:class:`~tiltquad_drake.core.simulator_settings.
SimulatorSettings`) and exactly one vehicle section (``tilt:`` or ``illumination:``). A file
only overrides what it names (``yaml_load_typed(..., retain_map_defaults=True)``), and a
``simulator:`` mapping overrides only the named fields of the vehicle's default settings.

Registering a vehicle: add its section to :class:`Scenario` and its contract to
:data:`VEHICLES`. Nothing else (command line, campaigns, replay, renderings) names a vehicle.
"""

# No ``from __future__ import annotations``: yaml_load_typed reads the dataclass field types.

import dataclasses
import importlib
import os
from pathlib import Path
from typing import Any, Self

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.limits import require_duration
from tiltquad_drake.core.scenario import load_typed, read_text
from tiltquad_drake.core.simulator_settings import SimulatorSettings
from tiltquad_drake.core.validation import require_plain_name, require_positive
from tiltquad_drake.core.vehicle import Vehicle
from tiltquad_drake.illumination.scenario import IlluminationScenario
from tiltquad_drake.tilt.scenario import TiltScenario

#: Vehicle name (its scenario section and log kind) -> "module:attribute" of its contract,
#: imported on first use so that loading a scenario does not import every simulation.
VEHICLES: dict[str, str] = {
    "tilt": "tiltquad_drake.tilt.contract:VEHICLE",
    "illumination": "tiltquad_drake.illumination.contract:VEHICLE",
}


@dataclasses.dataclass
class Scenario:
    """A scenario file: ``name`` and exactly one vehicle section are required."""

    name: str = ""
    random_seed: int = 0
    simulation_duration: float = 25.0  # s
    # Integrator settings; None = the vehicle section's default_simulator().
    simulator: SimulatorSettings | None = None
    tilt: TiltScenario | None = None
    illumination: IlluminationScenario | None = None

    @property
    def kind(self) -> str:
        """The name of the vehicle section the scenario has ('tilt', 'illumination')."""
        (name,) = [v for v in VEHICLES if getattr(self, v) is not None]
        return name

    @property
    def section(self) -> Any:
        """The vehicle section (``self.tilt`` or ``self.illumination``)."""
        return getattr(self, self.kind)

    def validate(self) -> Self:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ConfigError("name: required, a non-empty string")
        if not isinstance(self.random_seed, int) or not 0 <= self.random_seed < 2**32:
            raise ConfigError(
                f"random_seed must be an integer in [0, 2**32), got {self.random_seed!r}"
            )
        require_positive("simulation_duration", self.simulation_duration)
        require_duration("simulation_duration", self.simulation_duration)
        present = [v for v in VEHICLES if getattr(self, v) is not None]
        if len(present) != 1:
            allowed = " or ".join(f"'{v}'" for v in VEHICLES)
            raise ConfigError(f"exactly one of {allowed} is required")
        return self


def vehicle(name: str) -> Vehicle:
    """The registered vehicle ``name``; a :class:`ConfigError` lists the known ones."""
    entry = VEHICLES.get(name)
    if entry is None:
        raise ConfigError(f"vehicle must be one of {list(VEHICLES)}, got {name!r}")
    module, attribute = entry.split(":")
    return getattr(importlib.import_module(module), attribute)


def vehicle_of(scenario: Scenario) -> Vehicle:
    """The vehicle a scenario flies."""
    return vehicle(scenario.kind)


def simulator_settings(scenario: Scenario) -> SimulatorSettings:
    """The scenario's integrator settings, or its vehicle's default."""
    return scenario.simulator or scenario.section.default_simulator()


def scenario_dir() -> Path:
    """The shipped scenario files: ``diagrams/`` of a source checkout, or the copy inside an
    installed wheel (``tiltquad_drake/diagrams``)."""
    package = Path(__file__).resolve().parent
    installed = package / "diagrams"
    return installed if installed.is_dir() else package.parent / "diagrams"


def scenario_path(name_or_path: str | os.PathLike[str]) -> Path:
    """A scenario file: a path as given if it exists, else the shipped file of that name
    (``tilt_nominal`` or ``tilt_nominal.yaml``)."""
    path = Path(name_or_path)
    if path.exists() or path.parent != Path("."):
        return path
    shipped = scenario_dir() / (path.name if path.suffix == ".yaml" else f"{path.name}.yaml")
    if shipped.is_file():
        return shipped
    names = sorted(p.stem for p in scenario_dir().glob("*.yaml") if not p.stem.startswith("camp"))
    raise ConfigError(
        f"scenario {str(name_or_path)!r} is neither a file nor a shipped scenario; shipped: {names}"
    )


def load_scenario(path: str | os.PathLike[str], *, kind: str | None = None) -> Scenario:
    """Load and validate a scenario file (a path, or a shipped scenario's name); raise
    :class:`ConfigError` naming the bad field, or when ``kind`` is given and the file is a
    scenario of another vehicle."""
    path = scenario_path(path)
    scenario = parse_scenario(read_text(path), source=str(path))
    try:  # the name becomes the default output folder out/<name>/
        require_plain_name("name", scenario.name)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    if kind is not None and scenario.kind != kind:
        raise ConfigError(f"{path}: not a {kind} scenario (needs a '{kind}:' section)")
    return scenario


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse scenario YAML text (see :func:`load_scenario`)."""
    raw, scenario = load_typed(Scenario, text, source, what="scenario", required=("name",))
    if scenario.simulator is not None:  # named fields over the vehicle's default
        default = scenario.section.default_simulator()
        named = {k: getattr(scenario.simulator, k) for k in raw["simulator"]}
        scenario.simulator = dataclasses.replace(default, **named)
    return scenario
