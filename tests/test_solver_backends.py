"""The solver back-ends (qpsolvers:*, osqp, clarabel, cvxpy[:*]) against an exact reference.

The reference optimum is found without any QP solver: for a strictly convex QP
whose optimum has at most r = n - m active bounds (the generic case, and the
case of every problem built here), the optimum is the lowest-objective
primal-feasible point among the equality-constrained minimisers over all
faces with at most r active bounds (each solved from its KKT system).
"""

from __future__ import annotations

import functools
import importlib.util
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from taut.allocation.allocator import Allocator
from taut.allocation.problem import AllocationProblem, QuadraticTerm
from taut.allocation.qp_data import QPData
from taut.allocation.registry import available_backends, make_backend, spec_of
from taut.allocation.result import AllocationResult, Status
from taut.errors import BackendOptionError

#: These tests check answers (warm starts, persistent workspaces), not deadlines: a generous time budget, so
#: that a machine busy with other work does not turn a correct answer into a missed one.
TIMING_IS_NOT_TESTED = 60.0


def _untimed(name: str) -> Allocator:
    """An allocator on ``name`` whose back-end and budget both allow a minute per call."""
    return Allocator(make_backend(name, time_limit=TIMING_IS_NOT_TESTED), fallback="none",
                     time_limit=TIMING_IS_NOT_TESTED)

FAMILIES = ("qpsolvers", "daqp", "osqp", "clarabel", "cvxpy")


def _module_exists(name: str) -> bool:
    return importlib.util.find_spec(spec_of(name).module) is not None


VARIANTS = [name for name in available_backends() if name.split(":")[0] in FAMILIES and _module_exists(name)]

#: Relative tolerances the answers must meet (the allocator's verification is 1e-6).
RTOL_OBJECTIVE = 1e-6
RTOL_FEASIBILITY = 1e-6
RTOL_KKT = 1e-6


def exact_optimum(qp: QPData) -> np.ndarray:
    """Enumerate faces with <= r active bounds; the best feasible face minimiser is the optimum."""
    m, n = qp.m, qp.n
    best, best_value = None, np.inf
    scale = max(1.0, np.max(np.abs(np.concatenate([qp.t_lo[np.isfinite(qp.t_lo)],
                                                     qp.t_hi[np.isfinite(qp.t_hi)], [1.0]]))))
    for k in range(n - m + 1):
        for active in itertools.combinations(range(n), k):
            for sides in itertools.product((0, 1), repeat=k):
                values = [qp.t_lo[i] if side == 0 else qp.t_hi[i] for i, side in zip(active, sides)]
                if not np.all(np.isfinite(values)):
                    continue
                rows = np.zeros((k, n))
                rows[np.arange(k), list(active)] = 1.0
                C = np.vstack([qp.W, rows])
                d = np.concatenate([qp.w, values])
                kkt = np.block([[qp.H, C.T], [C, np.zeros((m + k, m + k))]])
                try:
                    solution = np.linalg.solve(kkt, np.concatenate([-qp.f, d]))
                except np.linalg.LinAlgError:
                    continue
                T = solution[:n]
                if np.all(T >= qp.t_lo - 1e-9 * scale) and np.all(T <= qp.t_hi + 1e-9 * scale):
                    value = qp.quadratic_value(T)
                    if value < best_value:
                        best, best_value = T, value
    assert best is not None, "reference found no feasible face: the test problem is not feasible"
    return best


@dataclass(frozen=True)
class Case:
    label: str
    problem: AllocationProblem


def _random_case(seed: int, m: int, r: int, *, terms: bool, finite_max: bool, scaled: bool = False) -> Case:
    """A feasible problem: w = W T0 with T0 strictly inside the bounds, >= 1 bound active at the optimum.

    Draws from ``seed``, ``seed + 1000``, ... until the optimum has an active
    bound (deterministic for a given seed).
    """
    for attempt in range(50):
        case = _draw_case(seed + 1000 * attempt, m, r, terms=terms, finite_max=finite_max, scaled=scaled)
        qp = case.problem.qp()
        T = exact_optimum(qp)
        tol = 1e-9 * np.max(np.abs(T))
        if np.any(np.isclose(T, qp.t_lo, rtol=0, atol=tol) | np.isclose(T, qp.t_hi, rtol=0, atol=tol)):
            return case
    raise AssertionError(f"no case with an active bound from seed {seed}")


