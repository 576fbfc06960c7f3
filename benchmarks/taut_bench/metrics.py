"""Scoring one answer and aggregating many: the bench's metrics.

Every answer a back-end gives through taut is checked again here, with the
bench's own tolerances, against the problem and against the feasibility LP's
verdict.  Outcomes:

``optimal``
    claimed optimal, within tolerance of ``W T = w`` and the bounds, objective
    at most ``gap`` worse than the exact optimum of the problem's objective
    (the success the tables count);
``suboptimal``
    claimed optimal and feasible but farther from the optimum;
``feasible``
    reported ``feasible`` (a method that does not optimise, or an optimum its
    multipliers did not certify) and within tolerance of ``W T = w`` and the
    bounds on an LP-feasible problem;
``unverified``
    claimed optimal and feasible on an LP-feasible problem for which no exact
    reference optimum could be computed: its optimality is not checked, so it
    is not counted as a success;
``false-solved``
    claimed optimal or feasible although the LP says infeasible, or with
    tensions that fail the bench's residual or bound check;
``infeasible``
    LP-infeasible and reported infeasible (or relaxed by a fallback): agreement;
``flagged``
    the allocator marked the answer ``inaccurate`` (a solver's lie it caught);
``missed``
    LP-feasible but reported infeasible or failed;
``failed``
    LP-infeasible and reported failed.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from taut.allocation.problem import AllocationProblem
from taut.allocation.qp_data import MAXIMISED

#: Shift of the shifted geometric mean of times, in microseconds.  qpbenchmark
#: (github.com/qpsolvers/qpbenchmark, README "Shifted geometric mean") uses
#: ``sh = 10`` in its own time unit; the bench applies the same formula to
#: times in us, so problems far below 10 us weigh less than a raw geometric
#: mean would make them.
TIME_SHIFT_US = 10.0

OUTCOMES = ("optimal", "suboptimal", "feasible", "unverified", "false-solved", "infeasible", "flagged", "missed",
            "failed")

#: Outcomes whose status matches the LP's verdict (feasible answered, infeasible said so): "agreement".
AGREEING = ("optimal", "suboptimal", "feasible", "unverified", "infeasible")

#: Outcomes of an LP-feasible problem answered with verified feasible tensions: the "feasibility rate".
FEASIBLE_ANSWERS = ("optimal", "suboptimal", "feasible", "unverified")


@dataclass(frozen=True)
class Tolerances:
    """Bench acceptance thresholds (all relative, dimensionless).

    ``residual``: ``||W T - w||_inf / max(1, ||w||_inf, ||W||_inf ||T||_inf)``
    (``||W||_inf`` the largest absolute row sum);
    ``bounds``: worst bound violation / ``max(1, ||T||_inf, largest finite |bound|)``.
    These are the allocator's own scales (``taut.allocation.verify``) floored
    at 1 N, so an answer taut accepts is not rejected here for a unit choice;
    ``gap``: ``(J - J*) / max(1, |J*|)`` with J* the exact optimum of the
    problem's objective (``(J* - J) / ...`` for a maximised one, the margin),
    signed: an answer better than J* (within the residual and bound
    tolerances it may be a hair better) is never suboptimal.

    Parameters
    ----------
    residual : float
        Relative wrench residual threshold.
    bounds : float
        Relative bound violation threshold.
    gap : float
        Relative objective gap threshold.
    """

    residual: float = 1e-6
    bounds: float = 1e-6
    gap: float = 1e-6


@dataclass(frozen=True)
class Score:
    """The bench's verdict on one answer.

    Parameters
    ----------
    outcome : str
        One of :data:`OUTCOMES` (their meaning: the module docstring).
    residual, bound_violation : float
        Relative wrench residual and bound violation (:func:`primal_residuals`).
    objective : float
        The answer's objective value, in the objective's units (N^2 for the
        2-norm, N for the others); ``inf`` (``-inf`` for a maximised one) for
        non-finite tensions.
    gap : float or None
        Signed relative gap to the reference J* (see :class:`Tolerances`); None
        without a reference.
    """

    outcome: str
    residual: float
    bound_violation: float
    objective: float
    gap: float | None


def primal_residuals(problem: AllocationProblem, tensions: np.ndarray) -> tuple[float, float]:
    """(relative wrench residual, relative bound violation) of ``tensions``; see :class:`Tolerances`.

    Parameters
    ----------
    problem : AllocationProblem
        The problem answered.
    tensions : ndarray
        The answer (n), N.

    Returns
    -------
    residual, violation : float
        Both relative (dimensionless); ``inf`` for non-finite tensions.
    """
    tensions = np.asarray(tensions, dtype=float)
    if tensions.shape != (problem.n,) or not np.all(np.isfinite(tensions)):
        return np.inf, np.inf
    size = float(np.max(np.abs(tensions)))
    matrix_norm = float(np.max(np.sum(np.abs(problem.W), axis=1)))
    wrench_scale = max(1.0, float(np.max(np.abs(problem.w))), matrix_norm * size)
    residual = float(np.max(np.abs(problem.W @ tensions - problem.w))) / wrench_scale
    violation = float(np.max(np.concatenate([problem.t_min - tensions, tensions - problem.t_max, [0.0]])))
    bounds = np.abs(np.concatenate([problem.t_min, problem.t_max]))
    bound_scale = float(np.max(bounds[np.isfinite(bounds)], initial=0.0))
    return residual, violation / max(1.0, size, bound_scale)


def relative_gap(objective: float, reference: float, maximised: bool = False) -> float:
    """``(J - J*) / max(1, |J*|)``: how much worse ``objective`` is than ``reference``, negative when better.

    Parameters
    ----------
    objective : float
        The objective of an answer (N^2 for the 2-norm, N for the others).
    reference : float
        That of the exact optimum.
    maximised : bool
        The objective is maximised (the margin): worse is below.
    """
    worse = reference - objective if maximised else objective - reference
    return worse / max(1.0, abs(reference))


def score(problem: AllocationProblem, lp_feasible: bool, status: str, tensions: np.ndarray,
          reference_objective: float | None, tolerances: Tolerances = Tolerances()) -> Score:
    """Score one answer against the LP's verdict and the exact optimum (outcomes: module docstring).

    Parameters
    ----------
    problem : AllocationProblem
        The problem answered.
    lp_feasible : bool
        The feasibility LP's verdict.
    status : str
        The taut status string of the answer.
    tensions : (n,) array
        The answer, N.
    reference_objective : float or None
        J* of the exact optimum; None for LP-infeasible problems or when no
        reference could be computed (a verified claim is then ``unverified``).
    tolerances : Tolerances
        The bench's thresholds.

    Returns
    -------
    Score
    """
    residual, violation = primal_residuals(problem, tensions)
    maximised = problem.objective in MAXIMISED
    objective = problem.objective_value(tensions) if np.all(np.isfinite(tensions)) else (
        -np.inf if maximised else np.inf)
    gap = None if reference_objective is None or not np.isfinite(reference_objective) else relative_gap(
        objective, reference_objective, maximised)
    status = str(status)
    if status == "feasible":
        verified = residual <= tolerances.residual and violation <= tolerances.bounds
        outcome = "feasible" if lp_feasible and verified else "false-solved"
    elif status == "optimal":
        verified = residual <= tolerances.residual and violation <= tolerances.bounds
        if not lp_feasible or not verified:
            outcome = "false-solved"
        elif gap is None:
            outcome = "unverified"
        elif gap > tolerances.gap:
            outcome = "suboptimal"
        else:
            outcome = "optimal"
    elif status == "inaccurate":
        outcome = "flagged"
    elif lp_feasible:
        outcome = "missed"
    elif status in ("infeasible", "relaxed"):
        outcome = "infeasible"
    else:
        outcome = "failed"
    return Score(outcome=outcome, residual=residual, bound_violation=violation, objective=objective, gap=gap)


def shifted_geometric_mean(values: Iterable[float], shift: float = TIME_SHIFT_US) -> float:
    """``(prod (v_i + shift))^(1/N) - shift``, as in qpbenchmark.

    Parameters
    ----------
    values : iterable of float
        The values (times in us, ...).
    shift : float
        The shift, in the values' unit.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        On an empty input or a value below ``-shift``.
    """
    array = np.asarray(list(values), dtype=float)
    if array.size == 0:
        raise ValueError("shifted geometric mean of no values")
    if np.any(array + shift <= 0.0):
        raise ValueError("shifted geometric mean needs values > -shift")
    return float(np.exp(np.mean(np.log(array + shift))) - shift)


def time_summary(times_us: Iterable[float]) -> dict[str, float]:
    """Median, p99, p99.9, shifted geometric mean, max and count of per-call times (us): the bench's one
    summary of a set of timings (the suite's runs and the service's round trips alike).

    Parameters
    ----------
    times_us : iterable of float
        Per-call times, us.

    Returns
    -------
    dict
        ``median``, ``p99``, ``p999``, ``sgm`` (shifted geometric mean) and ``max``, us (NaN for no
        times), and ``count``.
    """
    array = np.asarray(list(times_us), dtype=float)
    if array.size == 0:
        return {"median": float("nan"), "p99": float("nan"), "p999": float("nan"), "sgm": float("nan"),
                "max": float("nan"), "count": 0}
    return {
        "median": float(np.median(array)),
        "p99": float(np.percentile(array, 99)),
        "p999": float(np.percentile(array, 99.9)),
        "sgm": shifted_geometric_mean(array),
        "max": float(np.max(array)),
        "count": int(array.size),
    }


def outcome_counts(outcomes: Iterable[str]) -> dict[str, int]:
    """How many answers fell in each of :data:`OUTCOMES`.

    Parameters
    ----------
    outcomes : iterable of str
        The answers' outcomes.

    Returns
    -------
    dict
        Outcome -> count, every one of :data:`OUTCOMES` present.
    """
    counts = dict.fromkeys(OUTCOMES, 0)
    for outcome in outcomes:
        counts[outcome] += 1
    return counts


def largest_step(tensions: np.ndarray) -> float:
    """``max_k ||T_k - T_(k-1)||_inf`` over a (K, n) sequence of tensions (N); 0 for K < 2.

    Parameters
    ----------
    tensions : ndarray
        ``(K, n)`` tensions of consecutive ticks, N.

    Returns
    -------
    float
        N.
    """
    tensions = np.asarray(tensions, dtype=float)
    if tensions.shape[0] < 2:
        return 0.0
    return float(np.max(np.abs(np.diff(tensions, axis=0))))


def total_variation(tensions: np.ndarray) -> float:
    """``sum_k ||T_k - T_(k-1)||_1`` over a (K, n) sequence of tensions (N): how far every cable travels.

    Parameters
    ----------
    tensions : ndarray
        ``(K, n)`` tensions of consecutive ticks, N.

    Returns
    -------
    float
        N.
    """
    tensions = np.asarray(tensions, dtype=float)
    return float(np.sum(np.abs(np.diff(tensions, axis=0)))) if tensions.shape[0] > 1 else 0.0
