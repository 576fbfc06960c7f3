"""Kinematics from and to cable lengths: forward kinematics, swivel pulleys, sensitivity, length rates.

Every check is against something independent of the code it checks: the inverse kinematics it inverts
(IK -> FK round trips), finite differences (W = -(dl/dxi)^T, l' and l''), a root-finding construction of the
pulley's tangent point, scipy's least squares and rotations, WireX's published numbers, a Monte Carlo of
noisy solves, and the first-order theory of least squares (the residual of a mis-measured cable).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq, least_squares
from scipy.spatial.transform import Rotation

from taut.control.trajectory import PoseWaypoints
from taut.errors import KinematicsError, RobotModelError
from taut.robots import Pose, SpatialRobot, from_caspr, load_robot, robot_from_dict
from taut.robots import forward_kinematics as fk
from taut.robots import kinematics as kin
from taut.robots.kinematics_kernels import length_residual, turn
from taut.robots.pulleys import SwivelPulleys

SPATIAL = ("cogiro", "ipanema3", "caroca", "cable_robot_simulator")
PLANAR = ("point_mass_4cable", "platform_3cable", "paper", "crane")
CASPR = "tests/data/caspr"


def with_pulleys(robot: SpatialRobot, radius: float = 0.05) -> SpatialRobot:
    """The robot with a swivel pulley of ``radius`` at every exit, the cable arriving along its pillar: up
    (+z) to an exit above the frame's mid-height, down (-z) to one below it."""
    heights = robot.frame_anchors[:, 2]
    up = heights >= 0.5 * (heights.min() + heights.max())
    axes = np.where(up[:, None], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0])
    return robot.with_pulleys(axes, radius)


