"""Spatial robots: W = -(dl/dxi)^T in twist coordinates, statics by virtual work, poses, packaged data, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from taut.errors import RobotModelError
from taut.robots import Pose, SpatialRobot, load_robot, robot_from_dict
from taut.robots.inertia import steiner_term

SPATIAL = ("cogiro", "ipanema3", "caroca", "cable_robot_simulator")


def random_poses(robot: SpatialRobot, count: int, rng: np.random.Generator, max_angle: float = 0.5) -> Pose:
    """Positions in the middle 60 % of the frame's box, rotations up to ``max_angle`` rad about random axes."""
    low, high = robot.frame_anchors.min(axis=0), robot.frame_anchors.max(axis=0)
    low[2] = min(low[2], 0.0)
    middle, half = (low + high) / 2, 0.3 * (high - low)
    positions = rng.uniform(middle - half, middle + half, size=(count, 3))
    axes = rng.normal(size=(count, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    rotations = Rotation.from_rotvec(axes * rng.uniform(0, max_angle, (count, 1))).as_matrix()
    return Pose(positions, rotations)


def twisted(pose: Pose, twist: np.ndarray, h: float) -> Pose:
    """The pose moved by ``h`` along the twist ``(v, omega)`` (base frame): ``p + h v``, ``exp(h [omega]) R``."""
    rotation = (Rotation.from_rotvec(h * twist[3:]) * Rotation.from_matrix(pose.rotation)).as_matrix()
    return Pose(pose.position + h * twist[:3], rotation)


def twist_gradient(function, pose: Pose, h: float = 1e-6) -> np.ndarray:  # type: ignore[no-untyped-def]
    """``d function / d xi`` by central differences along the six unit twists, (..., 6)."""
    columns = [(function(twisted(pose, e, h)) - function(twisted(pose, e, -h))) / (2 * h) for e in np.eye(6)]
    return np.stack(columns, axis=-1)


@pytest.mark.parametrize("name", SPATIAL)
def test_structure_matrix_is_minus_length_gradient_in_twist_coordinates(name: str) -> None:
    robot = load_robot(name, kind="spatial")
    rng = np.random.default_rng(17)
    poses = random_poses(robot, 10, rng)
    for k in range(len(poses)):
        pose = poses[k]
        W = robot.structure_matrix(pose)
        np.testing.assert_allclose(W, -twist_gradient(robot.lengths, pose).T, atol=2e-8)
        np.testing.assert_array_equal(robot.structure_matrix_at(pose.position, pose.rotation), W)
        # teeth: every cable exerts a moment, the moment rows are far from zero
        assert np.abs(W[3:]).sum(axis=0).min() > 1e-2
        np.testing.assert_allclose(np.linalg.norm(W[:3], axis=0), 1.0, rtol=1e-12)


@pytest.mark.parametrize("name", SPATIAL)
def test_static_wrench_is_the_gradient_of_the_potential_energy(name: str) -> None:
    """Virtual work: the cables must supply dU/dxi, U = -M g . (p + R c), payload at a point of the platform."""
    robot = load_robot(name, kind="spatial")
    payload, point = 12.5, np.array([0.1, -0.2, 0.3])
    total = robot.mass + payload
    com = (robot.mass * robot.center_of_mass + payload * point) / total

    def potential(pose: Pose) -> np.ndarray:
        return -total * robot.gravity @ (pose.position + pose.rotation @ com)

    for pose in (random_poses(robot, 5, np.random.default_rng(3))[k] for k in range(5)):
        np.testing.assert_allclose(robot.static_wrench(pose, payload, point), twist_gradient(potential, pose),
                                   atol=1e-5 * total)
    # the platform alone: its weight, up
    np.testing.assert_allclose(robot.static_wrench(Pose(np.zeros(3), np.eye(3)))[:3], -robot.mass * robot.gravity)


def test_batched_calls_equal_pose_by_pose_calls() -> None:
    robot = load_robot("cogiro", kind="spatial")
    poses = random_poses(robot, 7, np.random.default_rng(5))
    for method in (robot.lengths, robot.structure_matrix, robot.static_wrench, robot.anchor_points):
        batch = method(poses)
        assert batch.shape[0] == 7
        for k in range(7):
            np.testing.assert_array_equal(batch[k], method(poses[k]))
    shared = Pose(poses.position, poses.rotation[0])
    for k in range(7):
        np.testing.assert_array_equal(robot.structure_matrix(shared)[k],
                                      robot.structure_matrix(Pose(poses.position[k], poses.rotation[0])))


def test_euler_xyz_is_caspr_convention_and_quaternions_agree() -> None:
    a, b, c = 0.3, -0.7, 1.1
    pose = Pose.from_euler_xyz(1.0, 2.0, 3.0, a, b, c)
    single = [Rotation.from_euler(axis, angle).as_matrix() for axis, angle in zip("xyz", (a, b, c))]
    np.testing.assert_allclose(pose.rotation, single[0] @ single[1] @ single[2], atol=1e-15)
    np.testing.assert_array_equal(pose.position, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(pose.euler_xyz(), [a, b, c], atol=1e-12)
    quaternion = Rotation.from_matrix(pose.rotation).as_quat()                        # (x, y, z, w)
    np.testing.assert_allclose(Pose.from_quaternion([1, 2, 3], quaternion).rotation, pose.rotation, atol=1e-14)
    first = np.roll(quaternion, 1)                                                    # (w, x, y, z)
    np.testing.assert_allclose(Pose.from_quaternion([1, 2, 3], first, scalar_first=True).rotation, pose.rotation,
                               atol=1e-14)
    degrees = Pose.from_euler_xyz(0, 0, 0, 30, 0, 0, degrees=True)
    np.testing.assert_allclose(degrees.rotation, Rotation.from_euler("x", np.pi / 6).as_matrix(), atol=1e-15)
    batch = Pose.from_euler_xyz([0, 1], [0, 1], [0, 1], [a, 0], [b, 0], [c, 0])
    assert batch.is_batch and len(batch) == 2
    np.testing.assert_allclose(batch.rotation[0], pose.rotation, atol=1e-15)
    np.testing.assert_array_equal(batch.rotation[1], np.eye(3))


def test_cogiro_inertia_agrees_with_the_published_inertia_about_p() -> None:
    """The description's I_G and I_P (eqs. 1-2) agree under the parallel-axis theorem only with their
    off-diagonal entries read as products of inertia; the packaged tensor is the one that does."""
    robot = load_robot("cogiro", kind="spatial")
    assert robot.mass == 91.058
    np.testing.assert_array_equal(robot.center_of_mass, [-0.034, -0.013, 0.264])
    printed_about_p = np.array([[42.955, -0.414, 2.205], [-0.414, 42.427, -1.849], [2.205, -1.849, 25.557]])
    tensor_about_p = np.where(np.eye(3) == 1, printed_about_p, -printed_about_p)
    about_p = robot.inertia + steiner_term(robot.mass, robot.center_of_mass)
    np.testing.assert_allclose(about_p, tensor_about_p, atol=0.011)       # CoM rounded to mm
    printed_about_g = np.where(np.eye(3) == 1, robot.inertia, -robot.inertia)
    assert np.abs(printed_about_g + steiner_term(robot.mass, robot.center_of_mass) - tensor_about_p).max() > 1.0


@pytest.mark.parametrize("name", SPATIAL)
def test_packaged_robots_are_8_cable_platforms_with_their_limits(name: str) -> None:
    robot = load_robot(name, kind="spatial")
    assert robot.n_cables == 8 and robot.redundancy == 2
    assert robot.inertia is not None and np.all(np.linalg.eigvalsh(robot.inertia) > 0)
    assert np.all(robot.t_min >= 0) and np.all(robot.t_max > robot.t_min)
    np.testing.assert_array_equal(robot.gravity, [0.0, 0.0, -9.81])


# ----------------------------------------------------------------------------------------------- bad input
CUBE = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (0.0, 2.0)]) * 3.0
PLATFORM = CUBE / 15.0


def make(**changes: object) -> SpatialRobot:
    arguments: dict = {"frame_anchors": CUBE, "platform_anchors": PLATFORM, "mass": 10.0,
                       "inertia": np.diag([1.0, 1.0, 1.5]), "t_min": 10.0, "t_max": 500.0}
    arguments.update(changes)
    return SpatialRobot(**arguments)


@pytest.mark.parametrize(("changes", "message"), [
    ({"frame_anchors": CUBE[:5], "platform_anchors": PLATFORM[:5]}, "at least 6 cables, got 5"),
    ({"frame_anchors": np.vstack([CUBE[:7], CUBE[2]]), "platform_anchors": np.vstack([PLATFORM[:7], PLATFORM[2]])},
     "cables '3' and '8' have coincident frame anchors and coincident platform anchors"),
    ({"platform_anchors": np.zeros((8, 3))}, "platform_anchors are all coincident"),
    ({"frame_anchors": np.outer(np.arange(8.0), [1.0, 2.0, 0.5])}, "frame_anchors are all collinear"),
    ({"inertia": np.diag([1.0, -1.0, 1.0])}, "inertia is not positive definite"),
    ({"inertia": [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]}, "inertia is not symmetric"),
    ({"inertia": np.diag([1.0, 1.0, 3.0])}, "triangle inequality"),
    ({"inertia": np.eye(2)}, "inertia must have shape (3, 3)"),
    ({"frame_anchors": np.where(np.arange(24).reshape(8, 3) == 4, np.nan, CUBE)}, "frame_anchors contains NaN"),
    ({"mass": float("nan")}, "mass contains NaN"),
    ({"mass": 0.0}, "mass must be > 0"),
    ({"center_of_mass": (0.0, np.inf, 0.0)}, "center_of_mass contains NaN or inf"),
    ({"gravity": (0.0, 0.0)}, "gravity must have shape (3,)"),
    ({"t_min": [10.0] * 7 + [np.nan]}, "t_min contains NaN"),
    ({"t_max": np.nan}, "t_max contains NaN"),
    ({"t_min": -1.0}, "t_min must be >= 0"),
    ({"t_min": 600.0}, "t_min > t_max for cable '1'"),
    ({"cable_names": list("abcdefga")}, "cable_names must be 8 unique"),
])
def test_bad_robot_is_refused_naming_the_field(changes: dict, message: str) -> None:
    with pytest.raises(RobotModelError, match=_escape(message)):
        make(**changes)


@pytest.mark.parametrize(("position", "rotation", "message"), [
    ([0.0, np.nan, 1.0], np.eye(3), "position contains NaN"),
    ([0.0, 0.0, 1.0], np.where(np.eye(3) == 1, np.nan, 0.0), "rotation contains NaN"),
    ([0.0, 0.0, 1.0], 1.01 * np.eye(3), "rotation is not orthonormal"),
    ([0.0, 0.0, 1.0], [[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "rotation is not orthonormal"),
    ([0.0, 0.0, 1.0], np.diag([1.0, 1.0, -1.0]), "determinant -1"),
    ([[0.0, 0.0, 1.0]] * 3, np.stack([np.eye(3), np.eye(3), 2 * np.eye(3)]), "not orthonormal (pose 2)"),
    ([[0.0, 0.0, 1.0]] * 3, np.stack([np.eye(3)] * 2), "3 positions but 2 rotations"),
    ([0.0, 0.0], np.eye(3), "position must have shape"),
])
def test_bad_pose_is_refused_naming_the_field(position: object, rotation: object, message: str) -> None:
    with pytest.raises(RobotModelError, match=_escape(message)):
        Pose(position, rotation)


def test_bad_quaternion_and_euler_angles_are_refused() -> None:
    with pytest.raises(RobotModelError, match="quaternion has zero norm"):
        Pose.from_quaternion([0, 0, 0], [0, 0, 0, 0])
    with pytest.raises(RobotModelError, match="quaternion contains NaN"):
        Pose.from_quaternion([0, 0, 0], [0, 0, np.nan, 1])
    with pytest.raises(RobotModelError, match=r"Euler angles \(a, b, c\) contains NaN"):
        Pose.from_euler_xyz(0, 0, 0, 0, np.nan, 0)


def test_a_cable_of_zero_length_has_no_direction() -> None:
    robot = make()
    pose = Pose(CUBE[3] - PLATFORM[3], np.eye(3))
    with pytest.raises(RobotModelError, match="cable '4' has length .* its direction is undefined"):
        robot.structure_matrix(pose)


def test_spatial_toml_errors_name_the_key_path() -> None:
    data = {"kind": "spatial", "name": "cube", "t_min": 10.0, "t_max": 500.0,
            "platform": {"mass": 10.0, "inertia": [[1, 0, 0], [0, 1, 0], [0, 0, 1.5]]},
            "cables": [{"name": f"c{k}", "frame_anchor": a.tolist(), "platform_anchor": b.tolist()}
                       for k, (a, b) in enumerate(zip(CUBE, PLATFORM))]}
    robot = robot_from_dict(data, source="cube.toml")
    assert isinstance(robot, SpatialRobot) and robot.cable_names[0] == "c0"
    data["cables"][3]["t_max"] = 200.0
    np.testing.assert_array_equal(robot_from_dict(data).t_max, [500, 500, 500, 200, 500, 500, 500, 500])
    with pytest.raises(RobotModelError, match=r"cube.toml: platform.colour: unknown key"):
        robot_from_dict(data | {"platform": data["platform"] | {"colour": "red"}}, source="cube.toml")
    with pytest.raises(RobotModelError, match=r"cube.toml: cables\[2\].frame_anchor: expected 3 numbers, got 2"):
        robot_from_dict(data | {"cables": [data["cables"][0]] * 2 + [{"name": "x", "frame_anchor": [1, 2],
                                                                      "platform_anchor": [0, 0, 0]}]},
                        source="cube.toml")
    with pytest.raises(RobotModelError, match="cube.toml: frame_anchors: a spatial platform needs at least 6 "
                                              "cables, got 5"):
        robot_from_dict(data | {"cables": data["cables"][:5]}, source="cube.toml")
    with pytest.raises(RobotModelError, match="cube.toml: inertia is not positive definite"):
        robot_from_dict(data | {"platform": {"mass": 10.0, "inertia": [[1, 0, 0], [0, -1, 0], [0, 0, 1]]}},
                        source="cube.toml")
    with pytest.raises(RobotModelError, match="describes a planar robot, a spatial one is needed"):
        load_robot("crane", kind="spatial")
    with pytest.raises(RobotModelError, match="describes a spatial robot, a planar one is needed"):
        load_robot("cogiro", kind="planar")


def _escape(message: str) -> str:
    import re

    return re.escape(message)
