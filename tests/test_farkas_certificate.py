"""The Farkas certificate from the least-squares residual: a proof of infeasibility that needs no LP.

Every claim is checked against an independent reference: the HiGHS feasibility LP for the verdict, and
the LP ``min s`` with ``-s <= W T - w <= s`` within the bounds for the size of the miss the certificate
bounds from below.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from conftest import ProblemSpec, random_infeasible_problem, random_problem
from taut import AllocationProblem, Allocator, Status, allocate
from taut.allocation import verdict
from taut.allocation.fallback import BestEffort, least_squares_tensions
from taut.allocation.feasibility import farkas_certificate, feasible_tensions
from taut.allocation.verify import RTOL_BOUND, RTOL_RESIDUAL
from test_allocator import FalseInfeasibleBackend
from test_backends_suite import INFEASIBLE_CASES

CERTIFIED = "a Farkas certificate from the least-squares residual"


def _tolerances(problem: AllocationProblem) -> tuple[float, float]:
    return problem.scale.tolerances(RTOL_RESIDUAL, RTOL_BOUND)


def _smallest_miss(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray) -> float:
    """``min ||W T - w||_inf`` over the bounds (an LP in ``(T, s)``), the reference the margin must not exceed."""
    m, n = W.shape
    rows = np.block([[W, -np.ones((m, 1))], [-W, -np.ones((m, 1))]])
    bounds = [(None if np.isinf(lo) else lo, None if np.isinf(hi) else hi) for lo, hi in zip(t_lo, t_hi)]
    outcome = linprog(np.r_[np.zeros(n), 1.0], A_ub=rows, b_ub=np.r_[w, -w], bounds=bounds + [(0.0, None)],
                      method="highs")
    assert outcome.status == 0, outcome.message
    return float(outcome.x[-1])


def _proof_of(problem: AllocationProblem):
    best = least_squares_tensions(problem.W, problem.w, problem.t_min, problem.t_max)
    residual_tol, bound_tol = _tolerances(problem)
    return farkas_certificate(problem.W, problem.w, problem.t_min, problem.t_max, problem.w - problem.W @ best.tensions,
                              residual_tol, bound_tol)


def _check_agreement(problem: AllocationProblem) -> bool:
    """The allocator's verdict on an infeasible problem, with the LP as the reference; whether it was certified."""
    proof = _proof_of(problem)
    lp = feasible_tensions(problem.W, problem.w, problem.t_min, problem.t_max)
    if proof.proved:
        assert not lp.feasible
        # the margin is a lower bound on the miss of every tension within the bounds (rounding allowed for)
        assert proof.margin <= _smallest_miss(problem.W, problem.w, problem.t_min, problem.t_max) * (1 + 1e-9)
    assert not lp.feasible  # the problems are made infeasible: the LP is the reference verdict
    result = allocate(problem, backend="qpsolvers:daqp", fallback="none")
    assert result.status is Status.INFEASIBLE
    assert (CERTIFIED in result.message) == proof.proved, result.message
    if not proof.proved:
        assert "confirmed by LP" in result.message
    return proof.proved


def test_the_certified_verdict_agrees_with_the_lp_on_the_conformance_set() -> None:
    certified = [_check_agreement(random_infeasible_problem(seed, m, r, finite_max))
                 for seed, m, r, finite_max in INFEASIBLE_CASES]
    # every infeasible case of the set is far from feasible: all certified, those with t_max = inf too
    # (the residual moved off the infinite bounds its interior cables lean on)
    assert all(certified)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 6), st.integers(0, 3), st.booleans())
def test_the_certified_verdict_agrees_with_the_lp_on_random_infeasible_problems(seed: int, m: int, r: int,
                                                                                finite_max: bool) -> None:
    _check_agreement(random_infeasible_problem(seed, m, r, finite_max))


