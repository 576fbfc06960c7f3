"""``barycentric``: the centroid of the feasible polygon of a redundancy-2 problem.

J. Lamaury, M. Gouttefarde, "A tension distribution method with improved
computational efficiency", *Cable-Driven Parallel Robots* (Proc. CableCon
2012), Mechanisms and Machine Science 12, Springer 2013, pp. 71-85; and
M. Gouttefarde, J. Lamaury, C. Reichert, T. Bruckmann, "A versatile tension
distribution algorithm for n-DOF parallel robots driven by n+2 cables",
IEEE Trans. Robotics 31(6), 2015, pp. 1444-1457, doi:10.1109/TRO.2015.2495005.
The vertex mean (option ``centroid = "vertices"``) is the "barycentre" of
L. Mikelsons, T. Bruckmann, M. Hiller, D. Schramm, "A real-time capable
force calculation algorithm for redundant tendon-based parallel
manipulators", ICRA 2008, pp. 3869-3874.

With r = 2 the solutions of ``W T = w`` are ``T = T_bar + N lam``,
``lam`` in the plane, and the bounds cut a convex polygon out of it; the
answer is its centroid (:func:`taut.allocation.kernels.polygon_centroid`,
which finds the vertices by enumerating the intersections of pairs of bound
lines; the papers walk the polygon's boundary instead, faster for many
cables, the same polygon).  Guarantee: an answer (feasible, verified, inside
the polygon, as far from its edges as its shape allows) whenever the
problem is feasible, and an empty polygon only when it is not (the
allocator's LP confirms); not optimal for any objective.  The centroid moves
continuously with the polygon as long as the polygon keeps a positive area,
so it does not jump between vertices as an LP optimum does.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from taut.allocation import kernels
from taut.allocation.backends.base import FixedWorkMethod, check_options
from taut.allocation.problem import QPData
from taut.allocation.result import BackendSolution, Status
from taut.errors import BackendOptionError

#: The centroids offered: the polygon's area centroid (Gouttefarde et al.) or its vertex mean (Mikelsons et al.).
CENTROIDS = ("area", "vertices")


class BarycentricMethod(FixedWorkMethod):
    """The centroid of the feasible polygon (module docstring), r = 2 only.

    Parameters
    ----------
    centroid : {"area", "vertices"}
        Which centroid.
    """

    name = "barycentric"

    def __init__(self, centroid: str = "area") -> None:
        if centroid not in CENTROIDS:
            raise BackendOptionError(f"option 'centroid' of back-end 'barycentric' must be one of {CENTROIDS}, "
                                     f"got {centroid!r}")
        super().__init__()
        self.centroid = centroid

    def solve(self, qp: QPData) -> BackendSolution:
        """The centroid of ``qp``'s feasible polygon (a ``feasible`` claim), or ``infeasible`` for an empty one.

        Parameters
        ----------
        qp : QPData
            A problem with r = 2 and finite bounds (its objective is not used).
        """
        if qp.n - qp.m != 2:
            return BackendSolution(None, Status.FAILED, f"barycentric needs r = 2, got r = {qp.n - qp.m}")
        tensions = np.empty(qp.n)
        tension_unit = max(kernels.scales(qp.W, qp.w, qp.t_lo, qp.t_hi)[2], 1e-300)
        status, vertices, area = kernels.polygon_centroid(qp.qr, qp.w, qp.t_lo, qp.t_hi, tension_unit,
                                                          self.centroid == "area", tensions)
        info = {"vertices": int(vertices), "area": float(area)}
        if status == kernels.OPTIMAL:
            return BackendSolution(tensions, Status.FEASIBLE, f"{self.centroid} centroid of the feasible polygon "
                                                              f"({vertices} vertices, area {area:.4g} N^2)", info=info)
        if status == kernels.INFEASIBLE:
            return BackendSolution(None, Status.INFEASIBLE, "the feasible polygon is empty", info=info)
        return BackendSolution(None, Status.FAILED, "barycentric needs finite bounds", info=info)


def make_backend(variant: str | None, options: dict[str, Any], time_limit: float = 1.0) -> BarycentricMethod:
    """Registry hook: ``barycentric`` takes no variant; option ``centroid``.

    Parameters
    ----------
    variant : None
        No variants.
    options : dict
        ``{"centroid": "area" | "vertices"}``.
    time_limit : float
        Unused: a fixed amount of work.
    """
    check_options("barycentric", options, {"centroid": str})
    return BarycentricMethod(**options)
