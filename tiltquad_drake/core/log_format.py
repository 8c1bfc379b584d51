"""The ``log.npz`` format written by every run, and its validating loader.

A log is an uncompressed NumPy ``.npz`` archive, reproducible bit for bit for a given scenario
and seed (wall-clock figures live in the run's ``timing.npz`` and ``metrics.json`` instead).
Every signal is sampled at the controller period on one shared time grid ``time`` (T,), just
before that time's controller update; a signal of width n has shape (T, n). ``meta`` is a JSON
string (0-d unicode array) describing the run; ``meta["kind"]`` names the vehicle, whose
contract checks the vehicle's own signals. Each vehicle's keys are listed in
``docs/formats.md``.
"""

from __future__ import annotations

import json
import os
import zipfile
from typing import Any

import numpy as np

from tiltquad_drake.core.errors import ConfigError


def pack_meta(meta: dict[str, Any]) -> np.ndarray:
    """Encode run metadata for the ``meta`` entry (sorted keys: reproducible bytes)."""
    return np.array(json.dumps(meta, sort_keys=True))


def load_log(path: str | os.PathLike[str]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Load and validate a ``log.npz``; return (signals incl. ``time``, meta).

    Raises :class:`ConfigError` for a missing, truncated or foreign file, naming what is wrong.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ConfigError(f"log file {path!r} does not exist")
    try:
        with np.load(path, allow_pickle=False) as archive:
            data = {key: archive[key] for key in archive.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise ConfigError(f"log file {path!r} is not a readable .npz archive ({exc})") from None
    if "meta" not in data or "time" not in data:
        raise ConfigError(f"log file {path!r} is not a tiltquad-drake log: needs 'time' and 'meta'")
    try:
        meta = json.loads(str(data.pop("meta")))
    except json.JSONDecodeError as exc:
        raise ConfigError(f"log file {path!r}: 'meta' is not valid JSON ({exc})") from None
    from tiltquad_drake.vehicles import VEHICLES, vehicle

    kind = meta.get("kind") if isinstance(meta, dict) else None
    if kind not in VEHICLES:
        raise ConfigError(
            f"log file {path!r}: meta.kind must be one of {list(VEHICLES)}, got {kind!r}"
        )
    time = data["time"]
    if time.ndim != 1 or time.size == 0 or not np.all(np.diff(time) > 0):
        raise ConfigError(f"log file {path!r}: 'time' must be a non-empty increasing 1-D array")
    vehicle(kind).check_log(data, f"log file {path!r}")
    return data, meta
