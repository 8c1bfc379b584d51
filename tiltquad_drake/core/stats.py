"""Small statistics of run figures shared by both vehicles' metrics."""

from __future__ import annotations

import numpy as np


def percentiles_ms(seconds: np.ndarray) -> dict[str, float | None]:
    """{median, p95, max} in ms of durations in seconds (None entries when empty)."""
    if seconds.size == 0:
        return {"median": None, "p95": None, "max": None}
    ms = 1e3 * seconds
    return {
        "median": float(np.median(ms)),
        "p95": float(np.percentile(ms, 95)),
        "max": float(np.max(ms)),
    }
