"""Optimality certificates for the objectives other than the 2-norm: the duality gap of a solver's multipliers.

A back-end that claims an optimum of a ``"1-norm"``, ``"inf-norm"``,
``"max-margin"`` or ``"p-norm"`` problem returns, besides the tensions, the
multipliers ``y`` of ``W T = w`` and ``z`` of the bounds in taut's convention
(``0 in dF(T) + W'y + z``, ``z < 0`` at an active lower bound).  Whatever
auxiliary variables its own formulation had, these two determine a Lagrange
dual bound (:func:`dual_bound`)

    d(y, z) = -y'w - z+ . t_hi + z- . t_lo + phi(W'y + z)   <=   F(T*)   <=   F(T)

so ``F(T) - d(y, z)`` bounds how far the tensions are from the optimum.  The
allocator accepts the claim when

    F(T) - d(y, z) <= rtol_gap * scale        and        residual <= rtol_gap

``scale`` is the size of the objective at the problem's tension level tau
(:mod:`taut.allocation.verify`): tau times ``sum c`` (1-norm), ``max c``
(inf-norm), ``(sum c)^(1/p)`` (p-norm), tau itself (max-margin); ``residual``
is how far ``(y, z)`` is from dual feasibility, relative to the weights.  A
claim that fails (or comes without multipliers) is reported ``feasible`` with
``detail = "not certified"``: its tensions passed the residual and bound
checks, its optimality did not.  The 2-norm QP is not certified here: its
back-ends are held to KKT by the tests (``tests/test_backends_suite.py``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from taut.allocation.kernels import INF_NORM, MAX_MARGIN, ONE_NORM, norm_objective
from taut.allocation.qp_data import MAXIMISED, OBJECTIVE_CODES, QPData
from taut.allocation.verify import RTOL_GAP
from taut.jit import kernel
from taut.typing import FloatArray


class Certificate(NamedTuple):
    """The duality gap of one answer (units of the objective: N times the weights' unit; N for max-margin).

    Parameters
    ----------
    value : float
        The objective at the tensions, as minimised (``-margin`` for max-margin).
    dual : float
        The dual bound ``d(y, z)``.
    residual : float
        Dual infeasibility of ``(y, z)`` (dimensionless).
    scale : float
        The magnitude the gap is compared with.
    """

    value: float
    dual: float
    residual: float
    scale: float

    @property
    def gap(self) -> float:
        """``value - dual``: at least the distance of the objective from its optimum (up to ``residual``)."""
        return self.value - self.dual

    def passed(self, rtol_gap: float = RTOL_GAP) -> bool:
        """Both the relative gap and the dual infeasibility within ``rtol_gap``.

        Parameters
        ----------
        rtol_gap : float
            Relative tolerance.
        """
        return self.gap <= rtol_gap * self.scale and self.residual <= rtol_gap

    def describe(self) -> str:
        """The numbers, for ``AllocationResult.message``."""
        return (f"duality gap {self.gap:.3g} (relative {self.gap / self.scale:.2e}), dual infeasibility "
                f"{self.residual:.2e}")



@kernel("i f f2 f1 f1 f1 f1 f1 f1 f1 f1 f1 f")
def dual_bound(code: int, p: float, W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray,
               t_min: np.ndarray, t_max: np.ndarray, weights: np.ndarray, t_ref: np.ndarray, y: np.ndarray,
               z: np.ndarray, tension_unit: float) -> tuple[float, float, float]:
    """The Lagrange dual bound of a non-quadratic objective at the multipliers ``(y, z)``: an optimality certificate.

    The problem is ``min F(T)`` subject to ``W T = w``, ``t_lo <= T <= t_hi``
    (``F = -margin`` for ``MAX_MARGIN``).  With taut's multiplier convention
    (``0 in dF(T) + W'y + z``, ``z < 0`` at an active lower bound) the
    Lagrangian is ``F(T) + y'(W T - w) + sum_i z+_i (T_i - t_hi,i) + z-_i (t_lo,i - T_i)``
    (``z+ = max(z, 0)``, ``z- = max(-z, 0)``), and its minimum over all T,

        d(y, z) = -y'w - z+ . t_hi + z- . t_lo + phi(W'y + z),   phi(g) = min_T F(T) + g'T,

    is at most the optimum for every ``(y, z)`` (weak duality).  ``phi`` is the
    negative conjugate of F:

    * ``ONE_NORM``: ``g'T_ref`` if ``|g_i| <= c_i`` for every i;
    * ``INF_NORM``: ``g'T_ref`` if ``sum |g_i| / c_i <= 1``;
    * ``P_NORM``: ``g'T_ref`` if ``||(g_i c_i^(-1/p))||_q <= 1``, ``1/p + 1/q = 1``;
    * ``MAX_MARGIN`` (F the largest of ``t_min,i - T_i`` and ``T_i - t_max,i``
      over the finite bounds): ``sum_(g_i > 0) g_i t_min,i - sum_(g_i < 0) |g_i| t_max,i``
      if ``sum |g_i| = 1``; a smaller sum is made up by equal weights on both
      bounds of the narrowest doubly bounded cable (lowering phi by half the
      missing weight times its width).

    and ``-inf`` outside those sets.  Multipliers from a solver are feasible
    only to its tolerance, so the violation is returned as ``residual``
    (dimensionless, relative to the weights; a ``z`` on an infinite bound
    counts as violation too, and is dropped) and ``phi`` is evaluated at the
    formula's value regardless: the certificate is the pair (gap, residual).

    Parameters
    ----------
    code : int
        ``ONE_NORM``, ``INF_NORM``, ``MAX_MARGIN`` or ``P_NORM``.
    p : float
        The exponent of ``P_NORM``.
    W, w : arrays
        Structure matrix and wrench.
    t_lo, t_hi : (n,) arrays
        The hard bounds of the call (possibly rate-limited), N.
    t_min, t_max : (n,) arrays
        The problem's bounds (the margin's, for ``MAX_MARGIN``), N.
    weights, t_ref : (n,) arrays
        ``c`` and ``T_ref``.
    y, z : (m,), (n,) arrays
        The multipliers.
    tension_unit : float
        The problem's tension scale tau, N (for ``scale``).

    Returns
    -------
    (dual, residual, scale)
        ``d(y, z)``, the dual infeasibility, and the magnitude the gap is
        compared with: tau times ``sum c`` (1-norm), ``max c`` (inf-norm),
        ``(sum c)^(1/p)`` (p-norm), 1 (max-margin).
    """
    m, n = W.shape
    g = np.empty(n)
    dual = 0.0
    residual = 0.0
    for i in range(m):
        dual -= y[i] * w[i]
    for j in range(n):
        total = z[j]
        unit = 1.0 if code == MAX_MARGIN else weights[j]
        if total > 0.0:
            if math.isfinite(t_hi[j]):
                dual -= total * t_hi[j]
            else:
                residual = max(residual, total / unit)
                total = 0.0
        elif total < 0.0:
            if math.isfinite(t_lo[j]):
                dual -= total * t_lo[j]
            else:
                residual = max(residual, -total / unit)
                total = 0.0
        for i in range(m):
            total += W[i, j] * y[i]
        g[j] = total
    scale = 0.0
    if code == MAX_MARGIN:
        mass = 0.0
        narrowest = math.inf
        for j in range(n):
            if g[j] > 0.0:
                if math.isfinite(t_min[j]):
                    dual += g[j] * t_min[j]
                    mass += g[j]
                else:
                    residual = max(residual, g[j])
            elif g[j] < 0.0:
                if math.isfinite(t_max[j]):
                    dual += g[j] * t_max[j]
                    mass -= g[j]
                else:
                    residual = max(residual, -g[j])
            if math.isfinite(t_min[j]) and math.isfinite(t_max[j]):
                narrowest = min(narrowest, t_max[j] - t_min[j])
        if mass > 1.0:
            residual = max(residual, mass - 1.0)
        elif mass < 1.0:
            if math.isfinite(narrowest):
                dual -= 0.5 * (1.0 - mass) * narrowest
            else:
                residual = max(residual, 1.0 - mass)
        return dual, residual, tension_unit
    for j in range(n):
        dual += g[j] * t_ref[j]
    if code == ONE_NORM:
        for j in range(n):
            residual = max(residual, (abs(g[j]) - weights[j]) / weights[j])
            scale += weights[j]
    elif code == INF_NORM:
        total = 0.0
        for j in range(n):
            total += abs(g[j]) / weights[j]
            scale = max(scale, weights[j])
        residual = max(residual, total - 1.0)
    else:
        q = p / (p - 1.0)
        largest = 0.0
        for j in range(n):
            largest = max(largest, abs(g[j]) * weights[j] ** (-1.0 / p))
            scale += weights[j]
        total = 0.0
        if largest > 0.0:
            for j in range(n):
                total += (abs(g[j]) * weights[j] ** (-1.0 / p) / largest) ** q
            residual = max(residual, largest * total ** (1.0 / q) - 1.0)
        scale = scale ** (1.0 / p)
    return dual, max(residual, 0.0), scale * tension_unit


def certificate(qp: QPData, tensions: FloatArray, eq_multipliers: FloatArray,
                bound_multipliers: FloatArray | None, tension_unit: float) -> Certificate:
    """The duality gap of ``tensions`` with the multipliers ``(y, z)`` for ``qp``'s objective.

    Parameters
    ----------
    qp : QPData
        A problem whose objective is not the 2-norm.
    tensions : (n,) array
        The answer, N.
    eq_multipliers : (m,) array
        ``y`` of ``W T = w``.
    bound_multipliers : (n,) array or None
        ``z`` of the bounds (None: zero, a valid but loose choice).
    tension_unit : float
        The problem's tension scale tau, N.

    Returns
    -------
    Certificate
    """
    code = OBJECTIVE_CODES[qp.objective]
    p = qp.p or 0.0
    z = np.zeros(qp.n) if bound_multipliers is None else np.asarray(bound_multipliers, dtype=float)
    value = norm_objective(code, p, tensions, qp.weights, qp.t_ref, qp.t_min, qp.t_max)
    if qp.objective in MAXIMISED:
        value = -value
    dual, residual, scale = dual_bound(code, p, qp.W, qp.w, qp.t_lo, qp.t_hi, qp.t_min, qp.t_max,
                                               qp.weights, qp.t_ref, np.asarray(eq_multipliers, dtype=float), z,
                                               tension_unit)
    return Certificate(float(value), float(dual), float(residual), float(scale))
