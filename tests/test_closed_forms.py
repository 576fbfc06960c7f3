"""The r <= 1 formulas: null-space interval (eqs. 31-34), closed-form optimum, the interval rule."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import (
    ProblemSpec,
    enumerate_optimum,
    kkt_errors,
    problem_with_fixed_cable,
    random_infeasible_problem,
    random_problem,
)
from taut.allocation import AllocationProblem, QuadraticTerm, Status, null_space_interval
from taut.allocation.backends.closed_form import ClosedFormBackend
from taut.allocation.backends.interval import IntervalBackend
from taut.allocation.feasibility import feasible_tensions
from taut.errors import BackendOptionError


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 7), scaled=st.booleans())
def test_null_space_interval_parametrises_the_bounded_solutions(seed: int, m: int, scaled: bool) -> None:
    problem = random_problem(seed, ProblemSpec(m=m, r=1, scaled=scaled))
    W, w = problem.W, problem.w
    interval = null_space_interval(W, w, problem.t_min, problem.t_max)
    pinv_solution = np.linalg.pinv(W) @ w
    assert np.allclose(interval.t_particular, pinv_solution, rtol=1e-8, atol=1e-8 * np.abs(pinv_solution).max())
    assert np.linalg.norm(interval.direction) == pytest.approx(1.0, rel=1e-12)
    assert np.abs(W @ interval.direction).max() <= 1e-10 * np.abs(W).sum(axis=1).max()
    assert interval.direction[np.argmax(np.abs(interval.direction))] > 0.0
    assert not interval.empty
    # The ends are where a cable meets a bound; just inside every cable is within bounds, just outside one is not.
    width = interval.m_hi - interval.m_lo
    for m_end, inward in ((interval.m_lo, 1.0), (interval.m_hi, -1.0)):
        inside = interval.tensions(m_end + inward * 1e-6 * width)
        outside = interval.tensions(m_end - inward * 1e-6 * width)
        assert np.all(inside >= problem.t_min) and np.all(inside <= problem.t_max)
        assert np.any(outside < problem.t_min) or np.any(outside > problem.t_max)


def test_null_space_interval_rejects_wrong_redundancy() -> None:
    with pytest.raises(ValueError, match="shape"):
        null_space_interval(np.eye(3), np.ones(3), 0.0, 1.0)
    with pytest.raises(ValueError, match="w must have shape"):
        null_space_interval(np.ones((2, 3)), np.ones(3), 0.0, 1.0)


@pytest.mark.parametrize("fixed", [0, 3])
def test_cable_independent_of_m_is_not_divided_by(fixed: int) -> None:
    problem = problem_with_fixed_cable(seed=fixed, m=4, fixed=fixed)
    interval = null_space_interval(problem.W, problem.w, problem.t_min, problem.t_max)
    assert abs(interval.direction[fixed]) <= 1e-12
    assert np.isfinite(interval.m_lo) and np.isfinite(interval.m_hi) and not interval.empty
    # Same interval as from the other cables alone.
    others = np.delete(np.arange(problem.n), fixed)
    t_bar, direction = interval.t_particular[others], interval.direction[others]
    ends = np.stack([(problem.t_min[others] - t_bar) / direction, (problem.t_max[others] - t_bar) / direction])
    assert interval.m_lo == pytest.approx(np.max(ends.min(axis=0)), rel=1e-12)
    assert interval.m_hi == pytest.approx(np.min(ends.max(axis=0)), rel=1e-12)
    # The fixed cable's tension T_bar_i is outside a tightened bound: nothing can fix it -> empty.
    t_fixed = interval.t_particular[fixed]
    t_max = np.full(problem.n, 1e4)
    t_max[fixed] = t_fixed - 1.0
    blocked = null_space_interval(problem.W, problem.w, problem.t_min, t_max)
    assert blocked.empty
    qp = AllocationProblem(W=problem.W, w=problem.w, t_min=problem.t_min, t_max=t_max).qp()
    assert ClosedFormBackend().solve(qp).status is Status.INFEASIBLE
    assert IntervalBackend().solve(qp).status is Status.INFEASIBLE
    assert not feasible_tensions(qp.W, qp.w, qp.t_lo, qp.t_hi).feasible


@pytest.mark.parametrize("seed", range(12))
def test_interval_min_norm_equals_closed_form_without_terms(seed: int) -> None:
    problem = random_problem(seed, ProblemSpec(m=5, r=1, scaled=seed % 2 == 1, finite_max=seed % 3 != 0))
    qp = problem.qp()
    closed = ClosedFormBackend().solve(qp)
    for rule in ("min-norm", "target"):  # "target" without terms is min-norm
        rule_solution = IntervalBackend(rule).solve(qp)
        assert rule_solution.status is Status.FEASIBLE and closed.status is Status.OPTIMAL  # a rule, an optimum
        assert np.allclose(rule_solution.tensions, closed.tensions, rtol=1e-10, atol=1e-10 * closed.tensions.max())


@pytest.mark.parametrize("seed", range(12))
def test_empty_interval_is_infeasible_for_both(seed: int) -> None:
    problem = random_infeasible_problem(seed, m=5, r=1, finite_max=seed % 2 == 0)
    qp = problem.qp()
    interval = null_space_interval(qp.W, qp.w, qp.t_lo, qp.t_hi)
    assert interval.empty
    for backend in (ClosedFormBackend(), IntervalBackend("target"), IntervalBackend("center")):
        solution = backend.solve(qp)
        assert solution.status is Status.INFEASIBLE
        assert solution.info["m_interval"] == (interval.m_lo, interval.m_hi)


@pytest.mark.parametrize("seed", range(20))
@pytest.mark.parametrize("r", [0, 1])
def test_closed_form_is_the_exact_optimum_with_kkt(seed: int, r: int) -> None:
    spec = ProblemSpec(m=5, r=r, scaled=seed % 2 == 1, finite_max=seed % 4 != 0, n_terms=seed % 3,
                       weighted=seed % 5 == 0)
    problem = random_problem(seed, spec)
    qp = problem.qp()
    solution = ClosedFormBackend().solve(qp)
    assert solution.status is Status.OPTIMAL
    reference = enumerate_optimum(qp)
    assert qp.quadratic_value(solution.tensions) == pytest.approx(reference.objective, rel=1e-9, abs=1e-9)
    assert np.allclose(solution.tensions, reference.tensions, rtol=1e-7, atol=1e-7 * reference.tensions.max())
    errors = kkt_errors(qp, solution.tensions, solution.eq_multipliers, solution.bound_multipliers)
    assert errors["stationarity"] <= 1e-9, errors
    assert errors["sign"] <= 1e-9, errors
    assert errors["complementarity"] <= 1e-9, errors


def test_closed_form_square_out_of_bounds_is_infeasible() -> None:
    W = np.array([[1.0, 2.0], [3.0, -1.0]])
    tensions = np.array([5.0, -3.0])  # the only solution, below t_min = 0
    solution = ClosedFormBackend().solve(AllocationProblem(W=W, w=W @ tensions, t_min=0.0).qp())
    assert solution.status is Status.INFEASIBLE
    assert np.allclose(solution.tensions, tensions)


def test_closed_form_refuses_r2() -> None:
    qp = random_problem(0, ProblemSpec(m=3, r=2)).qp()
    solution = ClosedFormBackend().solve(qp)
    assert solution.status is Status.FAILED and "r <= 1" in solution.message


def test_interval_refuses_other_redundancy() -> None:
    for r in (0, 2):
        solution = IntervalBackend().solve(random_problem(1, ProblemSpec(m=3, r=r)).qp())
        assert solution.status is Status.FAILED and f"r = {r}" in solution.message


@pytest.mark.parametrize("seed", range(10))
def test_interval_target_rule_meets_the_term_when_it_can(seed: int) -> None:
    rng = np.random.default_rng(10_000 + seed)  # not the problem's stream: its first draws are rows of W
    problem = random_problem(seed, ProblemSpec(m=5, r=1, finite_max=True))
    interval = null_space_interval(problem.W, problem.w, problem.t_min, problem.t_max)
    a = rng.normal(size=problem.n)
    # A target reachable inside the interval is met exactly; one beyond it is met as closely as the bounds allow.
    m_inside = interval.m_lo + rng.uniform(0.2, 0.8) * (interval.m_hi - interval.m_lo)
    for m_target, expected_m in ((m_inside, m_inside), (interval.m_hi + 50.0, None), (interval.m_lo - 50.0, None)):
        b = float(a @ interval.tensions(m_target))
        term_problem = AllocationProblem(W=problem.W, w=problem.w, t_min=problem.t_min, t_max=problem.t_max,
                                         terms=[QuadraticTerm(a, b, 3.0)])
        solution = IntervalBackend("target").solve(term_problem.qp())
        m = solution.info["m"]
        if expected_m is not None:
            assert m == pytest.approx(expected_m, rel=1e-9, abs=1e-9)
            assert a @ solution.tensions == pytest.approx(b, rel=1e-9, abs=1e-9)
        else:
            nearest_end = interval.m_hi if m_target > interval.m_hi else interval.m_lo
            assert m == pytest.approx(nearest_end, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_interval_center_rule_has_the_largest_margin(seed: int) -> None:
    problem = random_problem(seed, ProblemSpec(m=5, r=1, finite_max=True))
    qp = problem.qp()
    solution = IntervalBackend("center").solve(qp)
    lo, hi = solution.info["m_interval"]
    assert solution.info["m"] == pytest.approx(0.5 * (lo + hi))
    interval = null_space_interval(qp.W, qp.w, qp.t_lo, qp.t_hi)
    scaled_margin = lambda m: np.min(np.minimum(interval.tensions(m) - qp.t_lo, qp.t_hi - interval.tensions(m))
                                     / np.abs(interval.direction))
    # Margin measured in units of m (distance along n to each cable's bound): the middle maximises its minimum
    # over the two limiting cables.
    m = solution.info["m"]
    for other in np.linspace(lo, hi, 21):
        assert scaled_margin(m) >= scaled_margin(other) - 1e-9 * (hi - lo)


def test_interval_rejects_unknown_rule() -> None:
    with pytest.raises(BackendOptionError, match="rule"):
        IntervalBackend("median")
