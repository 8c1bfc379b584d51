"""docs/results.md and benchmarks/ say what holds, not when: the records say when and on what."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_no_history_in_the_results_page_and_the_benchmarks() -> None:
    words = re.compile(
        r"\b(session|today|previous|earlier|faster day|slower day|this machine)\b", re.IGNORECASE
    )
    paths = [REPO / "docs" / "results.md", *sorted((REPO / "benchmarks").glob("*.py"))]
    hits = [f"{p.name}: {m[0]}" for p in paths for m in words.finditer(p.read_text())]
    assert hits == []
