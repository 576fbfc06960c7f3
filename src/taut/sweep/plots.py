"""Figures of a sweep's table: heat maps and quantile bands of one figure over two axes, as PNG.

A **heat map** shows, for every square of two axes, a statistic (min, max,
mean, median, sum) of the figure over the completed cells in it (the other
axes: seeds, samples); a square with failed cells is marked with their count.
**Quantile bands** show, along the first axis, the median (or any middle
quantile) of the figure and a band between two outer quantiles, one band per
value of the second axis.  An axis with more than :data:`MAX_LEVELS`
distinct numbers (a random sample) is cut into ``bins`` equal-width bins.

A figure is a column of the table, or a list figure of ``summary.json``
(``tension_min``, ``psi_b_range_deg``: the columns ``name[0]``, ``name[1]``,
...) reduced to one number per cell by ``reduce`` (``min``, ``max``, ``absmax``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from taut.atomic import save_figure
from taut.errors import ConfigError
from taut.figures import legend_outside, new_figure
from taut.quantities import label, quantity, reduced_label
from taut.sweep.run import COMPLETED
from taut.sweep.spec import PlotSpec, SweepFile

if TYPE_CHECKING:
    import pyarrow as pa

#: Distinct values of an axis shown one by one; more are binned.
MAX_LEVELS = 24


def figure_values(table: pa.Table, plot: PlotSpec) -> np.ndarray:
    """One number per row of ``table``: the column ``plot.figure``, or its list columns reduced.

    Parameters
    ----------
    table : pyarrow.Table
        The sweep's table.
    plot : PlotSpec
        The plot's settings.

    Returns
    -------
    ndarray

    Raises
    ------
    ConfigError
        No such column (naming the figure and the columns there are), or a list figure without ``reduce``.
    """
    names = table.column_names
    parts = sorted((name for name in names if re.fullmatch(re.escape(plot.figure) + r"\[\d+\]", name)),
                   key=lambda name: int(name.rsplit("[", 1)[1][:-1]))
    if plot.figure in names and plot.reduce is None:
        return _numbers(table, plot.figure)
    if parts and plot.reduce is not None:
        stacked = np.stack([_numbers(table, name) for name in parts], axis=1)
        with np.errstate(invalid="ignore"):
            if plot.reduce == "min":
                return np.min(stacked, axis=1)
            if plot.reduce == "max":
                return np.max(stacked, axis=1)
            return np.max(np.abs(stacked), axis=1)
    if parts:
        raise ConfigError(f"plots: figure {plot.figure!r} is a list ({', '.join(parts)}): give reduce = "
                          "\"min\", \"max\" or \"absmax\"")
    scalars = [name for name in names if "[" not in name]
    raise ConfigError(f"plots: no figure {plot.figure!r}{' to reduce' if plot.reduce else ''} in the table "
                      f"(columns: {', '.join(scalars[:40])}{', ...' if len(scalars) > 40 else ''})")


def _numbers(table: pa.Table, name: str) -> np.ndarray:
    values = table.column(name).to_pylist()
    return np.array([math.nan if v is None or isinstance(v, str) else float(v) for v in values], dtype=float)


def _levels(values: list[Any], bins: int) -> tuple[np.ndarray, list[str]]:
    """Each row's level index along an axis and the level labels (sorted numbers, or bins, or text)."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        numbers = np.array(values, dtype=float)
        distinct = np.unique(numbers)
        if len(distinct) <= MAX_LEVELS:
            return np.searchsorted(distinct, numbers), [f"{v:g}" for v in distinct]
        edges = np.linspace(distinct[0], distinct[-1], bins + 1)
        index = np.clip(np.searchsorted(edges, numbers, side="right") - 1, 0, bins - 1)
        centres = 0.5 * (edges[:-1] + edges[1:])
        return index, [f"{centre:.3g}" for centre in centres]
    labels = list(dict.fromkeys(str(v) for v in values))
    return np.array([labels.index(str(v)) for v in values]), labels


_STATISTICS: dict[str, Callable[[np.ndarray], Any]] = {"min": np.min, "max": np.max, "mean": np.mean,
                                                       "median": np.median, "sum": np.sum}


def _statistic(values: np.ndarray, name: str) -> float:
    return float(_STATISTICS[name](values)) if values.size else math.nan


def _level_label(key: str, level: str) -> str:
    """A legend entry for one level of an axis: "$T_{p}$ = 5 s"."""
    q = quantity(key)
    name = label(key, words=False).rsplit(" (", 1)[0] if q.symbol else (q.name if q.known else key)
    return f"{name} = {level}" + (f" {q.shown_unit}" if q.shown_unit else "")


def file_name(plot: PlotSpec) -> str:
    """The PNG's name: the plot's ``file``, or one made of its kind, figure and axes.

    Parameters
    ----------
    plot : PlotSpec
        The plot's settings.

    Returns
    -------
    str
    """
    if plot.file:
        return plot.file if plot.file.endswith(".png") else f"{plot.file}.png"
    stem = "-".join([plot.kind, plot.figure, *([plot.reduce] if plot.reduce else []), plot.x, plot.y])
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", stem) + ".png"


