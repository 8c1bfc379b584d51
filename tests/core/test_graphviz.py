"""The stored diagram renderings match what the builders build now."""

import pytest

from tiltquad_drake.core.graphviz import DIAGRAM_DIR, diagram_names, render


@pytest.mark.parametrize("name", sorted(diagram_names()))
def test_stored_rendering_matches_builder(name):
    stored = DIAGRAM_DIR / f"{name}.dot"
    assert stored.is_file(), f"run scripts/render_diagrams.py to create {stored.name}"
    assert stored.read_text() == render(name), (
        f"{stored.name} is stale: run scripts/render_diagrams.py {name}"
    )


def test_rendering_is_deterministic_and_names_every_system():
    text = render("tilt_open_loop")
    assert text == render("tilt_open_loop")
    for system in ("planner", "allocator", "rotor_wrench", "aero_effects", "plant", "wind"):
        assert f"name={system}" in text