def _draw_case(seed: int, m: int, r: int, *, terms: bool, finite_max: bool, scaled: bool) -> Case:
    rng = np.random.default_rng(seed)
    n = m + r
    W = rng.normal(size=(m, n))
    t_min, t_max = 10.0, 150.0
    T0 = rng.uniform(20.0, 140.0, n)
    # A reference above t_max for some cables pushes them onto their upper bounds.
    t_ref = rng.uniform(0.0, 250.0, n)
    if scaled:
        # Rows in N and N m of very different size, tensions of kN, cost weights over 4 decades.
        W = W * np.logspace(-2, 3, m)[:, None]
        T0, t_min, t_max, t_ref = T0 * 100.0, t_min * 100.0, t_max * 100.0, t_ref * 100.0
    quadratic = [QuadraticTerm(rng.normal(size=n), float(rng.normal() * 50.0), 10.0 ** rng.uniform(-1, 2))
                 for _ in range(2 if terms else 0)]
    problem = AllocationProblem(
        W=W, w=W @ T0, t_min=t_min, t_max=t_max if finite_max else np.inf,
        weights=10.0 ** rng.uniform(-2, 2, n) if scaled else 1.0, t_ref=t_ref, terms=quadratic,
    )
    label = f"seed{seed}-{m}x{n}{'-terms' if terms else ''}{'-tmax' if finite_max else '-inf'}" \
            f"{'-scaled' if scaled else ''}"
    return Case(label, problem)


CASES = [
    _random_case(1, 5, 1, terms=True, finite_max=True),
    _random_case(2, 5, 1, terms=False, finite_max=False),
    _random_case(3, 3, 2, terms=True, finite_max=False),
    _random_case(4, 4, 2, terms=False, finite_max=True),
    _random_case(5, 6, 2, terms=True, finite_max=True),
    _random_case(6, 3, 3, terms=True, finite_max=True),
    _random_case(7, 2, 3, terms=False, finite_max=False),
    _random_case(8, 5, 3, terms=True, finite_max=False),
    _random_case(9, 5, 1, terms=True, finite_max=True, scaled=True),
    _random_case(10, 4, 2, terms=False, finite_max=False, scaled=True),
]
REFERENCES = {case.label: exact_optimum(case.problem.qp()) for case in CASES}


def _feasibility_errors(qp: QPData, T: np.ndarray) -> tuple[float, float]:
    """Relative wrench residual and bound violation (scales as in taut.allocation.verify)."""
    residual = np.max(np.abs(qp.W @ T - qp.w))
    residual_scale = max(np.max(np.abs(qp.w)), np.max(np.sum(np.abs(qp.W), axis=1)) * np.max(np.abs(T)))
    violation = max(0.0, np.max(qp.t_lo - T), np.max(T - qp.t_hi))
    return residual / residual_scale, violation / np.max(np.abs(T))


