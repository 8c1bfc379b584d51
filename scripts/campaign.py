"""Run a robustness campaign, then write its table and report: `tiltquad campaign`.

    python scripts/campaign.py diagrams/campaign_tilt_robustness.yaml --out out/campaigns/tilt
    python scripts/campaign.py diagrams/campaign_illumination.yaml --scheduler tcp://HOST:8786

Re-running the same command skips the runs already stored (an interrupted campaign resumes).
"""

from tiltquad_drake.core.cli import run_command

if __name__ == "__main__":  # not when Dask's spawned workers re-import this file
    raise SystemExit(run_command("campaign", prog="campaign.py"))
