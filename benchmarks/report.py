#!/usr/bin/env python3
"""Render the results tables of docs/results.md and the README from ``benchmarks/records/``.

A generated table sits between ``<!-- BEGIN GENERATED: NAME -->`` and
``<!-- END GENERATED: NAME -->``, and ends with one line naming its records and where and when
they were measured, read from the records: a figure in those tables is never typed by hand.

    python benchmarks/report.py          # rewrite every block in place
    python benchmarks/report.py --check  # exit 1 naming each block that differs
    python benchmarks/report.py --print NAME
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
RECORDS = REPO / "benchmarks" / "records"
MINUS = "\u2212"
#: A block; an indented one (inside a list item) has its body indented as its markers.
BLOCK_RE = re.compile(
    r"^(?P<indent> *)<!-- BEGIN GENERATED: (?P<name>[\w.-]+) -->\n(?P<body>.*?)"
    r"^(?P=indent)<!-- END GENERATED: (?P=name) -->",
    re.DOTALL | re.MULTILINE,
)

Records = dict[str, dict[str, Any]]


# ---------------------------------------------------------------------------------------------
# Formatting


def num(value: float | None, digits: int = 2, scale: float = 1.0, unit: str = "") -> str:
    """``value * scale`` with ``digits`` decimals and a typographic minus; "—" for None."""
    if value is None:
        return "—"
    text = f"{value * scale:.{digits}f}".replace("-", MINUS)
    if text.lstrip(MINUS).strip("0.") == "":  # -0.00 → 0.00
        text = text.lstrip(MINUS)
    return f"{text} {unit}" if unit else text


def sci(value: float | None, digits: int = 1) -> str:
    """``value`` as 1.6e-7 (typographic minus in the mantissa only); "—" for None."""
    if value is None:
        return "—"
    mantissa, exponent = f"{value:.{digits}e}".split("e")
    return f"{mantissa.replace('-', MINUS)}e{int(exponent)}"


def yes(value: Any) -> str:
    """yes / no / — for a boolean figure."""
    return "—" if value is None else ("yes" if value else "no")


def table(header: Iterable[str], rows: Iterable[Iterable[str]], align: str | None = None) -> str:
    """A markdown table; ``align`` is one character per column, "l" or "r"."""
    header = list(header)
    marks = ["---:" if a == "r" else "---" for a in (align or "l" * len(header))]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(marks) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def get(record: dict[str, Any], dotted: str) -> Any:
    """A figure of ``record`` by dotted path below ``figures`` (None where missing)."""
    value: Any = record["figures"]
    for part in dotted.split("."):
        if not isinstance(value, dict) or part not in value:
            return None
        value = value[part]
    return value


def provenance(names: Iterable[str], records: Records) -> str:
    """One line per block: each record's file, command, date, CPU, cores, load and commit."""
    parts = []
    for name in names:
        r = records[name]
        m, g = r["machine"], r["git"]
        date = r["date"].replace("T", " ").replace("+00:00", " UTC")
        load = f"load {m['load_average_before'][0]:.2f} → {m['load_average_after'][0]:.2f}"
        code = f"commit {(g.get('commit') or '?')[:7]}"
        if g.get("dirty"):
            code += " with uncommitted changes"
        parts.append(
            f"`benchmarks/records/{name}.json` (`{' '.join(r['command'])}`): {date}, "
            f"{m['cpu_model']}, {m['cores']} cores, {load}, {code}"
        )
    return "Measured: " + "; ".join(parts) + "."


# ---------------------------------------------------------------------------------------------
# Blocks


@dataclass(frozen=True)
class Block:
    """A generated table: where it sits, the records it reads, how it is drawn."""

    name: str
    file: str  # relative to the repository
    records: tuple[str, ...]
    draw: Callable[[Records], str]


BLOCKS: dict[str, Block] = {}


def block(name: str, file: str, *records: str) -> Callable[[Callable[[Records], str]], Any]:
    """Register the decorated function as the drawing of block ``name``."""

    def register(draw: Callable[[Records], str]) -> Callable[[Records], str]:
        BLOCKS[name] = Block(name, file, records, draw)
        return draw

    return register