def _kkt_errors(qp: QPData, T: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[float, float, float]:
    """Relative stationarity, dual-sign and complementarity errors of ``H T + f + W'y + z = 0``."""
    gradient = qp.H @ T + qp.f
    scale = max(np.max(np.abs(qp.H @ T)), np.max(np.abs(qp.f)), np.max(np.abs(qp.W.T @ y)), np.max(np.abs(z)),
                1e-300)
    stationarity = np.max(np.abs(gradient + qp.W.T @ y + z)) / scale
    t_scale = np.max(np.abs(T))
    # z < 0 only at an active lower bound, z > 0 only at an active upper bound.
    # Multipliers on infinite bounds are judged by ``wrong_sign`` below.
    gap_lo = np.where((z < 0) & np.isfinite(qp.t_lo), T - qp.t_lo, 0.0)
    gap_hi = np.where((z > 0) & np.isfinite(qp.t_hi), qp.t_hi - T, 0.0)
    complementarity = np.max(np.abs(z) * np.maximum(gap_lo, gap_hi)) / (scale * t_scale)
    wrong_sign = max(np.max(np.where(np.isinf(qp.t_hi), np.maximum(z, 0.0), 0.0)),
                     np.max(np.where(np.isinf(qp.t_lo), np.maximum(-z, 0.0), 0.0))) / scale
    return stationarity, wrong_sign, complementarity


def _assert_matches_reference(name: str, case: Case, solution) -> None:
    qp = case.problem.qp()
    assert solution.status is Status.OPTIMAL, f"{name} on {case.label}: {solution.status} ({solution.message})"
    T = solution.tensions
    assert T is not None and np.all(np.isfinite(T))
    residual, violation = _feasibility_errors(qp, T)
    assert residual <= RTOL_FEASIBILITY, f"{name} on {case.label}: relative wrench residual {residual:.2e}"
    assert violation <= RTOL_FEASIBILITY, f"{name} on {case.label}: relative bound violation {violation:.2e}"
    reference = REFERENCES[case.label]
    J, J_ref = case.problem.objective_value(T), case.problem.objective_value(reference)
    assert abs(J - J_ref) <= RTOL_OBJECTIVE * abs(J_ref), \
        f"{name} on {case.label}: J = {J!r} vs exact {J_ref!r} (relative {(J - J_ref) / J_ref:.2e})"
    assert solution.eq_multipliers is not None and solution.bound_multipliers is not None, \
        f"{name} returned no multipliers"
    stationarity, wrong_sign, complementarity = _kkt_errors(qp, T, solution.eq_multipliers,
                                                            solution.bound_multipliers)
    assert stationarity <= RTOL_KKT, f"{name} on {case.label}: relative stationarity error {stationarity:.2e}"
    assert wrong_sign <= RTOL_KKT, f"{name} on {case.label}: multiplier on an infinite bound {wrong_sign:.2e}"
    assert complementarity <= RTOL_KKT, f"{name} on {case.label}: complementarity error {complementarity:.2e}"


#: Back-ends whose claimed optima are known to miss the exact reference; measured
#: here, reported rather than hidden: a failed check of one of them is an xfail
#: carrying the measured numbers (run pytest with -rx to see them).
KNOWN_INACCURATE: dict[str, tuple[str, frozenset[str] | None]] = {
    "qpsolvers:ecos": (
        "ECOS solves the QP through qpsolvers' SOCP reformulation: at abstol = reltol = feastol = 1e-9 "
        "its multipliers miss stationarity by 1e-5..1e-3 relative, some solves end 'inaccurate' "
        "(exit 10) and badly scaled ones in 'numerical problems' (exit -2)", None),
    "cvxpy:PROXQP": (
        "through cvxpy, PROXQP reports 'infeasible' on this feasible badly scaled problem at every "
        "eps_abs from 1e-7 to 1e-9 (qpsolvers:proxqp solves it)",
        frozenset({CASES[8].label})),
}


def _check(name: str, check, *args, label: str | None = None) -> None:
    """Run ``check``; a failure of a KNOWN_INACCURATE back-end (on its listed cases) is an xfail."""
    try:
        check(*args)
    except AssertionError as error:
        reason, labels = KNOWN_INACCURATE.get(name, (None, frozenset()))
        if reason is not None and (labels is None or label in labels):
            pytest.xfail(f"{reason}; here: {error}")
        raise


@pytest.fixture(scope="module", params=VARIANTS)
def backend(request):
    return make_backend(request.param)


def test_variants_cover_the_issue_list():
    names = set(VARIANTS)
    for solver in ("daqp", "quadprog", "proxqp", "piqp", "clarabel", "osqp", "highs", "scs", "ecos"):
        assert f"qpsolvers:{solver}" in names
    assert "osqp" in names


def test_reference_is_exact_by_kkt():
    """The enumeration reference itself passes a KKT check with multipliers from its active set."""
    for case in CASES:
        qp = case.problem.qp()
        T = REFERENCES[case.label]
        at_bound = np.isclose(T, qp.t_lo, rtol=0, atol=1e-9 * np.max(np.abs(T))) | \
            np.isclose(T, qp.t_hi, rtol=0, atol=1e-9 * np.max(np.abs(T)))
        C = np.vstack([qp.W, np.eye(qp.n)[at_bound]])
        multipliers, *_ = np.linalg.lstsq(C.T, -(qp.H @ T + qp.f), rcond=None)
        z = np.zeros(qp.n)
        z[at_bound] = multipliers[qp.m:]
        stationarity, wrong_sign, complementarity = _kkt_errors(qp, T, multipliers[:qp.m], z)
        assert stationarity < 1e-9 and wrong_sign == 0.0 and complementarity < 1e-9
        # Dual sign: the reference is optimal only if lower-bound multipliers are <= 0, upper >= 0.
        lower = np.isclose(T, qp.t_lo, rtol=0, atol=1e-9 * np.max(np.abs(T)))
        assert np.all(z[lower] <= 1e-9 * np.max(np.abs(z) + 1.0)), case.label
        assert np.all(z[~lower] >= -1e-9 * np.max(np.abs(z) + 1.0)), case.label
        assert np.any(at_bound), f"{case.label}: no active bound, the case tests nothing about bounds"


@pytest.mark.parametrize("case", CASES, ids=[case.label for case in CASES])
def test_random_feasible_problem_matches_exact_optimum(backend, case):
    _check(backend.name, _assert_matches_reference, backend.name, case, backend.solve(case.problem.qp()),
           label=case.label)


def _two_cable_qp(upper: bool) -> QPData:
    """min 1/2 (T1^2 + T2^2), T1 + T2 = 10, with T1 >= 6 (lower case) or T2 <= 3 (upper case)."""
    t_lo = np.array([6.0, -np.inf]) if not upper else np.array([-np.inf, -np.inf])
    t_hi = np.array([np.inf, np.inf]) if not upper else np.array([np.inf, 3.0])
    return AllocationProblem(W=np.ones((1, 2)), w=np.array([10.0]), t_min=t_lo, t_max=t_hi).qp()


@pytest.mark.parametrize("upper", [False, True], ids=["lower-active", "upper-active"])
def test_multiplier_sign_convention(backend, upper):
    """Known multipliers: T = (6, 4), y = -4, z = (-2, 0); and T = (7, 3), y = -7, z = (0, 4)."""
    solution = backend.solve(_two_cable_qp(upper))
    T_exact, y_exact, z_exact = ((7.0, 3.0), -7.0, (0.0, 4.0)) if upper else ((6.0, 4.0), -4.0, (-2.0, 0.0))

    def check() -> None:
        assert solution.status is Status.OPTIMAL, solution.message
        # Relative to the multipliers' size (7), as in the KKT checks.
        np.testing.assert_allclose(solution.tensions, T_exact, rtol=0, atol=RTOL_FEASIBILITY * 10.0)
        np.testing.assert_allclose(solution.eq_multipliers, [y_exact], rtol=0, atol=RTOL_KKT * 7.0)
        np.testing.assert_allclose(solution.bound_multipliers, z_exact, rtol=0, atol=RTOL_KKT * 7.0)

    _check(backend.name, check)


def _infeasible_problem() -> AllocationProblem:
    """Six cables of at most 100 N cannot produce this wrench; confirmed by an LP."""
    rng = np.random.default_rng(42)
    W = rng.normal(size=(5, 6))
    w = W @ rng.uniform(20.0, 80.0, 6) + 2000.0 * rng.normal(size=5)
    return AllocationProblem(W=W, w=w, t_min=10.0, t_max=100.0)


def test_infeasible_problem_is_confirmed_by_lp():
    problem = _infeasible_problem()
    lp = linprog(np.zeros(problem.n), A_eq=problem.W, b_eq=problem.w,
                 bounds=list(zip(problem.t_min, problem.t_max)), method="highs")
    assert lp.status == 2, lp.message


def test_infeasible_problem_is_never_optimal(backend):
    problem = _infeasible_problem()
    solution = backend.solve(problem.qp())
    assert solution.status in (Status.INFEASIBLE, Status.FAILED, Status.INACCURATE), \
        f"{backend.name} claims {solution.status} on an infeasible problem ({solution.message})"
    assert solution.message, "the solver's own words must be kept"


def test_solve_after_infeasible_recovers(backend):
    """A persistent workspace that just saw an infeasible problem still solves the next one exactly."""
    backend.solve(_infeasible_problem().qp())
    _check(backend.name, _assert_matches_reference, backend.name, CASES[0], backend.solve(CASES[0].problem.qp()),
           label=CASES[0].label)


@functools.cache
def _marginally_infeasible_problem(seed: int, excess: float) -> AllocationProblem:
    """A 5x6 problem whose wrench lies just outside the feasible set (relative ``excess`` past its edge).

    The edge is found by bisection with the LP along ``w = W T0 + s d``; such
    problems are where some iterative solvers' infeasibility tests do not fire.
    """
    rng = np.random.default_rng(seed)
    W = rng.normal(size=(5, 6))
    w0, direction = W @ rng.uniform(40.0, 300.0, 6), rng.normal(size=5)
    t_max = 400.0 if seed % 2 == 0 else np.inf

    def feasible(s: float) -> bool:
        bounds = [(10.0, None if np.isinf(t_max) else t_max)] * 6
        return linprog(np.zeros(6), A_eq=W, b_eq=w0 + s * direction, bounds=bounds, method="highs").status == 0

    lo, hi = 0.0, 1.0
    while feasible(hi):
        hi *= 2.0
    for _ in range(60):
        lo, hi = ((lo + hi) / 2, hi) if feasible((lo + hi) / 2) else (lo, (lo + hi) / 2)
    s = hi * (1.0 + excess)
    assert not feasible(s)
    return AllocationProblem(W=W, w=w0 + s * direction, t_min=10.0, t_max=t_max)


#: Iterations a solver may spend on a 5x6 problem it cannot solve before giving up: ~10x the most
#: a feasible test or crane problem takes (475, SCS). Counted, not timed: tests never assert speed.
INFEASIBLE_ITERATION_BUDGET = 5_000


@pytest.mark.parametrize("seed, excess", [(0, 1e-3), (2, 1e-6)])
@pytest.mark.parametrize("name", [n for n in VARIANTS if n.startswith("qpsolvers:")])
def test_marginally_infeasible_problem_ends_within_an_iteration_budget(name, seed, excess):
    """proxqp's own limit (1e4 outer x 1.5e3 inner iterations) ran ~16 s on such a problem, scs's 1e5."""
    problem = _marginally_infeasible_problem(seed, excess)
    solution = make_backend(name).solve(problem.qp())
    if solution.iterations is not None:
        assert solution.iterations <= INFEASIBLE_ITERATION_BUDGET, (solution.iterations, solution.message)


def _sequence(length: int = 8, t_max: float | None = None) -> list[AllocationProblem]:
    """Same-shape problems along a smooth path, like a control loop's ticks (``t_max``: override)."""
    case = CASES[0].problem
    rng = np.random.default_rng(11)
    T0 = rng.uniform(40.0, 120.0, case.n)
    drift = rng.normal(size=case.W.shape)
    problems = []
    for k in range(length):
        W = case.W + 0.02 * k * drift
        problems.append(AllocationProblem(W=W, w=W @ (T0 + 2.0 * k), t_min=case.t_min,
                                          t_max=case.t_max if t_max is None else t_max,
                                          t_ref=case.t_ref, terms=case.terms))
    return problems


@pytest.mark.parametrize("name", [n for n in VARIANTS if n in ("osqp", "clarabel") or n.startswith("cvxpy")])
def test_persistent_sequence_matches_cold_solves(name):
    backend = make_backend(name)
    previous = None
    for problem in _sequence():
        warm = backend.solve(problem.qp(t_warm=previous))
        cold = make_backend(name).solve(problem.qp())
        assert warm.status is Status.OPTIMAL and cold.status is Status.OPTIMAL, (warm.message, cold.message)
        J_warm, J_cold = problem.objective_value(warm.tensions), problem.objective_value(cold.tensions)
        assert abs(J_warm - J_cold) <= RTOL_OBJECTIVE * J_cold
        J_exact = problem.objective_value(exact_optimum(problem.qp()))
        assert abs(J_warm - J_exact) <= RTOL_OBJECTIVE * J_exact
        previous = warm.tensions


def _same_answer(first, second) -> bool:
    """Whether two back-end answers are the same to the bit (status, words, tensions, multipliers)."""
    def same(a, b):
        return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))
    return (first.status is second.status and first.message == second.message and same(first.tensions, second.tensions)
            and same(first.eq_multipliers, second.eq_multipliers)
            and same(first.bound_multipliers, second.bound_multipliers))


