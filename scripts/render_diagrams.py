"""Regenerate the Graphviz files diagrams/*.dot: `tiltquad render-diagrams [NAME ...]`."""

from tiltquad_drake.core.cli import run_command

if __name__ == "__main__":  # not when Dask's spawned workers re-import this file
    raise SystemExit(run_command("render-diagrams", prog="render_diagrams.py"))
