"""The allocator's own checks of a back-end's tensions.

The allocator never trusts a solver's word: it recomputes the wrench residual
and the bound violation itself and compares them with tolerances scaled to
the *problem*, and no larger than those of the answer's own size:

    residual  = ||W T - w||_inf              <= rtol_residual * max(||w||_inf, ||W||_inf min(tau, ||T||_inf))
    violation = max_i max(t_lo,i - T_i, T_i - t_hi,i, 0)
                                             <= rtol_bound * min(tau, ||T||_inf)
    tau = max(largest finite |t_min|, |t_max|,   max_i |w_i| / sum_j |W_ij|)

``||W||_inf`` is the largest absolute row sum of W.  ``tau`` is the tension
level the problem itself sets: the bounds (the pretension ``t_min``, the
rating ``t_max``), or, if larger, the smallest ``||T||_inf`` any exact
solution can have (row i of ``W T = w`` gives ``|w_i| <= ||W_i||_1 ||T||_inf``).
So ``||W||_inf tau`` is the size of the cable forces the problem asks for.

Why not ``||T||`` alone: a tolerance that grows with the answer can be passed
by a huge answer.  Near a singular pose (the paper's printed geometry at t =
2.857908 s, smallest/largest singular value 2.8e-10) ``T = W^-1 w`` reaches
4.7e11 N with a wrench residual of 4.45e4 N, nine times the wrench; scaled
by ``||W|| ||T||`` that residual passed as "optimal".  Capped at the
problem's tau it fails, and the LP decides the status.

Why not tau alone: a rating far above the tensions (``t_max = 1e10`` written
for "no limit") makes tau, and the tolerances with it, as large.  With tau
alone, tensions of 100-300 N that missed a 460 N wrench by 200 N passed as
optimal under ``t_max = 1e10`` (by 2 N under ``t_max = 1e6``), and so did
``T = W^-1 w`` with a cable pushing at -50 N against ``t_min = 0`` (a bound
tolerance of 1e4 N).  The rounding of ``W T`` lives at ``||W|| ||T||`` and that
of T at ``||T||``, so an accurate answer passes the smaller units as well.
Where ``t_max`` is infinite and the answer exact, ``||T||_inf >= tau`` and the
tolerances are the problem's.  Both units are floored at the smallest normal
double so that a zero problem (``w = 0``, ``T = 0``) passes exactly; near it,
an answer from a solver with absolute stopping tolerances (about 1e-9) does
not (SCS, PROXQP and SIP on ``w = 0`` with ``t_min = 0``: residuals 2e-10 to
2e-8 N, reported inaccurate, as they were with ``t_max = inf``).

``feasibility``'s certificates and LP keep the problem's tolerances (an
infeasibility is claimed only when no tensions any answer's check could
accept exist).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from taut.allocation import kernels
from taut.jit import as_python
from taut.typing import FloatArray

#: Default relative tolerance of the wrench residual.
RTOL_RESIDUAL = 1e-6
#: Default relative tolerance of the bound violation.
RTOL_BOUND = 1e-6
#: Default relative tolerance of the duality gap and of the dual infeasibility that certify an optimum other
#: than the 2-norm's (:mod:`taut.allocation.certificate`).
RTOL_GAP = 1e-6

#: The units of the tolerances for Python callers: the compiled callers' helper run as Python.
tolerance_units = as_python(kernels.tolerance_units)


@dataclass(frozen=True)
class ProblemScale:
    """Per-problem magnitudes the tolerances are relative to.

    Parameters
    ----------
    wrench : float
        ``||w||_inf`` (N, N m).
    matrix : float
        ``||W||_inf``, largest absolute row sum of W.
    tension : float
        ``tau`` of the module docstring, N: the larger of the largest finite
        bound and the smallest ``||T||_inf`` of any exact solution.
    """

    wrench: float
    matrix: float
    tension: float

    @classmethod
    def of(cls, W: FloatArray, w: FloatArray, t_min: FloatArray, t_max: FloatArray) -> ProblemScale:
        """Scales of one problem.

        Parameters
        ----------
        W, w : (m, n), (m,) arrays
            Structure matrix and wrench.
        t_min, t_max : (n,) arrays
            The problem's own bounds in N (not the rate-limited ones).
        """
        return cls(*kernels.scales(W, w, t_min, t_max))

    def tolerances(self, rtol_residual: float, rtol_bound: float) -> tuple[float, float]:
        """``(residual_tol, bound_tol)`` of the module docstring's formulas.

        Parameters
        ----------
        rtol_residual, rtol_bound : float
            Relative tolerances.
        """
        residual_unit, tension_unit = tolerance_units(self.wrench, self.matrix, self.tension)
        return rtol_residual * residual_unit, rtol_bound * tension_unit


def tension_scale(W: FloatArray, w: FloatArray, t_lo: FloatArray, t_hi: FloatArray) -> float:
    """``tau`` of the module docstring, N.

    Parameters
    ----------
    W, w : arrays
        Structure matrix and wrench.
    t_lo, t_hi : (n,) arrays
        Bounds in N (infinite entries ignored).
    """
    return float(kernels.scales(W, w, t_lo, t_hi)[2])


class Check(NamedTuple):
    """Outcome of :func:`check_tensions` (all in the problem's units).

    Parameters
    ----------
    residual : float
        ``||W T - w||_inf``.
    bound_violation : float
        Worst violation of the bounds, N (0 within them).
    margin : float
        Smallest distance to a bound, N (negative when one is violated).
    residual_tol, bound_tol : float
        The tolerances the two were compared with (the smaller of the problem's and those of the
        tensions' own size, see the module docstring).
    """

    residual: float
    bound_violation: float
    margin: float
    residual_tol: float
    bound_tol: float

    @property
    def figures(self) -> tuple[float, float, float]:
        """``(residual, bound_violation, margin)``, as an :class:`AllocationResult` reports them."""
        return self.residual, self.bound_violation, self.margin

    @property
    def passed(self) -> bool:
        """Both within tolerance."""
        return self.residual <= self.residual_tol and self.bound_violation <= self.bound_tol

    def describe(self) -> str:
        """The numbers behind a failed check, for ``AllocationResult.message``."""
        return (f"wrench residual {self.residual:.3g} (tol {self.residual_tol:.3g}), "
                f"bound violation {self.bound_violation:.3g} N (tol {self.bound_tol:.3g} N)")


def check_tensions(W: FloatArray, w: FloatArray, t_lo: FloatArray, t_hi: FloatArray, tensions: FloatArray,
                   scale: ProblemScale, rtol_residual: float = RTOL_RESIDUAL,
                   rtol_bound: float = RTOL_BOUND) -> Check:
    """Residual, bound violation and margin of finite ``tensions``, with their tolerances.

    Parameters
    ----------
    W, w : (m, n), (m,) arrays
        Structure matrix and wrench.
    t_lo, t_hi : (n,) arrays
        Bounds the tensions must satisfy (N), possibly rate-limited.
    tensions : (n,) array
        Finite tensions to check (N).
    scale : ProblemScale
        Magnitudes of the problem, see the module docstring for the formulas.
    rtol_residual, rtol_bound : float
        Relative tolerances.

    Returns
    -------
    Check
        ``margin`` is ``min_i min(T_i - t_lo,i, t_hi,i - T_i)`` (N; inf when
        no bound is finite, negative when one is violated).
    """
    residual_tol, bound_tol = scale.tolerances(rtol_residual, rtol_bound)
    residual, violation, margin, _, applied, applied_bound = kernels.check_tensions(
        W, w, t_lo, t_hi, tensions, residual_tol, bound_tol, rtol_residual, rtol_bound)
    return Check(residual, violation, margin, applied, applied_bound)
