"""The rotor discs at their logged tilt: analytic placements, and the report's path at full size."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from tiltquad_drake.tilt.dynamics import hover_state
from tiltquad_drake.tilt.room import DEFAULT_ROOM
from tiltquad_drake.tilt.rotor_clearance import rotor_disc_clearance
from tiltquad_drake.tilt.run import simulate_tilt
from tiltquad_drake.vehicles import load_scenario

L, RHO = 0.45, 0.14
FLOOR = DEFAULT_ROOM.obstacle_names.index("floor")


def _clearance(position, tilts):
    x = hover_state(np.asarray(position, float))
    return rotor_disc_clearance(x[None], np.asarray(tilts, float)[None], arm_length_m=L,
                                rotor_radius_m=RHO)  # fmt: skip


def test_level_discs_at_hover_tilt_are_as_high_as_the_hubs():
    # 0.3 m over the floor, far from every wall: at α = π every disc is horizontal, in the
    # plane of the hubs, so its clearance is the height itself.
    d, which = _clearance([8.0, 8.0, 0.3], [np.pi] * 4)
    assert d[0] == pytest.approx(0.3, abs=1e-12) and which[0] == FLOOR


@pytest.mark.parametrize("tilted", range(4))
def test_a_disc_tilted_a_quarter_turn_reaches_one_radius_lower(tilted):
    # One rotor at α = π/2 stands its disc on edge: its lowest point is ρ below the hub (the
    # samples on the rim include it: 72 points, one at each multiple of 5°).
    tilts = [np.pi] * 4
    tilts[tilted] = np.pi / 2
    d, which = _clearance([8.0, 8.0, 0.3], tilts)
    assert d[0] == pytest.approx(0.3 - RHO, abs=1e-9) and which[0] == FLOOR


def test_shapes_must_match():
    with pytest.raises(ValueError, match="must match"):
        rotor_disc_clearance(np.zeros((3, 13)), np.zeros((2, 4)), arm_length_m=L,
                             rotor_radius_m=RHO)  # fmt: skip


@pytest.mark.parametrize("name", ["tilt_physical", "tilt_physical_wind"])
def test_on_the_reports_path_no_rotor_disc_comes_near_an_obstacle(name):
    # The fixed physical shape covers tilts up to 25°; in the force bursts (26 and 101 samples)
    # the rotors tilt further. The discs themselves, at the logged tilts: measured at least
    # 3.05 cm from every obstacle in both runs (at wall 2's end, 1.5 s).
    scenario = load_scenario(name)
    scenario.tilt.nmpc.solver = "rti"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, log, facts = simulate_tilt(scenario)
    assert facts["collision"] is None
    vehicle = scenario.tilt.vehicle
    d, _ = rotor_disc_clearance(log["state"], log["tilt_angles"],
                                arm_length_m=vehicle.arm_length_m,
                                rotor_radius_m=vehicle.rotor_radius_m)  # fmt: skip
    assert d.min() >= 0.02
