#!/usr/bin/env python3
"""Replay a saved run in Meshcat without re-simulating, or export its replay.html again.

python scripts/replay.py out/nominal/log.npz                 # live, real speed (URL printed)
python scripts/replay.py out/nominal/log.npz --speed 4       # four times faster
python scripts/replay.py out/nominal/log.npz --html out/nominal/replay.html
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tiltquad_drake.viz.replay import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