@st.composite
def _feasible_with_a_vector(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(W, w, t_lo, t_hi, y)`` with ``w = W T0`` for a T0 within the bounds, some bounds infinite."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    m = draw(st.integers(1, 6))
    n = m + draw(st.integers(0, 3))
    scale = 10.0 ** draw(st.integers(-6, 12))
    W = rng.normal(size=(m, n))
    t_lo = scale * rng.uniform(-1.0, 1.0, size=n)
    t_hi = t_lo + scale * rng.uniform(0.0, 2.0, size=n)
    t_lo[rng.random(n) < draw(st.floats(0.0, 0.5))] = -np.inf
    t_hi[rng.random(n) < draw(st.floats(0.0, 0.5))] = np.inf
    y = rng.normal(size=m) * 10.0 ** draw(st.integers(-20, 20))
    c = W.T @ y
    vertex = draw(st.booleans())
    if vertex:  # T0 maximises y . W T within the bounds: w on the support plane of the zonotope, y tight
        finite_lo, finite_hi = np.where(np.isfinite(t_lo), t_lo, 0.0), np.where(np.isfinite(t_hi), t_hi, 0.0)
        t0 = np.where(c > 0.0, np.where(np.isfinite(t_hi), t_hi, finite_lo + scale),
                      np.where(np.isfinite(t_lo), t_lo, finite_hi - scale))
    else:
        low, high = np.where(np.isfinite(t_lo), t_lo, -2 * scale), np.where(np.isfinite(t_hi), t_hi, 2 * scale)
        t0 = low + rng.random(n) * (np.maximum(high, low) - low)
    return W, W @ t0, t_lo, t_hi, y


@settings(max_examples=400, deadline=None)
@given(_feasible_with_a_vector())
def test_the_certificate_never_certifies_a_feasible_problem(case) -> None:
    # y . W T0 = y . w for the feasible T0: no y proves a positive margin, even at tolerance 0 and with y
    # tight on the boundary (the rounding allowance must cover the last bits)
    W, w, t_lo, t_hi, y = case
    proof = farkas_certificate(W, w, t_lo, t_hi, y, 0.0)
    assert not proof.proved and proof.margin <= 0.0, proof


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 5), st.integers(1, 2), st.floats(1e-3, 0.5))
def test_a_borderline_problem_goes_to_the_lp_and_keeps_its_status(seed: int, m: int, r: int, fraction: float
                                                                  ) -> None:
    """A wrench outside the zonotope by ``fraction`` of the residual tolerance: not certified, the LP decides.

    The wrench is a vertex's ``W T*`` (``T*`` maximises ``y0 . W T`` within the bounds) pushed out along
    ``y0`` by ``fraction * residual_tol`` in the inf-norm, so every tension misses it by at most that
    (``T*`` does); the certificate's margin is a lower bound of the miss and cannot exceed the tolerance.
    """
    rng = np.random.default_rng(seed)
    base = random_problem(seed, ProblemSpec(m=m, r=r))
    y0 = rng.normal(size=m)
    vertex = np.where(base.W.T @ y0 > 0.0, base.t_max, base.t_min)
    outward = y0 / np.abs(y0).max()
    probe = AllocationProblem(W=base.W, w=base.W @ vertex, t_min=base.t_min, t_max=base.t_max)
    residual_tol = _tolerances(probe)[0]
    problem = AllocationProblem(W=base.W, w=probe.w + fraction * residual_tol * outward, t_min=base.t_min,
                                t_max=base.t_max)
    lp = feasible_tensions(problem.W, problem.w, problem.t_min, problem.t_max)
    for backend in ("qpsolvers:daqp", "closed-form:pott"):
        result = Allocator(backend, fallback="none").solve(problem)
        assert CERTIFIED not in result.message, result.message
        if result.status is Status.INFEASIBLE:
            assert not lp.feasible and "confirmed by LP" in result.message
        else:  # a verified answer, or one the LP's feasible verdict recovers
            assert lp.feasible or result.status in (Status.OPTIMAL, Status.FEASIBLE)


def _garbage(kind: str):
    def least_squares(W, w, t_lo, t_hi, regularisation=0.0):
        rng = np.random.default_rng(0)
        low, high = np.where(np.isfinite(t_lo), t_lo, -1e3), np.where(np.isfinite(t_hi), t_hi, 1e3)
        inside = low + rng.random(W.shape[1]) * (high - low)
        tensions = {"inside": inside, "lower": low.copy(), "upper": high.copy()}[kind]
        return BestEffort(tensions, True, f"garbage ({kind})")
    return least_squares


