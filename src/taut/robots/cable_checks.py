"""Checks over a robot's whole set of cables, the same for planar and spatial robots: how many, none twice,
and each one's tension limits.

Two cables are the same cable twice when every point that defines them (a spatial cable's frame and platform
anchors; a planar cable's anchor, pulleys and end on the same bodies) coincides within a tolerance.  The check
is a k-d tree query (scipy.spatial.cKDTree): the pairs within the tolerance in the largest coordinate
difference, then each point's distance, so n cables cost O(n log n), not the n (n - 1) / 2 comparisons of every
pair (4000 cables: 8 million pairs).

A robot file holds at most :data:`MAX_CABLES` cables: far beyond any built robot (the largest have 8-12), it
bounds what reading a file can cost, and the structure matrix, allocation and workspace methods are not made for
more.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from taut.errors import RobotModelError
from taut.typing import FloatArray

#: Most cables a robot file (TOML or CASPR) may describe.
MAX_CABLES = 10_000


def check_cable_count(source: str, count: int) -> None:
    """Refuse a robot file with more than :data:`MAX_CABLES` cables.

    Parameters
    ----------
    source : str
        The file (or document) for the message.
    count : int
        Its number of cables.

    Raises
    ------
    RobotModelError
        Naming the file, the count and the limit.
    """
    if count > MAX_CABLES:
        raise RobotModelError(f"{source}: cables: {count} cables, more than the {MAX_CABLES} a robot file may have")


def first_coincident_pair(points: ArrayLike, tol: float) -> tuple[int, int] | None:
    """The first pair ``(i, j)``, ``i < j``, of rows whose points all coincide within ``tol``.

    Parameters
    ----------
    points : (n, k, d) array
        Row ``i`` holds the ``k`` points (``d`` coordinates each) that define cable ``i``, m.
    tol : float
        Largest distance at which two points are the same point, m.

    Returns
    -------
    tuple of int or None
        The smallest ``i``, then the smallest ``j``, with ``|points[i, p] - points[j, p]| <= tol`` for every
        ``p``; None when no two rows coincide.
    """
    array = np.asarray(points, dtype=float)
    n = array.shape[0]
    if n < 2:
        return None
    # Within tol in every point implies within tol in every coordinate: the tree's max-norm pairs are a superset.
    candidates = cKDTree(array.reshape(n, -1)).query_pairs(tol, p=np.inf, output_type="ndarray")
    if not len(candidates):
        return None
    distance = np.linalg.norm(array[candidates[:, 0]] - array[candidates[:, 1]], axis=2)
    same = candidates[np.all(distance <= tol, axis=1)]
    if not len(same):
        return None
    first = np.lexsort((same[:, 1], same[:, 0]))[0]
    return int(same[first, 0]), int(same[first, 1])


def tension_limits(t_min: ArrayLike, t_max: ArrayLike, cable_names: Sequence[str],
                   error: type[ValueError] = RobotModelError) -> tuple[FloatArray, FloatArray]:
    """Per-cable limits (N) from scalars or sequences: ``0 <= t_min <= t_max``, ``t_min`` finite, ``t_max``
    may be inf.

    Parameters
    ----------
    t_min, t_max : array_like
        A scalar for every cable or one value per cable, N.
    cable_names : sequence of str
        For the length and for messages.
    error : type
        The exception class to raise.

    Returns
    -------
    t_min, t_max : ndarray
        (n,) each, N.

    Raises
    ------
    error
        (``RobotModelError`` by default) naming ``t_min``/``t_max`` and the cable.
    """
    n = len(cable_names)
    limits = []
    for name, value in (("t_min", t_min), ("t_max", t_max)):
        try:
            array = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
        except (TypeError, ValueError):
            raise error(f"{name} must be a number or {n} numbers in N, got {value!r}") from None
        bad = np.flatnonzero(np.isnan(array) | (np.isinf(array) if name == "t_min" else False))
        if bad.size:
            raise error(f"{name} contains NaN{' or inf' if name == 't_min' else ''} (cable {cable_names[bad[0]]!r})")
        limits.append(array)
    lo, hi = limits
    if np.any(lo < 0.0):
        k = int(np.flatnonzero(lo < 0.0)[0])
        raise error(f"t_min must be >= 0 N (cables only pull), got {lo[k]} for cable {cable_names[k]!r}")
    inverted = np.flatnonzero(lo > hi)
    if inverted.size:
        k = int(inverted[0])
        raise error(f"t_min > t_max for cable {cable_names[k]!r}: {lo[k]} > {hi[k]} N")
    return lo, hi