@pytest.mark.parametrize("name", [n for n in VARIANTS if n.startswith("qpsolvers:") and n != "qpsolvers:proxqp"])
def test_a_qpsolvers_backend_gives_each_problem_a_fresh_backends_answer(name):
    """One qpsolvers back-end refills one ``qpsolvers.Problem`` per call: nothing of a problem may stay for
    the next.  Problems of four shapes, with finite and infinite upper bounds, unbounded (no bound rows for
    the finite-bounds-only solvers), badly scaled (a cost scale for the normalised ones) and infeasible, in
    turn through one back-end, each get the answer a back-end made for it alone gives, to the bit.
    (proxqp is left out: its answers differ in the last bits from run to run.)"""
    unbounded = AllocationProblem(W=CASES[1].problem.W, w=CASES[1].problem.w, t_min=-np.inf, t_max=np.inf)
    problems = [CASES[0].problem, CASES[3].problem, unbounded, CASES[8].problem, _infeasible_problem(),
                CASES[6].problem, CASES[0].problem]
    shared = make_backend(name, time_limit=TIMING_IS_NOT_TESTED)
    for problem in problems:
        qp = problem.qp()
        answer = shared.solve(qp)
        fresh = make_backend(name, time_limit=TIMING_IS_NOT_TESTED).solve(problem.qp())
        assert _same_answer(answer, fresh), (name, problem.m, problem.n, answer.message, fresh.message)