@pytest.mark.parametrize("kind", ["inside", "lower", "upper"])
@pytest.mark.parametrize("seed, m, r, finite_max", INFEASIBLE_CASES[:4])
def test_a_corrupted_least_squares_still_gives_the_right_status(monkeypatch, kind, seed, m, r, finite_max) -> None:
    # Any y is a valid test: garbage tensions give a weak or useless one, and the LP decides in its place.
    monkeypatch.setattr(verdict, "least_squares_tensions", _garbage(kind))
    infeasible = random_infeasible_problem(seed, m, r, finite_max)
    result = allocate(infeasible, backend="qpsolvers:daqp", fallback="none")
    assert result.status is Status.INFEASIBLE and not feasible_tensions(
        infeasible.W, infeasible.w, infeasible.t_min, infeasible.t_max).feasible
    assert CERTIFIED in result.message or "confirmed by LP" in result.message
    feasible = random_problem(seed, ProblemSpec(m=m, r=r, finite_max=finite_max))
    failed = allocate(feasible, backend=FalseInfeasibleBackend(), fallback="none")
    assert failed.status is Status.FAILED and "the LP finds the problem feasible" in failed.message
    assert np.abs(feasible.W @ failed.tensions - feasible.w).max() <= _tolerances(feasible)[0]


def test_a_vector_that_proves_nothing_is_no_proof() -> None:
    W = np.array([[1.0, 2.0, -1.0]])
    w = np.array([100.0])
    bounds = np.zeros(3), np.full(3, 10.0)
    assert farkas_certificate(W, w, *bounds, np.array([1.0]), 0.0).proved           # 100 > 30: a proof
    assert farkas_certificate(W, w, *bounds, np.array([1.0]), 0.0).margin == pytest.approx(70.0, rel=1e-12)
    assert not farkas_certificate(W, w, *bounds, np.array([1.0]), 70.0 * (1 + 1e-12)).proved
    assert not farkas_certificate(W, w, *bounds, np.array([-1.0]), 0.0).proved      # the wrong side
    for y in (np.array([0.0]), np.array([np.nan]), np.array([np.inf])):
        assert farkas_certificate(W, w, *bounds, y, 0.0).margin == -np.inf
    # a free cable y does not leave alone: no proof, whatever the numbers
    free = np.array([-np.inf, 0.0, 0.0]), np.array([np.inf, 10.0, 10.0])
    assert not farkas_certificate(W, w, *free, np.array([1.0]), 0.0).proved
    # an unbounded cable y leans on: y is moved off it, a proof when one remains ...
    assert farkas_certificate(np.array([[1.0, 2.0], [0.0, 1.0]]), np.array([-5.0, 30.0]), np.zeros(2),
                              np.array([np.inf, 10.0]), np.array([1e-9, 1.0]), 0.0).proved
    # ... and none when every y is beaten by the unbounded cable (2 T_0 can reach any w_0 >= 0)
    assert not farkas_certificate(np.array([[2.0, 1.0]]), np.array([100.0]), np.zeros(2),
                                  np.array([np.inf, 10.0]), np.array([1.0]), 0.0).proved


@pytest.mark.parametrize("size", [5e-324, 1e-310, 1e-200, 1.0, 1e200])
def test_a_tiny_or_huge_vector_proves_what_its_direction_proves(size: float) -> None:
    """The proof is homogeneous in ``y``: ``y`` of any size gives the same verdict.  With ``y`` subnormal the
    products ``W^T y`` underflowed to zero, and c_0 > 0 against an infinite t_max read as no lean at all: a
    feasible problem (``T = (1 / (1 + 2^-19), 0)`` meets ``w`` exactly) was "proved" infeasible by 512."""
    W = np.array([[0.5 + 2.0**-20, 0.0], [-0.5, 0.0]])
    w = np.array([0.5 + 2.0**-20, -0.5]) / (1.0 + 2.0**-19)
    feasible = np.array([1.0 / (1.0 + 2.0**-19), 0.0])
    assert np.abs(W @ feasible - w).max() <= 1e-16
    t_lo, t_hi = np.zeros(2), np.array([np.inf, 1.0])
    proof = farkas_certificate(W, w, t_lo, t_hi, np.array([3.0, 3.0]) * size, 0.0)
    assert not proof.proved
    # an infeasible problem's proof is the same at every size of its vector
    wanted = np.array([10.0, 10.0])
    bounded = np.array([1.0, 1.0])
    reference = farkas_certificate(W, wanted, t_lo, bounded, np.array([1.0, 1.0]), 0.0)
    scaled = farkas_certificate(W, wanted, t_lo, bounded, np.array([1.0, 1.0]) * size, 0.0)
    assert reference.proved and scaled.proved
    assert scaled.margin == pytest.approx(reference.margin, rel=1e-12)
