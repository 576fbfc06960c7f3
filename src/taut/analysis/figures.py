"""Figures of docs/model.md: geometry, margins along the trajectory, margin maps, singular values.

``python -m taut.analysis.figures [out_dir]`` (default ``docs/figures``) redraws them
all from the data files (matplotlib, Agg back-end).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.axes import Axes

from taut.analysis.feasibility import required_wrench
from taut.analysis.report import T_MIN, trajectory_feasibility
from taut.analysis.singularity import straight_through_crossings
from taut.analysis.trajectory import PAPER_DURATION, paper_desired_trajectory
from taut.atomic import save_figure
from taut.figures import legend_outside, new_figure
from taut.quantities import label
from taut.robots.layout import rotate
from taut.robots.paper import REDUCED_DROP, SCENARIOS, dual_stage
from taut.robots.robot import PlanarRobot
from taut.workspace.feasibility import wrench_feasible

COLOURS = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]


def draw_robot(ax: Axes, robot: PlanarRobot, x: np.ndarray, title: str) -> None:
    """Anchors, bodies (their cable points joined), cables and C's desired path, z down.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    robot : PlanarRobot
        The planar robot.
    x : ndarray
        Its state (n_dof): positions in m, angles in rad, frame A.
    title : str
        The axes' title.
    """
    for j, (cable, points) in enumerate(zip(robot.cables, robot.route_points(x))):
        ax.plot(points[:, 0], points[:, 1], "-", color=COLOURS[j % len(COLOURS)], lw=1.4, label=f"cable {cable.name}")
        ax.plot(*points[0], "s", color=COLOURS[j % len(COLOURS)], ms=6)
        ax.annotate(f"a{cable.name}", points[0], textcoords="offset points", xytext=(4, 4), fontsize=8)
    centres, angles = robot.layout.positions(x), robot.layout.angles(x)
    for k, body in enumerate(robot.bodies):
        local = sorted({p.point for c in robot.cables for p in c.points if p.body == body.name})
        outline = centres[k] + rotate(angles[k], np.array(local))
        ax.plot(outline[:, 0], outline[:, 1], "k-", lw=4, solid_capstyle="round")
        ax.plot(*centres[k], "ko", ms=4)
        ax.annotate(body.name, centres[k], textcoords="offset points", xytext=(-12, -12), fontsize=10, weight="bold")
    path = paper_desired_trajectory(np.linspace(0, PAPER_DURATION, 400))[0]
    ax.plot(path[:, 3], path[:, 4], "k:", lw=1, label="C desired path")
    ax.plot(path[:, 0], path[:, 1], "k--", lw=0.8, label="B desired path")
    ax.set_title(title)
    ax.set_xlabel(label("y_A"))
    ax.set_ylabel(label("z_A"))
    ax.set_aspect("equal")
    ax.invert_yaxis()
    ax.grid(alpha=0.3)


def _mark_crossings(ax: Axes) -> None:
    """Red lines where the paper robot's cable 5 runs straight through its pulley along ``x_d(t)``."""
    for crossing in straight_through_crossings(dual_stage("paper"), lambda t: paper_desired_trajectory(t)[0],
                                               0.0, PAPER_DURATION):
        ax.axvline(crossing.time, color="r", lw=0.6, alpha=0.6)


def geometry_figure(out: Path) -> Path:
    """Both scenarios' robots at the first desired pose, ``geometry.png``.

    Parameters
    ----------
    out : Path
        Folder to write into.

    Returns
    -------
    Path
        The figure's file.
    """
    fig = new_figure(13, 5.5)
    axes = fig.subplots(1, 2)
    x0 = paper_desired_trajectory(np.array([0.0]))[0][0]
    for ax, scenario in zip(axes, SCENARIOS):
        draw_robot(ax, dual_stage(scenario), x0, f"{scenario}: pose $x_d(0)$")
    legend_outside(axes[1])
    return save_figure(fig, out / "geometry.png", dpi=120)


def margin_figure(out: Path) -> Path:
    """Margins along the desired trajectory, both scenarios, ``margin_trajectory.png``.

    The paper's panel marks the times where cable 5 runs straight through its
    pulley (:func:`~taut.analysis.singularity.straight_through_crossings`).

    Parameters
    ----------
    out
        As for :func:`geometry_figure`.

    Returns
    -------
    Path
    """
    fig = new_figure(11, 7)
    axes = fig.subplots(2, 1, sharex=True)
    for ax, scenario in zip(axes, SCENARIOS):
        result = trajectory_feasibility(scenario)
        for (system, load), report in result.reports.items():
            style = "-" if load == "static" else "--"
            ax.plot(result.times, report.margin, style, label=f"{system}, {load}")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_yscale("symlog", linthresh=100.0)
        ax.set_ylabel(label("margin"))
        ax.set_title(f"{scenario}: largest s with T ≥ {T_MIN:.0f} N + s along $x_d(t)$ (symlog scale)", loc="left",
                     fontsize=10)
        ax.grid(alpha=0.3)
        legend_outside(ax)
        if scenario == "paper":
            _mark_crossings(ax)
    axes[-1].set_xlabel(label("t"))
    return save_figure(fig, out / "margin_trajectory.png", dpi=120)


