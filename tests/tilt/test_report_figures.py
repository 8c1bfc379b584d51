"""The report's figures on its own path with the obstacle rows on, and the rows' footprint.

Each shipped scenario is flown whole (25 s, rti, about 1 s each) with its obstacle rows, and
once more without them (flying through the walls, collisions recorded, not stopping). Where no
row binds the controller is the same function of the state, so the two runs may differ only by
what a row's push leaves behind; with the terminal weight P that decays with the closed loop's
~1 s time constant (docs/results.md#the-reports-scenarios).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from tiltquad_drake.tilt import metrics
from tiltquad_drake.tilt.run import simulate_tilt
from tiltquad_drake.vehicles import load_scenario

SCENARIOS = ("tilt_nominal", "tilt_wind", "tilt_noise")
SETTLE_S = 4.0  # four of the closed loop's ~1 s time constants after the last binding row


def _fly(name: str, rows: bool, terminal: str | None = None) -> dict[str, np.ndarray]:
    scenario = load_scenario(name)
    nmpc = scenario.tilt.nmpc
    nmpc.solver = "rti"
    if terminal is not None:
        nmpc.terminal_cost = terminal
    if not rows:
        nmpc.obstacles.enabled = False
        scenario.tilt.planner.fly_into_obstacles = True
        scenario.tilt.safety.stop_on_collision = False
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the path's clearance note
        return simulate_tilt(scenario)[1]


@pytest.fixture(scope="module")
def runs() -> dict[tuple[str, bool], dict[str, np.ndarray]]:
    return {(name, rows): _fly(name, rows) for name in SCENARIOS for rows in (True, False)}


def _at(log: dict[str, np.ndarray], values: np.ndarray, t: float) -> float:
    return float(values[np.searchsorted(log["time"], t - 1e-9)])


def test_the_reports_figures_hold_with_the_rows_on(runs):
    nominal, wind, noise = (runs[name, True] for name in SCENARIOS)
    for log in (nominal, wind, noise):
        assert log["safety"][:, 0].min() >= 0.02  # measured 2.9–3.0 cm
        assert not np.any(log["obstacle_stats"][log["time"] >= 1.0, 0] > 0)  # no slack
    # The report: ≈ 8 cm at 20 s nominal (measured 0.07 cm), a 10 cm constant-wind peak after
    # the first second (measured 4.40 cm, 1 s after the floor rows release) and ≈ 4 cm at the
    # end in Gaussian wind (measured 0.05 cm).
    assert _at(nominal, metrics.position_error(nominal), 20.0) <= 0.08
    assert metrics.position_error_max_away_from_rows(wind) <= 0.10
    assert metrics.position_error(noise)[-1] <= 0.04
    # What P buys, a few times the measured figures (without P: 6.3 cm, 11.4 cm, 3.7 cm).
    assert _at(nominal, metrics.position_error(nominal), 20.0) <= 0.003
    assert metrics.position_error_max_away_from_rows(wind) <= 0.06
    assert metrics.position_error(noise)[-1] <= 0.002
    # Under constant wind the commanded body force cancels it: −2.5 N on x and y at the end.
    force = wind["wrench_command"][wind["time"] >= 24.0, 0:2].mean(axis=0)
    np.testing.assert_allclose(force, [-2.5, -2.5], atol=0.02)  # measured −2.504


@pytest.mark.parametrize("name", SCENARIOS)
def test_where_no_row_binds_the_rows_leave_the_flight_unchanged(runs, name):
    with_rows, without = runs[name, True], runs[name, False]
    t = with_rows["time"]
    binding = with_rows["obstacle_stats"][:, 2] > 0.5
    first, last = t[binding].min(), t[binding].max()
    apart = np.linalg.norm(with_rows["state"][:, 0:3] - without["state"][:, 0:3], axis=1)
    # Before the first row binds (the floor, 2.7 s) the two runs are the same bits.
    assert np.all(apart[t < first - 0.25] == 0.0)
    # After a row releases the difference decays with the closed loop's time constant: 13.1 mm
    # 1 s after the sill (8.5 s), 1.7 mm after 3 s; at least 4 s after every binding row (the
    # floor's at 2.7–3.1 s, the sill's) and 0.25 s before: measured at most 0.61–0.62 mm.
    settled = metrics.away_from_rows(with_rows, after_s=SETTLE_S)
    assert (settled & (t > last)).sum() > 400  # 12.5–25 s
    assert settled[(t > 7.2) & (t < 7.8)].all()  # between the floor and the sill too
    assert apart[settled].max() <= 1e-3
    e_rows, e_free = metrics.position_error(with_rows), metrics.position_error(without)
    assert np.abs(e_rows - e_free)[settled].max() <= 1e-3


def test_without_the_terminal_weight_the_sill_is_felt_for_the_rest_of_the_flight():
    # The report's controller (no P) on the same pair of runs: 8–9 mm apart 11.5 s after the
    # sill (measured 8.5 mm in tracking error at 20 s): why the shipped scenarios use P.
    with_rows, without = _fly("tilt_wind", True, "none"), _fly("tilt_wind", False, "none")
    e_rows, e_free = metrics.position_error(with_rows), metrics.position_error(without)
    assert abs(_at(with_rows, e_rows, 20.0) - _at(without, e_free, 20.0)) > 5e-3
