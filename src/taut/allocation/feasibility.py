"""Independent feasibility and margin LPs (scipy.optimize.linprog with HiGHS), and a Farkas check.

The allocator uses :func:`farkas_certificate` on the least-squares residual,
and :func:`feasible_tensions` where that proves nothing, to confirm a
back-end's "infeasible" (or failure) so that every back-end reports the same
status on the same problem.  :func:`tension_margin` is the uniform-margin LP, also
behind the robots' feasibility analysis (:mod:`taut.analysis.feasibility`).

Both LPs are solved in tensions divided by the problem's tension scale tau
(:func:`taut.allocation.verify.tension_scale`), so that HiGHS sees numbers of
order one whatever the units: with ``w`` of order 1e22 N, unscaled, HiGHS takes
the right-hand side for infinite and stops with a "model error".  Only HiGHS's
model status *infeasible* counts as a proof of infeasibility; any other
non-optimal outcome is no verdict (``RuntimeError``), which the allocator
reports as ``failed`` with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from taut.allocation.verify import tension_scale
from taut.errors import ProblemError, SolverError
from taut.typing import FloatArray

#: How far (relative to ``|W|^T |y|``) a Farkas vector is moved off an infinite bound, ten million times
#: the rounding of ``c = W^T y``.
LEAN = 1e-8

#: HiGHS exit codes of scipy.optimize.linprog.
_LP_OPTIMAL, _LP_INFEASIBLE, _LP_UNBOUNDED = 0, 2, 3

#: scipy's linprog reports HiGHS's model status in its message; 8 is kInfeasible.  Its exit code 2
#: also covers a model error (e.g. a right-hand side beyond HiGHS's infinity), which proves nothing.
_HIGHS_INFEASIBLE = "HiGHS Status 8"


def _proves_infeasible(outcome: object) -> bool:
    """Whether a linprog outcome is HiGHS's certificate of infeasibility, not another failure."""
    return getattr(outcome, "status", None) == _LP_INFEASIBLE and _HIGHS_INFEASIBLE in str(
        getattr(outcome, "message", ""))


def _lp_scale(W: FloatArray, w: FloatArray, t_lo: FloatArray, t_hi: FloatArray) -> float:
    """The tension unit the LPs are solved in (tau, or 1 for an all-zero problem)."""
    scale = tension_scale(W, w, t_lo, t_hi)
    return scale if 0.0 < scale < np.inf else 1.0


@dataclass(frozen=True)
class FeasibilityVerdict:
    """Whether some T has ``W T = w`` and ``t_lo <= T <= t_hi``.

    Parameters
    ----------
    feasible : bool
    tensions : (n,) array or None
        A feasible point found by the LP (N), None when infeasible.
    message : str
        HiGHS's own words.
    """

    feasible: bool
    tensions: FloatArray | None
    message: str


@dataclass(frozen=True)
class TensionMargin:
    """The largest uniform margin ``s`` (N) the bounds allow, and a T achieving it.

    ``margin`` is negative when the bounds cannot be met (it is then the
    smallest uniform relaxation that makes them feasible), ``-inf`` when
    ``W T = w`` has no solution at all, and ``inf`` when the margin is
    unbounded (e.g. only lower bounds and a null-space direction along which
    every cable tightens).  ``wrench_dual`` is HiGHS's multiplier vector ``y``
    of ``W T = w`` (its marginals) when the LP has an optimum: for
    ``upper="shrink"`` every ``y`` bounds the margin from above by
    ``(sum_i max(c_i t_lo,i, c_i t_hi,i) - y . w) / |c|_1`` with ``c = W^T y``,
    and the optimal one attains it (the dual half of a certificate).

    Parameters
    ----------
    margin : float
        s, N (see above).
    tensions : ndarray or None
        A T (n, N) achieving ``margin``; None when there is none (``-inf``,
        ``inf``, or the LP failed).
    message : str
        HiGHS's words on the LP.
    wrench_dual : ndarray or None
        ``y`` (m), as above; None without an optimum.
    """

    margin: float
    tensions: FloatArray | None
    message: str
    wrench_dual: FloatArray | None = None


@dataclass(frozen=True)
class InfeasibilityProof:
    """What a Farkas vector ``y`` proves about ``W T = w`` within the bounds.

    Parameters
    ----------
    proved : bool
        Whether ``margin`` exceeds the tolerance it was checked against:
        then no T within the (widened) bounds comes within that tolerance
        of the wrench.
    margin : float
        A lower bound on ``||W T - w||_inf`` over every T within the
        widened bounds, in the wrench's units (N, N m), rounding allowed
        for; ``-inf`` when ``y`` proves nothing (non-finite, zero, or an
        infinite bound in its way).
    """

    proved: bool
    margin: float

    def describe(self) -> str:
        """The proof in words, for ``AllocationResult.message``."""
        return (f"certified: every tension within the bounds misses the wrench by at least {self.margin:.3g} N, "
                f"a Farkas certificate from the least-squares residual")


