"""Wrench-feasibility analysis, the crane's documented property and the paper's singularities."""

from __future__ import annotations

import numpy as np
import pytest

from taut.allocation.feasibility import tension_margin
from taut.analysis.crane_design import one_redundancy_margin, square_margin, trajectory_wrenches
from taut.analysis.feasibility import required_wrench, wrench_feasibility
from taut.analysis.singularity import pulley_bends, straight_through_crossings
from taut.analysis.trajectory import paper_desired_trajectory
from taut.robots import dual_stage, load_robot

TIMES = np.linspace(0.0, 20.0, 161)
REDUCED = [0, 1, 3, 4, 5]


def margin_lp(W, w, t_min, t_max=np.inf):
    """The feasibility analysis's margin: T >= t_min + s with t_max a hard bound."""
    return tension_margin(W, w, t_min, t_max, upper="hard")


def test_margin_by_hand() -> None:
    """Two opposed cables on one axis: T1 - T2 = 50, 10 <= T <= 100 -> T2 = 50 + ... s = 40."""
    outcome = margin_lp([[1.0, -1.0]], [50.0], t_min=10.0, t_max=100.0)
    assert outcome.margin == pytest.approx(40.0)
    np.testing.assert_allclose(outcome.tensions, [100.0, 50.0])
    assert margin_lp([[1.0, -1.0]], [50.0], t_min=10.0).margin == np.inf       # no upper bound
    assert margin_lp([[1.0, 1.0]], [10.0], t_min=10.0).margin == pytest.approx(-5.0)
    assert margin_lp([[1.0, 1.0]], [500.0], t_min=10.0, t_max=100.0).margin == -np.inf
    assert margin_lp([[1.0, 0.0], [1.0, 0.0]], [1.0, 2.0], t_min=0.0).margin == -np.inf   # W T = w impossible
    assert margin_lp([[1.0, 1.0]], [500.0], t_min=-np.inf, t_max=100.0).margin == -np.inf  # hard bound only


def test_margin_lp_agrees_with_closed_forms_and_the_allocation_layer() -> None:
    rng = np.random.default_rng(11)
    for _ in range(30):
        W = rng.normal(size=(5, 6))
        w = W @ rng.uniform(0, 400, 6) + rng.normal(scale=50, size=5)
        margin, tensions = (lambda o: (o.margin, o.tensions))(margin_lp(W, w, t_min=50.0))
        expected = one_redundancy_margin(W[None], w[None], 50.0)[0]
        other = tension_margin(W, w, 50.0, upper="ignore").margin
        if np.isfinite(expected):
            assert margin == pytest.approx(expected, rel=1e-7, abs=1e-6)
            assert other == pytest.approx(expected, rel=1e-7, abs=1e-6)
            np.testing.assert_allclose(W @ tensions, w, atol=1e-6)
            assert np.min(tensions) >= 50.0 + margin - 1e-6
        else:
            assert margin == other == np.inf
        square = np.vstack([W, rng.normal(size=6)])
        full = margin_lp(square, np.r_[w, 10.0], t_min=50.0).margin
        assert full == pytest.approx(square_margin(square[None], np.r_[w, 10.0][None], 50.0)[0], rel=1e-7, abs=1e-6)


def test_required_wrench_is_gravity_at_rest() -> None:
    robot = dual_stage("crane")
    poses = paper_desired_trajectory(TIMES[:3])[0]
    np.testing.assert_allclose(required_wrench(robot, poses), np.tile([0, -981.0, 0, 0, -4905.0, 0], (3, 1)))