def margin_map_figure(out: Path, n_grid: int = 31) -> Path:
    """Static reduced and full margins over a grid of C positions, B at x_d(0), psi = 0.

    Parameters
    ----------
    out
        As for :func:`geometry_figure`.
    n_grid : int
        Grid points per axis.

    Returns
    -------
    Path
    """
    fig = new_figure(11, 9)
    axes = fig.subplots(2, 2)
    y = np.linspace(-0.6, 0.6, n_grid)
    z = np.linspace(1.2, 2.2, n_grid)
    yy, zz = np.meshgrid(y, z)
    b0 = paper_desired_trajectory(np.array([0.0]))[0][0, :3]
    poses = np.column_stack([np.tile(b0, (yy.size, 1)), yy.ravel(), zz.ravel(), np.zeros(yy.size)])
    path = paper_desired_trajectory(np.linspace(0, PAPER_DURATION, 400))[0]
    for row, scenario in enumerate(SCENARIOS):
        robot = dual_stage(scenario)
        wrench = required_wrench(robot, poses)
        for col, (system, drop) in enumerate((("reduced", (REDUCED_DROP,)), ("full", ()))):
            margin = wrench_feasible(robot, poses, wrench, T_MIN, np.inf, drop=drop).margin.reshape(yy.shape)
            shown = np.clip(margin, -2000.0, 2000.0)
            ax = axes[row, col]
            image = ax.contourf(yy, zz, shown, levels=np.linspace(-2000, 2000, 21), cmap="RdBu", extend="both")
            ax.contour(yy, zz, margin, levels=[0.0], colors="k", linewidths=1.2)
            ax.plot(path[:, 3], path[:, 4], "k:", lw=1)
            fraction = 100 * np.mean(margin >= 0)
            ax.set_title(f"{scenario}, {system}: feasible on {fraction:.0f} % of the grid")
            ax.set_xlabel(label("y_c"))
            ax.set_ylabel(label("z_c"))
            ax.invert_yaxis()
            fig.colorbar(image, ax=ax, label=label("margin"))
    fig.suptitle(f"static tension margin s above {T_MIN:.0f} N over positions of C (B at $x_d(0)$, ψ = 0; "
                 "clipped to ±2000 N; black: s = 0; dotted: the desired path)", fontsize=10)
    return save_figure(fig, out / "margin_map.png", dpi=110)


def singular_value_figure(out: Path) -> Path:
    """Smallest singular value of the full and the reduced ``W`` along the trajectory, ``singular_values.png``.

    Parameters
    ----------
    out
        As for :func:`geometry_figure`.

    Returns
    -------
    Path
    """
    times = np.linspace(0.0, PAPER_DURATION, 2001)
    poses = paper_desired_trajectory(times)[0]
    fig = new_figure(11, 4)
    ax = fig.subplots()
    for scenario in SCENARIOS:
        robot = dual_stage(scenario)
        W = robot.structure_matrix(poses)
        keep = [i for i in range(robot.n_dof) if robot.dof_names[i] != REDUCED_DROP]
        ax.semilogy(times, np.linalg.svd(W, compute_uv=False)[:, -1], label=f"{scenario}, full 6x6")
        ax.semilogy(times, np.linalg.svd(W[:, keep], compute_uv=False)[:, -1], "--", label=f"{scenario}, reduced 5x6")
    _mark_crossings(ax)
    ax.set_xlabel(label("t"))
    ax.set_ylabel(label("sigma_min"))
    ax.set_title("along $x_d(t)$; red: cable 5 straight through its pulley (paper)", loc="left", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    legend_outside(ax)
    return save_figure(fig, out / "singular_values.png", dpi=120)


def main(argv: list[str] | None = None) -> None:
    """Write every analysis figure into a folder (``docs/figures`` by default) and print their paths.

    Parameters
    ----------
    argv : list of str, optional
        The command-line arguments (default: ``sys.argv[1:]``); the first, if
        any, is the folder.
    """
    parser = argparse.ArgumentParser(prog="python -m taut.analysis.figures",
                                     description="Write every analysis figure into a folder and print their paths.")
    parser.add_argument("out", nargs="?", type=Path, default=Path("docs/figures"), help="the folder to write into")
    out = parser.parse_args(argv).out
    out.mkdir(parents=True, exist_ok=True)
    for make in (geometry_figure, margin_figure, margin_map_figure, singular_value_figure):
        print(make(out))


if __name__ == "__main__":
    main()
