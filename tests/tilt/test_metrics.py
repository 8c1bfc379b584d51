"""Metrics of a tilt log that the README's figures use: the samples away from the obstacle rows."""

from __future__ import annotations

import numpy as np

from tiltquad_drake.tilt import metrics


def _log(binding_at_s: list[float], errors: np.ndarray | None = None) -> dict[str, np.ndarray]:
    t = np.round(np.arange(0, 401) * 0.025, 6)  # 10 s at the control period
    state, reference = np.zeros((t.size, 13)), np.zeros((t.size, 13))
    state[:, 6] = reference[:, 6] = 1.0
    if errors is not None:
        state[:, 0] = errors
    stats = np.zeros((t.size, 3))
    for tb in binding_at_s:
        stats[np.isclose(t, tb), 2] = 1.0
    return {"time": t, "state": state, "reference": reference, "obstacle_stats": stats}


def test_away_leaves_out_the_window_round_each_binding_sample():
    log = _log([3.0, 3.025, 7.0])
    away = metrics.away_from_rows(log, before_s=0.25, after_s=1.0)
    t = log["time"]
    kept_out = (t >= 2.75 - 1e-9) & (t <= 4.025 + 1e-9) | (t >= 6.75 - 1e-9) & (t <= 8.0 + 1e-9)
    np.testing.assert_array_equal(away, ~kept_out)
    assert away[np.isclose(t, 2.725)] and not away[np.isclose(t, 2.75)]
    assert not away[np.isclose(t, 8.0)] and away[np.isclose(t, 8.025)]


def test_without_rows_every_sample_is_away_and_the_peak_skips_the_first_second():
    errors = np.zeros(401)
    errors[10] = 0.5  # at 0.25 s: before the first second
    errors[200] = 0.02  # at 5 s
    errors[120] = 0.3  # at 3 s, where a row binds
    log = _log([3.0], errors)
    assert metrics.position_error_max_away_from_rows(log) == 0.02
    del log["obstacle_stats"]
    assert metrics.away_from_rows(log).all()
    assert metrics.position_error_max_away_from_rows(log) == 0.3
