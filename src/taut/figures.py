"""What every figure of taut shares: constrained layout, legends beside the data, spatial robots in 3-D.

The run figures (:mod:`taut.plots`), the workspace's (:mod:`taut.workspace.plots`), the sweep's and the
analysis figures draw through these, and label their axes from :mod:`taut.quantities`.  matplotlib is
imported when a figure is made (Agg: figures are written to files, never shown on a screen).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from taut.quantities import label
from taut.typing import FloatArray


def new_figure(width: float, height: float) -> Any:
    """A matplotlib figure with constrained layout (legends and colour bars outside the axes get room).

    Parameters
    ----------
    width, height : float
        Size, inches.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def legend_outside(ax: Any, **kwargs: Any) -> Any:
    """The axes' legend to the right of it, where it covers no data.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes whose labelled artists go into the legend.
    **kwargs
        Passed to :meth:`matplotlib.axes.Axes.legend` (``handles``, ``ncols``, ``title``).

    Returns
    -------
    matplotlib.legend.Legend
    """
    options = {"loc": "upper left", "bbox_to_anchor": (1.02, 1.0), "borderaxespad": 0.0, "fontsize": 8,
               "frameon": False} | kwargs
    return ax.legend(**options)


def draw_frame(ax: Any, frame_anchors: FloatArray, floor: float) -> None:
    """The robot's frame: a post from the floor up to every frame anchor, the anchors, the floor's outline.

    Parameters
    ----------
    ax : Axes3D
        Where to draw.
    frame_anchors : ndarray
        (n, 3) anchor points a_i, base frame, m.
    floor : float
        Height of the floor, m (the lowest of the anchors and the region shown).
    """
    from scipy.spatial import ConvexHull

    for anchor in frame_anchors:
        ax.plot([anchor[0]] * 2, [anchor[1]] * 2, [floor, anchor[2]], color="0.55", lw=0.8, ls=":")
    ax.scatter(*frame_anchors.T, color="k", marker="s", s=14, depthshade=False, label="frame anchors $a_i$")
    plan = frame_anchors[:, :2]
    if np.linalg.matrix_rank(plan - plan.mean(axis=0)) == 2:
        hull = ConvexHull(plan)
        loop = plan[np.append(hull.vertices, hull.vertices[0])]
        ax.plot(loop[:, 0], loop[:, 1], np.full(len(loop), floor), color="0.55", lw=0.8)


def draw_platform(ax: Any, platform_anchors: FloatArray, points: FloatArray, colour: str = "tab:blue",
                  alpha: float = 1.0) -> None:
    """The platform as the edges of the convex hull of its anchors, placed at ``points``.

    Parameters
    ----------
    ax : Axes3D
        Where to draw.
    platform_anchors : ndarray
        (n, 3) anchors b_i in the platform frame, m (their hull's faces give the edges).
    points : ndarray
        (n, 3) the same anchors in the base frame at the pose drawn, m.
    colour : str
        Edge colour.
    alpha : float
        Opacity.
    """
    from scipy.spatial import ConvexHull

    edges = set()
    for simplex in ConvexHull(platform_anchors).simplices:
        for i, j in ((0, 1), (1, 2), (2, 0)):
            edges.add(tuple(sorted((int(simplex[i]), int(simplex[j])))))
    for i, j in sorted(edges):
        ax.plot(*points[[i, j]].T, color=colour, lw=0.7, alpha=alpha)


def draw_cables(ax: Any, starts: FloatArray, ends: FloatArray, tensions: FloatArray | None, norm: Any = None,
                alpha: float = 1.0) -> Any:
    """Straight cables from frame anchors to platform anchors, coloured by tension when it is given.

    Parameters
    ----------
    ax : Axes3D
        Where to draw.
    starts, ends : ndarray
        (n, 3) end points, base frame, m.
    tensions : ndarray, optional
        (n,) tensions, N (None: one colour).
    norm : matplotlib.colors.Normalize, optional
        The tension scale (shared by several instants).
    alpha : float
        Opacity.

    Returns
    -------
    Line3DCollection
        The cables (a colour bar's mappable when coloured by tension).
    """
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    segments = np.stack([starts, ends], axis=1)
    if tensions is None:
        cables = Line3DCollection(segments, colors="tab:red", linewidths=1.0, alpha=alpha)
    else:
        cables = Line3DCollection(segments, cmap="plasma", norm=norm, linewidths=1.4, alpha=alpha)
        cables.set_array(np.asarray(tensions, dtype=float))
    ax.add_collection3d(cables)
    return cables


def equal_box(ax: Any, points: FloatArray, zoom: float = 1.0) -> None:
    """Axis limits around ``points`` with equal scales on x, y and z, labelled from the quantity table.

    Parameters
    ----------
    ax : Axes3D
        The axis.
    points : ndarray
        (K, 3) points to show, m.
    zoom : float
        How much of the axes' box the scene fills (above 1 the scene may overflow the axes).
    """
    low, high = points.min(axis=0), points.max(axis=0)
    pad = 0.03 * float(np.max(high - low))
    low, high = low - pad, high + pad
    ax.set_box_aspect(tuple(np.maximum(high - low, 1e-3)), zoom=zoom)
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_zlim(low[2], high[2])
    ax.set_xlabel(label("x"))
    ax.set_ylabel(label("y"))
    ax.set_zlabel(label("z"))
