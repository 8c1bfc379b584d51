"""Small checks shared by every parameter dataclass and system input.

Each raises :class:`~tiltquad_drake.core.errors.ConfigError` with the field name and the allowed
range, so a bad value is reported where it enters rather than as a NaN deep inside a simulation.
Values are shown as the user wrote them (:func:`plain_number`: ``0.5``, ``[1.0, 2.0]``, never
``np.float64(0.5)``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any

import numpy as np

from tiltquad_drake.core.errors import ConfigError


def plain_number(value: Any, digits: int | None = None) -> str:
    """``value`` as a user reads it: NumPy scalars and arrays as plain numbers and lists;
    ``digits`` significant digits for computed values (eigenvalues), else the shortest repr."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list | tuple):
        return "[" + ", ".join(plain_number(v, digits) for v in value) + "]"
    if isinstance(value, bool | np.bool_):
        return str(bool(value)).lower()
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        x = float(value)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x) if digits is None else f"{x:.{digits}g}"
    return repr(value)


#: A plain file name: what a scenario's or campaign's ``name`` may be (it names a folder).
_PLAIN_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.+-]{0,99}$")


def require_plain_name(name: str, value: Any) -> str:
    """Raise unless ``value`` is a plain file name (letters, digits, ``_ . + -``; no path
    separators, no leading dot, at most 100 characters): it becomes a folder of ``out/``."""
    if not isinstance(value, str) or not _PLAIN_NAME.match(value):
        raise ConfigError(
            f"{name} must be a plain file name (letters, digits, '_', '.', '+', '-'; not "
            f"starting with '.' or '-'; at most 100 characters) because it names the output "
            f"folder, got {value!r}"
        )
    return value


def require_finite(name: str, value: float | Sequence[float] | np.ndarray) -> np.ndarray:
    """Return ``value`` as an array, or raise if any entry is NaN or infinite."""
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be finite, got {plain_number(value)}")
    return arr


def require_positive(name: str, value: float) -> float:
    """Raise unless ``value`` is a finite number > 0."""
    require_finite(name, value)
    if not value > 0:
        raise ConfigError(f"{name} must be > 0, got {plain_number(value)}")
    return float(value)


def require_nonnegative(name: str, value: float) -> float:
    """Raise unless ``value`` is a finite number >= 0."""
    require_finite(name, value)
    if not value >= 0:
        raise ConfigError(f"{name} must be >= 0, got {plain_number(value)}")
    return float(value)


def require_length(name: str, value: Sequence[float] | np.ndarray, length: int) -> np.ndarray:
    """Return ``value`` as a finite 1-D array of exactly ``length`` entries, or raise."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (length,):
        raise ConfigError(f"{name} must have {length} entries, got shape {arr.shape}")
    return require_finite(name, arr)


def require_in_range(name: str, value: float, low: float, high: float) -> float:
    """Raise unless ``low <= value <= high`` (finite)."""
    require_finite(name, value)
    if not low <= value <= high:
        raise ConfigError(
            f"{name} must be in [{plain_number(low)}, {plain_number(high)}], got "
            f"{plain_number(value)}"
        )
    return float(value)


def require_choice(name: str, value: str, choices: Sequence[str]) -> str:
    """Raise unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise ConfigError(f"{name} must be one of {list(choices)}, got {value!r}")
    return value


def check_input_vector(system: str, port: str, value: np.ndarray, size: int) -> np.ndarray:
    """Validate a vector read from an input port inside a Calc method.

    Drake already fixes port sizes when ports are connected; this catches fixed values of the
    wrong size in tests and NaN values propagating from an upstream block, which would otherwise
    turn the plant state silently into NaN.
    """
    # Called ~30 000 times per 25 s tilt run: a float64 array is used as is, and one dot product
    # (NaN or inf if any entry is) screens finiteness before the exact element-wise check.
    if type(value) is np.ndarray and value.dtype == np.float64:
        arr = value
    else:
        arr = np.asarray(value, dtype=float)
    if arr.shape != (size,):
        raise ConfigError(f"{system}: input '{port}' must have size {size}, got {arr.shape}")
    if not math.isfinite(arr.dot(arr)) and not np.isfinite(arr).all():
        raise ConfigError(f"{system}: input '{port}' is not finite: {plain_number(arr)}")
    return arr
