#!/usr/bin/env python3
"""Run a robustness campaign on Dask; write results.csv, summary.json and report.md (+ PNG).

python scripts/campaign.py diagrams/campaign_tilt_robustness.yaml --out out/campaigns/tilt
python scripts/campaign.py diagrams/campaign_tilt_robustness.yaml --workers 1 --limit 10
python scripts/campaign.py diagrams/campaign_illumination.yaml --scheduler tcp://HOST:8786

Re-running the same command skips the runs already stored (an interrupted campaign resumes).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tiltquad_drake.campaign.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
