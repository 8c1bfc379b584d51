"""Robustness campaigns: many variations of one scenario, run on Dask, content-addressed.

A campaign file (``diagrams/campaign_*.yaml``, schema in :mod:`.spec`) names a scenario and
groups of variations (:mod:`.variations`). :func:`load_campaign` expands it into run specs, each
keyed by a hash of its varied scenario; :func:`run_campaign` (:mod:`.execute`) runs the ones not
stored yet on a Dask cluster and stores each result as it arrives (:mod:`.store`);
:func:`write_outputs` writes the table (:mod:`.results`) and the report (:mod:`.report`).

    campaign = load_campaign("diagrams/campaign_tilt_robustness.yaml")
    run_campaign(campaign, "out/campaigns/tilt", workers=2)
    summary, files = write_outputs(campaign, "out/campaigns/tilt")
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tiltquad_drake.campaign.execute import Execution, run_campaign
from tiltquad_drake.campaign.spec import Campaign, RunSpec, load_campaign, parse_campaign
from tiltquad_drake.campaign.variations import content_key

__all__ = [
    "Campaign",
    "Execution",
    "RunSpec",
    "content_key",
    "load_campaign",
    "parse_campaign",
    "run_campaign",
    "write_outputs",
]


def write_outputs(campaign: Campaign, out_dir: str | Path) -> tuple[dict[str, Any], list[Path]]:
    """Write ``results.csv``, ``summary.json`` and the report; return (summary, files).

    ``out_dir`` must be this campaign's folder (or new, or empty) and not being written by
    another command (:func:`~tiltquad_drake.campaign.store.campaign_layout`).
    """
    from tiltquad_drake.campaign.store import campaign_layout
    from tiltquad_drake.core.output import claim_folder

    with claim_folder(out_dir, campaign_layout(campaign)):
        return _write_outputs(campaign, Path(out_dir))


def _write_outputs(campaign: Campaign, out: Path) -> tuple[dict[str, Any], list[Path]]:
    from tiltquad_drake.campaign.report import write_report
    from tiltquad_drake.campaign.results import summarize, table, write_csv, write_summary
    from tiltquad_drake.campaign.store import RunStore

    rows = table(out)
    write_csv(rows, out / "results.csv", campaign.kind)
    summary = summarize(rows, campaign.kind)
    write_summary(summary, out / "summary.json")
    execution = RunStore(out).read_execution()
    figures = write_report(
        out, rows, summary, title=campaign.name, description=campaign.description,
        execution=execution,
    )  # fmt: skip
    return summary, [out / "results.csv", out / "summary.json", *figures]
