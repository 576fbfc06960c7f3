"""The field's classic methods against their defining formulas, on hand-checked cases and random problems.

Pott's closed form ``T = T_m + W^+ (w - W T_m)`` (Pott et al. 2009), the improved closed form (Pott 2013),
the puncture method (Mueller et al. 2015) and the centroid of the feasible polygon (Lamaury and Gouttefarde
2013): each is checked against its formula written here with numpy/scipy, independently of taut's kernels,
and none ever reports ``optimal``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import null_space
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection

from conftest import ProblemSpec, proves_infeasibility, random_problem
from taut import AllocationProblem, Allocator, Status
from taut.allocation.feasibility import feasible_tensions
from taut.allocation.registry import Capabilities
from taut.allocation.result import BackendSolution

HAND_W = np.array([[1.0, 1.0, 1.0]])     # one wrench row, three cables (r = 2): T_1 + T_2 + T_3 = w


def _solve(name: str, problem: AllocationProblem, **options):
    return Allocator(name, options=options, fallback="none").solve(problem)


def test_every_tension_is_at_the_middle_of_its_bounds_when_the_wrench_is_that_of_the_middle() -> None:
    rng = np.random.default_rng(3)
    for r in range(4):
        W = rng.normal(size=(4, 4 + r))
        t_min, t_max = rng.uniform(10.0, 50.0, size=4 + r), rng.uniform(300.0, 900.0, size=4 + r)
        middle = 0.5 * (t_min + t_max)
        problem = AllocationProblem(W, W @ middle, t_min, t_max)
        for name in ("closed-form:pott", "closed-form:improved"):
            result = _solve(name, problem)
            assert result.status is Status.FEASIBLE, result.message
            assert np.allclose(result.tensions, middle, rtol=1e-12, atol=1e-9 * middle.max()), name


@pytest.mark.parametrize("seed", range(6))
def test_pott_is_the_solution_of_the_wrench_nearest_the_middle(seed: int) -> None:
    base = random_problem(600 + seed, ProblemSpec(m=5, r=1 + seed % 3))
    problem = AllocationProblem(base.W, base.w, base.t_min, 400.0)
    middle = 0.5 * (problem.t_min + problem.t_max)
    formula = middle + np.linalg.pinv(problem.W) @ (problem.w - problem.W @ middle)
    # the nearest solution: the step from T_m is orthogonal to the null space of W
    assert np.allclose(null_space(problem.W).T @ (formula - middle), 0.0, atol=1e-9 * middle.max())
    result = _solve("closed-form:pott", problem)
    inside = np.all(formula >= problem.t_min - 1e-9) and np.all(formula <= problem.t_max + 1e-9)
    if inside:
        assert result.status is Status.FEASIBLE
        assert np.allclose(result.tensions, formula, rtol=1e-10, atol=1e-9 * middle.max())
    else:   # no answer of its own: failed with the LP's feasible point (the problem is feasible by construction)
        assert result.status is Status.FAILED and "has no answer" in result.message


def test_pott_misses_a_feasible_problem_that_the_improved_form_solves_by_fixing_the_worst_cable() -> None:
    # By hand: T_m = (6, 5, 5) and W T_m = 16, so T = T_m + (3 - 16)/3 = (5/3, 2/3, 2/3): cable 0 is below
    # its 2 N.  The improved form fixes it at 2 N; the other two share w' = 1 around T_m = 5:
    # 5 + (1 - 10)/2 = 0.5 each, so T = (2, 0.5, 0.5).
    problem = AllocationProblem(HAND_W, [3.0], [2.0, 0.0, 0.0], [10.0, 10.0, 10.0])
    assert feasible_tensions(problem.W, problem.w, problem.t_min, problem.t_max).feasible
    pott = _solve("closed-form:pott", problem)
    assert pott.status is Status.FAILED and "cable 0" in pott.message
    assert pott.wrench_residual <= 1e-9 and pott.bound_violation == 0.0   # the LP's feasible point
    improved = _solve("closed-form:improved", problem)
    assert improved.status is Status.FEASIBLE
    assert np.allclose(improved.tensions, [2.0, 0.5, 0.5], rtol=0.0, atol=1e-12)
    assert improved.info["fixed_lower"] == [0] and improved.info["fixed_upper"] == []
    # with the improved closed form at the segment's end, the puncture method answers too
    assert _solve("puncture", problem).status is Status.FAILED
    assert _solve("puncture", problem, closed_form="improved").status is Status.FEASIBLE


def test_the_improved_form_has_no_answer_when_fixing_exhausts_the_redundancy() -> None:
    # A feasible 3x5 problem (found among 3000 random ones: the only such case) on which the improved form
    # fixes cables 0, 3 and 4 at their upper bounds one after the other, leaving two free cables for three
    # wrench rows: it has no answer, and says so; the LP's feasible point is returned as "failed".
    W = [[0.835, 1.528, 0.585, 1.305, -1.242], [1.095, -1.184, -1.348, 2.252, 1.27],
         [1.52, 0.403, -0.116, -0.41, 0.339]]
    problem = AllocationProblem(W, [138.524, 94.8, 80.45], [7.603, 4.242, 7.34, 6.11, 0.398],
                                [46.997, 62.852, 59.474, 38.957, 25.376])
    assert feasible_tensions(problem.W, problem.w, problem.t_min, problem.t_max).feasible
    result = _solve("closed-form:improved", problem)
    assert result.status is Status.FAILED and "no redundancy left after fixing 3 cable(s)" in result.message
    assert result.info["fixed_upper"] == [0, 3, 4]
    assert result.wrench_residual <= 1e-9 * 138.524 and result.bound_violation == 0.0
    # an infeasible problem is never answered: "infeasible" only where the LP agrees
    impossible = AllocationProblem(HAND_W, [31.0], [0.0, 0.0, 0.0], [10.0, 10.0, 10.0])
    for name in ("closed-form:pott", "closed-form:improved", "puncture"):
        outcome = _solve(name, impossible)
        assert outcome.status is Status.INFEASIBLE and proves_infeasibility(outcome.message), name


def test_the_puncture_point_is_where_the_segment_from_the_minimum_norm_solution_enters_the_bounds() -> None:
    # By hand: T_bar = W^+ w = (1, 1, 1) is below cable 0's 1.2 N.  T_m = (2.6, 2, 2), W T_m = 6.6, so Pott's
    # T_cf = T_m - 1.2 = (1.4, 0.8, 0.8) (feasible).  Along T_bar + s (T_cf - T_bar) = (1 + 0.4 s, 1 - 0.2 s, ..)
    # cable 0 reaches 1.2 N at s = 0.5: T = (1.2, 0.9, 0.9).
    problem = AllocationProblem(HAND_W, [3.0], [1.2, 0.0, 0.0], [4.0, 4.0, 4.0])
    result = _solve("puncture", problem)
    assert result.status is Status.FEASIBLE
    assert result.info["s"] == pytest.approx(0.5, abs=1e-12)
    assert np.allclose(result.tensions, [1.2, 0.9, 0.9], rtol=0.0, atol=1e-12)
    # a feasible minimum-norm solution is the answer itself
    inside = AllocationProblem(HAND_W, [3.0], 0.5, 4.0)
    assert np.allclose(_solve("puncture", inside).tensions, [1.0, 1.0, 1.0], atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_the_puncture_point_is_the_first_feasible_point_of_its_segment(seed: int) -> None:
    base = random_problem(620 + seed, ProblemSpec(m=4, r=1 + seed % 3))
    problem = AllocationProblem(base.W, base.w, base.t_min, 400.0)
    result = _solve("puncture", problem)
    if result.status is not Status.FEASIBLE:
        assert result.status is Status.FAILED and "has no answer" in result.message
        return
    minimum_norm = np.linalg.pinv(problem.W) @ problem.w
    middle = 0.5 * (problem.t_min + problem.t_max)
    closed = middle + np.linalg.pinv(problem.W) @ (problem.w - problem.W @ middle)
    s = result.info["s"]
    assert np.allclose(result.tensions, minimum_norm + s * (closed - minimum_norm), atol=1e-9 * closed.max())
    if s > 0.0:   # a little less of the way and some cable is out of its bounds
        earlier = minimum_norm + (s - 1e-6) * (closed - minimum_norm)
        assert np.any(earlier < problem.t_min - 1e-9) or np.any(earlier > problem.t_max + 1e-9)


def _polygon(problem: AllocationProblem) -> np.ndarray:
    """The vertices (in T-space) of the feasible polygon of an r = 2 problem, by scipy's Qhull."""
    particular = np.linalg.pinv(problem.W) @ problem.w
    basis = null_space(problem.W)
    # a . lam <= b for every bound: -N_i lam <= T_bar_i - t_min_i, N_i lam <= t_max_i - T_bar_i
    a = np.vstack([-basis, basis])
    b = np.concatenate([particular - problem.t_min, problem.t_max - particular])
    # Chebyshev centre: an interior point for Qhull
    norms = np.linalg.norm(a, axis=1)
    centre = linprog([0.0, 0.0, -1.0], A_ub=np.hstack([a, norms[:, None]]), b_ub=b,
                     bounds=[(None, None), (None, None), (0.0, None)], method="highs").x
    halfspaces = np.hstack([a, -b[:, None]])
    vertices = HalfspaceIntersection(halfspaces, centre[:2]).intersections
    hull = ConvexHull(vertices)
    return particular + vertices[hull.vertices] @ basis.T, vertices[hull.vertices]