@pytest.mark.parametrize("t_max", [None, np.inf])
@pytest.mark.parametrize("max_rate", [None, 30.0])
@pytest.mark.parametrize("name", [n for n in VARIANTS if n.startswith("qpsolvers:")])
def test_warm_started_allocator_matches_cold_solves(name, max_rate, t_max):
    """Ticks warm started from the previous tensions give the cold solve's status and answer.

    The previous tensions sit on the active t_min bound (no rate limit) or inside
    the rate-limited box.  cvxopt given them as ``initvals`` (with t_max = inf, as
    on the crane) hit its iteration limit on 299 of 300 recorded crane ticks.
    """
    warm = Allocator(name, fallback="none", max_rate=max_rate, time_limit=TIMING_IS_NOT_TESTED)
    cold_backend = make_backend(name)
    for problem in _sequence(t_max=t_max):
        previous = warm.previous_tensions
        t_lo, t_hi = problem.t_min, problem.t_max
        if previous is not None and max_rate is not None:
            t_lo, t_hi = np.maximum(t_lo, previous - max_rate), np.minimum(t_hi, previous + max_rate)
        bounded = AllocationProblem(W=problem.W, w=problem.w, t_min=t_lo, t_max=t_hi, t_ref=problem.t_ref,
                                    terms=problem.terms)
        result = warm.solve(problem)
        reference = Allocator(cold_backend, fallback="none", time_limit=TIMING_IS_NOT_TESTED).solve(bounded)
        assert result.status is reference.status, (result.message, reference.message)
        np.testing.assert_allclose(result.tensions, reference.tensions, rtol=0,
                                   atol=RTOL_FEASIBILITY * float(np.max(np.abs(reference.tensions))))
        assert abs(result.objective - reference.objective) <= RTOL_OBJECTIVE * abs(reference.objective)


