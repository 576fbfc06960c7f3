"""Newton-Euler dynamics of a spatial cable robot's platform, on a fixed or a moving base.

Frames and state (docs/spatial.md, "Dynamics"):

* everything is in **base-frame** coordinates; on a moving base the base
  frame moves in an inertial frame ``N`` (origin ``o_base``, rotation ``Q``
  N <- base, angular velocity ``Omega`` and acceleration ``Omega'`` in base
  coordinates, origin acceleration ``a_base = Q^T o_base''``), and gravity in
  base coordinates is ``g_base = Q^T g_N``;
* the platform pose ``(p, R)`` is relative to the base frame; its twist ``xi = (v, omega)``
  is the velocity of the reference point ``P`` and the angular velocity
  relative to the base (``p' = v``, ``R' = [omega]x R``), both in base coordinates,
  the twist of the structure matrix's virtual work ``W = -(dl/dxi)^T``;
* the **state vector** is ``[p (3), q (4), v (3), omega (3)]`` with ``q`` the
  unit quaternion of ``R`` in scipy's order ``(x, y, z, w)``.

With ``m``, ``c`` (centre of mass, platform frame) and ``I_G`` (inertia about
the centre of mass, platform axes), ``r = R c``, ``I = R I_G R^T`` and
``omega_abs = Omega + omega``, Newton for the centre of mass and Euler about it,
with the cable wrench ``W T = (F, tau_P)`` (force, moment about ``P``) and
``tau_G = tau_P - r x F``, give

    M(R) [a; alpha] + b(p, R, xi) = W T,
    M = [[m 1, -m [r]x], [m [r]x, I - m [r]x^2]]        (spatial inertia about P)
    b = [m (zeta - g_base); m r x (zeta - g_base) + I (Omega' + Omega x omega) + omega_abs x I omega_abs]
    zeta = omega x (omega x r) + a_base + 2 Omega x (v + omega x r) + Omega' x r_G + Omega x (Omega x r_G)

where ``a = v'``, ``alpha = omega'`` and ``r_G = p + r``.  On a fixed base
(``Omega = Omega' = a_base = 0``, ``g_base = g``) this is the familiar
``b = [m omega x (omega x r) - m g; omega x I_P omega - r x m g]``, and
``b`` at rest is :meth:`SpatialRobot.static_wrench`, the wrench that holds the platform still.  The forward solve uses
the Schur complement of ``m 1``: ``I alpha = tau - r x F``, ``a = F / m + r x alpha``
(with ``(F, tau) = W T - b``), so only the 3x3 inertia about the centre of mass
is inverted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from taut.errors import RobotModelError
from taut.jit import inner, kernel
from taut.products import matrix_product, matrix_vector
from taut.robots.pose import RigidMotion
from taut.robots.pose import finite_array as _finite_array
from taut.robots.spatial import SpatialRobot, check_inertia, steiner_term, with_point_mass
from taut.typing import FloatArray

#: Slices of the state vector ``[p, q, v, omega]``.
POSITION = slice(0, 3)
QUATERNION = slice(3, 7)
TWIST = slice(7, 13)
STATE_SIZE = 13


@dataclass(frozen=True, eq=False)
class MassProperties:
    """Mass (kg), centre of mass (platform frame, m) and inertia about it (platform axes, kg m^2).

    Parameters
    ----------
    mass : float
        kg.
    center_of_mass : ndarray
        (3,), platform frame, m.
    inertia : ndarray
        (3, 3) about the centre of mass, platform axes, kg m^2.

    Raises
    ------
    RobotModelError
        On a non-positive mass, a centre of mass that is not a finite (3,)
        vector, or an inertia that is not a rigid body's.
    """

    mass: float
    center_of_mass: FloatArray
    inertia: FloatArray

    def __post_init__(self) -> None:
        mass = float(_finite_array("mass", self.mass, ()))
        if mass <= 0.0:
            raise RobotModelError(f"mass must be > 0 kg, got {mass}")
        com = _finite_array("center_of_mass", self.center_of_mass, (3,))
        inertia = check_inertia("inertia", self.inertia)
        for value in (com, inertia):
            value.setflags(write=False)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "center_of_mass", com)
        object.__setattr__(self, "inertia", inertia)

    @classmethod
    def of(cls, robot: SpatialRobot) -> MassProperties:
        """The platform's own mass properties.

        Parameters
        ----------
        robot : SpatialRobot
            The robot.

        Returns
        -------
        MassProperties

        Raises
        ------
        RobotModelError
            If the robot has no inertia (``platform.inertia`` of its file): dynamics need it.
        """
        if robot.inertia is None:
            raise RobotModelError(f"robot {robot.name!r} has no inertia (platform.inertia): its dynamics "
                                  "cannot be integrated without it")
        return cls(robot.mass, robot.center_of_mass, robot.inertia)

    def with_point_mass(self, mass: float, point: ArrayLike | None = None) -> MassProperties:
        """These properties with a point mass (kg) added at ``point`` (platform frame, default the centre of mass).

        The inertia about the joint centre of mass ``c'`` is
        ``I_G + m (|c - c'|^2 1 - (c - c')(c - c')^T) + m_p (|b - c'|^2 1 - ...)``
        (parallel-axis theorem for both parts).

        Parameters
        ----------
        mass : float
            kg.
        point : array_like, optional
            (3,), platform frame, m.

        Returns
        -------
        MassProperties

        Raises
        ------
        RobotModelError
            If ``mass`` is negative or not finite, or ``point`` is not a finite (3,) vector.
        """
        total, com, at = with_point_mass(self.mass, self.center_of_mass, mass, point, ("mass", "point"))
        inertia = (self.inertia + steiner_term(self.mass, self.center_of_mass - com)
                   + steiner_term(total - self.mass, at - com))
        return MassProperties(total, com, inertia)


_ZERO = np.zeros(3)
_ZERO.setflags(write=False)


@kernel("f1 f1")
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors (componentwise: at this size numpy's cross costs far more than the arithmetic).

    Parameters
    ----------
    a, b : ndarray
        (3,) each.

    Returns
    -------
    ndarray
    """
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


