"""Spatial cable robots: one rigid platform on SE(3) held by n >= 6 straight cables.

Conventions (docs/spatial.md):

* the **base frame** is fixed; every vector is given in base-frame
  coordinates unless it says "platform frame";
* the **platform frame** has its origin at the platform's reference point
  ``P`` (the point the pose positions, CASPR's "joint" location) and turns with
  the platform; a :class:`Pose` is ``(p, R)`` with ``p`` the position of ``P``
  (m) and ``R`` the rotation matrix base <- platform (``x_base = p + R x_platform``);
* cable ``i`` runs straight from its **frame anchor** ``a_i`` (base frame) to
  its **platform anchor** ``b_i`` (platform frame); its length is
  ``l_i = |a_i - p - R b_i|`` and ``u_i = (a_i - p - R b_i) / l_i`` is the unit
  vector from the platform anchor to the frame anchor (the direction in which
  the cable pulls the platform).  A cable may instead leave over a swivel
  pulley whose entry point is ``a_i`` (:mod:`taut.robots.pulleys`): then its
  length includes the wrap and ``u_i`` points to where it leaves the pulley;
* column ``i`` of the **structure matrix** is ``[u_i; (R b_i) x u_i]``, so
  ``W T`` is the wrench the cables apply to the platform: force (N), then
  moment about ``P`` (N m), both in base-frame coordinates.  By virtual work
  ``W = -(dl/dxi)^T`` with ``xi = (v_P, omega)`` the platform twist (velocity
  of ``P`` and angular velocity, base frame): ``dl_i = -u_i . (v_P dt + omega dt x R b_i)``.

Mass, centre of mass and inertia (about the centre of mass, platform-frame
axes) are stored and checked for Newton-Euler dynamics; kinematics, statics
and workspaces do not need the inertia.

**Cable models.**  ``robot.cable`` (:class:`~taut.cables.CableProperties`, a
robot file's ``[cable]`` table) says whether the cables are ideal, elastic or
sagging (docs/cables.md).  A straight cable pulls along ``u_i`` whatever its
tension; a sagging one along the direction of its force at the platform, which
depends on its tension: ``structure_matrix(pose, tensions)`` puts that direction
in place of ``u_i`` (:meth:`taut.cables.CableModel.direction`), the moment row
keeping the lever ``R b_i``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from taut.cables.properties import CableProperties
from taut.errors import RobotModelError, RobotTypeError
from taut.robots.cable_checks import first_coincident_pair, tension_limits
from taut.robots.gravity import SPATIAL_GRAVITY
from taut.robots.inertia import check_inertia, with_point_mass
from taut.robots.pose import Pose, finite_array
from taut.robots.pulleys import CableExits, SwivelPulleys
from taut.robots.spatial_kernels import MIN_CABLE_LENGTH, cable_lengths, structure_matrices
from taut.typing import FloatArray

if TYPE_CHECKING:
    from taut.cables.base import CableModel
    from taut.robots.forward_kinematics import ForwardKinematicsResult

#: Anchors closer than this (m) count as the same point.
COINCIDENT_TOL = 1e-9

#: Names of a platform's coordinates: position (m), rotation vector (rad), base frame; also the rows of ``W``.
SPATIAL_COORDINATES = ("x", "y", "z", "rx", "ry", "rz")


@dataclass(frozen=True, init=False, eq=False)
class SpatialRobot:
    """A 6-DOF platform driven by n >= 6 straight cables from fixed frame anchors.

    Parameters
    ----------
    frame_anchors : (n, 3) array
        ``a_i``, cable exit points in the base frame, m.
    platform_anchors : (n, 3) array
        ``b_i``, cable attachment points in the platform frame (origin at the
        reference point ``P``), m.
    mass : float
        Platform mass, kg (> 0).
    center_of_mass : (3,) array
        Centre of mass in the platform frame, m.
    inertia : (3, 3) array or None
        Inertia tensor about the centre of mass, platform-frame axes, kg m^2
        (symmetric positive definite, principal moments obeying the triangle
        inequality).  ``None``: unknown (kinematics, statics and workspaces do
        not need it; dynamics will refuse to run without it).
    t_min, t_max : float or (n,) array
        Tension limits per cable, N: ``0 <= t_min <= t_max``, ``t_max`` may be inf.
    gravity : (3,) array
        Gravitational acceleration in the base frame (the inertial frame N when the
        base moves), m/s^2; default :data:`~taut.robots.gravity.SPATIAL_GRAVITY`,
        ``(0, 0, -9.81)``: the base frame's ``z`` points up (:mod:`taut.robots`).
    name : str
        A label for reports.
    cable_names : sequence of str, optional
        One unique name per cable (default ``"1"``..``"n"``).
    pulleys : SwivelPulleys, optional
        A swivel pulley per cable (radius 0: none on that cable) whose entry points are the frame
        anchors; None: every cable runs straight from its frame anchor.
    cable : CableProperties, optional
        The cables' model and data (default: ideal cables without data).

    Raises
    ------
    RobotModelError
        Naming the field: fewer than 6 cables, shapes that disagree, NaN/inf,
        two cables with the same frame and platform anchors, all frame or all
        platform anchors on one line (or point: the platform's rotation could
        not be controlled), non-positive mass, an inertia that is not a rigid
        body's, negative or inverted tension limits.
    """

    frame_anchors: FloatArray
    platform_anchors: FloatArray
    mass: float
    center_of_mass: FloatArray
    inertia: FloatArray | None
    t_min: FloatArray
    t_max: FloatArray
    gravity: FloatArray
    name: str
    cable_names: tuple[str, ...]
    pulleys: SwivelPulleys | None
    cable: CableProperties
    #: The platform anchors as columns (3, n), as the kernels take them.
    _platform_columns: FloatArray = field(init=False, repr=False, compare=False)

    def __init__(self, frame_anchors: ArrayLike, platform_anchors: ArrayLike, mass: float,
                 center_of_mass: ArrayLike = (0.0, 0.0, 0.0), inertia: ArrayLike | None = None,
                 t_min: ArrayLike = 0.0, t_max: ArrayLike = np.inf, gravity: ArrayLike = SPATIAL_GRAVITY,
                 *, name: str = "robot", cable_names: Sequence[str] | None = None,
                 pulleys: SwivelPulleys | None = None, cable: CableProperties | None = None) -> None:
        frame = finite_array("frame_anchors", frame_anchors)
        if frame.ndim != 2 or frame.shape[1] != 3:
            raise RobotModelError(f"frame_anchors must have shape (n, 3), got {frame.shape}")
        n = frame.shape[0]
        if n < 6:
            raise RobotModelError(f"frame_anchors: a spatial platform needs at least 6 cables, got {n}")
        platform = finite_array("platform_anchors", platform_anchors, (n, 3))
        names = tuple(str(k + 1) for k in range(n)) if cable_names is None else tuple(cable_names)
        if len(names) != n or len(set(names)) != n or not all(isinstance(s, str) and s for s in names):
            raise RobotModelError(f"cable_names must be {n} unique non-empty strings, got {list(names)}")
        pair = first_coincident_pair(np.stack([frame, platform], axis=1), COINCIDENT_TOL)
        if pair is not None:
            i, j = pair
            raise RobotModelError(f"cables {names[i]!r} and {names[j]!r} have coincident frame anchors "
                                  "and coincident platform anchors: the same cable twice")
        for label, points in (("frame_anchors", frame), ("platform_anchors", platform)):
            spread = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
            if spread[1] <= COINCIDENT_TOL:
                shape = "coincident" if spread[0] <= COINCIDENT_TOL else "collinear"
                raise RobotModelError(f"{label} are all {shape}: the cables cannot exert every moment on the "
                                      "platform (the structure matrix has rank < 6 at every pose)")
        mass_value = float(finite_array("mass", mass, ()))
        if mass_value <= 0.0:
            raise RobotModelError(f"mass must be > 0 kg, got {mass_value}")
        com = finite_array("center_of_mass", center_of_mass, (3,))
        tensor = None if inertia is None else check_inertia("inertia", inertia)
        lo, hi = tension_limits(t_min, t_max, names)
        g = finite_array("gravity", gravity, (3,))
        if pulleys is not None and (not isinstance(pulleys, SwivelPulleys) or pulleys.radii.shape != (n,)):
            raise RobotModelError(f"pulleys must be a taut.robots.pulleys.SwivelPulleys of {n} cables, "
                                  f"got {pulleys!r}")
        for value in (frame, platform, com, lo, hi, g) + (() if tensor is None else (tensor,)):
            value.setflags(write=False)
        if cable is not None and not isinstance(cable, CableProperties):
            raise RobotModelError(f"cable must be a taut.cables.CableProperties, got {type(cable).__name__}")
        fields: dict[str, object] = {
            "frame_anchors": frame, "platform_anchors": platform, "mass": mass_value, "center_of_mass": com,
            "inertia": tensor, "t_min": lo, "t_max": hi, "gravity": g, "name": str(name), "cable_names": names,
            "pulleys": None if pulleys is None or not pulleys.radii.any() else pulleys,
            "cable": CableProperties() if cable is None else cable}
        for key, item in fields.items():
            object.__setattr__(self, key, item)
        columns = np.ascontiguousarray(platform.T)
        columns.setflags(write=False)
        object.__setattr__(self, "_platform_columns", columns)

    @property
    def n_cables(self) -> int:
        """Number of cables n."""
        return int(self.frame_anchors.shape[0])

    @property
    def n_dof(self) -> int:
        """Degrees of freedom of the platform, 6."""
        return 6

    @property
    def dof_names(self) -> list[str]:
        """The platform's coordinates, ``x, y, z`` (m) and the rotation vector's ``rx, ry, rz`` (rad), base
        frame: the names of the twist's components and of the rows of ``W``."""
        return list(SPATIAL_COORDINATES)

    @property
    def redundancy(self) -> int:
        """``r = n - 6``: the dimension of the null space of a full-rank structure matrix."""
        return self.n_cables - 6

    @property
    def cable_model(self) -> CableModel:
        """The model of :attr:`cable` for this robot's gravity (:class:`~taut.cables.CableModel`)."""
        model = self.__dict__.get("_cable_model")
        if model is None:
            model = self.cable.cable_model(self.gravity)
            object.__setattr__(self, "_cable_model", model)
        return model

    def with_cable_model(self, model: str) -> SpatialRobot:
        """The same robot with its cables modelled as ``model`` (the data of :attr:`cable` must suffice).

        Parameters
        ----------
        model : {"ideal", "elastic", "sagging"}
            The cable model.

        Returns
        -------
        SpatialRobot

        Raises
        ------
        CableModelError
            If the robot's cable data lack what the model needs.
        """
        return replace(self, cable=self.cable.with_model(model))  # type: ignore[arg-type]

    # ------------------------------------------------------------ kinematics
    def _cable_error(self, position: FloatArray, rotation: FloatArray, code: int, batch: bool) -> RobotModelError:
        """The error of :func:`structure_matrices`' or :func:`cable_lengths`' ``code`` (a short cable)."""
        k, i = divmod(code, self.n_cables)
        length = np.empty((1, self.n_cables))
        cable_lengths(position[k:k + 1], rotation[k:k + 1], self.frame_anchors, self._platform_columns, length)
        where = f"pose {k}: " if batch else ""
        return RobotModelError(f"{where}cable {self.cable_names[i]!r} has length {length[0, i]:.3g} m: its "
                               "platform anchor sits on its frame anchor and its direction is undefined")

    def _cables(self, position: FloatArray, rotation: FloatArray, batch: bool) -> tuple[FloatArray, CableExits]:
        """``(lever R b_i, the cables' route)``: (K, 3, n) and, in the route, the vector from each platform
        anchor to its cable's exit point (the frame anchor, or where the cable leaves its pulley) (K, 3, n),
        its free length and the whole length (K, n)."""
        rotation = rotation.reshape(-1, 3, 3)
        position = position.reshape(-1, 3)
        lever = rotation @ self.platform_anchors.T
        cable = self.frame_anchors.T - position[:, :, None] - lever
        if self.pulleys is None:
            length = np.sqrt(np.einsum("kin,kin->kn", cable, cable))
            route = CableExits(cable, length, length)
        else:
            route = self.pulleys.route(cable, batch)
        short = route.free < MIN_CABLE_LENGTH
        if short.any():
            k, i = (int(v) for v in np.argwhere(short)[0])
            where = f"pose {k}: " if batch else ""
            raise RobotModelError(f"{where}cable {self.cable_names[i]!r} has length {route.free[k, i]:.3g} m: its "
                                  "platform anchor sits on its frame anchor and its direction is undefined")
        return lever, route

    @staticmethod
    def _pose(pose: Pose) -> Pose:
        if not isinstance(pose, Pose):
            raise RobotTypeError(f"pose must be a taut.robots.Pose, got {type(pose).__name__}")
        return pose

    def lengths(self, pose: Pose) -> FloatArray:
        """Cable lengths ``|a_i - p - R b_i|`` in m: (n,) for one pose, (N, n) for a batch.

        Parameters
        ----------
        pose : Pose
            One pose or a batch (base frame).

        Returns
        -------
        ndarray
        """
        pose = self._pose(pose)
        if self.pulleys is None:
            position, rotation = pose.position.reshape(-1, 3), pose.rotation.reshape(-1, 3, 3)
            length = np.empty((position.shape[0], self.n_cables))
            code = cable_lengths(position, rotation, self.frame_anchors, self._platform_columns, length)
            if code >= 0:
                raise self._cable_error(position, rotation, code, pose.is_batch)
        else:
            length = self._cables(pose.position, pose.rotation, pose.is_batch)[1].lengths
        return length if pose.is_batch else length[0]

    def structure_matrix(self, pose: Pose, tensions: ArrayLike | None = None) -> FloatArray:
        """``W`` with column i ``[u_i; (R b_i) x u_i]``: (6, n) for one pose, (N, 6, n) for a batch.

        Force rows in N per N of tension, moment rows (about ``P``) in N m per
        N, base-frame coordinates; ``W = -(dl/dxi)^T`` (module docstring).

        Parameters
        ----------
        pose : Pose
            One pose or a batch (base frame).
        tensions : array_like, optional
            (n,) or (N, n) tensions at the platform anchors, N.  Sagging cables
            then pull along the direction of their force at the platform at
            these tensions (module docstring); ideal and elastic cables ignore
            them.  None: the chords ``u_i``.

        Returns
        -------
        ndarray

        Raises
        ------
        RobotModelError
            If a cable has zero length at a pose (its direction is undefined), or the tensions' shape is wrong.
        CableModelError
            If a sagging cable has no equilibrium at its tension.
        """
        pose = self._pose(pose)
        W = self._structure_matrix(pose.position, pose.rotation, pose.is_batch, tensions)
        return W if pose.is_batch else W[0]

    def lengths_at(self, position: FloatArray, rotation: FloatArray) -> FloatArray:
        """:meth:`lengths` (n,) at one position and rotation held as arrays, without a :class:`Pose` (as
        :meth:`structure_matrix_at`: the rotation is taken as orthonormal).

        Parameters
        ----------
        position : ndarray
            (3,) ``p``, m (base frame).
        rotation : ndarray
            (3, 3) ``R``, base <- platform.

        Returns
        -------
        ndarray
            (n,) m.

        Raises
        ------
        RobotModelError
            If a cable has zero length at the pose, or a platform anchor lies on its pulley's swivel axis or
            inside its pulley.
        """
        return self._cables(position, rotation, False)[1].lengths[0]

    def structure_matrix_at(self, position: FloatArray, rotation: FloatArray,
                            tensions: ArrayLike | None = None) -> FloatArray:
        """:meth:`structure_matrix` (6, n) at one position and rotation held as arrays, without a :class:`Pose`.

        For callers whose rotation is orthonormal by construction (an
        integrator's stage, a rotation scipy made from a quaternion): the checks
        of :class:`Pose` are skipped, those of the cables (zero length) are not.

        Parameters
        ----------
        position, rotation
            As for :meth:`lengths_at`.
        tensions : array_like, optional
            (n,) tensions at the platform anchors, N (as for :meth:`structure_matrix`).

        Returns
        -------
        ndarray
            (6, n): force rows N per N, moment rows (about ``P``) N m per N, base frame.

        Raises
        ------
        RobotModelError
            If a cable has zero length at the pose.
        CableModelError
            If a sagging cable has no equilibrium at its tension.
        """
        return self._structure_matrix(position, rotation, False, tensions)[0]

    def _structure_matrix(self, position: FloatArray, rotation: FloatArray, batch: bool = False,
                          tensions: ArrayLike | None = None) -> FloatArray:
        """:meth:`structure_matrix` (K, 6, n) of checked ``position`` (3,) or (K, 3) and ``rotation``
        (3, 3) or (K, 3, 3)."""
        if self.pulleys is None and (tensions is None or self.cable.model != "sagging"):
            position, rotation = position.reshape(-1, 3), rotation.reshape(-1, 3, 3)
            W = np.empty((position.shape[0], 6, self.n_cables))
            code = structure_matrices(position, rotation, self.frame_anchors, self._platform_columns, W)
            if code >= 0:
                raise self._cable_error(position, rotation, code, batch)
            return W
        lever, route = self._cables(position, rotation, batch)
        W = np.empty((lever.shape[0], 6, self.n_cables))
        unit = np.divide(route.exits, route.free[:, None, :], out=W[:, 0:3, :])
        if tensions is not None and self.cable.model == "sagging":
            # the cable model's hook: the direction of each cable's force at its platform anchor (a cable
            # without tension keeps its chord: its column multiplies zero); a cable hangs from where it
            # leaves its pulley (its frame anchor without one)
            try:
                pull = np.broadcast_to(np.asarray(tensions, dtype=float), route.free.shape)
            except ValueError:
                raise RobotModelError(f"tensions must have shape ({self.n_cables},) or ({route.free.shape[0]}, "
                                      f"{self.n_cables}), got {np.shape(tensions)}") from None
            pulled = pull > 0.0
            ends = np.broadcast_to(position.reshape(-1, 1, 3) + lever.transpose(0, 2, 1), pull.shape + (3,))
            starts = ends + route.exits.transpose(0, 2, 1)
            directions = unit.transpose(0, 2, 1)
            directions[pulled] = self.cable_model.direction(starts[pulled], ends[pulled], pull[pulled])
        W[:, 3, :] = lever[:, 1] * unit[:, 2] - lever[:, 2] * unit[:, 1]
        W[:, 4, :] = lever[:, 2] * unit[:, 0] - lever[:, 0] * unit[:, 2]
        W[:, 5, :] = lever[:, 0] * unit[:, 1] - lever[:, 1] * unit[:, 0]
        return W

    def with_pulleys(self, axes: ArrayLike, radii: ArrayLike) -> SpatialRobot:
        """This robot with a swivel pulley on each cable, entered at its frame anchor
        (:class:`~taut.robots.pulleys.SwivelPulleys`).

        Parameters
        ----------
        axes : array_like
            (n, 3) or (3,) for every cable: the direction in which each cable arrives at its frame anchor
            (base frame).
        radii : array_like
            (n,) or one for every cable, m (0: no pulley on that cable).

        Returns
        -------
        SpatialRobot
        """
        n = self.n_cables
        pulleys = SwivelPulleys(np.broadcast_to(np.asarray(axes, dtype=float), (n, 3)),
                                np.broadcast_to(np.asarray(radii, dtype=float), (n,)), self.cable_names)
        return SpatialRobot(self.frame_anchors, self.platform_anchors, self.mass, self.center_of_mass, self.inertia,
                            self.t_min, self.t_max, self.gravity, name=self.name, cable_names=self.cable_names,
                            pulleys=pulleys, cable=self.cable)

    def forward_kinematics(self, lengths: ArrayLike, guess: Pose | None = None,
                           **options: Any) -> ForwardKinematicsResult:
        """The pose(s) with these cable lengths, least squares over the cables
        (:func:`taut.robots.forward_kinematics.spatial_forward_kinematics`).

        Parameters
        ----------
        lengths : array_like
            (n,) or (N, n), m.
        guess : Pose, optional
            Where to start (None: from the lengths alone).
        **options
            ``tolerance``, ``max_iterations``, ``restart_residual``.

        Returns
        -------
        ForwardKinematicsResult
            Pose, length residual, iterations and status of each solve.
        """
        from taut.robots.forward_kinematics import spatial_forward_kinematics

        return spatial_forward_kinematics(self, lengths, guess, **options)

    def length_rates(self, pose: Pose, twist: ArrayLike) -> FloatArray:
        """``l' = -W^T t`` (m/s) for the twist ``(v_P, omega)`` (m/s, rad/s, base frame)
        (:func:`taut.robots.kinematics.length_rates`).

        Parameters
        ----------
        pose : Pose
            One pose or a batch.
        twist : array_like
            (6,) or (N, 6): m/s, rad/s, base frame.

        Returns
        -------
        ndarray
            (n,) or (N, n).
        """
        from taut.robots.kinematics import length_rates

        return length_rates(self, pose, twist)

    def length_accelerations(self, pose: Pose, twist: ArrayLike, twist_rate: ArrayLike) -> FloatArray:
        """``l''`` (m/s^2) for the twist and its rate (:func:`taut.robots.kinematics.length_accelerations`).

        Parameters
        ----------
        pose, twist
            As for :meth:`length_rates`.
        twist_rate : array_like
            (6,) or (N, 6): m/s^2, rad/s^2.

        Returns
        -------
        ndarray
            As :meth:`length_rates`.
        """
        from taut.robots.kinematics import length_accelerations

        return length_accelerations(self, pose, twist, twist_rate)

    def cable_distances(self, pose: Pose) -> FloatArray:
        """Least distances between the straight cables, and from each cable to the platform's hull, m.

        Entry ``(i, j)`` is the distance between cables ``i`` and ``j``, entry
        ``(i, i)`` that between cable ``i`` and the convex hull of the platform
        anchors other than its own (:mod:`taut.robots.interference`).

        Parameters
        ----------
        pose : Pose
            As for :meth:`lengths`.

        Returns
        -------
        ndarray
            (n, n) for one pose, (N, n, n) for a batch, symmetric.
        """
        from taut.robots.interference import cable_distances

        pose = self._pose(pose)
        position, rotation = pose.position.reshape(-1, 3), pose.rotation.reshape(-1, 3, 3)
        distances = cable_distances(self.frame_anchors, self.platform_anchors, position, rotation)
        return distances if pose.is_batch else distances[0]

    def anchor_points(self, pose: Pose) -> FloatArray:
        """Platform anchors in the base frame, ``p + R b_i`` (m): (n, 3) or (N, n, 3).

        Parameters
        ----------
        pose : Pose
            As for :meth:`lengths`.

        Returns
        -------
        ndarray
        """
        points = np.einsum("...ij,nj->...ni", pose.rotation, self.platform_anchors) + pose.position[..., None, :]
        return points

    # --------------------------------------------------------------- statics
    def static_wrench(self, pose: Pose, payload: float = 0.0, payload_point: ArrayLike | None = None) -> FloatArray:
        """The wrench ``W T`` must supply to hold the platform (and a payload) at rest: (6,) or (N, 6).

        ``-[M g; (R c) x (M g)]`` (N, N m about ``P``, base frame) with ``M``
        the platform mass plus ``payload`` (kg, a point mass at
        ``payload_point`` in the platform frame, default the centre of mass)
        and ``c`` their joint centre of mass.

        Parameters
        ----------
        pose : Pose
            One pose or a batch (base frame).
        payload : float
            A point mass, kg.
        payload_point : array_like, optional
            (3,) where it sits, platform frame, m (default the centre of mass).

        Returns
        -------
        ndarray

        Raises
        ------
        RobotModelError
            If ``payload`` is negative or not finite, or ``payload_point`` is not a finite (3,) vector.
        """
        total, com, _ = with_point_mass(self.mass, self.center_of_mass, payload, payload_point)
        weight = total * self.gravity
        lever = pose.rotation @ com
        moment = np.cross(lever, weight)
        force = np.broadcast_to(weight, moment.shape)
        return -np.concatenate([force, moment], axis=-1)