def _crane_ticks() -> list[AllocationProblem]:
    """49 recorded ticks of ``taut simulate --duration 2.3`` (crane-reduced, qpsolvers:daqp, 1 kHz).

    Ticks 0-120 every 30 (infeasible: the start pose), 122-127 (cable 1 on
    t_min = 50 N), 498-523 (tensions of 0.5-4 kN, t_max = inf, objective
    ~1e7), where Clarabel cycled to MaxIterations on 17 of 26 before its
    objective was normalised, and 1000-1011, where cvxpy's warm-started QPALM
    ran to its iteration limit on all but the first.
    """
    data = np.load(Path(__file__).parent / "data" / "crane_reduced_ticks.npz")
    return [AllocationProblem(W=W, w=w, t_min=float(data["t_min"]), t_max=float(data["t_max"]),
                              terms=[QuadraticTerm(a, float(b), float(data["rho"]))])
            for W, w, a, b in zip(data["W"], data["w"], data["term_a"], data["term_b"])]


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in VARIANTS if n in ("osqp", "clarabel") or n.startswith("cvxpy")])
def test_persistent_workspace_matches_fresh_solves_on_recorded_ticks(name):
    """One warm-started back-end over the recorded crane ticks answers as a fresh one per tick, and exactly.

    No rate limit, so both solve the same QP; the persistent one carries its
    workspace and warm start from tick to tick as in a control loop.
    """
    persistent = _untimed(name)
    exact = _untimed("qpsolvers:daqp")
    for tick, problem in enumerate(_crane_ticks()):
        result = persistent.solve(problem)
        fresh = _untimed(name).solve(problem)
        reference = exact.solve(problem)
        exact.reset()
        assert result.status is fresh.status is reference.status, (tick, result.message, fresh.message)
        if reference.status is Status.OPTIMAL:
            # The objective, not the tensions: some ticks are nearly flat along T (kN tensions, an
            # objective of ~1e7 whose smallest curvature is 1), where an objective error of 3e-12
            # relative already moves T by ~4 mN (|dT| <= sqrt(2 dJ / lambda_min(H))).
            for answer in (result, fresh):
                assert abs(answer.objective - reference.objective) <= RTOL_OBJECTIVE * abs(reference.objective), \
                    (tick, answer.objective, reference.objective, answer.message)


#: ECOS is offered but inexact (docs/allocation.md): on the 44 feasible recorded ticks it reaches a
#: verified optimum on 37 with its objective normalised (1 without); the rest must be flagged.
ECOS_MIN_OPTIMAL_FRACTION = 0.8


