"""Bounds on the disturbance vector D(x, xdot, X_A) of eq. 14 (paper eqs. 22-29).

The controller treats everything in ``M xdd + D = W T`` that is not
``W T`` as an unknown disturbance (paper, section 3.2).  For a planar body k
with mass ``m_k``, inertia ``I_k`` and pose ``(y_k, z_k, psi_k)`` in the ship
frame A, the frame-A model gives (robots engineer's D, ``docs/model.md``)::

    D_y,z  = m_k (R_A' xdd_A + R_A' Rdd_A x_k + 2 R_A' Rd_A xd_k) + gravity_k(psi_A)
    D_psi  = I_k psi_dd_A

with ``R_A' Rdd_A x = psi_dd_A (-z, y) - psi_d_A^2 (y, z)`` and
``R_A' Rd_A xd = psi_d_A (-zd, yd)``.  The per-component bound used here
(:func:`computed_bound`) is the sum of the per-term maxima over the ship
motion, with the state-dependent factors evaluated at the current state::

    |D_y| <= m (sqrt(a_y^2 + a_z^2) + a_psi |z| + w_psi^2 |y| + 2 w_psi |zd|) + g_y
    |D_z| <= m (sqrt(a_y^2 + a_z^2) + a_psi |y| + w_psi^2 |z| + 2 w_psi |yd|) + g_z
    |D_psi| <= I a_psi

where ``a_y, a_z, a_psi`` bound ``|ydd_A|, |zdd_A|, |psi_dd_A|``, ``w_psi``
bounds ``|psi_d_A|`` and ``g_y, g_z`` bound the components of the gravity
force rotated by any ``|psi_A| <= psi_max`` (or, with nominal-gravity
compensation, of its difference from the nominal ``psi_A = 0`` value).  The
first term uses Cauchy-Schwarz on ``c ydd + s zdd``: ``<= sqrt(ydd^2 + zdd^2)``.

:func:`printed_bound` returns the constants printed in section 4 of the paper
and :func:`eq29_bound` the paper's eq. 29 formula; ``docs/reproducing.md``
compares the three.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from taut.errors import ConfigError, RobotModelError
from taut.jit import kernel
from taut.typing import FloatArray, IntArray

#: Axis order of the ship motion X_A = (y_A, z_A, psi_A).
SHIP_AXES = ("y", "z", "psi")


@dataclass(frozen=True)
class BodyCoordinates:
    """Indices of one body's coordinates in the state: ``y``, ``z`` and ``psi`` (None for a point mass).

    Parameters
    ----------
    y, z : int
        Indices of the body's position in ``x``.
    psi : int or None
        Index of its angle, None for a point mass.
    """

    y: int
    z: int
    psi: int | None


def body_coordinates(dof_names: Sequence[str]) -> list[BodyCoordinates]:
    """Group state names ``y_<body>``, ``z_<body>``, ``psi_<body>`` by body.

    Parameters
    ----------
    dof_names : sequence of str
        The state's coordinate names.

    Returns
    -------
    list of BodyCoordinates
        One per body, in the order of first appearance.

    Raises
    ------
    RobotModelError
        If a name does not have that form or a body lacks ``y`` or ``z``.
    """
    found: dict[str, dict[str, int]] = {}
    for index, name in enumerate(dof_names):
        axis, sep, body = name.partition("_")
        if not sep or axis not in SHIP_AXES or not body:
            raise RobotModelError(f"state name {name!r} is not of the form y_<body>, z_<body> or psi_<body>")
        found.setdefault(body, {})[axis] = index
    bodies = []
    for body, axes in found.items():
        if "y" not in axes or "z" not in axes:
            raise RobotModelError(f"body {body!r} lacks a y or z coordinate in {list(dof_names)}")
        bodies.append(BodyCoordinates(axes["y"], axes["z"], axes.get("psi")))
    return bodies


@dataclass(frozen=True)
class ShipMotionBounds:
    """Time-uniform bounds of the frame-A motion (paper eqs. 23-28).

    Parameters
    ----------
    accel_y, accel_z : float
        Bounds of ``|ydd_A|`` and ``|zdd_A|`` in m/s^2 (frame N).
    angle : float
        Bound of ``|psi_A|`` in rad.
    angular_velocity : float
        Bound of ``|psi_d_A|`` in rad/s.
    angular_acceleration : float
        Bound of ``|psi_dd_A|`` in rad/s^2.
    """

    accel_y: float
    accel_z: float
    angle: float
    angular_velocity: float
    angular_acceleration: float

    @classmethod
    def from_components(cls, components: Mapping[str, Iterable[Sequence[float]]]
                        | Sequence[Iterable[Sequence[float]]]) -> ShipMotionBounds:
        """Bounds of a sum of sinusoids ``sum_j A_j sin(omega_j t + phase_j)`` per axis.

        By the triangle inequality ``|q| <= sum A``, ``|qd| <= sum A omega`` and
        ``|qdd| <= sum A omega^2``; the bounds are attained when all sinusoids
        of an axis share one frequency and phase (the paper's case).

        Parameters
        ----------
        components
            Per axis (``y``, ``z``, ``psi`` as mapping keys, or a sequence in
            that order) a list of ``(amplitude, omega, phase)`` with amplitude
            in m or rad and omega in rad/s.
        """
        if isinstance(components, Mapping):
            missing = [axis for axis in SHIP_AXES if axis not in components]
            if missing:
                raise ConfigError(f"ship motion components lack the axes {missing}")
            per_axis = [list(components[axis]) for axis in SHIP_AXES]
        else:
            per_axis = [list(axis) for axis in components]
            if len(per_axis) != 3:
                raise ConfigError(f"ship motion needs 3 axes (y, z, psi), got {len(per_axis)}")

        def moments(axis: list[Sequence[float]], power: int) -> float:
            return float(sum(abs(float(c[0])) * abs(float(c[1])) ** power for c in axis))

        y, z, psi = per_axis
        return cls(
            accel_y=moments(y, 2),
            accel_z=moments(z, 2),
            angle=moments(psi, 0),
            angular_velocity=moments(psi, 1),
            angular_acceleration=moments(psi, 2),
        )


def _max_abs_on_arc(a: float, b: float, c: float, half_width: float) -> float:
    """``max |a cos(t) + b sin(t) + c|`` over ``|t| <= half_width`` (exact).

    The extrema of ``a cos t + b sin t = R cos(t - phi)`` lie at ``t = phi + k pi``
    or at the ends of the arc.
    """
    if half_width >= math.pi:
        return math.hypot(a, b) + abs(c)
    candidates = [-half_width, half_width]
    phi = math.atan2(b, a)
    for k in range(-2, 3):
        t = phi + k * math.pi
        if -half_width <= t <= half_width:
            candidates.append(t)
    return max(abs(a * math.cos(t) + b * math.sin(t) + c) for t in candidates)


def gravity_bound(nominal_gravity: FloatArray, bodies: Sequence[BodyCoordinates], angle: float,
                  compensated: bool) -> FloatArray:
    """Per-component bound of the gravity part of D while the ship rolls.

    In frame A the gravity force on body k is ``R_A(psi_A)' v_k`` with ``v_k``
    its value at ``psi_A = 0``.  Components: ``y = c v_y + s v_z``,
    ``z = -s v_y + c v_z``.

    Parameters
    ----------
    nominal_gravity : (n_dof,) array
        Gravity part of D at ``psi_A = 0`` (N, N m).
    bodies : list of BodyCoordinates
    angle : float
        Bound of ``|psi_A|`` in rad.
    compensated : bool
        Bound ``|R_A' v - v|`` instead of ``|R_A' v|`` (the controller adds the
        nominal gravity to its wrench).

    Returns
    -------
    (n_dof,) array in N (rotation rows: the nominal moment's magnitude, 0 when
    compensated, since gravity acts at the centre of mass).
    """
    g = np.asarray(nominal_gravity, dtype=float)
    bound = np.zeros_like(g)
    for body in bodies:
        vy, vz = g[body.y], g[body.z]
        shift_y, shift_z = (-vy, -vz) if compensated else (0.0, 0.0)
        bound[body.y] = _max_abs_on_arc(vy, vz, shift_y, angle)
        bound[body.z] = _max_abs_on_arc(vz, -vy, shift_z, angle)
        if body.psi is not None:
            bound[body.psi] = 0.0 if compensated else abs(g[body.psi])
    return bound


def computed_bound(x: FloatArray, xdot: FloatArray, bodies: Sequence[BodyCoordinates], masses: FloatArray,
                   ship: ShipMotionBounds, gravity: FloatArray) -> FloatArray:
    """First-principles bound of ``|D_i(x, xdot, X_A(t))|`` over all t (see module doc).

    Parameters
    ----------
    x, xdot : (n_dof,) arrays
        State in frame A (m, rad; m/s, rad/s).
    bodies : list of BodyCoordinates
    masses : (n_dof,) array
        Diagonal of M: ``m_k`` on translation rows, ``I_k`` on rotation rows (kg, kg m^2).
    ship : ShipMotionBounds
    gravity : (n_dof,) array
        Output of :func:`gravity_bound` (N).

    Returns
    -------
    (n_dof,) array: bound in N (translation rows) and N m (rotation rows).
    """
    out = np.empty(len(gravity))
    computed_bound_into(np.asarray(x, dtype=float), np.asarray(xdot, dtype=float), body_table(bodies),
                        np.asarray(masses, dtype=float), math.hypot(ship.accel_y, ship.accel_z),
                        ship.angular_acceleration, ship.angular_velocity, np.asarray(gravity, dtype=float), out)
    return out


def body_table(bodies: Sequence[BodyCoordinates]) -> IntArray:
    """The kernels' form of ``bodies``: rows ``(y, z, psi)`` of state indices, ``psi`` -1 for a point mass.

    Parameters
    ----------
    bodies : sequence of BodyCoordinates
        From :func:`body_coordinates`.

    Returns
    -------
    ndarray of int
        ``(n_bodies, 3)``.
    """
    return np.array([(body.y, body.z, -1 if body.psi is None else body.psi) for body in bodies],
                    dtype=np.int64).reshape(-1, 3)


@kernel("f1 f1 i2 f1 f f f f1 w1")
def computed_bound_into(x: FloatArray, xdot: FloatArray, bodies: IntArray, masses: FloatArray,
                        translation: float, angular_acceleration: float, angular_velocity: float,
                        gravity: FloatArray, out: FloatArray) -> None:
    """:func:`computed_bound` into ``out`` (n_dof,), N and N m.

    Parameters
    ----------
    x, xdot : (n_dof,) arrays
        State in frame A.
    bodies : (n_bodies, 3) integer array
        :func:`body_table`.
    masses : (n_dof,) array
        Diagonal of M.
    translation : float
        ``sqrt(a_y^2 + a_z^2)``, m/s^2.
    angular_acceleration, angular_velocity : float
        ``a_psi`` (rad/s^2) and ``w_psi`` (rad/s).
    gravity : (n_dof,) array
        Output of :func:`gravity_bound` (N).
    out : (n_dof,) array
        Overwritten with the bound (N, N m).
    """
    for i in range(gravity.shape[0]):   # element by element: numba compiles a slice assignment far more slowly
        out[i] = gravity[i]
    for b in range(bodies.shape[0]):
        row_y, row_z, row_psi = bodies[b, 0], bodies[b, 1], bodies[b, 2]
        y, z = abs(x[row_y]), abs(x[row_z])
        yd, zd = abs(xdot[row_y]), abs(xdot[row_z])
        mass = masses[row_y]
        out[row_y] += mass * (translation + angular_acceleration * z + angular_velocity ** 2 * y
                              + 2.0 * angular_velocity * zd)
        out[row_z] += mass * (translation + angular_acceleration * y + angular_velocity ** 2 * z
                              + 2.0 * angular_velocity * yd)
        if row_psi >= 0:
            out[row_psi] += masses[row_psi] * angular_acceleration


def printed_bound(x: FloatArray, masses: FloatArray) -> FloatArray:
    """The constants printed in section 4 of the paper, as a force bound.

    The paper prints ``D = [10.02 + 0.0625|z_b| + 0.0025|y_b|, 10.02 + 0.0625|y_b|
    + 0.0025|z_b|, 0.025, (same for c)]`` and uses the same numbers as the gains
    k of eq. 36.  They are accelerations (the mass factor of eq. 22 is
    missing); eq. 19 with a diagonal M gives eq. 36 exactly when the force
    bound is ``M`` times the printed numbers, which is what this returns.

    Parameters
    ----------
    x : (6,) array
        ``[y_b, z_b, psi_b, y_c, z_c, psi_c]`` (m, rad).
    masses : (6,) array
        Diagonal of M.
    """
    x = np.asarray(x, dtype=float)
    if x.size != 6:
        raise RobotModelError(f"the printed bound is defined for the paper's 6-DOF robot, got {x.size} states")
    per_mass = np.empty(6)
    for k in (0, 1):
        y, z = np.abs(x[3 * k: 3 * k + 2])
        per_mass[3 * k] = 10.02 + 0.0625 * z + 0.0025 * y
        per_mass[3 * k + 1] = 10.02 + 0.0625 * y + 0.0025 * z
        per_mass[3 * k + 2] = 0.025
    return np.asarray(masses, dtype=float) * per_mass


def eq29_bound(x: FloatArray, masses: FloatArray, ship_axes: Sequence[tuple[float, float]],
               g: float) -> FloatArray:
    """The paper's eq. 29, times the mass factor of eq. 22, for sinusoidal ship motion.

    Eq. 29 (per unit mass): ``A_y w_y^2 + A_z w_z^2 + (A_psi w_psi + A_psi w_psi^2)|z|
    + (A_psi w_psi)^2 |y| + g`` for the y rows (y and z swapped for the z rows)
    and ``A_psi w_psi^2`` for the rotation rows.

    Parameters
    ----------
    x : (6,) array
    masses : (6,) array
    ship_axes : three (amplitude, omega) pairs for y_A, z_A, psi_A
    g : float
        Gravitational acceleration, m/s^2.
    """
    (a_y, w_y), (a_z, w_z), (a_p, w_p) = ship_axes
    x = np.asarray(x, dtype=float)
    translation = a_y * w_y ** 2 + a_z * w_z ** 2
    per_mass = np.empty(x.size)
    for k in range(x.size // 3):
        y, z = np.abs(x[3 * k: 3 * k + 2])
        per_mass[3 * k] = translation + (a_p * w_p + a_p * w_p ** 2) * z + (a_p * w_p) ** 2 * y + g
        per_mass[3 * k + 1] = translation + (a_p * w_p + a_p * w_p ** 2) * y + (a_p * w_p) ** 2 * z + g
        per_mass[3 * k + 2] = a_p * w_p ** 2
    return np.asarray(masses, dtype=float) * per_mass
