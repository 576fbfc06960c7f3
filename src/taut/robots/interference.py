"""Interference of a spatial robot's cables: distances between the straight cable segments and from each cable to
the platform's convex hull, vectorised over poses.

At a pose ``(p, R)`` cable ``i`` is the segment from its platform anchor
``p + R b_i`` to its frame anchor ``a_i``.  :func:`cable_distances` gives an
``n x n`` matrix (m): entry ``(i, j)``, ``i != j``, is the least distance
between the segments of cables ``i`` and ``j``; entry ``(i, i)`` the least
distance between cable ``i`` and the convex hull of the platform's points
other than its own anchor (``scipy.spatial.ConvexHull``, in the platform
frame).  Every cable touches the whole hull at its own anchor, so the hull
without that point is what it must keep away from: a cable that enters the
platform's body leaves it through a face that does not hold its anchor, and
that face belongs to the smaller hull, so the entry is 0 exactly when the cable
passes through the body (or grazes one of its faces).

Distances are exact, not sampled: between two segments, Ericson's clamped
closest points (*Real-Time Collision Detection*, 2005, sec. 5.1.9); between a
segment and a convex polytope, zero if the segment crosses one of its boundary
triangles or has an end inside, else the least of the segment's distances to
the polytope's edges and of its ends' distances to the faces whose triangle
holds their projection (the closest pair has one of these forms).  A platform
whose points are coplanar has a flat hull (a polygon), handled the same way
without an inside.  Two cables that share an anchor have distance 0 there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taut.typing import FloatArray

#: Poses per block (bounds the temporaries: poses x edges x 3 floats).
CHUNK = 4096

#: Platform points closer than this (m) to a cable's anchor belong to the anchor (left out of its hull).
SAME_POINT = 1e-9


def segment_distances(p0: FloatArray, p1: FloatArray, q0: FloatArray, q1: FloatArray) -> FloatArray:
    """Least distances between segments ``[p0, p1]`` and ``[q0, q1]`` (broadcast, ``(..., 3)``), m.

    Ericson's closest points of two segments: the unconstrained minimiser of
    ``|p(s) - q(t)|^2`` clamped to ``[0, 1]`` in ``s``, then ``t`` recomputed and
    clamped, then ``s`` again; parallel segments take ``s = 0``.

    Parameters
    ----------
    p0, p1, q0, q1 : ndarray
        ``(..., 3)`` end points, m (segments of positive length).

    Returns
    -------
    ndarray
        ``(...)`` m.
    """
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = np.einsum("...k,...k->...", d1, d1)
    e = np.einsum("...k,...k->...", d2, d2)
    f = np.einsum("...k,...k->...", d2, r)
    c = np.einsum("...k,...k->...", d1, r)
    b = np.einsum("...k,...k->...", d1, d2)
    denominator = a * e - b * b
    parallel = denominator <= 1e-14 * a * e
    s = np.where(parallel, 0.0, np.clip((b * f - c * e) / np.where(parallel, 1.0, denominator), 0.0, 1.0))
    t = (b * s + f) / e
    s = np.where(t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    gap = p0 + s[..., None] * d1 - q0 - t[..., None] * d2
    return np.sqrt(np.einsum("...k,...k->...", gap, gap))


@dataclass(frozen=True)
class Polytope:
    """A convex polytope (or a flat convex polygon) as boundary triangles and edges, platform frame.

    Parameters
    ----------
    triangles : (F, 3, 3) array
        Boundary triangles (vertices), m.
    normals : (F, 3) array
        Their unit normals (outward for a solid).
    offsets : (F,) array
        ``normal . x + offset = 0`` on each triangle's plane.
    edges : (E, 2, 3) array
        The triangles' edges, m.
    solid : bool
        Whether the polytope has an inside (False: flat).
    """

    triangles: FloatArray
    normals: FloatArray
    offsets: FloatArray
    edges: FloatArray
    solid: bool

    @classmethod
    def hull(cls, points: FloatArray) -> Polytope:
        """The convex hull of ``points`` (K, 3), K >= 3 not all on a line.

        Parameters
        ----------
        points : ndarray
            (K, 3), m.

        Returns
        -------
        Polytope
        """
        from scipy.spatial import ConvexHull

        centre = points.mean(axis=0)
        _, spread, axes = np.linalg.svd(points - centre)
        solid = len(points) >= 4 and spread[2] > SAME_POINT * max(1.0, spread[0])
        if solid:
            hull = ConvexHull(points)
            simplices = hull.simplices
            normals, offsets = hull.equations[:, :3], hull.equations[:, 3]
        else:
            # a flat polygon: its 2-D hull in its plane, fanned into triangles
            ring = ConvexHull((points - centre) @ axes[:2].T).vertices
            simplices = np.stack([np.full(len(ring) - 2, ring[0]), ring[1:-1], ring[2:]], axis=1)
            normals = np.broadcast_to(axes[2], (len(simplices), 3)).copy()
            offsets = np.full(len(simplices), -float(axes[2] @ centre))
        pairs = np.sort(np.concatenate([simplices[:, [0, 1]], simplices[:, [1, 2]], simplices[:, [0, 2]]]), axis=1)
        edges = points[np.unique(pairs, axis=0)]        # each edge once, by its vertices' indices
        return cls(points[simplices], normals, offsets, edges, bool(solid))

    def _inside_triangle(self, points: FloatArray, per_face: bool = False) -> FloatArray:
        """Whether each point's projection on each triangle's plane lies in the triangle, ``(..., F)``;
        ``per_face``: ``points`` is ``(..., F, 3)``, one point per triangle."""
        v0, v1, v2 = (self.triangles[:, k] for k in range(3))
        e0, e1 = v1 - v0, v2 - v0
        rel = (points if per_face else points[..., None, :]) - v0
        d00, d01, d11 = (np.einsum("fk,fk->f", u, v) for u, v in ((e0, e0), (e0, e1), (e1, e1)))
        d20, d21 = np.einsum("...fk,fk->...f", rel, e0), np.einsum("...fk,fk->...f", rel, e1)
        det = d00 * d11 - d01 * d01
        beta = (d11 * d20 - d01 * d21) / det
        gamma = (d00 * d21 - d01 * d20) / det
        tol = 1e-12
        return (beta >= -tol) & (gamma >= -tol) & (beta + gamma <= 1.0 + tol)

    def segment_distance(self, start: FloatArray, end: FloatArray) -> FloatArray:
        """Least distances between the segments ``[start, end]`` (``(..., 3)``) and the polytope, m (module docstring).

        Parameters
        ----------
        start, end : ndarray
            ``(..., 3)`` end points in the polytope's frame, m.

        Returns
        -------
        ndarray
            ``(...)`` m; 0 where a segment meets the polytope.
        """
        start, end = np.broadcast_arrays(start, end)
        side_start = start @ self.normals.T + self.offsets
        side_end = end @ self.normals.T + self.offsets
        crossing = (side_start * side_end <= 0.0) & (side_start != side_end)
        fraction = side_start / np.where(side_start != side_end, side_start - side_end, 1.0)
        point = start[..., None, :] + fraction[..., None] * (end - start)[..., None, :]
        hits = crossing & self._inside_triangle(point, per_face=True)
        meets = hits.any(axis=-1)
        if self.solid:
            meets |= (side_start <= 0.0).all(axis=-1) | (side_end <= 0.0).all(axis=-1)
        to_edges = segment_distances(start[..., None, :], end[..., None, :], self.edges[:, 0], self.edges[:, 1])
        best = to_edges.min(axis=-1)
        for side, point_end in ((side_start, start), (side_end, end)):
            faces = np.where(self._inside_triangle(point_end), np.abs(side), np.inf)
            best = np.minimum(best, faces.min(axis=-1))
        return np.where(meets, 0.0, best)


def platform_polytopes(platform_points: FloatArray, anchors: FloatArray) -> list[Polytope | None]:
    """For each cable, the hull of the platform's points other than its anchor (None: fewer than 3 points left,
    or all on a line: no body to keep away from).

    Parameters
    ----------
    platform_points : ndarray
        (K, 3) points of the platform's body, platform frame, m.
    anchors : ndarray
        (n, 3) the cables' platform anchors, platform frame, m.

    Returns
    -------
    list
    """
    result: list[Polytope | None] = []
    for anchor in anchors:
        others = platform_points[np.linalg.norm(platform_points - anchor, axis=1) > SAME_POINT]
        rank_ok = len(others) >= 3 and np.linalg.svd(others - others.mean(axis=0), compute_uv=False)[1] > SAME_POINT
        result.append(Polytope.hull(others) if rank_ok else None)
    return result


def cable_distances(frame_anchors: FloatArray, platform_anchors: FloatArray, positions: FloatArray,
                    rotations: FloatArray, platform_points: FloatArray | None = None) -> FloatArray:
    """The ``n x n`` distance matrix of the module docstring at each pose, m.

    Parameters
    ----------
    frame_anchors : ndarray
        (n, 3) ``a_i``, base frame, m.
    platform_anchors : ndarray
        (n, 3) ``b_i``, platform frame, m.
    positions : ndarray
        (N, 3) ``p``, m.
    rotations : ndarray
        (N, 3, 3) ``R``, base <- platform.
    platform_points : ndarray, optional
        (K, 3) points whose hull is the platform's body, platform frame (default: the platform anchors).

    Returns
    -------
    ndarray
        (N, n, n), symmetric; the diagonal holds the cable-platform distances (inf where there is no hull).
    """
    n = len(frame_anchors)
    polytopes = platform_polytopes(platform_anchors if platform_points is None else platform_points,
                                   platform_anchors)
    out = np.empty((len(positions), n, n))
    upper = np.triu_indices(n, 1)
    for start in range(0, len(positions), CHUNK):
        block = slice(start, start + CHUNK)
        p, R = positions[block], rotations[block]
        ends = np.einsum("kij,nj->kni", R, platform_anchors) + p[:, None, :]
        pairs = segment_distances(ends[:, upper[0]], np.broadcast_to(frame_anchors[upper[0]], ends[:, upper[0]].shape),
                                  ends[:, upper[1]], np.broadcast_to(frame_anchors[upper[1]], ends[:, upper[1]].shape))
        out[block][:, upper[0], upper[1]] = pairs
        out[block][:, upper[1], upper[0]] = pairs
        # each cable in the platform frame: from its anchor b_i to R^T (a_i - p)
        far = np.einsum("kij,kni->knj", R, frame_anchors[None] - p[:, None, :])
        for i, polytope in enumerate(polytopes):
            out[block][:, i, i] = np.inf if polytope is None else polytope.segment_distance(platform_anchors[i],
                                                                                           far[:, i])
    return out
