#!/usr/bin/env python3
"""Simulate a scenario file and write log.npz, metrics.json, figures and replay.html.

python scripts/simulate.py                          # the nominal tilting-quadrotor run
python scripts/simulate.py diagrams/tilt_wind.yaml --solver rti --out out/wind
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tiltquad_drake.core.cli import simulate_main  # noqa: E402

if __name__ == "__main__":
    sys.exit(simulate_main())
