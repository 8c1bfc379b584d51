"""Scenario files: the schema (dataclasses) and a loader whose errors name the field.

A scenario file is YAML with a name, a seed, a duration and exactly one of ``tilt`` or
``illumination``. Everything else has defaults (REFERENCE.md); a file only overrides what it
names (``yaml_load_typed(..., retain_map_defaults=True)``).

Before ``yaml_load_typed`` runs, the raw YAML is checked against the schema so that an unknown
key, a wrong type or a missing required field gives one :class:`ConfigError` naming the full
path (``tilt.vehicle.mass_kg``) and what is allowed, instead of Drake's context-free message.
After loading, every dataclass's ``validate()`` runs, again with the path in the message.
"""

import dataclasses
import math
import os
import re
import types
import typing
from pathlib import Path
from typing import Any, Self

import yaml
from pydrake.common.yaml import yaml_load_typed

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.validation import require_in_range, require_length, require_positive
from tiltquad_drake.illumination.scenario import IlluminationScenario
from tiltquad_drake.tilt.control.config import NmpcConfig
from tiltquad_drake.tilt.params import TiltQuadParams
from tiltquad_drake.tilt.safety_config import SafetyConfig
from tiltquad_drake.tilt.systems.disturbance_observer import ObserverConfig
from tiltquad_drake.tilt.systems.planner import PlannerParams
from tiltquad_drake.tilt.systems.sensor_noise import SensorNoiseConfig
from tiltquad_drake.tilt.systems.wind import WindParams


@dataclasses.dataclass
class AllocatorConfig:
    """Optional actuator limits of the Voliro allocator (None = unlimited)."""

    max_rotor_speed_squared: float | None = None
    # Largest tilt away from the thrust-up (hover) orientation α = π (rad), in [0, π].
    max_tilt_rad: float | None = None

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> Self:
        if self.max_rotor_speed_squared is not None:
            require_positive("max_rotor_speed_squared", self.max_rotor_speed_squared)
        if self.max_tilt_rad is not None:
            require_in_range("max_tilt_rad", self.max_tilt_rad, 0.0, math.pi)
        return self


@dataclasses.dataclass
class AeroConfig:
    """Ground- and ceiling-effect switches of the simulated plant (never in the NMPC model)."""

    ground_effect: bool = True
    ceiling_effect: bool = True
    # Cap on the thrust amplification factor; both formulas are singular at the surface.
    max_factor: float = 2.0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> Self:
        if not self.max_factor >= 1.0:
            raise ConfigError(f"max_factor must be >= 1, got {self.max_factor!r}")
        return self


@dataclasses.dataclass
class MismatchConfig:
    """Model mismatch: the simulated plant's parameters scaled, the controller's left nominal.

    ``mass_scale`` and ``inertia_scale`` scale the rigid body, ``thrust_coefficient_scale``
    the rotors' c_f (and so the real thrust for a commanded rotor speed); the NMPC and the
    allocator keep the nominal vehicle, as a real controller would.
    """

    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    thrust_coefficient_scale: float = 1.0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> Self:
        for field in dataclasses.fields(self):
            require_positive(field.name, getattr(self, field.name))
        return self

    def apply(self, vehicle: TiltQuadParams) -> TiltQuadParams:
        """The plant's parameters: ``vehicle`` with the scales applied."""
        return dataclasses.replace(
            vehicle,
            mass_kg=vehicle.mass_kg * self.mass_scale,
            inertia_diagonal_kg_m2=[v * self.inertia_scale for v in vehicle.inertia_diagonal_kg_m2],
            inertia_products_kg_m2=[v * self.inertia_scale for v in vehicle.inertia_products_kg_m2],
            thrust_coefficient=vehicle.thrust_coefficient * self.thrust_coefficient_scale,
        )


@dataclasses.dataclass
class TiltScenario:
    """Everything a tilting-quadrotor run needs besides name, seed and duration.

    The scenario's ``random_seed`` seeds the wind (it replaces ``wind.seed``) and the NMPC's
    ``horizon`` sets the planner's reference horizon, so each has one source of truth.
    """

    vehicle: TiltQuadParams = dataclasses.field(default_factory=TiltQuadParams)
    planner: PlannerParams = dataclasses.field(default_factory=PlannerParams)
    wind: WindParams = dataclasses.field(default_factory=WindParams)
    nmpc: NmpcConfig = dataclasses.field(default_factory=NmpcConfig)
    allocator: AllocatorConfig = dataclasses.field(default_factory=AllocatorConfig)
    aero: AeroConfig = dataclasses.field(default_factory=AeroConfig)
    safety: SafetyConfig = dataclasses.field(default_factory=SafetyConfig)
    mismatch: MismatchConfig = dataclasses.field(default_factory=MismatchConfig)
    sensor_noise: SensorNoiseConfig = dataclasses.field(default_factory=SensorNoiseConfig)
    disturbance_observer: ObserverConfig = dataclasses.field(default_factory=ObserverConfig)
    # Initial position (m); None = the first waypoint. Initial attitude is identity, rest zero.
    initial_position_m: list[float] | None = None
    # True: a constant hover wrench instead of the NMPC (the open-loop demo).
    open_loop: bool = False
    # Error-controlled integrator accuracy of the plant simulation.
    integrator_accuracy: float = 1e-6

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> Self:
        if self.initial_position_m is not None:
            require_length("initial_position_m", self.initial_position_m, 3)
        require_positive("integrator_accuracy", self.integrator_accuracy)
        if abs(self.planner.sample_period_s - self.nmpc.sample_period_s) > 1e-12:
            raise ConfigError(
                "planner.sample_period_s must equal nmpc.sample_period_s (the reference horizon "
                f"is sampled at the controller period), got {self.planner.sample_period_s} and "
                f"{self.nmpc.sample_period_s}"
            )
        return self


