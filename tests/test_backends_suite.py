"""One suite over every available back-end, run through the Allocator (verification included).

2-norm: feasible problems (r = 0..3, well and badly scaled, t_max finite and
inf, with and without quadratic terms and weights) must come back OPTIMAL,
within the residual and bound tolerances, with the exact optimum's objective
(closed form for r <= 1, active-set enumeration for r >= 2 -- both computed
here independently of the back-ends) to 1e-6 relative, and satisfying KKT
with the returned multipliers (or multipliers recomputed on the active set).

The other objectives, on every back-end that declares them: the 1-norm,
inf-norm and max-margin optima against an LP written independently here
(HiGHS on a split-variable formulation; the feasibility module's margin LP),
the p-norm against a feasible SLSQP point (no optimum may be above it); for
all four the duality certificate of the back-end's own multipliers is
recomputed (a lower bound on the optimum computed by taut, not the solver).

Infeasible problems (confirmed by the LP) must never come back with an
unflagged answer, for every objective.

The back-end list is :func:`taut.available_backends` at collection time, and
each back-end meets the problems its registry entry takes
(:func:`taut.allocation.registry.capabilities`: redundancy, objective, finite
bounds); a rule or classic method (not an optimiser) is held to
feasibility and to its status ``feasible``, never ``optimal``.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from conftest import (
    ProblemSpec,
    Reference,
    enumerate_optimum,
    kkt_errors,
    lp_optimum,
    objective_problem,
    pnorm_upper_bound,
    proves_infeasibility,
    random_infeasible_problem,
    random_problem,
)
from taut import AllocationProblem, Allocator, Status, available_backends
from taut.allocation.certificate import certificate
from taut.allocation.feasibility import feasible_tensions
from taut.allocation.registry import capabilities

#: (seed, spec) of the feasible problems every exact back-end solves.
FEASIBLE_CASES = [
    (101, ProblemSpec(m=5, r=0)),
    (102, ProblemSpec(m=3, r=0, scaled=True, finite_max=False, n_terms=1)),
    (103, ProblemSpec(m=6, r=0, weighted=True)),
    (111, ProblemSpec(m=5, r=1)),
    (112, ProblemSpec(m=5, r=1, n_terms=1)),
    (113, ProblemSpec(m=5, r=1, scaled=True)),
    (114, ProblemSpec(m=5, r=1, finite_max=False, n_terms=2, weighted=True)),
    (115, ProblemSpec(m=2, r=1, scaled=True, n_terms=1)),
    (116, ProblemSpec(m=6, r=1, weighted=True)),
    (121, ProblemSpec(m=6, r=2)),
    (122, ProblemSpec(m=6, r=2, n_terms=1)),
    (123, ProblemSpec(m=4, r=2, scaled=True, finite_max=False)),
    (124, ProblemSpec(m=3, r=2, weighted=True, n_terms=2)),
    (125, ProblemSpec(m=2, r=2, scaled=True)),
    (131, ProblemSpec(m=6, r=3)),
    (132, ProblemSpec(m=5, r=3, scaled=True, n_terms=1)),
    (133, ProblemSpec(m=3, r=3, finite_max=False, weighted=True)),
    (134, ProblemSpec(m=4, r=3, scaled=True, n_terms=2, weighted=True)),
    (135, ProblemSpec(m=6, r=3, finite_max=False)),
    (136, ProblemSpec(m=2, r=3)),
]

#: Back-ends that do not reach a verified optimum on these problems, with the measurement that says why.  For
#: them the feasible-problem test still requires every non-optimal answer to be flagged (FAILED/INACCURATE)
#: and any OPTIMAL one to pass every check; a non-optimal answer is reported as xfail, not hidden.
KNOWN_INEXACT = {
    "qpsolvers:ecos": "ECOS (an SOCP interior-point method; the QP goes through an epigraph cone) fails on these "
                      "5x6 QPs even called raw: qpsolvers.solve_qp(..., solver='ecos') returns None on case 111, "
                      "through taut it ends with exit flags 10/11/-2 (inaccurate / near-infeasible / numerics)",
}

#: Methods that do not optimise and may have no answer on a feasible problem, with the reason (their documented
#: limit): there the allocator must report ``failed`` with the LP's feasible point, never ``infeasible``.
MAY_MISS_FEASIBLE = {
    "closed-form:pott": "T_m + W^+ (w - W T_m) is the only candidate; it may leave the bounds (Pott et al. 2009)",
    "closed-form:improved": "fixing cables may exhaust the redundancy (Pott 2013)",
    "puncture": "needs Pott's closed form within the bounds (Mueller et al. 2015)",
}

#: (seed, m, r, finite t_max) of problems the LP confirms infeasible.
INFEASIBLE_CASES = [(201, 5, 0, True), (202, 5, 1, True), (203, 5, 1, False), (204, 6, 2, True),
                    (205, 4, 2, False), (206, 6, 3, True)]

#: (seed, spec) of the problems of the other objectives (no terms: they belong to the 2-norm).
OBJECTIVE_SPECS = [
    (501, ProblemSpec(m=4, r=0, weighted=True)),
    (502, ProblemSpec(m=5, r=1, weighted=True)),
    (503, ProblemSpec(m=5, r=1, scaled=True, finite_max=False)),
    (504, ProblemSpec(m=6, r=2, weighted=True)),
    (505, ProblemSpec(m=3, r=2, scaled=True, weighted=True)),
    (506, ProblemSpec(m=4, r=3, finite_max=False, weighted=True)),
]
#: The exponents the p-norm cases cycle through.
P_VALUES = (1.5, 3.0, 6.0)
OBJECTIVE_CASES = [(objective, case) for objective in ("1-norm", "inf-norm", "max-margin", "p-norm")
                   for case in range(len(OBJECTIVE_SPECS))]

BACKENDS = available_backends()


@functools.cache
def _allocator(name: str) -> Allocator:
    """One allocator per back-end for the whole suite (cvxpy compiles once per shape).

    The time budget is not what this suite tests (tests/test_reliability_allocation.py does): a machine
    busy with other work must not turn a correct answer into a missed deadline here, nor cvxpy's first solve
    of a problem, which compiles it (a p-norm with p = 6 becomes a chain of second-order cones: ~1 s).
    """
    return Allocator(name, fallback="none", time_limit=60.0)


def _pairs(problems) -> list[tuple[str, int]]:
    """(back-end, case) for every case the back-end takes (redundancy, objective, finite bounds)."""
    return [(name, case) for name in BACKENDS for case in range(len(problems))
            if capabilities(name).takes(problems[case])]


@functools.cache
def _feasible(index: int) -> tuple[AllocationProblem, Reference]:
    seed, spec = FEASIBLE_CASES[index]
    problem = random_problem(seed, spec)
    return problem, enumerate_optimum(problem.qp())


@functools.cache
def _infeasible(index: int) -> AllocationProblem:
    seed, m, r, finite_max = INFEASIBLE_CASES[index]
    return random_infeasible_problem(seed, m, r, finite_max)


@functools.cache
def _objective_problem(objective: str, index: int) -> AllocationProblem:
    seed, spec = OBJECTIVE_SPECS[index]
    return objective_problem(seed, spec, objective, P_VALUES[index % len(P_VALUES)] if objective == "p-norm" else None)


@functools.cache
def _objective_infeasible(objective: str, index: int) -> AllocationProblem:
    base = _infeasible(index)
    return AllocationProblem(base.W, base.w, base.t_min, base.t_max, objective=objective,
                             p=3.0 if objective == "p-norm" else None)


def _solve(name: str, problem: AllocationProblem):
    allocator = _allocator(name)
    allocator.reset()
    return allocator.solve(problem)


def _check_verified(problem: AllocationProblem, result) -> None:
    """Finite tensions within the bounds, with the residual the allocator reports recomputed independently."""
    assert np.all(np.isfinite(result.tensions))
    scale = problem.scale
    t_abs = np.abs(result.tensions).max()
    assert result.wrench_residual <= 1e-6 * max(scale.wrench, scale.matrix * t_abs)
    assert result.bound_violation == 0.0  # round-off outside a bound is clipped by the allocator
    # Independent recomputation of what the allocator reports: the two sums differ in their order of
    # summation only, by at most n eps sum_j |W_ij T_j| (the rounding bound of a dot product).
    rounding = problem.n * np.finfo(float).eps * float(np.max(np.abs(problem.W) @ np.abs(result.tensions)))
    assert result.wrench_residual == pytest.approx(np.abs(problem.W @ result.tensions - problem.w).max(),
                                                   abs=rounding)


def _check_method(name: str, problem: AllocationProblem, result) -> None:
    """A method that does not optimise: ``feasible`` and verified, or (where it may miss) ``failed`` with the
    LP's feasible point; never ``optimal``."""
    if result.status is Status.FAILED and name in MAY_MISS_FEASIBLE:
        assert "has no answer" in result.message, result.message
        assert feasible_tensions(problem.W, problem.w, problem.t_min, problem.t_max).feasible
    else:
        assert result.status is Status.FEASIBLE, result.message
    _check_verified(problem, result)


