"""PNG plots of a results dict: time per back-end per set, time vs accuracy, success rate, scaling."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from taut.atomic import save_figure
from taut_bench.summary import run_label


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _cold_runs(results: dict[str, Any]) -> list[dict[str, Any]]:
    return [run for run in results["runs"] if run["mode"] == "cold"]


def time_per_backend(results: dict[str, Any], path: Path) -> None:
    """Median time per call (log scale) per back-end, one bar group per set.

    Parameters
    ----------
    results : dict
        The bench's results (``results.json``).
    path : Path
        The PNG file to write.
    """
    plt = _pyplot()
    runs = _cold_runs(results)
    sets = list(dict.fromkeys(run["set"] for run in runs))
    backends = sorted({run_label(run) for run in runs},
                      key=lambda b: np.median([r["summary"]["time_us"]["median"] for r in runs if run_label(r) == b]))
    fig, ax = plt.subplots(figsize=(max(8.0, 0.6 * len(backends)), 5.5))
    width = 0.8 / max(1, len(sets))
    for j, name in enumerate(sets):
        values = [next((r["summary"]["time_us"]["median"] for r in runs if r["set"] == name and run_label(r) == b),
                       np.nan) for b in backends]
        ax.bar(np.arange(len(backends)) + j * width, values, width, label=name)
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(backends)) + 0.4 - width / 2)
    ax.set_xticklabels(backends, rotation=60, ha="right", fontsize=8)
    ax.set_ylabel("median time per call through taut (µs)")
    ax.set_title("Allocation time per back-end and problem set (cold start)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def time_vs_accuracy(results: dict[str, Any], path: Path) -> None:
    """Median time against worst objective gap per (back-end, set).

    Parameters
    ----------
    results : dict
        The bench's results (``results.json``).
    path : Path
        The PNG file to write.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 6.0))
    markers = "osD^v<>ph*"
    runs = _cold_runs(results)
    sets = list(dict.fromkeys(run["set"] for run in runs))
    backends = sorted({run_label(run) for run in runs})
    colours = plt.get_cmap("tab20")
    for run in runs:
        gap = run["summary"]["gap_max"]
        if gap is None:
            continue
        marker = markers[sets.index(run["set"]) % len(markers)]
        colour = colours(backends.index(run_label(run)) % 20)
        # a gap of exactly 0 is drawn at 1e-17 so that it shows on the log axis
        point = (run["summary"]["time_us"]["median"], max(gap, 1e-17))
        ax.scatter(*point, marker=marker, s=25, color=colour)
        ax.annotate(run_label(run), point, fontsize=6, color=colour)
    for k, name in enumerate(sets):
        ax.scatter([], [], marker=markers[k % len(markers)], color="grey", label=name)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("median time per call (µs)")
    ax.set_ylabel("worst relative objective gap to the exact optimum")
    ax.set_title("Time against accuracy (answers claimed optimal)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def success_rate(results: dict[str, Any], path: Path) -> None:
    """Heat map of the success rate per back-end and set.

    Parameters
    ----------
    results : dict
        The bench's results (``results.json``).
    path : Path
        The PNG file to write.
    """
    plt = _pyplot()
    runs = _cold_runs(results)
    sets = list(dict.fromkeys(run["set"] for run in runs))
    backends = sorted({run_label(run) for run in runs})
    grid = np.full((len(backends), len(sets)), np.nan)
    for run in runs:
        rate = run["summary"]["success_rate"]
        if rate is not None:
            grid[backends.index(run_label(run)), sets.index(run["set"])] = 100.0 * rate
    fig, ax = plt.subplots(figsize=(1.6 * len(sets) + 3.0, 0.35 * len(backends) + 1.5))
    image = ax.imshow(grid, vmin=0.0, vmax=100.0, cmap="viridis", aspect="auto")
    labels = [name if np.any(np.isfinite(grid[:, j])) else f"{name}\n(no LP-feasible problem)"
              for j, name in enumerate(sets)]
    ax.set_xticks(range(len(sets)))
    ax.set_xticklabels(labels, rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(len(backends)))
    ax.set_yticklabels(backends, fontsize=8)
    for i in range(len(backends)):
        for j in range(len(sets)):
            if np.isfinite(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.0f}", ha="center", va="center", fontsize=7,
                        color="black" if grid[i, j] > 60.0 else "white")
    fig.colorbar(image, ax=ax, label="verified optimal, % of LP-feasible problems")
    ax.set_title("Success rate (cold start)")
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def time_vs_cables(results: dict[str, Any], path: Path) -> None:
    """Median time per call against the number of cables n on random-dense (LP-feasible), one line per back-end.

    Parameters
    ----------
    results : dict
        The bench's results (``results.json``).
    path : Path
        The PNG file to write.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 5.5))
    runs = [run for run in _cold_runs(results) if run["set"] == "random-dense"]
    colours = plt.get_cmap("tab20")
    for k, run in enumerate(sorted(runs, key=run_label)):
        feasible = np.array(run["problems"]["lp_feasible"], dtype=bool)
        sizes = np.array([int(run["groups"][group].split("x")[1]) for group in run["problems"]["group"]])[feasible]
        times = np.array(run["problems"]["time_us"], dtype=float)[feasible]
        cables = np.unique(sizes)
        ax.plot(cables, [np.median(times[sizes == n]) for n in cables], marker="o", markersize=3,
                label=run_label(run), color=colours(k % 20))
    ax.set_yscale("log")
    ax.set_xlabel("number of cables n (random-dense, m = 2…6)")
    ax.set_ylabel("median time per call through taut (µs)")
    ax.set_title("Scaling with the problem size (LP-feasible problems, cold start)")
    if runs:
        ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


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
