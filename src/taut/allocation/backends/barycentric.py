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
answer is its centroid (:func:`polygon_centroid`,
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

import math

import numpy as np

from taut.allocation.backends.base import FixedWorkMethod, method_without_variants
from taut.allocation.kernels import FAILED, INFEASIBLE, NULL_COMPONENT_TOL, OPTIMAL, scales
from taut.allocation.qp_data import QPData
from taut.allocation.qr import null_basis, particular_solution
from taut.allocation.result import BackendSolution, Status
from taut.allocation.verify import tolerance_units
from taut.errors import BackendOptionError
from taut.jit import kernel

#: Vertices of the feasible polygon closer than this (relative to the tension scale) are one vertex.
VERTEX_RTOL = 1e-9

#: The centroids offered: the polygon's area centroid (Gouttefarde et al.) or its vertex mean (Mikelsons et al.).
CENTROIDS = ("area", "vertices")



@kernel("f2 f1 f1 f1 f b w1")
def polygon_centroid(qr: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, tension_unit: float,
                     by_area: bool, T: np.ndarray) -> tuple[int, int, float]:
    """The centroid of the feasible polygon of an r = 2 problem (Lamaury and Gouttefarde 2013; Gouttefarde et al. 2015).

    With ``T = T_bar + N lam`` (``N`` an orthonormal basis of ``ker W``, so
    ``lam`` is in N) each cable's bounds are two half-planes
    ``t_lo,i - T_bar,i <= N_i lam <= t_hi,i - T_bar,i``; the feasible set of
    ``lam`` is their intersection, a convex polygon (bounded: the bounds are
    finite).  Its vertices are the intersections of two bound lines of
    different cables that satisfy every other bound (to ``VERTEX_RTOL``
    times the tension scale), found by enumerating the ``C(2n, 2)`` pairs.
    The answer is the polygon's area centroid (``by_area``; Gouttefarde et
    al.'s barycentre) or the mean of its vertices (Mikelsons et al. 2008);
    a polygon that has collapsed to a segment or a point (zero area) gives
    the segment's midpoint or the point.  A cable with ``N_i = 0`` does not
    depend on ``lam``: within its bounds it constrains nothing, outside them
    the polygon is empty.

    Parameters
    ----------
    qr : (n + 2, m) array
        :func:`factorize` of W, n = m + 2.
    w : (m,) array
        Wrench.
    t_lo, t_hi : (n,) arrays
        Finite bounds, N.
    tension_unit : float
        The problem's tension scale, N (for the tolerances).
    by_area : bool
        Area centroid (True) or vertex mean.
    T : (n,) array
        Overwritten with the tensions at the centroid (``T_bar`` when the
        polygon is empty).

    Returns
    -------
    (status, vertices, area)
        ``OPTIMAL`` (a centroid) or ``INFEASIBLE`` (empty polygon), the
        number of distinct vertices and the polygon's area, N^2; ``FAILED``
        for an infinite bound (the polygon may be unbounded).
    """
    n = qr.shape[0] - 2
    for i in range(n):
        if not (math.isfinite(t_lo[i]) and math.isfinite(t_hi[i])):
            return FAILED, 0, math.inf
    slack = VERTEX_RTOL * tension_unit
    basis = np.empty((n, 2))
    null_basis(qr, basis)
    particular_solution(qr, w, T)
    # Half-planes a . lam <= b: two per cable that depends on lam.
    a = np.empty((2 * n, 2))
    b = np.empty(2 * n)
    owner = np.empty(2 * n, dtype=np.int64)
    rows = 0
    for i in range(n):
        if abs(basis[i, 0]) + abs(basis[i, 1]) <= NULL_COMPONENT_TOL:
            if T[i] < t_lo[i] - slack or T[i] > t_hi[i] + slack:
                return INFEASIBLE, 0, 0.0
            continue
        a[rows, 0], a[rows, 1], b[rows], owner[rows] = -basis[i, 0], -basis[i, 1], T[i] - t_lo[i], i
        a[rows + 1, 0], a[rows + 1, 1], b[rows + 1], owner[rows + 1] = basis[i, 0], basis[i, 1], t_hi[i] - T[i], i
        rows += 2
    vx = np.empty(rows * (rows - 1) // 2 + 1)
    vy = np.empty(rows * (rows - 1) // 2 + 1)
    count = 0
    for q1 in range(rows):
        for q2 in range(q1 + 1, rows):
            if owner[q1] == owner[q2]:
                continue
            det = a[q1, 0] * a[q2, 1] - a[q1, 1] * a[q2, 0]
            if abs(det) <= 1e-12:
                continue
            x = (b[q1] * a[q2, 1] - a[q1, 1] * b[q2]) / det
            y = (a[q1, 0] * b[q2] - b[q1] * a[q2, 0]) / det
            feasible = True
            for q in range(rows):
                if a[q, 0] * x + a[q, 1] * y > b[q] + slack:
                    feasible = False
                    break
            if not feasible:
                continue
            duplicate = False
            for k in range(count):
                if abs(vx[k] - x) <= slack and abs(vy[k] - y) <= slack:
                    duplicate = True
                    break
            if not duplicate:
                vx[count], vy[count] = x, y
                count += 1
    if count == 0:
        return INFEASIBLE, 0, 0.0
    mean_x, mean_y = 0.0, 0.0
    for k in range(count):
        mean_x += vx[k]
        mean_y += vy[k]
    mean_x /= count
    mean_y /= count
    angles = np.empty(count)
    for k in range(count):
        angles[k] = math.atan2(vy[k] - mean_y, vx[k] - mean_x)
    order = np.argsort(angles)
    area, cx, cy = 0.0, 0.0, 0.0
    for k in range(count):
        x0, y0 = vx[order[k]] - mean_x, vy[order[k]] - mean_y
        x1, y1 = vx[order[(k + 1) % count]] - mean_x, vy[order[(k + 1) % count]] - mean_y
        cross = x0 * y1 - x1 * y0
        area += cross
        cx += (x0 + x1) * cross
        cy += (y0 + y1) * cross
    area *= 0.5
    if by_area and abs(area) > slack * slack:
        lam_x, lam_y = mean_x + cx / (6.0 * area), mean_y + cy / (6.0 * area)
    elif count > 2 and abs(area) <= slack * slack:
        # Collinear vertices: the midpoint of the two farthest apart.
        best, k0, k1 = -1.0, 0, 0
        for k in range(count):
            for l in range(k + 1, count):
                d = (vx[k] - vx[l]) ** 2 + (vy[k] - vy[l]) ** 2
                if d > best:
                    best, k0, k1 = d, k, l
        lam_x, lam_y = 0.5 * (vx[k0] + vx[k1]), 0.5 * (vy[k0] + vy[k1])
    else:
        lam_x, lam_y = mean_x, mean_y
    for i in range(n):
        T[i] += basis[i, 0] * lam_x + basis[i, 1] * lam_y
    return OPTIMAL, count, abs(area)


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
        if qp.n - qp.m != 2:
            return BackendSolution(None, Status.FAILED, f"barycentric needs r = 2, got r = {qp.n - qp.m}")
        tensions = np.empty(qp.n)
        tension_unit = tolerance_units(*scales(qp.W, qp.w, qp.t_lo, qp.t_hi))[1]
        status, vertices, area = polygon_centroid(qp.qr, qp.w, qp.t_lo, qp.t_hi, tension_unit,
                                                          self.centroid == "area", tensions)
        info = {"vertices": int(vertices), "area": float(area)}
        if status == OPTIMAL:
            return BackendSolution(tensions, Status.FEASIBLE, f"{self.centroid} centroid of the feasible polygon "
                                                              f"({vertices} vertices, area {area:.4g} N^2)", info=info)
        if status == INFEASIBLE:
            return BackendSolution(None, Status.INFEASIBLE, "the feasible polygon is empty", info=info)
        return BackendSolution(None, Status.FAILED, "barycentric needs finite bounds", info=info)


#: The registry hook: ``barycentric`` takes no variant.
make_backend = method_without_variants("barycentric", BarycentricMethod, {"centroid": str})