RESULTS = "docs/results.md"
README = "README.md"
#: The files whose generated blocks are checked.
FILES = (README, RESULTS)


def cm(value_m: float | None, unit: bool = False) -> str:
    """A distance in cm: two decimals below 1 cm, one above (how results.md reads them)."""
    if value_m is None:
        return "—"
    return num(value_m, 2 if abs(value_m) < 0.01 else 1, 100, "cm" if unit else "")


def mm(value_m: float | None) -> str:
    """A distance in mm: two decimals below 10 mm, one above."""
    if value_m is None:
        return "—"
    return num(value_m, 2 if abs(value_m) < 0.001 else 1, 1000, "mm")


def run(records: Records, record: str, label: str) -> dict[str, Any]:
    """One run of a ``bench_scenarios.py`` record: its ``metrics`` and ``log`` figures."""
    return records[record]["figures"]["runs"][label]


def with_without(records: Records, record: str, scenario: str, cell: Callable) -> str:
    """``cell`` of the run with P, and in brackets of the run without P."""
    a = cell(run(records, record, f"{scenario}/P"))
    b = cell(run(records, record, f"{scenario}/no_P"))
    return f"{a} ({b})"


REPORT_SCENARIOS = ("tilt_nominal", "tilt_wind", "tilt_noise")


def _force_xy(r: dict[str, Any]) -> str:
    fx, fy = r["metrics"]["body_force_final"][:2]
    return f"{num(fx, 2)}, {num(fy, 2)}"


def _away(r: dict[str, Any]) -> str:
    return cm(r["log"]["away_from_rows_1s"]["position_error_max_m"])


#: (label, cell of one run, unit, what the report gives)
REPORT_ROWS: tuple[tuple[str, Callable[[dict[str, Any]], str], str, str], ...] = (
    ("completed, no collision", lambda r: yes(r["metrics"]["completed"]
                                              and not r["metrics"]["collision"]), "", "—"),
    ("minimum cylinder clearance", lambda r: num(r["metrics"]["min_clearance"], 1, 100), " cm",
     "—"),
    ("position error at 20 s", lambda r: cm(r["metrics"]["position_error_at_20s"]), " cm",
     "≈ 8 cm nominal"),
    ("peak position error after 1 s (over the sill)",
     lambda r: cm(r["metrics"]["position_error_max_after_1s"]), " cm", "wind: 10 cm"),
    ("peak after 1 s away from the obstacle rows", _away, " cm", "wind: 10 cm"),
    ("position error at 25 s", lambda r: cm(r["metrics"]["position_error_final"]), " cm",
     "wind ≈ 8 cm; Gaussian ≈ 4 cm"),
    ("position error RMS", lambda r: cm(r["metrics"]["position_error_rms"]), " cm", "—"),
    ("orientation error at 25 s", lambda r: sci(r["metrics"]["orientation_error_final"]), " rad",
     "0.004 / 0.002 / 0.004 rad"),
    ("body force x, y at the end", _force_xy, " N", "wind: −2.5 N"),
)  # fmt: skip


@block("report-scenarios", RESULTS, "scenarios_report")
def _report_scenarios(records: Records) -> str:
    rows = [
        [label]
        + [with_without(records, "scenarios_report", s, cell) + unit for s in REPORT_SCENARIOS]
        + [report]
        for label, cell, unit, report in REPORT_ROWS
    ]
    header = ["metric: with P (without P)", "nominal", "constant wind", "Gaussian wind"]
    return table([*header, "the report"], rows)


