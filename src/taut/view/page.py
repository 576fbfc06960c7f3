"""One self-contained HTML page of a :class:`~taut.view.scene.Scene`: a plotly 3-D figure, plotly.js embedded.

The page works offline (plotly.js is inside it, about 5 MB) and holds:

- the frame: a post from the floor up to every anchor a_i, the anchors, the floor's outline;
- one trace per cable (named ``cable <name>``), coloured by its tension on one colour scale with a colour bar
  (a workspace, which computed no tensions for the pose drawn, colours them one red);
- the platform (the edges of its anchors' convex hull) and the reference point P;
- P's desired path (dashed, drawn over the actual one) and actual path;
- for a run, a time slider and play/pause buttons: every slider step is a plotly frame that moves the cables,
  the platform and P to that instant;
- for a workspace, the feasible cells coloured by capacity margin (a colour bar in N) and a slider that shows
  all of them or one horizontal slice.

Every label comes from :mod:`taut.quantities`.  The scene is in the base frame, with equal scales on x, y, z
(``aspectmode = "data"``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from taut.atomic import atomic_write
from taut.quantities import quantity
from taut.typing import FloatArray
from taut.view.scene import Scene

#: The colour scale of tensions and margins (plotly's name).
COLOUR_SCALE = "Plasma"
#: The page's element id, so that scripts (and the tests) find the figure.
FIGURE_ID = "taut-view"


def _segments(polylines: FloatArray) -> tuple[list[float | None], ...]:
    """x, y, z lists of several polylines in one trace, separated by None (plotly's gap)."""
    xs: list[float | None] = []
    ys: list[float | None] = []
    zs: list[float | None] = []
    for line in polylines:
        xs += [*_round(line[:, 0]), None]
        ys += [*_round(line[:, 1]), None]
        zs += [*_round(line[:, 2]), None]
    return xs, ys, zs


def _hull_edges(platform_anchors: FloatArray) -> list[tuple[int, int]]:
    """Edges of the convex hull of the platform's anchors (all pairs when they are coplanar or fewer than 4)."""
    from scipy.spatial import ConvexHull, QhullError

    n = len(platform_anchors)
    try:
        simplices = ConvexHull(platform_anchors).simplices
    except (QhullError, ValueError):
        return [(i, j) for i in range(n) for j in range(i + 1, n)]
    edges = {(min(int(s[a]), int(s[b])), max(int(s[a]), int(s[b]))) for s in simplices
             for a, b in ((0, 1), (1, 2), (2, 0))}
    return sorted(edges)


def _colour(value: float, low: float, high: float) -> str:
    from plotly.colors import sample_colorscale

    where = 0.5 if not high > low or not np.isfinite(value) else float(np.clip((value - low) / (high - low), 0, 1))
    return str(sample_colorscale(COLOUR_SCALE, [where])[0])


def _cable_traces(scene: Scene, k: int, low: float, high: float) -> list[dict[str, Any]]:
    """The cables at instant k, one trace each, coloured by tension."""
    traces = []
    tension_label = quantity("tensions").html_label()
    for i, name in enumerate(scene.cable_names):
        line = scene.cables[k, i]
        if scene.tensions is None:
            colour, hover = "rgb(214,39,40)", f"cable {name}"
        else:
            colour = _colour(float(scene.tensions[k, i]), low, high)
            hover = f"cable {name}<br>{tension_label}: {scene.tensions[k, i]:.1f}"
        traces.append({"type": "scatter3d", "mode": "lines", "name": f"cable {name}", "x": _round(line[:, 0]),
                       "y": _round(line[:, 1]), "z": _round(line[:, 2]), "line": {"color": colour, "width": 5},
                       "hovertext": hover, "hoverinfo": "text", "legendgroup": "cables", "showlegend": False})
    return traces


def _round(values: FloatArray) -> list[float]:
    """Coordinates to 0.1 mm, which is what a screen shows and keeps the page small."""
    return np.round(np.asarray(values, dtype=float), 4).tolist()


def _moving_traces(scene: Scene, k: int, edges: list[tuple[int, int]], low: float, high: float) -> list[dict]:
    """Everything that moves, at instant k: the cables, the platform, P."""
    platform = scene.platform[k]
    xs, ys, zs = _segments(np.array([[platform[i], platform[j]] for i, j in edges]))
    p = scene.reference[k]
    return [*_cable_traces(scene, k, low, high),
            {"type": "scatter3d", "mode": "lines", "name": "platform", "x": xs, "y": ys, "z": zs,
             "line": {"color": "rgb(31,119,180)", "width": 4}, "hoverinfo": "skip"},
            {"type": "scatter3d", "mode": "markers", "name": "reference point P", "x": [float(p[0])],
             "y": [float(p[1])], "z": [float(p[2])], "marker": {"size": 4, "color": "rgb(31,119,180)"},
             "hovertext": f"P = ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m", "hoverinfo": "text"}]


def _frame_traces(scene: Scene, floor: float) -> list[dict[str, Any]]:
    from scipy.spatial import ConvexHull, QhullError

    frame = scene.frame_anchors
    posts = np.stack([np.column_stack([frame[:, :2], np.full(len(frame), floor)]), frame], axis=1)
    xs, ys, zs = _segments(posts)
    traces = [{"type": "scatter3d", "mode": "lines", "name": "frame", "x": xs, "y": ys, "z": zs,
               "line": {"color": "rgb(140,140,140)", "width": 2, "dash": "dot"}, "hoverinfo": "skip"},
              {"type": "scatter3d", "mode": "markers", "name": "frame anchors a<sub>i</sub>",
               "x": frame[:, 0].tolist(), "y": frame[:, 1].tolist(), "z": frame[:, 2].tolist(),
               "marker": {"size": 4, "color": "black", "symbol": "square"},
               "hovertext": [f"a<sub>{name}</sub>" for name in scene.cable_names], "hoverinfo": "text"}]
    try:
        hull = ConvexHull(frame[:, :2])
    except (QhullError, ValueError):
        return traces
    loop = frame[np.append(hull.vertices, hull.vertices[0]), :2]
    traces.append({"type": "scatter3d", "mode": "lines", "name": "floor", "x": loop[:, 0].tolist(),
                   "y": loop[:, 1].tolist(), "z": [floor] * len(loop), "line": {"color": "rgb(140,140,140)"},
                   "hoverinfo": "skip", "showlegend": False})
    return traces


def _path_traces(scene: Scene) -> list[dict[str, Any]]:
    traces = []
    # The actual path first and wide, the desired one over it, dashed: both stay visible where they agree.
    for path, name, line in ((scene.actual_path, "actual path of P", {"color": "rgba(44,160,44,0.6)", "width": 9}),
                             (scene.desired_path, "desired path of P", {"color": "black", "width": 3,
                                                                        "dash": "dash"})):
        if path is not None:
            step = max(1, len(path) // 4000)
            shown = path[::step]
            traces.append({"type": "scatter3d", "mode": "lines", "name": name, "x": _round(shown[:, 0]),
                           "y": _round(shown[:, 1]), "z": shown[:, 2].tolist(), "line": line,
                           "hoverinfo": "skip"})
    return traces


def _colour_bar_trace(title: str, low: float, high: float) -> dict[str, Any]:
    """An invisible marker whose colour bar is the scale of the cables (a line trace has none of its own);
    its legend entry stands for the cables and shows or hides them all."""
    return {"type": "scatter3d", "mode": "markers", "x": [None], "y": [None], "z": [None], "showlegend": True,
            "hoverinfo": "skip", "name": "cables, coloured by tension", "legendgroup": "cables",
            "marker": {"size": 0.1, "color": [low, high], "cmin": low, "cmax": high, "colorscale": COLOUR_SCALE,
                       "showscale": True, "colorbar": {"title": {"text": title}, "x": 1.02, "len": 0.6}}}


def _cell_traces(scene: Scene) -> tuple[list[dict[str, Any]], list[float]]:
    """The feasible cells, one trace per horizontal slice (z level), coloured by capacity margin."""
    cells = scene.cells
    assert cells is not None
    keep = cells.feasible & np.isfinite(cells.margin)
    positions, margin = cells.positions[keep], cells.margin[keep]
    levels = np.unique(positions[:, 2].round(9)) if len(positions) else np.array([])
    top = float(margin.max()) if margin.size else 1.0
    margin_label = quantity("capacity_margin").html_label()
    traces = []
    for i, level in enumerate(levels):
        inside = np.isclose(positions[:, 2], level)
        traces.append({"type": "scatter3d", "mode": "markers", "name": f"cells at z = {level:.2f} m",
                       "x": _round(positions[inside, 0]), "y": _round(positions[inside, 1]),
                       "z": _round(positions[inside, 2]), "showlegend": False,
                       "hovertemplate": f"{margin_label}: %{{marker.color:.0f}}<extra></extra>",
                       "marker": {"size": 2.5, "color": np.round(margin[inside], 1).tolist(), "cmin": 0.0,
                                  "cmax": top,
                                  "colorscale": "Viridis", "opacity": 0.6, "showscale": i == 0,
                                  "colorbar": {"title": {"text": margin_label}, "x": 1.02, "len": 0.6}}})
    return traces, [float(level) for level in levels]


def build_figure(scene: Scene) -> dict[str, Any]:
    """The plotly figure of a scene, as plain data (``data``, ``layout``, ``frames``).

    Parameters
    ----------
    scene : Scene
        What to draw.

    Returns
    -------
    dict
        A plotly figure specification (``plotly.graph_objects.Figure(spec)`` accepts it).
    """
    edges = _hull_edges(scene.platform_anchors)
    tensions = scene.tensions
    low, high = ((float(np.nanmin(tensions)), float(np.nanmax(tensions))) if tensions is not None else (0.0, 1.0))
    all_points = [scene.frame_anchors, scene.platform.reshape(-1, 3)]
    if scene.cells is not None:
        all_points.append(scene.cells.positions)
    floor = min(0.0, float(np.vstack(all_points)[:, 2].min()))
    static = _frame_traces(scene, floor) + _path_traces(scene)
    cell_traces: list[dict[str, Any]] = []
    levels: list[float] = []
    if scene.cells is not None:
        cell_traces, levels = _cell_traces(scene)
    if tensions is not None:
        static.append(_colour_bar_trace(quantity("tensions").html_label(), low, high))
    else:
        static.append({"type": "scatter3d", "mode": "lines", "x": [None], "y": [None], "z": [None],
                       "name": "cables", "legendgroup": "cables", "line": {"color": "rgb(214,39,40)"}})
    moving = _moving_traces(scene, len(scene.times) - 1 if tensions is None else 0, edges, low, high)
    data = static + cell_traces + moving
    first_moving = len(static) + len(cell_traces)
    moving_indices = list(range(first_moving, first_moving + len(moving)))
    layout: dict[str, Any] = {
        "title": {"text": scene.title + ("<br><sup>" + "; ".join(scene.notes) + "</sup>" if scene.notes else ""),
                  "x": 0.01, "xanchor": "left", "y": 0.99, "yanchor": "top"},
        "scene": {"aspectmode": "data", "xaxis": {"title": {"text": quantity("x").html_label()}},
                  "yaxis": {"title": {"text": quantity("y").html_label()}},
                  "zaxis": {"title": {"text": quantity("z").html_label()}},
                  "camera": {"eye": {"x": -1.2, "y": -1.4, "z": 0.8}},
                  "domain": {"x": [0.0, 0.92], "y": [0.0, 1.0]}},
        # above the scene, in one row: a legend inside the scene would cover part of it
        "legend": {"orientation": "h", "x": 0.0, "y": 1.01, "yanchor": "bottom", "groupclick": "togglegroup"},
        "margin": {"l": 0, "r": 0, "t": 120, "b": 90},
        "meta": {"cable_traces": moving_indices[:scene.n_cables], "platform_trace": moving_indices[scene.n_cables],
                 "reference_trace": moving_indices[scene.n_cables + 1]},
    }
    frames = []
    if tensions is not None and len(scene.times) > 1:
        frames = [{"name": f"{time:.3f}", "data": _moving_traces(scene, k, edges, low, high),
                   "traces": moving_indices} for k, time in enumerate(scene.times)]
        layout["sliders"] = [_time_slider(scene.times)]
        layout["updatemenus"] = [_play_buttons()]
    elif levels:
        layout["sliders"] = [_slice_slider(levels, len(static), len(data))]
    return {"data": data, "layout": layout, "frames": frames}


def _time_slider(times: FloatArray) -> dict[str, Any]:
    step = {"mode": "immediate", "frame": {"duration": 0, "redraw": True}, "transition": {"duration": 0}}
    return {"active": 0, "currentvalue": {"prefix": f"{quantity('t').html_label(words=False)}: "},
            "pad": {"t": 30}, "len": 0.9, "x": 0.05,
            "steps": [{"label": f"{time:.2f}", "method": "animate", "args": [[f"{time:.3f}"], step]}
                      for time in times]}


def _play_buttons() -> dict[str, Any]:
    play = {"frame": {"duration": 50, "redraw": True}, "fromcurrent": True, "transition": {"duration": 0}}
    pause = {"mode": "immediate", "frame": {"duration": 0, "redraw": False}, "transition": {"duration": 0}}
    return {"type": "buttons", "direction": "left", "x": 0.05, "y": 0.0, "xanchor": "right", "yanchor": "top",
            "pad": {"t": 30, "r": 10}, "showactive": False,
            "buttons": [{"label": "play", "method": "animate", "args": [None, play]},
                        {"label": "pause", "method": "animate", "args": [[None], pause]}]}


def _slice_slider(levels: list[float], first: int, total: int) -> dict[str, Any]:
    """A slider over the cells' slices: all of them, or one height (the other traces stay visible)."""
    def visible(chosen: int | None) -> list[bool]:
        return [True] * first + [chosen is None or i == chosen for i in range(len(levels))] + \
            [True] * (total - first - len(levels))

    steps = [{"label": "all", "method": "restyle", "args": [{"visible": visible(None)}]}]
    steps += [{"label": f"{level:.2f}", "method": "restyle", "args": [{"visible": visible(i)}]}
              for i, level in enumerate(levels)]
    return {"active": 0, "currentvalue": {"prefix": "cells at z (m): "}, "pad": {"t": 30}, "steps": steps}


def write_page(scene: Scene, path: str | Path) -> Path:
    """Write the scene's page, one HTML file with plotly.js inside (works offline), atomically.

    Parameters
    ----------
    scene : Scene
        What to draw.
    path : str or Path
        The HTML file.

    Returns
    -------
    Path
        ``path``.
    """
    import plotly.graph_objects as go

    figure = go.Figure(build_figure(scene))
    html = figure.to_html(include_plotlyjs=True, full_html=True, div_id=FIGURE_ID, auto_play=False,
                          config={"responsive": True, "displaylogo": False})
    path = Path(path)
    with atomic_write(path, "w", durable=False) as handle:
        handle.write(html)
    return path
