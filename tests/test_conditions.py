"""Workspace conditions: wrench closure against a per-pose LP, interference distances against brute-force
sampling, dynamic feasibility against the Newton-Euler inverse dynamics, intersections, connectivity,
orientation workspaces, metrics and the command line's --condition."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from taut.cli import main
from taut.errors import WorkspaceError
from taut.robots import Pose, SpatialDynamics, SpatialRobot, load_robot
from taut.robots.elastostatics import platform_stiffness
from taut.robots.interference import Polytope, segment_distances
from taut.workspace import wrench_feasible
from taut.workspace.conditions import (
    CONDITIONS,
    dynamic_feasible,
    evaluate_conditions,
    interference_free,
    jointly,
    pose_metrics,
    static,
    wrench_closure,
    wrench_feasible_condition,
)
from taut.workspace.grid import GridWorkspace, PositionGrid, default_bounds, grid_workspace
from taut.workspace.orientation import orientation_grid, orientation_workspace


def random_poses(robot: SpatialRobot, count: int, seed: int, tilt: float = 0.3) -> Pose:
    rng = np.random.default_rng(seed)
    lower, upper = default_bounds(robot)
    return Pose(rng.uniform(lower, upper, (count, 3)),
                Rotation.from_rotvec(rng.uniform(-tilt, tilt, (count, 3))).as_matrix())


def closure_lp(W: np.ndarray) -> tuple[bool, float]:
    """Independent verdict: rank 6 and the LP max t s.t. W T = 0, sum T = n, T >= t (HiGHS), t > 1e-9."""
    n = W.shape[1]
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    outcome = linprog(cost, A_ub=np.hstack([-np.eye(n), np.ones((n, 1))]), b_ub=np.zeros(n),
                      A_eq=np.vstack([np.hstack([W, np.zeros((6, 1))]), np.append(np.ones(n), 0.0)]),
                      b_eq=np.append(np.zeros(6), n), bounds=[(None, None)] * (n + 1), method="highs")
    value = float(outcome.x[-1]) if outcome.status == 0 else -np.inf
    return bool(np.linalg.matrix_rank(W, tol=1e-9 * np.linalg.norm(W, 2)) == 6 and value > 1e-9), value


@pytest.mark.parametrize("name", ["ipanema3", "cable_robot_simulator", "cogiro"])
def test_wrench_closure_verdicts_equal_a_per_pose_lp(name: str) -> None:
    robot = load_robot(name, kind="spatial")
    poses = random_poses(robot, 300, seed=5)
    if name == "cogiro":   # a suspended robot: closure only where the upper platform anchors rise above the exits
        poses = Pose(np.column_stack([poses.position[:, :2] * 0.6, np.linspace(4.3, 5.2, 300)]), poses.rotation)
    result = wrench_closure(robot, poses)
    verdicts, values = zip(*(closure_lp(W) for W in robot.structure_matrix(poses)))
    np.testing.assert_array_equal(result.holds, np.array(verdicts))
    assert 0 < np.count_nonzero(result.holds) < len(poses)           # the sample sees both verdicts
    # where closure holds the margins agree: the LP's t is min T / mean T of the most even null-space tensions
    holds = result.holds
    np.testing.assert_allclose(result.margin[holds], np.array(values)[holds], rtol=1e-7, atol=1e-9)
    assert np.all(result.margin[~holds] <= 1e-9) and np.all(result.margin <= 1.0 + 1e-12)
    assert result.details["n_lp_only"] == 0


def test_segment_distances_equal_brute_force_sampling() -> None:
    """Sampling k points per segment finds a pair within half a spacing of each closest point, so the sampled
    minimum lies in [d, d + (|d1| + |d2|) / (2 (k - 1))]."""
    rng = np.random.default_rng(3)
    p0, p1, q0, q1 = (rng.normal(size=(100, 3)) for _ in range(4))
    q1[:20] = q0[:20] + 2.0 * (p1[:20] - p0[:20])           # parallel pairs
    q0[20:30] = p0[20:30] + 0.3 * (p1[20:30] - p0[20:30])   # crossing pairs (distance 0)
    exact = segment_distances(p0, p1, q0, q1)
    k = 401
    t = np.linspace(0.0, 1.0, k)
    for i in range(100):
        a = p0[i] + t[:, None] * (p1[i] - p0[i])
        b = q0[i] + t[:, None] * (q1[i] - q0[i])
        sampled = np.sqrt(((a[:, None] - b[None]) ** 2).sum(-1)).min()
        slack = (np.linalg.norm(p1[i] - p0[i]) + np.linalg.norm(q1[i] - q0[i])) / (2 * (k - 1))
        assert exact[i] - 1e-12 <= sampled <= exact[i] + slack
    assert np.all(exact[20:30] <= 1e-12)


def hull_samples(polytope: Polytope, count: int) -> np.ndarray:
    """Points on the polytope's boundary triangles on a barycentric grid of ``count`` steps per edge."""
    u, v = np.meshgrid(np.arange(count + 1), np.arange(count + 1))
    keep = u + v <= count
    u, v = u[keep] / count, v[keep] / count
    tri = polytope.triangles
    return (tri[:, None, 0] + u[None, :, None] * (tri[:, None, 1] - tri[:, None, 0])
            + v[None, :, None] * (tri[:, None, 2] - tri[:, None, 0])).reshape(-1, 3)


