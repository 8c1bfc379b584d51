"""Regenerate the Graphviz files diagrams/*.dot: `tiltquad render-diagrams [NAME ...]`."""

from tiltquad_drake.core.cli import run_command

raise SystemExit(run_command("render-diagrams", prog="render_diagrams.py"))
