"""Problem sets of the bench: reproducible, physically right, LP verdicts as constructed."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from taut.allocation.feasibility import feasible_tensions
from taut.robots import Pose, load_robot
from taut_bench.sets import random_dense, redundancy_two
from taut_bench.sets.geometry import GRAVITY, planar_four_cable


def test_random_dense_is_reproducible_and_covers_the_shapes():
    first, again = random_dense.build(1, seed=7), random_dense.build(1, seed=7)
    other = random_dense.build(1, seed=8)
    assert len(first.problems) == len(random_dense.SHAPES)
    for a, b in zip(first.problems, again.problems):
        np.testing.assert_array_equal(a.problem.W, b.problem.W)
        np.testing.assert_array_equal(a.problem.w, b.problem.w)
    assert not np.array_equal(first.problems[0].problem.W, other.problems[0].problem.W)
    shapes = {(p.problem.m, p.problem.n) for p in first.problems}
    assert (6, 24) in shapes and (2, 2) in shapes and (6, 12) in shapes


def test_random_dense_infeasible_problems_are_confirmed_by_the_lp():
    problem_set = random_dense.build(4, seed=3)
    built_infeasible = [p for p in problem_set.problems if not p.meta["built_feasible"]]
    assert built_infeasible, "the set must contain infeasible problems"
    for item in problem_set.problems:
        assert item.lp_feasible == item.meta["built_feasible"]
    with_terms = [p for p in problem_set.problems if p.problem.terms]
    assert 0 < len(with_terms) < len(problem_set.problems)
    # a group holds one shape (the report buckets problems by the redundancy of their group)
    for group, shape in problem_set.group_shapes.items():
        assert {f"{p.problem.m}x{p.problem.n}" for p in problem_set.group(group)} == {shape}


def test_n_plus_2_spatial_problems_are_the_packaged_ipanema3():
    """The bench builds its 6x8 problems from the robots layer: W and the static wrench of the packaged
    IPAnema 3 at the recorded pose, its limits; the wrench holds the platform and payload's weight."""
    robot = load_robot("ipanema3", kind="spatial")
    for item in redundancy_two.build(4, seed=2).group("6x8-random"):
        roll, pitch, yaw = item.meta["rpy"]
        pose = Pose(item.meta["position"], Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix())
        np.testing.assert_array_equal(item.problem.W, robot.structure_matrix(pose))
        np.testing.assert_allclose(item.problem.w[:3], [0.0, 0.0, (robot.mass + item.meta["payload"]) * GRAVITY])
        np.testing.assert_allclose(item.problem.w[3:], 0.0, atol=1e-12)   # centre of mass at the reference point
        np.testing.assert_array_equal(item.problem.t_min, robot.t_min)
        np.testing.assert_array_equal(item.problem.t_max, robot.t_max)


def test_ipanema3_holds_a_payload_in_the_middle_but_not_above_its_anchors():
    robot = load_robot("ipanema3", kind="spatial")
    inside, above = Pose([0.0, 0.0, 1.0], np.eye(3)), Pose([0.0, 0.0, 6.0], np.eye(3))
    assert feasible_tensions(robot.structure_matrix(inside), robot.static_wrench(inside, 50.0), robot.t_min,
                             robot.t_max).feasible
    # Far above the top anchors (z ~ 3.2 m) no cable can pull the platform up against gravity.
    assert not feasible_tensions(robot.structure_matrix(above), robot.static_wrench(above, 50.0), robot.t_min,
                                 robot.t_max).feasible


def test_planar_point_mass_at_the_centre_is_held_symmetrically():
    robot = planar_four_cable(mass=20.0)
    W = robot.structure_matrix(np.array([2.0, 1.5]))
    w = robot.wrench(np.zeros(2), payload=0.0)
    np.testing.assert_allclose(w, [0.0, 20.0 * GRAVITY])
    # By symmetry the two upper cables share the weight; the lower ones can stay at any equal value.
    upper = 20.0 * GRAVITY / (2.0 * W[1, 2])
    tensions = np.array([0.0, 0.0, upper, upper])
    np.testing.assert_allclose(W @ tensions, w, atol=1e-9)


def test_n_plus_2_set_groups_and_sequences():
    problem_set = redundancy_two.build(5, seed=1)
    assert problem_set.groups == ["2x4-trajectory", "2x4-random", "6x8-trajectory", "6x8-random"]
    assert set(problem_set.sequence_groups) == {"2x4-trajectory", "6x8-trajectory"}
    assert all(p.problem.redundancy == 2 for p in problem_set.problems)
    assert problem_set.group_shapes == {"2x4-trajectory": "2x4", "2x4-random": "2x4", "6x8-trajectory": "6x8",
                                        "6x8-random": "6x8"}
    trajectory = problem_set.group("6x8-trajectory")
    assert all(p.lp_feasible for p in trajectory)
    assert [p.meta["t"] for p in trajectory] == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04])
