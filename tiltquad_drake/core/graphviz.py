"""Graphviz renderings of the diagrams that scripts build, stored in ``diagrams/``.

``GetGraphvizString`` embeds Drake's process-wide system ids (``s17``, ``cluster17``), which
change from build to build, and lists edges in pointer order; :func:`normalized_graphviz`
renumbers ids in order of appearance and sorts each run of edge lines, so a stored file can
be compared with a fresh build. Written as ``.dot`` (Graphviz is not a
dependency); ``dot -Tsvg diagrams/NAME.dot -o NAME.svg`` renders one.
"""

import re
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


def diagram_names() -> dict[str, tuple[str, str]]:
    """Every rendering the registered vehicles keep: name -> (vehicle, scenario file stem)."""
    from tiltquad_drake.vehicles import registered_vehicles

    return {
        name: (kind, stem)
        for kind, contract in registered_vehicles().items()
        for name, stem in contract.rendered_diagrams.items()
    }


def render(name: str) -> str:
    """The normalised Graphviz text of the rendering ``name`` (a key of :func:`diagram_names`)."""
    from tiltquad_drake.vehicles import load_scenario, vehicle

    names = diagram_names()
    if name not in names:
        raise ConfigError(f"diagram name must be one of {sorted(names)}, got {name!r}")
    kind, stem = names[name]
    scenario = load_scenario(DIAGRAM_DIR / f"{stem}.yaml")
    return normalized_graphviz(vehicle(kind).build_diagram(scenario).diagram)


def main(argv: list[str] | None = None, prog: str = "tiltquad render-diagrams") -> int:
    """``tiltquad render-diagrams [NAME ...]``: rewrite ``diagrams/NAME.dot`` (default: all)."""
    from tiltquad_drake.core.cli import OneLineParser, fail
    from tiltquad_drake.core.io import write_text_atomic

    parser = OneLineParser(prog=prog, description="Regenerate the Graphviz files diagrams/*.dot.")
    parser.add_argument("names", nargs="*", help="renderings (default: all)")
    args = parser.parse_args(argv)
    try:
        for name in args.names or sorted(diagram_names()):
            path = DIAGRAM_DIR / f"{name}.dot"
            write_text_atomic(path, render(name))
            print(f"wrote {path}")
    except ConfigError as exc:
        return fail(prog, str(exc))
    return 0
