"""``closed-form``: the exact optimum for r = 0 and r = 1, with KKT multipliers; and Pott's closed forms.

r = 0 (W square): ``T = W^-1 w`` is the only solution of ``W T = w``; it is
the optimum when within the bounds and the problem is infeasible otherwise.

r = 1: with ``T = T_bar + n m`` (eqs. 31-32) the objective is the 1-D
quadratic ``J(m) = 1/2 (n'Hn) m^2 + n'(H T_bar + f) m + const``, minimised at
``m* = -n'(H T_bar + f) / n'Hn`` (``n'Hn > 0`` since H is positive definite),
and the bounds restrict m to ``[m_lo, m_hi]`` (eq. 34); the constrained
optimum is ``m*`` clipped to that interval.  H and f include every quadratic
term, so this is the exact optimum of the full problem.

The variants are the field's classic closed forms, methods that do not
optimise (their answers are ``feasible``, never ``optimal``), for any r and
finite bounds:

``closed-form:pott``
    A. Pott, T. Bruckmann, L. Mikelsons, "Closed-form force distribution for
    parallel wire robots", *Computational Kinematics* (Proc. 5th Int.
    Workshop), Springer 2009, pp. 25-34:
    ``T = T_m + W^+ (w - W T_m)`` with ``T_m = (t_min + t_max) / 2`` the
    middle of the bounds, the solution of ``W T = w`` nearest to ``T_m``
    (:func:`taut.allocation.kernels.pott_closed_form`).  Guarantee: when it
    is within the bounds it is returned, verified; otherwise the method has
    no answer although the problem may well be feasible (it solves only the
    wrenches whose nearest solution to ``T_m`` is feasible, a subset of the
    feasible set), and it says so by failing: the allocator's LP then
    decides ``infeasible`` or ``failed`` (with the LP's feasible point).  Its
    tensions are affine in ``w`` and smooth in ``W``: continuous along a
    trajectory as long as it has an answer.
``closed-form:improved``
    A. Pott, "An improved force distribution algorithm for over-constrained
    cable-driven parallel robots", *Computational Kinematics* (Proc. 6th
    Int. Workshop CK2013), Mechanisms and Machine Science 15, Springer 2014,
    pp. 139-146: the closed form, and while a cable violates a bound, the
    worst one is fixed at that bound and the closed form repeated on the
    others (:func:`taut.allocation.kernels.improved_closed_form`, at most
    r + 1 closed forms).  Guarantee: as the closed form's, on a larger set
    of wrenches; it fails when no redundancy is left.  Its tensions jump
    when the set of fixed cables changes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from taut.allocation import kernels
from taut.allocation.backends.base import FixedWorkMethod, check_options
from taut.allocation.problem import QPData
from taut.allocation.result import BackendSolution, Status
from taut.errors import BackendError, UnknownBackendError

_OPTIONS: dict[str, type | tuple[type, ...]] = {"bound_rtol": (float, int)}


class ClosedFormBackend(FixedWorkMethod):
    """Exact solution of :class:`QPData` for redundancy 0 or 1.

    Parameters
    ----------
    bound_rtol : float
        r = 0 only: how far ``W^-1 w`` may lie outside the bounds and count
        as within them (:class:`~taut.allocation.backends.base.FixedWorkMethod`).
    """

    name = "closed-form"

    def solve(self, qp: QPData) -> BackendSolution:
        """The exact optimum of ``qp`` (:func:`taut.allocation.kernels.closed_form`).

        Parameters
        ----------
        qp : QPData
            A problem with r = n - m <= 1.
        """
        n, m_rows = qp.n, qp.m
        redundancy = n - m_rows
        if redundancy > 1:
            return BackendSolution(None, Status.FAILED, f"closed-form supports r <= 1, got r = {redundancy}")
        bound_tol = self.bound_tolerance(qp) if redundancy == 0 else 0.0
        tensions, y, z = np.empty(n), np.empty(m_rows), np.empty(n)
        status, m_lo, m_hi, m, extra = kernels.closed_form(
            qp.qr, qp.w, qp.t_lo, qp.t_hi, qp.weights, qp.t_ref, qp.terms, bound_tol, tensions, y, z)
        if redundancy == 0:
            if status == kernels.INFEASIBLE:
                return BackendSolution(tensions, Status.INFEASIBLE,
                                       f"W^-1 w violates the bounds by {extra:.3g} N (r = 0: no other solution)")
            return BackendSolution(tensions, Status.OPTIMAL, "r = 0: T = W^-1 w", eq_multipliers=y,
                                   bound_multipliers=z)
        if status == kernels.INFEASIBLE:
            return BackendSolution(None, Status.INFEASIBLE, f"empty interval of m: [{m_lo:.6g}, {m_hi:.6g}]",
                                   info={"m_interval": (m_lo, m_hi)})
        return BackendSolution(tensions, Status.OPTIMAL, "r = 1: 1-D quadratic in m clipped to its interval",
                               eq_multipliers=y, bound_multipliers=z,
                               info={"m_interval": (m_lo, m_hi), "m": m, "m_unconstrained": extra})


class PottClosedForm(FixedWorkMethod):
    """Pott's closed form ``T = T_m + W^+ (w - W T_m)`` (Pott et al. 2009; module docstring): feasible or no answer.

    Parameters
    ----------
    bound_rtol : float
        How far the closed form may lie outside the bounds and count as within
        them (:class:`~taut.allocation.backends.base.FixedWorkMethod`).
    """

    name = "closed-form:pott"

    def solve(self, qp: QPData) -> BackendSolution:
        """The closed form of ``qp`` if it is within the bounds (a ``feasible`` claim), else no answer.

        Parameters
        ----------
        qp : QPData
            A problem with finite bounds (its objective is not used).
        """
        tensions = np.empty(qp.n)
        status, cable, excess = kernels.pott_closed_form(qp.W, qp.qr, qp.w, qp.t_lo, qp.t_hi,
                                                         self.bound_tolerance(qp), tensions)
        if status == kernels.OPTIMAL:
            return BackendSolution(tensions, Status.FEASIBLE, "Pott's closed form T = T_m + W^+ (w - W T_m) is "
                                                              "within the bounds")
        if status == kernels.FAILED:
            return BackendSolution(None, Status.FAILED, f"Pott's closed form needs finite bounds (cable {cable})")
        return BackendSolution(None, Status.FAILED,
                               f"Pott's closed form leaves cable {cable}'s bounds by {excess:.3g} N: the method has "
                               f"no answer here (this does not mean the problem is infeasible)")


class ImprovedClosedForm(FixedWorkMethod):
    """Pott's improved closed form (Pott 2013; module docstring): feasible or no answer.

    Parameters
    ----------
    bound_rtol : float
        As :class:`PottClosedForm`.
    """

    name = "closed-form:improved"

    def solve(self, qp: QPData) -> BackendSolution:
        """The improved closed form of ``qp`` (a ``feasible`` claim), or no answer.

        Parameters
        ----------
        qp : QPData
            A problem with finite bounds (its objective is not used).
        """
        tensions, fixed = np.empty(qp.n), np.empty(qp.n, dtype=np.int64)
        status, steps, excess = kernels.improved_closed_form(qp.W, qp.w, qp.t_lo, qp.t_hi,
                                                             self.bound_tolerance(qp), tensions, fixed)
        info = {"fixed_lower": np.flatnonzero(fixed < 0).tolist(), "fixed_upper": np.flatnonzero(fixed > 0).tolist()}
        if status == kernels.OPTIMAL:
            return BackendSolution(tensions, Status.FEASIBLE, f"improved closed form within the bounds after fixing "
                                                              f"{steps} cable(s) at a bound", info=info)
        if status == kernels.INFEASIBLE:
            why = f"no redundancy left after fixing {steps} cable(s) at their bounds"
        elif steps == 0 and not np.isfinite(excess) and not (np.all(np.isfinite(qp.t_lo))
                                                             and np.all(np.isfinite(qp.t_hi))):
            why = "it needs finite bounds"
        else:
            why = f"the free cables' structure matrix is rank deficient after fixing {steps} cable(s)"
        return BackendSolution(None, Status.FAILED, f"the improved closed form has no answer: {why} (this does not "
                                                    f"mean the problem is infeasible)", info=info)


#: The classes of the variants of ``closed-form``.
VARIANTS: dict[str, type[PottClosedForm] | type[ImprovedClosedForm]] = {"pott": PottClosedForm,
                                                                       "improved": ImprovedClosedForm}


def variant_error(variant: str) -> BackendError:
    """Why ``closed-form:<variant>`` does not exist.

    Parameters
    ----------
    variant : str
        The name after ``closed-form:``.

    Returns
    -------
    BackendError
        An :class:`~taut.errors.UnknownBackendError` listing the variants.
    """
    return UnknownBackendError(f"closed-form has no variant {variant!r}; its variants are {sorted(VARIANTS)} "
                               f"(and 'closed-form' itself, the exact optimum for r <= 1)")


def make_backend(variant: str | None, options: dict[str, Any],
                 time_limit: float = 1.0) -> ClosedFormBackend | PottClosedForm | ImprovedClosedForm:
    """Registry hook: ``closed-form`` (exact, r <= 1) or ``closed-form:pott`` / ``:improved``; option ``bound_rtol``.

    Parameters
    ----------
    variant : str or None
        None, ``"pott"`` or ``"improved"``.
    options : dict
        ``{"bound_rtol": float}``.
    time_limit : float
        Unused: a closed form does a fixed amount of work.
    """
    name = "closed-form" if variant is None else f"closed-form:{variant}"
    check_options(name, options, _OPTIONS)
    if variant is None:
        return ClosedFormBackend(**options)
    return VARIANTS[variant](**options)