@pytest.mark.parametrize("name", [n for n in VARIANTS if n.startswith("qpsolvers:")])
def test_recorded_crane_ticks_are_solved_exactly(name):
    """Every qpsolvers solver on the recorded kN-scale crane ticks: daqp's status and objective.

    Without the objective normalisation qpsolvers:clarabel failed on 9 of the 44
    feasible ticks and ecos reached a verified optimum on 1.
    """
    exact = _untimed("qpsolvers:daqp")
    allocator = _untimed(name)
    optimal = feasible = 0
    for tick, problem in enumerate(_crane_ticks()):
        result, reference = allocator.solve(problem), exact.solve(problem)
        exact.reset()
        if reference.status is not Status.OPTIMAL:
            assert result.status is reference.status, (tick, result.message)
            continue
        feasible += 1
        if name == "qpsolvers:ecos" and result.status is Status.INACCURATE:
            continue                                 # flagged, as KNOWN_INEXACT allows
        assert result.status is Status.OPTIMAL, (tick, result.message)
        assert abs(result.objective - reference.objective) <= RTOL_OBJECTIVE * abs(reference.objective), tick
        optimal += 1
    assert optimal >= (ECOS_MIN_OPTIMAL_FRACTION if name == "qpsolvers:ecos" else 1.0) * feasible, \
        (optimal, feasible)


@pytest.mark.skipif("osqp" not in VARIANTS, reason="osqp not installed")
def test_osqp_sets_up_once_per_shape():
    backend = make_backend("osqp")
    for problem in _sequence():
        assert backend.solve(problem.qp()).status is Status.OPTIMAL
    assert backend.setup_count == 1
    backend.reset()
    assert backend.solve(_sequence()[0].qp()).status is Status.OPTIMAL
    assert backend.setup_count == 1, "reset forgets the warm start, not the workspace"
    assert backend.solve(CASES[2].problem.qp()).status is Status.OPTIMAL    # another shape
    assert backend.setup_count == 2


@pytest.mark.skipif("osqp" not in VARIANTS, reason="osqp not installed")
def test_osqp_warm_start_saves_iterations():
    """Warm starting from the previous tick's solution needs fewer ADMM iterations than a cold start."""
    problems = _sequence()
    warm_backend = make_backend("osqp")
    warm_iterations, cold_iterations = 0, 0
    for problem in problems:
        warm_iterations += warm_backend.solve(problem.qp()).iterations
        cold_backend = make_backend("osqp", {"warm_starting": False})
        cold_iterations += cold_backend.solve(problem.qp()).iterations
    assert warm_iterations < cold_iterations


@pytest.mark.parametrize("name", VARIANTS)
def test_unknown_option_is_rejected_with_its_name(name):
    with pytest.raises(BackendOptionError, match="not_a_setting"):
        make_backend(name, {"not_a_setting": 1.0})


@pytest.mark.parametrize("name, loose", [
    ("osqp", {"eps_abs": 1e-2, "eps_rel": 1e-2, "polishing": False}),
    ("qpsolvers:osqp", {"eps_abs": 1e-2, "eps_rel": 1e-2, "polishing": False}),
    ("qpsolvers:scs", {"eps_abs": 1e-2, "eps_rel": 1e-2}),
])
def test_options_reach_the_solver(name, loose):
    """Loose user tolerances override the tight defaults: the answer measurably loses accuracy."""
    if name not in VARIANTS:
        pytest.skip(f"{name} not available")
    qp = CASES[0].problem.qp()
    tight = make_backend(name).solve(qp)
    sloppy = make_backend(name, loose).solve(qp)
    assert sloppy.tensions is not None
    assert _feasibility_errors(qp, sloppy.tensions)[0] > 100 * _feasibility_errors(qp, tight.tensions)[0]


@pytest.mark.skipif("clarabel" not in VARIANTS, reason="clarabel back-end not available")
def test_clarabel_builds_once_per_structure():
    """Same shape and same finite bounds: one solver, values updated; another structure: one more."""
    backend = make_backend("clarabel")
    for problem in _sequence():
        assert backend.solve(problem.qp()).status is Status.OPTIMAL
    assert backend.build_count == 1
    problem = _sequence()[0]
    no_upper = problem.qp(t_hi=np.full(problem.n, np.inf))
    solution = backend.solve(no_upper)
    assert solution.status is Status.OPTIMAL
    assert backend.build_count == 2
    J_exact = no_upper.quadratic_value(exact_optimum(no_upper))
    assert abs(no_upper.quadratic_value(solution.tensions) - J_exact) <= RTOL_OBJECTIVE * abs(J_exact)


