"""A planar cable robot on a moving base: ``M xdd + D(x, xd, X_A) = W(x) T`` (eq. 14).

Derivation of ``D`` (frame A moves in N with ``p_A(t)``, ``psi_A(t)``; body
centre at ``p`` in A).  The inertial position is ``r = p_A + R_A p``, so with
``dR_A/dt = psi_A' R_A S`` and ``S^2 = -I``

    R_A^T r'' = R_A^T p_A'' + psi_A'' S p - psi_A'^2 p + 2 psi_A' S p' + p''.

Newton in N, ``m r'' = m g_N + R_A F`` (``F`` the cable force in A), rotated into
A gives ``m p'' + D_p = F`` with

    D_p = m (R_A^T p_A'' + psi_A'' S p - psi_A'^2 p + 2 psi_A' S p' - R_A^T g_N),

and the body's absolute angular acceleration is ``psi'' + psi_A''``, so its
rotation row reads ``I psi'' + I psi_A'' = moment`` (eq. 11).  This matches
eq. 8 term by term (with ``R_A^T R_A'' = psi_A'' S - psi_A'^2 I``, eq. 25); the
bound of eq. 24 drops the factor 2 of the Coriolis term.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from taut.errors import RobotModelError
from taut.robots import planar_kernels
from taut.robots.bodies import RigidBody
from taut.robots.gravity import PLANAR_GRAVITY
from taut.robots.layout import PlanarStateLayout, rotate
from taut.robots.routing import CableRoute, CompiledRouting
from taut.robots.ship import ShipState
from taut.typing import FloatArray, IntArray

if TYPE_CHECKING:
    from taut.robots.forward_kinematics import ForwardKinematicsResult


@dataclass(frozen=True)
class PlanarRobot:
    """Rigid planar bodies driven by routed cables from a base frame A.

    Parameters
    ----------
    bodies
        The moving bodies, in state order (see :class:`PlanarStateLayout`).
    cables
        The cable routes, in tension order.
    gravity
        Gravitational acceleration in the inertial frame N, ``(g_y, g_z)`` m/s^2
        (frame N has ``z`` down, so ordinary gravity is
        :data:`~taut.robots.gravity.PLANAR_GRAVITY`, ``(0, 9.81)``; :mod:`taut.robots`
        states the convention).
    name
        A label for reports.
    """

    bodies: tuple[RigidBody, ...]
    cables: tuple[CableRoute, ...]
    gravity: tuple[float, float] = PLANAR_GRAVITY
    name: str = "robot"
    layout: PlanarStateLayout = field(init=False, repr=False, compare=False)
    routing: CompiledRouting = field(init=False, repr=False, compare=False)
    #: ``diag(M)``: each body's mass on its ``y, z`` rows, its inertia on its ``psi`` row (kg, kg m^2).
    mass_diagonal: FloatArray = field(init=False, repr=False, compare=False)
    # The body tables of the kernels (taut.robots.planar_kernels): per body the indices of y, z, psi in x
    # (psi -1 for a point mass), and its mass and inertia (0 for a point mass).
    _body_index: IntArray = field(init=False, repr=False, compare=False)
    _body_mass: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "bodies", tuple(self.bodies))
        object.__setattr__(self, "cables", tuple(self.cables))
        gravity = np.asarray(self.gravity, dtype=float)
        if gravity.shape != (2,) or not np.all(np.isfinite(gravity)):
            raise RobotModelError(f"gravity must be a finite (g_y, g_z) pair in m/s^2, got {self.gravity!r}")
        object.__setattr__(self, "gravity", (float(gravity[0]), float(gravity[1])))
        layout = PlanarStateLayout(tuple(b.name for b in self.bodies), tuple(b.rotates for b in self.bodies))
        object.__setattr__(self, "layout", layout)
        object.__setattr__(self, "routing", CompiledRouting.build(layout, self.cables))
        body_index = np.full((len(self.bodies), 3), -1, dtype=np.int64)
        body_mass = np.zeros((len(self.bodies), 2))
        mass_diagonal = np.zeros(layout.n_dof)
        for k, (body, (y, z), psi) in enumerate(zip(self.bodies, layout.position_index, layout.angle_index)):
            body_index[k, :2] = y, z
            body_mass[k, 0] = mass_diagonal[y] = mass_diagonal[z] = body.mass
            if psi is not None:
                body_index[k, 2] = psi
                body_mass[k, 1] = mass_diagonal[psi] = body.inertia
        for name, value in (("mass_diagonal", mass_diagonal), ("_body_index", body_index),
                            ("_body_mass", body_mass)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    # ----------------------------------------------------------------- sizes
    @property
    def n_dof(self) -> int:
        """Number of generalised coordinates."""
        return self.layout.n_dof

    @property
    def n_cables(self) -> int:
        """Number of cables."""
        return len(self.cables)

    @property
    def dof_names(self) -> list[str]:
        """Coordinate names in state order, e.g. ``["y_b", "z_b", "psi_b", ...]``."""
        return self.layout.dof_names

    @property
    def dof_units(self) -> list[str]:
        """Unit of each coordinate, ``"m"`` or ``"rad"``, in state order."""
        return self.layout.dof_units

    @property
    def cable_names(self) -> list[str]:
        """Cable names in column order of the structure matrix."""
        return [c.name for c in self.cables]

    # ------------------------------------------------------------ kinematics
    def lengths(self, x: ArrayLike) -> FloatArray:
        """Cable lengths ``l(x)`` (m), shape ``(..., n_cables)``, for poses ``(..., n_dof)``.

        Parameters
        ----------
        x : array_like
            Poses ``(..., n_dof)``: positions in m, angles in rad, frame A.

        Returns
        -------
        ndarray
        """
        return self.routing.lengths(self.layout.check_state("x", x))

    def structure_matrix(self, x: ArrayLike) -> FloatArray:
        """Structure matrix ``W(x) = -(dl/dx)^T``, shape ``(..., n_dof, n_cables)``.

        Force rows in N per N of tension (frame A), moment rows in N m per N.
        For the paper's robot this is ``J(x)`` of eq. 14, derived from the
        routes (it differs from the printed ``J_c`` of eq. 13, see docs/model.md).

        Parameters
        ----------
        x : array_like
            As for :meth:`lengths`.

        Returns
        -------
        ndarray

        Raises
        ------
        RobotModelError
            ``x`` has the wrong length, holds NaN or inf, or puts a segment at zero length.
        """
        return self.routing.structure_matrix(self.layout.shaped("x", x))

    def forward_kinematics(self, lengths: ArrayLike, guess: ArrayLike | None = None,
                           **options: Any) -> ForwardKinematicsResult:
        """The state(s) ``x`` with these cable lengths, least squares over the cables
        (:func:`taut.robots.forward_kinematics.planar_forward_kinematics`).

        Parameters
        ----------
        lengths : array_like
            (n,) or (N, n), m.
        guess : array_like, optional
            (n_dof,) or (N, n_dof), frame A (None: starts below the anchors).
        **options
            ``tolerance``, ``max_iterations``, ``restart_residual``.

        Returns
        -------
        ForwardKinematicsResult
        """
        from taut.robots.forward_kinematics import planar_forward_kinematics

        return planar_forward_kinematics(self, lengths, guess, **options)

    def length_rates(self, x: ArrayLike, xdot: ArrayLike) -> FloatArray:
        """``l' = -W(x)^T xdot`` (m/s) (:func:`taut.robots.kinematics.length_rates`).

        Parameters
        ----------
        x : array_like
            States ``(..., n_dof)``: m, rad, frame A.
        xdot : array_like
            Their rates ``(..., n_dof)``: m/s, rad/s.

        Returns
        -------
        ndarray
            ``(..., n_cables)``.
        """
        from taut.robots.kinematics import length_rates

        return length_rates(self, x, xdot)

    def length_accelerations(self, x: ArrayLike, xdot: ArrayLike, xddot: ArrayLike) -> FloatArray:
        """``l''`` (m/s^2) of the cables (:func:`taut.robots.kinematics.length_accelerations`).

        Parameters
        ----------
        x, xdot, xddot : array_like
            States and their first and second rates ``(..., n_dof)``: m, rad, /s, /s^2, frame A.

        Returns
        -------
        ndarray
            ``(..., n_cables)``.
        """
        from taut.robots.kinematics import length_accelerations

        return length_accelerations(self, x, xdot, xddot)

    # -------------------------------------------------------------- dynamics
    def mass_matrix(self) -> FloatArray:
        """Constant diagonal mass matrix ``M`` (kg, kg m^2), ``(n_dof, n_dof)``."""
        return np.diag(self.mass_diagonal)

    def bias(self, x: ArrayLike, xdot: ArrayLike, ship_state: ShipState | None = None) -> FloatArray:
        """``D(x, xdot, X_A)`` of eq. 14 (N, N m): gravity and every moving-frame term.

        Parameters
        ----------
        x, xdot
            Pose and velocity relative to frame A, shape ``(..., n_dof)`` (broadcast against each other).
        ship_state
            Motion of frame A (``None``: A fixed in N).

        Returns
        -------
        numpy.ndarray
            ``(..., n_dof)``; force rows ``m (R_A^T p_A'' + psi_A'' S p
            - psi_A'^2 p + 2 psi_A' S p' - R_A^T g_N)``, rotation rows
            ``I psi_A''`` (see the module docstring for the derivation).

        Raises
        ------
        RobotModelError
            ``x`` or ``xdot`` has the wrong length or holds NaN or inf.
        """
        x, xdot = self.layout.shaped("x", x), self.layout.shaped("xdot", xdot)
        if x.shape != xdot.shape:
            shape = np.broadcast_shapes(x.shape, xdot.shape)
            x, xdot = np.broadcast_to(x, shape), np.broadcast_to(xdot, shape)
        n = self.n_dof
        poses, velocities = x.reshape(-1, n), xdot.reshape(-1, n)
        out = np.empty(poses.shape)
        code = planar_kernels.biases(poses, velocities, self._body_index, self._body_mass,
                                     *self._frame_motion(ship_state), out)
        self.routing.raise_for(code, x if code == planar_kernels.BAD_X else xdot,
                               "x" if code == planar_kernels.BAD_X else "xdot")
        return out.reshape(x.shape)

    def static_wrench(self, x: ArrayLike, payload: float = 0.0) -> FloatArray:
        """The wrench ``W T`` must supply to hold the robot still at ``x`` with frame A at rest:
        ``D(x, 0)`` of eq. 14 (N, N m), ``(..., n_dof)``.

        Its force rows are ``-m g_N`` of each body (plus ``-payload g_N`` on the one
        body's rows); its rotation rows are zero, gravity acting at each body's centre.

        Parameters
        ----------
        x : array_like
            Poses ``(..., n_dof)``: m, rad, frame A.
        payload : float
            A point mass (kg, >= 0) at the centre of the robot's one body.

        Returns
        -------
        ndarray

        Raises
        ------
        RobotModelError
            A negative or non-finite payload, or a payload on a robot of several bodies
            (which body carries it is then not said); ``x`` of the wrong length or holding NaN or inf.
        """
        x = self.layout.shaped("x", x)
        wrench = self.bias(x, np.zeros_like(x))
        if payload != 0.0:
            if not np.isfinite(payload) or payload < 0.0:
                raise RobotModelError(f"payload must be a finite mass >= 0 kg, got {payload!r}")
            if len(self.bodies) != 1:
                raise RobotModelError(f"payload: robot {self.name!r} has {len(self.bodies)} bodies; give its "
                                      "payload as a body's mass in its file")
            y, z = self.layout.position_index[0]
            wrench[..., y] -= payload * self.gravity[0]
            wrench[..., z] -= payload * self.gravity[1]
        return wrench

    def accelerations(
        self, x: ArrayLike, xdot: ArrayLike, tensions: ArrayLike, ship_state: ShipState | None = None
    ) -> FloatArray:
        """``xdd = M^-1 (W(x) T - D(x, xdot, X_A))`` (eq. 14) for one state, ``(n_dof,)`` in m/s^2 and rad/s^2.

        Parameters
        ----------
        x : array_like
            One pose ``(n_dof,)``: m, rad, frame A.
        xdot : array_like
            Its rates ``(n_dof,)``: m/s, rad/s.
        tensions : array_like
            ``(n_cables,)`` N.
        ship_state : ShipState, optional
            The motion of frame A relative to N (default: at rest).

        Returns
        -------
        ndarray
            ``xdd`` ``(n_dof,)``: m/s^2, rad/s^2, relative to frame A.

        Raises
        ------
        RobotModelError
            An argument of the wrong shape or holding NaN or inf (naming it), or
            a segment at zero length.
        """
        x, xdot = np.asarray(x, dtype=float), np.asarray(xdot, dtype=float)
        tensions = np.asarray(tensions, dtype=float)
        n = self.mass_diagonal.shape[0]
        if x.shape != (n,) or xdot.shape != (n,) or tensions.shape != (len(self.cables),):
            self._raise_for_shapes(x, xdot, tensions)
        xddot = np.empty(n)
        code = planar_kernels.accelerations(x, xdot, tensions, *self._frame_motion(ship_state), self.routing.ends,
                                            self.routing.end_geometry, self._body_index, self._body_mass,
                                            self.mass_diagonal, xddot)
        if code != planar_kernels.OK:
            name, value = {planar_kernels.BAD_XDOT: ("xdot", xdot),
                           planar_kernels.BAD_TENSIONS: ("tensions", tensions)}.get(code, ("x", x))
            self.routing.raise_for(code, value, name)
        return xddot

    def _raise_for_shapes(self, x: FloatArray, xdot: FloatArray, tensions: FloatArray) -> None:
        """The error of :meth:`accelerations` for arguments of the wrong shape."""
        if tensions.shape != (self.n_cables,):
            raise RobotModelError(f"tensions must have shape ({self.n_cables},), got {tensions.shape}")
        for name, value in (("x", x), ("xdot", xdot)):
            if value.shape != (self.n_dof,):
                raise RobotModelError(f"{name} must be a single state of shape ({self.n_dof},) "
                                 f"({', '.join(self.dof_names)}), got {value.shape}")

    def _frame_motion(self, ship_state: ShipState | None) -> tuple[float, float, float, float, float, float, float]:
        """The kernels' description of frame A's motion and gravity: ``psi_A`` (rad), ``psi_A'`` (rad/s),
        ``psi_A''`` (rad/s^2), ``p_A''`` in N (m/s^2), ``g_N`` (m/s^2)."""
        gravity_y, gravity_z = self.gravity
        if ship_state is None:
            return 0.0, 0.0, 0.0, 0.0, 0.0, gravity_y, gravity_z
        acceleration = ship_state.acceleration
        return (float(ship_state.angle), float(ship_state.angular_velocity), float(ship_state.angular_acceleration),
                float(acceleration[0]), float(acceleration[1]), gravity_y, gravity_z)

    # ------------------------------------------------------------- geometry
    def anchor_points(self) -> FloatArray:
        """Cable anchors on frame A, ``(n_cables, 2)`` m."""
        return np.array([c.anchor for c in self.cables], dtype=float)

    def route_points(self, x: ArrayLike) -> list[FloatArray]:
        """Per cable, the polyline anchor -> pulleys -> end in frame A at pose ``x`` (for drawing).

        Parameters
        ----------
        x : array_like
            One pose ``(n_dof,)``: m, rad, frame A.

        Returns
        -------
        list of ndarray
            Per cable, ``(k, 2)`` points (y, z) in m.
        """
        x = self.layout.check_state("x", x)
        if x.ndim != 1:
            raise RobotModelError("route_points takes a single pose")
        centres, angles = self.layout.positions(x), self.layout.angles(x)
        out = []
        for cable in self.cables:
            points = [np.asarray(cable.anchor)]
            for node in cable.points:
                k = self.layout.body_index(node.body)
                points.append(centres[k] + rotate(angles[k], np.asarray(node.point)))
            out.append(np.array(points))
        return out

    def dof_index(self, names: Sequence[str]) -> list[int]:
        """Indices in ``x`` of the named coordinates.

        Parameters
        ----------
        names : sequence of str
            Coordinate names (``"y_c"``, ``"psi_b"``, ...).

        Returns
        -------
        list of int
        """
        return [self.layout.dof_index(name) for name in names]
