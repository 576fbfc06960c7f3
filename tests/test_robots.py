"""Routing, structure matrix and data loading of the robot models."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from taut.errors import ConfigError, RobotModelError
from taut.robots import BodyPoint, CableRoute, PlanarRobot, RigidBody, dual_stage, load_robot, robot_from_dict
from taut.robots.layout import rotate

GENERIC = ("point_mass_4cable", "platform_3cable")


def random_dual_stage_pose(rng: np.random.Generator) -> np.ndarray:
    """Poses around the paper's working point, B above C, both well inside the frame."""
    nominal = np.array([0.35, 0.55, 0.0, 0.0, 1.6, 0.0])
    spread = np.array([0.3, 0.15, 0.5, 0.3, 0.2, 0.5])
    return nominal + spread * rng.uniform(-1, 1, 6)


def random_generic_pose(robot: PlanarRobot, rng: np.random.Generator) -> np.ndarray:
    x = np.zeros(robot.n_dof)
    x[robot.dof_index(["y_p", "z_p"])] = [rng.uniform(-0.5, 0.5), rng.uniform(0.5, 1.5)]
    if "psi_p" in robot.dof_names:
        x[robot.dof_index(["psi_p"])] = rng.uniform(-0.6, 0.6)
    return x


def central_difference_jacobian(robot: PlanarRobot, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """``dl/dx`` (n_cables, n_dof) by central differences."""
    return np.array([(robot.lengths(x + h * e) - robot.lengths(x - h * e)) / (2 * h) for e in np.eye(robot.n_dof)]).T


@pytest.mark.parametrize("scenario", ["paper", "crane"])
def test_structure_matrix_is_minus_length_gradient_dual_stage(scenario: str) -> None:
    robot = dual_stage(scenario)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = random_dual_stage_pose(rng)
        W = robot.structure_matrix(x)
        np.testing.assert_allclose(W, -central_difference_jacobian(robot, x).T, atol=1e-8)
        # the test has teeth: moment rows and pulley columns are not trivially zero
        assert np.min(np.abs(W[2, [0, 2, 3, 5]])) > 1e-3   # psi_b moments of cables 1, 3, 4, 6
        assert np.min(np.abs(W[5, [3, 5]])) > 1e-3         # psi_c moments of the pulleys C1, C3
        assert np.all(np.abs(W[3:5, 3:]).sum(axis=0) > 1e-3)


@pytest.mark.parametrize("name", GENERIC)
def test_structure_matrix_is_minus_length_gradient_generic(name: str) -> None:
    robot = load_robot(name)
    rng = np.random.default_rng(5)
    for _ in range(20):
        x = random_generic_pose(robot, rng)
        np.testing.assert_allclose(robot.structure_matrix(x), -central_difference_jacobian(robot, x).T, atol=1e-8)


def test_batched_evaluation_matches_pose_by_pose() -> None:
    robot = dual_stage("crane")
    rng = np.random.default_rng(7)
    poses = np.array([random_dual_stage_pose(rng) for _ in range(5)])
    np.testing.assert_allclose(robot.structure_matrix(poses), [robot.structure_matrix(x) for x in poses])
    np.testing.assert_allclose(robot.lengths(poses), [robot.lengths(x) for x in poses])


PULLEY_CHAIN = Path(__file__).parent / "data" / "pulley_chain.toml"
PULLEY_CHAIN_POSE = np.array([0.0, 0.5, 0.0, 0.8, 1.0, 0.0, 1.5, 0.0])


def test_structure_matrix_is_minus_length_gradient_pulley_chain() -> None:
    """Cables over several pulleys: on different bodies, on a point mass, two on one body."""
    robot = load_robot(PULLEY_CHAIN)
    rng = np.random.default_rng(11)
    spread = np.array([0.1, 0.1, 0.4, 0.1, 0.1, 0.1, 0.1, 0.4])
    for _ in range(20):
        x = PULLEY_CHAIN_POSE + spread * rng.uniform(-1, 1, robot.n_dof)
        W = robot.structure_matrix(x)
        np.testing.assert_allclose(W, -central_difference_jacobian(robot, x).T, atol=1e-8)
        chain, double = robot.cable_names.index("chain"), robot.cable_names.index("double")
        # every body on the chain cable feels it; the double pulley turns E
        assert np.all(np.abs(W[robot.dof_index(["y_a", "z_a", "psi_a", "y_q", "z_q", "y_e", "z_e"]), chain]) > 1e-3)
        assert abs(W[robot.dof_index(["psi_e"])[0], double]) > 1e-3


def test_two_pulleys_on_one_body_by_hand() -> None:
    """Cable "double" at the nominal pose: A -> E1 -> E2 -> Q, E feels both pulleys."""
    robot = load_robot(PULLEY_CHAIN)
    x = PULLEY_CHAIN_POSE
    anchor, e1, e2, q = np.array([1.5, 0.0]), np.array([-0.3, 1.6]), np.array([0.3, 1.62]), np.array([0.8, 1.0])
    unit = lambda a, b: (b - a) / np.linalg.norm(b - a)
    j = robot.cable_names.index("double")
    assert robot.lengths(x)[j] == pytest.approx(
        np.linalg.norm(e1 - anchor) + np.linalg.norm(e2 - e1) + np.linalg.norm(q - e2))
    on_e1 = unit(e1, anchor) + unit(e1, e2)
    on_e2 = unit(e2, e1) + unit(e2, q)
    W = robot.structure_matrix(x)
    np.testing.assert_allclose(W[robot.dof_index(["y_e", "z_e"]), j], on_e1 + on_e2)
    arm1, arm2 = e1 - [0.0, 1.5], e2 - [0.0, 1.5]
    moment = arm1[0] * on_e1[1] - arm1[1] * on_e1[0] + arm2[0] * on_e2[1] - arm2[1] * on_e2[0]
    assert W[robot.dof_index(["psi_e"])[0], j] == pytest.approx(moment)
    np.testing.assert_allclose(W[robot.dof_index(["y_q", "z_q"]), j], unit(q, e2))
    np.testing.assert_array_equal(W[robot.dof_index(["y_a", "z_a", "psi_a"]), j], 0.0)


def test_batched_and_empty_batches_pulley_chain() -> None:
    robot = load_robot(PULLEY_CHAIN)
    rng = np.random.default_rng(13)
    poses = PULLEY_CHAIN_POSE + 0.1 * rng.uniform(-1, 1, (2, 3, robot.n_dof))
    np.testing.assert_allclose(robot.structure_matrix(poses),
                               [[robot.structure_matrix(x) for x in row] for row in poses], rtol=0, atol=1e-15)
    np.testing.assert_allclose(robot.lengths(poses), [[robot.lengths(x) for x in row] for row in poses],
                               rtol=0, atol=1e-15)
    assert robot.structure_matrix(np.zeros((0, robot.n_dof))).shape == (0, robot.n_dof, robot.n_cables)
    assert robot.lengths(np.zeros((0, robot.n_dof))).shape == (0, robot.n_cables)


def test_pulley_cable_length_and_forces_by_hand() -> None:
    """Cable 4 of the paper at psi = 0: A4 -> C1 -> B4, forces on both bodies."""
    robot = dual_stage("paper")
    x = np.array([0.35, 0.55, 0.0, 0.1, 1.6, 0.0])
    a4, b4, c1 = np.array([2.0, 4.0]), np.array([0.35 + 0.6, 0.55]), np.array([0.1 + 0.8, 1.6])
    to_a, to_b = a4 - c1, b4 - c1
    assert robot.lengths(x)[3] == pytest.approx(np.linalg.norm(to_a) + np.linalg.norm(to_b))
    W = robot.structure_matrix(x)
    force_on_c = to_a / np.linalg.norm(to_a) + to_b / np.linalg.norm(to_b)
    np.testing.assert_allclose(W[3:5, 3], force_on_c)
    np.testing.assert_allclose(W[0:2, 3], -to_b / np.linalg.norm(to_b))   # B is pulled towards C
    assert W[5, 3] == pytest.approx(0.8 * force_on_c[1])                  # moment of the pulley force
    # cables 1-3 never touch C
    np.testing.assert_array_equal(W[3:, :3], 0.0)


def test_generic_robot_in_a_few_lines_of_python() -> None:
    platform = PlanarRobot(
        bodies=(RigidBody("P", mass=2.0, inertia=0.1),),
        cables=tuple(
            CableRoute(str(k), anchor=(float(y), 0.0), end=BodyPoint("P", (0.1 * float(np.sign(y)), 0.0)))
            for k, y in enumerate((-1.0, 0.0, 1.0))
        ),
    )
    assert platform.dof_names == ["y_p", "z_p", "psi_p"]
    x = np.array([0.1, 1.0, 0.2])
    expected = [np.hypot(*(np.array([0.1, 1.0]) + rotate(0.2, [0.1 * np.sign(y), 0.0]) - [y, 0.0])) for y in (-1, 0, 1)]
    np.testing.assert_allclose(platform.lengths(x), expected)


def test_mass_matrix_of_table_1() -> None:
    np.testing.assert_array_equal(np.diag(dual_stage("paper").mass_matrix()), [100, 100, 33.67, 500, 500, 1150])
    np.testing.assert_array_equal(np.diag(load_robot("point_mass_4cable").mass_matrix()), [10, 10])


def test_paper_geometry_is_table_1() -> None:
    robot = dual_stage("paper")
    np.testing.assert_array_equal(
        robot.anchor_points(), [[2, 0], [1, 0], [-2, 0], [2, 4], [-1, 4], [-2, 4]]
    )
    ends = [c.end.point for c in robot.cables]
    assert ends == [(0.6, 0.0), (0.0, 0.0), (-0.6, 0.0)] * 2
    assert [c.pulleys[0].point for c in robot.cables[3:]] == [(0.8, 0.0), (0.0, 0.0), (-0.2, 0.0)]
    crane = dual_stage("crane")
    np.testing.assert_array_equal(crane.anchor_points()[:3], robot.anchor_points()[:3])
    np.testing.assert_array_equal(crane.anchor_points()[3:, 1], 0.0)


# ------------------------------------------------------------------ bad input
def test_route_naming_unknown_body() -> None:
    with pytest.raises(RobotModelError, match="unknown body 'Q'"):
        PlanarRobot(bodies=(RigidBody("P", 1.0, 1.0),), cables=(CableRoute("1", (0.0, 0.0), BodyPoint("Q", (0, 0))),))


def test_unknown_body_in_toml_names_the_cable(tmp_path) -> None:
    text = load_robot_text().replace('pulleys = [{ body = "C"', 'pulleys = [{ body = "X"', 1)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(RobotModelError, match="cable '4'.*unknown body 'X'"):
        load_robot(path)


def load_robot_text() -> str:
    from taut.io import packaged_path

    return packaged_path("data", "paper.toml").read_text()


@pytest.mark.parametrize("mass, inertia, message", [(0.0, 1.0, "mass"), (-1.0, 1.0, "mass"), (1.0, 0.0, "inertia"),
                                                    (float("nan"), 1.0, "mass")])
def test_non_positive_mass_or_inertia(mass: float, inertia: float, message: str) -> None:
    with pytest.raises(RobotModelError, match=message):
        RigidBody("P", mass, inertia)


def test_unknown_toml_key_names_its_path() -> None:
    data = {"bodies": [{"name": "P", "mass": 1.0, "mas": 2.0}], "cables": []}
    with pytest.raises(ValueError, match=r"bodies\[0\]\.mas: unknown key"):
        robot_from_dict(data)


def test_point_mass_with_offset_point_is_rejected() -> None:
    with pytest.raises(RobotModelError, match="point mass"):
        PlanarRobot(bodies=(RigidBody("P", 1.0),), cables=(CableRoute("1", (0.0, 0.0), BodyPoint("P", (0.1, 0))),))


def test_zero_length_segment_at_evaluation() -> None:
    robot = load_robot("point_mass_4cable")
    with pytest.raises(RobotModelError, match="cable 'top_right'.*zero length"):
        robot.structure_matrix([1.0, 0.0])
    paper = dual_stage("paper")
    x = np.array([0.0, 1.6, 0.0, 0.0, 1.6, 0.0])  # B5 on the pulley C2
    with pytest.raises(RobotModelError, match="cable '5'"):
        paper.lengths(x)


@pytest.mark.parametrize("x", [[0.3, np.nan, 0, 0, 1.6, 0], [0.3, 0.5, 0, 0, 1.6], [0.3, 0.5, 0, 0, 1.6, 0, 0]])
def test_nan_pose_and_wrong_length(x) -> None:
    robot = dual_stage("paper")
    with pytest.raises(RobotModelError, match="NaN|length 6"):
        robot.structure_matrix(x)
    with pytest.raises(RobotModelError, match="NaN|length 6"):
        robot.bias(x, np.zeros(6))


def test_unknown_scenario_and_bad_gravity() -> None:
    with pytest.raises(ConfigError, match="unknown dual-stage scenario"):
        dual_stage("ship")
    with pytest.raises(RobotModelError, match="gravity_sign"):
        dual_stage("paper", gravity_sign=0)
    with pytest.raises(FileNotFoundError, match="not a packaged robot .*known: "):
        load_robot("no_such_robot")
