"""The campaign output folder: content-addressed run results, each written atomically.

Layout (``DIR`` = ``--out``)::

    DIR/campaign.json            the expanded campaign: name, kind, source, the run list
                                 (key, group, index, variation, parameters) in order
    DIR/execution.json           the last execution: workers, scheduler, executed/skipped, wall
    DIR/runs/<key>/scenario.json the varied scenario (dataclasses.asdict), to reproduce a run
    DIR/runs/<key>/metrics.json  the run's metrics.json (runs that finished)
    DIR/runs/<key>/log.npz       the run's log (only with ``keep_logs``)
    DIR/runs/<key>/summary.json  status (ok | failed), error, error_type, seed, worker, wall
                                 time, warnings, the log summary; written last, so its presence
                                 marks the run as stored

Every file goes through :mod:`tiltquad_drake.core.io`'s atomic writers: a campaign killed at any
moment leaves each run either complete or absent, and a re-run redoes only the absent ones.

A campaign writes into ``DIR`` only if it is new, empty, or this campaign's own folder (its
``campaign.json`` names the same campaign and vehicle): :func:`campaign_layout`, checked and
locked by :func:`tiltquad_drake.core.output.claim_folder`, so a user's folder, a ``simulate``
run's folder or another campaign's is refused, and so is a second command while one writes it.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from tiltquad_drake.campaign.spec import Campaign
from tiltquad_drake.core.io import atomic_open, write_json_atomic
from tiltquad_drake.core.output import Layout, transient
from tiltquad_drake.vehicles import vehicle

_SUMMARY_FIELDS = (
    "key", "kind", "seed", "group", "index", "status", "error", "error_type", "traceback",
    "worker", "run_wall_time_s", "warnings", "log_summary",
)  # fmt: skip
#: The JSON types of the summary fields the table reads (None allowed for each).
_SUMMARY_TYPES = {
    "key": (str, type(None)), "seed": (int, type(None)), "error": (str, type(None)),
    "error_type": (str, type(None)), "worker": (str, type(None)),
    "log_summary": (dict, type(None)), "warnings": (list, type(None)),
}  # fmt: skip
#: The JSON types of the ``execution.json`` fields the report reads.
_EXECUTION_TYPES = {
    "executed": int, "skipped": int, "workers": int, "scheduler": str,
    "wall_time_s": int | float, "runs_per_minute": int | float | None,
    "concurrency": int | float | None,
}  # fmt: skip
#: Largest stored JSON file read (bytes): a run's metrics.json is a few kB, campaign.json ~1 kB
#: per run (MAX_CAMPAIGN_RUNS of them).
MAX_STORED_BYTES = 200_000_000


def campaign_layout(campaign: Campaign) -> Layout:
    """The folder ``campaign`` may write: new, empty, or holding its own ``campaign.json``."""
    own = Layout(
        f"the outputs of campaign {campaign.name!r}",
        "a campaign writes only into a new or empty folder, or resumes in its own",
        ("campaign.json", "execution.json", "results.csv", "summary.json", "report.md", "*.png"),
        (("runs", None),),
    )

    def owner(folder: Path) -> str | None:
        manifest = RunStore._read(folder / "campaign.json")
        if manifest is None:  # not a campaign's folder: name what it holds
            names = [e.name for e in sorted(folder.iterdir()) if not transient(e.name)]
            listed = ", ".join(repr(n) for n in names[:3]) + (" …" if len(names) > 3 else "")
            return f"holds files that are not {own.what} ({listed}); {own.rule}"
        found = manifest.get("campaign"), manifest.get("kind")
        if found == (campaign.name, campaign.kind):
            return None
        return (
            f"holds the results of campaign {found[0]!r} ({found[1]}), not {campaign.name!r} "
            f"({campaign.kind}); a campaign resumes only in its own folder: choose another"
        )

    return dataclasses.replace(own, owner=owner)


class RunStore:
    """Read and write the results under ``DIR/runs``."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    def run_dir(self, key: str) -> Path:
        """``DIR/runs/<key>``."""
        return self.root / "runs" / key

    def stored(self, key: str, *, retry_failed: bool = False) -> bool:
        """True when the run's summary is complete (and ok, if ``retry_failed``)."""
        summary = self._read_summary(key)
        if summary is None:
            return False
        return not (retry_failed and summary.get("status") != "ok")

    def write(self, record: dict[str, Any], scenario: Any = None) -> None:
        """Store a worker's record: scenario, metrics, optional log, then the summary."""
        folder = self.run_dir(record["key"])
        if scenario is not None:
            write_json_atomic(folder / "scenario.json", dataclasses.asdict(scenario))
        if record.get("metrics") is not None:
            write_json_atomic(folder / "metrics.json", record["metrics"])
        if record.get("log_npz") is not None:
            with atomic_open(folder / "log.npz", "wb") as handle:
                handle.write(record["log_npz"])
        write_json_atomic(folder / "summary.json", {k: record.get(k) for k in _SUMMARY_FIELDS})

    def read(self, key: str) -> dict[str, Any] | None:
        """The stored record (summary fields plus ``metrics``), or None if not stored."""
        folder = self.run_dir(key)
        summary = self._read_summary(key)
        if summary is None:
            return None
        summary["metrics"] = self._read(folder / "metrics.json")
        return summary

    def write_manifest(self, campaign: Campaign) -> None:
        """Write ``campaign.json``: the table is built from it and the stored runs alone."""
        contract = vehicle(campaign.kind)
        runs = [
            {
                "key": r.key,
                "group": r.group,
                "index": r.index,
                "variation": r.variation,
                "parameters": contract.campaign_parameters(r.scenario, campaign.base),
            }
            for r in campaign.runs
        ]
        manifest = {
            "campaign": campaign.name,
            "description": campaign.description,
            "kind": campaign.kind,
            "source": campaign.source,
            "runs": runs,
        }
        write_json_atomic(self.root / "campaign.json", manifest)

    def read_manifest(self) -> dict[str, Any]:
        """``campaign.json`` as written by :meth:`write_manifest`."""
        manifest = self._read(self.root / "campaign.json")
        if manifest is None:
            from tiltquad_drake.core.errors import ConfigError

            raise ConfigError(f"{str(self.root)!r} holds no campaign (no readable campaign.json)")
        return manifest

    def write_execution(self, facts: dict[str, Any]) -> None:
        """Write ``execution.json`` (what the last :func:`.execute.run_campaign` did)."""
        write_json_atomic(self.root / "execution.json", facts)

    def read_execution(self) -> dict[str, Any] | None:
        """``execution.json``, or None before the first execution."""
        facts = self._read(self.root / "execution.json")
        if facts is None or any(
            not isinstance(facts.get(k), t) for k, t in _EXECUTION_TYPES.items()
        ):
            return None  # not one this package wrote: the report goes without it
        return facts

    @staticmethod
    def _read(path: Path) -> dict[str, Any] | None:
        """The JSON mapping in ``path``, or None when it is missing or not a readable mapping
        (truncated, not JSON, larger than :data:`MAX_STORED_BYTES`, nested past Python's stack,
        or another JSON value such as ``[1, 2, 3]``): such a run counts as not stored, and is
        run again."""
        try:
            with path.open("rb") as handle:
                data = handle.read(MAX_STORED_BYTES + 1)
            if len(data) > MAX_STORED_BYTES:
                return None
            value = json.loads(data)
        except (OSError, ValueError, RecursionError):  # JSONDecodeError and bad UTF-8 too
            return None
        return value if isinstance(value, dict) else None

    def _read_summary(self, key: str) -> dict[str, Any] | None:
        """A run's ``summary.json`` if it is one: a mapping whose fields have the types
        :meth:`write` gives them (else None, so the run counts as not stored)."""
        summary = self._read(self.run_dir(key) / "summary.json")
        if summary is None or summary.get("status") not in ("ok", "failed"):
            return None
        for field, types in _SUMMARY_TYPES.items():
            if not isinstance(summary.get(field), types):
                return None
        return summary
