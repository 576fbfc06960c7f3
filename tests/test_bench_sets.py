"""Problem sets of the bench: reproducible, physically right, LP verdicts as constructed."""

from __future__ import annotations

import numpy as np
import pytest

from taut.bench.problems import lp_feasible
from taut.bench.sets import random_dense, redundancy_two
from taut.bench.sets.geometry import GRAVITY, ipanema3, planar_four_cable, rotation_rpy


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
        problem = item.problem
        assert item.lp_feasible == lp_feasible(problem.W, problem.w, problem.t_min, problem.t_max)
        assert item.lp_feasible == item.meta["built_feasible"]
    with_terms = [p for p in problem_set.problems if p.problem.terms]
    assert 0 < len(with_terms) < len(problem_set.problems)


def test_ipanema3_structure_matrix_is_unit_directions_and_their_moments():
    robot = ipanema3()
    position, rotation = np.array([0.5, -0.3, 1.2]), rotation_rpy(0.02, -0.03, 0.04)
    W = robot.structure_matrix(position, rotation)
    assert W.shape == (6, 8)
    np.testing.assert_allclose(np.linalg.norm(W[:3], axis=0), 1.0, rtol=1e-12)
    lever = robot.platform_anchors @ rotation.T
    for i in range(8):
        direction = robot.base_anchors[i] - position - lever[i]
        np.testing.assert_allclose(W[:3, i], direction / np.linalg.norm(direction), rtol=1e-12)
        np.testing.assert_allclose(W[3:, i], np.cross(lever[i], W[:3, i]), atol=1e-12)


def test_ipanema3_static_wrench_is_the_weight_and_tensions_hold_it():
    robot = ipanema3(mass=30.0)
    rotation, zero = np.eye(3), np.zeros(3)
    w = robot.wrench(rotation, zero, zero, zero, payload=50.0)
    np.testing.assert_allclose(w, [0.0, 0.0, 80.0 * GRAVITY, 0.0, 0.0, 0.0])
    W = robot.structure_matrix(np.array([0.0, 0.0, 1.0]), rotation)
    assert lp_feasible(W, w, np.full(8, robot.t_min), np.full(8, robot.t_max))
    # Far above the top anchors no cable can pull the platform up against gravity.
    W_high = robot.structure_matrix(np.array([0.0, 0.0, 6.0]), rotation)
    assert not lp_feasible(W_high, w, np.full(8, robot.t_min), np.full(8, robot.t_max))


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
    trajectory = problem_set.group("6x8-trajectory")
    assert all(p.lp_feasible for p in trajectory)
    assert [p.meta["t"] for p in trajectory] == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04])