@block("readme-results", README, "scenarios_report")
def _readme_results(records: Records) -> str:
    cells = {label: cell for label, cell, _, _ in REPORT_ROWS}
    readme = (  # (README label, results.md row, unit, what the report gives)
        ("min clearance (reference cylinder, margin 3 cm)", "minimum cylinder clearance", " cm",
         "—"),
        ("position error at 20 s", "position error at 20 s", " cm", "≈ 8 cm nominal"),
        ("peak error after 1 s, away from the obstacle rows",
         "peak after 1 s away from the obstacle rows", " cm", "wind: 10 cm"),
        ("peak error after 1 s, over the sill", "peak position error after 1 s (over the sill)",
         " cm", "—"),
        ("position error at 25 s", "position error at 25 s", " cm",
         "wind ≈ 8 cm, Gaussian ≈ 4 cm"),
        ("body force x, y at the end", "body force x, y at the end", " N", "wind: −2.5 N"),
    )  # fmt: skip
    rows = [
        [label]
        + [
            with_without(records, "scenarios_report", s, cells[row]) + unit
            for s in REPORT_SCENARIOS
        ]
        + [report]
        for label, row, unit, report in readme
    ]
    header = "tilting quadrotor (`tiltquad compare --solver rti`): with P (without P)"
    return table([header, "nominal", "constant wind", "Gaussian wind", "report"], rows)


@block("rows-off-difference", RESULTS, "scenarios_report")
def _rows_off(records: Records) -> str:
    comparisons = records["scenarios_report"]["figures"]["comparisons"]
    delays = ("1", "2", "3", "3.5", "4")

    def worst(variant: str, key: str, d: str) -> str:
        values = [comparisons[f"{s}/{variant}"]["after_last_binding"][d][key]
                  for s in REPORT_SCENARIOS]  # fmt: skip
        return mm(max(values))

    rows = [
        [label] + [worst(variant, key, d) for d in delays]
        for label, variant, key in (
            ("positions apart, with P", "P", "apart_max_m"),
            ("tracking errors apart, with P", "P", "tracking_errors_apart_max_m"),
            ("positions apart, without P", "no_P", "apart_max_m"),
            ("tracking errors apart, without P", "no_P", "tracking_errors_apart_max_m"),
        )
    ]
    header = ["largest over the three scenarios, at least this long after a binding row"]
    return table(header + [f"{d} s" for d in delays], rows)


def _intervals(spans: list[list[float]]) -> str:
    return ", ".join(f"{round(a, 3):g}–{round(b, 3):g}" for a, b in spans) or "none"


@block("report-rows", RESULTS, "scenarios_report")
def _report_rows(records: Records) -> str:
    names = {"tilt_nominal": "nominal", "tilt_wind": "constant wind", "tilt_noise": "Gaussian wind"}
    rows = []
    for scenario in REPORT_SCENARIOS:
        for variant, label in (("P", "with P"), ("no_P", "without P")):
            log = run(records, "scenarios_report", f"{scenario}/{variant}")["log"]
            away = log["away_from_rows_1s"]
            dx, dy, dz = log["position_offset_at_8_5s_m"]
            rows.append([
                f"{names[scenario]}, {label}",
                _intervals(log["binding_intervals_s"]),
                num(away["fraction_left_out"], 1, 100, "%"),
                f"{cm(away['position_error_max_m'])} cm at {away['peak_time_s']:.2f} s",
                cm(log["away_from_rows_0.5s"]["position_error_max_m"], True),
                cm(log["away_from_rows_2s"]["position_error_max_m"], True),
                f"{cm(dy)}, {cm(dz)} cm",
            ])  # fmt: skip
    header = ["run", "rows bind (s)", "left out", "peak away from the rows",
              "… leaving out 0.5 s after", "… 2 s after",
              "y, z off the reference at 8.5 s"]  # fmt: skip
    return table(header, rows)


@block("rows-off-without-p", RESULTS, "scenarios_report")
def _rows_off_without_p(records: Records) -> str:
    comparisons = records["scenarios_report"]["figures"]["comparisons"]
    times = ("9.5", "11", "15.7", "20", "25")
    rows = []
    for label, key in (
        ("nominal, without P", "tilt_nominal/no_P"),
        ("constant wind, without P", "tilt_wind/no_P"),
        ("Gaussian wind, without P", "tilt_noise/no_P"),
        ("constant wind, N = 20, without P", "tilt_wind/N20_no_P"),
        ("constant wind, with P", "tilt_wind/P"),
    ):
        c = comparisons[key]
        rows.append(
            [label, _intervals([[c["first_binding_s"], c["last_binding_s"]]])]
            + [mm(c["apart_at_m"].get(t)) for t in times]
            + [mm(c["tracking_errors_apart_at_m"].get("20"))]
        )
    header = ["run", "first and last binding row (s)"] + [f"apart at {t} s" for t in times]
    return table([*header, "tracking errors apart at 20 s"], rows)


