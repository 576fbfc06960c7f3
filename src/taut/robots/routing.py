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
from numpy.typing import ArrayLike, NDArray

from taut.robots.layout import FloatArray, PlanarStateLayout, cross2, perp

#: Segments shorter than this (m) have no defined direction; evaluation refuses them.
MIN_SEGMENT_LENGTH = 1e-9

#: The body index used for points fixed on the base frame A.
BASE = -1


def _point(name: str, value: ArrayLike) -> FloatArray:
    array = np.asarray(value, dtype=float)
    if array.shape != (2,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be a finite (y, z) pair in m, got {value!r}")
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


@dataclass(frozen=True)
class CompiledRouting:
    """Routes flattened into segment arrays, evaluated for all segments at once.

    Segment ``k`` of the flattened list runs from node ``(tail_body[k],
    tail_point[k])`` to node ``(head_body[k], head_point[k])`` and belongs to
    cable ``cable[k]``; a body index of :data:`BASE` means frame A.

    The ``2 k`` segment ends (all tails, then all heads) are evaluated together:
    an end at ``rho`` on body ``b`` sits at ``p_b + R(psi_b) rho`` in frame A, an
    end on frame A at its anchor.  Everything that depends only on the routes
    is precomputed here as constant arrays, so one evaluation is a handful of
    numpy operations whatever the number of cables and pulleys:

    ``end_centre`` ``(n_dof, 2 k * 2)``
        picks the body centre ``p_b`` of each end out of ``x`` (zero for frame A),
        ``x @ end_centre`` flattened over ``(end, axis)``;
    ``end_anchor`` ``(2 k, 2)``
        the anchor of each end on frame A (zero for ends on bodies);
    ``end_point``, ``end_point_perp``, ``end_angle``
        ``rho`` of each end, ``S rho`` and the index in ``x`` of its body's
        ``psi`` (any index where ``rho = 0``: frame A and point masses, whose
        offset is zero);
    ``force_map`` ``(k * 2, n_dof * n_cables)`` and ``moment_map`` ``(2 k, n_dof * n_cables)``
        where a unit pull along a segment's direction ``u`` lands in ``W``
        (flattened): the force ``u`` on its tail's body and ``-u`` on its head's
        (+1 and -1 on their ``y, z`` rows), and the moment ``rho_e x u`` of each
        end ``e`` about its body's centre (+1 for tails, -1 for heads, on the
        ``psi`` row);
    ``segment_cable`` ``(k, n_cables)``
        which cable each segment belongs to (0 or 1), for the length sums.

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
    cable: NDArray[np.int64]
    tail_body: NDArray[np.int64]
    tail_point: FloatArray
    head_body: NDArray[np.int64]
    head_point: FloatArray
    end_centre: FloatArray = field(init=False, repr=False, compare=False)
    end_anchor: FloatArray = field(init=False, repr=False, compare=False)
    end_point: FloatArray = field(init=False, repr=False, compare=False)
    end_point_perp: FloatArray = field(init=False, repr=False, compare=False)
    end_angle: NDArray[np.int64] = field(init=False, repr=False, compare=False)
    force_map: FloatArray = field(init=False, repr=False, compare=False)
    moment_map: FloatArray = field(init=False, repr=False, compare=False)
    segment_cable: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        layout = self.layout
        n_segments, n_dof, n_cables = len(self.cable), layout.n_dof, len(self.cable_names)
        body = np.concatenate([self.tail_body, self.head_body])
        point = np.concatenate([self.tail_point, self.head_point])
        n_ends = 2 * n_segments
        on_body = body != BASE
        end_point = np.where(on_body[:, None], point, 0.0)
        end_centre = np.zeros((n_dof, n_ends, 2))
        end_angle = np.zeros(n_ends, dtype=np.int64)
        force_map = np.zeros((n_segments, 2, n_dof, n_cables))
        moment_map = np.zeros((n_ends, n_dof, n_cables))
        for e in np.flatnonzero(on_body):
            # The tail is pulled along +u (towards the head), the head along -u.
            b, k, sign = body[e], e % n_segments, 1.0 if e < n_segments else -1.0
            c = self.cable[k]
            for axis, dof in enumerate(layout.position_index[b]):
                end_centre[dof, e, axis] = 1.0
                force_map[k, axis, dof, c] += sign
            if layout.angle_index[b] is not None:
                end_angle[e] = layout.angle_index[b]
                moment_map[e, layout.angle_index[b], c] = sign
        segment_cable = np.zeros((n_segments, n_cables))
        segment_cable[np.arange(n_segments), self.cable] = 1.0
        for name, value in (
            ("end_centre", end_centre.reshape(n_dof, n_ends * 2)),
            ("end_anchor", np.where(on_body[:, None], 0.0, point)),
            ("end_point", end_point),
            ("end_point_perp", perp(end_point)),
            ("end_angle", end_angle),
            ("force_map", force_map.reshape(n_segments * 2, n_dof * n_cables)),
            ("moment_map", moment_map.reshape(n_ends, n_dof * n_cables)),
            ("segment_cable", segment_cable),
        ):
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
        ValueError
            No cable, cable names not unique, or a route names an unknown body.
        """
        names = [route.name for route in routes]
        if len(set(names)) != len(names):
            raise ValueError(f"cable names must be unique, got {names}")
        if not routes:
            raise ValueError("a robot needs at least one cable")
        cable, tail_body, tail_point, head_body, head_point = [], [], [], [], []
        for c, route in enumerate(routes):
            previous_body, previous_point = BASE, np.asarray(route.anchor)
            for node in route.points:
                try:
                    body = layout.body_index(node.body)
                except KeyError as error:
                    raise ValueError(f"cable {route.name!r}: {error.args[0]}") from None
                if not layout.rotates[body] and np.any(np.asarray(node.point) != 0.0):
                    raise ValueError(
                        f"cable {route.name!r}: body {node.body!r} is a point mass (no inertia), "
                        f"so its cable points must be (0, 0), got {node.point}"
                    )
                cable.append(c)
                tail_body.append(previous_body)
                tail_point.append(previous_point)
                head_body.append(body)
                head_point.append(np.asarray(node.point))
                previous_body, previous_point = body, np.asarray(node.point)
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
        ValueError
            If a segment is shorter than :data:`MIN_SEGMENT_LENGTH` at some pose
            (its direction, hence ``W``, is undefined there).
        """
        # R(psi) rho = cos(psi) rho + sin(psi) S rho
        angle = x[..., self.end_angle, None]
        end_offset = np.cos(angle) * self.end_point + np.sin(angle) * self.end_point_perp
        centre = (x @ self.end_centre).reshape(end_offset.shape)
        position = centre + self.end_anchor + end_offset
        k = self.n_segments
        delta = position[..., k:, :] - position[..., :k, :]
        length = np.hypot(delta[..., 0], delta[..., 1])
        if (length < MIN_SEGMENT_LENGTH).any():
            first = int(np.argwhere(length < MIN_SEGMENT_LENGTH)[0][-1])
            raise ValueError(
                f"cable {self.cable_names[self.cable[first]]!r}: a segment has zero length "
                f"(< {MIN_SEGMENT_LENGTH} m) at this pose, its direction is undefined"
            )
        return length, delta / length[..., None], end_offset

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
        """Cable lengths ``(..., n_cables)`` in m (eqs. 6-7 for the paper's robot).

        Parameters
        ----------
        x : ndarray
            Validated poses ``(..., n_dof)``: m, rad, frame A.

        Returns
        -------
        ndarray
        """
        return self.segment_geometry(x)[0] @ self.segment_cable

    def structure_matrix(self, x: FloatArray) -> FloatArray:
        """``W(x)``, shape ``(..., n_dof, n_cables)``: generalised force per unit tension.

        Column ``j`` holds, for every body the cable touches, the force (frame A,
        N/N) and the moment about the body's centre (N m/N) of a unit tension
        in cable ``j``.  Equals ``-(dl/dx)^T``.

        Parameters
        ----------
        x : ndarray
            Validated poses ``(..., n_dof)``: m, rad, frame A.

        Returns
        -------
        ndarray
        """
        _, unit, end_offset = self.segment_geometry(x)
        k, poses = self.n_segments, x.shape[:-1]
        # rho_e x u of every end (tails, then heads): arms (..., 2, k, 2) against u (..., 1, k, 2)
        moment = cross2(end_offset.reshape(poses + (2, k, 2)), unit[..., None, :, :]).reshape(poses + (2 * k,))
        flat = unit.reshape(poses + (2 * k,)) @ self.force_map + moment @ self.moment_map
        return flat.reshape(poses + (self.layout.n_dof, self.n_cables))
