"""``tiltquad scenarios``: the shipped scenario and campaign files, one line each.

The files are those of :func:`~tiltquad_drake.vehicles.scenario_dir` (``diagrams/`` of a
checkout, or the wheel's copy). Each line names the file, its vehicle (the scenario's vehicle
section, or a campaign's base scenario's) and a description: a campaign's ``description``, or
the first sentence of the comment block a file starts with.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tiltquad_drake.core.errors import ConfigError

#: Longest line printed (the project's line length): longer descriptions end in "…".
LINE_WIDTH = 100
_SENTENCE_END = re.compile(r"(?<=[.!?])\s+(?=[A-Z(])")


@dataclasses.dataclass(frozen=True)
class Entry:
    """One shipped file: its stem, vehicle, description, and whether it is a campaign."""

    name: str
    vehicle: str
    description: str
    campaign: bool


def leading_comment(text: str) -> str:
    """The first paragraph of the comment block ``text`` starts with, as one line."""
    words: list[str] = []
    for line in text.splitlines():
        stripped = line.strip()
        if not stripped.startswith("#"):
            break
        body = stripped.lstrip("#").strip()
        if not body:
            if words:
                break
            continue
        words.append(body)
    return " ".join(words)


def first_sentence(text: str) -> str:
    """The first sentence of ``text`` (all of it if it has one sentence)."""
    return _SENTENCE_END.split(" ".join(text.split()), maxsplit=1)[0]


def _vehicle_of(raw: Any, names: Sequence[str]) -> str:
    present = [name for name in names if isinstance(raw, dict) and name in raw]
    return present[0] if len(present) == 1 else "?"


def entries(folder: Path | None = None) -> list[Entry]:
    """The scenario and campaign files of ``folder`` (default: the shipped ones), by name."""
    from tiltquad_drake.core.scenario import parse_yaml, read_text
    from tiltquad_drake.vehicles import scenario_dir, vehicle_names

    folder = scenario_dir() if folder is None else folder
    names = vehicle_names()
    found = []
    for path in sorted(folder.glob("*.yaml")):
        text = read_text(path)
        raw = parse_yaml(text, str(path))
        campaign = isinstance(raw, dict) and "campaign" in raw
        description = first_sentence(leading_comment(text))
        if campaign:
            if isinstance(raw.get("description"), str) and raw["description"].strip():
                description = first_sentence(raw["description"])
            base = raw.get("scenario")
            if isinstance(base, str):
                base_path = Path(base) if Path(base).is_absolute() else folder / base
                base = parse_yaml(read_text(base_path), str(base_path))
            vehicle = _vehicle_of(base, names)
        else:
            vehicle = _vehicle_of(raw, names)
        found.append(Entry(path.stem, vehicle, description, campaign))
    return found


def _line(entry: Entry, name_width: int, vehicle_width: int) -> str:
    head = f"  {entry.name:<{name_width}}  {entry.vehicle:<{vehicle_width}}  "
    room = LINE_WIDTH - len(head)
    text = entry.description or "(no description)"
    if len(text) > room:
        text = text[: room - 1].rstrip() + "…"
    return head + text


def listing(found: Sequence[Entry], folder: Path) -> str:
    """The scenarios, then the campaigns, one line each, under a line saying how to run them."""
    name_width = max((len(e.name) for e in found), default=0)
    vehicle_width = max((len(e.vehicle) for e in found), default=0)
    scenarios = [e for e in found if not e.campaign]
    campaigns = [e for e in found if e.campaign]
    lines = [f"scenarios in {folder} (tiltquad simulate NAME):"]
    lines += [_line(e, name_width, vehicle_width) for e in scenarios]
    if campaigns:
        lines += ["", f"campaigns in {folder} (tiltquad campaign {folder}/NAME.yaml):"]
        lines += [_line(e, name_width, vehicle_width) for e in campaigns]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None, prog: str = "tiltquad scenarios") -> int:
    """``tiltquad scenarios``: list the shipped scenarios and campaigns. Exit code 2 (one line)
    when a shipped file cannot be read."""
    from tiltquad_drake.core.cli import OneLineParser, fail
    from tiltquad_drake.vehicles import scenario_dir

    parser = OneLineParser(
        prog=prog, description="List the shipped scenarios and campaigns, one line each."
    )
    parser.parse_args(argv)
    try:
        folder = scenario_dir()
        print(listing(entries(folder), folder))
    except ConfigError as exc:
        return fail(prog, str(exc))
    return 0
