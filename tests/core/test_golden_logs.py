"""Every scenario's log and metrics equal the recorded golden run, to a tolerance that holds on
any machine, and that tolerance still catches a physics change.

``tests/golden/logs/NAME.npz`` and ``tests/golden/scenario_logs.json`` were recorded with
``python tests/golden/record.py``; ``tests/golden/compare.py`` says how a run is compared and
why the tolerance is what it is. A change meant to alter the physics re-records them in the
same commit and says why. Byte identity, which holds on one machine only, is the refactorer's
own check: ``python tests/golden/record.py --compare REV`` (docs/contributing.md).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.golden.compare import (
    TOLERANCE,
    array_deviation,
    deviations,
    json_deviation,
    moved,
    tolerance,
)
from tests.golden.record import (
    DEVIATION,
    DURATION_S,
    GOLDEN,
    GOLDEN_LOGS,
    load_log,
    load_metrics,
    scenario_files,
    simulate_args,
)
from tiltquad_drake.core.cli import simulate_main

RECORDED = json.loads(GOLDEN.read_text())
DIAGRAMS = scenario_files()[0].parent


def _run(path: Path, out: Path) -> tuple[dict[str, np.ndarray], dict]:
    assert simulate_main(simulate_args(path, out)) == 0
    return load_log(out / "log.npz"), load_metrics(out)


def _worst_deviation(path: Path, out: Path, stem: str) -> float:
    """The largest deviation of a run of ``path`` from the golden run of scenario ``stem``."""
    log, metrics = _run(path, out)
    devs = deviations(log, load_log(GOLDEN_LOGS / f"{stem}.npz"))
    devs["metrics.json"] = json_deviation(metrics, RECORDED["runs"][stem]["metrics"])
    return max(devs.values())


def _edited(stem: str, tmp_path: Path, edit) -> Path:
    """A copy of scenario ``stem`` changed by ``edit`` (a function of the parsed YAML)."""
    document = yaml.safe_load((DIAGRAMS / f"{stem}.yaml").read_text())
    edit(document)
    path = tmp_path / f"{stem}.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


def test_every_scenario_is_recorded() -> None:
    assert RECORDED["duration_s"] == DURATION_S
    stems = [p.stem for p in scenario_files()]
    assert sorted(RECORDED["runs"]) == stems
    assert sorted(p.stem for p in GOLDEN_LOGS.glob("*.npz")) == stems


@pytest.mark.parametrize("path", scenario_files(), ids=lambda p: p.stem)
def test_log_and_metrics_match_golden(path: Path, tmp_path: Path) -> None:
    log, metrics = _run(path, tmp_path / path.stem)
    limit = tolerance(path.stem)
    assert not moved(deviations(log, load_log(GOLDEN_LOGS / f"{path.stem}.npz")), limit)
    assert json_deviation(metrics, RECORDED["runs"][path.stem]["metrics"]) <= limit


def test_tolerance_is_far_above_the_measured_spread_between_kernels() -> None:
    # The record of `python tests/golden/record.py --deviation` on this repository's code.
    measured = json.loads(DEVIATION.read_text())["max_deviation_by_scenario_and_signal"]
    assert sorted(measured) == sorted(RECORDED["runs"])
    for stem, signals in measured.items():
        assert max(signals.values()) <= tolerance(stem) / 10, stem


# A 1e-6 relative change of the mass, and a change of the integration scheme, each move the
# logs by at least ten times the tolerance (measured: 1.06e-6 on tilt_nominal, 1e-6 on
# illumination_unconstrained, 1e-2 on illumination_constrained, 2.6e-2 for rk2 -> rk3 on
# tilt_ekf).
def _tilt_mass(document: dict) -> None:
    document["tilt"].setdefault("mismatch", {})["mass_scale"] = 1 + 1e-6


def _illumination_mass(document: dict) -> None:
    document["illumination"]["quadrotor"]["mass_kg"] *= 1 + 1e-6


def _third_order_integrator(document: dict) -> None:
    document["simulator"]["integration_scheme"] = "runge_kutta3"


@pytest.mark.parametrize(
    ("stem", "edit"),
    [
        ("tilt_nominal", _tilt_mass),
        ("illumination_unconstrained", _illumination_mass),
        ("illumination_constrained", _illumination_mass),
        ("tilt_ekf", _third_order_integrator),
    ],
    ids=["tilt-mass", "illumination-mass", "illumination-constrained-mass", "integrator"],
)
def test_a_small_physics_change_is_caught(stem: str, edit, tmp_path: Path) -> None:
    changed = _edited(stem, tmp_path, edit)
    assert _worst_deviation(changed, tmp_path / "run", stem) > tolerance(stem)


def test_deviation_is_relative_to_each_column_and_exact_where_not_float() -> None:
    want = np.array([[1.0, 100.0], [2.0, -100.0]])
    assert array_deviation(want.copy(), want) == 0.0
    # 1e-8 on the first column, whose scale is 2: 5e-9; the same on the second: 1e-10 (to the
    # rounding of 1 + 1e-8).
    assert math.isclose(array_deviation(want + [[1e-8, 0], [0, 0]], want), 5e-9, rel_tol=1e-6)
    assert math.isclose(array_deviation(want + [[0, 1e-8], [0, 0]], want), 1e-10, rel_tol=1e-6)
    # A column that is zero throughout is measured against the signal's scale (floor 1e-3).
    zero_column = np.array([[0.0, 10.0], [0.0, 10.0]])
    assert math.isclose(
        array_deviation(zero_column + [[1e-9, 0], [0, 0]], zero_column), 1e-7, rel_tol=1e-6
    )
    with_nan = np.array([1.0, np.nan])
    assert array_deviation(with_nan.copy(), with_nan) == 0.0
    assert array_deviation(np.array([1.0, 0.0]), with_nan) == math.inf
    assert array_deviation(want[:1], want) == math.inf
    assert array_deviation(np.array([1, 2]), np.array([1, 3])) == math.inf
    meta = np.array('{"name": "a", "target": [1.0, 2.0]}')
    assert array_deviation(np.array('{"name": "a", "target": [1.0, 2.0000001]}'), meta) > 1e-8
    assert array_deviation(np.array('{"name": "b", "target": [1.0, 2.0]}'), meta) == math.inf


def test_metrics_compare_exactly_where_not_float() -> None:
    want = {"completed": True, "failure": None, "error": 2.0, "count": 3, "zero": 0.0}
    assert json_deviation(dict(want), want) == 0.0
    assert json_deviation(want | {"completed": False}, want) == math.inf
    assert json_deviation(want | {"failure": "collision"}, want) == math.inf
    assert json_deviation(want | {"count": 1.0}, want) > TOLERANCE
    assert math.isclose(
        json_deviation(want | {"error": 2.0 * (1 + 1e-6)}, want), 1e-6, rel_tol=1e-3
    )
    assert json_deviation(want | {"zero": 1e-14}, want) == 0.0  # below the absolute floor
    assert json_deviation({k: v for k, v in want.items() if k != "zero"}, want) == math.inf


def test_wrapped_angles_compare_modulo_two_pi() -> None:
    want = {"tilt_angles": np.array([[np.pi, 3.0]]), "state": np.array([[np.pi, 3.0]])}
    got = {"tilt_angles": np.array([[-np.pi, 3.0]]), "state": np.array([[-np.pi, 3.0]])}
    devs = deviations(got, want)
    assert devs["tilt_angles"] == 0.0  # the same angle
    assert devs["state"] == pytest.approx(2.0)  # not an angle: pi and -pi differ
    got["tilt_angles"] = np.array([[-np.pi + 1e-3, 3.0]])
    assert devs["tilt_angles"] < deviations(got, want)["tilt_angles"] < 1e-3