def sampled_distances(robot: SpatialRobot, pose: Pose, k: int = 401, steps: int = 25) -> tuple[np.ndarray,
                                                                                           np.ndarray]:
    """Brute-force cable distances at one pose: the least distance between ``k`` points of each straight cable
    and ``k`` of every other (off the diagonal), and between a cable's points and points of the boundary of the
    platform's hull without that cable's anchor on a barycentric grid of ``steps`` per edge (the diagonal).
    Every sample is a point of a cable or of the body (a cable through the body crosses its boundary), so the
    sampled value is never below the exact one, and it exceeds it by at most the returned slack: half of each
    segment's sample spacing, plus the triangle grid's spacing (longest edge / steps) for the body."""
    from taut.robots.interference import platform_polytopes

    polytopes = platform_polytopes(robot.platform_anchors, robot.platform_anchors)
    t = np.linspace(0.0, 1.0, k)
    ends = robot.anchor_points(pose)
    cables = ends[:, None] + t[None, :, None] * (robot.frame_anchors - ends)[:, None]
    spacing = np.linalg.norm(robot.frame_anchors - ends, axis=1) / (2 * (k - 1))
    n = robot.n_cables
    sampled, slack = np.empty((n, n)), spacing[:, None] + spacing[None, :]
    for i in range(n):
        for j in range(i + 1, n):
            sampled[i, j] = sampled[j, i] = np.sqrt(((cables[i][:, None] - cables[j][None]) ** 2).sum(-1)).min()
        body = hull_samples(polytopes[i], steps) @ pose.rotation.T + pose.position
        sampled[i, i] = np.sqrt(((cables[i][:, None] - body[None]) ** 2).sum(-1)).min()
        edge = np.linalg.norm(np.diff(polytopes[i].triangles, axis=1, append=polytopes[i].triangles[:, :1]),
                              axis=-1).max()
        slack[i, i] = spacing[i] + edge / steps
    return sampled, slack


def test_cable_distances_of_cogiro_equal_brute_force_sampling() -> None:
    robot = load_robot("cogiro")
    poses = random_poses(robot, 3, seed=8, tilt=0.6)
    distances = robot.cable_distances(poses)
    np.testing.assert_allclose(distances, distances.transpose(0, 2, 1))
    for pose, matrix in zip(poses, distances):
        sampled, slack = sampled_distances(robot, pose)
        assert np.all(matrix - 1e-12 <= sampled) and np.all(sampled <= matrix + slack)


