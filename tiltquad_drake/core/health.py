"""Whether a run's controller worked (``controller_healthy``, both vehicles' metrics) and
whether its state estimator did (``estimator_healthy``, runs with an estimator).

A controller that fails on a step falls back (the next input of its last plan, then hover or a
held input) and the run goes on, so a run can reach its end with a controller that never
worked. The rule, for the log's control steps (one sample per controller period):

    controller_healthy = fallback fraction < MAX_FALLBACK_FRACTION (5 %)
                         and longest run of consecutive fallback steps <= MAX_CONSECUTIVE_FALLBACKS

A *fallback step* is a step whose solve did not give the applied input: any status other than
success (tilt: ``solver_stats`` status ≠ 0; illumination: the ``fallback`` flag). Both bounds are
judgements: 5 % is far above what a working controller shows (0 in every shipped scenario), and
10 steps (0.25 s of the tilt's 25 ms period, 0.5 s of the illumination's 50 ms) is about the
time the last plan's inputs stay useful. An open-loop run has no controller and is healthy.

An estimator (the tilt EKF) can fail while the controller does not: the NMPC solves every step
on an estimate that has left the truth, and nothing falls back. The rule, over the run:

    estimator_healthy = rejected fixes / received fixes < MAX_REJECTED_FRACTION (5 %)
                        and mean NEES / its dimension < MAX_NEES_RATIO (3)
                        and longest time without a fused fix <= MAX_FIX_AGE_S (1 s)

Measured on the shipped EKF scenarios (seed 0, 25 s): ``tilt_ekf`` and ``tilt_wind_ekf`` reject
4 of 2499 fixes (0.16 %; the 99.9 % gate rejects 0.1 % of good fixes by chance), mean NEES
8.9 of dimension 9 (ratio 0.99), longest gap 0.02 s; ``tilt_ekf_dropout`` 4 of 2426 (0.16 %),
NEES 9.2 (1.02), 0.51 s (its scheduled 0.5 s outage); 20 seeds of ``tilt_ekf``: NEES 8.0–11.0.
Failing runs are far off: an IMU slower than the controller rejects 52 of 59 fixes at NEES
4927; fusing 10 ms-late fixes as current (``latency_compensation: none``) gives NEES 1874; a
latency longer than the run, or every fix lost, leaves the filter without any fix. The bounds
are judgements with room on both sides: 5 % is 30 times the shipped rate; 3 times the dimension
is above the 99.9 % chi-square quantile of a single sample (27.9 for 9); 1 s of IMU dead
reckoning drifts 0.5 b t² = 2.5 cm at the assumed 0.05 m/s² accelerometer bias residual, about
the NMPC's tracking error.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Largest fraction of fallback steps of a healthy controller (exclusive).
MAX_FALLBACK_FRACTION = 0.05
#: Longest run of consecutive fallback steps of a healthy controller (inclusive).
MAX_CONSECUTIVE_FALLBACKS = 10
#: Largest fraction of received fixes a healthy estimator rejects (exclusive).
MAX_REJECTED_FRACTION = 0.05
#: Largest mean NEES of a healthy estimator, in units of its dimension (exclusive).
MAX_NEES_RATIO = 3.0
#: Longest time without a fused fix of a healthy estimator (s, inclusive).
MAX_FIX_AGE_S = 1.0


def longest_run(flags: np.ndarray) -> int:
    """The longest run of consecutive True entries of ``flags``."""
    x = np.concatenate([[0], np.asarray(flags, bool).astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(x))
    return int(np.max(edges[1::2] - edges[::2])) if edges.size else 0


def controller_health(fallback: np.ndarray) -> dict[str, Any]:
    """The metrics of the rule above from one flag per control step (True = fell back)."""
    flags = np.asarray(fallback, bool)
    fraction = float(np.mean(flags)) if flags.size else 0.0
    longest = longest_run(flags)
    return {
        "controller_healthy": bool(
            fraction < MAX_FALLBACK_FRACTION and longest <= MAX_CONSECUTIVE_FALLBACKS
        ),
        "controller_fallback_fraction": fraction,
        "controller_fallback_max_consecutive": longest,
    }


def describe(metrics: dict[str, Any]) -> str:
    """One phrase saying why a run's controller is unhealthy (for the warning line)."""
    fraction = metrics.get("controller_fallback_fraction") or 0.0
    longest = metrics.get("controller_fallback_max_consecutive") or 0
    return (
        f"{100 * fraction:.1f} % of the control steps fell back, up to {longest} in a row "
        f"(healthy: < {100 * MAX_FALLBACK_FRACTION:g} % and <= {MAX_CONSECUTIVE_FALLBACKS} in "
        "a row)"
    )


def estimator_health(
    fixes_received: int, fixes_rejected: int, nees_mean: float, nees_dimension: int,
    fix_age_max_s: float,
) -> dict[str, Any]:  # fmt: skip
    """The metrics of the estimator rule above from a run's fix counts, mean NEES and longest
    time without a fused fix (a NaN NEES is unhealthy)."""
    rejected = fixes_rejected / fixes_received if fixes_received else 0.0
    healthy = (
        rejected < MAX_REJECTED_FRACTION
        and nees_mean / nees_dimension < MAX_NEES_RATIO
        and fix_age_max_s <= MAX_FIX_AGE_S
    )
    return {"estimator_healthy": bool(healthy), "fixes_rejected_fraction": float(rejected)}


def describe_estimator(metrics: dict[str, Any]) -> str:
    """One phrase saying why a run's estimator is unhealthy (for the warning line)."""
    rejected = metrics.get("fixes_rejected_fraction") or 0.0
    ratio = (metrics.get("nees_mean") or 0.0) / (metrics.get("nees_dimension") or 1)
    age = metrics.get("fix_age_max_s") or 0.0
    return (
        f"{100 * rejected:.1f} % of the fixes rejected, mean NEES {ratio:.3g} times its "
        f"dimension, up to {age:.3g} s without a fused fix (healthy: < "
        f"{100 * MAX_REJECTED_FRACTION:g} %, < {MAX_NEES_RATIO:g} times, <= {MAX_FIX_AGE_S:g} s)"
    )
