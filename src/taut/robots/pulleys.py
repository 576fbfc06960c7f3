"""Swivel pulleys at a spatial robot's cable exits: the cable's length with its wrap, and its real exit point.

The model is WireX's (A. Pott, ``CKinematics::doInverseKinematicsPulleyEx``) and
CASPR's ``base_rotating_pulley``; docs/kinematics.md draws it.  Cable ``i``
arrives at its **entry point** ``a_i`` (the robot's ``frame_anchors``, base
frame) travelling along the unit **swivel axis** ``e_i``, touches there a pulley
of radius ``r_i`` whose plane contains the axis and turns about it (the swivel)
so that it also contains the platform anchor ``B_i = p + R b_i``.  In that plane,
with ``rho`` the distance of ``B`` from the axis and ``z`` its height along it::

    e_rho = (B - a - z e) / rho,   z = e . (B - a)       radial direction towards B
    M = a + r e_rho                                      the pulley's centre
    l_f = sqrt((rho - r)^2 + z^2 - r^2)                  the free (straight) part, tangent at C
    beta = atan2(rho - r, z) + atan2(r, l_f)             the wrap angle (+ 2 pi when z < 0 and beta < 0)
    C = a + r (1 - cos beta) e_rho + r sin beta e        where the cable leaves the pulley
    l = r beta + l_f                                     the cable's length from the entry point

The wrap starts at ``a`` (where the axis is tangent to the pulley) and turns
from ``e`` towards ``e_rho``.  With ``r = 0`` every line is the straight
model (``C = a``, ``l = |a - B|``).  The length's gradient with respect to ``B`` is
``-(C - B) / l_f``: the arc and the tangent move together (the tangent point
is a stationary point of the path), so the structure matrix keeps its form
``[u; (R b) x u]`` with ``u`` the unit vector from ``B`` to the exit point ``C``,
and ``W = -(dl/dxi)^T`` still holds (the tests check it by finite differences).

The geometry is defined when ``B`` is off the swivel axis (``rho > 0``: the
swivel angle is undefined on it) and outside the pulley (``|B - M| > r``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from taut.errors import RobotModelError
from taut.jit import kernel
from taut.typing import FloatArray

#: A platform anchor closer than this (m) to its pulley's swivel axis has no swivel angle.
MIN_AXIS_DISTANCE = 1e-9

#: What :func:`wrap_cable` returns: the geometry is defined, the anchor is on the axis, inside the pulley.
OK, ON_AXIS, INSIDE = 0, 1, 2

#: Entries of :func:`wrap_cable`'s ``out``: exit offset ``C - B`` (3), free length, wrap angle, ``e_rho`` (3), rho.
WRAP_SIZE = 9


@kernel("f1 f1 f w1")
def wrap_cable(offset: FloatArray, axis: FloatArray, radius: float, out: FloatArray) -> int:
    """One cable over its swivel pulley (module docstring): the exit point, free length and wrap angle.

    Parameters
    ----------
    offset : ndarray
        (3,) ``a - B``, from the platform anchor to the entry point, m (base frame).
    axis : ndarray
        (3,) the unit swivel axis ``e``.
    radius : float
        ``r``, m (> 0).
    out : ndarray
        (9,) written: ``C - B`` (m), the free length ``l_f`` (m), the wrap angle ``beta`` (rad), the
        radial unit vector ``e_rho`` and the anchor's distance ``rho`` from the axis (m).

    Returns
    -------
    int
        :data:`OK`, :data:`ON_AXIS` or :data:`INSIDE` (then ``out`` is not written).
    """
    height = -(offset[0] * axis[0] + offset[1] * axis[1] + offset[2] * axis[2])
    rx = -offset[0] - height * axis[0]
    ry = -offset[1] - height * axis[1]
    rz = -offset[2] - height * axis[2]
    rho = math.sqrt(rx * rx + ry * ry + rz * rz)
    if rho <= MIN_AXIS_DISTANCE:
        return ON_AXIS
    free_squared = rho * rho - 2.0 * rho * radius + height * height
    if free_squared <= 0.0:
        return INSIDE
    free = math.sqrt(free_squared)
    angle = math.atan2(rho - radius, height) + math.atan2(radius, free)
    if angle < 0.0 and height < 0.0:
        angle += 2.0 * math.pi
    along_radial = radius * (1.0 - math.cos(angle)) / rho
    along_axis = radius * math.sin(angle)
    out[0] = offset[0] + along_radial * rx + along_axis * axis[0]
    out[1] = offset[1] + along_radial * ry + along_axis * axis[1]
    out[2] = offset[2] + along_radial * rz + along_axis * axis[2]
    out[3] = free
    out[4] = angle
    out[5] = rx / rho
    out[6] = ry / rho
    out[7] = rz / rho
    out[8] = rho
    return OK


@kernel("f3 f2 f1 w3 w2 w2 w3 w2")
def wrap_cables(offsets: FloatArray, axes: FloatArray, radii: FloatArray, exits: FloatArray, free: FloatArray,
                wrapped: FloatArray, radial: FloatArray, distance: FloatArray) -> int:
    """:func:`wrap_cable` for every cable of K poses; a cable of radius 0 runs straight.

    Parameters
    ----------
    offsets : ndarray
        (K, 3, n) ``a_i - B_i``, m (base frame).
    axes : ndarray
        (n, 3) unit swivel axes.
    radii : ndarray
        (n,) m, 0 for a cable without a pulley.
    exits : ndarray
        (K, 3, n) written: ``C_i - B_i``, m.
    free : ndarray
        (K, n) written: ``l_f``, m.
    wrapped : ndarray
        (K, n) written: the length on the pulley ``r beta``, m.
    radial : ndarray
        (K, 3, n) written: ``e_rho`` (zero for a straight cable).
    distance : ndarray
        (K, n) written: ``rho``, m (zero for a straight cable).

    Returns
    -------
    int
        -1 when every cable's geometry is defined, else ``k n + i`` of the first one that is not.
    """
    n = radii.shape[0]
    scratch = np.empty(WRAP_SIZE)
    for k in range(offsets.shape[0]):
        for i in range(n):
            if radii[i] == 0.0:
                x, y, z = offsets[k, 0, i], offsets[k, 1, i], offsets[k, 2, i]
                exits[k, 0, i], exits[k, 1, i], exits[k, 2, i] = x, y, z
                free[k, i] = math.sqrt(x * x + y * y + z * z)
                wrapped[k, i] = 0.0
                radial[k, 0, i] = radial[k, 1, i] = radial[k, 2, i] = 0.0
                distance[k, i] = 0.0
                continue
            if wrap_cable(offsets[k, :, i], axes[i], radii[i], scratch) != OK:
                return k * n + i
            exits[k, 0, i], exits[k, 1, i], exits[k, 2, i] = scratch[0], scratch[1], scratch[2]
            free[k, i] = scratch[3]
            wrapped[k, i] = radii[i] * scratch[4]
            radial[k, 0, i], radial[k, 1, i], radial[k, 2, i] = scratch[5], scratch[6], scratch[7]
            distance[k, i] = scratch[8]
    return -1


@dataclass(frozen=True)
class CableExits:
    """The cables of K poses as they leave their exits (:meth:`SwivelPulleys.route`).

    Parameters
    ----------
    exits : ndarray
        (K, 3, n) from each platform anchor to its cable's exit point ``C`` (the entry point ``a`` for a
        straight cable), m, base frame.
    free : ndarray
        (K, n) the free (straight) lengths ``|C - B|``, m.
    lengths : ndarray
        (K, n) the cables' lengths, free part plus wrap, m.
    radial : ndarray or None
        (K, 3, n) ``e_rho`` of each pulley (zero for a straight cable); None for a robot without pulleys.
    distance : ndarray or None
        (K, n) each platform anchor's distance ``rho`` from its swivel axis, m (zero for a straight cable);
        None for a robot without pulleys.
    """

    exits: FloatArray
    free: FloatArray
    lengths: FloatArray
    radial: FloatArray | None = None
    distance: FloatArray | None = None


@dataclass(frozen=True, init=False)
class SwivelPulleys:
    """One optional swivel pulley per cable of a spatial robot (module docstring).

    Parameters
    ----------
    axes : (n, 3) array
        Each cable's swivel axis: the direction in which it arrives at its entry point (base frame),
        normalised here.  Ignored where the radius is 0.
    radii : (n,) array
        Pulley radii, m (>= 0; 0: that cable runs straight from its entry point).
    cable_names : sequence of str
        For messages.

    Raises
    ------
    RobotModelError
        Naming the cable: an axis of zero length or NaN, a negative or non-finite radius, shapes that
        disagree.
    """

    axes: FloatArray
    radii: FloatArray
    cable_names: tuple[str, ...]

    def __init__(self, axes: ArrayLike, radii: ArrayLike, cable_names: tuple[str, ...] | list[str]) -> None:
        names = tuple(cable_names)
        n = len(names)
        try:
            axis = np.array(axes, dtype=float)
            radius = np.array(radii, dtype=float)
        except (TypeError, ValueError):
            raise RobotModelError(f"pulleys: axes and radii must be numeric, got {axes!r}, {radii!r}") from None
        if axis.shape != (n, 3) or radius.shape != (n,):
            raise RobotModelError(f"pulleys: axes must have shape ({n}, 3) and radii ({n},), got {axis.shape} and "
                                  f"{radius.shape}")
        for i, name in enumerate(names):
            if not np.isfinite(radius[i]) or radius[i] < 0.0:
                raise RobotModelError(f"pulley of cable {name!r}: radius must be a finite length >= 0 m, "
                                      f"got {radius[i]}")
            norm = float(np.linalg.norm(axis[i])) if np.all(np.isfinite(axis[i])) else 0.0
            if radius[i] > 0.0 and not norm > MIN_AXIS_DISTANCE:
                raise RobotModelError(f"pulley of cable {name!r}: the swivel axis must be a finite non-zero "
                                      f"vector, got {axis[i].tolist()}")
            axis[i] = axis[i] / norm if radius[i] > 0.0 else (0.0, 0.0, 1.0)
        for value in (axis, radius):
            value.setflags(write=False)
        object.__setattr__(self, "axes", axis)
        object.__setattr__(self, "radii", radius)
        object.__setattr__(self, "cable_names", names)

    def route(self, offsets: FloatArray, batch: bool = False) -> CableExits:
        """The cables of K poses over their pulleys.

        Parameters
        ----------
        offsets : ndarray
            (K, 3, n) ``a_i - B_i``: from each platform anchor to its entry point, m (base frame).
        batch : bool
            Whether the poses are a batch (for messages: the pose is named).

        Returns
        -------
        CableExits

        Raises
        ------
        RobotModelError
            Naming the cable (and the pose of a batch) whose platform anchor lies on its swivel axis or
            inside its pulley.  (A straight cable of zero length is the caller's to refuse.)
        """
        shape = offsets.shape
        exits, radial = np.empty(shape), np.empty(shape)
        free, wrapped, distance = np.empty(shape[::2]), np.empty(shape[::2]), np.empty(shape[::2])
        bad = wrap_cables(offsets, self.axes, self.radii, exits, free, wrapped, radial, distance)
        if bad < 0:
            return CableExits(exits, free, free + wrapped, radial, distance)
        k, i = divmod(bad, shape[2])
        code = wrap_cable(np.ascontiguousarray(offsets[k, :, i]), self.axes[i], float(self.radii[i]),
                          np.empty(WRAP_SIZE))
        where = f"pose {k}: " if batch else ""
        what = ("lies on its pulley's swivel axis (the swivel angle is undefined)" if code == ON_AXIS
                else f"lies inside its pulley (radius {self.radii[i]:g} m)")
        raise RobotModelError(f"{where}cable {self.cable_names[i]!r}: the platform anchor {what}")