def test_interference_free_verdicts_and_margins_equal_brute_force_sampling() -> None:
    """The least exact distance over every cable pair and cable-body pair lies in [min(sampled - slack),
    min(sampled)] (:func:`sampled_distances`), so the margin, that distance less the clearance, does too; the
    sampling decides "interferes" wherever its least distance is below the clearance and "free" wherever
    min(sampled - slack) is above it, and there the verdicts must agree."""
    robot = load_robot("cogiro")
    poses = random_poses(robot, 12, seed=13, tilt=0.8)
    bounds = [sampled_distances(robot, pose, k=201, steps=15) for pose in poses]
    upper = np.array([sampled.min() for sampled, _ in bounds])
    lower = np.array([(sampled - slack).min() for sampled, slack in bounds])
    decided = {True: 0, False: 0}
    for clearance in (0.0, 0.05):
        result = interference_free(robot, poses, clearance=clearance)
        assert np.all(lower - clearance - 1e-12 <= result.margin) and np.all(result.margin <= upper - clearance + 1e-12)
        for verdict, sure in ((False, upper < clearance), (True, lower > clearance)):
            np.testing.assert_array_equal(result.holds[sure], verdict)
            decided[verdict] += int(np.count_nonzero(sure))
    assert decided[True] >= 3 and decided[False] >= 5       # the sample sees both verdicts, decided


def test_a_cable_through_the_platform_has_distance_zero_and_interferes() -> None:
    """A cube platform whose cable 0 leaves its bottom corner towards an anchor straight above through the cube."""
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (0.0, 1.0)])
    frame = np.array([[-0.4, -0.4, 5.0], [8, 8, 5], [-8, 8, 5], [8, -8, 5], [-8, -8, 5], [8, 0, 5], [0, 8, 5],
                      [-8, 0, 5]], dtype=float)
    robot = SpatialRobot(frame, corners, 10.0)
    pose = Pose([0.0, 0.0, 1.0], np.eye(3))
    assert robot.cable_distances(pose)[0, 0] == 0.0
    result = interference_free(robot, pose, clearance=0.0)
    assert not result.holds[0] and tuple(result.details["closest_pair"][0]) == (0, 0)
    # turned so that the cable leaves the corner outwards, it clears the body
    away = Pose([3.0, 3.0, 1.0], np.eye(3))
    assert robot.cable_distances(away)[0, 0] > 0.1


def test_dynamic_feasibility_is_the_capacity_margin_of_the_newton_euler_wrench_at_each_vertex() -> None:
    robot = load_robot("cogiro")
    poses = random_poses(robot, 40, seed=2, tilt=0.2)
    half = np.array([1.0, 0.0, 2.0, 0.0, 0.0, 0.3])
    result = dynamic_feasible(robot, poses, half, payload=20.0)
    vertices = result.details["accelerations"]
    assert len(vertices) == 8
    dynamics = SpatialDynamics(robot).with_body(SpatialDynamics(robot).body.with_point_mass(20.0))
    least = np.full(len(poses), np.inf)
    for acceleration in vertices:
        wrenches = np.array([dynamics.wrench(p, R, np.zeros(6), acceleration) for p, R in
                             zip(poses.position, poses.rotation)])
        least = np.minimum(least, wrench_feasible(robot, poses, wrenches, method="lp").margin)
    np.testing.assert_allclose(result.margin, least, rtol=0, atol=1e-5)
    # no acceleration is the static condition; more acceleration, less margin
    at_rest = dynamic_feasible(robot, poses, np.zeros(6), payload=20.0)
    np.testing.assert_allclose(at_rest.margin, static(robot, poses, payload=20.0).margin, atol=1e-9)
    assert np.all(result.margin <= at_rest.margin + 1e-9)


