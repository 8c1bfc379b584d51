#!/usr/bin/env python3
"""Regenerate diagrams/<name>.dot for every diagram the scripts build (after changing a builder)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tiltquad_drake.core.graphviz import DIAGRAM_DIR, DIAGRAMS, render  # noqa: E402
from tiltquad_drake.core.io import write_text_atomic  # noqa: E402

if __name__ == "__main__":
    for name in sys.argv[1:] or sorted(DIAGRAMS):
        path = DIAGRAM_DIR / f"{name}.dot"
        write_text_atomic(path, render(name))
        print(f"wrote {path}")