def _collision(m: dict[str, Any]) -> str:
    if not m["collision"]:
        return "none"
    return f"{m['collision_obstacle']} at {m['collision_time']:.2f} s"


@block("own-path", RESULTS, "scenarios_paths")
def _own_path(records: Records) -> str:
    rows = []
    for label, key in (
        ("`tilt_seed_path` (reference cylinder)", "tilt_seed_path"),
        ("`tilt_seed_path`, `safety.vehicle_shape: physical`", "tilt_seed_path/physical"),
        ("`tilt_clearance_path`", "tilt_clearance_path"),
        ("`tilt_clearance_path`, constant wind", "tilt_clearance_path/constant_wind"),
    ):
        r = run(records, "scenarios_paths", key)
        m = r["metrics"]
        tip = num(m["min_tip_clearance"], 3, unit="m")
        rows.append([
            label, m["vehicle_shape"], r["solver"] or "snopt (the file's)", _collision(m),
            num(m["min_clearance"], 3, unit="m"),
            f"{tip} at {r['log']['min_tip_clearance_time_s']:.2f} s",
        ])  # fmt: skip
    header = ["run (obstacle rows off)", "shape", "back end", "collision", "min clearance",
              "min tip clearance (l + ρ = 0.59 m)"]  # fmt: skip
    return table(header, rows)


@block("edited-path", RESULTS, "scenarios_paths")
def _edited_path(records: Records) -> str:
    rows = []
    for label, key in (
        ("nominal", "tilt_clearance_path"),
        ("nominal, zero input target", "tilt_clearance_path/nominal/zero_target"),
        ("constant wind", "tilt_clearance_path/constant_wind"),
        ("constant wind, zero input target", "tilt_clearance_path/constant_wind/zero_target"),
        ("Gaussian wind, zero input target", "tilt_clearance_path/gaussian_wind/zero_target"),
        ("nominal, ground and ceiling effects off", "tilt_clearance_path/aero_off"),
    ):
        r = run(records, "scenarios_paths", key)
        m, log = r["metrics"], r["log"]
        fx, fy = m["body_force_final"][:2]
        rows.append([
            label, cm(m["position_error_at_20s"], True),
            cm(m["position_error_max_after_1s"], True), cm(m["position_error_final"], True),
            cm(m["position_error_rms"], True), f"{num(fx, 2)}, {num(fy, 2)} N",
            cm(log["z_offset_max_2_5_4_5s_m"], True), cm(log["z_offset_max_13_16s_m"], True),
        ])  # fmt: skip
    header = ["`tilt_clearance_path`, `rti`", "error at 20 s", "peak after 1 s", "error at 25 s",
              "RMS", "body force x, y at the end", "above the reference, 2.5–4.5 s (floor)",
              "… 13–16 s (ceiling)"]  # fmt: skip
    return table(header, rows)


@block("rotor-layout", RESULTS, "scenarios_paths")
def _rotor_layout(records: Records) -> str:
    layout = records["scenarios_paths"]["figures"]["comparisons"]["layout"]
    rows = []
    for name in ("tilt_nominal", "tilt_wind", "tilt_clearance_path"):
        c = layout[f"layout/{name}"]
        rows.append([
            f"`{name}`", sci(c["positions_apart_max_m"]) + " m",
            sci(c["wrench_rotors_apart_max"]) + " N, N·m", num(c["cos_alpha_apart_max"], 3),
            num(c["sin_alpha_rotors_2_4_sign_flipped_fraction"], 0, 100, "%"),
        ])  # fmt: skip
    header = ["scenario, `rti`: printed against rigid", "positions apart (max)",
              "rotor wrench apart (max)", "cos α_i apart (max)",
              "samples where sin α_2, sin α_4 change sign"]  # fmt: skip
    return table(header, rows)


