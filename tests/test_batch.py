"""allocate_batch: the vectorised closed forms agree with the per-call back-end and with the LP."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import ProblemSpec, problem_with_fixed_cable, random_problem
from taut.allocation import AllocationProblem, Allocator, QuadraticTerm, Status, allocate_batch, null_space_interval
from taut.allocation.backends.closed_form import ClosedFormBackend
from taut.allocation.batch import FAILED, INFEASIBLE, OPTIMAL, STATUS_CODES
from taut.allocation.feasibility import feasible_tensions
from taut.errors import RankDeficientError


def _batch_inputs(seed: int, K: int, m: int, r: int, scaled: bool, n_terms: int):
    rng = np.random.default_rng(seed)
    n = m + r
    W = rng.normal(size=(K, m, n))
    if scaled:
        W *= 10.0 ** rng.uniform(-2.0, 2.0, size=(K, 1, n))
    # Tensions partly outside the bounds so that some problems are infeasible.
    t0 = rng.uniform(-60.0, 450.0, size=(K, n))
    w = np.einsum("kij,kj->ki", W, t0)
    a = rng.normal(size=(K, n_terms, n)) if n_terms else None
    b = rng.normal(size=(K, n_terms)) * 300.0 if n_terms else None
    rho = 10.0 ** rng.uniform(-1.0, 1.0, size=n_terms) if n_terms else 1.0
    weights = rng.uniform(0.5, 2.0, size=n)
    t_ref = rng.uniform(0.0, 100.0, size=(K, n))
    t_max = np.where(rng.random(n) < 0.3, np.inf, 400.0)
    return W, w, a, b, rho, weights, t_ref, t_max


@pytest.mark.parametrize("r", [0, 1])
@pytest.mark.parametrize("scaled", [False, True])
@pytest.mark.parametrize("n_terms", [0, 1, 2])
def test_batch_equals_per_call_and_the_lp(r: int, scaled: bool, n_terms: int) -> None:
    K, m = 60, 5
    W, w, a, b, rho, weights, t_ref, t_max = _batch_inputs(7 * r + 3 * n_terms + scaled, K, m, r, scaled, n_terms)
    batch = allocate_batch(W, w, 10.0, t_max, term_a=a, term_b=b, rho=rho, weights=weights, t_ref=t_ref)
    assert batch.tensions.shape == (K, m + r) and np.all(np.isfinite(batch.tensions))
    counts = np.bincount(batch.status, minlength=len(STATUS_CODES))
    assert counts[OPTIMAL] >= 5 and counts[INFEASIBLE] >= 5, counts  # both kinds are exercised
    for k in range(K):
        terms = [QuadraticTerm(a[k, q], b[k, q], rho[q]) for q in range(n_terms)]
        problem = AllocationProblem(W=W[k], w=w[k], t_min=10.0, t_max=t_max, weights=weights, t_ref=t_ref[k],
                                    terms=terms)
        single = ClosedFormBackend().solve(problem.qp())
        lp_feasible = feasible_tensions(problem.W, problem.w, problem.t_min, problem.t_max).feasible
        assert (batch.status[k] == OPTIMAL) == lp_feasible, (k, batch.status[k])
        assert batch.statuses()[k] is single.status
        if single.status is Status.OPTIMAL:
            scale = np.abs(single.tensions).max()
            assert np.abs(batch.tensions[k] - single.tensions).max() <= 1e-9 * scale
            assert batch.bound_violation[k] <= 1e-9 * scale
            assert batch.wrench_residual[k] <= 1e-9 * np.abs(W[k]).sum(axis=1).max() * scale
        if r == 1:
            lo, hi = single.info["m_interval"]
            assert batch.m_lo[k] == pytest.approx(lo, rel=1e-9, abs=1e-9 * (abs(lo) + abs(hi)))
            assert batch.m_hi[k] == pytest.approx(hi, rel=1e-9, abs=1e-9 * (abs(lo) + abs(hi)))


def test_batch_interval_matches_null_space_interval() -> None:
    W, w, *_ = _batch_inputs(11, 30, 4, 1, False, 0)
    batch = allocate_batch(W, w, 10.0, 400.0)
    for k in range(30):
        interval = null_space_interval(W[k], w[k], 10.0, 400.0)
        assert batch.m_lo[k] == pytest.approx(interval.m_lo, rel=1e-9, abs=1e-7)
        assert batch.m_hi[k] == pytest.approx(interval.m_hi, rel=1e-9, abs=1e-7)
        if not interval.empty:
            assert np.allclose(batch.tensions[k], interval.tensions(batch.m[k]), rtol=1e-9, atol=1e-7)


def test_batch_fixed_cable_and_singular_matrix() -> None:
    fixed = problem_with_fixed_cable(seed=4, m=4, fixed=2)
    singular = np.array([[1.0, 2.0, 3.0, 4.0, 5.0]] * 4)  # rank 1
    W = np.stack([fixed.W, singular])
    w = np.stack([fixed.w, np.ones(4)])
    batch = allocate_batch(W, w, fixed.t_min, fixed.t_max)
    single = ClosedFormBackend().solve(fixed.qp())
    assert batch.status[0] == OPTIMAL and np.allclose(batch.tensions[0], single.tensions, rtol=1e-9)
    assert batch.status[1] == FAILED and np.all(batch.tensions[1] == 0.0)
    # Tightening the m-independent cable's bound below its tension empties the interval.
    t_max = fixed.t_max.copy()
    t_max[2] = single.tensions[2] - 1.0
    blocked = allocate_batch(fixed.W[None], fixed.w[None], fixed.t_min, t_max)
    assert blocked.status[0] == INFEASIBLE and blocked.m_lo[0] > blocked.m_hi[0]


@pytest.mark.parametrize("kwargs, match", [
    ({"W": np.ones((2, 3))}, r"shape \(K, m, n\)"),
    ({"W": np.ones((2, 3, 5)), "w": np.ones((2, 3))}, "r = n - m in"),
    ({"w": np.ones((3, 3))}, r"w must have shape \(2, 3\)"),
    ({"w": np.full((2, 3), np.nan)}, "finite"),
    ({"t_min": 5.0, "t_max": 1.0}, "t_min <= t_max"),
    ({"t_min": np.zeros(3)}, r"t_min must be a scalar, \(4,\) or \(2, 4\)"),
    ({"weights": -1.0}, "weights must be finite and > 0"),
    ({"term_a": np.ones((2, 4))}, "term_a given without term_b"),
    ({"term_a": np.ones((2, 3)), "term_b": np.ones(2)}, "term_a must have shape"),
    ({"term_a": np.ones((2, 4)), "term_b": np.ones(2), "rho": -1.0}, "rho must be >= 0"),
])
def test_batch_bad_input(kwargs: dict, match: str) -> None:
    rng = np.random.default_rng(0)
    arguments = {"W": rng.normal(size=(2, 3, 4)), "w": rng.normal(size=(2, 3))} | kwargs
    with pytest.raises(ValueError, match=match):
        allocate_batch(**arguments)


EPS = np.finfo(float).eps


def _conditioned_batch(seed: int, K: int, m: int, kappas: np.ndarray):
    """r = 1 problems whose W has condition number ``kappas[k]`` (singular values log-spaced from 1 to 1/kappa)."""
    rng = np.random.default_rng(seed)
    n = m + 1
    W = np.empty((K, m, n))
    for k in range(K):
        U = np.linalg.qr(rng.normal(size=(m, m)))[0]
        V = np.linalg.qr(rng.normal(size=(n, n)))[0][:, :m]
        W[k] = (U * np.logspace(0.0, -np.log10(kappas[k]), m)) @ V.T * 10.0 ** rng.uniform(-1.0, 1.0)
    t0 = rng.uniform(-60.0, 450.0, size=(K, n))
    w = np.einsum("kij,kj->ki", W, t0)
    a = rng.normal(size=(K, 1, n))
    b = rng.normal(size=(K, 1)) * 300.0
    return W, w, a, b


def _rounding_bound(problem: AllocationProblem, tensions: np.ndarray, direction: np.ndarray) -> float:
    """Largest ``|T_batch - T_tick|_inf`` the rounding of the two factorisations allows (N).

    Both paths solve the same problem with a backward-stable factorisation of W:
    the tick's Householder QR and the batch's LU with partial pivoting (growth
    at most ``2^(m-1)``) each give a line ``T_bar + n m`` exact for a W perturbed
    by ``gamma ||W||``, ``gamma = 2^(m-1) n eps``.  A full-row-rank W moves its
    minimum-norm solution and its null vector by at most ``2 kappa(W) gamma``
    relative (the system is consistent), so the line moves by
    ``2 kappa(W) gamma (|T_bar| + |m|) <= 4 kappa(W) gamma tau`` with
    ``tau = max(|T|_inf, largest finite bound)``; the minimiser of the strictly
    convex J on the line moves by at most ``kappa(H)`` times that, and a clip
    at cable i's bound divides the move of the other cables by ``|n_i|`` (taken
    as the smallest component, ``nu = min(1, sqrt(n) min_i |n_i|)``).  Two
    paths, each with its error: ``8 kappa(W) kappa(H) gamma tau / nu``.
    """
    qp = problem.qp()
    n = qp.n
    gamma = 2.0 ** (qp.m - 1) * n * EPS
    bounds = np.concatenate([qp.t_lo, qp.t_hi])
    tau = max(float(np.abs(tensions).max()), float(np.abs(bounds[np.isfinite(bounds)]).max(initial=0.0)))
    nu = min(1.0, np.sqrt(n) * float(np.abs(direction).min()))
    return 8.0 * np.linalg.cond(problem.W) * np.linalg.cond(qp.H) * gamma * tau / nu


@pytest.mark.parametrize("m", [3, 5, 6])
def test_lanes_agree_with_the_tick_to_the_rounding_bound_also_near_degenerate(m: int) -> None:
    """The LU lanes (and, past their tests, the QR) against the per-call closed form, kappa(W) 1 to 1e9.

    Tensions within :func:`_rounding_bound`, the same status except where the
    interval of m is empty or not by less than the bound, the interval within
    the bound; the batch's optimum satisfies the 1-D optimality conditions
    (``n'g = 0`` inside the interval, ``n'g >= 0`` at ``m_lo``, ``<= 0`` at
    ``m_hi``, g = H T + f) and every answer is finite.
    """
    K = 70
    kappas = 10.0 ** np.tile(np.arange(0.0, 10.0), K // 10)
    W, w, a, b = _conditioned_batch(m, K, m, kappas)
    batch = allocate_batch(W, w, 10.0, 400.0, term_a=a, term_b=b, rho=0.7)
    assert np.all(np.isfinite(batch.tensions))
    compared = 0
    for k in range(K):
        problem = AllocationProblem(W=W[k], w=w[k], t_min=10.0, t_max=400.0, terms=[QuadraticTerm(a[k, 0], b[k, 0],
                                                                                                   0.7)])
        single = ClosedFormBackend().solve(problem.qp())
        direction = null_space_interval(W[k], w[k], 10.0, 400.0).direction
        bound = _rounding_bound(problem, batch.tensions[k], direction)
        lo, hi = single.info["m_interval"]
        if abs(hi - lo) <= bound:
            continue                      # feasibility itself within rounding
        compared += 1
        assert batch.statuses()[k] is single.status, k
        assert abs(batch.m_lo[k] - lo) <= bound and abs(batch.m_hi[k] - hi) <= bound
        if single.status is not Status.OPTIMAL:
            continue
        assert np.abs(batch.tensions[k] - single.tensions).max() <= bound, (k, kappas[k])
        qp = problem.qp()
        slope = direction @ (qp.H @ batch.tensions[k] + qp.f)
        slack = bound * np.abs(qp.H).sum(axis=1).max() + 4 * n_of(qp) * EPS * (
            np.abs(qp.H).max() * np.abs(batch.tensions[k]).max() + np.abs(qp.f).max())
        if batch.m[k] == batch.m_lo[k]:
            assert slope >= -slack
        elif batch.m[k] == batch.m_hi[k]:
            assert slope <= slack
        else:
            assert abs(slope) <= slack
    assert compared >= K - 3


def n_of(qp) -> int:
    """Cables of a QP."""
    return int(qp.n)


def test_a_row_in_other_units_takes_the_qr_path_and_is_the_tick_to_the_bit() -> None:
    """A wrench row 1e8 smaller (``min|U_jj| / max|U_ij|`` ~1e-8): the problem takes the tick's QR and closed form.

    The same kernels on the same arrays, so the same tensions to the last bit;
    its neighbours in the same lanes keep their own answers.
    """
    W, w, *_ = _batch_inputs(5, 40, 5, 1, False, 0)
    W[7, 2] *= 1e-8
    w[7, 2] *= 1e-8
    batch = allocate_batch(W, w, 10.0, 400.0)
    for k in (6, 7, 8):
        single = ClosedFormBackend().solve(AllocationProblem(W=W[k], w=w[k], t_min=10.0, t_max=400.0).qp())
        assert batch.statuses()[k] is single.status
        if k == 7:
            assert single.status is Status.OPTIMAL
            assert np.array_equal(batch.tensions[k], single.tensions)
        elif single.status is Status.OPTIMAL:
            assert np.abs(batch.tensions[k] - single.tensions).max() <= 1e-9 * np.abs(single.tensions).max()


def test_singular_lanes_fail_alone() -> None:
    """Rank-deficient problems among good ones in one block of lanes: FAILED with zero tensions, as per call.

    W of rank m - 1, W with a zero row and W with a near-dependent row (kappa
    ~ 1e14, past the QR's rank test) are FAILED; their neighbours in the same
    lanes are the per-call answers.
    """
    W, w, *_ = _batch_inputs(9, 40, 5, 1, False, 0)
    W[3, 4] = W[3, 0] + W[3, 1]                      # rank 4
    w[3, 4] = w[3, 0] + w[3, 1]
    W[10, 2] = 0.0                                   # a zero row
    W[20, 1] = W[20, 0] * (1.0 + 1e-14)              # near-dependent
    batch = allocate_batch(W, w, 10.0, 400.0)
    assert np.all(np.isfinite(batch.tensions))
    for k in (3, 10, 20):
        assert batch.status[k] == FAILED and np.all(batch.tensions[k] == 0.0)
    for k in (2, 4, 11, 19, 21):
        single = ClosedFormBackend().solve(AllocationProblem(W=W[k], w=w[k], t_min=10.0, t_max=400.0).qp())
        assert batch.statuses()[k] is single.status
        if single.status is Status.OPTIMAL:
            assert np.abs(batch.tensions[k] - single.tensions).max() <= 1e-9 * np.abs(single.tensions).max()


def test_a_rating_far_above_the_tensions_does_not_admit_a_pushing_cable() -> None:
    # r = 0: T = W^-1 w has a cable at -50 N against t_min = 0. With t_max = 1e10 the bound tolerance of the
    # problem alone, 1e-6 tau = 1e4 N, admitted it: the batch said optimal with a violation of 50 N.
    W = np.random.default_rng(0).normal(size=(6, 6))
    w = W @ np.array([-50.0, 100.0, 100.0, 100.0, 100.0, 100.0])
    for t_max in (1e3, 1e10):
        batch = allocate_batch(W[None], w[None], 0.0, t_max)
        single = Allocator("closed-form").solve(AllocationProblem(W=W, w=w, t_min=0.0, t_max=t_max))
        assert batch.statuses()[0] is not Status.OPTIMAL and batch.bound_violation[0] == pytest.approx(50.0)
        assert single.status is not Status.OPTIMAL and np.all(single.tensions >= 0.0)


def test_a_null_vector_with_opposite_components_of_equal_size_is_signed_as_the_tick_signs_it() -> None:
    """``W = A (I - v v')``, ``v ~ [1, -1, 1, -1]``: ``max n + min n`` is rounding, of either sign per factorisation.

    The batch's LU and the tick's QR must still choose the same n (the
    shared :func:`~taut.allocation.qr.null_sign`): the same interval of
    m and the same m, to the rounding bound, and the same tensions and
    status; the tick's n is ``+-v`` with its first component positive (the
    tie-break by the lowest index).
    """
    rng = np.random.default_rng(1)
    K = 200
    v = np.array([1.0, -1.0, 1.0, -1.0]) / 2.0
    W = np.einsum("kij,jl->kil", rng.normal(size=(K, 3, 4)), np.eye(4) - np.outer(v, v))
    w = np.einsum("kij,kj->ki", W, rng.uniform(20.0, 300.0, size=(K, 4)))
    batch = allocate_batch(W, w, 10.0, 400.0)
    for k in range(K):
        problem = AllocationProblem(W=W[k], w=w[k], t_min=10.0, t_max=400.0)
        single = ClosedFormBackend().solve(problem.qp())
        direction = null_space_interval(W[k], w[k], 10.0, 400.0).direction
        assert np.abs(direction - v).max() <= 1e-9
        assert batch.statuses()[k] is single.status is Status.OPTIMAL
        bound = _rounding_bound(problem, single.tensions, direction)
        lo, hi = single.info["m_interval"]
        assert abs(batch.m_lo[k] - lo) <= bound and abs(batch.m_hi[k] - hi) <= bound, k
        assert abs(batch.m[k] - single.info["m"]) <= bound, k
        assert np.abs(batch.tensions[k] - single.tensions).max() <= bound


@pytest.mark.parametrize("s", [1e5, 1e6, 1e12])
def test_rows_of_very_different_scale_are_failed_as_per_call(s: float) -> None:
    """``W = [[1, 0, .5], [s, 1, .5 s]]``: LU pivots 1 and 1, but the QR's rank estimate ``~ 1 / (1.25 s^2)``.

    Past the QR's rank test for s >= 1e5 (``kappa(W) ~ s^2``), so a call
    refuses the problem; the batch must report FAILED with zero tensions (not
    OPTIMAL with tensions off by up to 5e-5 N at s = 1e12), whichever lane it
    sits in, and its neighbours keep the per-call answers.
    """
    W, w, *_ = _batch_inputs(9, 40, 2, 1, False, 0)
    for k in (0, 17, 31, 39):
        W[k] = [[1.0, 0.0, 0.5], [s, 1.0, 0.5 * s]]
        w[k] = [1.0, s + 0.3]
        with pytest.raises(RankDeficientError):
            AllocationProblem(W=W[k], w=w[k], t_min=0.0, t_max=1e3)
    batch = allocate_batch(W, w, 0.0, 1e3)
    for k in (0, 17, 31, 39):
        assert batch.status[k] == FAILED and np.all(batch.tensions[k] == 0.0), (k, batch.statuses()[k])
    for k in (1, 16, 18, 30, 32, 38):
        single = ClosedFormBackend().solve(AllocationProblem(W=W[k], w=w[k], t_min=0.0, t_max=1e3).qp())
        assert batch.statuses()[k] is single.status
        if single.status is Status.OPTIMAL:
            assert np.abs(batch.tensions[k] - single.tensions).max() <= 1e-9 * np.abs(single.tensions).max()


def test_rows_of_different_scale_below_the_rank_test_keep_the_lu_answer() -> None:
    """The same W at s = 1e3 (QR estimate 9e-7, well conditioned enough): OPTIMAL, the per-call tensions."""
    s = 1e3
    W = np.array([[[1.0, 0.0, 0.5], [s, 1.0, 0.5 * s]]])
    w = np.array([[1.0, s + 0.3]])
    batch = allocate_batch(W, w, 0.0, 1e3)
    single = ClosedFormBackend().solve(AllocationProblem(W=W[0], w=w[0], t_min=0.0, t_max=1e3).qp())
    assert single.status is Status.OPTIMAL and batch.statuses()[0] is Status.OPTIMAL
    problem = AllocationProblem(W=W[0], w=w[0], t_min=0.0, t_max=1e3)
    direction = null_space_interval(W[0], w[0], 0.0, 1e3).direction
    assert np.abs(batch.tensions[0] - single.tensions).max() <= _rounding_bound(problem, single.tensions, direction)


@pytest.mark.parametrize("scale", [1e-200, 1e-160, 1e160, 1e200])
def test_the_lanes_answer_does_not_depend_on_the_units_of_the_wrench(scale: float) -> None:
    """``(s W, s w)`` is the problem ``(W, w)``: the same statuses and tensions (to 1e-12) for s = 1e-200 .. 1e200.

    Gaussian elimination has no squares, so it neither overflows nor
    underflows where the QR's column norms would (the tick refuses such a W
    with a message); the check is relative to ``|w|`` and ``|W| tau``, so it
    holds at any scale.
    """
    W, w, *_ = _batch_inputs(9, 40, 5, 1, False, 0)
    reference = allocate_batch(W, w, 10.0, 400.0)
    scaled = allocate_batch(W * scale, w * scale, 10.0, 400.0)
    assert np.array_equal(scaled.status, reference.status)
    assert np.abs(scaled.tensions - reference.tensions).max() <= 1e-12 * 400.0


@settings(max_examples=20, deadline=None)
@given(st.integers(2, 6), st.integers(1, 40), st.integers(0, 2**32 - 1), st.booleans(), st.booleans())
def test_any_batch_of_random_problems_is_the_tick_within_the_bound(m: int, K: int, seed: int, scaled: bool,
                                                                  weighted: bool) -> None:
    """Random r = 1 batches (conftest's ``random_problem``, one spec): per-call status, tensions within the bound.

    The terms' weights are folded into their rows (``rho (a T - b)^2 = (sqrt(rho) a T - sqrt(rho) b)^2``), since
    a batch shares rho across problems.
    """
    spec = ProblemSpec(m=m, r=1, scaled=scaled, n_terms=1, weighted=weighted)
    problems = [random_problem(seed + k, spec) for k in range(K)]
    n = m + 1
    a = np.array([[np.sqrt(p.terms[0].rho) * p.terms[0].a] for p in problems])
    b = np.array([[np.sqrt(p.terms[0].rho) * p.terms[0].b] for p in problems])
    batch = allocate_batch(np.array([p.W for p in problems]), np.array([p.w for p in problems]), 10.0, 400.0,
                           term_a=a, term_b=b, rho=1.0,
                           weights=np.array([p.qp().weights for p in problems]),
                           t_ref=np.array([p.qp().t_ref for p in problems]))
    for k, problem in enumerate(problems):
        single = ClosedFormBackend().solve(problem.qp())
        assert batch.statuses()[k] is single.status
        direction = null_space_interval(problem.W, problem.w, 10.0, 400.0).direction
        assert batch.tensions[k].shape == (n,)
        if single.status is Status.OPTIMAL:
            bound = _rounding_bound(problem, single.tensions, direction)
            assert np.abs(batch.tensions[k] - single.tensions).max() <= bound


@pytest.mark.parametrize("per_problem", ["bounds", "costs"])
def test_per_problem_arrays_in_a_partly_filled_last_block_are_the_tick(per_problem: str) -> None:
    """K = 65 (the last block of lanes holds one problem), per-problem (K, n) arrays beside shared ones.

    Either the bounds (with inf entries) are per problem and the weights and references shared, or the
    reverse; two problems (in the first block and the last) have a wrench row 1e8 smaller, so they take the
    tick's QR path beside accepted lanes.  Every problem has the status of a single call and, where optimal,
    its tensions to 1e-9 of the largest: these W are normal 5x6 matrices (kappa ~10), for which
    :func:`_rounding_bound` is far below that, and the QR-path problems run the tick's own kernels.
    """
    K, m, n = 65, 5, 6
    rng = np.random.default_rng(21)
    W = rng.normal(size=(K, m, n))
    w = np.einsum("kij,kj->ki", W, rng.uniform(-60.0, 450.0, size=(K, n)))
    for k in (3, 64):
        W[k, 2] *= 1e-8
        w[k, 2] *= 1e-8
    if per_problem == "bounds":
        t_min = rng.uniform(0.0, 30.0, size=(K, n))
        t_max = np.where(rng.random((K, n)) < 0.3, np.inf, rng.uniform(300.0, 450.0, size=(K, n)))
        weights, t_ref = rng.uniform(0.5, 2.0, size=n), rng.uniform(0.0, 100.0, size=n)
    else:
        t_min, t_max = np.full(n, 10.0), np.where(rng.random(n) < 0.3, np.inf, 400.0)
        weights, t_ref = rng.uniform(0.5, 2.0, size=(K, n)), rng.uniform(0.0, 100.0, size=(K, n))
    batch = allocate_batch(W, w, t_min, t_max, weights=weights, t_ref=t_ref)
    lo, hi = np.broadcast_to(t_min, (K, n)), np.broadcast_to(t_max, (K, n))
    c, ref = np.broadcast_to(weights, (K, n)), np.broadcast_to(t_ref, (K, n))
    for k in range(K):
        problem = AllocationProblem(W=W[k], w=w[k], t_min=lo[k], t_max=hi[k], weights=c[k], t_ref=ref[k])
        single = ClosedFormBackend().solve(problem.qp())
        assert batch.statuses()[k] is single.status, k
        if single.status is Status.OPTIMAL:
            assert np.abs(batch.tensions[k] - single.tensions).max() <= 1e-9 * np.abs(single.tensions).max(), k
    counts = np.bincount(batch.status, minlength=len(STATUS_CODES))
    assert counts[OPTIMAL] >= 5 and counts[INFEASIBLE] >= 5, counts
