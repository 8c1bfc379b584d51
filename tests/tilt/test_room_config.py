"""Rooms are scenario data (``tilt.room``): the report's room by default, a user's own room in
``diagrams/tilt_slot_room.yaml``, read by the scenario's checks, the NMPC's position bounds and
obstacle rows, the ceiling effect, the safety monitor, the log's meta and the replay."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from tiltquad_drake.core.cli import simulate_main
from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.tilt.config.room import RoomConfig, room_from_meta
from tiltquad_drake.tilt.control.ocp import OcpData
from tiltquad_drake.tilt.diagram import build_tilt_diagram
from tiltquad_drake.tilt.room import Room
from tiltquad_drake.tilt.scene.animation import publish_run
from tiltquad_drake.vehicles import load_scenario, parse_scenario, scenario_path
from tiltquad_drake.viz.recording import make_meshcat

SLOT = scenario_path("tilt_slot_room")
#: The slot of tilt_slot_room.yaml spans y in [2.5, 3.4] m; the path runs along y = 3 m; the
#: collision cylinder's radius.
SLOT_NORTH_EDGE_Y_M, PATH_Y_M, CYLINDER_RADIUS_M = 3.4, 3.0, 0.28


def _slot_document() -> dict:
    return yaml.safe_load(SLOT.read_text())


def _parse(document: dict):
    return parse_scenario(yaml.safe_dump(document), source="room.yaml")


def test_the_default_room_is_the_reports_room() -> None:
    report, default = Room.default(), RoomConfig().geometry()
    assert default.obstacle_names == report.obstacle_names
    assert default.size_m == report.size_m == (10.0, 10.0, 4.0)
    # Same signed distances everywhere: 2000 random points in and around the room.
    points = np.random.default_rng(7).uniform([-1, -1, -1], [11, 11, 5], size=(2000, 3))
    np.testing.assert_array_equal(
        default.distances(points, 0.28, 0.05), report.distances(points, 0.28, 0.05)
    )


def test_a_users_room_is_checked_with_the_field_path() -> None:
    cases = {
        "a wall outside the room": (
            lambda d: d["tilt"]["room"]["walls"][0].update(max_corner_m=[5.0, 2.55, 3.5]),
            r"tilt\.room\.walls\[0\] \('divider_south'\) leaves the room",
        ),
        "corners out of order": (
            lambda d: d["tilt"]["room"]["walls"][1].update(
                min_corner_m=[5.0, 6.0, 0.0], max_corner_m=[5.0, 3.45, 3.0]
            ),
            r"tilt\.room\.walls\[1\]\.min_corner_m .* must be <= max_corner_m",
        ),  # fmt: skip
        "a wall named like an outer face": (
            lambda d: d["tilt"]["room"]["walls"][2].update(name="floor"),
            r"tilt\.room\.walls: obstacle names must be unique .*\['floor'\]",
        ),
        "a room of zero height": (
            lambda d: d["tilt"]["room"].update(size_m=[10.0, 6.0, 0.0]),
            r"tilt\.room\.size_m must be in \(0, 100\.0\] m",
        ),
    }
    for name, (edit, message) in cases.items():
        document = _slot_document()
        edit(document)
        with pytest.raises(ConfigError, match=message):
            _parse(document)
        print(name, "refused")


def test_a_waypoint_in_one_of_the_rooms_boxes_or_outside_it_is_refused() -> None:
    inside = _slot_document()
    inside["tilt"]["planner"]["waypoints_m"][2] = [5.0, 1.0, 1.5]  # in the divider's plane
    with pytest.raises(ConfigError, match=r"waypoints_m\[2\] = \[5\.0, 1\.0, 1\.5\] is inside "
                                          r"divider_south"):  # fmt: skip
        _parse(inside)
    outside = _slot_document()
    outside["tilt"]["planner"]["waypoints_m"][3] = [6.5, 7.0, 1.4]  # y beyond the 6 m room
    with pytest.raises(ConfigError, match=r"waypoints_m\[3\] .* outside the room: .*y in "
                                           r"\[0\.0, 6\.0\]"):  # fmt: skip
        _parse(outside)
    # The same waypoint is fine in the report's 10 x 10 m room (no room section).
    del outside["tilt"]["room"]
    outside["tilt"]["planner"]["waypoints_m"] = [[2.0, 2.0, 1.5], [2.0, 2.5, 1.5], [2.0, 4.0, 1.5],
                                                 [6.5, 7.5, 1.4], [9.0, 9.0, 1.0]]  # fmt: skip
    _parse(outside)


def test_the_nmpc_bounds_and_the_ceiling_effect_are_the_rooms() -> None:
    tilt = load_scenario(SLOT).tilt
    data = OcpData.from_config(tilt.nmpc, tilt.vehicle, room=tilt.room.geometry())
    np.testing.assert_array_equal(data.position_lower_m, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(data.position_upper_m, [10.0, 6.0, 3.0])
    aero = build_tilt_diagram(tilt, seed=0).diagram.GetSubsystemByName("aero_effects")
    # 0.2 m below a 3 m ceiling (d < 2 rho = 0.28 m) the ceiling effect lifts the rotors; in
    # the report's 4 m room the same height is 1.2 m below the ceiling, where it is exactly 1.
    assert aero.thrust_factor(2.8) > 1.0
    report = build_tilt_diagram(load_scenario("tilt_nominal").tilt, seed=0)
    assert report.diagram.GetSubsystemByName("aero_effects").thrust_factor(2.8) == 1.0


def test_the_slot_room_is_flown_and_its_room_is_in_the_log_and_the_replay(tmp_path: Path) -> None:
    out = tmp_path / "slot"
    args = [str(SLOT), "--solver", "rti", "--duration", "14", "--out", str(out), "--no-figures",
            "--no-replay", "--quiet"]  # fmt: skip
    assert simulate_main(args) == 0
    with np.load(out / "log.npz") as archive:
        log = {name: archive[name] for name in archive.files}
    meta = json.loads(str(log.pop("meta")))
    assert meta["collision"] is None and meta["failure"] is None
    # The path runs along y = 3 m: through the slot the nearest obstacle is its north edge,
    # 0.4 m away, so the cylinder's clearance is 0.12 m (the rows never bind).
    assert log["safety"][:, 0].min() == pytest.approx(
        SLOT_NORTH_EDGE_Y_M - PATH_Y_M - CYLINDER_RADIUS_M, abs=5e-3
    )
    x = log["state"][:, 0]
    assert x[0] < 5.0 < x[-1]  # it passed the dividing wall
    # The log's meta carries the room, and the replay draws it from there.
    assert room_from_meta(meta) == load_scenario(SLOT).tilt.room
    meshcat = make_meshcat()
    publish_run(meshcat, log, meta)
    assert meshcat.HasPath("/tiltquad/room/divider_south")
    assert meshcat.HasPath("/tiltquad/room/slot_lintel")
    assert not meshcat.HasPath("/tiltquad/room/wall_1")