def random_poses(robot: SpatialRobot, count: int, rng: np.random.Generator, max_angle: float = 0.5) -> Pose:
    """Positions in the middle 60 % of the frame's box (down to the floor), rotations up to ``max_angle``."""
    low, high = robot.frame_anchors.min(axis=0), robot.frame_anchors.max(axis=0)
    low[2] = min(low[2], 0.0)
    middle, half = (low + high) / 2, 0.3 * (high - low)
    axes = rng.normal(size=(count, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    rotations = Rotation.from_rotvec(axes * rng.uniform(0, max_angle, (count, 1))).as_matrix()
    return Pose(rng.uniform(middle - half, middle + half, size=(count, 3)), rotations)


def pose_errors(found: Pose, truth: Pose) -> tuple[np.ndarray, np.ndarray]:
    """Position error (m) and rotation error angle (rad, scipy's log map) of each pose."""
    angle = Rotation.from_matrix(found.rotation @ np.swapaxes(truth.rotation, -1, -2)).magnitude()
    return np.linalg.norm(found.position - truth.position, axis=-1), angle


def twisted(pose: Pose, twist: np.ndarray, h: float) -> Pose:
    """The pose moved by ``h`` along the twist ``(v, omega)`` (base frame): ``p + h v``, ``exp(h [omega]) R``."""
    rotation = (Rotation.from_rotvec(h * twist[3:]) * Rotation.from_matrix(pose.rotation)).as_matrix()
    return Pose(pose.position + h * twist[:3], rotation)


# --------------------------------------------------------------- round trips
@pytest.mark.parametrize("pulleys", [False, True], ids=["straight", "pulleys"])
@pytest.mark.parametrize("name", SPATIAL)
def test_spatial_round_trip_from_the_lengths_alone(name: str, pulleys: bool) -> None:
    """IK -> cold FK recovers 50 random poses to 1e-9 m and 1e-9 rad, with zero residual."""
    robot = load_robot(name, kind="spatial")
    robot = with_pulleys(robot) if pulleys else robot
    poses = random_poses(robot, 50, np.random.default_rng(11))
    result = robot.forward_kinematics(robot.lengths(poses))
    position_error, angle_error = pose_errors(result.pose, poses)
    assert np.all(result.status == "converged")
    assert position_error.max() <= 1e-9 and angle_error.max() <= 1e-9
    assert result.max_residual.max() <= 1e-12
    assert np.all(result.consistent(1e-9))
    # one length vector at a time gives the batch's answer
    single = robot.forward_kinematics(robot.lengths(poses[3]))
    assert single.status == "converged" and isinstance(single.iterations, int)
    np.testing.assert_allclose(single.pose.position, result.pose.position[3], atol=1e-12)


@pytest.mark.parametrize("name", SPATIAL)
def test_warm_started_tracker_follows_a_trajectory(name: str) -> None:
    """The loop's solver, warm-started from its last pose, follows 1 kHz samples of a move exactly."""
    robot = with_pulleys(load_robot(name, kind="spatial"))
    start = random_poses(robot, 2, np.random.default_rng(5), 0.3)
    path = PoseWaypoints.from_euler_xyz([0.0, 1.0], np.concatenate([
        np.concatenate([start.position, Rotation.from_matrix(start.rotation).as_euler("XYZ")], axis=1)]))
    tracker = fk.PoseTracker(robot, start[0])
    for t in np.arange(0.0, 1.0, 1e-3):
        truth = path(t)
        assert tracker.update(robot.lengths(Pose(truth.position, truth.rotation))) == "converged"
        assert np.linalg.norm(tracker.position - truth.position) <= 1e-9
        assert Rotation.from_matrix(tracker.rotation @ truth.rotation.T).magnitude() <= 1e-9
        assert tracker.iterations <= 6


@pytest.mark.parametrize("name", PLANAR)
def test_planar_round_trip(name: str) -> None:
    """IK -> FK from a guess 1 mm / 1 mrad off (ten control periods of motion) recovers the state to 1e-9,
    at states around the robot's working point where W is not near-singular (cond(W) < 1e4: near a
    singularity two poses of nearly the same lengths meet, which a robot with as many cables as states
    has; the paper's own trajectory passes within cond 7.8e6 of one at t = 14.2 s); redundant robots from
    the lengths alone too."""
    robot = load_robot(name, kind="planar")
    centre = {"point_mass_4cable": [0.0, 1.0], "platform_3cable": [0.1, 0.8, 0.1],
              "paper": [0.35, 0.55, 0.0, 0.0, 1.6, 0.0], "crane": [0.35, 0.55, 0.0, 0.0, 1.6, 0.0]}[name]
    rng = np.random.default_rng(2)
    states = np.array(centre) + rng.normal(scale=0.05, size=(60, robot.n_dof))
    singular_values = np.linalg.svd(robot.structure_matrix(states), compute_uv=False)
    states = states[singular_values[:, -1] * 1e4 > singular_values[:, 0]][:20]
    assert len(states) == 20
    lengths = robot.lengths(states)
    result = robot.forward_kinematics(lengths, states + rng.normal(scale=1e-3, size=states.shape))
    assert np.all(result.status == "converged")
    np.testing.assert_allclose(result.pose, states, atol=1e-9, rtol=0)
    if robot.n_cables > robot.n_dof:
        cold = robot.forward_kinematics(lengths)
        np.testing.assert_allclose(cold.pose, states, atol=1e-9, rtol=0)


def test_wirex_ipanema1_design_case() -> None:
    """WireX's IPAnema1Design (frame 4 x 3 x 2 m, platform 0.12 m square): its unit tests' lengths and
    structure matrix at (0.1, 0.2, 1) with R = I (WireX ``WiPy/unittest``, compliance 644), and the pose
    recovered from those lengths alone (WireX asks 1e-6; here 1e-9)."""
    half = 0.06
    square = [(-half, half, 0), (half, half, 0), (half, -half, 0), (-half, -half, 0)]
    corners = [(-2, 1.5), (2, 1.5), (2, -1.5), (-2, -1.5)]
    frame = [(x, y, 2.0) for x, y in corners] + [(x, y, 0.0) for x, y in corners]
    robot = SpatialRobot(frame, square + square, 1.0, name="IPAnema1Design")
    pose = Pose([0.1, 0.2, 1.0], np.eye(3))
    wirex_lengths = [2.5882812830138846, 2.433762519228201, 2.659924810967408, 2.8019992862240346] * 2
    np.testing.assert_allclose(robot.lengths(pose), wirex_lengths, rtol=0, atol=1e-14)
    wirex_first_row = [-0.7881678136715315, 0.4790823965454407, 0.3863567714076135, 0.023181406284456807,
                       0.023181406284456807, 0.018545125027565453]
    np.testing.assert_allclose(robot.structure_matrix(pose)[:, 0], wirex_first_row, rtol=0, atol=1e-14)
    result = robot.forward_kinematics(wirex_lengths)
    assert result.status == "converged"
    position_error, angle_error = pose_errors(result.pose, pose)
    assert position_error <= 1e-9 and angle_error <= 1e-9


def test_compiled_solver_agrees_with_scipy_least_squares() -> None:
    """On noisy (inconsistent) lengths the least-squares pose of the compiled solver is scipy's (a
    finite-difference Jacobian over a rotation-vector chart: independent of J = -W^T): poses to 1e-9,
    residuals to 1e-10, and its own gradient ``W f`` vanishes to 1e-11."""
    robot = with_pulleys(load_robot("ipanema3", kind="spatial"))
    rng = np.random.default_rng(8)
    for pose in (random_poses(robot, 5, rng)[k] for k in range(5)):
        lengths = robot.lengths(pose) + rng.normal(scale=2e-3, size=robot.n_cables)
        result = robot.forward_kinematics(lengths, pose)

        def residual(x: np.ndarray, pose: Pose = pose, lengths: np.ndarray = lengths) -> np.ndarray:
            return robot.lengths(Pose(x[:3], Rotation.from_rotvec(x[3:]).as_matrix() @ pose.rotation)) - lengths

        reference = least_squares(residual, np.concatenate([pose.position, np.zeros(3)]), jac="3-point",
                                  xtol=1e-15, ftol=1e-15, gtol=1e-15)
        np.testing.assert_allclose(result.pose.position, reference.x[:3], atol=1e-9)
        expected = Rotation.from_rotvec(reference.x[3:]).as_matrix() @ pose.rotation
        assert Rotation.from_matrix(result.pose.rotation @ expected.T).magnitude() <= 1e-9
        np.testing.assert_allclose(result.length_residual, reference.fun, atol=1e-10)
        assert np.abs(robot.structure_matrix(result.pose) @ result.length_residual).max() <= 1e-11


@pytest.mark.parametrize("pulleys", [False, True], ids=["straight", "pulleys"])
@pytest.mark.parametrize("name", SPATIAL)
def test_compiled_residual_is_the_robots_lengths_and_structure_matrix(name: str, pulleys: bool) -> None:
    """The solver's own lengths and Jacobian (written for the compiled kernel) are SpatialRobot's: residual
    ``l(pose) - measured`` and ``J = -W^T`` with its rotation columns over the platform's size."""
    robot = load_robot(name, kind="spatial")
    robot = with_pulleys(robot) if pulleys else robot
    axes, radii = fk._pulley_arrays(robot)
    scale = fk.platform_scale(robot)
    poses = random_poses(robot, 10, np.random.default_rng(13))
    measured = np.full(robot.n_cables, 3.0)
    residual, jacobian = np.empty(robot.n_cables), np.empty((robot.n_cables, 6))
    for k in range(len(poses)):
        pose = poses[k]
        assert length_residual(measured, np.ascontiguousarray(pose.rotation), np.ascontiguousarray(pose.position),
                               robot.frame_anchors, robot.platform_anchors, axes, radii, scale, residual,
                               jacobian) == 0
        np.testing.assert_allclose(residual, robot.lengths(pose) - measured, rtol=0, atol=1e-13)
        expected = -robot.structure_matrix(pose).T
        expected[:, 3:] /= scale
        np.testing.assert_allclose(jacobian, expected, rtol=0, atol=1e-13)


def test_exponential_map_is_scipys() -> None:
    rng = np.random.default_rng(4)
    rotation = Rotation.from_rotvec([0.3, -0.2, 0.9]).as_matrix()
    out = np.empty((3, 3))
    for phi in np.concatenate([rng.normal(size=(20, 3)), 1e-7 * rng.normal(size=(5, 3)), np.zeros((1, 3))]):
        turn(rotation, phi, out)
        np.testing.assert_allclose(out, Rotation.from_rotvec(phi).as_matrix() @ rotation, atol=2e-15)


# ------------------------------------------------------- inconsistent lengths
def test_a_mis_measured_cable_shows_in_the_residual_as_least_squares_predicts() -> None:
    """5 mm added to cable 3 of an 8-cable robot: the solve converges, the residual is the part of the
    error outside the range of J, ``(I - J J^+) delta`` to first order (the rest moves the pose), and the
    lengths are reported inconsistent; the exact lengths are consistent."""
    robot = load_robot("cogiro", kind="spatial")
    pose = Pose([0.5, -0.3, 2.0], Rotation.from_rotvec([0.05, 0.0, 0.2]).as_matrix())
    error = np.zeros(8)
    error[3] = 5e-3
    result = robot.forward_kinematics(robot.lengths(pose) + error)
    assert result.status == "converged"
    jacobian = -robot.structure_matrix(pose).T
    expected = -(np.eye(8) - jacobian @ np.linalg.pinv(jacobian)) @ error   # residual = l(x) - measured
    np.testing.assert_allclose(result.length_residual, expected, atol=5e-6)  # second order: ~delta^2 / l
    assert result.max_residual > 1e-3
    assert not result.consistent(1e-4)
    assert robot.forward_kinematics(robot.lengths(pose)).consistent(1e-9)


def test_a_slack_cable_is_reported_not_hidden() -> None:
    """A cable paid out 0.3 m more than the pose needs (slack): the least-squares pose leaves a residual of
    the order of the slack and the lengths are not consistent at encoder accuracy."""
    robot = load_robot("caroca", kind="spatial")
    pose = Pose([0.2, 0.4, 1.2], np.eye(3))
    lengths = robot.lengths(pose)
    lengths[5] += 0.3
    result = robot.forward_kinematics(lengths)
    assert result.max_residual > 0.05
    assert not result.consistent(1e-3)


def test_singular_pose_is_reported() -> None:
    """Six vertical cables hold a platform: their lengths fix z and two tilts but not x, y, yaw."""
    platform = [(0.3, 0, 0), (0, 0.3, 0), (-0.3, 0, 0), (0, -0.3, 0), (0.2, 0.2, 0.1), (-0.2, -0.2, 0.1)]
    frame = [(x, y, z + 5.0) for x, y, z in platform]
    robot = SpatialRobot(frame, platform, 1.0)
    result = robot.forward_kinematics(np.full(6, 5.0), Pose([0.01, 0.0, 0.0], np.eye(3)))
    assert result.status == "singular"


def test_a_solve_cut_short_is_not_converged_and_the_tracker_keeps_its_pose() -> None:
    """One step from a guess 0.3 m and 0.2 rad off cannot meet the 1e-10 m step test: the solve says
    ``not-converged`` (batch and single alike) with a residual far above round-off, never ``converged``; with
    its steps the same solve converges; a tracker whose update is cut short keeps its last pose."""
    robot = load_robot("cogiro", kind="spatial")
    poses = random_poses(robot, 4, np.random.default_rng(17))
    lengths = robot.lengths(poses)
    guess = Pose(poses.position + [0.3, -0.2, 0.1],
                 Rotation.from_rotvec([0.2, 0.0, 0.0]).as_matrix() @ poses.rotation)
    short = robot.forward_kinematics(lengths, guess, max_iterations=1)
    assert np.all(short.status == "not-converged") and not np.any(short.converged)
    assert np.all(short.max_residual > 1e-4)
    single = robot.forward_kinematics(lengths[0], guess[0], max_iterations=1)
    assert single.status == "not-converged" and not single.converged
    full = robot.forward_kinematics(lengths, guess)
    assert np.all(full.status == "converged")
    position_error, angle_error = pose_errors(full.pose, poses)
    assert position_error.max() <= 1e-9 and angle_error.max() <= 1e-9
    tracker = fk.PoseTracker(robot, guess[0], max_iterations=1)
    assert tracker.update(np.ascontiguousarray(lengths[0])) == "not-converged"
    np.testing.assert_array_equal(tracker.position, guess[0].position)
    np.testing.assert_array_equal(tracker.rotation, guess[0].rotation)


def test_bad_input_is_refused_naming_the_argument() -> None:
    robot = load_robot("cogiro", kind="spatial")
    for lengths, message in ((np.ones(7), "one per cable"), ([1.0] * 7 + [np.nan], "finite"),
                             ([1.0] * 7 + [-1.0], ">= 0"), ("abc", "numeric")):
        with pytest.raises(KinematicsError, match=f"lengths.*{message}"):
            robot.forward_kinematics(lengths)
    with pytest.raises(KinematicsError, match="guess must be"):
        robot.forward_kinematics(np.full(8, 6.0), guess=np.zeros(3))  # type: ignore[arg-type]
    with pytest.raises(KinematicsError, match="3 poses for 2"):
        robot.forward_kinematics(np.full((2, 8), 6.0), Pose(np.zeros((3, 3)), np.eye(3)))
    with pytest.raises(KinematicsError, match="length_covariance"):
        kin.pose_covariance(robot, Pose([0, 0, 2.0], np.eye(3)), np.ones(3))
    with pytest.raises(KinematicsError, match="positive semi-definite"):
        kin.pose_covariance(robot, Pose([0, 0, 2.0], np.eye(3)), -np.eye(8))


# ------------------------------------------------------------------ pulleys
@pytest.mark.parametrize("name", SPATIAL)
def test_pulley_structure_matrix_is_minus_length_gradient(name: str) -> None:
    """With pulleys, W = -(dl/dxi)^T by central differences in twist coordinates, and W's force columns
    point from each platform anchor to where its cable leaves its pulley (unit vectors)."""
    robot = with_pulleys(load_robot(name, kind="spatial"))
    poses = random_poses(robot, 8, np.random.default_rng(9))
    h = 1e-6
    for k in range(len(poses)):
        pose = poses[k]
        gradient = np.stack([(robot.lengths(twisted(pose, e, h)) - robot.lengths(twisted(pose, e, -h))) / (2 * h)
                             for e in np.eye(6)], axis=-1)
        W = robot.structure_matrix(pose)
        np.testing.assert_allclose(W, -gradient.T, atol=2e-8)
        np.testing.assert_allclose(np.linalg.norm(W[:3], axis=0), 1.0, rtol=1e-12)
        assert np.all(robot.lengths(pose) > load_robot(name, kind="spatial").lengths(pose))


@pytest.mark.parametrize("name", SPATIAL)
def test_pulley_radius_to_zero_is_the_straight_model(name: str) -> None:
    """Lengths and W over a pulley of radius r differ from the straight ones by O(r)."""
    straight = load_robot(name, kind="spatial")
    poses = random_poses(straight, 20, np.random.default_rng(3))
    for radius in (1e-3, 1e-6, 1e-9):
        robot = with_pulleys(straight, radius)
        assert np.abs(robot.lengths(poses) - straight.lengths(poses)).max() <= 4 * radius
        assert np.abs(robot.structure_matrix(poses) - straight.structure_matrix(poses)).max() <= 10 * radius


@pytest.mark.slow
def test_pulley_length_against_the_tangent_point_found_by_root_finding() -> None:
    """An independent construction: on the pulley's circle (in the plane of the axis and the anchor), the
    exit point C(beta) where the free cable is tangent, ``(C - B) . (C - M) = 0``, found by brentq on the
    wrap angle; the length is ``r beta + |B - C|``.  Anchors on every side of the pulley, wraps up to 1.9 pi."""
    rng = np.random.default_rng(12)
    radius = 0.3
    axis = np.array([0.2, -0.3, 0.9])
    axis /= np.linalg.norm(axis)
    pulleys = SwivelPulleys([axis], [radius], ["1"])
    side = np.cross(axis, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    for _ in range(200):
        rho, height = rng.uniform(0.0, 3.0), rng.uniform(-3.0, 3.0)
        turned = Rotation.from_rotvec(axis * rng.uniform(0, 2 * np.pi)).apply(side)
        anchor = rho * turned + height * axis          # B - a
        centre = radius * turned
        if np.linalg.norm(anchor - centre) <= 1.05 * radius or rho < 1e-3:
            continue

        def exit_point(beta: float, turned: np.ndarray = turned) -> np.ndarray:
            return radius * (1 - np.cos(beta)) * turned + radius * np.sin(beta) * axis

        def tangency(beta: float, anchor: np.ndarray = anchor, centre: np.ndarray = centre) -> float:
            c = exit_point(beta)
            return float((c - anchor) @ (c - centre)) / radius

        # going round from the entry point, the free cable first clears the pulley where it is tangent
        betas = np.linspace(1e-9, 2 * np.pi - 1e-9, 4001)
        exits = radius * (1 - np.cos(betas))[:, None] * turned + radius * np.sin(betas)[:, None] * axis
        values = np.einsum("ki,ki->k", exits - anchor, exits - centre) / radius    # tangency on the grid
        clear = np.flatnonzero(values[:-1] * values[1:] <= 0)
        beta = brentq(tangency, betas[clear[0]], betas[clear[0] + 1], xtol=1e-15) if values[0] > 0 else 0.0
        expected = radius * beta + np.linalg.norm(anchor - exit_point(beta))
        route = pulleys.route(-anchor.reshape(1, 3, 1))
        np.testing.assert_allclose(route.lengths[0, 0], expected, rtol=0, atol=1e-10)
        np.testing.assert_allclose(route.exits[0, :, 0], exit_point(beta) - anchor, atol=1e-9)


def test_pulley_geometry_refuses_undefined_anchors() -> None:
    robot = load_robot("caroca", kind="spatial").with_pulleys([0.0, 0.0, 1.0], 0.045)
    below = Pose(robot.frame_anchors[2] - robot.platform_anchors[2] - [0, 0, 1.0], np.eye(3))
    with pytest.raises(RobotModelError, match="cable '3'.*swivel axis"):
        robot.lengths(below)
    inside = Pose(robot.frame_anchors[2] - robot.platform_anchors[2] + [0.04, 0, 0.0], np.eye(3))
    with pytest.raises(RobotModelError, match="cable '3'.*inside its pulley"):
        robot.structure_matrix(inside)
    with pytest.raises(RobotModelError, match="pulley of cable '2'.*radius"):
        robot.with_pulleys([0.0, 0.0, 1.0], [0.1, -0.1] + [0.1] * 6)
    with pytest.raises(RobotModelError, match="pulley of cable '1'.*swivel axis"):
        robot.with_pulleys([0.0, 0.0, 0.0], 0.1)


def test_pulleys_from_toml_and_from_caspr() -> None:
    """The robot file's ``pulley`` keys and CASPR's ``base_rotating_pulley`` (CAROCA's cable set
    ``with_rotating_pulleys``: 45 mm pulleys, cables entering upwards) give the same robot."""
    caspr = from_caspr(f"{CASPR}/CAROCA_bodies.xml", f"{CASPR}/CAROCA_cables.xml", "with_rotating_pulleys")
    assert caspr.pulleys is not None
    np.testing.assert_array_equal(caspr.pulleys.radii, 0.045)
    np.testing.assert_array_equal(caspr.pulleys.axes, np.tile([0.0, 0.0, 1.0], (8, 1)))
    straight = load_robot("caroca", kind="spatial")
    document = {"kind": "spatial", "name": "caroca-pulleys", "platform": {"mass": straight.mass},
                "cables": [{"name": name, "frame_anchor": a.tolist(), "platform_anchor": b.tolist(),
                            "pulley": {"axis": [0.0, 0.0, 2.0], "radius": 0.045}}
                           for name, a, b in zip(straight.cable_names, straight.frame_anchors,
                                                 straight.platform_anchors)]}
    robot = robot_from_dict(document)
    poses = random_poses(straight, 10, np.random.default_rng(1))
    np.testing.assert_allclose(robot.lengths(poses), caspr.lengths(poses), atol=1e-12)
    np.testing.assert_allclose(robot.structure_matrix(poses), caspr.structure_matrix(poses), atol=1e-12)
    document["cables"][0]["pulley"] = {"axis": [0.0, 0.0, 1.0], "radius": 0.045, "swivel": 1}
    with pytest.raises(RobotModelError, match=r"cables\[0\]\.pulley\.swivel: unknown key"):
        robot_from_dict(document)
    document["cables"][0]["pulley"] = {"axis": [0.0, 0.0, 1.0], "radius": 0.0}
    with pytest.raises(RobotModelError, match=r"cables\[0\]\.pulley\.radius"):
        robot_from_dict(document)


# -------------------------------------------------------------- sensitivity
def test_pose_covariance_matches_a_monte_carlo_of_noisy_solves() -> None:
    """10^4 solves of lengths with independent noise (sigma = 0.1 mm) on CoGiRo with pulleys: the sample
    covariance of the pose errors (dp, log(R_hat R^T)) matches ``sigma^2 (W W^T)^-1`` entry by entry within
    5 standard errors of a sample covariance, ``sqrt((S_ii S_jj + S_ij^2) / N)``, and the mean error is zero
    within 5 standard errors (the second-order bias, ~sigma^2 / l ~ 1e-9 m, is far below them)."""
    robot = with_pulleys(load_robot("cogiro", kind="spatial"))
    pose = Pose([0.8, -0.5, 2.2], Rotation.from_rotvec([0.05, -0.1, 0.3]).as_matrix())
    sigma, count = 1e-4, 10_000
    rng = np.random.default_rng(21)
    lengths = robot.lengths(pose) + rng.normal(scale=sigma, size=(count, 8))
    result = robot.forward_kinematics(lengths, pose)
    assert np.all(result.status == "converged")
    errors = np.concatenate([result.pose.position - pose.position,
                             Rotation.from_matrix(result.pose.rotation @ pose.rotation.T).as_rotvec()], axis=1)
    predicted = kin.pose_covariance(robot, pose, sigma**2)
    W = robot.structure_matrix(pose)
    np.testing.assert_allclose(predicted, sigma**2 * np.linalg.inv(W @ W.T), rtol=1e-9, atol=0)
    sample = np.cov(errors, rowvar=False)
    scale = np.sqrt((np.outer(np.diag(predicted), np.diag(predicted)) + predicted**2) / count)
    assert np.all(np.abs(sample - predicted) <= 5 * scale)
    assert np.all(np.abs(errors.mean(axis=0)) <= 5 * np.sqrt(np.diag(predicted) / count))
    # the directions: the worst one is hit hardest
    values, vectors = np.linalg.eigh(predicted)
    spread = errors @ vectors[:, -1]
    assert abs(spread.var() / values[-1] - 1) <= 5 * np.sqrt(2 / count)


def test_planar_pose_covariance_matches_a_monte_carlo() -> None:
    robot = load_robot("point_mass_4cable", kind="planar")
    x = np.array([0.1, 1.1])
    sigma, count = 1e-4, 4000
    rng = np.random.default_rng(6)
    result = robot.forward_kinematics(robot.lengths(x) + rng.normal(scale=sigma, size=(count, 4)), x)
    predicted = kin.pose_covariance(robot, x, sigma**2)
    sample = np.cov(result.pose - x, rowvar=False)
    scale = np.sqrt((np.outer(np.diag(predicted), np.diag(predicted)) + predicted**2) / count)
    assert np.all(np.abs(sample - predicted) <= 5 * scale)


# ------------------------------------------------------------- length rates
@pytest.mark.parametrize("pulleys", [False, True], ids=["straight", "pulleys"])
@pytest.mark.parametrize("name", ("cogiro", "cable_robot_simulator"))
def test_length_rates_and_accelerations_against_finite_differences(name: str, pulleys: bool) -> None:
    """Along a move that turns 0.5 rad while it travels, l' = -W^T t and the analytic l'' equal central
    differences of the lengths (h = 1e-4 s: truncation ~h^2 l'''' ~ 1e-8, round-off ~1e-16 l / h^2 ~ 1e-7)."""
    robot = load_robot(name, kind="spatial")
    robot = with_pulleys(robot) if pulleys else robot
    start, end = random_poses(robot, 2, np.random.default_rng(7), 0.25)
    euler = Rotation.from_matrix(np.stack([start.rotation, end.rotation])).as_euler("XYZ")
    path = PoseWaypoints.from_euler_xyz([0.0, 2.0], np.concatenate([np.stack([start.position, end.position]),
                                                                    euler], axis=1))
    h = 1e-4

    def lengths_at(t: float) -> np.ndarray:
        motion = path(t)
        return robot.lengths(Pose(motion.position, motion.rotation))

    for t in (0.3, 0.8, 1.1, 1.7):
        motion = path(t)
        pose = Pose(motion.position, motion.rotation)
        rates = robot.length_rates(pose, motion.twist)
        accelerations = robot.length_accelerations(pose, motion.twist, motion.twist_rate)
        np.testing.assert_allclose(rates, (lengths_at(t + h) - lengths_at(t - h)) / (2 * h), atol=1e-8)
        second = (lengths_at(t + h) - 2 * lengths_at(t) + lengths_at(t - h)) / h**2
        np.testing.assert_allclose(accelerations, second, atol=2e-6)
        assert np.abs(accelerations).max() > 1e-2       # teeth: the move accelerates every cable
        np.testing.assert_allclose(kin.velocity_from_length_rates(robot, pose, rates), motion.twist, atol=1e-10)
    batch = Pose(np.stack([path(0.5).position, path(1.5).position]),
                 np.stack([path(0.5).rotation, path(1.5).rotation]))
    twists = np.stack([path(0.5).twist, path(1.5).twist])
    np.testing.assert_allclose(robot.length_rates(batch, twists)[1], robot.length_rates(batch[1], twists[1]))


@pytest.mark.parametrize("name", PLANAR)
def test_planar_length_rates_and_accelerations_against_finite_differences(name: str) -> None:
    """Along x(t) = x0 + v t + a t^2 / 2 + w sin(3 t) (routes over pulleys on moving, turning bodies for the
    dual-stage robots), l' = -W^T x' and the analytic l'' equal central differences of the lengths
    (h = 1e-4 s: truncation ~h^2 l^(4) ~ 1e-8, round-off ~1e-16 l / h^2 ~ 1e-8)."""
    robot = load_robot(name, kind="planar")
    centre = {"point_mass_4cable": [0.0, 1.0], "platform_3cable": [0.1, 0.8, 0.1],
              "paper": [0.35, 0.55, 0.0, 0.0, 1.6, 0.0], "crane": [0.35, 0.55, 0.0, 0.0, 1.6, 0.0]}[name]
    rng = np.random.default_rng(1)
    x0, (v, a, w) = np.array(centre), rng.normal(scale=0.1, size=(3, robot.n_dof))

    def state(t: float) -> np.ndarray:
        return x0 + v * t + 0.5 * a * t * t + w * np.sin(3 * t)

    h = 1e-4
    for t in (0.1, 0.4):
        x, xdot = state(t), v + a * t + 3 * w * np.cos(3 * t)
        xddot = a - 9 * w * np.sin(3 * t)
        np.testing.assert_allclose(robot.length_rates(x, xdot),
                                   (robot.lengths(state(t + h)) - robot.lengths(state(t - h))) / (2 * h), atol=1e-8)
        second = (robot.lengths(state(t + h)) - 2 * robot.lengths(x) + robot.lengths(state(t - h))) / h**2
        accelerations = robot.length_accelerations(x, xdot, xddot)
        np.testing.assert_allclose(accelerations, second, atol=1e-6)
        assert np.abs(accelerations).max() > 1e-2
    states = np.stack([state(0.1), state(0.2)])
    velocities, rates = np.stack([v, v]), np.stack([a, a])
    np.testing.assert_allclose(robot.length_accelerations(states, velocities, rates)[1],
                               robot.length_accelerations(states[1], v, a), atol=1e-15)


def test_control_and_workspace_use_the_pulleys(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """CAROCA with 45 mm pulleys as a robot file (``pulley`` keys): a 1 s move in the closed loop allocates at
    every tick with the pulley robot's structure matrix at the pose it logs, which differs from the straight
    one, and tracks within 1 mm; the workspace's tensions produce the static wrench through the pulley W."""
    straight = load_robot("caroca", kind="spatial")
    lines = ['kind = "spatial"', 'name = "caroca-pulleys"', "t_min = 0.0", "t_max = 1000.0", "[platform]",
             "mass = 150.0", "inertia = [[6.5, 0.0, 0.0], [0.0, 20.0, 0.0], [0.0, 0.0, 22.5]]"]
    for name, a, b in zip(straight.cable_names, straight.frame_anchors, straight.platform_anchors):
        lines += ["[[cables]]", f'name = "{name}"', f"frame_anchor = {a.tolist()}", f"platform_anchor = {b.tolist()}",
                  "pulley = { axis = [0.0, 0.0, 1.0], radius = 0.045 }"]
    (tmp_path / "robot.toml").write_text("\n".join(lines) + "\n")
    (tmp_path / "move.toml").write_text('[robot]\nfile = "robot.toml"\n[trajectory]\nkind = "waypoints"\n'
                                        "times = [0.1, 0.9]\npoints = [[0.0, 0.0, 1.5, 0.0, 0.0, 0.0], "
                                        "[0.3, -0.2, 1.7, 0.0, 0.0, 0.1]]\n[simulation]\nduration = 1.0\n")
    from taut.config import load_config
    from taut.sim.closed_loop import run_closed_loop

    run = run_closed_loop(load_config(tmp_path / "move.toml"))
    assert run.completed
    robot = load_robot(tmp_path / "robot.toml", kind="spatial")
    log = run.log
    for k in (0, 300, 600, 999):
        rotation = Rotation.from_quat(log["quaternion"][k]).as_matrix()
        np.testing.assert_allclose(log["alloc_W"][k], robot.structure_matrix_at(log["x"][k, :3], rotation),
                                   atol=1e-12)
        assert np.abs(log["alloc_W"][k] - straight.structure_matrix_at(log["x"][k, :3], rotation)).max() > 1e-3
    assert np.abs(log["tracking_error"]).max() < 1e-3
    from taut.workspace import wrench_feasible

    poses = random_poses(straight, 20, np.random.default_rng(4), 0.2)
    result = wrench_feasible(robot, poses)
    held = np.isfinite(result.tensions).all(axis=1)
    assert held.sum() >= 10
    produced = np.einsum("kin,kn->ki", robot.structure_matrix(poses), result.tensions)[held]
    np.testing.assert_allclose(produced, robot.static_wrench(poses)[held], atol=1e-6)
    # the plant the loop integrates holds the platform at rest with those tensions, which the straight cables
    # would not: its dynamics pull through the pulleys too (accelerations to the 1e-6 N of the tensions' fit
    # over the 150 kg and 6.5 kg m^2 of the platform)
    from taut.sim.closed_loop import build_scenario

    plant = build_scenario(load_config(tmp_path / "move.toml")).plant
    straight_wrench = np.einsum("kin,kn->ki", straight.structure_matrix(poses), result.tensions)[held]
    assert np.abs(straight_wrench - robot.static_wrench(poses)[held]).max() > 1e-2
    for k in np.flatnonzero(held):
        state = np.concatenate([poses.position[k], Rotation.from_matrix(poses.rotation[k]).as_quat(), np.zeros(6)])
        assert np.abs(plant.derivative(0.0, state, result.tensions[k])[7:]).max() <= 1e-6


def test_a_sagging_cable_hangs_from_where_it_leaves_its_pulley() -> None:
    """CoGiRo's cables as sagging cables with 50 mm pulleys: the sagging W at a tension tends to the taut
    pulley W as the tension grows (sag ~ weight / tension: 1e3 N -> 1e6 N -> 1e9 N shrinks the difference
    by ~1e3 each), not to the straight W; and the sag's effect is about that over straight cables (within 5 %)."""
    straight = load_robot("cogiro", kind="spatial").with_cable_model("sagging")
    robot = with_pulleys(straight)
    pose = Pose([0.5, -0.3, 2.0], np.eye(3))
    taut = robot.structure_matrix(pose)
    gaps = [np.abs(robot.structure_matrix(pose, np.full(8, tension)) - taut).max() for tension in (1e3, 1e6, 1e9)]
    assert gaps[2] <= 1e-10 and gaps[1] <= 2e-3 * gaps[0] and gaps[2] <= 2e-3 * gaps[1]
    assert np.abs(taut - straight.structure_matrix(pose)).max() > 1e-3
    straight_gap = np.abs(straight.structure_matrix(pose, np.full(8, 1e3)) - straight.structure_matrix(pose)).max()
    assert abs(gaps[0] / straight_gap - 1) <= 0.05
