"""Whether a run's controller worked: ``controller_healthy`` in both vehicles' metrics.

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
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Largest fraction of fallback steps of a healthy controller (exclusive).
MAX_FALLBACK_FRACTION = 0.05
#: Longest run of consecutive fallback steps of a healthy controller (inclusive).
MAX_CONSECUTIVE_FALLBACKS = 10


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