def heatmap_grid(table: pa.Table, plot: PlotSpec) -> tuple[list[str], list[str], np.ndarray, np.ndarray]:
    """The numbers of a heat map: x labels, y labels, the statistic per square (NaN without a completed
    cell; rows y, columns x) and the count of failed cells per square.

    Parameters
    ----------
    table, plot
        As for :func:`figure_values`.

    Raises
    ------
    ConfigError
        As :func:`figure_values`.
    """
    values = figure_values(table, plot)
    completed = np.array([s == COMPLETED for s in table.column("status").to_pylist()], dtype=bool)
    x_index, x_labels = _levels(table.column(plot.x).to_pylist(), plot.bins)
    y_index, y_labels = _levels(table.column(plot.y).to_pylist(), plot.bins)
    grid = np.full((len(y_labels), len(x_labels)), math.nan)
    failed = np.zeros(grid.shape, dtype=int)
    for i in range(len(y_labels)):
        for j in range(len(x_labels)):
            square = (y_index == i) & (x_index == j)
            good = values[square & completed]
            grid[i, j] = _statistic(good[np.isfinite(good)], plot.statistic)
            failed[i, j] = int(np.count_nonzero(square & ~completed))
    return x_labels, y_labels, grid, failed


def heatmap(table: pa.Table, plot: PlotSpec, path: Path) -> Path:
    """A heat map of ``plot.statistic`` of the figure over the completed cells of each (x, y) square.

    Parameters
    ----------
    table, plot
        As for :func:`figure_values`.
    path : Path
        The PNG file to write.

    Returns
    -------
    Path
    """
    x_labels, y_labels, grid, failed = heatmap_grid(table, plot)
    grid = quantity(plot.figure).shown(grid)
    figure = new_figure(2.5 + 0.9 * max(4, len(x_labels)), 1.4 + 0.6 * max(4, len(y_labels)))
    axes = figure.add_subplot()
    image = axes.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap="viridis")
    figure.colorbar(image, ax=axes, label=reduced_label(plot.figure, plot.reduce))
    axes.set_xticks(range(len(x_labels)), x_labels)
    axes.set_yticks(range(len(y_labels)), y_labels)
    axes.set_xlabel(label(plot.x))
    axes.set_ylabel(label(plot.y))
    finite = grid[np.isfinite(grid)]
    middle = 0.5 * (finite.min() + finite.max()) if finite.size else 0.0
    if len(x_labels) * len(y_labels) <= 200:
        for i in range(len(y_labels)):
            for j in range(len(x_labels)):
                text = "" if math.isnan(grid[i, j]) else f"{grid[i, j]:.3g}"
                if failed[i, j]:
                    text += f"\n{failed[i, j]} failed"
                axes.text(j, i, text, ha="center", va="center", fontsize=8,
                          color="black" if grid[i, j] > middle else "white")
    axes.set_title(f"each square: the {plot.statistic} over its completed cells", fontsize=9)
    return save_figure(figure, path, dpi=120)


def quantile_bands(table: pa.Table, plot: PlotSpec, path: Path) -> Path:
    """Along ``plot.x``: the middle quantile of the figure and a band between the outer two, one per y value.

    Parameters
    ----------
    table, plot, path
        As for :func:`heatmap`.

    Returns
    -------
    Path
    """
    values = quantity(plot.figure).shown(figure_values(table, plot))
    completed = np.array([s == COMPLETED for s in table.column("status").to_pylist()])
    x_values = table.column(plot.x).to_pylist()
    x_index, x_labels = _levels(x_values, plot.bins)
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in x_values)
    positions = np.array([float(label) for label in x_labels]) if numeric else np.arange(len(x_labels))
    y_index, y_labels = _levels(table.column(plot.y).to_pylist(), plot.bins)
    low, mid, high = plot.quantiles
    figure = new_figure(8.5, 4.5)
    axes = figure.add_subplot()
    for i, level in enumerate(y_labels):
        bands = []
        for j in range(len(x_labels)):
            good = values[(y_index == i) & (x_index == j) & completed]
            good = good[np.isfinite(good)]
            bands.append(np.quantile(good, [low, mid, high]) if good.size else [math.nan] * 3)
        band = np.array(bands)
        line, = axes.plot(positions, band[:, 1], marker="o", label=_level_label(plot.y, level))
        axes.fill_between(positions, band[:, 0], band[:, 2], color=line.get_color(), alpha=0.2)
    if not numeric:
        axes.set_xticks(positions, x_labels)
    axes.set_xlabel(label(plot.x))
    axes.set_ylabel(reduced_label(plot.figure, plot.reduce))
    axes.set_title(f"line: quantile {mid:g}, band: quantiles {low:g} to {high:g} of the completed cells", fontsize=9)
    axes.grid(alpha=0.3)
    legend_outside(axes)
    return save_figure(figure, path, dpi=120)


def plot_sweep(table: pa.Table, sweep: SweepFile, folder: Path) -> list[Path]:
    """Every figure the sweep file asks for, written to ``folder``.

    Parameters
    ----------
    table : pyarrow.Table
        The sweep's table (:func:`figure_values`).
    sweep : SweepFile
        The sweep file (its ``plots``).
    folder : Path
        Where to write them.

    Returns
    -------
    list of Path

    Raises
    ------
    ConfigError
        A plot names a figure the table does not have (naming it and the plot's number).
    """
    written = []
    for number, plot in enumerate(sweep.plots):
        try:
            draw = heatmap if plot.kind == "heatmap" else quantile_bands
            written.append(draw(table, plot, folder / file_name(plot)))
        except ConfigError as error:
            raise ConfigError(f"{sweep.source}: plots[{number}]: {str(error).removeprefix('plots: ')}") from None
    return written
