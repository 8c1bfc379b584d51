"""An illumination scenario file as the illumination tools want it: name, seed, duration and
the :class:`IlluminationScenario`, read by the project's one loader
(:func:`tiltquad_drake.core.scenario.load_scenario`), so a file means the same to every tool."""

from __future__ import annotations

import dataclasses
import pathlib

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.illumination.scenario import IlluminationScenario


@dataclasses.dataclass
class IlluminationRunSpec:
    """A scenario file's contents: the run's name, seed, duration (s) and configuration."""

    name: str
    seed: int
    duration_s: float
    config: IlluminationScenario


def load_illumination_file(path: str | pathlib.Path) -> IlluminationRunSpec:
    """Load ``path`` with the project's one scenario loader and return its illumination part.

    Every problem is a :class:`ConfigError` naming the file and the field.
    """
    from tiltquad_drake.core.scenario import load_scenario

    scenario = load_scenario(path)
    if scenario.illumination is None:
        raise ConfigError(f"{path}: not an illumination scenario (needs an 'illumination:' key)")
    return IlluminationRunSpec(
        scenario.name, scenario.random_seed, scenario.simulation_duration, scenario.illumination
    )
