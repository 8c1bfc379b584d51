"""Refactor guard: every scenario's log is byte-identical to the recorded golden run.

``tests/golden/scenario_logs.json`` was recorded with ``tests/golden/record.py`` from the code
before the package was reorganised; moving code must not change a single logged bit. A change
meant to alter the physics re-records the file in the same commit and says why.
"""

from __future__ import annotations

import json

import pytest

from tests.golden.record import DURATION_S, GOLDEN, digest, scenario_files, simulate_args
from tiltquad_drake.core.cli import simulate_main

RECORDED = json.loads(GOLDEN.read_text())


def test_every_scenario_is_recorded() -> None:
    assert RECORDED["duration_s"] == DURATION_S
    assert sorted(RECORDED["runs"]) == [p.stem for p in scenario_files()]


@pytest.mark.parametrize("path", scenario_files(), ids=lambda p: p.stem)
def test_log_and_metrics_match_golden(path, tmp_path) -> None:
    out = tmp_path / path.stem
    assert simulate_main(simulate_args(path, out)) == 0
    got, want = digest(out), RECORDED["runs"][path.stem]
    moved = sorted(k for k in want["arrays"] if got["arrays"].get(k) != want["arrays"][k])
    assert not moved, f"signals that changed: {moved}"
    assert got["log_sha256"] == want["log_sha256"]
    assert got["metrics"] == want["metrics"]