def _area_centroid(points: np.ndarray) -> np.ndarray:
    """The area centroid of a convex polygon given by its vertices in order (shoelace)."""
    x, y = points[:, 0], points[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)


def test_the_centroid_of_a_square_polygon_is_its_centre() -> None:
    # T_1 + T_2 = 10, T_3 + T_4 = 10, every bound [0, 10]: the polygon is T_1, T_3 in [0, 10], a square.
    W = np.array([[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0]])
    square = AllocationProblem(W, [10.0, 10.0], 0.0, 10.0)
    assert np.allclose(_solve("barycentric", square).tensions, 5.0, atol=1e-12)
    # T_4 <= 4 forces T_3 >= 6: the rectangle T_1 in [0, 10], T_3 in [6, 10], centred at (5, 5, 8, 2)
    rectangle = AllocationProblem(W, [10.0, 10.0], 0.0, [10.0, 10.0, 10.0, 4.0])
    result = _solve("barycentric", rectangle)
    assert result.status is Status.FEASIBLE and result.info["vertices"] == 4
    assert np.allclose(result.tensions, [5.0, 5.0, 8.0, 2.0], atol=1e-12)
    assert result.info["area"] == pytest.approx(10.0 * 4.0 * 2.0)   # |lam| is sqrt(2) times |T_1|, |T_3|


