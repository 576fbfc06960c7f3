"""Figures of spatial robots and their workspaces (matplotlib, Agg back-end).

``python -m taut.workspace.plots [out_dir]`` (default ``docs/figures``) redraws the figures of
docs/spatial.md and docs/workspace.md from the packaged data.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.axes3d import Axes3D
from scipy import ndimage
from scipy.spatial import ConvexHull

from taut.atomic import save_figure
from taut.robots.spatial import Pose, SpatialRobot
from taut.workspace.grid import GridWorkspace


def draw_robot(ax: Axes3D, robot: SpatialRobot, pose: Pose, label_cable: int | None = None) -> None:
    """Frame anchors, cables and the platform (the hull of its anchors) at ``pose`` on a 3-D axis.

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
    """
    platform = robot.anchor_points(pose)
    frame = robot.frame_anchors
    for i in range(robot.n_cables):
        ax.plot(*np.stack([frame[i], platform[i]]).T, color="tab:red", lw=0.9)
    ax.scatter(*frame.T, color="k", marker="s", s=12)
    hull = ConvexHull(robot.platform_anchors)
    for simplex in hull.simplices:
        loop = platform[np.append(simplex, simplex[0])]
        ax.plot(*loop.T, color="tab:blue", lw=0.5, alpha=0.6)
    ax.scatter(*platform.T, color="tab:blue", s=8)
    centre = pose.position
    ax.scatter(*centre, color="tab:blue", marker="x", s=30)
    if label_cable is not None:
        i = label_cable
        ax.text(*frame[i], f"  a_{robot.cable_names[i]}", fontsize=8)
        ax.text(*platform[i], f"  p + R b_{robot.cable_names[i]}", fontsize=8)
        unit = (frame[i] - platform[i]) / np.linalg.norm(frame[i] - platform[i])
        ax.quiver(*platform[i], *(1.5 * unit), color="tab:green", lw=1.5)
        ax.text(*(platform[i] + 1.6 * unit), f"u_{robot.cable_names[i]}", color="tab:green", fontsize=8)


def _frame_axes(ax: Axes3D, origin: np.ndarray, rotation: np.ndarray, length: float, label: str) -> None:
    for k, (name, colour) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"))):
        ax.quiver(*origin, *(length * rotation[:, k]), color=colour, lw=1.2)
        ax.text(*(origin + 1.1 * length * rotation[:, k]), f"{name}{label}", color=colour, fontsize=8)


def equal_box(ax: Axes3D, points: np.ndarray) -> None:
    """Axis limits around ``points`` with equal scales, labelled in m.

    Parameters
    ----------
    ax : Axes3D
        The axis.
    points : ndarray
        (K, 3) points to show, m.
    """
    low, high = points.min(axis=0), points.max(axis=0)
    ax.set_box_aspect(tuple(np.maximum(high - low, 1e-3)))
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_zlim(low[2], high[2])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


def conventions_figure(robot: SpatialRobot, pose: Pose, path: Path) -> Path:
    """The robot at ``pose`` with the base and platform frames and one cable's vectors labelled.

    Parameters
    ----------
    robot : SpatialRobot
        The robot.
    pose : Pose
        Its pose.
    path : Path
        The PNG file to write.

    Returns
    -------
    Path
    """
    fig = Figure(figsize=(11, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    draw_robot(ax, robot, pose, label_cable=0)
    span = float(np.ptp(robot.frame_anchors, axis=0).max())
    _frame_axes(ax, np.zeros(3), np.eye(3), 0.12 * span, " base")
    equal_box(ax, np.vstack([robot.frame_anchors, [[0.0, 0.0, 0.0]]]))
    ax.set_title(f"{robot.name}: base frame, cables at p = {np.round(pose.position, 2).tolist()} m")
    close = fig.add_subplot(1, 2, 2, projection="3d")
    local = Pose(np.zeros(3), np.eye(3))
    points = robot.anchor_points(local)
    hull = ConvexHull(robot.platform_anchors)
    for simplex in hull.simplices:
        close.plot(*points[np.append(simplex, simplex[0])].T, color="tab:blue", lw=0.6, alpha=0.6)
    for i, point in enumerate(points):
        close.scatter(*point, color="tab:blue", s=10)
        close.text(*point, f" b_{robot.cable_names[i]}", fontsize=7)
    com = robot.center_of_mass
    close.scatter(*com, color="k", marker="o", s=25)
    close.text(*com, "  centre of mass", fontsize=7)
    _frame_axes(close, np.zeros(3), np.eye(3), 0.4 * float(np.ptp(points, axis=0).max()), " platform (P)")
    equal_box(close, np.vstack([points, com, [[0.0, 0.0, 0.0]]]))
    close.set_title("platform frame: anchors b_i, reference point P")
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    return path


def slices_figure(workspace: GridWorkspace, path: Path, count: int = 4) -> Path:
    """Horizontal slices of the capacity margin (infeasible cells grey) at ``count`` heights.

    Parameters
    ----------
    workspace : GridWorkspace
        The computed workspace.
    path : Path
        The PNG file to write.
    count : int
        How many heights.

    Returns
    -------
    Path
    """
    grid = workspace.grid
    z = grid.axes()[2]
    levels = sorted({int(k) for k in np.linspace(0, grid.shape[2] - 1, count + 2)[1:-1].round()})
    fig = Figure(figsize=(4.2 * len(levels), 4.0))
    axes = fig.subplots(1, len(levels), squeeze=False)[0]
    finite = workspace.margin[np.isfinite(workspace.margin) & workspace.feasible]
    top = float(finite.max()) if finite.size else 1.0
    image = None
    for ax, k in zip(axes, levels):
        margin = np.where(workspace.feasible[:, :, k], workspace.margin[:, :, k], np.nan)
        ax.imshow(np.where(workspace.feasible[:, :, k], np.nan, 1.0).T, origin="lower", cmap="Greys", vmin=0,
                  vmax=4, extent=(grid.lower[0], grid.upper[0], grid.lower[1], grid.upper[1]))
        image = ax.imshow(np.minimum(margin, top).T, origin="lower", cmap="viridis", vmin=0.0, vmax=top,
                          extent=(grid.lower[0], grid.upper[0], grid.lower[1], grid.upper[1]))
        ax.plot(*workspace.robot.frame_anchors[:, :2].T, "ks", ms=4)
        ax.set_title(f"z = {z[k]:.2f} m")
        ax.set_xlabel("x (m)")
        ax.set_aspect("equal")
    axes[0].set_ylabel("y (m)")
    if image is not None:
        fig.colorbar(image, ax=list(axes), shrink=0.8, label="capacity margin (N); grey: infeasible")
    fig.suptitle(f"{workspace.robot.name}: wrench-feasible workspace, step {grid.step:g} m, "
                 f"V = {workspace.volume:.1f} ± {workspace.volume_error:.1f} m³")
    save_figure(fig, path, dpi=110)
    return path


def view_3d_figure(workspace: GridWorkspace, path: Path, max_points: int = 20000) -> Path:
    """The workspace's boundary cells in 3-D (coloured by height) with the robot at the feasible centroid.

    Parameters
    ----------
    workspace : GridWorkspace
        The computed workspace.
    path : Path
        The PNG file to write.
    max_points : int
        At most this many boundary cells are drawn (a seeded random subset).

    Returns
    -------
    Path
    """
    feasible = workspace.feasible
    boundary = feasible & ~ndimage.binary_erosion(feasible, border_value=0)
    points = workspace.grid.positions()[boundary.ravel()]
    if len(points) > max_points:
        points = points[np.random.default_rng(0).choice(len(points), max_points, replace=False)]
    fig = Figure(figsize=(7.5, 6))
    ax = fig.add_subplot(projection="3d")
    if len(points):
        ax.scatter(*points.T, c=points[:, 2], cmap="viridis", s=2, alpha=0.35)
        centre = workspace.grid.positions()[feasible.ravel()].mean(axis=0)
        draw_robot(ax, workspace.robot, Pose(centre, workspace.rotations[0]))
    else:
        ax.scatter(*workspace.robot.frame_anchors.T, color="k", marker="s", s=12)
    equal_box(ax, np.vstack([workspace.robot.frame_anchors, workspace.grid.lower, workspace.grid.upper]))
    ax.set_title(f"{workspace.robot.name}: workspace boundary (step {workspace.grid.step:g} m), "
                 f"V = {workspace.volume:.1f} m³")
    save_figure(fig, path, dpi=110)
    return path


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
    conventions_figure(robot, Pose.from_euler_xyz(3.0, 1.5, 2.5, 0.15, -0.1, 0.3), out / "spatial_conventions.png")
    workspace = grid_workspace(robot, PositionGrid.covering(*default_bounds(robot), 0.2))
    slices_figure(workspace, out / "cogiro_workspace_slices.png")
    view_3d_figure(workspace, out / "cogiro_workspace_3d.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
