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

from taut.robots.inertia import MassProperties
from taut.robots.newton_euler_kernels import bias_wrench, cross, forward_dynamics, inverse_dynamics, spatial_inertia
from taut.robots.pose import RigidMotion
from taut.robots.spatial import SpatialRobot
from taut.typing import FloatArray

#: Slices of the state vector ``[p, q, v, omega]``.
POSITION = slice(0, 3)
QUATERNION = slice(3, 7)
TWIST = slice(7, 13)
STATE_SIZE = 13

_ZERO = np.zeros(3)
_ZERO.setflags(write=False)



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
        position, rotation, twist : array_like
            The platform's state: ``p`` (3,), m; ``R`` (3, 3), base <- platform; ``(v, omega)`` (6,), m/s
            and rad/s (base coordinates).
        base : RigidMotion, optional
            The base frame's motion in the inertial frame (None: fixed).

        Returns
        -------
        ndarray
            (6,) N and N m about ``P``, base coordinates.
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
        position, rotation, twist : array_like
            The platform's state: ``p`` (3,), m; ``R`` (3, 3), base <- platform; ``(v, omega)`` (6,), m/s
            and rad/s (base coordinates).
        wrench : array_like
            (6,) N and N m about ``P``.
        base : RigidMotion, optional
            The base frame's motion in the inertial frame (None: fixed).

        Returns
        -------
        ndarray
            (6,) m/s^2 of ``P`` and rad/s^2, base coordinates.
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
        acceleration : array_like
            (6,) ``(a, alpha)``, m/s^2 and rad/s^2.
        position, rotation, twist, base
            As for :meth:`accelerations`.

        Returns
        -------
        ndarray
            (6,) N and N m about ``P``: force, then moment (base coordinates).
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
        position, rotation
            As for :meth:`taut.robots.SpatialRobot.lengths_at`.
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
