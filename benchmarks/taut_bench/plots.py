"""PNG plots of a results dict: time per back-end per set, time vs accuracy, success rate, scaling.

Axis labels and colour bars come from :mod:`taut.quantities` (times are stored in µs in the results and
shown in µs), legends sit beside the axes (:func:`taut.figures.legend_outside`), where they cover no bar
or point.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from taut.atomic import save_figure
from taut.figures import legend_outside, new_figure
from taut.quantities import label, quantity
from taut_bench.summary import run_label

#: The results' times are µs; the table's time per call is in s, shown in µs.
_US = 1e-6


def _cold_runs(results: dict[str, Any]) -> list[dict[str, Any]]:
    return [run for run in results["runs"] if run["mode"] == "cold"]


def _shown_time(time_us: Any) -> Any:
    return quantity("time_per_call").shown(np.asarray(time_us, dtype=float) * _US)


def time_per_backend(results: dict[str, Any], path: Path) -> None:
    """Median time per call (log scale) per back-end, one bar group per set.

    Parameters
    ----------
    results : dict
        The bench's results (``results.json``).
    path : Path
        The PNG file to write.
    """
    from matplotlib import colormaps

    runs = _cold_runs(results)
    sets = list(dict.fromkeys(run["set"] for run in runs))
    backends = sorted({run_label(run) for run in runs},
                      key=lambda b: np.median([r["summary"]["time_us"]["median"] for r in runs if run_label(r) == b]))
    fig = new_figure(max(9.0, 0.6 * len(backends) + 2.5), 5.5)
    ax = fig.add_subplot()
    width = 0.8 / max(1, len(sets))
    colours = colormaps["tab10"]
    for j, name in enumerate(sets):
        values = [next((r["summary"]["time_us"]["median"] for r in runs if r["set"] == name and run_label(r) == b),
                       np.nan) for b in backends]
        ax.bar(np.arange(len(backends)) + j * width, _shown_time(values), width, label=name, color=colours(j % 10))
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(backends)) + 0.4 - width / 2)
    ax.set_xticklabels(backends, rotation=60, ha="right", fontsize=8)
    ax.set_xlabel(label("allocation.backend"))
    ax.set_ylabel(label("time_per_call"))
    ax.set_title("Allocation time per back-end and problem set (cold start)")
    legend_outside(ax, title=label("problem_set"))
    save_figure(fig, path, dpi=120)


def time_vs_accuracy(results: dict[str, Any], path: Path) -> None:
    """Median time against worst objective gap per (back-end, set).

    Parameters
    ----------
    results : dict
        The bench's results (``results.json``).
    path : Path
        The PNG file to write.
    """
    from matplotlib import colormaps

    fig = new_figure(9.5, 6.0)
    ax = fig.add_subplot()
    markers = "osD^v<>ph*"
    runs = _cold_runs(results)
    sets = list(dict.fromkeys(run["set"] for run in runs))
    backends = sorted({run_label(run) for run in runs})
    colours = colormaps["tab20"]
    for run in runs:
        gap = run["summary"]["gap_max"]
        if gap is None:
            continue
        marker = markers[sets.index(run["set"]) % len(markers)]
        colour = colours(backends.index(run_label(run)) % 20)
        # a gap of exactly 0 is drawn at 1e-17 so that it shows on the log axis
        point = (float(_shown_time(run["summary"]["time_us"]["median"])), max(gap, 1e-17))
        ax.scatter(*point, marker=marker, s=25, color=colour)
        ax.annotate(run_label(run), point, fontsize=6, color=colour)
    for k, name in enumerate(sets):
        ax.scatter([], [], marker=markers[k % len(markers)], color="grey", label=name)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(label("time_per_call"))
    ax.set_ylabel(label("objective_gap"))
    ax.set_title("Time against accuracy (answers claimed optimal)")
    legend_outside(ax, title=label("problem_set"))
    save_figure(fig, path, dpi=120)


def success_rate(results: dict[str, Any], path: Path) -> None:
    """Heat map of the success rate per back-end and set.

    Parameters
    ----------
    results : dict
        The bench's results (``results.json``).
    path : Path
        The PNG file to write.
    """
    rate_quantity = quantity("success_rate")
    runs = _cold_runs(results)
    sets = list(dict.fromkeys(run["set"] for run in runs))
    backends = sorted({run_label(run) for run in runs})
    grid = np.full((len(backends), len(sets)), np.nan)
    for run in runs:
        rate = run["summary"]["success_rate"]
        if rate is not None:
            grid[backends.index(run_label(run)), sets.index(run["set"])] = rate_quantity.shown(rate)
    full = float(rate_quantity.shown(1.0))
    fig = new_figure(1.6 * len(sets) + 4.0, max(3.5, 0.35 * len(backends) + 2.0))
    ax = fig.add_subplot()
    image = ax.imshow(grid, vmin=0.0, vmax=full, cmap="viridis", aspect="auto")
    labels = [name if np.any(np.isfinite(grid[:, j])) else f"{name}\n(no LP-feasible problem)"
              for j, name in enumerate(sets)]
    ax.set_xticks(range(len(sets)))
    ax.set_xticklabels(labels, rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(len(backends)))
    ax.set_yticklabels(backends, fontsize=8)
    ax.set_xlabel(label("problem_set"))
    ax.set_ylabel(label("allocation.backend"))
    for i in range(len(backends)):
        for j in range(len(sets)):
            if np.isfinite(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.0f}", ha="center", va="center", fontsize=7,
                        color="black" if grid[i, j] > 0.6 * full else "white")
    fig.colorbar(image, ax=ax, label=label("success_rate"))
    ax.set_title("Success rate: share of the LP-feasible problems verified optimal (cold start)")
    save_figure(fig, path, dpi=120)


def time_vs_cables(results: dict[str, Any], path: Path) -> None:
    """Median time per call against the number of cables n on random-dense (LP-feasible), one line per back-end.

    Parameters
    ----------
    results : dict
        The bench's results (``results.json``).
    path : Path
        The PNG file to write.
    """
    from matplotlib import colormaps

    fig = new_figure(10.0, 5.5)
    ax = fig.add_subplot()
    runs = [run for run in _cold_runs(results) if run["set"] == "random-dense"]
    colours = colormaps["tab20"]
    for k, run in enumerate(sorted(runs, key=run_label)):
        feasible = np.array(run["problems"]["lp_feasible"], dtype=bool)
        sizes = np.array([int(run["groups"][group].split("x")[1]) for group in run["problems"]["group"]])[feasible]
        times = _shown_time(run["problems"]["time_us"])[feasible]
        cables = np.unique(sizes)
        ax.plot(cables, [np.median(times[sizes == n]) for n in cables], marker="o", markersize=3,
                label=run_label(run), color=colours(k % 20))
    ax.set_yscale("log")
    ax.set_xlabel(label("n_cables"))
    ax.set_ylabel(label("time_per_call"))
    ax.set_title("Scaling with the number of cables\n(random-dense, m = 2…6, LP-feasible problems, cold start)")
    if runs:
        legend_outside(ax, title=label("allocation.backend"), ncols=1 if len(runs) <= 16 else 2)
    save_figure(fig, path, dpi=120)


def write_plots(results: dict[str, Any], folder: Path) -> list[Path]:
    """All plots into ``folder``; returns their paths (none when there are no runs).

    Parameters
    ----------
    results : dict
        The bench's results (``results.json``).
    folder : Path
        Where to write them.

    Returns
    -------
    list of Path
    """
    if not results["runs"]:
        return []
    paths = [folder / "time_per_backend.png", folder / "time_vs_accuracy.png", folder / "success_rate.png",
             folder / "time_vs_cables.png"]
    for plot, path in zip((time_per_backend, time_vs_accuracy, success_rate, time_vs_cables), paths):
        plot(results, path)
    return paths
