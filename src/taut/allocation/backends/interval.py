"""``interval``: the paper's selection rule on the null-space variable m (r = 1, eqs. 31-35).

The tensions are ``T = T_bar + n m`` with ``T_bar`` the minimum-norm solution
and ``n`` the unit null vector of W (eqs. 31-32); the bounds give the feasible
interval ``[m_lo, m_hi]`` (eqs. 33-34, Fig. 8).  The paper then picks m inside
that interval by "simple rules" (eq. 35: the uncontrolled psi_b acceleration
is linear in m).  Option ``rule`` chooses how:

``"target"`` (default)
    meet the quadratic terms as well as possible: m minimises
    ``sum_k rho_k (a_k . (T_bar + n m) - b_k)^2`` (for one term, the psi_b row
    of eq. 35, ``a . (T_bar + n m) = b`` solved for m), then clipped to the
    interval.  Without terms (or when no term depends on m) it is ``min-norm``.
``"min-norm"``
    ``m = argmin ||T||`` clipped to the interval; since ``T_bar`` is orthogonal
    to ``n`` that is ``clip(0)``.
``"center"``
    the middle of the interval, the m with the largest margin to the bounds
    that limit m; on a half-infinite interval (``t_max = inf``) it falls back
    to ``min-norm``.

The rule ignores the tension cost weights and ``T_ref``: it is the paper's
heuristic, not an optimiser (``closed-form`` is the exact optimum), so its
answers are ``feasible`` ("the rule's choice, within the bounds"), never
``optimal``.  It takes problems of any objective (terms, the target rule's
aim, exist only with the 2-norm).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from taut.allocation import kernels
from taut.allocation.backends.base import Backend, method_without_variants
from taut.allocation.qp_data import QPData
from taut.allocation.qr import null_direction, particular_solution
from taut.allocation.result import BackendSolution, Status
from taut.errors import BackendOptionError

RULES = ("target", "min-norm", "center")

#: A term whose ``rho (a . n)^2`` is below this fraction of ``rho ||a||^2`` does
#: not depend on m (the "target" rule then has nothing to aim at).
_DEPENDENCE_RTOL = 1e-12


class IntervalBackend(Backend):
    """The paper's interval rule (r = 1 only): ``T = T_p + n m``, m chosen by ``rule`` in its feasible interval.

    Its answer is ``feasible`` with ``info["m_interval"]``, the interval
    ``(m_lo, m_hi)`` of the null-space variable, and ``info["m"]``;
    ``infeasible`` when the interval is empty; ``failed`` when r != 1.

    Parameters
    ----------
    rule : {"target", "min-norm", "center"}
        How m is chosen inside its feasible interval (see the module docstring).
    """

    name = "interval"

    def __init__(self, rule: str = "target") -> None:
        if rule not in RULES:
            raise BackendOptionError(f"option 'rule' of back-end 'interval' must be one of {RULES}, got {rule!r}")
        self.rule = rule

    def reset(self) -> None:
        """Nothing to forget: the rule is stateless."""

    def solve(self, qp: QPData) -> BackendSolution:
        redundancy = qp.n - qp.m
        if redundancy != 1:
            return BackendSolution(None, Status.FAILED, f"interval needs r = 1, got r = {redundancy}")
        t_particular, direction = np.empty(qp.n), np.empty(qp.n)
        particular_solution(qp.qr, qp.w, t_particular)
        null_direction(qp.qr, direction)
        m_lo, m_hi, _, _ = kernels.interval_limits(t_particular, direction, qp.t_lo, qp.t_hi, np.empty(6))
        info: dict[str, Any] = {"m_interval": (m_lo, m_hi), "rule": self.rule}
        if m_lo > m_hi:
            return BackendSolution(None, Status.INFEASIBLE, f"empty interval of m: [{m_lo:.6g}, {m_hi:.6g}]",
                                   info=info)
        m = min(max(self._choose(qp, t_particular, direction, m_lo, m_hi), m_lo), m_hi)
        info["m"] = m
        return BackendSolution(t_particular + direction * m, Status.FEASIBLE,
                               f"interval rule {self.rule!r}: m = {m:.6g} in [{m_lo:.6g}, {m_hi:.6g}]",
                               info=info)

    def _choose(self, qp: QPData, t_particular: np.ndarray, direction: np.ndarray, m_lo: float,
                m_hi: float) -> float:
        """The rule's m before clipping (the min-norm choice is 0 since T_bar is orthogonal to n)."""
        if self.rule == "center":
            return 0.5 * (m_lo + m_hi) if np.isfinite(m_lo) and np.isfinite(m_hi) else 0.0
        if self.rule == "min-norm" or qp.term_weights.size == 0:
            return 0.0
        slopes = qp.term_rows @ direction                              # d(a_k . T)/dm
        misses = qp.term_targets - qp.term_rows @ t_particular         # b_k - a_k . T_bar
        curvature = float(qp.term_weights @ slopes**2)
        reference = float(qp.term_weights @ np.sum(qp.term_rows**2, axis=1))
        if curvature <= _DEPENDENCE_RTOL * reference:
            return 0.0
        return float(qp.term_weights @ (slopes * misses)) / curvature


#: The registry hook: ``interval`` takes no variant.
make_backend = method_without_variants("interval", IntervalBackend, {"rule": str})