# The kernels below work on 3-vectors held as triples of floats (no array is made per product); each helper
# computes what its array form computes, term by term in the same order.
@inner
def _cross(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
    """``a x b`` of two triples."""
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


@inner
def _times(matrix: np.ndarray, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """``matrix @ v`` for a 3x3 matrix (loops: BLAS costs more than the product at this size)."""
    return (matrix[0, 0] * v[0] + matrix[0, 1] * v[1] + matrix[0, 2] * v[2],
            matrix[1, 0] * v[0] + matrix[1, 1] * v[1] + matrix[1, 2] * v[2],
            matrix[2, 0] * v[0] + matrix[2, 1] * v[1] + matrix[2, 2] * v[2])


@inner
def _times_transposed(matrix: np.ndarray, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """``matrix.T @ v`` for a 3x3 matrix."""
    return (matrix[0, 0] * v[0] + matrix[1, 0] * v[1] + matrix[2, 0] * v[2],
            matrix[0, 1] * v[0] + matrix[1, 1] * v[1] + matrix[2, 1] * v[2],
            matrix[0, 2] * v[0] + matrix[1, 2] * v[1] + matrix[2, 2] * v[2])


@inner
def _inertia_times(rotation: np.ndarray, inertia: np.ndarray,
                   v: tuple[float, float, float]) -> tuple[float, float, float]:
    """``R I R^T v``: a platform-axes inertia (or its inverse) applied to a base-frame vector."""
    return _times(rotation, _times(inertia, _times_transposed(rotation, v)))


@inner
def _triple(vector: np.ndarray, start: int = 0) -> tuple[float, float, float]:
    """``vector[start:start + 3]`` as a triple."""
    return vector[start], vector[start + 1], vector[start + 2]


@kernel("f1 f2 f1 f f1 f2 f1 f1 f1 f1")
def _bias(position: np.ndarray, rotation: np.ndarray, twist: np.ndarray, mass: float, center_of_mass: np.ndarray,
          inertia: np.ndarray, gravity: np.ndarray, base_acceleration: np.ndarray, base_angular_velocity: np.ndarray,
          base_angular_acceleration: np.ndarray) -> tuple[tuple[float, float, float], tuple[float, float, float],
                                                          tuple[float, float, float]]:
    """``(zeta - g_base, the moment rows of b, r)``: :func:`bias_wrench` as triples, with ``r = R c``."""
    r = _times(rotation, _triple(center_of_mass))
    v, omega = _triple(twist), _triple(twist, 3)
    big_omega, big_alpha, a_base = _triple(base_angular_velocity), _triple(base_angular_acceleration), \
        _triple(base_acceleration)
    r_g = (position[0] + r[0], position[1] + r[1], position[2] + r[2])
    inner_rate = _cross(omega, r)
    centripetal = _cross(omega, inner_rate)
    coriolis = _cross(big_omega, (v[0] + inner_rate[0], v[1] + inner_rate[1], v[2] + inner_rate[2]))
    euler = _cross(big_alpha, r_g)
    transport = _cross(big_omega, _cross(big_omega, r_g))
    specific = (centripetal[0] + a_base[0] + 2.0 * coriolis[0] + euler[0] + transport[0] - gravity[0],
                centripetal[1] + a_base[1] + 2.0 * coriolis[1] + euler[1] + transport[1] - gravity[1],
                centripetal[2] + a_base[2] + 2.0 * coriolis[2] + euler[2] + transport[2] - gravity[2])
    omega_abs = (big_omega[0] + omega[0], big_omega[1] + omega[1], big_omega[2] + omega[2])
    relative = _cross(big_omega, omega)
    frame = _inertia_times(rotation, inertia, (big_alpha[0] + relative[0], big_alpha[1] + relative[1],
                                               big_alpha[2] + relative[2]))
    gyroscopic = _cross(omega_abs, _inertia_times(rotation, inertia, omega_abs))
    lever = _cross(r, specific)
    moment = (mass * lever[0] + frame[0] + gyroscopic[0], mass * lever[1] + frame[1] + gyroscopic[1],
              mass * lever[2] + frame[2] + gyroscopic[2])
    return specific, moment, r


@kernel("f2 f f1 f2 w2")
def spatial_inertia(rotation: np.ndarray, mass: float, center_of_mass: np.ndarray, inertia: np.ndarray,
                    out: np.ndarray) -> None:
    """``M(R)`` (module docstring) into ``out`` (6, 6): kg, kg m, kg m^2, base coordinates about ``P``.

    Parameters
    ----------
    rotation : (3, 3) array
        ``R``, base <- platform.
    mass : float
        kg.
    center_of_mass : (3,) array
        ``c``, platform frame, m.
    inertia : (3, 3) array
        ``I_G``, platform axes, kg m^2.
    out : (6, 6) array
        Overwritten.
    """
    R = np.ascontiguousarray(rotation)
    # the products by BLAS, as numpy's @: the same sums, to the bit
    r = matrix_vector(R, np.ascontiguousarray(center_of_mass))
    cross = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    rotated = matrix_product(matrix_product(R, np.ascontiguousarray(inertia)), np.ascontiguousarray(R.T))
    steiner = matrix_product(mass * cross, cross)
    for i in range(3):
        for j in range(3):
            out[i, j] = mass * (1.0 if i == j else 0.0)
            out[i, 3 + j] = -mass * cross[i, j]
            out[3 + i, j] = mass * cross[i, j]
            out[3 + i, 3 + j] = rotated[i, j] - steiner[i, j]


@kernel("f1 f2 f1 f f1 f2 f1 f1 f1 f1 w1")
def bias_wrench(position: np.ndarray, rotation: np.ndarray, twist: np.ndarray, mass: float,
                center_of_mass: np.ndarray, inertia: np.ndarray, gravity: np.ndarray, base_acceleration: np.ndarray,
                base_angular_velocity: np.ndarray, base_angular_acceleration: np.ndarray,
                bias: np.ndarray) -> None:
    """``b(p, R, xi)`` of the module docstring into ``bias`` (6,): N, N m about ``P``, base coordinates.

    Parameters
    ----------
    position : (3,) array
        ``p``, m.
    rotation : (3, 3) array
        ``R``, base <- platform.
    twist : (6,) array
        ``(v, omega)``, m/s and rad/s.
    mass : float
        kg.
    center_of_mass : (3,) array
        ``c``, platform frame, m.
    inertia : (3, 3) array
        ``I_G``, platform axes, kg m^2.
    gravity : (3,) array
        ``g_base``, m/s^2.
    base_acceleration, base_angular_velocity, base_angular_acceleration : (3,) arrays
        ``a_base``, ``Omega``, ``Omega'`` (zeros on a fixed base).
    bias : (6,) array
        Overwritten.
    """
    specific, moment, _ = _bias(position, rotation, twist, mass, center_of_mass, inertia, gravity, base_acceleration,
                                base_angular_velocity, base_angular_acceleration)
    for k in range(3):
        bias[k] = mass * specific[k]
        bias[3 + k] = moment[k]


@kernel("f1 f2 f1 f1 f f1 f2 f2 f1 f1 f1 f1 w1")
def forward_dynamics(position: np.ndarray, rotation: np.ndarray, twist: np.ndarray, wrench: np.ndarray,
                     mass: float, center_of_mass: np.ndarray, inertia: np.ndarray, inertia_inverse: np.ndarray,
                     gravity: np.ndarray, base_acceleration: np.ndarray, base_angular_velocity: np.ndarray,
                     base_angular_acceleration: np.ndarray, acceleration: np.ndarray) -> None:
    """``(a, alpha) = M^-1 (W T - b)`` into ``acceleration`` (6,): m/s^2 of ``P`` and rad/s^2, base coordinates.

    Parameters
    ----------
    position : (3,) array
        ``p``, m.
    rotation : (3, 3) array
        ``R``, base <- platform.
    twist : (6,) array
        ``(v, omega)``, m/s and rad/s.
    wrench : (6,) array
        The cable wrench ``W T``, N and N m about ``P``.
    mass : float
        kg.
    center_of_mass : (3,) array
        ``c``, platform frame, m.
    inertia : (3, 3) array
        ``I_G``, platform axes, kg m^2.
    inertia_inverse : (3, 3) array
        ``I_G^-1``, platform axes.
    gravity : (3,) array
        ``g_base``, m/s^2.
    base_acceleration, base_angular_velocity, base_angular_acceleration : (3,) arrays
        ``a_base``, ``Omega``, ``Omega'`` (zeros on a fixed base).
    acceleration : (6,) array
        Overwritten.
    """
    specific, bias_moment, r = _bias(position, rotation, twist, mass, center_of_mass, inertia, gravity,
                                     base_acceleration, base_angular_velocity, base_angular_acceleration)
    force = (wrench[0] - mass * specific[0], wrench[1] - mass * specific[1], wrench[2] - mass * specific[2])
    lever = _cross(r, force)
    alpha = _inertia_times(rotation, inertia_inverse, (wrench[3] - bias_moment[0] - lever[0],
                                                       wrench[4] - bias_moment[1] - lever[1],
                                                       wrench[5] - bias_moment[2] - lever[2]))
    turning = _cross(r, alpha)
    for k in range(3):
        acceleration[k] = force[k] / mass + turning[k]
        acceleration[3 + k] = alpha[k]


@kernel("f1 f2 f1 f1 f f1 f2 f1 f1 f1 f1 w1")
def inverse_dynamics(position: np.ndarray, rotation: np.ndarray, twist: np.ndarray, acceleration: np.ndarray,
                     mass: float, center_of_mass: np.ndarray, inertia: np.ndarray, gravity: np.ndarray,
                     base_acceleration: np.ndarray, base_angular_velocity: np.ndarray,
                     base_angular_acceleration: np.ndarray, wrench: np.ndarray) -> None:
    """``W T = M (a, alpha) + b`` into ``wrench`` (6,): the cable wrench that gives ``acceleration``.

    Parameters
    ----------
    position : (3,) array
        ``p``, m.
    rotation : (3, 3) array
        ``R``, base <- platform.
    twist : (6,) array
        ``(v, omega)``, m/s and rad/s.
    acceleration : (6,) array
        ``(a, alpha)``, m/s^2 of ``P`` and rad/s^2.
    mass : float
        kg.
    center_of_mass : (3,) array
        ``c``, platform frame, m.
    inertia : (3, 3) array
        ``I_G``, platform axes, kg m^2.
    gravity : (3,) array
        ``g_base``, m/s^2.
    base_acceleration, base_angular_velocity, base_angular_acceleration : (3,) arrays
        ``a_base``, ``Omega``, ``Omega'`` (zeros on a fixed base).
    wrench : (6,) array
        Overwritten: N and N m about ``P``, base coordinates.
    """
    specific, bias_moment, r = _bias(position, rotation, twist, mass, center_of_mass, inertia, gravity,
                                     base_acceleration, base_angular_velocity, base_angular_acceleration)
    alpha = _triple(acceleration, 3)
    turning = _cross(r, alpha)
    linear = (acceleration[0] - turning[0], acceleration[1] - turning[1], acceleration[2] - turning[2])
    lever = _cross(r, linear)
    rotational = _inertia_times(rotation, inertia, alpha)
    for k in range(3):
        wrench[k] = mass * specific[k] + mass * linear[k]
        wrench[3 + k] = bias_moment[k] + (mass * lever[k] + rotational[k])


class SpatialDynamics:
    """Newton-Euler model of a :class:`SpatialRobot`'s platform (module docstring for the equations).

    Parameters
    ----------
    robot : SpatialRobot
        Geometry, gravity (``g_N``) and, unless ``mass_properties`` is given, the platform's mass properties.
    mass_properties : MassProperties, optional
        The body that moves (e.g. the platform with a payload, :meth:`MassProperties.with_point_mass`).

    Raises
    ------
    RobotModelError
        If neither gives an inertia (the robot file lacks ``platform.inertia``).
    """

    def __init__(self, robot: SpatialRobot, mass_properties: MassProperties | None = None) -> None:
        self.robot = robot
        self.body = MassProperties.of(robot) if mass_properties is None else mass_properties
        #: ``I_G^-1``, platform axes.
        self.inertia_inverse: FloatArray = np.asarray(np.linalg.inv(self.body.inertia), dtype=np.float64)
        #: The body's mass (kg) and centre of mass (platform frame, m), as the kernels take them.
        self.body_table = np.concatenate([[self.body.mass], self.body.center_of_mass])

    def with_body(self, mass_properties: MassProperties) -> SpatialDynamics:
        """The same robot moving another body (e.g. after picking a payload).

        Parameters
        ----------
        mass_properties : MassProperties
            The body that moves.

        Returns
        -------
        SpatialDynamics
        """
        return SpatialDynamics(self.robot, mass_properties)

    def base_terms(self, base: RigidMotion | None) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(g_base, a_base, Omega, Omega')`` in base coordinates (module docstring): what the base's motion
        adds to the dynamics.

        Parameters
        ----------
        base : RigidMotion or None
            The base frame's motion in the inertial frame (None: fixed).

        Returns
        -------
        tuple of four (3,) arrays
            m/s^2, m/s^2, rad/s, rad/s^2.
        """
        if base is None:
            return self.robot.gravity, _ZERO, _ZERO, _ZERO
        to_base = base.rotation.T
        return (to_base @ self.robot.gravity, to_base @ base.acceleration, to_base @ base.angular_velocity,
                to_base @ base.angular_acceleration)

    def bias(self, position: ArrayLike, rotation: ArrayLike, twist: ArrayLike,
             base: RigidMotion | None = None) -> FloatArray:
        """``b``: gravity, centrifugal, Coriolis, gyroscopic and base-motion terms (6,), N and N m about ``P``.

        Parameters
        ----------
        position : array_like
            (3,) ``p``, m (base frame).
        rotation : array_like
            (3, 3) ``R``, base <- platform.
        twist : array_like
            (6,) ``(v, omega)``, m/s and rad/s (base coordinates).
        base : RigidMotion, optional
            The base frame's motion in the inertial frame (None: fixed).

        Returns
        -------
        ndarray
        """
        out = np.empty(6)
        bias_wrench(np.asarray(position, float), np.asarray(rotation, float), np.asarray(twist, float),
                    self.body.mass, self.body.center_of_mass, self.body.inertia, *self.base_terms(base), out)
        return out

    def mass_matrix(self, rotation: ArrayLike) -> FloatArray:
        """``M(R)`` (6, 6): the spatial inertia about ``P`` in base coordinates (kg, kg m, kg m^2).

        Parameters
        ----------
        rotation : array_like
            (3, 3) ``R``, base <- platform.

        Returns
        -------
        ndarray
        """
        matrix = np.empty((6, 6))
        spatial_inertia(np.asarray(rotation, dtype=float), self.body.mass, self.body.center_of_mass,
                        self.body.inertia, matrix)
        return matrix

    def accelerations(self, position: ArrayLike, rotation: ArrayLike, twist: ArrayLike, wrench: ArrayLike,
                      base: RigidMotion | None = None) -> FloatArray:
        """``(a, alpha)`` (6,) under the cable wrench ``wrench`` (6,) = ``W T``; m/s^2 of ``P``, rad/s^2.

        Parameters
        ----------
        position : array_like
            (3,) ``p``, m (base frame).
        rotation : array_like
            (3, 3) ``R``, base <- platform.
        twist : array_like
            (6,) ``(v, omega)``, m/s and rad/s (base coordinates).
        wrench : array_like
            (6,) N and N m about ``P``.
        base : RigidMotion, optional
            The base frame's motion in the inertial frame (None: fixed).

        Returns
        -------
        ndarray
        """
        out = np.empty(6)
        forward_dynamics(np.asarray(position, float), np.asarray(rotation, float), np.asarray(twist, float),
                         np.asarray(wrench, float), self.body.mass, self.body.center_of_mass, self.body.inertia,
                         self.inertia_inverse, *self.base_terms(base), out)
        return out

    def wrench(self, position: ArrayLike, rotation: ArrayLike, twist: ArrayLike, acceleration: ArrayLike,
               base: RigidMotion | None = None) -> FloatArray:
        """The cable wrench ``W T`` (6,) that gives ``acceleration`` = ``(a, alpha)``: inverse dynamics.

        Parameters
        ----------
        position : array_like
            (3,) ``p``, m (base frame).
        rotation : array_like
            (3, 3) ``R``, base <- platform.
        twist : array_like
            (6,) ``(v, omega)``, m/s and rad/s (base coordinates).
        acceleration : array_like
            (6,) ``(a, alpha)``, m/s^2 and rad/s^2.
        base : RigidMotion, optional
            The base frame's motion in the inertial frame (None: fixed).

        Returns
        -------
        ndarray
        """
        out = np.empty(6)
        inverse_dynamics(np.asarray(position, float), np.asarray(rotation, float), np.asarray(twist, float),
                         np.asarray(acceleration, float), self.body.mass, self.body.center_of_mass,
                         self.body.inertia, *self.base_terms(base), out)
        return out

    def cable_wrench(self, position: FloatArray, rotation: FloatArray, tensions: FloatArray) -> FloatArray:
        """``W(p, R) T`` (6,): the wrench the cables apply (N, N m about ``P``, base coordinates).

        Parameters
        ----------
        position : ndarray
            (3,) ``p``, m (base frame).
        rotation : ndarray
            (3, 3) ``R``, base <- platform.
        tensions : ndarray
            (n,) N.

        Returns
        -------
        ndarray

        Raises
        ------
        RobotModelError
            If a cable has zero length at the pose.
        """
        return self.robot.structure_matrix_at(position, rotation) @ tensions

    def state_derivative(self, state: ArrayLike, tensions: ArrayLike, base: RigidMotion | None = None) -> FloatArray:
        """``d/dt [p, q, v, omega]`` (13,) under ``tensions`` (N), with the quaternion kinematics
        ``q' = 1/2 (omega, 0) (x) q`` (Hamilton product, ``R' = [omega]x R``).

        For integrators that work in R^13 (the ``solve_ivp`` reference); ``q`` is
        normalised to give ``R`` but not in the state, which such an integrator
        moves off the unit sphere by its own error.

        Parameters
        ----------
        state : array_like
            (13,) ``[p, q, v, omega]``: m, the unit quaternion base <- platform
            (scalar last, scipy's order), m/s, rad/s.
        tensions : array_like
            (n,) N.
        base : RigidMotion, optional
            The base frame's motion in the inertial frame (None: fixed).

        Returns
        -------
        ndarray
        """
        state = np.asarray(state, dtype=float)
        position, quaternion, twist = state[POSITION], state[QUATERNION], state[TWIST]
        rotation = Rotation.from_quat(quaternion).as_matrix()
        acceleration = self.accelerations(position, rotation, twist,
                                          self.cable_wrench(position, rotation, np.asarray(tensions, float)), base)
        omega, vector, scalar = twist[3:], quaternion[:3], quaternion[3]
        out = np.empty(STATE_SIZE)
        out[POSITION] = twist[:3]
        out[3:6] = 0.5 * (scalar * omega + cross(omega, vector))
        out[6] = -0.5 * float(omega @ vector)
        out[TWIST] = acceleration
        return out


@dataclass(frozen=True)
class Payload:
    """A point mass the platform carries from ``pick`` to ``place`` (s).

    Parameters
    ----------
    mass : float
        kg, >= 0.
    point : (3,) array or None
        Where it sits, platform frame (m); None: at the platform's centre of mass.
    pick, place : float
        It is carried for ``pick <= t < place`` (s); ``place = inf``: never put down.
    """

    mass: float
    point: FloatArray | None = None
    pick: float = 0.0
    place: float = float("inf")

    def carried(self, t: float) -> bool:
        """Whether the payload is on the platform at time ``t`` (s).

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        bool
        """
        return self.pick <= t < self.place

    def body(self, platform: MassProperties) -> MassProperties:
        """The platform with the payload.

        Parameters
        ----------
        platform : MassProperties
            The platform's own mass properties.

        Returns
        -------
        MassProperties
        """
        return platform.with_point_mass(self.mass, self.point)


class PayloadSchedule:
    """The model of the body that moves at each instant: the platform alone, or with its payload while
    the payload is carried (``pick <= t < place``).

    Parameters
    ----------
    platform : SpatialDynamics
        The platform's model without the payload.
    payload : Payload, optional
        The payload (None: the platform moves alone throughout).
    """

    def __init__(self, platform: SpatialDynamics, payload: Payload | None = None) -> None:
        self.platform = platform
        self.payload = payload
        self.loaded = None if payload is None else platform.with_body(payload.body(platform.body))

    def at(self, t: float) -> SpatialDynamics:
        """The model at time ``t`` (s).

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        SpatialDynamics
        """
        if self.loaded is not None and self.payload is not None and self.payload.carried(t):
            return self.loaded
        return self.platform
