"""Figures of spatial robots and their workspaces (matplotlib, Agg back-end).

``python -m taut.workspace.plots [out_dir]`` (default ``docs/figures``) redraws the figures of
docs/spatial.md and docs/workspace.md from the packaged data.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.axes3d import Axes3D
from scipy import ndimage

from taut.atomic import save_figure
from taut.figures import draw_cables, draw_frame, draw_platform, equal_box, new_figure
from taut.quantities import label
from taut.robots.pose import Pose
from taut.robots.spatial import SpatialRobot
from taut.workspace.grid import GridWorkspace


def draw_robot(ax: Axes3D, robot: SpatialRobot, pose: Pose, label_cable: int | None = None,
               floor: float | None = None) -> None:
    """The frame (posts and anchors), the cables and the platform (the hull of its anchors) at ``pose``.

    ``label_cable`` (index) annotates that cable's ``a_i``, ``b_i`` and ``u_i``.

    Parameters
    ----------
    ax : Axes3D
        Where to draw.
    robot : SpatialRobot
        The robot.
    pose : Pose
        The platform's pose (base frame).
    label_cable : int, optional
        Index of the cable to annotate.
    floor : float, optional
        Height of the floor the frame's posts stand on, m (default: the lower of 0 and the lowest anchor).
    """
    platform = robot.anchor_points(pose)
    frame = robot.frame_anchors
    draw_frame(ax, frame, min(0.0, float(frame[:, 2].min())) if floor is None else floor)
    draw_cables(ax, frame, platform, None)
    draw_platform(ax, robot.platform_anchors, platform)
    ax.scatter(*platform.T, color="tab:blue", s=8, depthshade=False)
    ax.scatter(*pose.position, color="tab:blue", marker="x", s=30, depthshade=False)
    if label_cable is not None:
        i = label_cable
        ax.text(*frame[i], f"  $a_{{{robot.cable_names[i]}}}$", fontsize=8)
        ax.text(*platform[i], f"  $p + R\\,b_{{{robot.cable_names[i]}}}$", fontsize=8)
        unit = (frame[i] - platform[i]) / np.linalg.norm(frame[i] - platform[i])
        ax.quiver(*platform[i], *(1.5 * unit), color="tab:green", lw=1.5)
        ax.text(*(platform[i] + 1.6 * unit), f"$u_{{{robot.cable_names[i]}}}$", color="tab:green", fontsize=8)


def _frame_axes(ax: Axes3D, origin: np.ndarray, rotation: np.ndarray, length: float, label: str) -> None:
    for k, (name, colour) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"))):
        ax.quiver(*origin, *(length * rotation[:, k]), color=colour, lw=1.2)
        ax.text(*(origin + 1.1 * length * rotation[:, k]), f"{name}{label}", color=colour, fontsize=8)


def conventions(robot: SpatialRobot, pose: Pose) -> Figure:
    """The robot at ``pose`` with the base and platform frames and one cable's vectors labelled.

    Parameters
    ----------
    robot : SpatialRobot
        The robot.
    pose : Pose
        Its pose.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(11, 5.2))
    ax: Any = fig.add_axes((0.0, 0.02, 0.52, 0.88), projection="3d")
    draw_robot(ax, robot, pose, label_cable=0)
    span = float(np.ptp(robot.frame_anchors, axis=0).max())
    _frame_axes(ax, np.zeros(3), np.eye(3), 0.12 * span, " base")
    equal_box(ax, np.vstack([robot.frame_anchors, [[0.0, 0.0, 0.0]]]))
    ax.set_title(f"{robot.name}: base frame, cables at p = {np.round(pose.position, 2).tolist()} m", fontsize=10)
    close: Any = fig.add_axes((0.55, 0.08, 0.38, 0.8), projection="3d")
    local = Pose(np.zeros(3), np.eye(3))
    points = robot.anchor_points(local)
    draw_platform(close, robot.platform_anchors, points)
    for i, point in enumerate(points):
        close.scatter(*point, color="tab:blue", s=10)
        close.text(*point, f" $b_{{{robot.cable_names[i]}}}$", fontsize=7)
    com = robot.center_of_mass
    close.scatter(*com, color="k", marker="o", s=25)
    close.text(*com, "  centre of mass", fontsize=7)
    _frame_axes(close, np.zeros(3), np.eye(3), 0.4 * float(np.ptp(points, axis=0).max()), " platform (P)")
    equal_box(close, np.vstack([points, com, [[0.0, 0.0, 0.0]]]))
    close.set_title("platform frame: anchors $b_i$, reference point P", fontsize=10)
    return fig