@pytest.mark.parametrize("name", [n for n in VARIANTS if n.startswith("cvxpy")])
def test_cvxpy_compiles_once_per_structure(name):
    """Same structure: the same cvxpy Problem and the same cached compilation, new parameter values."""
    backend = make_backend(name)
    problems = _sequence(4)
    backend.solve(problems[0].qp())
    handles = backend.handles_for(problems[0].qp())
    compiled = handles.problem._cache.param_prog
    assert compiled is not None, "cvxpy did not cache a parametric compilation (problem not DPP?)"
    for problem in problems[1:]:
        solution = backend.solve(problem.qp())
        assert solution.status is Status.OPTIMAL, solution.message
        assert backend.handles_for(problem.qp()) is handles
        assert handles.problem._cache.param_prog is compiled
    assert backend.build_count == 1
    backend.solve(problems[0].qp(t_hi=np.full(problems[0].n, np.inf)))     # other finite bounds
    assert backend.build_count == 2


def _assert_verified_without_multipliers(result: AllocationResult, reference: AllocationResult) -> None:
    """An answer whose duals were unusable: still optimal with the reference's tensions, and no multipliers."""
    assert result.status is Status.OPTIMAL
    assert result.eq_multipliers is None and result.bound_multipliers is None
    assert "multipliers are missing or not finite" in result.message
    np.testing.assert_allclose(result.tensions, reference.tensions, rtol=0,
                               atol=1e-9 * np.abs(reference.tensions).max())


@pytest.mark.skipif(not _module_exists("cvxpy"), reason="needs cvxpy (taut[cvxpy])")
def test_cvxpy_infinite_duals_give_no_multipliers_not_nan_ones(monkeypatch):
    """A solver at the edge of its options may report infinite duals on both sides of a bound (seen with SCS at
    the ends of its policy ranges): inf - inf made NaN bound multipliers that were passed on.  Now the answer
    keeps its verified tensions and reports no multipliers, and nothing warns."""
    import warnings

    from taut.allocation.backends import cvxpy_backend

    problem = _sequence(1)[0]
    reference = Allocator("cvxpy").solve(problem)
    assert reference.status is Status.OPTIMAL and np.all(np.isfinite(reference.bound_multipliers))
    monkeypatch.setattr(cvxpy_backend, "_dual", lambda constraint, size: np.full(size, np.inf))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        result = Allocator("cvxpy").solve(problem)
    _assert_verified_without_multipliers(result, reference)


@pytest.mark.skipif(not _module_exists("cvxpy"), reason="needs cvxpy (taut[cvxpy])")
def test_cvxpy_missing_duals_give_no_multipliers_not_zero_ones(monkeypatch):
    """A solver that returns no dual for a constraint (cvxpy's ``dual_value`` None) must not make zero
    multipliers out of it: zeros on the equality rows would pass as a wrong certificate.  The answer keeps its
    verified tensions and reports no multipliers."""
    from cvxpy.constraints.constraint import Constraint

    problem = _sequence(1)[0]
    reference = Allocator("cvxpy").solve(problem)
    assert reference.status is Status.OPTIMAL and np.any(reference.eq_multipliers != 0)
    monkeypatch.setattr(Constraint, "dual_value", property(lambda constraint: None))
    result = Allocator("cvxpy").solve(problem)
    _assert_verified_without_multipliers(result, reference)


@pytest.mark.parametrize("name, stop_early", [
    ("osqp", {"max_iter": 3, "polishing": False}),
    ("clarabel", {"max_iter": 2}),
    ("qpsolvers:osqp", {"max_iter": 3, "polishing": False}),
    ("cvxpy:OSQP", {"max_iter": 3, "polishing": False}),
])
def test_solver_stopped_early_is_never_optimal(name, stop_early):
    """An iteration limit gives a flagged iterate or nothing, never an OPTIMAL claim."""
    if name not in VARIANTS:
        pytest.skip(f"{name} not available")
    solution = make_backend(name, stop_early).solve(CASES[0].problem.qp())
    assert solution.status in (Status.INACCURATE, Status.FAILED), (solution.status, solution.message)
    assert solution.message


@pytest.mark.parametrize("name", ["qpsolvers:qpax", "qpsolvers:jaxopt_osqp", "cvxpy:GLPK", "cvxpy:SCIPY",
                                  "cvxpy:ECOS_BB", "qpsolvers:no_such_solver"])
def test_excluded_or_unknown_solvers_are_refused(name):
    with pytest.raises(ValueError, match="not offered|cannot solve QPs|not one taut knows"):
        make_backend(name)
