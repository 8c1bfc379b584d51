"""Scenario loading: defaults, overrides, and errors that name the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.vehicles import load_scenario, parse_scenario

DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"

MINIMAL = "name: t\ntilt: {}\n"


def test_minimal_file_gets_reference_defaults():
    s = parse_scenario(MINIMAL)
    assert s.kind == "tilt" and s.simulation_duration == 25.0
    assert s.tilt.vehicle.mass_kg == 1.32
    assert s.tilt.vehicle.drag_coefficient == pytest.approx(2.1792e-7)
    assert s.tilt.nmpc.horizon == 5 and s.tilt.nmpc.solver == "snopt"


def test_override_keeps_sibling_defaults():
    s = parse_scenario("name: t\ntilt:\n  vehicle: {mass_kg: 2.0}\n  nmpc: {solver: rti}\n")
    assert s.tilt.vehicle.mass_kg == 2.0
    assert s.tilt.vehicle.arm_length_m == 0.45
    assert s.tilt.nmpc.solver == "rti" and s.tilt.nmpc.horizon == 5


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("tilt: {}\n", "missing required field 'name'"),
        ("name: t\n", "exactly one of 'illumination' or 'tilt'"),
        ("name: t\ntilt: {vehicle: {masss: 1}}\n", r"unknown key 'tilt.vehicle.masss'"),
        ("name: t\nbogus: 1\ntilt: {}\n", "unknown key 'bogus'"),
        ("name: t\ntilt: {vehicle: {mass_kg: heavy}}\n", "'tilt.vehicle.mass_kg' must be of type"),
        ("name: t\ntilt: {vehicle: {mass_kg: -1.0}}\n", r"tilt\.vehicle\.mass_kg must be > 0"),
        ("name: t\ntilt: {vehicle: {mass_kg: .nan}}\n", r"tilt\.vehicle\.mass_kg must be finite"),
        ("name: t\ntilt: {nmpc: {horizon: 0}}\n", r"tilt\.nmpc\.horizon must be an integer"),
        ("name: t\ntilt: {nmpc: {horizon: 2.5}}\n", "'tilt.nmpc.horizon' must be of type int"),
        ("name: t\ntilt: {nmpc: {solver: cplex}}\n", r"tilt\.nmpc\.solver must be one of"),
        ("name: t\ntilt: {nmpc: {state_weights: [1, 2]}}\n", "state_weights must have 13"),
        ("name: t\ntilt: {nmpc: {sample_period_s: 0}}\n", "sample_period_s must be > 0"),
        ("name: t\ntilt: {vehicle: {inertia_products_kg_m2: [0.1, 0, 0]}}\n", "positive-definite"),
        ("name: t\ntilt: {vehicle: 3}\n", "'tilt.vehicle' must be a mapping"),
        ("name: t\nsimulation_duration: 0\ntilt: {}\n", "simulation_duration must be > 0"),
        ("- a\n- b\n", "top level must be a mapping"),
        ("name: [unclosed\n", "not valid YAML"),
    ],
)
def test_bad_scenarios_name_the_field(text, message):
    with pytest.raises(ConfigError, match=message):
        parse_scenario(text)


def test_missing_file():
    with pytest.raises(ConfigError, match="does not exist"):
        load_scenario("/nonexistent/scenario.yaml")


SCENARIO_FILES = sorted(p for p in DIAGRAMS.glob("*.yaml") if not p.name.startswith("campaign_"))


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.name)
def test_every_shipped_scenario_loads(path):  # campaign_*.yaml have their own schema
    scenario = load_scenario(path)
    assert scenario.name == path.stem
