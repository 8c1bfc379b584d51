"""Short closed loops of the three illumination scenarios on the nonlinear plant.

The first 5 s hold the whole catch-up transient of the 15 s scenarios (the yaw is within 1° of
π/2 by then), so what the full runs must show (the paper's tracking and illumination results) is
checked here on the short ones.
"""

import json
import math
import pathlib
from contextlib import nullcontext

import numpy as np
import pytest

from tiltquad_drake.illumination.control.constraints import IlluminationBoundWarning
from tiltquad_drake.illumination.run import run_illumination
from tiltquad_drake.illumination.scenario import IlluminationScenario
from tiltquad_drake.vehicles import Scenario, load_scenario

DIAGRAMS = pathlib.Path(__file__).resolve().parents[2] / "diagrams"
FILES = {"exact": "constrained", "paper": "paper_bounds", "none": "unconstrained"}
REQUIRED_KEYS = {
    "u1_settling_time", "u4_settling_time", "control_effort", "max_height", "height_bound",
    "max_pitch", "pitch_bound", "constraint_violation_max", "spot_ahead_min", "spot_ahead_max",
    "spot_ahead_final", "spot_speed_rms", "illuminance_min", "solve_time_ms", "completed",
    "solver_failures", "wall_time_s",
}  # fmt: skip
SHORT_S = 5.0


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Each mode's scenario file, 5 s, written to a temporary folder (figures for one only)."""
    out = {}
    for mode, stem in FILES.items():
        scenario = load_scenario(DIAGRAMS / f"illumination_{stem}.yaml")
        folder = tmp_path_factory.mktemp(mode)
        with pytest.warns(IlluminationBoundWarning) if mode == "paper" else nullcontext():
            result = run_illumination(
                scenario, folder, duration_s=SHORT_S, figures=(mode == "exact")
            )
        out[mode] = (result.metrics, folder, scenario.illumination)
    return out


@pytest.mark.parametrize("mode", list(FILES))
def test_each_mode_completes_and_writes_its_files(runs, mode):
    metrics, folder, _ = runs[mode]
    assert metrics["completed"] and metrics["solver_failures"] == 0
    assert REQUIRED_KEYS <= set(metrics)
    assert set(metrics["solve_time_ms"]) == {"median", "p95", "max"}
    on_disk = json.loads((folder / "metrics.json").read_text())
    assert on_disk["control_effort"] == pytest.approx(metrics["control_effort"])
    log = np.load(folder / "log.npz")
    assert log["time"][-1] == pytest.approx(SHORT_S) and log["state"].shape == (101, 12)
    assert json.loads(str(log["meta"]))["mode"] == mode
    if mode == "exact":
        names = {p.name for p in folder.glob("*.png")}
        assert {"inputs.png", "position.png", "height.png", "ground_track.png"} <= names


def test_constrained_run_respects_every_constraint_on_the_plant(runs):
    metrics, folder, config = runs["exact"]
    assert metrics["constraint_violation_max"] == 0.0
    assert metrics["illumination_violation_max"] == 0.0
    assert metrics["illuminance_min"] >= config.task.min_illuminance_lx
    log = np.load(folder / "log.npz")
    E0, I0 = config.task.min_illuminance_lx, config.lamp.intensity_cd
    bound = np.sqrt(I0 / E0) * np.cos(log["off_nadir_angle"]) ** 1.5
    assert np.all(log["state"][:, 4] <= bound)  # the height form of the same constraint
    assert metrics["softened_steps"] == 0


def test_constrained_is_gentler_than_unconstrained(runs):
    exact, none = runs["exact"][0], runs["none"][0]
    assert exact["control_effort"] < 0.7 * none["control_effort"]
    assert exact["spot_speed_rms"] < 0.7 * none["spot_speed_rms"]
    assert exact["spot_distance_max"] < none["spot_distance_max"]
    assert none["illuminance_min"] < runs["none"][2].task.min_illuminance_lx  # what it prevents


def test_yaw_settles_at_pi_over_two(runs):
    for metrics, _, _ in runs.values():
        assert metrics["yaw_final"] == pytest.approx(math.pi / 2, abs=math.radians(1))


def test_paper_bounds_never_bind_so_paper_flies_like_none(runs):
    paper, none = runs["paper"][0], runs["none"][0]
    assert paper["max_height"] < paper["height_bound"]
    assert paper["max_pitch"] < paper["pitch_bound"]
    assert paper["control_effort"] == pytest.approx(none["control_effort"], rel=0.02)
    x_paper = np.load(runs["paper"][1] / "log.npz")["state"]
    x_none = np.load(runs["none"][1] / "log.npz")["state"]
    # same flight up to OSQP's tolerance (1e-4) amplified by the transient: positions within 2 cm
    assert np.abs(x_paper - x_none)[:, [0, 2, 4]].max() < 0.02


def test_runs_are_reproducible_bit_for_bit(tmp_path):
    config = IlluminationScenario()
    for i in range(2):
        scenario = Scenario(name="r", illumination=config)
        run_illumination(scenario, tmp_path / str(i), duration_s=1.5, figures=False, replay=False)
    # Wall-clock solve times live in timing.npz, so the log itself is byte-identical.
    assert (tmp_path / "0" / "log.npz").read_bytes() == (tmp_path / "1" / "log.npz").read_bytes()
    with np.load(tmp_path / "0" / "timing.npz") as timing:
        assert timing["timing"].shape[0] == timing["time"].shape[0] > 0


def test_ground_contact_stops_the_run(tmp_path):
    config = IlluminationScenario()
    config.initial_state = [0, 0, 0, 0, 0.3, -6.0, 0, 0, 0, 0, 0, 0]
    scenario = Scenario(name="crash", illumination=config)
    metrics = run_illumination(scenario, tmp_path, duration_s=3.0, figures=False).metrics
    assert not metrics["completed"] and "ground" in metrics["failure"]
    assert metrics["simulated_time_s"] < 0.2


@pytest.mark.parametrize("mode", list(FILES))
def test_height_margin_agrees_with_the_illuminance(runs, mode):
    # E ≥ E0 at the spot ⟺ z ≤ √(I0/E0) cos^{3/2}γ: the margin and the illuminance must agree.
    metrics, _, config = runs[mode]
    lit = metrics["illuminance_min"] >= config.task.min_illuminance_lx
    assert (metrics["height_margin_min"] >= 0.0) == lit
