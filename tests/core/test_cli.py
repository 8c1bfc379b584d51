"""The ``tiltquad`` command and the scripts that wrap it: same flags, one-line errors."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tiltquad_drake.core.cli import commands, main

REPO = Path(__file__).resolve().parents[2]
SIMULATE_FLAGS = ("--out", "--solver", "--input-target", "--terminal-cost", "--seed",
                  "--duration", "--quiet",
                  "--meshcat", "--no-figures", "--no-replay")  # fmt: skip
SCRIPTS = {"simulate.py": "simulate", "replay.py": "replay", "campaign.py": "campaign",
           "compare.py": "compare", "compare_illumination.py": "compare-illumination",
           "render_diagrams.py": "render-diagrams", "scenarios.py": "scenarios"}  # fmt: skip


def test_every_script_wraps_one_subcommand() -> None:
    assert set(SCRIPTS.values()) == set(commands())
    for script, command in SCRIPTS.items():
        tree = ast.parse((REPO / "scripts" / script).read_text())
        _, imported, guarded = tree.body  # the docstring, the import, the guarded call
        assert ast.get_docstring(tree), script
        assert ast.unparse(imported) == "from tiltquad_drake.core.cli import run_command", script
        # The guard: Dask's worker processes re-import the script (tests/core/test_scripts.py).
        assert isinstance(guarded, ast.If) and not guarded.orelse, script
        assert ast.unparse(guarded.test) == "__name__ == '__main__'", script
        call = f"raise SystemExit(run_command('{command}', prog='{script}'))"
        assert [ast.unparse(s) for s in guarded.body] == [call], script


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_the_script_and_the_subcommand_have_the_same_flags(script: str, capsys) -> None:
    text = subprocess.run([sys.executable, str(REPO / "scripts" / script), "--help"],
                          capture_output=True, text=True, check=True).stdout  # fmt: skip
    with pytest.raises(SystemExit) as exit_info:
        main([SCRIPTS[script], "--help"])
    assert exit_info.value.code == 0
    sub = capsys.readouterr().out
    assert set(re.findall(r"--[a-z-]+", text)) == set(re.findall(r"--[a-z-]+", sub))
    if script == "simulate.py":
        assert set(SIMULATE_FLAGS) <= set(re.findall(r"--[a-z-]+", sub))


def test_help_lists_every_command_with_one_line(capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:  # a subcommand's --help exits itself
        main(["scenarios", "--help"])
    assert exit_info.value.code == 0
    capsys.readouterr()
    assert main(["--help"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "usage: tiltquad COMMAND [ARGS]" and "commands:" in lines
    listed = [line.split(maxsplit=1) for line in lines if line.startswith("  ")]
    assert [name for name, _ in listed] == sorted(commands()) == sorted(SCRIPTS.values())
    for name, summary in listed:
        assert summary == commands()[name].summary and len(f"  {name}  {summary}") <= 100


def test_scenarios_lists_every_shipped_file_once_with_its_vehicle(capsys) -> None:
    assert main(["scenarios"]) == 0
    text = capsys.readouterr().out
    scenarios, campaigns = text.split("\n\n")
    assert scenarios.startswith("scenarios in ") and campaigns.startswith("campaigns in ")
    shipped = {p.stem: p for p in (REPO / "diagrams").glob("*.yaml")}
    seen = {}
    for block, campaign in ((scenarios, False), (campaigns, True)):
        for line in block.splitlines()[1:]:
            assert line.startswith("  ") and len(line) <= 100, line
            name, kind, description = line.split(maxsplit=2)
            assert name not in seen and len(description) > 10, line
            seen[name] = (kind, campaign)
    assert sorted(seen) == sorted(shipped)
    for name, (kind, campaign) in seen.items():
        raw = yaml.safe_load(shipped[name].read_text())
        assert campaign == ("campaign" in raw)
        if campaign:  # the campaign's base scenario file, beside it
            raw = yaml.safe_load((REPO / "diagrams" / raw["scenario"]).read_text())
        assert kind in raw and kind in ("tilt", "illumination"), name
    assert seen["tilt_nominal"] == ("tilt", False)
    assert "  campaign_illumination " in campaigns and "illumination  " in campaigns


def test_no_command_or_a_bad_one_is_one_line_and_exit_2(capsys) -> None:
    assert main([]) == 2 and "usage: tiltquad" in capsys.readouterr().out
    assert main(["fly"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "command must be one of" in err and "'fly'" in err


def test_a_shipped_scenario_is_found_by_name_and_a_wrong_name_lists_them(tmp_path, capsys) -> None:
    assert main(["simulate", "nowhere", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "tilt_nominal" in err and "illumination_curved" in err
    out = tmp_path / "o"
    argv = ["simulate", "tilt_open_loop", "--duration", "0.2", "--out", str(out), "--quiet",
            "--no-figures", "--no-replay"]  # fmt: skip
    assert main(argv) == 0 and (out / "log.npz").is_file()
