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

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from taut.robots.bodies import RigidBody
from taut.robots.layout import FloatArray, PlanarStateLayout, rotate
from taut.robots.routing import CableRoute, CompiledRouting
from taut.robots.ship import ShipState


@dataclass(frozen=True)
class CableRobot:
    """Rigid planar bodies driven by routed cables from a base frame A.

    Parameters
    ----------
    bodies
        The moving bodies, in state order (see :class:`PlanarStateLayout`).
    cables
        The cable routes, in tension order.
    gravity
        Gravitational acceleration in the inertial frame N, ``(g_y, g_z)`` m/s^2
        (frame N has ``z`` down, so ``(0, 9.81)`` is ordinary gravity).
    name
        A label for reports.
    """

    bodies: tuple[RigidBody, ...]
    cables: tuple[CableRoute, ...]
    gravity: tuple[float, float] = (0.0, 9.81)
    name: str = "robot"
    layout: PlanarStateLayout = field(init=False, repr=False, compare=False)
    routing: CompiledRouting = field(init=False, repr=False, compare=False)
    #: ``diag(M)``: each body's mass on its ``y, z`` rows, its inertia on its ``psi`` row (kg, kg m^2).
    mass_diagonal: FloatArray = field(init=False, repr=False, compare=False)
    # Constant pieces of D, per coordinate (see bias): the mass on position rows (0 on psi rows),
    # the inertia on psi rows (0 on position rows), indicators of the y and z rows, and the matrix
    # with x @ _perp = S p on every body's position rows.
    _translation_mass: FloatArray = field(init=False, repr=False, compare=False)
    _rotation_inertia: FloatArray = field(init=False, repr=False, compare=False)
    _y_rows: FloatArray = field(init=False, repr=False, compare=False)
    _z_rows: FloatArray = field(init=False, repr=False, compare=False)
    _perp: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "bodies", tuple(self.bodies))
        object.__setattr__(self, "cables", tuple(self.cables))
        gravity = np.asarray(self.gravity, dtype=float)
        if gravity.shape != (2,) or not np.all(np.isfinite(gravity)):
            raise ValueError(f"gravity must be a finite (g_y, g_z) pair in m/s^2, got {self.gravity!r}")
        object.__setattr__(self, "gravity", (float(gravity[0]), float(gravity[1])))
        layout = PlanarStateLayout(tuple(b.name for b in self.bodies), tuple(b.rotates for b in self.bodies))
        object.__setattr__(self, "layout", layout)
        object.__setattr__(self, "routing", CompiledRouting.build(layout, self.cables))
        n = layout.n_dof
        translation_mass, rotation_inertia = np.zeros(n), np.zeros(n)
        y_rows, z_rows, perp_matrix = np.zeros(n), np.zeros(n), np.zeros((n, n))
        for body, (y, z), psi in zip(self.bodies, layout.position_index, layout.angle_index):
            translation_mass[[y, z]] = body.mass
            y_rows[y], z_rows[z] = 1.0, 1.0
            perp_matrix[z, y], perp_matrix[y, z] = -1.0, 1.0   # S (p_y, p_z) = (-p_z, p_y)
            if psi is not None:
                rotation_inertia[psi] = body.inertia
        for name, value in (
            ("mass_diagonal", translation_mass + rotation_inertia),
            ("_translation_mass", translation_mass),
            ("_rotation_inertia", rotation_inertia),
            ("_y_rows", y_rows),
            ("_z_rows", z_rows),
            ("_perp", perp_matrix),
        ):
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
            Poses ``(..., n_dof)``: positions in m, angles in rad, frame A.

        Returns
        -------
        ndarray
        """
        return self.routing.structure_matrix(self.layout.check_state("x", x))

    # -------------------------------------------------------------- dynamics
    def mass_matrix(self) -> FloatArray:
        """Constant diagonal mass matrix ``M`` (kg, kg m^2), ``(n_dof, n_dof)``."""
        return np.diag(self.mass_diagonal)

    def bias(self, x: ArrayLike, xdot: ArrayLike, ship_state: ShipState | None = None) -> FloatArray:
        """``D(x, xdot, X_A)`` of eq. 14 (N, N m): gravity and every moving-frame term.

        Parameters
        ----------
        x, xdot
            Pose and velocity relative to frame A, shape ``(..., n_dof)``.
        ship_state
            Motion of frame A (``None``: A fixed in N).

        Returns
        -------
        numpy.ndarray
            ``(..., n_dof)``; force rows ``m (R_A^T p_A'' + psi_A'' S p
            - psi_A'^2 p + 2 psi_A' S p' - R_A^T g_N)``, rotation rows
            ``I psi_A''`` (see the module docstring for the derivation).
        """
        return self._bias(self.layout.check_state("x", x), self.layout.check_state("xdot", xdot), ship_state)

    def _bias(self, x: FloatArray, xdot: FloatArray, ship_state: ShipState | None) -> FloatArray:
        """:meth:`bias` of validated ``x``, ``xdot``."""
        state = ShipState.still() if ship_state is None else ship_state
        angle = float(state.angle)
        rate = float(state.angular_velocity)
        angular_acceleration = float(state.angular_acceleration)
        # R_A^T (p_A'' - g_N): base acceleration minus gravity, in frame A, on every body's (y, z) rows
        dy, dz = (np.asarray(state.acceleration, dtype=float) - self.gravity).tolist()
        c, s = math.cos(angle), math.sin(angle)
        translation = (c * dy + s * dz) * self._y_rows + (c * dz - s * dy) * self._z_rows
        specific = (
            translation
            + angular_acceleration * (x @ self._perp)
            - rate**2 * x
            + 2.0 * rate * (xdot @ self._perp)
        )
        # specific is not an acceleration on psi rows; _translation_mass is zero there
        return self._translation_mass * specific + self._rotation_inertia * angular_acceleration

    def accelerations(
        self, x: ArrayLike, xdot: ArrayLike, tensions: ArrayLike, ship_state: ShipState | None = None
    ) -> FloatArray:
        """``xdd = M^-1 (W(x) T - D(x, xdot, X_A))`` for one pose, ``(n_dof,)``.

        ``tensions`` (N) must have shape ``(n_cables,)`` and be finite.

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
        ValueError
            A wrong shape, or non-finite tensions.
        """
        tensions = np.asarray(tensions, dtype=float)
        if tensions.shape != (self.n_cables,):
            raise ValueError(f"tensions must have shape ({self.n_cables},), got {tensions.shape}")
        if not np.isfinite(tensions).all():
            raise ValueError(f"tensions contain NaN or inf: {tensions}")
        x = self.layout.check_state("x", x)
        if x.ndim != 1:
            raise ValueError(f"x must be a single pose of shape ({self.n_dof},), got {x.shape}")
        xdot = self.layout.check_state("xdot", xdot)
        wrench = self.routing.structure_matrix(x) @ tensions - self._bias(x, xdot, ship_state)
        return wrench / self.mass_diagonal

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
            raise ValueError("route_points takes a single pose")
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