@pytest.mark.parametrize("name, case", _pairs([_feasible(k)[0] for k in range(len(FEASIBLE_CASES))]))
def test_feasible_problem_is_solved_exactly(name: str, case: int) -> None:
    problem, reference = _feasible(case)
    result = _solve(name, problem)
    assert np.all(np.isfinite(result.tensions))
    if not capabilities(name).optimizer:
        _check_method(name, problem, result)
        return
    if name in KNOWN_INEXACT and result.status is not Status.OPTIMAL:
        assert result.status in (Status.FAILED, Status.INACCURATE), result.message
        pytest.xfail(f"{KNOWN_INEXACT[name]}; here: {result.status.value}: {result.message}")
    assert result.status is Status.OPTIMAL, result.message
    _check_verified(problem, result)
    optimum = reference.objective + problem.objective_constant
    qp = problem.qp()
    errors = kkt_errors(qp, result.tensions, result.eq_multipliers, result.bound_multipliers)
    problems = []
    if abs(result.objective - optimum) > 1e-6 * abs(optimum):
        problems.append(f"objective {result.objective!r} vs exact {optimum!r} "
                        f"(relative gap {abs(result.objective - optimum) / abs(optimum):.2e})")
    worst = {key: value for key, value in errors.items() if value > 1e-6}
    if worst:
        source = "returned" if result.eq_multipliers is not None else "recomputed"
        problems.append(f"KKT with {source} multipliers violated: {worst} "
                        f"(recomputed on the active set: {kkt_errors(qp, result.tensions)})")
    if problems and name in KNOWN_INEXACT:
        pytest.xfail(f"{KNOWN_INEXACT[name]}; verified feasible but not exact: {'; '.join(problems)}")
    assert not problems, "; ".join(problems)