def _pair(records: Records, record: str, labels: tuple[str, str], cell: Callable) -> str:
    """``cell`` of two runs as "a / b"."""
    return " / ".join(cell(run(records, record, label)) for label in labels)


def _step_ms(r: dict[str, Any]) -> str:
    step = r["metrics"]["controller_step_ms"]
    return f"{step['median']:.2f} / {step['p95']:.2f} ms"


OBSTACLE_ROWS = (  # (label, scenario, variant suffix)
    ("`tilt_nominal` (reference)", "tilt_nominal", ""),
    ("`tilt_wind` (reference)", "tilt_wind", ""),
    ("`tilt_noise` (reference)", "tilt_noise", ""),
    ("`tilt_physical` (physical)", "tilt_physical", ""),
    ("`tilt_physical_wind` (physical, observer)", "tilt_physical_wind", ""),
    ("`tilt_physical_long_horizon` (physical, N = 20, no P)", "tilt_physical_long_horizon", ""),
    ("`tilt_physical`, no P", "tilt_physical", "/no_P"),
    ("`tilt_physical_wind`, no P", "tilt_physical_wind", "/no_P"),
)


@block("obstacle-aware", RESULTS, "scenarios_obstacles")
def _obstacle_aware(records: Records) -> str:
    rec = "scenarios_obstacles"
    rows = []
    for label, scenario, variant in OBSTACLE_ROWS:
        pair = (f"{scenario}/rti{variant}", f"{scenario}/snopt{variant}")
        m = [run(records, rec, k)["metrics"] for k in pair]
        rows.append([
            label,
            " / ".join(yes(x["completed"] and not x["collision"]) for x in m),
            " / ".join(num(x["min_clearance"], 2, 100) for x in m) + " cm",
            " / ".join(f"{x['obstacle_slack_steps']} ({x['obstacle_slack_steps_after_1s']})"
                       for x in m),
            " / ".join(str(x["obstacle_binding_steps"]) for x in m),
            " / ".join(cm(x["position_error_at_20s"]) for x in m) + " cm",
            " / ".join(num(x["position_error_max_after_1s"], 1, 100) for x in m) + " cm",
            _pair(records, rec, pair, _away) + " cm",
            "; ".join(_step_ms(run(records, rec, k)) for k in pair),
        ])  # fmt: skip
    header = ["scenario (shape): `rti` / `snopt`", "completed, no collision", "min clearance",
              "slack steps (after 1 s)", "binding steps", "error at 20 s", "peak after 1 s",
              "… away from the rows", "step median / p95"]  # fmt: skip
    return table(header, rows)


def _vector(values: list[float] | None, digits: int = 2) -> str:
    if values is None:
        return "—"
    return "[" + ", ".join(num(v, digits) for v in values) + "]"


@block("observer", RESULTS, "scenarios_observer")
def _observer(records: Records) -> str:
    rows = []
    for case, label in (
        ("heavier", "plant 20 % heavier (`tilt.mismatch.mass_scale: 1.2`)"),
        ("wind", "constant wind [2.5, 2.5, 0] N (`tilt_wind_observer`)"),
        ("nominal", "nominal"),
    ):
        for state in ("off", "on"):
            r = run(records, "scenarios_observer", f"{case}/{state}")
            m = r["metrics"]
            rows.append([
                label, state, yes(m["completed"]), _collision(m),
                cm(m["position_error_at_20s"], True), cm(m["position_error_rms"], True),
                _vector(r["log"].get("disturbance_estimate_final_n")) + " N"
                if "disturbance_estimate_final_n" in r["log"] else "—",
            ])  # fmt: skip
    header = ["`tilt_clearance_path`-based case, `rti`", "observer", "completed", "collision",
              "error at 20 s", "RMS", "d̂ over the last second"]  # fmt: skip
    return table(header, rows)


