"""What every figure of the package shares: made with matplotlib's ``Figure`` API, saved atomically.

Figures are :class:`matplotlib.figure.Figure` objects built directly, never through matplotlib's
global state interface, and no backend is selected: importing a plotting module leaves a
notebook's or a GUI's backend alone, a figure is freed like any other object (there is no global
figure list to close), and ``Figure.savefig`` renders PNG with Agg whatever backend is active.

Conventions, one helper each:

- a grid of axes with a shared time axis on the bottom row (:func:`figure_grid`), or a top view
  with equal scales (:func:`top_view`);
- reference (or command, or set-point) dashed and black, actual solid (:func:`plot_reference`,
  :func:`plot_actual`), bounds and surfaces dotted (:func:`mark_level`);
- the unit in brackets on every axis (:func:`axis_label`);
- a title naming the scenario (:func:`scenario_title`);
- PNG files written atomically (:func:`save_figure_atomic`, :func:`save_figures`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from tiltquad_drake.core.io import atomic_open

#: Resolution of every saved figure (dots per inch).
DPI = 110
GRID_ALPHA = 0.3
LEGEND_FONTSIZE = 8
REFERENCE_STYLE = {"color": "k", "ls": "--", "lw": 1.2}
ACTUAL_STYLE = {"ls": "-", "lw": 1.4}
LEVEL_STYLE = {"color": "r", "ls": ":", "lw": 1.0}


def axis_label(quantity: str, unit: str) -> str:
    """``"quantity [unit]"``, the axis-label form of every figure."""
    return f"{quantity} [{unit}]"


TIME_LABEL = axis_label("time", "s")


def scenario_title(scenario: str, subject: str) -> str:
    """``"scenario: subject"``, the title form of every figure of one run."""
    return f"{scenario}: {subject}"


def figure_grid(
    rows: int = 1,
    cols: int = 1,
    *,
    size: tuple[float, float] = (8.0, 4.0),
    title: str | None = None,
    sharex: bool = True,
    xlabel: str | None = TIME_LABEL,
) -> tuple[Figure, list[Axes]]:
    """A figure of ``rows`` × ``cols`` gridded axes, returned row by row.

    ``size`` is (width, height) in inches; ``title`` goes above the grid; ``xlabel`` (default
    time in s, None for none) labels the bottom row, whose x axis the others share when
    ``sharex``. The layout is matplotlib's constrained layout, so labels and title never overlap.
    """
    fig = Figure(figsize=size, layout="constrained")
    axes = list(fig.subplots(rows, cols, sharex=sharex, squeeze=False).flat)
    for ax in axes:
        ax.grid(True, alpha=GRID_ALPHA)
    if xlabel is not None:
        for ax in axes[-cols:]:
            ax.set_xlabel(xlabel)
    if title is not None:
        fig.suptitle(title)
    return fig, axes


def top_view(title: str, size: float = 7.0) -> tuple[Figure, Axes]:
    """A square figure of one gridded axes in x, y (m) with equal scales, titled ``title``."""
    fig, (ax,) = figure_grid(size=(size, size), sharex=False, xlabel=axis_label("x", "m"))
    ax.set_ylabel(axis_label("y", "m"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title)
    return fig, ax


def plot_reference(ax: Axes, x: Any, y: Any, label: str | None = "reference", **style) -> Line2D:
    """Plot a reference (or a command) dashed and black; ``style`` overrides the defaults."""
    return ax.plot(x, y, **{**REFERENCE_STYLE, "label": label, **style})[0]


def plot_actual(ax: Axes, x: Any, y: Any, label: str | None = "actual", **style) -> Line2D:
    """Plot what happened, solid, in the next colour of the cycle (``style`` overrides)."""
    return ax.plot(x, y, **{**ACTUAL_STYLE, "label": label, **style})[0]


def mark_level(
    ax: Axes, y: float, label: str | None = None, *, reference: bool = False, **style
) -> Line2D:
    """A horizontal line at ``y`` across the axes: dotted and red for a bound or a surface, or
    dashed and black like a reference when ``reference`` (a set-point); ``style`` overrides."""
    base = REFERENCE_STYLE if reference else LEVEL_STYLE
    return ax.axhline(y, **{**base, "label": label, **style})


def save_figure_atomic(fig: Figure, path: str | os.PathLike[str], **kwargs: Any) -> None:
    """Save a matplotlib figure atomically (format from the suffix of ``path``).

    A run killed mid-write leaves the previous complete file (or none), see
    :func:`tiltquad_drake.core.io.atomic_open`.
    """
    fmt = Path(path).suffix.lstrip(".") or "png"
    with atomic_open(path, "wb") as handle:
        fig.savefig(handle, format=fmt, **kwargs)


def save_figures(figures: Mapping[str, Figure], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Save each figure as ``out_dir/<file name>`` (atomically, :data:`DPI`); return the paths."""
    paths = []
    for name, fig in figures.items():
        path = Path(out_dir) / name
        save_figure_atomic(fig, path, dpi=DPI)
        paths.append(path)
    return paths
