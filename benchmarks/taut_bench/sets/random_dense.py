"""The ``random-dense`` set: random feasible and infeasible problems of many shapes.

Shapes: m = 2..6 wrench rows with n = m..m+6 cables, plus wide problems up to
n = 24, so that the tables and the scaling plot show how each back-end grows
with n.  Half the problems carry a cost with extra quadratic terms (random
weights, reference tensions and one or two ``QuadraticTerm``), half are plain
``min ||T||^2``.  A quarter are infeasible by construction and every verdict is
confirmed by the HiGHS feasibility LP (a disagreement is a bug and raises).
"""

from __future__ import annotations

import numpy as np

from taut.allocation.problem import AllocationProblem, QuadraticTerm
from taut_bench.problems import BenchProblem, ProblemSet, bench_problem

#: (m, n) shapes of the set: every m = 2..6 with n = m..m+6, and wide ones.
SHAPES: tuple[tuple[int, int], ...] = tuple(
    (m, n) for m in range(2, 7) for n in range(m, m + 7)
) + ((3, 24), (6, 16), (6, 20), (6, 24))

#: Fraction of problems made infeasible on purpose.
INFEASIBLE_FRACTION = 0.25


def _infeasible_wrench(W: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray,
                       rng: np.random.Generator) -> np.ndarray:
    """A wrench outside the zonotope ``{W T : t_lo <= T <= t_hi}`` (finite bounds).

    Along a random unit direction d the zonotope's support value is
    ``h(d) = sum_i max(d.W_i t_lo_i, d.W_i t_hi_i)``; a wrench with
    ``d.w > h(d)`` cannot be reached.
    """
    d = rng.normal(size=(W.shape[0],))
    d /= np.linalg.norm(d)
    projections = d @ W
    support = np.sum(np.maximum(projections * t_lo, projections * t_hi))
    centre = W @ (0.5 * (t_lo + t_hi))
    overshoot = rng.uniform(0.02, 0.5) * (support - d @ centre) + 1e-3 * np.abs(support)
    return centre + (support - d @ centre + overshoot) * d


def _one_problem(m: int, n: int, feasible: bool, with_terms: bool,
                 rng: np.random.Generator) -> tuple[AllocationProblem, dict]:
    W = rng.normal(size=(m, n))
    t_lo = rng.uniform(0.0, 10.0, size=n)
    t_hi = t_lo + rng.uniform(50.0, 1000.0, size=n)
    unbounded_above = feasible and n > m and rng.random() < 0.2
    if unbounded_above:
        t_hi = np.full(n, np.inf)
    if feasible:
        span = np.where(np.isinf(t_hi), 500.0, t_hi - t_lo)
        t_star = t_lo + rng.uniform(0.05, 0.95, size=n) * span
        w = W @ t_star
    else:
        t_star = 0.5 * (t_lo + t_hi)
        w = _infeasible_wrench(W, t_lo, t_hi, rng)
    weights = t_ref = None
    terms: tuple[QuadraticTerm, ...] = ()
    if with_terms:
        weights = rng.uniform(0.5, 2.0, size=n)
        t_ref = t_lo + rng.uniform(0.0, 100.0, size=n)
        terms = tuple(
            QuadraticTerm(a=(a := rng.normal(size=n)), b=float(a @ t_star + rng.normal(scale=10.0)),
                          rho=float(10.0 ** rng.uniform(-2.0, 1.0)))
            for _ in range(int(rng.integers(1, 3)))
        )
    problem = AllocationProblem(W=W, w=w, t_min=t_lo, t_max=t_hi, weights=weights, t_ref=t_ref,
                                terms=terms)
    return problem, {"m": m, "n": n, "built_feasible": feasible, "terms": len(terms),
                     "t_max_inf": bool(unbounded_above)}


def build(per_shape: int, seed: int) -> ProblemSet:
    """``per_shape`` problems for each of :data:`SHAPES`, reproducible from ``seed``.

    Parameters
    ----------
    per_shape : int
        Problems per (m, n) shape.
    seed : int
        Seed of the generator.

    Returns
    -------
    ProblemSet

    Raises
    ------
    RuntimeError
        If the LP verdict contradicts the construction (a generator bug).
    """
    problems: list[BenchProblem] = []
    shape_seeds = np.random.SeedSequence(seed).spawn(len(SHAPES))
    for (m, n), shape_seed in zip(SHAPES, shape_seeds):
        rng = np.random.default_rng(shape_seed)
        for k in range(per_shape):
            feasible = rng.random() >= INFEASIBLE_FRACTION
            with_terms = k % 2 == 1
            problem, meta = _one_problem(m, n, feasible, with_terms, rng)
            item = bench_problem(problem, group=f"{m}x{n}", index=len(problems), **meta)
            if item.lp_feasible != feasible:
                raise RuntimeError(f"random-dense {m}x{n} #{k}: built feasible={feasible}, LP says {item.lp_feasible}")
            problems.append(item)
    return ProblemSet(
        name="random-dense",
        description=("random W ~ N(0,1), m = 2..6, n = m..m+6 and n up to 24; half with weights, "
                     "reference tensions and quadratic terms; ~25 % infeasible by construction, LP-confirmed"),
        problems=tuple(problems), seed=seed,
    )
