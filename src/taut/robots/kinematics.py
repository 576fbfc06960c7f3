"""Kinematics to and from cable lengths at first and second order: how encoder noise moves the pose, and the
length rates and accelerations of a motion.

The Jacobian of the lengths is ``-W^T``, the transposed structure matrix of
the robot's statics, in its twist coordinates (spatial: ``(dp, dphi)``, base
frame; planar: ``dx``).  Forward kinematics is :mod:`taut.robots.forward_kinematics`;
docs/kinematics.md has the equations.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from taut.errors import KinematicsError
from taut.robots.kinematics_kernels import SINGULAR_RATIO
from taut.robots.pose import Pose
from taut.robots.spatial import SpatialRobot
from taut.typing import FloatArray

if TYPE_CHECKING:
    from taut.robots.robot import PlanarRobot


def _length_covariance(length_covariance: ArrayLike, n: int) -> FloatArray:
    try:
        value = np.array(length_covariance, dtype=float)
    except (TypeError, ValueError):
        raise KinematicsError(f"length_covariance must be numeric, got {length_covariance!r}") from None
    if value.ndim == 0:
        value = np.full(n, float(value))
    if value.ndim == 1 and value.shape == (n,):
        value = np.diag(value)
    if value.shape != (n, n) or not np.all(np.isfinite(value)):
        raise KinematicsError(f"length_covariance must be a variance (m^2), {n} variances or a ({n}, {n}) "
                              f"matrix, finite, got shape {value.shape}")
    if np.any(np.linalg.eigvalsh(0.5 * (value + value.T)) < -1e-12 * max(float(np.abs(value).max()), 1e-300)):
        raise KinematicsError("length_covariance must be positive semi-definite")
    return value


def pose_covariance(robot: SpatialRobot | PlanarRobot, pose: Pose | ArrayLike,
                    length_covariance: ArrayLike) -> FloatArray:
    """The covariance of the forward-kinematics pose for a given covariance of the measured lengths.

    To first order the least-squares pose moves by ``dx = G dl`` with
    ``G = (J^T J)^-1 J^T = -(W W^T)^-1 W`` (``J = -W^T``), so
    ``cov(x) = G cov(l) G^T``; for independent lengths of variance ``s^2``,
    ``s^2 (W W^T)^-1``.  The eigenvectors of the result are the directions
    in which an encoder error moves the pose most.

    Parameters
    ----------
    robot : SpatialRobot or PlanarRobot
    pose : Pose or array_like
        One pose (spatial) or state ``x`` (planar, frame A).
    length_covariance : array_like
        m^2: one variance for every cable, one per cable (n,), or an (n, n) matrix.

    Returns
    -------
    ndarray
        (6, 6) over ``(dp, dphi)`` (m, rad, base frame) for a spatial robot; (n_dof, n_dof) over ``dx``
        for a planar one.

    Raises
    ------
    KinematicsError
        A covariance of the wrong shape, not finite or not positive semi-definite.
    RankDeficientError
        ``W`` has rank below the degrees of freedom there (the pose is not determined by the lengths).
    """
    from taut.errors import RankDeficientError

    W = robot.structure_matrix(pose)  # type: ignore[arg-type]
    if np.ndim(W) != 2:
        raise KinematicsError("pose_covariance takes a single pose")
    covariance = _length_covariance(length_covariance, robot.n_cables)
    normal = W @ W.T
    singular = np.linalg.svd(W, compute_uv=False)
    if singular[-1] <= SINGULAR_RATIO * singular[0]:
        raise RankDeficientError(f"W has rank < {W.shape[0]} at this pose: the lengths do not determine it")
    gain = -np.linalg.solve(normal, W)
    result: FloatArray = gain @ covariance @ gain.T
    return 0.5 * (result + result.T)


# ---------------------------------------------------------- rates of length
def length_rates(robot: SpatialRobot | PlanarRobot, pose: Pose | ArrayLike, velocity: ArrayLike) -> FloatArray:
    """Cable length rates ``l' = -W^T t`` (m/s): virtual work read backwards.

    Parameters
    ----------
    robot : SpatialRobot or PlanarRobot
    pose : Pose or array_like
        Spatial: a pose or a batch; planar: states ``(..., n_dof)`` (frame A).
    velocity : array_like
        Spatial: the twist ``(v_P, omega)`` (6,) or (N, 6), m/s and rad/s, base frame; planar: ``xdot``
        ``(..., n_dof)``.

    Returns
    -------
    ndarray
        (n,) or (N, n), m/s.
    """
    W = robot.structure_matrix(pose)  # type: ignore[arg-type]
    return -np.einsum("...ij,...i->...j", W, np.asarray(velocity, dtype=float))


def velocity_from_length_rates(robot: SpatialRobot | PlanarRobot, pose: Pose | ArrayLike,
                               rates: ArrayLike) -> FloatArray:
    """The velocity whose length rates best match ``rates`` (least squares): ``t = -(W W^T)^-1 W l'``.

    Parameters
    ----------
    robot : SpatialRobot or PlanarRobot
    pose : Pose or array_like
        One pose (spatial) or state (planar, frame A).
    rates : array_like
        (n,) m/s.

    Returns
    -------
    ndarray
        The twist ``(v_P, omega)`` (6,) (m/s, rad/s, base frame), or ``xdot`` (n_dof,) of a planar robot.
    """
    W = robot.structure_matrix(pose)  # type: ignore[arg-type]
    velocity: FloatArray = -np.linalg.solve(W @ W.T, W @ np.asarray(rates, dtype=float))
    return velocity


def length_accelerations(robot: SpatialRobot | PlanarRobot, pose: Pose | ArrayLike, velocity: ArrayLike,
                         acceleration: ArrayLike) -> FloatArray:
    """Cable length accelerations ``l''`` (m/s^2) of a robot moving with ``velocity`` and ``acceleration``.

    Spatial, with ``B_i = p + R b_i`` moving at ``v_B = v + omega x R b_i`` and
    accelerating at ``a_B = a + alpha x R b_i + omega x (omega x R b_i)``,
    and ``u`` the unit vector from ``B`` to the cable's exit point:

    * a straight cable: ``l'' = -u . a_B + (|v_B|^2 - (u . v_B)^2) / l``;
    * over a swivel pulley: ``l'' = -u . a_B + v_t^2 / l_f - (u . e_rho) v_n^2 / rho``, ``v_n`` the part
      of ``v_B`` normal to the pulley's plane (it turns the swivel at ``v_n / rho``), ``v_t`` the in-plane
      part normal to ``u`` (it turns the free part about the exit point, which moves along ``u``).

    Planar, per route segment between points ``P = c + R(psi) rho`` of bodies (or
    anchors of frame A, at rest), ``P' = c' + psi' S R rho`` and
    ``P'' = c'' + psi'' S R rho - psi'^2 R rho`` (``S`` a quarter turn): the
    segment ``d = P_head - P_tail`` of length ``s`` and direction ``u`` has
    ``s'' = u . d'' + (|d'|^2 - (u . d')^2) / s``, and a cable's ``l''`` is the sum
    over its segments.

    Parameters
    ----------
    robot : SpatialRobot or PlanarRobot
    pose : Pose or array_like
        Spatial: one pose or a batch (base frame); planar: states ``(..., n_dof)``, frame A.
    velocity : array_like
        Spatial: the twist ``(v_P, omega)`` (6,) or (N, 6), m/s and rad/s, base frame; planar: ``xdot``.
    acceleration : array_like
        Spatial: ``(a_P, alpha)`` (6,) or (N, 6), m/s^2 and rad/s^2; planar: ``xddot``.

    Returns
    -------
    ndarray
        (n,) or (N, n), m/s^2.
    """
    if not isinstance(robot, SpatialRobot):
        assert not isinstance(pose, Pose), "a planar robot's pose is its state x"
        return _planar_length_accelerations(robot, pose, velocity, acceleration)
    assert isinstance(pose, Pose)
    batch = pose.is_batch
    twist = np.atleast_2d(np.asarray(velocity, dtype=float))[:, :, None]
    rate = np.atleast_2d(np.asarray(acceleration, dtype=float))[:, :, None]
    lever, route = robot._cables(pose.position, pose.rotation, batch)
    unit = route.exits / route.free[:, None, :]
    omega = np.broadcast_to(twist[:, 3:], lever.shape)
    velocity = twist[:, :3] + np.cross(omega, lever, axis=1)
    acceleration = rate[:, :3] + np.cross(np.broadcast_to(rate[:, 3:], lever.shape), lever, axis=1) + np.cross(
        omega, np.cross(omega, lever, axis=1), axis=1)
    along = np.einsum("kin,kin->kn", unit, velocity)
    result = -np.einsum("kin,kin->kn", unit, acceleration)
    if route.radial is None or route.distance is None:
        result += (np.einsum("kin,kin->kn", velocity, velocity) - along**2) / route.free
    else:
        assert robot.pulleys is not None
        axes = robot.pulleys.axes.T[None]
        normal = np.cross(axes, route.radial, axis=1)
        across = np.einsum("kin,kin->kn", normal, velocity)
        pulley = robot.pulleys.radii > 0.0
        distance = np.where(pulley, route.distance, 1.0)
        in_plane = np.einsum("kin,kin->kn", velocity, velocity) - along**2 - across**2
        swivel = -np.einsum("kin,kin->kn", unit, route.radial) * across**2 / distance
        result += np.where(pulley, in_plane / route.free + swivel, (in_plane + across**2) / route.free)
    return result if batch else result[0]


def _planar_length_accelerations(robot: PlanarRobot, x: ArrayLike, xdot: ArrayLike, xddot: ArrayLike) -> FloatArray:
    """:func:`length_accelerations` of a planar robot (its docstring), ``(..., n_cables)``."""
    layout, routing = robot.layout, robot.routing
    x = layout.check_state("x", x)
    xdot, xddot = layout.check_state("xdot", xdot), layout.check_state("xddot", xddot)
    length, unit, offset = routing.segment_geometry(x)
    ends, k = routing.ends, routing.n_segments

    def of(state: FloatArray, column: int) -> FloatArray:
        """Per end, the entry of ``state`` that ``ends[:, column]`` indexes (0 where it is -1)."""
        index = ends[:, column]
        return np.where(index >= 0, state[..., np.maximum(index, 0)], 0.0)

    quarter = np.stack([-offset[..., 1], offset[..., 0]], axis=-1)          # S R rho
    turn_rate, turn_acceleration = of(xdot, 2)[..., None], of(xddot, 2)[..., None]
    velocity = np.stack([of(xdot, 0), of(xdot, 1)], axis=-1) + turn_rate * quarter
    accel = (np.stack([of(xddot, 0), of(xddot, 1)], axis=-1) + turn_acceleration * quarter
             - turn_rate**2 * offset)
    dv, da = velocity[..., k:, :] - velocity[..., :k, :], accel[..., k:, :] - accel[..., :k, :]
    along = np.sum(unit * dv, axis=-1)
    segment = np.sum(unit * da, axis=-1) + (np.sum(dv * dv, axis=-1) - along**2) / length
    incidence = np.zeros((k, robot.n_cables))
    incidence[np.arange(k), routing.cable] = 1.0
    result: FloatArray = segment @ incidence
    return result
