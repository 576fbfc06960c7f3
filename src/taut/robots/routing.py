"""Cable routes and what they give: lengths ``l(x)`` and the structure matrix ``W(x)``.

A cable starts at an anchor on the base frame A, passes over zero or more
frictionless pulley points on bodies and ends at a point on a body.  Its length
is the sum of its straight segment lengths.  With one tension ``T`` along the
whole cable, each segment pulls each of its two end bodies towards the other
end with force ``T u`` at the segment's end point, ``u`` the unit vector along
the segment; a pulley body therefore feels the sum of its two segments.

Every entry of ``W`` is assembled from those segment forces (force rows and the
moment about the body's centre of mass) -- the same numbers as the virtual-work
identity ``W = -(dl/dx)^T``, which the tests check by finite differences.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from taut.errors import RobotModelError
from taut.robots import planar_kernels
from taut.robots.cable_checks import first_coincident_pair
from taut.robots.layout import PlanarStateLayout
from taut.robots.planar_kernels import MIN_SEGMENT_LENGTH
from taut.typing import FloatArray, IntArray

#: The body index used for points fixed on the base frame A.
BASE = -1

#: Route points closer than this (m) count as the same point (as a spatial robot's anchors).
COINCIDENT_TOL = 1e-9


def _point(name: str, value: ArrayLike) -> FloatArray:
    array = np.asarray(value, dtype=float)
    if array.shape != (2,) or not np.all(np.isfinite(array)):
        raise RobotModelError(f"{name} must be a finite (y, z) pair in m, got {value!r}")
    return array


@dataclass(frozen=True)
class BodyPoint:
    """A point fixed on a body, given in the body's own frame (m).

    Parameters
    ----------
    body : str
        The body's name.
    point : tuple of float
        ``(y, z)`` in the body's frame, m.
    """

    body: str
    point: tuple[float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", tuple(_point(f"point on body {self.body!r}", self.point)))


@dataclass(frozen=True)
class CableRoute:
    """One cable: ``anchor`` on frame A -> ``pulleys`` (in order) -> ``end``.

    Parameters
    ----------
    name
        Cable name (unique within a robot).
    anchor
        ``(y, z)`` of the anchor in frame A, m (the winch exit point).
    end
        Where the cable is tied, on a body.
    pulleys
        Frictionless pulley points the cable passes over, from the anchor side.
    """

    name: str
    anchor: tuple[float, float]
    end: BodyPoint
    pulleys: tuple[BodyPoint, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        object.__setattr__(self, "anchor", tuple(_point(f"anchor of cable {self.name!r}", self.anchor)))
        object.__setattr__(self, "pulleys", tuple(self.pulleys))

    @property
    def points(self) -> tuple[BodyPoint, ...]:
        """The body points in route order: pulleys, then the end."""
        return self.pulleys + (self.end,)


def _refuse_a_cable_twice(routes: tuple[CableRoute, ...], bodies: list[int]) -> None:
    """Two routes over the same bodies with every point within :data:`COINCIDENT_TOL` are the same cable twice.

    ``bodies`` holds the body index of every route point, the routes' points one after the other.
    """
    groups: dict[tuple[int, ...], list[int]] = {}
    start = 0
    for c, route in enumerate(routes):
        count = len(route.points)
        groups.setdefault(tuple(bodies[start:start + count]), []).append(c)
        start += count
    for members in groups.values():
        points = np.array([[routes[c].anchor, *(node.point for node in routes[c].points)] for c in members])
        pair = first_coincident_pair(points, COINCIDENT_TOL)
        if pair is not None:
            first, second = (routes[members[k]].name for k in pair)
            raise RobotModelError(f"cables {first!r} and {second!r} have the same anchor and the same points on the "
                                  "same bodies: the same cable twice")


@dataclass(frozen=True)
class CompiledRouting:
    """Routes flattened into segment tables, evaluated by the kernels of :mod:`taut.robots.planar_kernels`.

    Segment ``j`` of the flattened list runs from node ``(tail_body[j],
    tail_point[j])`` to node ``(head_body[j], head_point[j])`` and belongs to
    cable ``cable[j]``; a body index of :data:`BASE` means frame A.  The ``2 k``
    segment ends (all tails, then all heads) are the rows of the kernels'
    tables, built once here:

    ``ends`` ``(2 k, 4)`` integers
        the indices in ``x`` of the end's body's ``y``, ``z``, ``psi`` (-1 on
        frame A; ``psi`` -1 on a point mass) and the cable of its segment;
    ``end_geometry`` ``(2 k, 4)``
        ``rho`` of the end on its body (zero on frame A) and its anchor on
        frame A (zero on a body), m.

    Parameters
    ----------
    layout : PlanarStateLayout
        The bodies and the coordinates of ``x``.
    cable_names : tuple of str
        One per cable.
    cable : ndarray of int
        ``(k,)`` the cable of each segment.
    tail_body, head_body : ndarray of int
        ``(k,)`` the body of each segment's tail and head (:data:`BASE`: frame A).
    tail_point, head_point : ndarray
        ``(k, 2)`` their points: in the body's frame, or the anchor on frame A, m.
    """

    layout: PlanarStateLayout
    cable_names: tuple[str, ...]
    cable: IntArray
    tail_body: IntArray
    tail_point: FloatArray
    head_body: IntArray
    head_point: FloatArray
    ends: IntArray = field(init=False, repr=False, compare=False)
    end_geometry: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        layout = self.layout
        body = np.concatenate([self.tail_body, self.head_body])
        point = np.concatenate([self.tail_point, self.head_point])
        on_body = body != BASE
        ends = np.full((body.size, 4), -1, dtype=np.int64)
        ends[:, 3] = np.concatenate([self.cable, self.cable])
        for e in np.flatnonzero(on_body):
            ends[e, :2] = layout.position_index[body[e]]
            angle = layout.angle_index[body[e]]
            if angle is not None:
                ends[e, 2] = angle
        end_geometry = np.concatenate([np.where(on_body[:, None], point, 0.0),
                                       np.where(on_body[:, None], 0.0, point)], axis=1)
        for name, value in (("ends", ends), ("end_geometry", end_geometry)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def build(cls, layout: PlanarStateLayout, routes: tuple[CableRoute, ...]) -> CompiledRouting:
        """Check the routes against the bodies and flatten them.

        Parameters
        ----------
        layout : PlanarStateLayout
            The bodies.
        routes : tuple of CableRoute
            One per cable.

        Returns
        -------
        CompiledRouting

        Raises
        ------
        RobotModelError
            No cable, cable names not unique, or a route names an unknown body.
        RobotModelError
            Two cables with the same route: the same bodies in the same order, every point within
            :data:`COINCIDENT_TOL` (the same cable twice).
        """
        names = [route.name for route in routes]
        if len(set(names)) != len(names):
            raise RobotModelError(f"cable names must be unique, got {names}")
        if not routes:
            raise RobotModelError("a robot needs at least one cable")
        cable, tail_body, tail_point, head_body, head_point = [], [], [], [], []
        for c, route in enumerate(routes):
            previous_body, previous_point = BASE, np.asarray(route.anchor)
            for node in route.points:
                try:
                    body = layout.body_index(node.body)
                except KeyError as error:
                    raise RobotModelError(f"cable {route.name!r}: {error.args[0]}") from None
                if not layout.rotates[body] and np.any(np.asarray(node.point) != 0.0):
                    raise RobotModelError(
                        f"cable {route.name!r}: body {node.body!r} is a point mass (no inertia), "
                        f"so its cable points must be (0, 0), got {node.point}"
                    )
                cable.append(c)
                tail_body.append(previous_body)
                tail_point.append(previous_point)
                head_body.append(body)
                head_point.append(np.asarray(node.point))
                previous_body, previous_point = body, np.asarray(node.point)
        _refuse_a_cable_twice(routes, head_body)
        return cls(
            layout=layout,
            cable_names=tuple(names),
            cable=np.array(cable, dtype=np.int64),
            tail_body=np.array(tail_body, dtype=np.int64),
            tail_point=np.array(tail_point, dtype=float),
            head_body=np.array(head_body, dtype=np.int64),
            head_point=np.array(head_point, dtype=float),
        )

    @property
    def n_cables(self) -> int:
        """Number of cables."""
        return len(self.cable_names)

    @property
    def n_segments(self) -> int:
        """Number of segments k over all cables."""
        return len(self.cable)

    def segment_geometry(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Segment lengths and directions, and where the segment ends sit on their bodies.

        ``x`` is ``(..., n_dof)``, already validated.  Returns ``(length, unit,
        end_offset)``: lengths ``(..., k)`` in m, unit vectors tail -> head
        ``(..., k, 2)`` and the offsets ``R(psi) rho`` of the ``2 k`` ends (tails,
        then heads) from their body centres ``(..., 2 k, 2)`` in m, zero for ends
        on frame A; all in frame A.

        Parameters
        ----------
        x : ndarray
            Validated poses ``(..., n_dof)``: m, rad, frame A.

        Raises
        ------
        RobotModelError
            If a segment is shorter than :data:`MIN_SEGMENT_LENGTH` at some pose
            (its direction, hence ``W``, is undefined there).
        """
        poses, k = x.shape[:-1], self.n_segments
        flat = x.reshape(-1, self.layout.n_dof)
        length, unit, end_offset = np.empty((flat.shape[0], k)), np.empty((flat.shape[0], k, 2)), \
            np.empty((flat.shape[0], 2 * k, 2))
        self.raise_for(planar_kernels.segment_geometry(flat, self.ends, self.end_geometry, length, unit, end_offset))
        return length.reshape(poses + (k,)), unit.reshape(poses + (k, 2)), end_offset.reshape(poses + (2 * k, 2))

    def segments(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """:meth:`segment_geometry` with the end offsets split: ``(length, unit, tail_offset, head_offset)``.

        ``tail_offset`` and ``head_offset`` are ``(..., k, 2)`` in m, frame A.

        Parameters
        ----------
        x : ndarray
            Validated poses ``(..., n_dof)``: m, rad, frame A.

        Returns
        -------
        length, unit, tail_offset, head_offset : ndarray
        """
        length, unit, end_offset = self.segment_geometry(x)
        k = self.n_segments
        return length, unit, end_offset[..., :k, :], end_offset[..., k:, :]

    def lengths(self, x: FloatArray) -> FloatArray:
        """Cable lengths ``(..., n_cables)`` in m (eqs. 6-7 for the paper's robot): sums of segment lengths.

        Parameters
        ----------
        x : ndarray
            As for :meth:`segments`.

        Returns
        -------
        ndarray
        """
        length = self.segment_geometry(x)[0]
        out = np.zeros(length.shape[:-1] + (self.n_cables,))
        for j, cable in enumerate(self.cable):
            out[..., cable] += length[..., j]
        return out

    def structure_matrix(self, x: FloatArray) -> FloatArray:
        """``W(x)``, shape ``(..., n_dof, n_cables)``: generalised force per unit tension.

        Column ``j`` holds, for every body the cable touches, the force (frame A,
        N/N) and the moment about the body's centre (N m/N) of a unit tension
        in cable ``j``.  Equals ``-(dl/dx)^T``.

        Parameters
        ----------
        x : ndarray
            Poses ``(..., n_dof)``: m, rad, frame A (a pose that is not finite is refused by the kernel).

        Returns
        -------
        ndarray

        Raises
        ------
        RobotModelError
            A pose holds NaN or inf, or a segment is too short at some pose.
        """
        poses, n = x.shape[:-1], self.layout.n_dof
        flat = x.reshape(-1, n)
        W = np.empty((flat.shape[0], n, self.n_cables))
        self.raise_for(planar_kernels.structure_matrices(flat, self.ends, self.end_geometry, W), x)
        return W.reshape(poses + (n, self.n_cables))

    def raise_for(self, code: int, x: FloatArray | None = None, name: str = "x") -> None:
        """The error of a kernel's status ``code`` (:mod:`taut.robots.planar_kernels`), naming the argument
        ``name`` (the pose ``x``) or the cable; nothing for :data:`~taut.robots.planar_kernels.OK`.

        Parameters
        ----------
        code : int
            A kernel's status.
        x : ndarray, optional
            The argument the code is about (shown in the message).
        name : str
            Its name.

        Raises
        ------
        RobotModelError
            For every other code.
        """
        if code == planar_kernels.OK:
            return
        if code >= planar_kernels.SHORT_SEGMENT:
            cable = self.cable_names[self.cable[code - planar_kernels.SHORT_SEGMENT]]
            raise RobotModelError(f"cable {cable!r}: a segment has zero length (< {MIN_SEGMENT_LENGTH} m) at "
                                  "this pose, its direction is undefined")
        raise RobotModelError(f"{name} contains NaN or inf: {x}")
