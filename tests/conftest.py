"""Shared random allocation problems, exact references and KKT checks for the allocation tests.

Everything here is deterministic from a seed so that failures reproduce;
:func:`problems` gives a hypothesis strategy over the same generator.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations, product

import numpy as np
import pytest
from hypothesis import strategies as st

from taut.allocation.feasibility import feasible_tensions
from taut.allocation.problem import AllocationProblem, QuadraticTerm
from taut.allocation.qp_data import QPData

T_MIN = 10.0  # N


@dataclass(frozen=True)
class ProblemSpec:
    """How :func:`random_problem` draws one problem."""

    m: int
    r: int
    scaled: bool = False        # columns of W scaled by 10^U(-2, 2)
    finite_max: bool = True     # t_max finite (else inf)
    n_terms: int = 0            # quadratic terms
    weighted: bool = False      # random cost weights and T_ref


def random_problem(seed: int, spec: ProblemSpec) -> AllocationProblem:
    """A feasible problem: ``w = W T0`` for a T0 strictly inside the bounds.

    Bounds: t_min = 10 N, t_max = 400 N (or inf); T0 ~ U(40, 300) N.
    """
    rng = np.random.default_rng(seed)
    n = spec.m + spec.r
    W = rng.normal(size=(spec.m, n))
    if spec.scaled:
        W = W * 10.0 ** rng.uniform(-2.0, 2.0, size=n)
    t0 = rng.uniform(40.0, 300.0, size=n)
    terms = [QuadraticTerm(rng.normal(size=n), float(rng.normal(size=n) @ t0 * rng.uniform(0.5, 1.5)),
                           float(10.0 ** rng.uniform(-1.0, 1.0)))
             for _ in range(spec.n_terms)]
    return AllocationProblem(
        W=W, w=W @ t0, t_min=T_MIN, t_max=400.0 if spec.finite_max else np.inf,
        weights=rng.uniform(0.5, 2.0, size=n) if spec.weighted else None,
        t_ref=rng.uniform(0.0, 200.0, size=n) if spec.weighted else None,
        terms=terms,
    )


def random_infeasible_problem(seed: int, m: int, r: int, finite_max: bool = True) -> AllocationProblem:
    """A problem the LP confirms infeasible: the wrench of tensions far outside the bounds."""
    rng = np.random.default_rng(seed)
    n = m + r
    for _ in range(1000):
        W = rng.normal(size=(m, n))
        t0 = rng.uniform(-400.0, 900.0, size=n)
        problem = AllocationProblem(W=W, w=W @ t0, t_min=T_MIN, t_max=400.0 if finite_max else np.inf)
        if not feasible_tensions(problem.W, problem.w, problem.t_min, problem.t_max).feasible:
            return problem
    raise RuntimeError(f"no infeasible problem found for seed {seed}")


def proves_infeasibility(message: str) -> bool:
    """Whether an allocator's message names a proof of infeasibility (the Farkas certificate or the LP)."""
    return "confirmed by LP" in message or "a Farkas certificate from the least-squares residual" in message


def problem_with_fixed_cable(seed: int, m: int, fixed: int) -> AllocationProblem:
    """r = 1 problem whose unit null vector has component ``fixed`` exactly 0 (cable i ignores m)."""
    rng = np.random.default_rng(seed)
    n = m + 1
    null = rng.normal(size=n)
    null[fixed] = 0.0
    null /= np.linalg.norm(null)
    W = rng.normal(size=(m, n)) @ (np.eye(n) - np.outer(null, null))
    t0 = rng.uniform(40.0, 300.0, size=n)
    return AllocationProblem(W=W, w=W @ t0, t_min=T_MIN, t_max=400.0)


def problems(m: st.SearchStrategy[int] = st.integers(2, 6), r: st.SearchStrategy[int] = st.integers(0, 3)
             ) -> st.SearchStrategy[AllocationProblem]:
    """Hypothesis strategy over :func:`random_problem` (seeds and specs drawn)."""
    specs = st.builds(ProblemSpec, m=m, r=r, scaled=st.booleans(), finite_max=st.booleans(),
                      n_terms=st.integers(0, 2), weighted=st.booleans())
    return st.builds(random_problem, st.integers(0, 2**32 - 1), specs)


@dataclass(frozen=True)
class Reference:
    """Exact optimum from active-set enumeration."""

    tensions: np.ndarray
    objective: float
    active_lower: tuple[int, ...]
    active_upper: tuple[int, ...]


