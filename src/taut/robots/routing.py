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

from taut.robots.layout import FloatArray, PlanarStateLayout, cross2, rotate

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
    """A point fixed on a body, given in the body's own frame (m)."""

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
    """Routes flattened into segment arrays for vectorised evaluation.

    Segment ``k`` of the flattened list runs from node ``(tail_body[k],
    tail_point[k])`` to node ``(head_body[k], head_point[k])`` and belongs to
    cable ``cable[k]``; a body index of :data:`BASE` means frame A.
    """

    layout: PlanarStateLayout
    cable_names: tuple[str, ...]
    cable: NDArray[np.int64]
    tail_body: NDArray[np.int64]
    tail_point: FloatArray
    head_body: NDArray[np.int64]
    head_point: FloatArray

    @classmethod
    def build(cls, layout: PlanarStateLayout, routes: tuple[CableRoute, ...]) -> "CompiledRouting":
        """Check the routes against the bodies and flatten them."""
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
        return len(self.cable_names)

    def node_positions(self, x: FloatArray, body: NDArray[np.int64], point: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Positions in frame A of segment nodes and their offsets from the body centres.

        Returns ``(position, offset)``, each ``(..., n_segments, 2)`` in m; the
        offset ``R(psi) rho`` is zero for nodes on frame A.
        """
        centres = self.layout.positions(x)
        angles = self.layout.angles(x)
        on_body = body != BASE
        index = np.where(on_body, body, 0)
        offset = rotate(angles[..., index], point) * on_body[:, None]
        position = np.where(on_body[:, None], centres[..., index, :] + offset, point)
        return position, offset

    def segments(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Segment geometry at poses ``x`` (``(..., n_dof)``, already validated).

        Returns ``(length, unit, tail_offset, head_offset)``: lengths ``(..., k)``
        in m, unit vectors tail -> head ``(..., k, 2)`` and the node offsets from
        their body centres ``(..., k, 2)``, all in frame A.

        Raises
        ------
        ValueError
            If a segment is shorter than :data:`MIN_SEGMENT_LENGTH` at some pose
            (its direction, hence ``W``, is undefined there).
        """
        tail, tail_offset = self.node_positions(x, self.tail_body, self.tail_point)
        head, head_offset = self.node_positions(x, self.head_body, self.head_point)
        delta = head - tail
        length = np.hypot(delta[..., 0], delta[..., 1])
        if np.any(length < MIN_SEGMENT_LENGTH):
            k = int(np.argwhere(length < MIN_SEGMENT_LENGTH)[0][-1])
            raise ValueError(
                f"cable {self.cable_names[self.cable[k]]!r}: a segment has zero length "
                f"(< {MIN_SEGMENT_LENGTH} m) at this pose, its direction is undefined"
            )
        return length, delta / length[..., None], tail_offset, head_offset

    def lengths(self, x: FloatArray) -> FloatArray:
        """Cable lengths ``(..., n_cables)`` in m (eqs. 6-7 for the paper's robot)."""
        length = self.segments(x)[0]
        out = np.zeros(x.shape[:-1] + (self.n_cables,))
        for k, c in enumerate(self.cable):
            out[..., c] += length[..., k]
        return out

    def structure_matrix(self, x: FloatArray) -> FloatArray:
        """``W(x)``, shape ``(..., n_dof, n_cables)``: generalised force per unit tension.

        Column ``j`` holds, for every body the cable touches, the force (frame A,
        N/N) and the moment about the body's centre (N m/N) of a unit tension
        in cable ``j``.  Equals ``-(dl/dx)^T``.
        """
        _, unit, tail_offset, head_offset = self.segments(x)
        out = np.zeros(x.shape[:-1] + (self.layout.n_dof, self.n_cables))
        positions = self.layout.position_index
        angles = self.layout.angle_index
        for k, c in enumerate(self.cable):
            # The tail is pulled along +u (towards the head), the head along -u.
            for body, force_sign, offset in (
                (self.tail_body[k], 1.0, tail_offset[..., k, :]),
                (self.head_body[k], -1.0, head_offset[..., k, :]),
            ):
                if body == BASE:
                    continue
                force = force_sign * unit[..., k, :]
                out[..., positions[body, 0], c] += force[..., 0]
                out[..., positions[body, 1], c] += force[..., 1]
                if angles[body] is not None:
                    out[..., angles[body], c] += cross2(offset, force)
        return out
