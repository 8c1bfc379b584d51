"""Benchmark records: a benchmark's figures with the command, machine, load and code behind them.

The tables of docs/results.md and the README are rendered from these records
(``benchmarks/report.py``), so a figure is never typed by hand and always says where, when and
on what it was measured. A benchmark calls :func:`begin` first (the load average before, the
start date) and :func:`write_record` last; the record is ``benchmarks/records/NAME.json``
unless ``--record`` names another file (:func:`add_record_arguments`).

    started = begin()
    figures = measure()
    write_record("nmpc", figures, started)
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
RECORDS = REPO / "benchmarks" / "records"
#: Distributions whose versions a record carries (those not installed are left out).
PACKAGES = ("drake", "numpy", "scipy", "numba", "dask", "distributed", "osqp")
SCHEMA = 1


def _load() -> list[float]:
    return [round(v, 2) for v in os.getloadavg()]


def begin(argv: list[str] | None = None) -> dict[str, Any]:
    """What must be read before measuring: the command as run, the date, the load average."""
    args = sys.argv if argv is None else argv
    script = Path(args[0]) if args else Path("?")
    try:
        script = script.resolve().relative_to(REPO)
    except ValueError:
        pass
    return {
        "command": ["python", str(script), *args[1:]],
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "load_average_before": _load(),
    }


def cpu_model() -> str:
    """The CPU's model name, from /proc/cpuinfo, else lscpu, else the platform module."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return platform.processor() or platform.machine()


def versions() -> dict[str, str]:
    """Python and the installed versions of :data:`PACKAGES`."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    return out


def git_state(repo: Path = REPO) -> dict[str, Any]:
    """HEAD's commit and the tracked files that differ from it (the tree is shared)."""

    def git(*args: str) -> str:
        done = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True)
        return done.stdout if done.returncode == 0 else ""

    changed = [line[3:] for line in git("status", "--porcelain", "--untracked-files=no")
               .splitlines() if line.strip()]  # fmt: skip
    return {"commit": git("rev-parse", "HEAD").strip() or None, "dirty": bool(changed),
            "changed_files": sorted(changed)}  # fmt: skip


def make_record(name: str, figures: dict[str, Any], started: dict[str, Any]) -> dict[str, Any]:
    """The record of ``figures`` measured since ``started`` (from :func:`begin`)."""
    return {
        "schema": SCHEMA,
        "name": name,
        "command": started["command"],
        "date": started["date"],
        "machine": {
            "cpu_model": cpu_model(),
            "cores": os.cpu_count(),
            "load_average_before": started["load_average_before"],
            "load_average_after": _load(),
            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
        },
        "versions": versions(),
        "git": git_state(),
        "figures": figures,
    }


def record_path(name_or_path: str) -> Path:
    """A bare name is ``benchmarks/records/NAME.json``; a name with a slash or ``.json``, a path."""
    if "/" in name_or_path or name_or_path.endswith(".json"):
        return Path(name_or_path)
    return RECORDS / f"{name_or_path}.json"


def write_record(
    name: str, figures: dict[str, Any], started: dict[str, Any], path: str | Path | None = None
) -> Path:
    """Write the record atomically (a temporary file, then ``os.replace``); return its path.

    Atomic so that a benchmark killed mid-write never leaves a half record that the docs'
    check would then read.
    """
    target = record_path(name) if path is None else Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(make_record(name, figures, started), indent=2, ensure_ascii=False) + "\n"
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    print(f"record: {target}", file=sys.stderr)
    return target


def add_record_arguments(parser: argparse.ArgumentParser, default: str) -> None:
    """``--record NAME|PATH`` (default ``default``) and ``--no-record``."""
    parser.add_argument(
        "--record",
        default=default,
        help=f"record name in benchmarks/records/ or a .json path ({default})",
    )
    parser.add_argument("--no-record", action="store_true", help="print only")


def finish(args: argparse.Namespace, figures: dict[str, Any], started: dict[str, Any]) -> None:
    """Print ``figures`` as JSON and, unless ``--no-record``, write the record."""
    print(json.dumps(figures, indent=2, ensure_ascii=False))
    if not args.no_record:
        name = Path(args.record).stem
        write_record(name, figures, started, record_path(args.record))