def enumerate_optimum(qp: QPData) -> Reference:
    """Exact optimum of the strictly convex QP by enumerating active sets (at most r active bounds).

    For each candidate set the equality-constrained KKT system is solved; the
    optimum is the candidate that is feasible and has multipliers of the
    right sign (z <= 0 on active lower bounds, z >= 0 on active upper ones, in
    the convention ``H T + f + W'y + z = 0``).
    """
    n, m = qp.n, qp.m
    r = n - m
    eye = np.eye(n)
    scale = max(1.0, float(np.max(np.abs(np.concatenate([qp.t_lo[np.isfinite(qp.t_lo)],
                                                             qp.t_hi[np.isfinite(qp.t_hi)]])))))
    best: Reference | None = None
    for k in range(r + 1):
        for active in combinations(range(n), k):
            for sides in product((0, 1), repeat=k):
                values = [qp.t_lo[i] if side == 0 else qp.t_hi[i] for i, side in zip(active, sides)]
                if not np.all(np.isfinite(values)):
                    continue
                E = eye[list(active)]
                kkt = np.block([[qp.H, qp.W.T, E.T],
                                [qp.W, np.zeros((m, m)), np.zeros((m, k))],
                                [E, np.zeros((k, m)), np.zeros((k, k))]])
                rhs = np.concatenate([-qp.f, qp.w, values])
                try:
                    solution = np.linalg.solve(kkt, rhs)
                except np.linalg.LinAlgError:
                    continue
                tensions, z_active = solution[:n], solution[n + m:]
                tol = 1e-9 * max(scale, float(np.max(np.abs(tensions))))
                if np.any(tensions < qp.t_lo - tol) or np.any(tensions > qp.t_hi + tol):
                    continue
                signs = np.where(np.array(sides) == 0, -z_active, z_active)
                if np.any(signs < -1e-9 * max(1.0, float(np.max(np.abs(solution))))):
                    continue
                objective = qp.quadratic_value(tensions)
                if best is None or objective < best.objective:
                    lower = tuple(i for i, s in zip(active, sides) if s == 0)
                    upper = tuple(i for i, s in zip(active, sides) if s == 1)
                    best = Reference(tensions, objective, lower, upper)
    if best is None:
        raise AssertionError("active-set enumeration found no KKT point (problem infeasible?)")
    return best


def kkt_errors(qp: QPData, tensions: np.ndarray, y: np.ndarray | None = None,
               z: np.ndarray | None = None) -> dict[str, float]:
    """Relative KKT violations of ``tensions`` with multipliers (recomputed on the active set if None).

    Returns stationarity ``||H T + f + W'y + z||_inf / scale``, the worst
    wrong-sign multiplier and the worst complementarity product, both
    relative to the gradient scale.
    """
    gradient = qp.H @ tensions + qp.f
    t_scale = max(1.0, float(np.max(np.abs(tensions))))
    g_scale = max(1.0, float(np.max(np.abs(gradient))), float(np.max(np.abs(qp.H))) * t_scale)
    gap_lo = tensions - qp.t_lo
    gap_hi = qp.t_hi - tensions
    tol = 1e-6 * max(t_scale, float(np.max(np.abs(qp.t_lo[np.isfinite(qp.t_lo)]), initial=0.0)))
    if y is None or z is None:
        active = np.flatnonzero((gap_lo <= tol) | (gap_hi <= tol))
        A = np.hstack([qp.W.T, np.eye(qp.n)[:, active]])
        multipliers = np.linalg.lstsq(A, -gradient, rcond=None)[0]
        y = multipliers[:qp.m]
        z = np.zeros(qp.n)
        z[active] = multipliers[qp.m:]
    stationarity = float(np.max(np.abs(gradient + qp.W.T @ y + z))) / g_scale
    near_lo = gap_lo <= tol
    near_hi = gap_hi <= tol
    wrong_sign = np.concatenate([z[near_lo & ~near_hi].clip(min=0.0), (-z[near_hi & ~near_lo]).clip(min=0.0),
                                 np.abs(z[~near_lo & ~near_hi])])
    complementarity = np.abs(z) * np.minimum(np.abs(gap_lo), np.abs(gap_hi))
    return {"stationarity": stationarity,
            "sign": float(np.max(wrong_sign, initial=0.0)) / g_scale,
            "complementarity": float(np.max(complementarity, initial=0.0)) / (g_scale * t_scale)}


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