def test_static_and_wrench_feasible_are_the_feasibility_of_their_wrenches() -> None:
    robot = load_robot("cogiro")
    poses = random_poses(robot, 100, seed=4)
    plain = static(robot, poses, payload=10.0)
    np.testing.assert_array_equal(plain.margin, wrench_feasible(robot, poses, payload=10.0).margin)
    boxed = wrench_feasible_condition(robot, poses, payload=10.0, wrench_box=(-np.full(6, 20.0), np.full(6, 20.0)))
    assert np.all(boxed.margin <= plain.margin + 1e-9) and np.any(boxed.margin < plain.margin - 1.0)


def test_intersection_of_conditions_on_a_grid_is_each_conditions_verdict_together() -> None:
    robot = load_robot("cogiro")
    grid = PositionGrid.covering(*default_bounds(robot), 0.9)
    both = grid_workspace(robot, grid, conditions=("static", "interference-free"), clearance=0.3)
    alone = [grid_workspace(robot, grid, conditions=(name,), clearance=0.3) for name in ("static",
                                                                                        "interference-free")]
    np.testing.assert_array_equal(both.feasible, alone[0].feasible & alone[1].feasible)
    for single in alone:
        name = single.conditions[0]
        np.testing.assert_array_equal(both.margins[name], single.margins[name])
    assert both.volume < min(single.volume for single in alone)      # a clearance of 0.3 m removes cells
    table = both.table()
    assert {"margin_static_N", "margin_interference_free_m"} <= set(table)
    summary = both.summary()
    assert summary["conditions"] == ["static", "interference-free"]
    assert summary["feasible_cells_by_condition"]["static"] == int(np.count_nonzero(alone[0].feasible))


def test_connected_component_holds_the_home_cell_and_nothing_disconnected() -> None:
    robot = load_robot("cogiro")
    grid = PositionGrid.covering([0, 0, 0], [1, 1, 1], 0.1)
    cells = np.zeros(grid.shape, dtype=bool)
    cells[1:4, 1:4, 1:4] = True          # the home blob
    cells[6:9, 6:9, 6:9] = True          # another, not touching it
    cells[4, 4, 4] = True                # touches the home blob at a corner only: connected
    workspace = GridWorkspace(robot, grid, np.eye(3)[None], cells, np.zeros(grid.shape), {}, 0, 0, 0.0)
    component = workspace.connected([0.25, 0.25, 0.25])
    assert np.count_nonzero(component) == 28 and not component[7, 7, 7] and component[4, 4, 4]
    assert not workspace.connected([0.05, 0.05, 0.05]).any()          # an infeasible home cell
    with pytest.raises(WorkspaceError, match="home must be a position"):
        workspace.connected([2.0, 0.0, 0.0])


def test_orientation_workspace_is_each_orientations_verdict() -> None:
    robot = load_robot("cogiro")
    rotations = orientation_grid(20.0, 10.0)
    assert len(rotations) == 125
    position = [2.0, 1.0, 3.5]
    found = orientation_workspace(robot, position, rotations, ("static", "interference-free"))
    for k in range(0, 125, 12):
        pose = Pose(position, rotations[k])
        single = evaluate_conditions(robot, pose, ("static", "interference-free"))
        assert bool(jointly(single)[0]) == bool(found.holds[k])
    assert 0.0 < found.fraction < 1.0


def test_pose_metrics_are_the_condition_number_and_the_stiffness_at_the_margins_tensions() -> None:
    robot = load_robot("cogiro").with_cable_model("elastic")
    poses = random_poses(robot, 40, seed=6, tilt=0.1)
    metrics = pose_metrics(robot, poses)
    np.testing.assert_allclose(metrics.dexterity, np.linalg.cond(robot.structure_matrix(poses)), rtol=1e-10)
    feasibility = wrench_feasible(robot, poses)
    usable = feasibility.feasible
    assert usable.any()
    expected = platform_stiffness(robot, poses[np.flatnonzero(usable)], feasibility.tensions[usable]).smallest
    np.testing.assert_allclose(metrics.smallest_stiffness[usable], expected)
    np.testing.assert_array_equal(metrics.capacity_margin, feasibility.margin)   # LP-checked in test_workspace.py
    assert np.all(np.isnan(metrics.smallest_stiffness[~usable]))
    assert np.all(np.isnan(pose_metrics(load_robot("cogiro"), poses).smallest_stiffness))   # ideal cables