# ---------------------------------------------------------------------------------------------
# Rendering and rewriting


def load_records(directory: Path = RECORDS) -> Records:
    """Every ``NAME.json`` of ``directory`` by NAME."""
    return {p.stem: json.loads(p.read_text()) for p in sorted(directory.glob("*.json"))}


def render(name: str, records: Records, blocks: dict[str, Block] | None = None) -> str:
    """The body of block ``name``: its table, a blank line, its provenance line."""
    spec = (BLOCKS if blocks is None else blocks)[name]
    missing = [r for r in spec.records if r not in records]
    if missing:
        raise KeyError(f"block {name!r}: no record {', '.join(missing)} in benchmarks/records/")
    return spec.draw(records).rstrip("\n") + "\n\n" + provenance(spec.records, records) + "\n"


def _dedent(body: str, indent: str) -> str:
    return "".join(
        line[len(indent) :] if line.startswith(indent) else line
        for line in body.splitlines(keepends=True)
    )


def _indent(body: str, indent: str) -> str:
    return "".join(
        indent + line if line.strip() else line for line in body.splitlines(keepends=True)
    )


def blocks_in(text: str) -> dict[str, str]:
    """The body of every generated block in ``text``, by name (indentation removed)."""
    return {m["name"]: _dedent(m["body"], m["indent"]) for m in BLOCK_RE.finditer(text)}


def rewrite(text: str, bodies: dict[str, str]) -> str:
    """``text`` with the body of each block named in ``bodies`` replaced."""

    def replace(m: re.Match[str]) -> str:
        name, indent = m["name"], m["indent"]
        body = _indent(bodies[name], indent) if name in bodies else m["body"]
        begin, end = f"<!-- BEGIN GENERATED: {name} -->", f"<!-- END GENERATED: {name} -->"
        return f"{indent}{begin}\n{body}{indent}{end}"

    return BLOCK_RE.sub(replace, text)


def differences(
    files: dict[str, str], records: Records, blocks: dict[str, Block] | None = None
) -> list[str]:
    """``file: block`` for each block that differs from its rendering, is missing from its
    file or has no drawing; empty when everything matches."""
    blocks = BLOCKS if blocks is None else blocks
    out = []
    for file, text in files.items():
        for name, body in blocks_in(text).items():
            if name not in blocks or blocks[name].file != file:
                out.append(f"{file}: {name} (no such generated block for this file)")
            elif body != render(name, records, blocks):
                out.append(f"{file}: {name}")
    for spec in blocks.values():
        if spec.name not in blocks_in(files.get(spec.file, "")):
            out.append(f"{spec.file}: {spec.name} (markers missing)")
    return out


def read_files(repo: Path = REPO) -> dict[str, str]:
    """The text of every file that holds generated blocks."""
    return {f: (repo / f).read_text() for f in FILES}


def _write_atomic(path: Path, text: str) -> None:
    """Others edit these files too: never leave one half written."""
    tmp = path.with_name(f".{path.name}.report-tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a block differs")
    parser.add_argument("--print", dest="show", metavar="NAME", help="print one block's body")
    args = parser.parse_args(argv)
    records = load_records()
    if args.show:
        sys.stdout.write(render(args.show, records))
        return 0
    files = read_files()
    if args.check:
        diff = differences(files, records)
        for line in diff:
            print(f"differs: {line}", file=sys.stderr)
        return 1 if diff else 0
    for file, text in files.items():
        found = blocks_in(text)
        bodies = {n: render(n, records) for n in found if n in BLOCKS}
        new = rewrite(text, bodies)
        if new != text:
            _write_atomic(REPO / file, new)
            print(f"rewrote {file}: {', '.join(n for n in bodies if bodies[n] != found[n])}")
    missing = [d for d in differences(read_files(), records) if "missing" in d]
    for line in missing:
        print(f"not written: {line}", file=sys.stderr)
    return 1 if missing else 0


if __name__ == "__main__":
    raise SystemExit(main())