def slices(workspace: GridWorkspace, count: int = 4) -> Figure:
    """Horizontal slices of the capacity margin (infeasible cells grey) at ``count`` heights, in two columns
    sized to the grid's aspect ratio.

    Parameters
    ----------
    workspace : GridWorkspace
        The computed workspace.
    count : int
        How many heights.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.patches import Patch

    grid = workspace.grid
    z = grid.axes()[2]
    levels = sorted({int(k) for k in np.linspace(0, grid.shape[2] - 1, count + 2)[1:-1].round()})
    columns = min(2, len(levels))
    rows = -(-len(levels) // columns)
    width, depth = float(grid.upper[0] - grid.lower[0]), float(grid.upper[1] - grid.lower[1])
    panel = 4.2
    fig = new_figure(columns * panel + 1.4, rows * panel * depth / max(width, 1e-9) + 1.2)
    axes = fig.subplots(rows, columns, squeeze=False, sharex=True, sharey=True)
    finite = workspace.margin[np.isfinite(workspace.margin) & workspace.feasible]
    top = float(finite.max()) if finite.size else 1.0
    extent = (grid.lower[0], grid.upper[0], grid.lower[1], grid.upper[1])
    image = None
    for ax, k in zip(axes.flat, levels):
        margin = np.where(workspace.feasible[:, :, k], workspace.margin[:, :, k], np.nan)
        ax.imshow(np.where(workspace.feasible[:, :, k], np.nan, 1.0).T, origin="lower", cmap="Greys", vmin=0,
                  vmax=4, extent=extent)
        image = ax.imshow(np.minimum(margin, top).T, origin="lower", cmap="viridis", vmin=0.0, vmax=top,
                          extent=extent)
        ax.plot(*workspace.robot.frame_anchors[:, :2].T, "ks", ms=4)
        ax.set_title(f"z = {z[k]:.2f} m", fontsize=10)
        ax.set_aspect("equal")
    for ax in axes.flat[len(levels):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel(label("x"))
    for ax in axes[:, 0]:
        ax.set_ylabel(label("y"))
    if image is not None:
        fig.colorbar(image, ax=axes, shrink=0.8, label=label("capacity_margin"))
    fig.legend(handles=[Patch(color="0.8", label="not wrench-feasible"),
                        Patch(color="k", label="frame anchors (plan)")], loc="outside lower center", ncols=2,
               fontsize=8, frameon=False)
    fig.suptitle(f"{workspace.robot.name}: wrench-feasible workspace, step {grid.step:g} m, "
                 f"V = {workspace.volume:.1f} ± {workspace.volume_error:.1f} m³", fontsize=11)
    return fig


def view_3d(workspace: GridWorkspace, max_points: int = 20000) -> Figure:
    """The workspace's boundary cells in 3-D (coloured by height, with its colour bar) with the robot at the
    feasible centroid.

    Parameters
    ----------
    workspace : GridWorkspace
        The computed workspace.
    max_points : int
        At most this many boundary cells are drawn (a seeded random subset).

    Returns
    -------
    matplotlib.figure.Figure
    """
    feasible = workspace.feasible
    boundary = feasible & ~ndimage.binary_erosion(feasible, border_value=0)
    points = workspace.grid.positions()[boundary.ravel()]
    if len(points) > max_points:
        points = points[np.random.default_rng(0).choice(len(points), max_points, replace=False)]
    fig = Figure(figsize=(9.0, 6.0))
    ax: Any = fig.add_axes((0.0, 0.02, 0.84, 0.9), projection="3d")
    robot = workspace.robot
    floor = min(0.0, float(robot.frame_anchors[:, 2].min()), float(workspace.grid.lower[2]))
    ax.computed_zorder = False      # draw order decides: the robot over the cells around it
    if len(points):
        cells = ax.scatter(*points.T, c=points[:, 2], cmap="viridis", s=3, alpha=0.3, depthshade=False)
        bar = fig.colorbar(cells, cax=fig.add_axes((0.87, 0.25, 0.015, 0.5)), label=label("height"))
        if bar.solids is not None:
            bar.solids.set_alpha(1.0)
        centre = workspace.grid.positions()[feasible.ravel()].mean(axis=0)
        draw_robot(ax, robot, Pose(centre, workspace.rotations[0]), floor=floor)
    else:
        draw_frame(ax, robot.frame_anchors, floor)
    equal_box(ax, np.vstack([robot.frame_anchors, workspace.grid.lower, workspace.grid.upper]))
    fig.suptitle(f"{robot.name}: boundary cells of the wrench-feasible workspace (step {workspace.grid.step:g} m), "
                 f"V = {workspace.volume:.1f} m³\nthe robot at the workspace's centroid", fontsize=10)
    return fig


def main(argv: list[str] | None = None) -> int:
    """Redraw the docs figures (CoGiRo's conventions and its workspace at the home orientation).

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code.
    """
    from taut.robots.loader import load_robot
    from taut.workspace.grid import PositionGrid, default_bounds, grid_workspace

    out = Path((argv if argv is not None else sys.argv[1:] or ["docs/figures"])[0])
    out.mkdir(parents=True, exist_ok=True)
    robot = load_robot("cogiro", kind="spatial")
    save_figure(conventions(robot, Pose.from_euler_xyz(3.0, 1.5, 2.5, 0.15, -0.1, 0.3)),
                out / "spatial_conventions.png", dpi=120)
    workspace = grid_workspace(robot, PositionGrid.covering(*default_bounds(robot), 0.2))
    save_figure(slices(workspace), out / "cogiro_workspace_slices.png", dpi=110)
    save_figure(view_3d(workspace), out / "cogiro_workspace_3d.png", dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main())
