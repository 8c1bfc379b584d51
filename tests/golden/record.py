"""Record the golden logs the refactor test compares against: every scenario in diagrams/.

    python tests/golden/record.py [--repo DIR]

runs ``scripts/simulate.py`` of the checkout DIR (default: this one) for each scenario file,
shortened to ``DURATION_S``, and writes ``tests/golden/scenario_logs.json``: the SHA-256 of
each ``log.npz``, the SHA-256 of every array in it (to say which signal moved), and its
``metrics.json`` without the wall-clock keys. Record it before moving code (``--repo`` on a
worktree of the old commit), then ``tests/core/test_golden_logs.py`` checks the new code
against it. Re-record only for a change that is meant to change the physics, and say so in
the commit.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
GOLDEN = HERE / "scenario_logs.json"
DURATION_S = 2.0
#: Metrics keys that hold wall-clock figures (they differ from run to run).
WALL_CLOCK = (
    "solve_time_ms",
    "step_time_ms",
    "controller_step_ms",
    "wall_time_s",
    "real_time_factor",
)


def scenario_files(repo: Path = REPO) -> list[Path]:
    """The runnable scenario files of ``repo/diagrams`` (campaign files are not scenarios)."""
    return sorted(
        p for p in (repo / "diagrams").glob("*.yaml") if not p.name.startswith("campaign_")
    )


def digest(run_dir: Path) -> dict:
    """What the golden file keeps of one run folder."""
    data = (run_dir / "log.npz").read_bytes()
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        arrays = {n: hashlib.sha256(archive.read(n)).hexdigest()[:16] for n in archive.namelist()}
    metrics = json.loads((run_dir / "metrics.json").read_text())
    return {
        "log_sha256": hashlib.sha256(data).hexdigest(),
        "arrays": arrays,
        "metrics": {k: v for k, v in sorted(metrics.items()) if k not in WALL_CLOCK},
    }


def simulate_args(path: Path, out: Path) -> list[str]:
    """The ``simulate`` arguments of a golden run of scenario ``path`` into folder ``out``."""
    return [str(path), "--duration", str(DURATION_S), "--out", str(out), "--no-figures",
            "--no-replay", "--quiet"]  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repo", type=Path, default=REPO, help="checkout whose code to run")
    args = parser.parse_args()
    golden = {"duration_s": DURATION_S, "runs": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for path in scenario_files(args.repo):
            out = Path(tmp) / path.stem
            script = str(args.repo / "scripts" / "simulate.py")
            command = [sys.executable, script, *simulate_args(path, out)]
            subprocess.run(command, check=True, cwd=args.repo)
            golden["runs"][path.stem] = digest(out)
            print(path.stem, golden["runs"][path.stem]["log_sha256"][:16], flush=True)
    GOLDEN.write_text(json.dumps(golden, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
