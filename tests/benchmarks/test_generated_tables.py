"""The results tables of README.md and docs/results.md are what benchmarks/report.py renders
from the committed records, and the renderer follows its records (a changed figure changes the
table). Nothing here runs a benchmark or depends on the machine."""

from __future__ import annotations

import copy
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

REPO = Path(__file__).resolve().parents[2]


def _load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"_bench_{name}", REPO / "benchmarks" / name)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


report = _load("report.py")


def _record(figures: dict) -> dict:
    return {
        "schema": 1,
        "name": "demo",
        "command": ["python", "benchmarks/bench_demo.py", "--fast"],
        "date": "2030-01-02T03:04:05+00:00",
        "machine": {
            "cpu_model": "Test CPU 9000",
            "cores": 7,
            "load_average_before": [0.25, 0.2, 0.1],
            "load_average_after": [1.5, 0.9, 0.3],
        },
        "versions": {"python": "3.11.0"},
        "git": {"commit": "0123456789abcdef", "dirty": True, "changed_files": ["x.py"]},
        "figures": figures,
    }


def _demo_blocks() -> dict:
    def draw(records: dict) -> str:
        r = records["demo"]
        rows = [["error", report.num(report.get(r, "error_m"), 2, 100, "cm")]]
        return report.table(["figure", "value"], rows)

    return {"demo": report.Block("demo", "DEMO.md", ("demo",), draw)}


def _page(body: str) -> str:
    return (
        "# Demo\n\ntext\n\n<!-- BEGIN GENERATED: demo -->\n"
        + body
        + "<!-- END GENERATED: demo -->\n\nmore text\n"
    )


def test_the_docs_tables_are_the_records_rendered() -> None:
    records = report.load_records()
    assert report.BLOCKS, "no generated blocks registered"
    assert report.differences(report.read_files(), records) == []


def test_every_block_is_in_its_file_and_names_its_records() -> None:
    files = report.read_files()
    records = report.load_records()
    for name, spec in report.BLOCKS.items():
        body = report.blocks_in(files[spec.file])[name]
        last = body.rstrip("\n").splitlines()[-1]
        assert last.startswith("Measured: ")
        for record in spec.records:
            assert f"benchmarks/records/{record}.json" in last
            assert records[record]["machine"]["cpu_model"] in last


def test_a_changed_figure_changes_the_table() -> None:
    blocks = _demo_blocks()
    records = {"demo": _record({"error_m": 0.0123})}
    body = report.render("demo", records, blocks)
    assert "| error | 1.23 cm |" in body
    page = _page(body)
    assert report.differences({"DEMO.md": page}, records, blocks) == []

    changed = copy.deepcopy(records)
    changed["demo"]["figures"]["error_m"] = 0.0456
    assert report.differences({"DEMO.md": page}, changed, blocks) == ["DEMO.md: demo"]
    fixed = report.rewrite(page, {"demo": report.render("demo", changed, blocks)})
    assert "| error | 4.56 cm |" in fixed
    assert fixed.startswith("# Demo\n\ntext\n\n") and fixed.endswith("\n\nmore text\n")
    assert report.differences({"DEMO.md": fixed}, changed, blocks) == []


def test_the_provenance_line_comes_from_the_record() -> None:
    blocks = _demo_blocks()
    line = report.render("demo", {"demo": _record({"error_m": 0.01})}, blocks).splitlines()[-1]
    assert line == (
        "Measured: `benchmarks/records/demo.json` (`python benchmarks/bench_demo.py --fast`): "
        "2030-01-02 03:04:05 UTC, Test CPU 9000, 7 cores, load 0.25 → 1.50, "
        "commit 0123456 with uncommitted changes."
    )


def test_missing_markers_and_unknown_blocks_are_named() -> None:
    blocks = _demo_blocks()
    records = {"demo": _record({"error_m": 0.01})}
    assert report.differences({"DEMO.md": "# nothing\n"}, records, blocks) == [
        "DEMO.md: demo (markers missing)"
    ]
    stray = "<!-- BEGIN GENERATED: other -->\nx\n<!-- END GENERATED: other -->\n"
    page = _page(report.render("demo", records, blocks)) + stray
    assert report.differences({"DEMO.md": page}, records, blocks) == [
        "DEMO.md: other (no such generated block for this file)"
    ]
    with pytest.raises(KeyError, match="no record demo"):
        report.render("demo", {}, blocks)
    assert report.differences({"DEMO.md": page}, {}, blocks) == [
        "DEMO.md: demo (no record demo)",
        "DEMO.md: other (no such generated block for this file)",
    ]


def _perturbed(value: object) -> object:
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, float):
        return value * 1.37 + 0.011
    if isinstance(value, int):
        return value + 1
    if isinstance(value, dict):
        return {k: _perturbed(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_perturbed(v) for v in value]
    return value


def test_every_real_table_follows_its_figures() -> None:
    records = report.load_records()
    for name, spec in report.BLOCKS.items():
        table = report.render(name, records).rstrip("\n").splitlines()[:-1]
        changed = copy.deepcopy(records)
        for record in spec.records:
            changed[record]["figures"] = _perturbed(changed[record]["figures"])
        assert report.render(name, changed).rstrip("\n").splitlines()[:-1] != table, name


def test_number_formatting() -> None:
    assert report.num(-0.0253, 2, 100, "cm") == "\u22122.53 cm"
    assert report.num(-0.00001, 2) == "0.00"
    assert report.num(None) == "—"
    assert report.sci(-1.6e-7) == "\u22121.6e-7"