# --- the objectives other than the 2-norm: problems and independent references ---------------------------

def objective_problem(seed: int, spec: ProblemSpec, objective: str, p: float | None = None) -> AllocationProblem:
    """:func:`random_problem` (its W, wrench, bounds, weights and T_ref) under ``objective``, without terms
    (they belong to the 2-norm; max-margin also drops the weights and T_ref, which it has not)."""
    base = random_problem(seed, spec)
    margin = objective == "max-margin"
    return AllocationProblem(W=base.W, w=base.w, t_min=base.t_min, t_max=base.t_max,
                             weights=None if margin else base.weights, t_ref=None if margin else base.t_ref,
                             objective=objective, p=p)


def lp_optimum(problem: AllocationProblem) -> float:
    """The optimum of a 1-norm, inf-norm or max-margin problem, written here independently of taut's back-ends.

    1-norm and inf-norm split the deviation, ``T - T_ref = u - v`` with ``u, v >= 0`` (HiGHS LP); the
    max-margin optimum is :func:`taut.allocation.feasibility.tension_margin` (the feasibility analysis's
    margin LP, a separate implementation).
    """
    from scipy.optimize import linprog

    from taut.allocation.feasibility import tension_margin

    if problem.objective == "max-margin":
        return tension_margin(problem.W, problem.w, problem.t_min, problem.t_max, upper="shrink").margin
    n, m = problem.n, problem.m
    c, r = problem.weights, problem.t_ref
    eye = np.eye(n)
    bounds = [(lo, None if np.isinf(hi) else hi) for lo, hi in zip(problem.t_min, problem.t_max)]
    # variables [T, u, v] (+ t for the inf-norm): W T = w, T - u + v = T_ref
    A_eq = np.block([[problem.W, np.zeros((m, 2 * n))], [eye, -eye, eye]])
    b_eq = np.concatenate([problem.w, r])
    bounds += [(0.0, None)] * (2 * n)
    if problem.objective == "1-norm":
        outcome = linprog(np.concatenate([np.zeros(n), c, c]), A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs")
    else:  # c_i (u_i + v_i) <= t
        A_eq = np.hstack([A_eq, np.zeros((m + n, 1))])
        A_ub = np.hstack([np.zeros((n, n)), eye * c, eye * c, -np.ones((n, 1))])
        outcome = linprog(np.concatenate([np.zeros(3 * n), [1.0]]), A_ub=A_ub, b_ub=np.zeros(n), A_eq=A_eq,
                          b_eq=b_eq, bounds=bounds + [(0.0, None)], method="highs")
    assert outcome.status == 0, outcome.message
    return float(outcome.fun)


def pnorm_upper_bound(problem: AllocationProblem) -> float:
    """A p-norm value no optimum can exceed: SLSQP on ``sum c_i |T_i - T_ref,i|^p`` (smooth for p > 1) from the
    feasibility LP's point, its answer checked to be feasible (so its value bounds the optimum from above)."""
    from scipy.optimize import linprog, minimize

    p, c, r, W, w = problem.p, problem.weights, problem.t_ref, problem.W, problem.w
    bounds = [(lo, None if np.isinf(hi) else hi) for lo, hi in zip(problem.t_min, problem.t_max)]
    start = linprog(np.zeros(problem.n), A_eq=W, b_eq=w, bounds=bounds, method="highs").x
    unit = float(np.max(np.abs(start)))

    def value(x: np.ndarray) -> float:
        return float(np.sum(c * np.abs(unit * x - r) ** p)) / unit ** p

    def gradient(x: np.ndarray) -> np.ndarray:
        d = unit * x - r
        return p * c * np.abs(d) ** (p - 1) * np.sign(d) / unit ** (p - 1)

    outcome = minimize(value, start / unit, jac=gradient, method="SLSQP",
                       constraints=[{"type": "eq", "fun": lambda x: W @ x - w / unit, "jac": lambda x: W}],
                       bounds=[(lo / unit, None if hi is None else hi / unit) for lo, hi in bounds],
                       options={"ftol": 1e-15, "maxiter": 1000})
    tensions = unit * outcome.x
    assert np.max(np.abs(W @ tensions - w)) <= 1e-7 * max(1.0, float(np.max(np.abs(w))))
    assert np.all(tensions >= problem.t_min - 1e-7 * unit) and np.all(tensions <= problem.t_max + 1e-7 * unit)
    return problem.objective_value(np.clip(tensions, problem.t_min, problem.t_max))

