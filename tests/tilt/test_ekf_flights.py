"""The EKF scenarios flown whole (25 s): the figures the README gives for them, and what the
filter must keep true on every sample of a flight (unit quaternion, positive variances,
bias-corrected rates). About 15 s of wall time in all."""

from pathlib import Path

import numpy as np
import pytest

from tiltquad_drake.tilt.run import run_tilt
from tiltquad_drake.vehicles import load_scenario

DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"
WIND_N = np.array([2.5, 2.5, 0.0])


def _fly(name, solver, tmp_path):
    scenario = load_scenario(DIAGRAMS / f"{name}.yaml")
    scenario.tilt.nmpc.solver = solver
    with pytest.warns(Warning):  # the report's path passes near the sill: the planner's note
        result = run_tilt(scenario, tmp_path / name, figures=False, replay=False)
    return result.log, result.metrics


def _flew_safely(metrics):
    assert metrics["completed"] and not metrics["collision"]
    assert metrics["min_clearance"] >= 0.02 and metrics["obstacle_slack_steps_after_1s"] == 0


def test_wind_ekf_flight_is_offset_free_on_a_consistent_filter(tmp_path):
    log, m = _fly("tilt_wind_ekf", "rti", tmp_path)
    _flew_safely(m)
    # Measured: final error 0.66 cm (the report's controller on true state, tilt_wind with
    # --terminal-cost none: 7.4 cm); estimation
    # RMS 0.49 mm and 0.56 mrad.
    assert m["position_error_final"] <= 0.01
    rms = m["estimation_error_rms"]
    assert rms["position"] <= 5e-3 and rms["attitude"] <= 5e-3
    estimate = log["estimated_state"]
    # The quaternion stays unit (measured 1.1e-16) and every variance positive (min 2.3e-9).
    assert np.abs(np.linalg.norm(estimate[:, 6:10], axis=1) - 1.0).max() < 1e-12
    assert log["covariance_diagonal"].min() > 0.0
    # The NMPC's rates are the bias-corrected gyro: the raw gyro's mean error is its bias
    # (measured up to 1.45 mrad/s on y), the estimate's 0.04 mrad/s on that axis.
    true_rate = log["state"][:, 10:13]
    raw_bias = np.abs((log["imu"][:, 0:3] - true_rate).mean(axis=0))
    corrected = np.abs((estimate[:, 10:13] - true_rate).mean(axis=0))
    axis = int(np.argmax(raw_bias))
    assert raw_bias[axis] > 5e-4 and corrected[axis] < 0.3 * raw_bias[axis]
    # d̂ against the force the model lacks (wind + ground and ceiling effects), after 3 s,
    # leaving out 50 ms after each step of that force above 0.1 N (measured ≤ 0.038 N), and
    # against the wind where the aerodynamic effects are below 0.05 N (measured ≤ 0.034 N).
    t, d_hat, d_true = log["time"], log["estimated_force"], log["true_force"]
    steps = t[1:][np.abs(np.diff(d_true, axis=0)).max(axis=1) > 0.1]
    settled = (t > 3.0) & ~np.any((t[:, None] >= steps) & (t[:, None] < steps + 0.05), axis=1)
    assert np.abs(d_hat - d_true)[settled].max() < 0.1
    calm = settled & (np.abs(d_true - WIND_N).max(axis=1) < 0.05)
    assert calm.sum() > 500 and np.abs(d_hat - WIND_N)[calm].max() < 0.05


def test_dropout_flight_bound_grows_over_the_gap_and_holds_the_error(tmp_path):
    log, m = _fly("tilt_ekf_dropout", "rti", tmp_path)
    _flew_safely(m)
    t = log["time"]
    sigma3 = 3.0 * np.sqrt(log["covariance_diagonal"][:, 0:3])
    error = np.abs(log["estimation_error"][:, 0:3])
    gap = (t > 8.0 + 1e-9) & (t < 8.51 + 1e-9)  # no fix stamped in [8.0, 8.5)
    # Measured: 3σ 0.91 → 3.1 mm at every sample, the error at most 2.3 mm inside it.
    assert np.all(np.diff(sigma3[gap], axis=0) > 0.0)
    assert np.all(error[gap] <= sigma3[gap]) and error[gap].max() < 0.05
    assert m["fixes_lost"] > 20  # the gap's 50 and the 1 % lost at random elsewhere


def test_ekf_flight_with_snopt(tmp_path):
    _, m = _fly("tilt_ekf", "snopt", tmp_path)
    _flew_safely(m)
    # Measured: 1.47 cm at 20 s (1.46 with rti), 0.49 mm and 0.55 mrad estimation RMS.
    assert m["position_error_at_20s"] < 0.03
    rms = m["estimation_error_rms"]
    assert rms["position"] <= 5e-3 and rms["attitude"] <= 5e-3