def farkas_certificate(W: FloatArray, w: FloatArray, t_lo: FloatArray, t_hi: FloatArray, y: FloatArray,
                       tolerance: float, bound_tolerance: float = 0.0) -> InfeasibilityProof:
    """Does ``y`` prove that every T within the bounds misses ``w`` by more than ``tolerance``?

    For any ``y`` and any T with ``t_lo - b <= T <= t_hi + b`` (``b`` the
    bound tolerance), ``c = W^T y`` gives ``y . W T <= S = sum_i max(c_i
    t_lo,i, c_i t_hi,i) + b ||c||_1`` (a cable whose ``c_i`` has the sign of
    an infinite bound makes ``S`` infinite: no proof).  So ``y . (w - W T)
    >= y . w - S`` and, by Hoelder, ``||W T - w||_inf >= (y . w - S) /
    ||y||_1``: Farkas' lemma made quantitative.  The least-squares residual
    ``y = w - W T_ls`` attains it at the least-squares optimum (``max`` over
    the box of ``y . W T`` is ``y . W T_ls``, so the bound is ``||y||_2^2 /
    ||y||_1``); the check does not rely on ``T_ls`` being optimal, any ``y``
    gives a valid bound.

    Rounding (``u = 2^-53``, ``g_k = k u / (1 - k u)``, the standard bound
    on a sum of k products): the computed ``c_i`` is within ``g_m a_i`` of
    the exact one, ``a = |W|^T |y|``; where that interval holds both signs
    and a bound is infinite, there is no proof.  ``max(c_i t_lo,i, c_i
    t_hi,i)`` is Lipschitz in ``c_i`` with constant ``t_i = max(|t_lo,i|,
    |t_hi,i|)`` (the selected bound's alone when the sign is sure), the sum
    of n terms and ``y . w`` add ``g_n`` and ``g_m`` of their absolute sums,
    and ``b ||c||_1`` is bounded by ``b (1 + 2 g_(m+n)) sum_i a_i`` (the
    exact ``a`` bounds ``|c|``; its computed sum is within ``g_(m+n)``).  So
    ``E = 2 g_(m+n+2) (sum_i a_i t_i + sum_j |y_j w_j|)`` bounds the error of
    the computed ``y . w - S``, the factor 2 covering the rounding of ``E``
    itself and of the final difference; ``||y||_1`` is rounded by at most
    ``g_m`` relative, and the division and product by two more roundings.
    The reported margin is ``(y . w - S - E) / ((1 + g_(m+2)) ||y||_1)``: a
    lower bound that holds in exact arithmetic, a few units of ``1e-16`` of
    the problem's own sums below the exact one.  Relative bounds do not
    cover underflow, so ``y`` is first scaled exactly (by a power of two) to
    a largest component in [0.5, 1), and every product is allowed an
    absolute error of the smallest subnormal besides.

    A cable with an infinite bound on the side ``c_i`` leans to (within its
    rounding) would make ``S`` infinite.  The regularised least squares
    leaves ``c_i = eps T_i`` on an interior cable, so that is the common case
    with ``t_max = inf``: there ``y`` is first moved by the least-squares
    change that makes those ``c_i`` equal ``-/+ LEAN a_i`` (towards the
    finite bound), and the check runs on the moved ``y``, which costs the
    bound a relative ``LEAN`` and keeps it rigorous (the rounding analysis
    is of the ``y`` used).  A free cable (both bounds infinite) needs
    ``c_i = 0`` exactly: no proof.

    Parameters
    ----------
    W, w : (m, n), (m,) arrays
        Structure matrix and wrench.
    t_lo, t_hi : (n,) arrays
        Bounds in N (may be infinite).
    y : (m,) array
        The Farkas vector, in any units (the proof is homogeneous in ``y``).
    tolerance : float
        The wrench error (N, N m) the margin must exceed to prove.
    bound_tolerance : float
        ``b``, N: the bounds are widened by it, so that the proof also
        covers tensions a verification would accept as within them.

    Returns
    -------
    InfeasibilityProof
        ``proved`` when the margin exceeds ``tolerance``.
    """
    m, n = W.shape
    unit_roundoff = np.finfo(float).eps / 2

    def gamma(k: int) -> float:
        return k * unit_roundoff / (1.0 - k * unit_roundoff)

    # A product that underflows loses up to this much, absolutely, which no relative bound covers.
    underflow = float(np.finfo(float).smallest_subnormal)
    nothing = InfeasibilityProof(False, -np.inf)
    largest = float(np.max(np.abs(y))) if y.size else 0.0
    if not (np.isfinite(largest) and largest > 0.0):
        return nothing
    # The proof is homogeneous in y: scaled exactly (by a power of two) to max |y_j| in [0.5, 1), a tiny y
    # cannot make its products underflow.
    y = np.ldexp(y, -int(np.frexp(largest)[1]))
    y_norm = float(np.sum(np.abs(y)))
    no_hi, no_lo = np.isinf(t_hi), np.isinf(t_lo)
    with np.errstate(all="ignore"):
        c = W.T @ y
        a = np.abs(W).T @ np.abs(y)
        leaning = ((c + gamma(m) * a > 0.0) & no_hi) | ((c - gamma(m) * a < 0.0) & no_lo)
        if leaning.any():
            if np.any(leaning & no_hi & no_lo):
                return nothing
            # The smallest change of y that puts c_i on the side of the finite bound, by LEAN of a_i.
            target = np.where(no_hi[leaning], -LEAN, LEAN) * a[leaning]
            y = y + np.linalg.lstsq(W[:, leaning].T, target - c[leaning], rcond=None)[0]
            y_norm = float(np.sum(np.abs(y)))
            c = W.T @ y
            a = np.abs(W).T @ np.abs(y)
        slack = gamma(m) * a + m * underflow
        up = c + slack > 0.0      # may the exact c_i be positive (then t_hi,i bounds y . W T) ...
        down = c - slack < 0.0    # ... or negative (t_lo,i)?
        if not np.isfinite(y_norm) or np.any(up & no_hi) or np.any(down & no_lo):
            return nothing
        chosen = np.where(c > 0.0, t_hi, t_lo)
        support = float(np.sum(np.where(c != 0.0, c * chosen, 0.0)))
        reach = np.where(up & down, np.maximum(np.abs(np.where(up, t_hi, 0.0)), np.abs(np.where(down, t_lo, 0.0))),
                         np.abs(np.where(c > 0.0, t_hi, np.where(c < 0.0, t_lo, 0.0))))
        wanted = float(y @ w)
        absolute = float(a @ reach) + float(np.abs(y) @ np.abs(w))
        spread = float(np.sum(a))
        gap = wanted - support - bound_tolerance * (1.0 + 2.0 * gamma(m + n)) * spread \
            - 2.0 * gamma(m + n + 2) * absolute - 2.0 * (m + n + 2) * underflow * (1.0 + float(np.sum(reach)))
        margin = gap / ((1.0 + gamma(m + 2)) * y_norm)
    if not np.isfinite(margin):
        return nothing
    return InfeasibilityProof(margin > tolerance, margin)