@pytest.mark.parametrize("seed", range(8))
def test_the_barycentric_answer_is_the_centroid_of_the_polygon_qhull_finds(seed: int) -> None:
    base = random_problem(640 + seed, ProblemSpec(m=2 + seed % 5, r=2))
    problem = AllocationProblem(base.W, base.w, base.t_min, base.t_max)
    vertices_t, vertices_lam = _polygon(problem)
    particular, basis = np.linalg.pinv(problem.W) @ problem.w, null_space(problem.W)
    scale = float(np.max(np.abs(vertices_t)))
    area = _solve("barycentric", problem)
    assert area.status is Status.FEASIBLE and area.info["vertices"] == len(vertices_t)
    assert np.allclose(area.tensions, particular + basis @ _area_centroid(vertices_lam), atol=1e-9 * scale)
    mean = _solve("barycentric", problem, centroid="vertices")
    assert np.allclose(mean.tensions, vertices_t.mean(axis=0), atol=1e-9 * scale)


def test_a_method_that_does_not_optimise_is_never_reported_optimal() -> None:
    class Claims:
        name = "claims-optimal"
        capabilities = Capabilities(optimizer=False)

        def solve(self, qp):
            return BackendSolution(np.linalg.pinv(qp.W) @ qp.w, Status.OPTIMAL, "the minimum-norm solution")

        def reset(self) -> None:
            pass

    problem = AllocationProblem(HAND_W, [3.0], 0.0, 10.0)
    result = Allocator(Claims()).solve(problem)
    assert result.status is Status.FEASIBLE and "does not optimise" in result.message