@pytest.mark.parametrize("name, case", _pairs([_infeasible(k) for k in range(len(INFEASIBLE_CASES))]))
def test_infeasible_problem_is_never_answered_unflagged(name: str, case: int) -> None:
    problem = _infeasible(case)
    assert not feasible_tensions(problem.W, problem.w, problem.t_min, problem.t_max).feasible
    result = _solve(name, problem)
    assert result.status in (Status.INFEASIBLE, Status.INACCURATE), result.message
    assert np.all(np.isfinite(result.tensions))
    if result.status is Status.INFEASIBLE:
        assert proves_infeasibility(result.message)


def _objective_pairs() -> list[tuple[str, str, int]]:
    return [(name, objective, case) for name in BACKENDS for objective, case in OBJECTIVE_CASES
            if capabilities(name).takes(_objective_problem(objective, case))]


@pytest.mark.parametrize("name, objective, case", _objective_pairs())
def test_objective_problem_is_solved_exactly(name: str, objective: str, case: int) -> None:
    problem = _objective_problem(objective, case)
    result = _solve(name, problem)
    if not capabilities(name).optimizer:
        _check_method(name, problem, result)
        return
    if objective == "max-margin" and lp_optimum(problem) == np.inf:
        # no optimum (t_max = inf and a null-space direction that raises every cable): a feasible point, said so
        assert result.status is Status.FEASIBLE and result.detail == "unbounded", result.message
        _check_verified(problem, result)
        return
    assert result.status is Status.OPTIMAL, result.message
    _check_verified(problem, result)
    qp, tension_unit = problem.qp(), problem.tolerance_units[1]
    # the certificate the allocator accepted, recomputed from the returned multipliers
    proof = certificate(qp, result.tensions, result.eq_multipliers, result.bound_multipliers, tension_unit)
    assert proof.passed(1e-6), proof.describe()
    if objective == "p-norm":
        # an independent feasible point no optimum may be above; the certificate above bounds it from below
        upper = pnorm_upper_bound(problem)
        assert result.objective <= upper * (1.0 + 1e-7), (result.objective, upper)
    else:
        optimum = lp_optimum(problem)
        assert abs(result.objective - optimum) <= 1e-7 * max(abs(optimum), tension_unit), (result.objective, optimum)


@pytest.mark.parametrize("name, objective, case", [
    (name, objective, case) for name in BACKENDS for objective in ("1-norm", "inf-norm", "max-margin", "p-norm")
    for case in (0, 3, 4) if capabilities(name).takes(_objective_infeasible(objective, case))])
def test_infeasible_objective_problem_is_never_answered(name: str, objective: str, case: int) -> None:
    problem = _objective_infeasible(objective, case)
    result = _solve(name, problem)
    assert result.status in (Status.INFEASIBLE, Status.INACCURATE), result.message
    assert np.all(np.isfinite(result.tensions))
