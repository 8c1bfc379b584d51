"""Graphviz renderings of the diagrams that scripts build, stored in ``diagrams/``.

``GetGraphvizString`` embeds Drake's process-wide system ids (``s17``, ``cluster17``), which
change from build to build, and lists edges in pointer order; :func:`normalized_graphviz`
renumbers ids in order of appearance and sorts each run of edge lines, so a stored file can
be compared with a fresh build. Written as ``.dot`` (Graphviz is not a
dependency); ``dot -Tsvg diagrams/NAME.dot -o NAME.svg`` renders one.
"""

import re
import warnings
from collections.abc import Callable
from pathlib import Path

from pydrake.systems.framework import Diagram

from tiltquad_drake.core.errors import ConfigError

DIAGRAM_DIR = Path(__file__).resolve().parents[2] / "diagrams"
_ID = re.compile(r"\b(s|_|cluster)(\d+)")
_EDGE = re.compile(r"^s\d+:y\d+:e -> s\d+:u\d+:w$")


def normalized_graphviz(diagram: Diagram) -> str:
    """The diagram's Graphviz text (one level deep) with system ids renumbered 0, 1, …"""
    text = diagram.GetGraphvizString(max_depth=1)
    ids: dict[str, str] = {}

    def renumber(match: re.Match[str]) -> str:
        number = ids.setdefault(match.group(2), str(len(ids)))
        return f"{match.group(1)}{number}"

    lines = _ID.sub(renumber, text).split("\n")
    out: list[str] = []
    edges: list[str] = []
    for line in lines:
        if _EDGE.match(line):
            edges.append(line)
            continue
        out += sorted(edges) + [line]
        edges = []
    return "\n".join(out + sorted(edges))


def _tilt(scenario_file: str) -> Callable[[], Diagram]:
    def build() -> Diagram:
        from tiltquad_drake.core.scenario import load_scenario
        from tiltquad_drake.tilt.diagram import build_tilt_diagram

        scenario = load_scenario(DIAGRAM_DIR / scenario_file)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the seed path's clearance warning
            return build_tilt_diagram(scenario.tilt, seed=scenario.random_seed).diagram

    return build


def _illumination(scenario_file: str) -> Callable[[], Diagram]:
    def build() -> Diagram:
        from tiltquad_drake.core.scenario import load_scenario
        from tiltquad_drake.illumination.diagram import build_illumination_diagram

        scenario = load_scenario(DIAGRAM_DIR / scenario_file)
        return build_illumination_diagram(scenario.illumination).diagram

    return build


# Rendered name -> builder of a representative diagram of that shape.
DIAGRAMS: dict[str, Callable[[], Diagram]] = {
    "tilt_open_loop": _tilt("tilt_open_loop.yaml"),
    "tilt_nmpc": _tilt("tilt_nominal.yaml"),
    "illumination_mpc": _illumination("illumination_constrained.yaml"),
}


def render(name: str) -> str:
    """The normalised Graphviz text of the diagram ``name`` (a key of :data:`DIAGRAMS`)."""
    if name not in DIAGRAMS:
        raise ConfigError(f"diagram name must be one of {sorted(DIAGRAMS)}, got {name!r}")
    return normalized_graphviz(DIAGRAMS[name]())
