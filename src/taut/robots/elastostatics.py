"""Elasto-geometric statics of a spatial robot with elastic or sagging cables: the platform's stiffness, its
potential energy, and how far a load moves it.

A small motion of the platform ``dx = (dp, dtheta)`` (the reference point's
displacement and a rotation vector, base frame, ``R -> exp([dtheta]x) R``) moves
platform anchor ``i`` (lever ``r_i = R b_i``) by ``db_i = dp - [r_i]x dtheta =
J_i dx``.  With each cable's unstrained length held (the winches stand still),
its force on the platform ``f_i`` changes by ``-K_c,i db_i``
(:meth:`taut.cables.CableModel.end_stiffness`), and its moment ``r_i x f_i`` also
because the lever turns.  A constant force ``F`` (gravity on the platform's
mass at its centre of mass, a load at a point ``q``) contributes through its
lever only.  The **platform stiffness** ``K = -d(wrench)/dx`` (6x6; N/m, N/rad,
N m/m, N m/rad) is then

    K = sum_i J_i^T K_c,i J_i  -  sum_(cables and loads) [0 0; 0 [f]x [r]x],

the first sum symmetric, the second the tension-dependent term of the turning
levers; at an equilibrium (the forces' moments cancel) ``K`` is symmetric and it
is the Hessian of the potential energy ``U = sum_i U_i(b_i) - sum F . (p + R q)``
(:func:`potential_energy`).  The **elastic** part is each cable's stiffness
along its force, ``sum_i k_i J_i^T t_i t_i^T J_i`` (``t_i`` the unit force,
``k_i = t_i^T K_c,i t_i``: ``EA / L0`` for a straight cable); the **geometric**
part is the rest (the cables' transverse ``T / l`` and the levers' term).

Eigenvalues mix units; the **smallest stiffness** reported is the least
eigenvalue of the translational stiffness with the rotation free,
``K_tt - K_tr K_rr^-1 K_rt`` (N/m): the stiffness a force at ``P`` meets in its
weakest direction.

**Deflection.**  :func:`deflection` holds the unstrained lengths that give the
tensions ``T`` at a pose, finds the equilibrium without and with a load
(``scipy.optimize.root`` on the six equations of the wrench balance), and
reports the difference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from taut.errors import CableModelError, RobotModelError
from taut.robots.inertia import with_point_mass
from taut.robots.pose import Pose
from taut.robots.pose import finite_array as _finite_array
from taut.robots.spatial import SpatialRobot
from taut.typing import FloatArray

#: Tolerance of the equilibrium solve (scipy's xtol on (dp m, dtheta rad)).
EQUILIBRIUM_XTOL = 1e-13

#: Largest wrench residual (N, N m) accepted at a found equilibrium, relative to the platform's weight.
EQUILIBRIUM_RTOL = 1e-8


def _skew(v: FloatArray) -> FloatArray:
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return out


@dataclass(frozen=True)
class PlatformStiffness:
    """The platform's stiffness at a pose (module docstring); arrays carry a leading pose axis for a batch.

    Parameters
    ----------
    matrix : (6, 6) array
        ``K``, base frame, rows and columns ``(x, y, z, rx, ry, rz)``.
    elastic, geometric : (6, 6) arrays
        Its two parts, ``matrix = elastic + geometric``.
    eigenvalues : (6,) array
        Of the symmetric part of ``K``, ascending (mixed units).
    eigenvectors : (6, 6) array
        Columns, unit.
    translational : (3,) array
        Eigenvalues of the translational stiffness with the rotation free, ascending, N/m.
    translational_directions : (3, 3) array
        Columns, unit vectors (base frame).
    """

    matrix: FloatArray
    elastic: FloatArray
    geometric: FloatArray
    eigenvalues: FloatArray
    eigenvectors: FloatArray
    translational: FloatArray
    translational_directions: FloatArray

    @property
    def smallest(self) -> FloatArray:
        """The least translational stiffness, N/m (a float array, one per pose)."""
        return self.translational[..., 0]

    @property
    def smallest_direction(self) -> FloatArray:
        """The direction (base frame, unit) in which a force at ``P`` meets :attr:`smallest`."""
        return self.translational_directions[..., :, 0]


def _poses(pose: Pose) -> tuple[FloatArray, FloatArray]:
    if not isinstance(pose, Pose):
        raise RobotModelError(f"pose must be a taut.robots.Pose, got {type(pose).__name__}")
    return pose.position.reshape(-1, 3), pose.rotation.reshape(-1, 3, 3)


def _tensions(robot: SpatialRobot, tensions: ArrayLike, count: int) -> FloatArray:
    values = _finite_array("tensions", tensions)
    try:
        values = np.broadcast_to(values, (count, robot.n_cables))
    except ValueError:
        raise RobotModelError(f"tensions must have shape ({robot.n_cables},) or ({count}, {robot.n_cables}), got "
                              f"{values.shape}") from None
    return values


def _loads(robot: SpatialRobot, rotation: FloatArray, payload: float, payload_point: ArrayLike | None,
           load: ArrayLike | None, load_point: ArrayLike | None) -> list[tuple[FloatArray, FloatArray]]:
    """Constant forces on the platform as (force (3,), lever (K, 3)) pairs, base frame."""
    total, com, _ = with_point_mass(robot.mass, robot.center_of_mass, payload, payload_point)
    forces = [(total * robot.gravity, rotation @ com)]
    if load is not None:
        point = robot.center_of_mass if load_point is None else _finite_array("load_point", load_point, (3,))
        forces.append((_finite_array("load", load, (3,)), rotation @ point))
    return forces


def platform_stiffness(robot: SpatialRobot, pose: Pose, tensions: ArrayLike, *, payload: float = 0.0,
                       payload_point: ArrayLike | None = None) -> PlatformStiffness:
    """The stiffness of the platform held by cables of the robot's model at tensions ``tensions`` (module docstring).

    Each cable's unstrained length is the one that gives its tension at its
    platform anchor (:meth:`taut.cables.CableModel.unstrained_length`); gravity
    on the platform (and ``payload``) enters through its lever.

    Parameters
    ----------
    robot : SpatialRobot
        With elastic or sagging cables (``robot.with_cable_model(...)``).
    pose : Pose
        One pose or a batch (base frame).
    tensions : array_like
        (n,) or (N, n) tensions at the platform anchors, N (e.g. the allocation's).
    payload, payload_point
        As for :meth:`taut.robots.SpatialRobot.static_wrench` (a point mass, kg, in the platform frame).

    Returns
    -------
    PlatformStiffness

    Raises
    ------
    CableModelError
        Ideal cables (rigid: no stiffness), or a cable without equilibrium.
    RobotModelError
        Bad pose, tensions or payload.
    """
    position, rotation = _poses(pose)
    count = len(position)
    tension = _tensions(robot, tensions, count)
    model = robot.cable_model
    if model.name == "ideal":
        raise CableModelError("platform stiffness: ideal cables are rigid; give the robot an elastic or sagging "
                              "cable model (robot.with_cable_model, [cable] axial_stiffness)")
    lever = np.einsum("kij,nj->kni", rotation, robot.platform_anchors)
    ends = lever + position[:, None, :]
    lengths = model.unstrained_length(robot.frame_anchors, ends, tension)
    forces = model.end_forces(robot.frame_anchors, ends, lengths)[0]
    cable_k = model.end_stiffness(robot.frame_anchors, ends, lengths)
    J = np.concatenate([np.broadcast_to(np.eye(3), lever.shape + (3,)), -_skew(lever)], axis=-1)   # (K, n, 3, 6)
    cables = np.einsum("knai,knab,knbj->kij", J, cable_k, J)
    unit = forces / np.linalg.norm(forces, axis=-1)[..., None]
    axial = np.einsum("kna,knab,knb->kn", unit, cable_k, unit)
    elastic = np.einsum("kn,knai,kna,knb,knbj->kij", axial, J, unit, unit, J)
    turning = np.einsum("knab,knbc->kac", _skew(forces), _skew(lever))
    for force, arm in _loads(robot, rotation, payload, payload_point, None, None):
        turning = turning + _skew(np.broadcast_to(force, arm.shape)) @ _skew(arm)
    matrix = cables.copy()
    matrix[:, 3:, 3:] -= turning
    symmetric = 0.5 * (matrix + matrix.transpose(0, 2, 1))
    values, vectors = np.linalg.eigh(symmetric)
    tt, tr, rr = symmetric[:, :3, :3], symmetric[:, :3, 3:], symmetric[:, 3:, 3:]
    schur = tt - tr @ np.linalg.solve(rr, tr.transpose(0, 2, 1))
    t_values, t_vectors = np.linalg.eigh(0.5 * (schur + schur.transpose(0, 2, 1)))
    parts = (matrix, elastic, matrix - elastic, values, vectors, t_values, t_vectors)
    if not pose.is_batch:
        parts = tuple(part[0] for part in parts)
    return PlatformStiffness(*parts)


def _cable_wrench(robot: SpatialRobot, position: FloatArray, rotation: FloatArray,
                  lengths: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The cables' wrench (6,) at one pose with unstrained lengths held, and their tensions at the platform (n,)."""
    lever = rotation @ robot.platform_anchors.T
    forces = robot.cable_model.end_forces(robot.frame_anchors, (lever + position[:, None]).T, lengths)[0]
    wrench = np.concatenate([forces.sum(axis=0), np.cross(lever.T, forces).sum(axis=0)])
    return wrench, np.linalg.norm(forces, axis=1)


def potential_energy(robot: SpatialRobot, pose: Pose, unstrained_lengths: ArrayLike, *, payload: float = 0.0,
                     payload_point: ArrayLike | None = None, load: ArrayLike | None = None,
                     load_point: ArrayLike | None = None) -> float:
    """``U = sum_i U_i(b_i) - sum F . (p + R q)``: the cables' energies and the work potential of constant forces, J.

    Parameters
    ----------
    robot : SpatialRobot
        With elastic or sagging cables.
    pose : Pose
        One pose (base frame).
    unstrained_lengths : array_like
        (n,) m.
    payload, payload_point
        As for :meth:`taut.robots.SpatialRobot.static_wrench` (a point mass, kg, in the platform frame).
    load : array_like, optional
        (3,) a constant force, N, base frame, at ``load_point``.
    load_point : array_like, optional
        (3,) platform frame, m (default the centre of mass).

    Returns
    -------
    float
    """
    position, rotation = _poses(pose)
    ends = (rotation[0] @ robot.platform_anchors.T).T + position[0]
    energy = float(np.sum(robot.cable_model.potential_energy(robot.frame_anchors, ends, unstrained_lengths)))
    for force, arm in _loads(robot, rotation, payload, payload_point, load, load_point):
        energy -= float(force @ (position[0] + arm[0]))
    return energy


@dataclass(frozen=True)
class Deflection:
    """How far a load moves the platform with the unstrained lengths held (:func:`deflection`).

    Parameters
    ----------
    unloaded, loaded : Pose
        The equilibria without and with the load.
    displacement : (3,) array
        Of the reference point, m, base frame.
    rotation : (3,) array
        Rotation vector from the unloaded to the loaded orientation, rad, base frame.
    unstrained_lengths : (n,) array
        The lengths held, m.
    tensions_unloaded, tensions_loaded : (n,) arrays
        Tensions at the platform anchors, N.
    linear : (6,) array
        ``K^-1 (load's wrench)`` at the unloaded equilibrium (m, rad): the first-order prediction.
    """

    unloaded: Pose
    loaded: Pose
    displacement: FloatArray
    rotation: FloatArray
    unstrained_lengths: FloatArray
    tensions_unloaded: FloatArray
    tensions_loaded: FloatArray
    linear: FloatArray


def _equilibrium(robot: SpatialRobot, start: Pose, lengths: FloatArray, payload: float,
                 payload_point: ArrayLike | None, load: ArrayLike | None,
                 load_point: ArrayLike | None) -> tuple[Pose, FloatArray]:
    """The pose near ``start`` where the cables (lengths held) balance gravity and the load."""
    from scipy.optimize import root

    p0, R0 = start.position, Rotation.from_matrix(start.rotation)

    def pose_of(x: FloatArray) -> tuple[FloatArray, FloatArray]:
        return p0 + x[:3], (Rotation.from_rotvec(x[3:]) * R0).as_matrix()

    def imbalance(x: FloatArray) -> FloatArray:
        position, rotation = pose_of(x)
        wrench = _cable_wrench(robot, position, rotation, lengths)[0]
        for force, arm in _loads(robot, rotation[None], payload, payload_point, load, load_point):
            wrench = wrench + np.concatenate([force, np.cross(arm[0], force)])
        return wrench

    solution = root(imbalance, np.zeros(6), method="hybr", options={"xtol": EQUILIBRIUM_XTOL})
    residual = float(np.abs(imbalance(solution.x)).max())
    scale = robot.mass * float(np.linalg.norm(robot.gravity)) + (0.0 if load is None else float(np.linalg.norm(load)))
    if residual > EQUILIBRIUM_RTOL * max(scale, 1.0):
        raise CableModelError(f"deflection: no equilibrium found near the pose (wrench residual {residual:.3g}; "
                              f"{solution.message})")
    position, rotation = pose_of(solution.x)
    return Pose(position, rotation), _cable_wrench(robot, position, rotation, lengths)[1]


def deflection(robot: SpatialRobot, pose: Pose, tensions: ArrayLike, load: ArrayLike,
               load_point: ArrayLike | None = None, *, payload: float = 0.0,
               payload_point: ArrayLike | None = None) -> Deflection:
    """The platform's motion under ``load`` with the unstrained lengths that give ``tensions`` at ``pose`` held.

    Parameters
    ----------
    robot : SpatialRobot
        With elastic or sagging cables.
    pose : Pose
        One pose (base frame); the cables' unstrained lengths are set here.
    tensions : array_like
        (n,) tensions at the platform anchors at ``pose``, N (e.g. the allocation of the static wrench).
    load : array_like
        (3,) a constant force, N, base frame.
    load_point : array_like, optional
        (3,) where it acts, platform frame, m (default the centre of mass).
    payload : float
        A point mass (kg) carried throughout, at ``payload_point`` (platform frame, default the centre of mass).
    payload_point : array_like, optional
        (3,) m.

    Returns
    -------
    Deflection

    Raises
    ------
    CableModelError
        Ideal cables, or no equilibrium found.
    RobotModelError
        Bad pose, tensions or load.
    """
    if not isinstance(pose, Pose) or pose.is_batch:
        raise RobotModelError("pose: deflection takes one taut.robots.Pose")
    if robot.cable_model.name == "ideal":
        raise CableModelError("deflection: ideal cables are rigid; give the robot an elastic or sagging cable model")
    tension = _tensions(robot, tensions, 1)[0]
    ends = (pose.rotation @ robot.platform_anchors.T).T + pose.position
    lengths = robot.cable_model.unstrained_length(robot.frame_anchors, ends, tension)
    unloaded, before = _equilibrium(robot, pose, lengths, payload, payload_point, None, None)
    loaded, after = _equilibrium(robot, unloaded, lengths, payload, payload_point, load, load_point)
    force = _finite_array("load", load, (3,))
    arm = unloaded.rotation @ (robot.center_of_mass if load_point is None else _finite_array("load_point",
                                                                                           load_point, (3,)))
    stiffness = platform_stiffness(robot, unloaded, before, payload=payload, payload_point=payload_point).matrix
    linear = np.linalg.solve(stiffness, np.concatenate([force, np.cross(arm, force)]))
    turn = (Rotation.from_matrix(loaded.rotation) * Rotation.from_matrix(unloaded.rotation).inv()).as_rotvec()
    return Deflection(unloaded, loaded, loaded.position - unloaded.position, turn, lengths, before, after, linear)