def test_bad_condition_requests_name_the_argument() -> None:
    robot = load_robot("cogiro")
    pose = Pose([0.0, 0.0, 2.0], np.eye(3))
    with pytest.raises(WorkspaceError, match="conditions must be distinct names"):
        evaluate_conditions(robot, pose, ("static", "static"))
    with pytest.raises(WorkspaceError, match="needs a set of accelerations"):
        evaluate_conditions(robot, pose, ("dynamic-feasible",))
    with pytest.raises(WorkspaceError, match="clearance must be a number"):
        interference_free(robot, pose, clearance=-1.0)
    with pytest.raises(WorkspaceError, match="half-widths must be 6 finite numbers >= 0"):
        dynamic_feasible(robot, pose, [-1.0, 0, 0, 0, 0, 0])


def test_cli_conditions_write_their_margins_and_the_connected_volume(tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    common = ["--step", "0.8", "--no-plots", "--quiet", "--format", "csv"]
    assert main(["workspace", "cogiro", "--condition", "static", "--condition", "interference-free",
                 "--out", str(tmp_path / "a"), *common]) == 0
    output = capsys.readouterr().out
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["conditions"] == ["static", "interference-free"]
    assert summary["connected_to_home"]["volume_m3"] <= summary["volume_m3"] + 1e-9
    assert "connected to home" in output and "cells meeting each condition" in output
    header = (tmp_path / "a" / "workspace.csv").read_text().splitlines()[0]
    assert "margin_interference_free_m" in header
    assert main(["workspace", "cogiro", "--condition", "dynamic-feasible", "--acceleration-box", "0.5,0.5,0.5,0,0,0",
                 "--out", str(tmp_path / "b"), *common]) == 0
    for argv, message in ((["--condition", "dynamic-feasible"], "--acceleration-box goes with"),
                          (["--acceleration-box", "1,1,1,0,0,0"], "--acceleration-box goes with"),
                          (["--home", "100,0,0"], "home must be a position")):
        assert main(["workspace", "cogiro", *argv, "--out", str(tmp_path / "c"), *common]) == 2
        assert message in capsys.readouterr().err


def test_cli_wrench_closure_volume_and_cells_against_the_library_and_a_per_cell_lp(tmp_path: Path) -> None:
    """``taut workspace ipanema3 --condition wrench-closure``: the volume and its bracket are the library's, and
    the verdicts of 80 cells of the written table are the closure LP's at their centres."""
    assert main(["workspace", "ipanema3", "--condition", "wrench-closure", "--step", "0.5", "--no-plots", "--quiet",
                 "--format", "csv", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    robot = load_robot("ipanema3", kind="spatial")
    expected = grid_workspace(robot, PositionGrid.covering(*default_bounds(robot), 0.5), conditions=("wrench-closure",))
    assert summary["volume_m3"] == expected.volume and summary["volume_bounds_m3"] == list(expected.volume_bounds)
    assert 0 < summary["feasible_cells"] < summary["cells"]
    table = np.genfromtxt(tmp_path / "workspace.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    rows = np.random.default_rng(1).choice(len(table), 80, replace=False)
    for row in table[rows]:
        W = robot.structure_matrix(Pose([row["x_m"], row["y_m"], row["z_m"]], np.eye(3)))
        assert closure_lp(W)[0] == (str(row["feasible"]).lower() == "true")


def test_cli_offers_the_conditions_the_library_has() -> None:
    from taut.workspace import command

    assert command.CONDITIONS == CONDITIONS
