"""Results computed in two processes, compared to a tolerance that holds on any machine.

A campaign's worker process and the pytest process run the same code on the same libraries but
not in the same environment: the workers run BLAS at one thread (``OPENBLAS_NUM_THREADS=1``),
and another thread count or kernel (``OPENBLAS_CORETYPE``) can change a BLAS call's rounding,
which a closed loop carries into every later sample. Exact equality of floats holds on one
machine in one environment only; numbers here compare with the golden comparison's relative
deviation (:func:`tests.golden.compare.json_deviation`, above its ``METRIC_ATOL`` floor) to
:data:`REL_TOL`, NaN equal to NaN, everything else exactly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from tests.golden.compare import json_deviation

#: Largest relative deviation accepted between two processes. Measured: the campaigns of
#: tests/campaign and tests/core/test_scripts.py (tilt_nominal RTI with Gaussian wind, 4 runs
#: of 1 s and 5 of 0.5 s; tilt_open_loop, 5 runs of 0.3 s), run in one process with
#: OPENBLAS_NUM_THREADS 1 and 2 and OPENBLAS_CORETYPE Haswell, SkylakeX, Zen and Sandybridge:
#: at most 3.3e-14 (position_error_final), 0 between thread counts; no integer or string
#: differed. A 1e-6 relative change of the mass moves the logs by ~1e-6
#: (tests/golden/compare.py), far above this.
REL_TOL = 1e-9


def close(a: Any, b: Any, rel: float = REL_TOL) -> bool:
    """Equal: numbers (not booleans) within ``rel`` (NaN equals NaN), anything else exactly."""
    numbers = (int, float)
    if all(isinstance(v, numbers) and not isinstance(v, bool) for v in (a, b)):
        if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
            return True
        return json_deviation(a, b) <= rel
    return a == b and type(a) is type(b)


def differences(a: Any, b: Any, rel: float = REL_TOL, path: str = "") -> dict[str, tuple]:
    """Every leaf where JSON-like values ``a`` and ``b`` differ (see :func:`close`), as
    ``{dotted.path: (a, b)}``; a key or item present in only one side is ``(value, MISSING)``
    or ``(MISSING, value)``. Empty when they are equal."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        out: dict[str, tuple] = {}
        for key in sorted(set(a) | set(b), key=str):
            where = f"{path}{key}"
            if key not in a or key not in b:
                out[where] = (a.get(key, MISSING), b.get(key, MISSING))
            else:
                out.update(differences(a[key], b[key], rel, f"{where}."))
        return out
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            return {path.rstrip(".") or ".": (a, b)}
        out = {}
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            out.update(differences(x, y, rel, f"{path}{i}."))
        return out
    return {} if close(a, b, rel) else {path.rstrip(".") or ".": (a, b)}


#: Stands for a key missing on one side in :func:`differences`.
MISSING = "<missing>"
