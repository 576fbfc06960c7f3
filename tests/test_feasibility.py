"""Wrench feasibility of planar robots (taut.wrench_feasible), the crane's documented property and the paper's
singularities."""

from __future__ import annotations

import numpy as np
import pytest

from taut.allocation.feasibility import tension_margin
from taut.analysis.crane_design import one_redundancy_margin, square_margin, trajectory_wrenches
from taut.analysis.feasibility import required_wrench
from taut.analysis.singularity import pulley_bends, straight_through_crossings
from taut.analysis.trajectory import paper_desired_trajectory
from taut.errors import RobotModelError, WorkspaceError
from taut.robots import dual_stage, load_robot
from taut.workspace.feasibility import wrench_feasible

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
        reduced = wrench_feasible(robot, poses, wrench, t_min=50.0, drop=("psi_b",))
        assert reduced.fraction_feasible == 1.0 and reduced.min_margin > floor
        assert reduced.rows == ("y_b", "z_b", "y_c", "z_c", "psi_c")
        W = robot.structure_matrix(poses)[:, REDUCED]
        np.testing.assert_allclose(np.einsum("kij,kj->ki", W, reduced.tensions), wrench[:, REDUCED], atol=1e-6)
        full = wrench_feasible(robot, poses, wrench, t_min=50.0)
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
    inside = wrench_feasible(robot, [[0.0, 1.0], [0.5, 0.4]], t_min=5.0, t_max=1000.0)
    assert np.all(inside.feasible) and np.all(inside.margin > 5.0)
    outside = wrench_feasible(robot, [[0.0, -0.5]], t_min=5.0, t_max=1000.0)   # above the frame
    assert not outside.feasible[0]


def test_feasibility_bad_input() -> None:
    robot = dual_stage("crane")
    pose = [[0.35, 0.55, 0, 0, 1.6, 0]]
    with pytest.raises(WorkspaceError, match="t_min > t_max"):
        wrench_feasible(robot, pose, t_min=100.0, t_max=10.0)
    with pytest.raises(WorkspaceError, match=r"wrench must have shape \(6,\) or \(1, 6\)"):
        wrench_feasible(robot, pose, np.zeros((1, 5)))
    with pytest.raises(WorkspaceError, match="drop: unknown row.*psi_q"):
        wrench_feasible(robot, pose, drop=("psi_q",))
    with pytest.raises(ValueError, match="NaN"):
        wrench_feasible(robot, [[0.35, np.nan, 0, 0, 1.6, 0]])
    with pytest.raises(WorkspaceError, match="must be a taut.robots.Pose"):
        wrench_feasible(load_robot("cogiro"), [[0.0, 0.0, 1.0]])
    with pytest.raises(RobotModelError, match="payload: robot 'crane' has 2 bodies"):
        wrench_feasible(robot, pose, payload=10.0)


# the planar robots at poses of every redundancy the exact method takes: r = 0, 1 and 2
PLANAR_CASES = [
    ("crane full, r = 0", lambda: dual_stage("crane"), (), 50.0),
    ("crane reduced, r = 1", lambda: dual_stage("crane"), ("psi_b",), 50.0),
    ("paper reduced, r = 1", lambda: dual_stage("paper"), ("psi_b",), 50.0),
    ("point mass, r = 2", lambda: load_robot("point_mass_4cable"), (), 5.0),
    ("platform, r = 0", lambda: load_robot("platform_3cable"), (), 5.0),
]


def _planar_poses(robot, count: int, rng: np.random.Generator) -> np.ndarray:
    if robot.n_dof == 6:
        return paper_desired_trajectory(np.linspace(0.0, 20.0, count))[0]
    # the point mass also above and beside its frame, where the margin is finite (inside it is unbounded)
    low, high = ([-1.6, -0.8], [1.6, 1.9]) if robot.n_dof == 2 else ([-0.6, 0.3, -0.3], [0.6, 1.5, 0.3])
    return rng.uniform(low, high, size=(count, robot.n_dof))