def _vectors(W: ArrayLike, w: ArrayLike, t_lo: ArrayLike, t_hi: ArrayLike
             ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    W = np.asarray(W, dtype=float)
    w = np.asarray(w, dtype=float)
    if W.ndim != 2 or w.shape != (W.shape[0],):
        raise ProblemError(f"W must be (m, n) and w (m,), got {W.shape} and {w.shape}")
    if not (np.all(np.isfinite(W)) and np.all(np.isfinite(w))):
        raise ProblemError("W and w must be finite")
    n = W.shape[1]
    t_lo = np.broadcast_to(np.asarray(t_lo, dtype=float), (n,))
    t_hi = np.broadcast_to(np.asarray(t_hi, dtype=float), (n,))
    if np.any(np.isnan(t_lo)) or np.any(np.isnan(t_hi)):
        raise ProblemError("the tension bounds t_lo, t_hi contain NaN")
    clash = np.flatnonzero(t_lo > t_hi)
    if clash.size:
        raise ProblemError(f"t_lo > t_hi for cable {clash[0]}: {t_lo[clash[0]]} > {t_hi[clash[0]]}")
    return W, w, t_lo, t_hi


def feasible_tensions(W: ArrayLike, w: ArrayLike, t_lo: ArrayLike, t_hi: ArrayLike) -> FeasibilityVerdict:
    """Is there T with ``W T = w``, ``t_lo <= T <= t_hi``?  (LP with a zero objective.)

    Parameters
    ----------
    W, w : (m, n), (m,) arrays
        Structure matrix and wrench.
    t_lo, t_hi : float or (n,) arrays
        Bounds in N (may be infinite).

    Returns
    -------
    FeasibilityVerdict
        HiGHS's primal feasibility tolerance (1e-7, absolute) decides the
        borderline cases.
    """
    W, w, t_lo, t_hi = _vectors(W, w, t_lo, t_hi)
    unit = _lp_scale(W, w, t_lo, t_hi)
    bounds = [(None if np.isinf(lo) else lo / unit, None if np.isinf(hi) else hi / unit)
              for lo, hi in zip(t_lo, t_hi)]
    from scipy.optimize import linprog  # imported here: `from taut import Allocator` need not load scipy.optimize

    outcome = linprog(np.zeros(W.shape[1]), A_eq=W, b_eq=w / unit, bounds=bounds, method="highs")
    if outcome.status == _LP_OPTIMAL:
        return FeasibilityVerdict(True, unit * np.asarray(outcome.x, dtype=float), outcome.message)
    if _proves_infeasible(outcome):
        return FeasibilityVerdict(False, None, outcome.message)
    raise SolverError(f"feasibility LP gave no verdict (status {outcome.status}): {outcome.message}")


def tension_margin(W: ArrayLike, w: ArrayLike, t_lo: ArrayLike, t_hi: ArrayLike = np.inf, *,
                   upper: Literal["shrink", "hard", "ignore"] = "shrink") -> TensionMargin:
    """Largest s with ``W T = w`` and ``T >= t_lo + s``, the upper bounds as ``upper`` says.

    Parameters
    ----------
    W, w : (m, n), (m,) arrays
        Structure matrix and wrench.
    t_lo, t_hi : float or (n,) arrays
        Bounds in N; infinite entries impose nothing.
    upper : {"shrink", "hard", "ignore"}
        ``"shrink"``: ``T <= t_hi - s`` (the margin to both bounds);
        ``"hard"``: ``T <= t_hi`` kept as a plain bound that the margin does
        not tighten (the robots' feasibility margin ``T >= t_min + s`` of a
        robot with rated cables); ``"ignore"``: no upper bound.

    Returns
    -------
    TensionMargin
        ``margin`` is ``-inf`` when no T solves ``W T = w`` within the hard
        bounds, ``inf`` when unbounded.
    """
    if upper not in ("shrink", "hard", "ignore"):
        raise ProblemError(f"upper must be 'shrink', 'hard' or 'ignore', got {upper!r}")
    W, w, t_lo, t_hi = _vectors(W, w, t_lo, t_hi)
    m, n = W.shape
    unit = _lp_scale(W, w, t_lo, t_hi)
    w, t_lo, t_hi = w / unit, t_lo / unit, t_hi / unit
    eye = np.eye(n)
    rows, limits = [], []
    finite_lo = np.isfinite(t_lo)
    if finite_lo.any():  # -T + s <= -t_lo
        rows.append(np.hstack((-eye[finite_lo], np.ones((int(finite_lo.sum()), 1)))))
        limits.append(-t_lo[finite_lo])
    finite_hi = np.isfinite(t_hi) & (upper == "shrink")
    if finite_hi.any():  # T + s <= t_hi
        rows.append(np.hstack((eye[finite_hi], np.ones((int(finite_hi.sum()), 1)))))
        limits.append(t_hi[finite_hi])
    if not rows:
        verdict = feasible_tensions(W, w, t_lo, t_hi if upper == "hard" else np.inf)
        if not verdict.feasible:
            return TensionMargin(-np.inf, None, verdict.message)
        assert verdict.tensions is not None
        return TensionMargin(np.inf, unit * verdict.tensions, "no bound the margin applies to: it is unbounded")
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    hard = [None if upper != "hard" or np.isinf(hi) else float(hi) for hi in t_hi]
    from scipy.optimize import linprog

    outcome = linprog(cost, A_ub=np.vstack(rows), b_ub=np.concatenate(limits),
                      A_eq=np.hstack((W, np.zeros((m, 1)))), b_eq=w,
                      bounds=[(None, hi) for hi in hard] + [(None, None)], method="highs")
    if outcome.status == _LP_OPTIMAL:
        # the multipliers of W T = w are unit-free (the margin's dual bound is homogeneous in y)
        return TensionMargin(unit * float(outcome.x[-1]), unit * np.asarray(outcome.x[:n], dtype=float),
                             outcome.message, np.asarray(outcome.eqlin.marginals, dtype=float))
    if outcome.status == _LP_UNBOUNDED:
        return TensionMargin(np.inf, None, outcome.message)
    if _proves_infeasible(outcome):
        # s is free, so only W T = w itself (within hard upper bounds) can be infeasible.
        return TensionMargin(-np.inf, None, outcome.message)
    raise SolverError(f"margin LP gave no verdict (status {outcome.status}): {outcome.message}")