def test_crane_reduced_feasible_full_not_along_trajectory() -> None:
    """The property the crane anchors were chosen for (docs/model.md)."""
    robot = dual_stage("crane")
    poses, static, dynamic = trajectory_wrenches(robot, TIMES)
    for wrench, floor in ((static, 300.0), (dynamic, 200.0)):
        reduced = wrench_feasibility(robot, poses, wrench, t_min=50.0, drop=("psi_b",))
        assert reduced.fraction_feasible == 1.0 and reduced.min_margin > floor
        assert reduced.rows == ("y_b", "z_b", "y_c", "z_c", "psi_c")
        W = robot.structure_matrix(poses)[:, REDUCED]
        np.testing.assert_allclose(np.einsum("kij,kj->ki", W, reduced.tensions), wrench[:, REDUCED], atol=1e-6)
        full = wrench_feasibility(robot, poses, wrench, t_min=50.0)
        assert full.fraction_feasible < 0.1 and full.min_margin < -1000.0


def test_paper_reduced_null_space_touches_only_cables_1_to_3() -> None:
    robot = dual_stage("paper")
    W = robot.structure_matrix(paper_desired_trajectory(TIMES)[0])[:, REDUCED]
    null = np.linalg.svd(W)[2][:, -1, :]
    np.testing.assert_allclose(W @ null[..., None], 0.0, atol=1e-10)
    assert np.max(np.abs(null[:, 3:])) < 1e-9
    assert np.min(np.linalg.norm(null[:, :3], axis=1)) == pytest.approx(1.0)


def test_paper_cable_5_runs_straight_through_its_pulley_along_the_trajectory() -> None:
    robot = dual_stage("paper")
    trajectory = lambda t: paper_desired_trajectory(t)[0]
    crossings = straight_through_crossings(robot, trajectory, 0.0, 20.0)
    assert {c.cable for c in crossings} == {"5"} and len(crossings) == 8
    for c in crossings:
        x = trajectory(np.array([c.time]))[0]
        a5, centre, b5 = np.array([-1.0, 4.0]), x[3:5], x[0:2]
        to_a, to_b = a5 - centre, b5 - centre
        assert abs(to_a[0] * to_b[1] - to_a[1] * to_b[0]) < 1e-10 and to_a @ to_b < 0   # collinear, C between
        np.testing.assert_allclose(robot.structure_matrix(x)[3:, 4], 0.0, atol=1e-10)  # cable 5 lets go of C
        assert c.sigma_min_full < 1e-12 and c.sigma_min_reduced < 1e-12
    # the crane's cables fold back under their pulleys and never run straight through
    crane_bends = pulley_bends(dual_stage("crane"), trajectory(TIMES))
    assert np.all(crane_bends.cosine > 0.5)
    assert straight_through_crossings(dual_stage("crane"), trajectory, 0.0, 20.0) == []


def test_generic_point_mass_feasibility() -> None:
    """4-cable point mass: inside the square every static wrench is feasible, above the top anchors not."""
    robot = load_robot("point_mass_4cable")
    inside = wrench_feasibility(robot, [[0.0, 1.0], [0.5, 0.4]], t_min=5.0, t_max=1000.0)
    assert np.all(inside.feasible) and np.all(inside.margin > 5.0)
    outside = wrench_feasibility(robot, [[0.0, -0.5]], t_min=5.0, t_max=1000.0)   # above the frame
    assert not outside.feasible[0]


def test_feasibility_bad_input() -> None:
    robot = dual_stage("crane")
    with pytest.raises(ValueError, match="t_min"):
        wrench_feasibility(robot, [[0.35, 0.55, 0, 0, 1.6, 0]], t_min=100.0, t_max=10.0)
    with pytest.raises(ValueError, match="wrenches must have shape"):
        wrench_feasibility(robot, [[0.35, 0.55, 0, 0, 1.6, 0]], np.zeros((1, 5)))
    with pytest.raises(KeyError, match="psi_q"):
        wrench_feasibility(robot, [[0.35, 0.55, 0, 0, 1.6, 0]], drop=("psi_q",))
    with pytest.raises(ValueError, match="NaN"):
        wrench_feasibility(robot, [[0.35, np.nan, 0, 0, 1.6, 0]])
