"""``puncture``: the puncture method, from the minimum-norm solution towards a closed form until the bounds hold.

K. Mueller, C. Reichert, T. Bruckmann, "Analysis of a real-time capable cable
force computation method", *Cable-Driven Parallel Robots* (Proc. CableCon
2014), Mechanisms and Machine Science 32, Springer 2015, pp. 227-238.

The minimum-norm solution ``T_bar = W^+ w`` is returned when it is within
the bounds (it is then the unweighted 2-norm optimum, though reported
``feasible``: the method does not look at the problem's objective).
Otherwise the segment from ``T_bar`` to a feasible closed-form solution
``T_cf`` (option ``closed_form``: Pott's closed form, as in the paper, or
the improved one, as CASPR's "improved puncture method") lies in ``W T = w``
and its feasible part is an interval ending at ``T_cf``; the answer is the
interval's other end, the point where the segment "punctures" the feasible
set (:func:`taut.allocation.kernels.puncture`), which has lower tensions
than ``T_cf``.

Guarantee: an answer (feasible, verified) exactly when the closed form has
one; not optimal for any objective.  Departure from CASPR's ``id_cf_pm.m``:
CASPR computes the entry point from the lower bounds only (correct when
``T_bar`` violates no upper bound); taut takes both bounds of every cable.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from taut.allocation import kernels
from taut.allocation.backends.base import FixedWorkMethod, check_options
from taut.allocation.problem import QPData
from taut.allocation.result import BackendSolution, Status
from taut.allocation.verify import RTOL_BOUND
from taut.errors import BackendOptionError

#: The closed forms the segment may end at.
CLOSED_FORMS = ("pott", "improved")


class PunctureMethod(FixedWorkMethod):
    """The puncture method (module docstring).

    Parameters
    ----------
    closed_form : {"pott", "improved"}
        The feasible end of the segment: Pott's closed form or the improved one.
    bound_rtol : float
        Bound tolerance of the closed form and of ``T_bar`` (relative to tau).
    """

    name = "puncture"

    def __init__(self, closed_form: str = "pott", bound_rtol: float = RTOL_BOUND) -> None:
        if closed_form not in CLOSED_FORMS:
            raise BackendOptionError(f"option 'closed_form' of back-end 'puncture' must be one of {CLOSED_FORMS}, "
                                     f"got {closed_form!r}")
        super().__init__(bound_rtol)
        self.closed_form = closed_form

    def solve(self, qp: QPData) -> BackendSolution:
        """The puncture point of ``qp`` (a ``feasible`` claim), or no answer when the closed form has none.

        Parameters
        ----------
        qp : QPData
            A problem with finite bounds (its objective is not used).
        """
        n = qp.n
        tolerance = self.bound_tolerance(qp)
        closed = np.empty(n)
        if self.closed_form == "pott":
            status = kernels.pott_closed_form(qp.W, qp.qr, qp.w, qp.t_lo, qp.t_hi, tolerance, closed)[0]
        else:
            status = kernels.improved_closed_form(qp.W, qp.w, qp.t_lo, qp.t_hi, tolerance, closed,
                                                  np.empty(n, dtype=np.int64))[0]
        if status != kernels.OPTIMAL:
            return BackendSolution(None, Status.FAILED, f"the puncture method has no answer: the {self.closed_form} "
                                                        f"closed form is not within the bounds (this does not mean "
                                                        f"the problem is infeasible)")
        minimum_norm, tensions = np.empty(n), np.empty(n)
        kernels.particular_solution(qp.qr, qp.w, minimum_norm)
        share = kernels.puncture(minimum_norm, closed, qp.t_lo, qp.t_hi, tolerance, tensions)
        return BackendSolution(tensions, Status.FEASIBLE,
                               f"puncture point T_bar + s (T_cf - T_bar), s = {share:.6g} ({self.closed_form} closed "
                               f"form)", info={"s": share})


def make_backend(variant: str | None, options: dict[str, Any], time_limit: float = 1.0) -> PunctureMethod:
    """Registry hook: ``puncture`` takes no variant; options ``closed_form`` and ``bound_rtol``.

    Parameters
    ----------
    variant : None
        No variants.
    options : dict
        ``{"closed_form": "pott" | "improved", "bound_rtol": float}``.
    time_limit : float
        Unused: a fixed amount of work.
    """
    check_options("puncture", options, {"closed_form": str, "bound_rtol": (float, int)})
    return PunctureMethod(**options)
