"""The objectives a problem carries: validation, values, refusal by back-ends that do not take them, certificates.

The optima themselves are checked for every back-end in ``tests/test_backends_suite.py``; here: what a bad
objective is told, the definitions on hand-computed tensions, that a mismatch of objective, redundancy or
bounds is refused before any tick, and that a claimed optimum is ``optimal`` only with a duality gap its
multipliers certify.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import ProblemSpec, objective_problem
from taut import AllocationProblem, Allocator, QuadraticTerm, Status, UnsupportedProblemError
from taut.allocation.certificate import certificate, dual_bound
from taut.allocation.qp_data import OBJECTIVE_CODES
from taut.allocation.result import BackendSolution
from taut.errors import ProblemError

W = np.array([[1.0, -1.0, 0.5], [0.3, 0.8, 1.0]])
w = np.array([2.0, 40.0])


@pytest.mark.parametrize("arguments, message", [
    ({"objective": "2norm"}, "objective must be one of"),
    ({"objective": 2}, "objective must be one of"),
    ({"objective": "p-norm"}, "p: the p-norm objective needs its exponent"),
    ({"objective": "p-norm", "p": 1.0}, "p must be a finite number > 1 .p = 1 is objective '1-norm'"),
    ({"objective": "p-norm", "p": math.inf}, "p must be a finite number > 1"),
    ({"objective": "p-norm", "p": "3"}, "p must be numbers"),
    ({"objective": "1-norm", "p": 3.0}, "p is the exponent of objective 'p-norm' only"),
    ({"p": 3.0}, "p is the exponent of objective 'p-norm' only"),
    ({"objective": "1-norm", "terms": [QuadraticTerm([1.0, 0.0, 0.0], 1.0, 1.0)]},
     "terms: quadratic terms .N.2. belong to the 2-norm objective"),
    ({"objective": "max-margin", "weights": [1.0, 2.0, 1.0]}, "weights: the max-margin objective has no cost weights"),
    ({"objective": "max-margin", "t_ref": 5.0}, "t_ref: the max-margin objective has no reference tensions"),
])
def test_a_bad_objective_is_refused_naming_the_argument(arguments, message) -> None:
    with pytest.raises(ProblemError, match=message):
        AllocationProblem(W, w, 1.0, 100.0, **arguments)


def test_the_default_is_the_2_norm_and_the_values_follow_their_definitions() -> None:
    default = AllocationProblem(W, w, 1.0, 100.0)
    assert default.objective == "2-norm" and default.p is None and default.qp().objective == "2-norm"
    assert AllocationProblem(W, w, 1.0, 100.0, weights=1.0, objective="max-margin").objective == "max-margin"
    tensions = np.array([20.0, 30.0, 15.0])
    c, reference = np.array([1.0, 2.0, 0.5]), np.array([10.0, 10.0, 10.0])
    # by hand: deviations (10, 20, 5) weighted by (1, 2, 0.5)
    one = AllocationProblem(W, w, 1.0, 100.0, weights=c, t_ref=reference, objective="1-norm")
    assert one.objective_value(tensions) == pytest.approx(10.0 + 40.0 + 2.5)
    inf = AllocationProblem(W, w, 1.0, 100.0, weights=c, t_ref=reference, objective="inf-norm")
    assert inf.objective_value(tensions) == pytest.approx(40.0)
    p3 = AllocationProblem(W, w, 1.0, 100.0, weights=c, t_ref=reference, objective="p-norm", p=3.0)
    assert p3.objective_value(tensions) == pytest.approx((1000.0 + 2 * 8000.0 + 0.5 * 125.0) ** (1 / 3))
    # margins to the finite bounds only: cable 1 has no upper bound, the smallest distance is cable 2's 14 N
    margin = AllocationProblem(W, w, 1.0, [100.0, np.inf, 50.0], objective="max-margin")
    assert margin.objective_value(tensions) == pytest.approx(min(19.0, 29.0, 14.0, 80.0, 35.0))
    # the p-norm evaluation does not overflow where |T|^p does
    big = AllocationProblem(W, w, 1.0, np.inf, objective="p-norm", p=40.0)
    assert big.objective_value(np.array([1e10, 2e10, 0.0])) == pytest.approx(2e10 * (1 + 2.0 ** -40) ** (1 / 40))


@pytest.mark.parametrize("name, problem, message", [
    ("daqp", dict(objective="1-norm"), "back-end 'daqp' solves objective 2-norm, this problem has objective '1-norm'"),
    ("qpsolvers:daqp", dict(objective="p-norm", p=3.0), "solves objective 2-norm, this problem has objective 'p-norm'"),
    ("linprog", {}, "back-end 'linprog' solves objectives 1-norm, inf-norm, max-margin, this problem has objective "
                    "'2-norm'"),
    ("linprog", dict(objective="p-norm", p=3.0), "this problem has objective 'p-norm'"),
    ("closed-form:pott", dict(t_max=np.inf), "back-end 'closed-form:pott' needs finite bounds"),
    ("puncture", dict(t_min=-np.inf), "back-end 'puncture' needs finite bounds"),
    ("barycentric", {}, "back-end 'barycentric' solves r = 2, this problem has r = 1"),
])
def test_a_problem_a_backend_does_not_take_is_refused_not_answered(name, problem, message) -> None:
    arguments = {"t_min": 1.0, "t_max": 100.0, **problem}
    with pytest.raises(UnsupportedProblemError, match=message):
        Allocator(name).solve(AllocationProblem(W, w, **arguments))


def test_a_scenario_is_refused_when_it_is_built() -> None:
    allocator = Allocator("linprog")
    with pytest.raises(UnsupportedProblemError, match="allocation.backend: back-end 'linprog' solves objectives"):
        allocator.require(1, key="allocation.backend")
    allocator.require(1, key="allocation.backend", objective="max-margin")   # what it takes passes
    with pytest.raises(UnsupportedProblemError, match="needs finite bounds"):
        Allocator("closed-form:improved").require(2, bounded=False)


class _Claims:
    """Answers a fixed tensions-and-multipliers claim of 'optimal' (to test what the allocator makes of it)."""

    name = "claims"

    def __init__(self, tensions, y=None, z=None) -> None:
        self.tensions, self.y, self.z = tensions, y, z

    def solve(self, qp):
        return BackendSolution(np.array(self.tensions, dtype=float), Status.OPTIMAL, "trust me",
                               eq_multipliers=self.y, bound_multipliers=self.z)

    def reset(self) -> None:
        pass


def _capable(claim: _Claims) -> _Claims:
    from taut.allocation.registry import ALL_OBJECTIVES, Capabilities

    claim.capabilities = Capabilities(objectives=ALL_OBJECTIVES)
    return claim


def test_a_claimed_optimum_is_optimal_only_with_a_certifying_duality_gap() -> None:
    problem = objective_problem(701, ProblemSpec(m=4, r=2, weighted=True), "1-norm")
    honest = Allocator("linprog").solve(problem)
    assert honest.status is Status.OPTIMAL
    # the same answer relayed with its multipliers: certified
    relayed = Allocator(_capable(_Claims(honest.tensions, honest.eq_multipliers, honest.bound_multipliers)))
    assert relayed.solve(problem).status is Status.OPTIMAL
    # without multipliers: feasible, not certified
    bare = Allocator(_capable(_Claims(honest.tensions))).solve(problem)
    assert bare.status is Status.FEASIBLE and bare.detail == "not certified" and "no multipliers" in bare.message
    # a feasible point that is not optimal (the 2-norm optimum of the same bounds), with the LP's multipliers
    qp_answer = Allocator("daqp").solve(AllocationProblem(problem.W, problem.w, problem.t_min, problem.t_max,
                                                          problem.weights, problem.t_ref))
    assert problem.objective_value(qp_answer.tensions) > honest.objective * (1 + 1e-6)
    lying = Allocator(_capable(_Claims(qp_answer.tensions, honest.eq_multipliers, honest.bound_multipliers)))
    result = lying.solve(problem)
    assert result.status is Status.FEASIBLE and result.detail == "not certified"
    assert "optimum not certified: duality gap" in result.message
    # wrong-signed multipliers certify nothing either
    flipped = Allocator(_capable(_Claims(honest.tensions, -honest.eq_multipliers, -honest.bound_multipliers)))
    assert flipped.solve(problem).status is Status.FEASIBLE


def test_the_dual_bound_on_hand_computed_cases() -> None:
    # 1-norm: T_1 + T_2 = 10, T >= 0: the optimum 10 at any split; at T = (5, 5) y = -1 (0 = sign(T) + W'y)
    # gives d = -y w = 10 and no infeasibility.
    one = AllocationProblem([[1.0, 1.0]], [10.0], 0.0, np.inf, objective="1-norm")
    proof = certificate(one.qp(), np.array([5.0, 5.0]), np.array([-1.0]), np.zeros(2), 10.0)
    assert proof.dual == pytest.approx(10.0) and proof.gap == pytest.approx(0.0) and proof.residual == 0.0
    # y = -1.5 leaves |W'y| = 1.5 > c = 1: dual infeasible by 50 %
    assert certificate(one.qp(), np.array([5.0, 5.0]), np.array([-1.5]), np.zeros(2), 10.0).residual == \
        pytest.approx(0.5)
    # max-margin of one cable: T = 5 in [0, 10], margin 5.  Both bounds are active with weight 1/2 each, so
    # W'y = 0: the missing weight goes to both bounds of the narrowest cable, d = -(1/2) * 10 = -5 = -margin.
    margin = AllocationProblem([[1.0]], [5.0], 0.0, 10.0, objective="max-margin")
    proof = certificate(margin.qp(), np.array([5.0]), np.array([0.0]), np.zeros(1), 10.0)
    assert proof.value == pytest.approx(-5.0) and proof.dual == pytest.approx(-5.0)
    # inf-norm with c = (1, 2), T_ref = 0: T_1 + T_2 = 9 is best at T = (6, 3) (c T = 6 both); y = -2/3 makes
    # sum |g_i| / c_i = 2/3 + 1/3 = 1 (on the boundary of the dual ball) and d = 6.
    inf = AllocationProblem([[1.0, 1.0]], [9.0], 0.0, np.inf, weights=[1.0, 2.0], objective="inf-norm")
    proof = certificate(inf.qp(), np.array([6.0, 3.0]), np.array([-2.0 / 3.0]), np.zeros(2), 9.0)
    assert proof.value == pytest.approx(6.0) and proof.dual == pytest.approx(6.0)
    assert proof.residual == pytest.approx(0.0, abs=1e-15)
    assert dual_bound(OBJECTIVE_CODES["inf-norm"], 0.0, inf.W, inf.w, inf.t_min, inf.t_max, inf.t_min, inf.t_max,
                      inf.weights, inf.t_ref, np.array([-2.0 / 3.0]), np.zeros(2), 9.0)[0] == pytest.approx(6.0)


@pytest.mark.parametrize("name", ["linprog", "clarabel", "cvxpy"])
def test_a_margin_without_limit_is_a_feasible_point_said_unbounded(name: str) -> None:
    # T_1 = T_2 with only lower bounds: both can grow together, the margin has no upper limit
    problem = AllocationProblem([[1.0, -1.0]], [0.0], 1.0, np.inf, objective="max-margin")
    result = Allocator(name, fallback="none").solve(problem)
    assert result.status is Status.FEASIBLE and result.detail == "unbounded", result.message
    assert result.wrench_residual <= 1e-9 and result.bound_violation == 0.0


def test_the_margin_is_to_the_problems_bounds_and_the_rate_limit_is_a_hard_bound() -> None:
    # the wrench grows by 2 %: the free optimum moves a cable by 3.5 N, the rate limit allows 3 N per tick
    problem = objective_problem(702, ProblemSpec(m=4, r=2), "max-margin")
    allocator = Allocator("linprog", max_rate=3.0)
    first = allocator.solve(problem)
    shifted = AllocationProblem(problem.W, problem.w * 1.02, problem.t_min, problem.t_max, objective="max-margin")
    second = allocator.solve(shifted)
    free = Allocator("linprog").solve(shifted)
    assert first.status is Status.OPTIMAL and second.status is Status.OPTIMAL, second.message
    assert np.max(np.abs(free.tensions - first.tensions)) > 3.0 + 1e-6          # the limit binds
    assert np.max(np.abs(second.tensions - first.tensions)) <= 3.0 + 1e-9
    # the margin is still measured to t_min / t_max (not to the rate-limited bounds), so it can only be smaller
    assert second.objective < free.objective - 1e-3
    assert second.objective == pytest.approx(shifted.objective_value(second.tensions))