@pytest.mark.parametrize("label, make, drop, t_min", PLANAR_CASES, ids=[case[0] for case in PLANAR_CASES])
def test_planar_exact_and_lp_margins_agree_and_equal_the_margin_above_t_min(label, make, drop, t_min) -> None:
    """The exact kernel and HiGHS give the same certified capacity margin; with no upper limit it is the
    margin above t_min alone, an LP of its own (the one the planar analysis always solved)."""
    robot = make()
    poses = _planar_poses(robot, 60, np.random.default_rng(11))
    exact = wrench_feasible(robot, poses, t_min=t_min, drop=drop, method="exact")
    lp = wrench_feasible(robot, poses, t_min=t_min, drop=drop, method="lp")
    keep = [i for i, name in enumerate(robot.dof_names) if name not in drop]
    W, w = robot.structure_matrix(poses)[:, keep], robot.static_wrench(poses)[:, keep]
    lower = np.array([margin_lp(W[k], w[k], t_min).margin for k in range(len(poses))])
    assert exact.rows == tuple(robot.dof_names[i] for i in keep) and exact.method == "exact" and lp.method == "lp"
    np.testing.assert_array_equal(exact.feasible, lp.feasible)
    finite = np.isfinite(lower)
    assert finite.any()
    np.testing.assert_array_equal(exact.margin[~finite], lower[~finite])
    scale = np.maximum(1.0, np.abs(lower[finite]))
    assert np.max(np.abs(exact.margin[finite] - lower[finite]) / scale) < 1e-9
    assert np.max(np.abs(lp.margin[finite] - lower[finite]) / scale) < 1e-6
    solvable = np.isfinite(exact.margin)
    residual = np.einsum("kij,kj->ki", W[solvable], exact.tensions[solvable]) - w[solvable]
    assert np.max(np.abs(residual)) < 1e-7 * max(1.0, np.abs(w).max())
    assert exact.fraction_feasible > 0.0
    # HiGHS's word alone stands only for unbounded margins the kernel's ray check left to it (a ray that starts
    # a rounding error below t_min), never for a finite margin
    uncertified = np.isnan(exact.certificate_gap)
    assert uncertified.sum() == exact.n_lp_only and np.all(exact.margin[uncertified] == np.inf)


def test_planar_capacity_margin_with_an_upper_limit_keeps_the_verdict_of_the_margin_above_t_min() -> None:
    """With a finite t_max both margins say feasible exactly where some T within [t_min, t_max] produces the
    wrench, and where it does the capacity margin (both limits) is at most the margin above t_min."""
    robot = load_robot("point_mass_4cable")
    poses = _planar_poses(robot, 200, np.random.default_rng(4))
    result = wrench_feasible(robot, poses, t_min=10.0, t_max=300.0)
    W, w = robot.structure_matrix(poses), robot.static_wrench(poses)
    lower = np.array([margin_lp(W[k], w[k], 10.0, 300.0).margin for k in range(len(poses))])
    np.testing.assert_array_equal(result.feasible, lower >= 0.0)
    feasible = result.feasible
    assert np.all(result.margin[feasible] <= lower[feasible] + 1e-9 * np.maximum(1.0, lower[feasible]))
    assert 0.0 < result.fraction_feasible < 1.0 and np.any(result.margin[feasible] < lower[feasible] - 1.0)
    inside = result.tensions[result.feasible]
    assert np.all(inside >= 10.0 + result.margin[result.feasible, None] - 1e-6)
    assert np.all(inside <= 300.0 - result.margin[result.feasible, None] + 1e-6)


def test_planar_static_wrench_with_a_payload_is_that_of_the_heavier_body() -> None:
    import dataclasses

    robot = load_robot("platform_3cable")
    poses = _planar_poses(robot, 5, np.random.default_rng(2))
    heavier = dataclasses.replace(robot, bodies=(dataclasses.replace(robot.bodies[0],
                                                                     mass=robot.bodies[0].mass + 7.5),))
    np.testing.assert_allclose(robot.static_wrench(poses, 7.5), heavier.static_wrench(poses), rtol=1e-15)
    np.testing.assert_array_equal(robot.static_wrench(poses), required_wrench(robot, poses))
    assert np.all(robot.static_wrench(poses)[:, 2] == 0.0)     # gravity acts at the centre: no moment


@pytest.mark.slow
def test_the_packaged_crane_anchors_are_the_best_of_the_documented_search() -> None:
    """docs/model.md: of 1540 candidates (0.25 m grid, y4 > y5 > y6, 0.2 m from a1-a3) the best is
    (3.0, 2.5, -1.75) m with reduced margins 348 N static and 237 N dynamic, full system feasible on 4 %."""
    from taut.analysis.crane_design import search_crane_anchors

    scores = search_crane_anchors()
    best = scores[0]
    assert len(scores) == 1540
    assert best.anchors == tuple(c.anchor[0] for c in dual_stage("crane").cables[3:]) == (3.0, 2.5, -1.75)
    assert round(best.reduced_static) == 348 and round(best.reduced_dynamic) == 237
    assert round(100 * best.full_fraction_feasible) == 4
    assert scores[1].reduced_worst > best.reduced_worst - 15.0      # the runners-up are within about 15 N