@dataclasses.dataclass
class Scenario:
    """A scenario file: ``name`` and exactly one of ``tilt`` / ``illumination`` are required."""

    name: str = ""
    random_seed: int = 0
    simulation_duration: float = 25.0
    tilt: TiltScenario | None = None
    illumination: IlluminationScenario | None = None

    @property
    def kind(self) -> str:
        """'tilt' or 'illumination'."""
        return "tilt" if self.tilt is not None else "illumination"

    def validate(self) -> Self:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ConfigError("name: required, a non-empty string")
        if not isinstance(self.random_seed, int) or not 0 <= self.random_seed < 2**32:
            raise ConfigError(
                f"random_seed must be an integer in [0, 2**32), got {self.random_seed!r}"
            )
        require_positive("simulation_duration", self.simulation_duration)
        if (self.tilt is None) == (self.illumination is None):
            raise ConfigError("exactly one of 'tilt' or 'illumination' is required")
        return self


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Load and validate a scenario file; raise :class:`ConfigError` naming the bad field."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"scenario file {str(path)!r} does not exist")
    return parse_scenario(path.read_text(), source=str(path))


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse scenario YAML text (see :func:`load_scenario`)."""
    try:
        raw = yaml_safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML ({' '.join(str(exc).split())})") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{source}: the top level must be a mapping of scenario fields")
    for key in ("name",):
        if key not in raw:
            raise ConfigError(f"{source}: missing required field '{key}'")
    _check_against_schema(raw, Scenario, prefix="", source=source)
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text, retain_map_defaults=True)
    except (RuntimeError, ValueError, TypeError) as exc:  # the pre-check should catch these
        raise ConfigError(f"{source}: {exc}") from None
    _validate_tree(scenario, prefix="", source=source)
    return scenario


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1e-6`` as a float, as YAML 1.2 and ``yaml_load_typed`` do
    (PyYAML's YAML 1.1 rules need a dot and a signed exponent, and give the string '1e-6')."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def yaml_safe_load(text: str) -> Any:
    """``yaml.safe_load`` with the float rule of :class:`_Loader` (for scenario-like files)."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass


def _check_against_schema(raw: Any, schema: type, prefix: str, source: str) -> None:
    """Recursively check a raw YAML mapping against a dataclass schema."""
    hints = typing.get_type_hints(schema)
    names = [f.name for f in dataclasses.fields(schema)]
    for key, value in raw.items():
        where = f"{prefix}{key}"
        if key not in hints:
            raise ConfigError(f"{source}: unknown key '{where}'; allowed here: {names}")
        _check_value(value, hints[key], where, source)


def _check_value(value: Any, hint: Any, where: str, source: str) -> None:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return
        (inner,) = [a for a in args if a is not type(None)]
        _check_value(value, inner, where, source)
        return
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ConfigError(f"{source}: '{where}' must be a mapping of {hint.__name__} fields")
        _check_against_schema(value, hint, prefix=f"{where}.", source=source)
        return
    if origin is list:
        if not isinstance(value, list):
            raise ConfigError(f"{source}: '{where}' must be a list, got {value!r}")
        for i, item in enumerate(value):
            _check_value(item, args[0], f"{where}[{i}]", source)
        return
    expected = {float: (int, float), int: (int,), bool: (bool,), str: (str,)}.get(hint)
    if expected is None:
        return
    bad_bool = isinstance(value, bool) and hint is not bool
    if bad_bool or not isinstance(value, expected):
        raise ConfigError(
            f"{source}: '{where}' must be of type {hint.__name__}, got {type(value).__name__} "
            f"{value!r}"
        )


def _validate_tree(obj: Any, prefix: str, source: str) -> None:
    """Run ``validate()`` bottom-up on every dataclass, prefixing errors with the field path."""
    for field in dataclasses.fields(obj):
        child = getattr(obj, field.name)
        if dataclasses.is_dataclass(child):
            _validate_tree(child, f"{prefix}{field.name}.", source)
    if hasattr(obj, "validate"):
        try:
            obj.validate()
        except ConfigError as exc:
            message = str(exc)
            leaf = prefix.rstrip(".").rpartition(".")[2]
            if leaf and message.startswith((f"{leaf}.", f"{leaf}[")):  # already names its part
                prefix = prefix[: -len(leaf) - 1]
            raise ConfigError(f"{source}: {prefix}{message}") from None
