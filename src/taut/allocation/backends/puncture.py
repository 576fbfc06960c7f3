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
set (:func:`puncture_point`), which has lower tensions
than ``T_cf``.

Guarantee: an answer (feasible, verified) exactly when the closed form has
one; not optimal for any objective.  Departure from CASPR's ``id_cf_pm.m``:
CASPR computes the entry point from the lower bounds only (correct when
``T_bar`` violates no upper bound); taut takes both bounds of every cable.
"""

from __future__ import annotations

import numpy as np

from taut.allocation.backends.base import FixedWorkMethod, method_without_variants
from taut.allocation.backends.closed_form import improved_closed_form, pott_closed_form
from taut.allocation.kernels import OPTIMAL
from taut.allocation.qp_data import QPData
from taut.allocation.qr import particular_solution
from taut.allocation.result import BackendSolution, Status
from taut.allocation.verify import RTOL_BOUND
from taut.errors import BackendOptionError
from taut.jit import kernel

#: The closed forms the segment may end at.
CLOSED_FORMS = ("pott", "improved")


@kernel("f1 f1 f1 f1 f w1")
def puncture_point(t_particular: np.ndarray, t_closed: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, bound_tol: float,
             T: np.ndarray) -> float:
    """The puncture method (Mueller et al. 2015): the first point of the segment from ``T_bar`` to a feasible ``T_cf``
    that is within the bounds.

    Both ends solve ``W T = w``, so every point ``T_bar + s (T_cf - T_bar)``
    does; the feasible ``s`` form an interval that contains 1 (``T_cf`` is
    feasible) and the answer is its lower end, 0 when the minimum-norm
    solution ``T_bar`` itself is within the bounds (to ``bound_tol``).

    Parameters
    ----------
    t_particular, t_closed : (n,) arrays
        ``T_bar = W^+ w`` and a feasible closed-form solution, N.
    t_lo, t_hi : (n,) arrays
        Bounds, N.
    bound_tol : float
        Allowed bound violation of ``T_bar``, N.
    T : (n,) array
        Overwritten with the answer.

    Returns
    -------
    float
        ``s`` in [0, 1].
    """
    n = T.shape[0]
    inside = True
    for j in range(n):
        if t_particular[j] < t_lo[j] - bound_tol or t_particular[j] > t_hi[j] + bound_tol:
            inside = False
    start = 0.0
    if not inside:
        for j in range(n):
            step = t_closed[j] - t_particular[j]
            if step > 0.0:
                start = max(start, (t_lo[j] - t_particular[j]) / step)
            elif step < 0.0:
                start = max(start, (t_hi[j] - t_particular[j]) / step)
        start = min(start, 1.0)
    for j in range(n):
        T[j] = t_particular[j] + start * (t_closed[j] - t_particular[j])
    return start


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
        n = qp.n
        tolerance = self.bound_tolerance(qp)
        closed = np.empty(n)
        if self.closed_form == "pott":
            status = pott_closed_form(qp.W, qp.qr, qp.w, qp.t_lo, qp.t_hi, tolerance, closed)[0]
        else:
            status = improved_closed_form(qp.W, qp.w, qp.t_lo, qp.t_hi, tolerance, closed,
                                                  np.empty(n, dtype=np.int64))[0]
        if status != OPTIMAL:
            return BackendSolution(None, Status.FAILED, f"the puncture method has no answer: the {self.closed_form} "
                                                        f"closed form is not within the bounds (this does not mean "
                                                        f"the problem is infeasible)")
        minimum_norm, tensions = np.empty(n), np.empty(n)
        particular_solution(qp.qr, qp.w, minimum_norm)
        share = puncture_point(minimum_norm, closed, qp.t_lo, qp.t_hi, tolerance, tensions)
        return BackendSolution(tensions, Status.FEASIBLE,
                               f"puncture point T_bar + s (T_cf - T_bar), s = {share:.6g} ({self.closed_form} closed "
                               f"form)", info={"s": share})


#: The registry hook: ``puncture`` takes no variant.
make_backend = method_without_variants("puncture", PunctureMethod, {"closed_form": str, "bound_rtol": (float, int)})
