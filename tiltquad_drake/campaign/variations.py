"""Variation axes of a campaign group, and the content key of a varied scenario.

Each axis turns its YAML value into a list of :class:`Choice` (dotted-path overrides of the
scenario plus the labels shown in the results table); a group's axes are crossed. Axes:

==================  =========================================================================
axis                value
==================  =========================================================================
seeds               list of integers, or {first, count}: ``random_seed`` (Gaussian wind and
                    sensor noise); tilt only (the illumination run has nothing random)
constant_wind       {magnitude_n: [..], direction_deg: [..], vertical_n: 0}: constant wind
                    force [m cos d, m sin d, vertical] N, d from +x towards +y; tilt only
mismatch            {mass_scale: [..], inertia_scale: [..], thrust_coefficient_scale: [..]}:
                    the plant's scales, crossed (a missing one stays 1); tilt only
random_mismatch     {count, seed, mass_scale: [lo, hi], ...}: ``count`` uniform draws in the
                    given ranges (seeded, rounded to 1e-6); tilt only
initial_offset_m    list of [dx, dy, dz] (m) added to the base's initial position, or
                    {dx_m: [..], dy_m: [..], dz_m: [..]} crossed (a missing one stays 0)
sensor_noise        list of mappings of SensorNoiseConfig fields (sigmas); tilt only
solver              list of NMPC back ends (``tilt.nmpc.solver``); tilt only
values              {dotted.path: [..], ...}: any scenario field, crossed
==================  =========================================================================
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from typing import Any

import numpy as np

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.scenario import Scenario
from tiltquad_drake.tilt.control.config import SOLVERS
from tiltquad_drake.tilt.systems.sensor_noise import SensorNoiseConfig

AXES = (
    "seeds",
    "constant_wind",
    "mismatch",
    "random_mismatch",
    "initial_offset_m",
    "sensor_noise",
    "solver",
    "values",
)
TILT_ONLY = ("seeds", "constant_wind", "mismatch", "random_mismatch", "sensor_noise", "solver")
OFFSET_AXES = ("dx_m", "dy_m", "dz_m")
MISMATCH_FIELDS = ("mass_scale", "inertia_scale", "thrust_coefficient_scale")
# Bump when the meaning of a stored result changes, so old results are not reused.
KEY_VERSION = 1


@dataclasses.dataclass(frozen=True)
class Choice:
    """One value of an axis: scenario overrides (dotted path -> value) and table labels."""

    overrides: dict[str, Any]
    label: dict[str, Any]


def content_key(scenario: Scenario) -> str:
    """16 hex digits of SHA-256 over the scenario's content (its ``name`` excluded).

    Two runs with equal physics share a key whatever their campaign or group is called, so
    results are content-addressed and a re-run finds what is already stored. The code is not
    part of the key: after changing the simulation, use a fresh output folder (or bump
    :data:`KEY_VERSION` when stored results change meaning).
    """
    content = dataclasses.asdict(scenario)
    content.pop("name")
    text = json.dumps({"v": KEY_VERSION, "scenario": content}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def build_axis(axis: str, value: Any, base: Scenario) -> list[Choice]:
    """The choices of one axis of a group (raises :class:`ConfigError` naming the sub-field)."""
    if axis in TILT_ONLY and base.kind != "tilt":
        raise ConfigError(f"applies to tilt scenarios only, the base scenario is {base.kind!r}")
    return _BUILDERS[axis](value, base)


def _seeds(value: Any, base: Scenario) -> list[Choice]:
    if isinstance(value, dict):
        _keys(value, ("first", "count"), required=("count",))
        first = _int(value.get("first", 0), "first", 0)
        seeds = range(first, first + _int(value["count"], "count", 1))
    else:
        seeds = [_int(s, f"[{i}]", 0) for i, s in enumerate(_list(value, ""))]
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"seeds must be distinct, got {list(seeds)}")
    for s in seeds:
        if s >= 2**32:
            raise ConfigError(f"seeds must be < 2**32, got {s}")
    return [Choice({"random_seed": s}, {"seed": s}) for s in seeds]


def _constant_wind(value: Any, base: Scenario) -> list[Choice]:
    _keys(value, ("magnitude_n", "direction_deg", "vertical_n"), required=("magnitude_n",))
    magnitudes = [
        _number(m, f"magnitude_n[{i}]", 0.0)
        for i, m in enumerate(_list(value["magnitude_n"], "magnitude_n"))
    ]
    directions = [
        _number(d, f"direction_deg[{i}]")
        for i, d in enumerate(_list(value.get("direction_deg", [0.0]), "direction_deg"))
    ]
    vertical = _number(value.get("vertical_n", 0.0), "vertical_n")
    choices = []
    for m, d in itertools.product(magnitudes, directions):
        a = math.radians(d)
        force = [_clean(m * math.cos(a)), _clean(m * math.sin(a)), float(vertical)]
        overrides = {"tilt.wind.mode": "constant", "tilt.wind.constant_force_n": force}
        choices.append(Choice(overrides, {"wind_n": m, "wind_dir_deg": d}))
    return choices


def _mismatch(value: Any, base: Scenario) -> list[Choice]:
    _keys(value, MISMATCH_FIELDS)
    lists = [
        [
            _number(v, f"{f}[{i}]", 0.0, strict=True)
            for i, v in enumerate(_list(value.get(f, [1.0]), f))
        ]
        for f in MISMATCH_FIELDS
    ]
    return [
        _mismatch_choice(dict(zip(MISMATCH_FIELDS, combo, strict=True)))
        for combo in itertools.product(*lists)
    ]


def _random_mismatch(value: Any, base: Scenario) -> list[Choice]:
    _keys(value, ("count", "seed", *MISMATCH_FIELDS), required=("count",))
    count = _int(value["count"], "count", 1)
    rng = np.random.default_rng(_int(value.get("seed", 0), "seed", 0))
    ranges = {}
    for f in MISMATCH_FIELDS:
        if f in value:
            lo, hi = (
                _number(v, f"{f}[{i}]", 0.0, strict=True) for i, v in enumerate(_list(value[f], f))
            )
            if not lo <= hi:
                raise ConfigError(f"{f} must be [low, high] with low <= high, got {value[f]}")
            ranges[f] = (lo, hi)
    if not ranges:
        raise ConfigError(f"give a [low, high] range for at least one of {list(MISMATCH_FIELDS)}")
    draws = {f: rng.uniform(lo, hi, count) for f, (lo, hi) in ranges.items()}
    return [
        _mismatch_choice({f: round(float(d[k]), 6) for f, d in draws.items()}) for k in range(count)
    ]


def _mismatch_choice(scales: dict[str, float]) -> Choice:
    return Choice({f"tilt.mismatch.{f}": v for f, v in scales.items()}, dict(scales))


def _initial_offset(value: Any, base: Scenario) -> list[Choice]:
    if isinstance(value, dict):  # {dx_m: [..], dy_m: [..], dz_m: [..]}, crossed
        _keys(value, OFFSET_AXES)
        lists = [
            [_number(v, f"{a}[{i}]") for i, v in enumerate(_list(value.get(a, [0.0]), a))]
            for a in OFFSET_AXES
        ]
        offsets = [list(combo) for combo in itertools.product(*lists)]
    else:
        offsets = []
        for i, offset in enumerate(_list(value, "")):
            d = [_number(v, f"[{i}][{j}]") for j, v in enumerate(_list(offset, f"[{i}]"))]
            if len(d) != 3:
                raise ConfigError(f"[{i}] must be [dx, dy, dz] (m), got {offset!r}")
            offsets.append(d)
    choices = []
    for d in offsets:
        label = {"offset_m": d}
        if base.kind == "tilt":
            p0 = base.tilt.initial_position_m or base.tilt.planner.waypoints_m[0]
            p = [_clean(a + b) for a, b in zip(p0, d, strict=True)]
            choices.append(Choice({"tilt.initial_position_m": p}, label))
        else:
            x0 = list(map(float, base.illumination.initial_state))
            for j, k in enumerate((0, 2, 4)):  # χ = [x, ẋ, y, ẏ, z, ż, ...]
                x0[k] = _clean(x0[k] + d[j])
            choices.append(Choice({"illumination.initial_state": x0}, label))
    return choices


def _sensor_noise(value: Any, base: Scenario) -> list[Choice]:
    fields = tuple(f.name for f in dataclasses.fields(SensorNoiseConfig))
    choices = []
    for i, level in enumerate(_list(value, "")):
        if not isinstance(level, dict):
            raise ConfigError(f"[{i}] must be a mapping of {list(fields)}, got {level!r}")
        _keys(level, fields, prefix=f"[{i}].")
        sigmas = {k: _number(v, f"[{i}].{k}", 0.0) for k, v in level.items()}
        overrides = {f"tilt.sensor_noise.{k}": v for k, v in sigmas.items()}
        choices.append(Choice(overrides, {f"noise.{k}": v for k, v in sigmas.items()}))
    return choices


def _solver(value: Any, base: Scenario) -> list[Choice]:
    names = _list(value, "")
    for i, name in enumerate(names):
        if name not in SOLVERS:
            raise ConfigError(f"[{i}] must be one of {list(SOLVERS)}, got {name!r}")
    return [Choice({"tilt.nmpc.solver": n}, {"solver": n}) for n in names]


def _values(value: Any, base: Scenario) -> list[Choice]:
    if not isinstance(value, dict) or not value:
        raise ConfigError("must be a non-empty mapping of dotted field path -> list of values")
    paths = list(value)
    for p in paths:
        if not isinstance(p, str) or not all(p.split(".")):
            raise ConfigError(f"bad field path {p!r}")
    lists = [_list(value[p], p) for p in paths]
    return [
        Choice(dict(zip(paths, combo, strict=True)), dict(zip(paths, combo, strict=True)))
        for combo in itertools.product(*lists)
    ]


_BUILDERS = {
    "seeds": _seeds,
    "constant_wind": _constant_wind,
    "mismatch": _mismatch,
    "random_mismatch": _random_mismatch,
    "initial_offset_m": _initial_offset,
    "sensor_noise": _sensor_noise,
    "solver": _solver,
    "values": _values,
}


def _keys(
    value: Any, allowed: tuple[str, ...], required: tuple[str, ...] = (), prefix: str = ""
) -> None:
    if not isinstance(value, dict):
        raise ConfigError(f"must be a mapping with keys {list(allowed)}, got {value!r}")
    for key in value:
        if key not in allowed:
            raise ConfigError(f"unknown key '{prefix}{key}'; allowed here: {list(allowed)}")
    for key in required:
        if key not in value:
            raise ConfigError(f"missing required field '{prefix}{key}'")


def _list(item: Any, where: str) -> list:
    """``item`` checked to be a non-empty list."""
    where = where or "the value"
    if not isinstance(item, list) or not item:
        raise ConfigError(f"{where} must be a non-empty list, got {item!r}")
    return item


def _number(value: Any, where: str, minimum: float | None = None, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{where} must be a finite number, got {value!r}")
    if minimum is not None and (value <= minimum if strict else value < minimum):
        raise ConfigError(f"{where} must be {'>' if strict else '>='} {minimum}, got {value!r}")
    return float(value)


def _int(value: Any, where: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(f"{where} must be an integer >= {minimum}, got {value!r}")
    return value


def _clean(x: float) -> float:
    """Round away the last-bit noise of trigonometry and sums (stable keys), and -0.0."""
    return round(x, 12) + 0.0


def run_parameters(scenario: Scenario, base: Scenario) -> dict[str, Any]:
    """The physical values a run varies, as flat table columns (see :mod:`.results`).

    Offsets are relative to the campaign's base scenario, so they read as the variation did.
    """
    if scenario.kind == "tilt":
        t, b = scenario.tilt, base.tilt
        p = t.initial_position_m or t.planner.waypoints_m[0]
        p0 = b.initial_position_m or b.planner.waypoints_m[0]
        wind = t.wind
        force = np.asarray(wind.constant_force_n, float) if wind.mode == "constant" else None
        noise = t.sensor_noise
        return {
            "solver": "open_loop" if t.open_loop else t.nmpc.solver,
            "wind_mode": wind.mode,
            "wind_force_n": None if force is None else _clean(float(np.linalg.norm(force))),
            "wind_dir_deg": None
            if force is None or not force[:2].any()
            else _clean(math.degrees(math.atan2(force[1], force[0]))),
            "wind_sigma_n": wind.sigma_n if wind.mode == "gaussian" else None,
            "mass_scale": t.mismatch.mass_scale,
            "inertia_scale": t.mismatch.inertia_scale,
            "cf_scale": t.mismatch.thrust_coefficient_scale,
            **{f"offset_{a}_m": _clean(p[i] - p0[i]) for i, a in enumerate("xyz")},
            "noise_position_m": noise.position_sigma_m,
            "noise_velocity_m_s": noise.velocity_sigma_m_s,
            "noise_attitude_rad": noise.attitude_sigma_rad,
            "noise_rate_rad_s": noise.angular_velocity_sigma_rad_s,
        }
    c, b = scenario.illumination, base.illumination
    return {
        "mode": c.mpc.mode,
        "road_speed_m_s": c.road.speed_m_s,
        "follow_height_m": c.mpc.follow_height_m,
        "lamp_intensity_cd": c.lamp.intensity_cd,
        **{
            f"offset_{a}_m": _clean(c.initial_state[k] - b.initial_state[k])
            for a, k in zip("xyz", (0, 2, 4), strict=True)
        },
    }
