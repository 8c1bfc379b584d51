"""The tilting-quadrotor closed loop: planner → NMPC → allocation → rotors → aero → plant.

Shortened runs for every back end, and full 25 s runs with the fast ``rti`` back end
(about 3 s each) that check the report's figures and the physics of the aero effects. The
figures of the controller without obstacle rows are checked on the edited, clearance-aware
path (``tilt_clearance_path``, the former nominal scenario); the obstacle-aware runs on the
report's own path are in ``test_obstacle_avoidance.py``.
"""

import warnings
from pathlib import Path

import numpy as np
import pytest

from tiltquad_drake.core.log_format import load_log
from tiltquad_drake.tilt import metrics
from tiltquad_drake.tilt.run import run_tilt, simulate_tilt
from tiltquad_drake.vehicles import Scenario, load_scenario

DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"


def _scenario(name: str, **nmpc: object) -> Scenario:
    scenario = load_scenario(DIAGRAMS / f"{name}.yaml")
    for key, value in nmpc.items():
        setattr(scenario.tilt.nmpc, key, value)
    return scenario


def _simulate(scenario: Scenario, duration_s: float | None = None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the path's documented clearance warning
        return simulate_tilt(scenario, duration_s=duration_s)


@pytest.fixture(scope="module")
def short_runs():
    """The first 4 s of the nominal scenario with SNOPT and RTI, the first 1 s with IPOPT."""
    runs = {}
    for solver, duration in (("snopt", 4.0), ("rti", 4.0), ("ipopt", 1.0)):
        _, log, facts = _simulate(_scenario("tilt_clearance_path", solver=solver), duration)
        runs[solver] = (log, facts)
    return runs


@pytest.mark.parametrize("solver", ["snopt", "rti", "ipopt"])
def test_shortened_nominal_tracks_the_path(short_runs, solver):
    log, facts = short_runs[solver]
    e = metrics.position_error(log)
    assert facts["collision"] is None and facts["solver_failures"] == 0
    # Measured 3.9 cm (max) / 2.6 cm (RMS) over 4 s; the report tolerates 8 cm.
    assert e.max() < 0.05
    assert np.sqrt(np.mean(e**2)) < 0.035
    assert np.max(metrics.orientation_error(log)) < 0.01


def test_back_ends_solve_the_same_problem(short_runs):
    snopt, rti, ipopt = (short_runs[s][0] for s in ("snopt", "rti", "ipopt"))
    # One converged NLP, one real-time iteration: the same closed loop. Measured over these
    # runs: RTI within 10.6 µm of SNOPT (4 s), IPOPT within 8.5 µm (1 s).
    np.testing.assert_allclose(rti["state"][:, 0:3], snopt["state"][:, 0:3], atol=4e-5)
    n = ipopt["time"].size
    np.testing.assert_allclose(ipopt["state"][:, 0:3], snopt["state"][:n, 0:3], atol=4e-5)


@pytest.fixture(scope="module")
def full_nominal():
    with_aero = _simulate(_scenario("tilt_clearance_path", solver="rti"))
    scenario = _scenario("tilt_clearance_path", solver="rti")
    scenario.tilt.aero.ground_effect = False
    scenario.tilt.aero.ceiling_effect = False
    without_aero = _simulate(scenario)
    return with_aero, without_aero


def test_full_nominal_meets_the_report(full_nominal):
    (_, log, facts), _ = full_nominal
    m = metrics.tilt_metrics(
        log,
        duration_s=25.0,
        collision=facts["collision"],
        solver_failures=facts["solver_failures"],
        controller_step_s=facts["controller_step_s"],
        wall_time_s=facts["wall_time_s"],
    )
    assert m["completed"] and not m["collision"] and m["min_clearance"] > 0
    # Measured 4.80 cm (the report: ≈ 8 cm at the start of the hold) and 8.5e-5 rad (the
    # report: ≈ 0.004 rad); both deterministic, so the bands are a few times what can move them
    # (solver tolerances), not the report's looser figures.
    assert m["position_error_at_20s"] == pytest.approx(0.048, abs=0.002)
    assert m["orientation_error_final"] <= 3e-4
    assert m["position_error_final"] < m["position_error_at_20s"]  # decreasing in the hold


def test_ground_and_ceiling_effect_lift_the_vehicle(full_nominal):
    (_, log, _), (_, log_free, _) = full_nominal
    t = log["time"]

    def lift(lg, lo, hi):  # largest height above the reference in a window (m)
        m = (t >= lo) & (t <= hi)
        return np.max(lg["state"][m, 2] - lg["reference"][m, 2])

    # Both effects raise thrust near the surface (eqs. 5, 6): the unmodelled extra thrust
    # lifts the vehicle above the reference around 3 s (floor) and 15 s (ceiling), as in the
    # report's Fig. 6b. Measured: 4.0 vs 2.0 cm near the floor, 8.7 vs 1.2 cm near the ceiling.
    assert lift(log, 2.5, 4.5) > 1.5 * lift(log_free, 2.5, 4.5)
    assert lift(log, 13.0, 16.0) > 4.0 * lift(log_free, 13.0, 16.0)
    # Without them the loop tracks the path closely: RMS 1.37 cm measured here.
    e_free = metrics.position_error(log_free)
    assert np.sqrt(np.mean(e_free**2)) == pytest.approx(0.014, abs=0.004)


def test_report_path_collides_with_the_window_sill_and_stops_cleanly(tmp_path):
    result = run_tilt(
        _scenario("tilt_seed_path", solver="rti"), tmp_path, figures=False, replay=False
    )
    m = result.metrics
    assert m["collision"] and not m["completed"]
    assert m["collision_obstacle"] == "window_sill" and 8.0 < m["collision_time"] < 8.6
    log, meta = load_log(tmp_path / "log.npz")  # complete and valid up to the stop
    assert log["time"][-1] == pytest.approx(m["collision_time"], abs=0.03)
    assert meta["collision"]["obstacle"] == "window_sill"


def test_same_scenario_and_seed_give_the_same_log_bytes(tmp_path):
    scenario = _scenario("tilt_noise", solver="rti")
    for out in ("a", "b"):
        run_tilt(scenario, tmp_path / out, duration_s=1.0, figures=False, replay=False)
    a = (tmp_path / "a" / "log.npz").read_bytes()
    assert a == (tmp_path / "b" / "log.npz").read_bytes()
    scenario.random_seed += 1
    run_tilt(scenario, tmp_path / "c", duration_s=1.0, figures=False, replay=False)
    assert a != (tmp_path / "c" / "log.npz").read_bytes()  # the seed reaches the wind


def test_collision_is_recorded_when_the_run_flies_on(tmp_path):
    scenario = _scenario("tilt_seed_path", solver="rti")
    scenario.tilt.safety.stop_on_collision = False
    result = run_tilt(scenario, tmp_path, duration_s=9.0, figures=False, replay=False)
    m = result.metrics
    assert m["collision"] and m["collision_obstacle"] == "window_sill"
    assert not m["completed"] and m["simulated_time_s"] == pytest.approx(9.0)
    assert m["min_clearance"] < 0
