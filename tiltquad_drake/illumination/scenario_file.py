"""Read an illumination scenario file: ``name``, ``random_seed``, ``simulation_duration`` and the
``illumination:`` mapping (an :class:`IlluminationScenario`, fields override the defaults).

The project-wide ``Scenario`` (``tiltquad_drake/scenario.py``) will carry the same mapping as
``illumination: Optional[IlluminationScenario]``; this reader serves the illumination tools and
tests until then and needs nothing from it.
"""

from __future__ import annotations

import dataclasses
import pathlib

import yaml
from pydrake.common.yaml import yaml_load_typed

from tiltquad_drake.errors import ConfigError
from tiltquad_drake.illumination.config import IlluminationScenario
from tiltquad_drake.validation import require_positive


@dataclasses.dataclass
class IlluminationRunSpec:
    """A scenario file's contents: the run's name, seed, duration (s) and configuration."""

    name: str
    seed: int
    duration_s: float
    config: IlluminationScenario


def load_illumination_file(path: str | pathlib.Path) -> IlluminationRunSpec:
    """Load and validate ``path``; every problem is a :class:`ConfigError` naming file and field."""
    path = pathlib.Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError(f"{path}: cannot read scenario: {err}") from err
    if not isinstance(raw, dict) or "illumination" not in raw:
        raise ConfigError(f"{path}: expected a mapping with an 'illumination:' key")
    unknown = set(raw) - {"name", "random_seed", "simulation_duration", "illumination"}
    if unknown:
        raise ConfigError(f"{path}: unknown top-level keys {sorted(unknown)}")
    try:
        config = yaml_load_typed(
            schema=IlluminationScenario, filename=str(path), child_name="illumination"
        )
        config.validate()
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from err
    except RuntimeError as err:  # yaml_load_typed: unknown field or wrong type
        raise ConfigError(f"{path}: illumination: {err}") from err
    seed = raw.get("random_seed", 0)
    if not isinstance(seed, int):
        raise ConfigError(f"{path}: random_seed must be an integer, got {seed!r}")
    duration = raw.get("simulation_duration", 15.0)
    try:
        duration = require_positive("simulation_duration", float(duration))
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{path}: {err}") from err
    return IlluminationRunSpec(str(raw.get("name", path.stem)), seed, duration, config)
