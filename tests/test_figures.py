"""Every figure taut draws, drawn on short runs and checked as a reader would check a paper's figure.

From the matplotlib objects (after a draw, so that every artist has its place on the canvas):

- every axis that shows data has its labels, each one a label of :mod:`taut.quantities` (so it names the
  quantity and carries its unit from the one table), and no axis is empty;
- every colour scale (an image, a scatter or a collection coloured by values) has a colour bar, its own or
  that of a mappable with the same colour map and limits;
- no legend inside an axis covers a data point of a line, a bar, an image or a filled area;
- no title, label or legend text runs off the canvas, and the drawn content spans the canvas (no
  half-blank figure);
- angles are shown in degrees: a state panel of ψ_b shows the logged radians times 180/π.

The figures are caught where they are saved (``save_figure`` in each figure module), so that the entry
points themselves run: ``plot_run``, the workspace's, the sweep's and the analysis figures.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.transforms import Bbox

from taut.cli import main
from taut.quantities import QUANTITIES, label, quantity, reduced_label
from taut.sim.log import load_log


def table_labels(extra_keys: list[str] = ()) -> set[str]:
    """Every label the table gives for its keys and for ``extra_keys`` (states, columns)."""
    keys = [*QUANTITIES, *extra_keys]
    labels = {label(key, words) for key in keys for words in (True, False)}
    labels |= {reduced_label(key, reduce) for key in keys for reduce in ("min", "max", "absmax")}
    return labels


def _colour_bar_axes(figure) -> set[Any]:
    return {ax for ax in figure.axes if hasattr(ax, "_colorbar") or ax.get_label() == "<colorbar>"}


def _has_data(ax) -> bool:
    return bool(ax.lines or ax.collections or ax.images or ax.patches)


def _inside(box: Bbox, points: np.ndarray) -> np.ndarray:
    return (points[:, 0] > box.x0 + 1) & (points[:, 0] < box.x1 - 1) & (points[:, 1] > box.y0 + 1) & \
        (points[:, 1] < box.y1 - 1)


def figure_problems(figure, allowed: set[str]) -> list[str]:
    """What a reader would object to in a figure (see the module docstring); empty when nothing."""
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    renderer = canvas.get_renderer()
    problems = []
    bars = _colour_bar_axes(figure)
    data_axes = [ax for ax in figure.axes if ax.get_visible() and ax not in bars]
    for ax in data_axes:
        name = ax.get_title(loc="left") or ax.get_title() or repr(ax)
        if not _has_data(ax):
            problems.append(f"{name}: an axis with no data")
        names = ["x", "y"] + (["z"] if ax.name == "3d" else [])
        for axis in names:
            text = getattr(ax, f"get_{axis}label")()
            if not text and axis != "z" and _shared_label(ax, axis, data_axes):
                continue        # a panel of a grid that shares the axis with a labelled one
            if text not in allowed:
                problems.append(f"{name}: {axis} label {text!r} is not a label of taut.quantities")
    for bar_ax in bars:
        text = bar_ax.get_ylabel() or bar_ax.get_xlabel()
        if text not in allowed:
            problems.append(f"colour bar label {text!r} is not a label of taut.quantities")
    # colour scales
    mappables = [m for ax in data_axes for m in [*ax.images, *ax.collections] if _is_colour_scale(m)]
    def scale(m) -> tuple:
        return m.get_cmap().name, m.norm.vmin, m.norm.vmax

    with_bar = {scale(m) for m in mappables if getattr(m, "colorbar", None) is not None}
    for mappable in mappables:
        if scale(mappable) not in with_bar:
            problems.append(f"a colour scale ({type(mappable).__name__}, cmap {mappable.get_cmap().name}) without "
                            "a colour bar")
    # legends over data
    legends = [ax.get_legend() for ax in figure.axes if ax.get_legend() is not None] + list(figure.legends)
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in data_axes:
            if ax.name == "3d" or not ax.bbox.overlaps(box):
                continue
            for line in ax.lines:
                xy = np.column_stack([np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)])
                xy = xy[np.all(np.isfinite(xy), axis=1)]
                drawn = ax.transData.transform(xy) if len(xy) else xy
                if len(xy) and np.any(_inside(box, drawn) & _inside(ax.bbox, drawn)):
                    problems.append(f"a legend covers the line {line.get_label()!r}")
            for patch in ax.patches:
                extent = patch.get_window_extent(renderer)
                if extent.width > 0 and extent.height > 0 and extent.overlaps(box) and extent.overlaps(ax.bbox):
                    problems.append(f"a legend covers a bar of {patch.get_label()!r}")
                    break
            if ax.images:
                problems.append("a legend over an image")
    # text off the canvas, blank canvas
    page = figure.bbox
    texts = [figure._suptitle] if figure._suptitle is not None else []
    for ax in figure.axes:
        texts += [ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label]
    for legend in legends:
        texts += legend.get_texts()
    for text in texts:
        if text is None or not text.get_text() or not text.get_visible():
            continue
        extent = text.get_window_extent(renderer)
        if extent.x0 < page.x0 - 1 or extent.x1 > page.x1 + 1 or extent.y0 < page.y0 - 1 or extent.y1 > page.y1 + 1:
            problems.append(f"text {text.get_text()!r} runs off the canvas")
    content = figure.get_tightbbox(renderer).transformed(figure.dpi_scale_trans)
    width, height = figure.get_size_inches()
    if content.width < 0.8 * width or content.height < 0.8 * height:
        problems.append(f"the content spans {content.width:.1f} x {content.height:.1f} in of a "
                        f"{width:.1f} x {height:.1f} in canvas")
    return problems


def _shared_label(ax, axis: str, axes: list[Any]) -> bool:
    siblings = getattr(ax, f"get_shared_{axis}_axes")().get_siblings(ax)
    return any(other is not ax and other in axes and getattr(other, f"get_{axis}label")() for other in siblings)


def _is_colour_scale(mappable) -> bool:
    """A mappable whose colours stand for varying values (a mask of one value, or fixed colours, is not one)."""
    values = mappable.get_array()
    if values is None or (getattr(mappable, "colors", None) is not None and not hasattr(mappable, "cmap")):
        return False
    values = np.ma.masked_invalid(np.ma.asarray(values, dtype=float)).compressed()
    return len(np.unique(values)) > 1


class Caught:
    """The figures a module saves, by file name, instead of writing them."""

    def __init__(self, monkeypatch, *modules: str) -> None:
        self.figures: dict[str, Any] = {}
        for module in modules:
            monkeypatch.setattr(f"{module}.save_figure", self.save)

    def save(self, figure, path, dpi=None) -> Path:
        self.figures[Path(path).name] = figure
        return Path(path)


def assert_readable(figures: dict[str, Any], allowed: set[str]) -> None:
    assert figures
    problems = {name: figure_problems(figure, allowed) for name, figure in figures.items()}
    assert {name: found for name, found in problems.items() if found} == {}


@pytest.fixture(scope="module")
def crane_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures") / "crane"
    assert main(["simulate", "crane-reduced", "--duration", "1.5", "--out", str(out), "--quiet", "--no-plots"]) == 0
    return load_log(out)


@pytest.fixture(scope="module")
def cogiro_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures") / "cogiro"
    assert main(["simulate", "cogiro-pick", "--duration", "3.5", "--out", str(out), "--quiet", "--no-plots"]) == 0
    return load_log(out)


@pytest.mark.slow
def test_planar_run_figures(crane_log):
    from taut.plots import run_figures

    figures = run_figures(crane_log)
    assert set(figures) == {"states.png", "tensions.png", "null_space.png", "psi_b.png"}
    assert_readable(figures, table_labels(crane_log.metadata["dof_names"]))
    # the crane's start-up peak (several kN at 0.15 s) gets its own panel: the run after the transient keeps
    # a scale set by its own tensions
    start_up, after = figures["tensions.png"].axes[:2]
    t, tensions = crane_log["t"], crane_log["tensions"]
    late = tensions[t >= crane_log.metadata["transient"]]
    assert after.get_ylim()[1] < 1.2 * late.max() < start_up.get_ylim()[1]
    # psi_b in degrees on the states panel and on psi_b.png
    psi_index = crane_log.metadata["dof_names"].index("psi_b")
    panel = figures["states.png"].axes[psi_index]
    np.testing.assert_allclose(panel.lines[0].get_ydata(), np.degrees(crane_log["x"][:, psi_index]))
    assert panel.get_ylabel() == quantity("psi_b").label(words=False) and "(deg)" in panel.get_ylabel()
    np.testing.assert_allclose(figures["psi_b.png"].axes[0].lines[0].get_ydata(), np.degrees(crane_log["psi_b"]))


@pytest.mark.slow
def test_spatial_run_figures(cogiro_log):
    from taut.plots import run_figures

    figures = run_figures(cogiro_log)
    assert set(figures) == {"states.png", "tensions.png", "tracking.png", "scene.png"}
    assert_readable(figures, table_labels(cogiro_log.metadata["dof_names"]))
    scene = figures["scene.png"].axes[0]
    # equal scales: the box's sides are in the ratio of the data's extents, and it spans every anchor
    limits = np.array([scene.get_xlim(), scene.get_ylim(), scene.get_zlim()])
    anchors = np.asarray(cogiro_log.metadata["frame_anchors"])
    assert np.all(limits[:, 0] <= anchors.min(axis=0)) and np.all(limits[:, 1] >= anchors.max(axis=0))
    aspect = np.asarray(scene.get_box_aspect())
    np.testing.assert_allclose(aspect / aspect[0], np.ptp(limits, axis=1) / np.ptp(limits[0]), rtol=1e-6)
    # the desired path is drawn after (over) the actual one
    names = [line.get_label() for line in scene.lines]
    assert names.index("desired path of P") > names.index("actual path of P")
    assert not scene.computed_zorder


@pytest.mark.slow
def test_workspace_figures(monkeypatch):
    from taut.robots.loader import load_robot
    from taut.robots.pose import Pose
    from taut.workspace.grid import PositionGrid, default_bounds, grid_workspace
    from taut.workspace.plots import conventions, slices, view_3d

    robot = load_robot("cogiro", kind="spatial")
    workspace = grid_workspace(robot, PositionGrid.covering(*default_bounds(robot), 0.6))
    figures = {"slices.png": slices(workspace), "workspace_3d.png": view_3d(workspace),
               "conventions.png": conventions(robot, Pose.from_euler_xyz(3.0, 1.5, 2.5, 0.15, -0.1, 0.3))}
    assert_readable(figures, table_labels())


def test_sweep_figures(monkeypatch, tmp_path):
    import pyarrow as pa

    from taut.sweep.plots import plot_sweep
    from taut.sweep.spec import load_sweep

    caught = Caught(monkeypatch, "taut.sweep.plots")
    sweep = load_sweep("sea-states")
    rng = np.random.default_rng(0)
    rows = [{"ship.hs": hs, "ship.tp": tp, "ship.seed": seed, "status": "completed",
             "fraction_optimal_after_transient": float(rng.uniform(0.6, 1.0)),
             "psi_b_range_deg[0]": float(-rng.uniform(5, 20)), "psi_b_range_deg[1]": float(rng.uniform(0, 5)),
             "psi_b_range_deg_after_transient[0]": float(-rng.uniform(5, 15)),
             "psi_b_range_deg_after_transient[1]": float(rng.uniform(0, 5)),
             **{f"tension_max[{i}]": float(rng.uniform(1000, 5000)) for i in range(6)}}
            for hs in (0.5, 1.0, 2.0) for tp in (5.0, 8.0, 11.0) for seed in (0, 1)]
    table = pa.Table.from_pylist(rows)
    plot_sweep(table, sweep, tmp_path)
    assert set(caught.figures) == {"psi_b_max_deg.png", "fraction_optimal.png", "tension_max.png"}
    assert_readable(caught.figures, table_labels(list(table.column_names)))
    # the share is shown in percent
    shares = caught.figures["fraction_optimal.png"].axes[0].images[0].get_array()
    assert 60.0 <= shares.min() and shares.max() <= 100.0


@pytest.mark.slow
def test_analysis_figures(monkeypatch, tmp_path):
    from taut.analysis import figures as analysis

    caught = Caught(monkeypatch, "taut.analysis.figures")
    analysis.geometry_figure(tmp_path)
    analysis.margin_figure(tmp_path)
    analysis.margin_map_figure(tmp_path, n_grid=9)
    analysis.singular_value_figure(tmp_path)
    assert_readable(caught.figures, table_labels(["y_b", "z_b", "psi_b", "y_c", "z_c", "psi_c"]))


@pytest.mark.slow
def test_bench_figures(monkeypatch, tmp_path):
    """The bench's plots of a short run (three sets, two back-ends): legends beside the bars and points, every
    axis and the colour bar labelled from the table with units."""
    pytest.importorskip("taut_bench")
    caught = Caught(monkeypatch, "taut_bench.plots")
    assert main(["bench", "--quick", "--backends", "closed-form", "daqp", "--sets", "random-dense",
                 "crane-trajectory", "n+2", "--out", str(tmp_path), "--no-progress"]) == 0
    assert sorted(caught.figures) == ["success_rate.png", "time_per_backend.png", "time_vs_accuracy.png",
                                      "time_vs_cables.png"]
    assert_readable(caught.figures, table_labels())


def test_the_checks_catch_what_they_are_for():
    """A figure with the faults the checks look for: each is reported."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6, 4))
    ax, _empty = figure.subplots(1, 2)
    t = np.linspace(0, 1, 50)
    ax.plot(t, np.ones_like(t), label="flat")
    ax.legend(loc="center")                     # over the line
    ax.set_xlabel("t [s]")                      # not the table's label
    ax.set_ylabel(label("tensions"))
    ax.imshow(np.arange(4.0).reshape(2, 2), extent=(0, 1, 0, 2))     # a colour scale without a colour bar
    problems = "\n".join(figure_problems(figure, table_labels()))
    for expected in ("an axis with no data", "x label 't [s]'", "without a colour bar", "a legend covers",
                     "a legend over an image"):
        assert expected in problems
    bars = Figure(figsize=(6, 4))
    ax = bars.subplots()
    ax.bar(range(8), np.full(8, 10.0), label="set")
    ax.legend(loc="upper right")                # over the last bars, which reach the top of the axis
    ax.set_xlabel(label("allocation.backend"))
    ax.set_ylabel(label("time_per_call"))
    assert any(found.startswith("a legend covers a bar") for found in figure_problems(bars, table_labels()))
