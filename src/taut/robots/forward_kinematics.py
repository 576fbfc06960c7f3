"""Forward kinematics: the pose of a robot from its cable lengths.

Forward kinematics finds the pose whose cable lengths are the measured ones,
in the least-squares sense when there are more cables than degrees of freedom:
``min |l(x) - l_measured|^2``.  The Jacobian of ``l`` is ``-W^T``, the
transposed structure matrix of the robot's statics, in its twist coordinates
(spatial: ``(dp, dphi)``, base frame; planar: ``dx``).  docs/kinematics.md has
the equations, the frames and the guess strategy.

* Spatial robots: Levenberg-Marquardt compiled by :mod:`taut.jit`
  (:mod:`taut.robots.kinematics_kernels`); without a guess, the pose is first
  estimated from the lengths alone at the orientations of
  :data:`START_ROTATIONS` (:func:`estimate_pose`), and solves start from them
  in the order their spheres meet until one ends with a residual below
  ``restart_residual``.  :class:`PoseTracker` is the warm-started solve of a
  control loop.
* Planar robots: ``scipy.optimize.least_squares`` with the same analytic
  Jacobian; without a guess it starts from the bodies hanging below their
  anchors (:func:`planar_starts`).

Every solve reports the pose, the length residual ``l(pose) - l_measured``
(m: a slack or mis-measured cable shows there), the iterations and a
:class:`KinematicsStatus`; none raises on a pose it could not find.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from taut.errors import KinematicsError
from taut.jit import load
from taut.robots import kinematics_kernels as kernels
from taut.robots.pose import Pose
from taut.robots.spatial import SpatialRobot
from taut.typing import BoolArray, FloatArray, IntArray

if TYPE_CHECKING:
    from taut.robots.robot import PlanarRobot

#: Default step tolerance of a solve, m (the rotation's share scaled by the platform's size): a solve ends
#: when the Gauss-Newton step is shorter, and takes it.  Round-off in the lengths (~1e-15 m) moves that step
#: by ~1e-12 m, so a tighter tolerance would not always be reached.
STEP_TOLERANCE = 1e-10

#: Default most steps of a spatial solve.
MAX_ITERATIONS = 100

#: Default residual (largest |l(pose) - l_measured|, m) above which a cold spatial solve is restarted.
RESTART_RESIDUAL = 1e-6

#: The orientations a cold spatial solve may start from: rotation vectors on the grid {-0.4, 0, 0.4}^3 rad
#: (base frame), the identity first.
START_ROTATIONS = Rotation.from_rotvec(sorted(
    (np.array(v) for v in np.stack(np.meshgrid(*(3 * [[-0.4, 0.0, 0.4]]), indexing="ij"), -1).reshape(-1, 3)),
    key=lambda v: float(np.abs(v).sum()))).as_matrix()


class KinematicsStatus(str, Enum):
    """How a forward-kinematics solve ended.

    ``converged``: the least-squares step became shorter than the tolerance (a
    minimum of ``|l(x) - l_measured|^2``; its residual says how well the lengths
    agree with it).  ``not-converged``: the iteration limit came first, or the
    start put a cable where it has no direction.  ``singular``: the length
    Jacobian at the end has a singular value below ``1e-9`` of its largest: the
    lengths do not determine the pose there.
    """

    CONVERGED = "converged"
    NOT_CONVERGED = "not-converged"
    SINGULAR = "singular"


_STATUS_NAMES = np.array([KinematicsStatus.CONVERGED.value, KinematicsStatus.NOT_CONVERGED.value,
                          KinematicsStatus.SINGULAR.value, KinematicsStatus.NOT_CONVERGED.value])


@dataclass(frozen=True)
class ForwardKinematicsResult:
    """The outcome of a forward-kinematics solve, for one length vector or a batch of N.

    Parameters
    ----------
    pose : Pose or ndarray
        Spatial: a :class:`Pose` (one or a batch, base frame).  Planar: the state ``x`` (n_dof,) or
        (N, n_dof), m and rad, frame A.
    length_residual : ndarray
        (n,) or (N, n): ``l(pose) - l_measured``, m.
    iterations : int or ndarray
        Steps tried (spatial) or function evaluations (planar), per solve.
    status : str or ndarray of str
        A :class:`KinematicsStatus` value per solve.
    """

    pose: Pose | FloatArray
    length_residual: FloatArray
    iterations: int | IntArray
    status: str | Any

    @property
    def converged(self) -> bool | BoolArray:
        """Whether each solve converged."""
        converged = np.asarray(self.status) == KinematicsStatus.CONVERGED.value
        return bool(converged) if converged.ndim == 0 else converged

    @property
    def max_residual(self) -> float | FloatArray:
        """The largest ``|l(pose) - l_measured|`` of each solve, m."""
        worst = np.max(np.abs(self.length_residual), axis=-1)
        return float(worst) if np.ndim(worst) == 0 else worst

    def consistent(self, tolerance: float) -> bool | BoolArray:
        """Whether each solve converged to a pose whose lengths agree with the measured ones within
        ``tolerance`` (m): False flags a slack, mis-measured or inconsistent cable.

        Parameters
        ----------
        tolerance : float
            m, e.g. a few times the encoders' noise.

        Returns
        -------
        bool or ndarray of bool
        """
        agree = np.logical_and(np.asarray(self.status) == KinematicsStatus.CONVERGED.value,
                               np.max(np.abs(self.length_residual), axis=-1) <= tolerance)
        return bool(agree) if np.ndim(agree) == 0 else agree


def _lengths(lengths: ArrayLike, n: int) -> FloatArray:
    try:
        array = np.array(lengths, dtype=float)
    except (TypeError, ValueError):
        raise KinematicsError(f"lengths must be numeric, got {lengths!r}") from None
    if array.ndim not in (1, 2) or array.shape[-1] != n:
        raise KinematicsError(f"lengths must have shape ({n},) or (N, {n}), one per cable, got {array.shape}")
    bad = np.argwhere(~np.isfinite(array) | (array < 0.0))
    if bad.size:
        where = tuple(int(v) for v in bad[0])
        raise KinematicsError(f"lengths must be finite and >= 0 m, got {array[where]} at index "
                              f"{where if len(where) > 1 else where[0]}")
    return array


# ------------------------------------------------------------------ spatial
def platform_scale(robot: SpatialRobot) -> float:
    """``L``, the largest distance of a platform anchor from ``P`` (m; 1 m for a point platform): the length
    that turns a rotation (rad) into a displacement in a solve's step and tolerance.

    Parameters
    ----------
    robot : SpatialRobot

    Returns
    -------
    float
    """
    size = float(np.max(np.linalg.norm(robot.platform_anchors, axis=1)))
    return size if size > 0.0 else 1.0


def _pulley_arrays(robot: SpatialRobot) -> tuple[FloatArray, FloatArray]:
    if robot.pulleys is None:
        return np.tile([0.0, 0.0, 1.0], (robot.n_cables, 1)), np.zeros(robot.n_cables)
    return np.asarray(robot.pulleys.axes), np.asarray(robot.pulleys.radii)


def _sphere_misfit(centres: FloatArray, reach: FloatArray, position: FloatArray) -> FloatArray:
    """The rms of ``|c_i - p| - reach_i`` over the cables, per row of ``position`` (N, 3)."""
    distance = np.sqrt(np.sum((position[:, None, :] - centres[None]) ** 2, axis=2))
    misfit: FloatArray = np.sqrt(np.mean((distance - reach) ** 2, axis=1))
    return misfit


def _estimate_positions(robot: SpatialRobot, reach: FloatArray, rotation: FloatArray) -> tuple[FloatArray,
                                                                                                FloatArray]:
    """:func:`estimate_pose`'s positions (N, 3) at one orientation, and how badly their spheres meet (N,)."""
    centres = robot.frame_anchors - robot.platform_anchors @ rotation.T
    mean = centres.mean(axis=0)
    squared = np.einsum("ij,ij->i", centres, centres)
    rhs = (squared - squared.mean())[None, :] - (reach**2 - np.mean(reach**2, axis=1, keepdims=True))
    linear = rhs @ np.linalg.pinv(2.0 * (centres - mean)).T
    # the least determined direction: across the plane the centres are closest to
    normal = np.linalg.svd(centres - mean)[2][2]
    in_plane = linear - ((linear - mean) @ normal)[:, None] * normal
    offset = centres - mean
    height_squared = (np.mean(reach**2, axis=1) - np.mean(np.einsum("ij,ij->i", offset, offset))
                      - np.einsum("kj,kj->k", in_plane - mean, in_plane - mean))
    down = -1.0 if float(normal @ robot.gravity) < 0.0 else 1.0
    hanging = in_plane + (down * np.sqrt(np.maximum(height_squared, 0.0)))[:, None] * normal
    first, second = _sphere_misfit(centres, reach, linear), _sphere_misfit(centres, reach, hanging)
    better = second < first
    return np.where(better[:, None], hanging, linear), np.where(better, second, first)


def _reach(robot: SpatialRobot, measured: FloatArray) -> FloatArray:
    return np.maximum(np.atleast_2d(measured) - _pulley_arrays(robot)[1] * (np.pi / 2.0), 0.0)


def estimate_pose(robot: SpatialRobot, lengths: ArrayLike, rotation: ArrayLike | None = None) -> Pose:
    """A pose from the lengths alone, at a given orientation: a start of a cold solve (docs/kinematics.md,
    *The guess*).

    Each cable says that ``p`` lies on the sphere ``|c_i - p| = l_i - w_i`` around
    ``c_i = a_i - R b_i`` (its platform anchor's offset at the orientation ``R``;
    ``w_i = r_i pi / 2`` the length a pulley wraps when it turns a quarter).
    Subtracting the mean squared equation makes them linear,
    ``2 (c_i - c_mean) . p = |c_i|^2 - mean |c|^2 - (l_i^2 - mean l^2)``, solved
    by least squares.  When the centres lie close to a plane (a suspended
    robot's exits) that solution's coordinate across the plane is poorly
    determined, so a second candidate takes it from the mean squared equation
    instead, on the side gravity points to (a cable robot hangs from its
    exits); the one whose distances to the centres fit the spheres better is
    the estimate.

    Parameters
    ----------
    robot : SpatialRobot
    lengths : array_like
        (n,) or (N, n), m.
    rotation : array_like, optional
        (3, 3) the orientation ``R`` (default: the identity).

    Returns
    -------
    Pose
        One pose, or a batch of N, at the orientation ``R``.

    Raises
    ------
    KinematicsError
        ``lengths`` of the wrong shape, NaN, inf or negative.
    """
    measured = _lengths(lengths, robot.n_cables)
    turn = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    position = _estimate_positions(robot, _reach(robot, measured), turn)[0]
    return Pose(position if measured.ndim == 2 else position[0], turn)


def _solve_spatial(robot: SpatialRobot, measured: FloatArray, positions: FloatArray, rotations: FloatArray,
                   tolerance: float, max_iterations: int) -> tuple[FloatArray, FloatArray, FloatArray, IntArray,
                                                                   IntArray]:
    axes, radii = _pulley_arrays(robot)
    positions, rotations = np.array(positions, dtype=float), np.array(rotations, dtype=float)
    residuals = np.empty(measured.shape)
    iterations = np.empty(measured.shape[0], dtype=np.int64)
    statuses = np.empty(measured.shape[0], dtype=np.int64)
    kernels.solve_lengths_batch(measured, robot.frame_anchors, robot.platform_anchors, axes, radii,
                                platform_scale(robot), int(max_iterations), float(tolerance), positions, rotations,
                                residuals, iterations, statuses)
    return positions, rotations, residuals, iterations, statuses


def spatial_forward_kinematics(robot: SpatialRobot, lengths: ArrayLike, guess: Pose | None = None, *,
                               tolerance: float = STEP_TOLERANCE, max_iterations: int = MAX_ITERATIONS,
                               restart_residual: float = RESTART_RESIDUAL) -> ForwardKinematicsResult:
    """The pose(s) of a spatial robot with the given cable lengths (module docstring).

    Parameters
    ----------
    robot : SpatialRobot
    lengths : array_like
        (n,) one length vector, or (N, n) a batch, m (over the pulleys where cables have them).
    guess : Pose, optional
        Where to start: one pose (for every length vector) or a batch of N.  None: a cold solve from
        :func:`estimate_pose` at the orientations of :data:`START_ROTATIONS`, tried in the order their
        spheres meet while the residual stays above ``restart_residual``; the best solve is kept.
    tolerance : float
        m: the solve stops when its step (the rotation's share times :func:`platform_scale`) is shorter.
    max_iterations : int
        Steps tried at most, per start.
    restart_residual : float
        m, for a cold solve only (see ``guess``).

    Returns
    -------
    ForwardKinematicsResult
        ``iterations`` sums the steps of every start of a cold solve.

    Raises
    ------
    KinematicsError
        ``lengths`` of the wrong shape, NaN, inf or negative; a guess that is not a :class:`Pose` or whose
        batch size differs from the lengths'.
    """
    measured = _lengths(lengths, robot.n_cables)
    batch = measured.ndim == 2
    rows = np.atleast_2d(measured)
    if guess is None:
        return _cold_solve(robot, rows, batch, tolerance, max_iterations, restart_residual)
    if not isinstance(guess, Pose):
        raise KinematicsError(f"guess must be a taut.robots.Pose, got {type(guess).__name__}")
    if guess.is_batch and len(guess) != len(rows):
        raise KinematicsError(f"guess holds {len(guess)} poses for {len(rows)} length vectors")
    positions = np.broadcast_to(guess.position, (len(rows), 3))
    rotations = np.broadcast_to(guess.rotation, (len(rows), 3, 3))
    solved = _solve_spatial(robot, rows, positions, rotations, tolerance, max_iterations)
    return _spatial_result(*solved, batch)


def _cold_solve(robot: SpatialRobot, rows: FloatArray, batch: bool, tolerance: float, max_iterations: int,
                restart_residual: float) -> ForwardKinematicsResult:
    """Starts at every orientation of :data:`START_ROTATIONS` with its estimated position, tried in the order
    of how well their spheres meet, until a solve converges within ``restart_residual``."""
    reach = _reach(robot, rows)
    estimates = [_estimate_positions(robot, reach, rotation) for rotation in START_ROTATIONS]
    order = np.argsort(np.stack([misfit for _, misfit in estimates], axis=1), axis=1, kind="stable")
    count = len(rows)
    position, rotation = np.empty((count, 3)), np.empty((count, 3, 3))
    residual = np.full(rows.shape, np.inf)
    iterations = np.zeros(count, dtype=np.int64)
    status = np.full(count, kernels.NOT_CONVERGED, dtype=np.int64)
    pending = np.arange(count)
    for attempt in range(len(START_ROTATIONS)):
        choice = order[pending, attempt]
        starts = np.stack([estimate for estimate, _ in estimates], axis=1)[pending, choice]
        turns = START_ROTATIONS[choice]
        solved = _solve_spatial(robot, rows[pending], starts, turns, tolerance, max_iterations)
        iterations[pending] += solved[3]
        worst = np.max(np.abs(solved[2]), axis=1)
        better = ((solved[4] == kernels.CONVERGED) & ((status[pending] != kernels.CONVERGED)
                                                      | (worst < np.max(np.abs(residual[pending]), axis=1))))
        better |= attempt == 0
        chosen = pending[better]
        position[chosen], rotation[chosen] = solved[0][better], solved[1][better]
        residual[chosen], status[chosen] = solved[2][better], solved[4][better]
        done = (status[pending] == kernels.CONVERGED) & (np.max(np.abs(residual[pending]), axis=1)
                                                         <= restart_residual)
        pending = pending[~done]
        if pending.size == 0:
            break
    return _spatial_result(position, rotation, residual, iterations, status, batch)


def _spatial_result(position: FloatArray, rotation: FloatArray, residual: FloatArray, iterations: IntArray,
                    status: IntArray, batch: bool) -> ForwardKinematicsResult:
    # the kernel's rotations are products of exact rotations: orthonormal to round-off
    rotation = Rotation.from_matrix(rotation, assume_valid=True).as_matrix()
    names = _STATUS_NAMES[status]
    if batch:
        return ForwardKinematicsResult(Pose(position, rotation), residual, iterations, names)
    return ForwardKinematicsResult(Pose(position[0], rotation[0]), residual[0], int(iterations[0]), str(names[0]))


class PoseTracker:
    """Warm-started spatial forward kinematics for a control loop: each solve starts at the last pose.

    Parameters
    ----------
    robot : SpatialRobot
    pose : Pose
        The pose to start from (a single pose, base frame).
    tolerance : float
        m, as :func:`spatial_forward_kinematics`.
    max_iterations : int
        Steps tried at most per update.

    Notes
    -----
    :meth:`update` writes into ``position`` and ``rotation`` in place and returns the status; the last
    residual and step count are kept.  A solve that does not converge leaves the last pose as it was.
    """

    def __init__(self, robot: SpatialRobot, pose: Pose, tolerance: float = STEP_TOLERANCE,
                 max_iterations: int = MAX_ITERATIONS) -> None:
        if not isinstance(pose, Pose) or pose.is_batch:
            raise KinematicsError("pose must be a single taut.robots.Pose")
        self.robot = robot
        self._axes, self._radii = _pulley_arrays(robot)
        self._scale = platform_scale(robot)
        self._tolerance, self._max_iterations = float(tolerance), int(max_iterations)
        #: The last pose found: ``p`` (3,) m and ``R`` (3, 3), base frame.
        self.position = np.array(pose.position, dtype=float)
        self.rotation = np.array(pose.rotation, dtype=float)
        #: ``l(pose) - l_measured`` of the last update, m.
        self.residual = np.zeros(robot.n_cables)
        self._count = np.zeros(1, dtype=np.int64)
        self._trial_position, self._trial_rotation = self.position.copy(), self.rotation.copy()
        load(kernels.solve_lengths)     # now, not at the first update of a run

    @property
    def iterations(self) -> int:
        """Steps of the last update."""
        return int(self._count[0])

    def update(self, lengths: FloatArray) -> str:
        """Solve for the pose of ``lengths`` from the last one.

        Parameters
        ----------
        lengths : ndarray
            (n,) float64, m (not checked: the loop's own measurements).

        Returns
        -------
        str
            A :class:`KinematicsStatus` value.
        """
        self._trial_position[:] = self.position
        self._trial_rotation[:, :] = self.rotation
        code = kernels.solve_lengths(lengths, self.robot.frame_anchors, self.robot.platform_anchors, self._axes,
                                     self._radii, self._scale, self._max_iterations, self._tolerance,
                                     self._trial_position, self._trial_rotation, self.residual, self._count)
        if code == kernels.CONVERGED:
            self.position[:] = self._trial_position
            self.rotation[:, :] = self._trial_rotation
        return str(_STATUS_NAMES[code])


# ------------------------------------------------------------------- planar
def planar_starts(robot: PlanarRobot, count: int = 8) -> FloatArray:
    """The starts of a planar solve without a guess: start ``k`` puts the bodies at the anchors' centroid
    moved along gravity by ``(k + 1) / count`` of the anchors' span (a cable robot hangs below its
    anchors), body ``j`` a further ``j / 4`` of the span lower (in state order), every angle at zero.

    Parameters
    ----------
    robot : PlanarRobot
    count : int
        Starts.

    Returns
    -------
    ndarray
        (count, n_dof) states, m and rad, frame A.
    """
    anchors = robot.anchor_points()
    centre = anchors.mean(axis=0)
    span = max(float(np.ptp(anchors, axis=0).max()), 1.0)
    down = np.asarray(robot.gravity, dtype=float)
    down = down / np.linalg.norm(down) if np.linalg.norm(down) > 0.0 else np.array([0.0, 1.0])
    starts = np.zeros((count, robot.n_dof))
    for k in range(count):
        for j, (y, z) in enumerate(robot.layout.position_index):
            starts[k, y], starts[k, z] = centre + down * span * ((k + 1) / count + j / 4)
    return starts


def _planar_solve(robot: PlanarRobot, measured: FloatArray, start: FloatArray, tolerance: float,
                  max_iterations: int) -> tuple[FloatArray, FloatArray, int, str]:
    def residual(x: FloatArray) -> FloatArray:
        return robot.lengths(x) - measured

    def jacobian(x: FloatArray) -> FloatArray:
        return -robot.structure_matrix(x).T

    try:
        solution = least_squares(residual, start, jac=jacobian, method="lm" if robot.n_cables >= robot.n_dof
                                 else "trf", x_scale="jac", xtol=tolerance, ftol=1e-15, gtol=1e-15,
                                 max_nfev=max_iterations * (robot.n_dof + 1))
    except ValueError:
        # a start (or a trial step) where a route segment has zero length: no direction, no Jacobian
        return start, np.full(robot.n_cables, np.inf), 0, KinematicsStatus.NOT_CONVERGED.value
    x = solution.x
    singular = np.linalg.svd(jacobian(x), compute_uv=False)
    if singular[-1] <= kernels.SINGULAR_RATIO * singular[0] or len(singular) < robot.n_dof:
        status = KinematicsStatus.SINGULAR.value
    else:
        status = (KinematicsStatus.CONVERGED if solution.status > 0 else KinematicsStatus.NOT_CONVERGED).value
    return x, residual(x), int(solution.nfev), status


def planar_forward_kinematics(robot: PlanarRobot, lengths: ArrayLike, guess: ArrayLike | None = None, *,
                              tolerance: float = STEP_TOLERANCE, max_iterations: int = MAX_ITERATIONS,
                              restart_residual: float = RESTART_RESIDUAL) -> ForwardKinematicsResult:
    """The state(s) ``x`` of a planar robot with the given cable lengths (module docstring).

    Parameters
    ----------
    robot : PlanarRobot
    lengths : array_like
        (n,) or (N, n), m.
    guess : array_like, optional
        (n_dof,) or (N, n_dof), frame A.  None: the starts of :func:`planar_starts`, in order, until a solve
        converges with its largest residual below ``restart_residual``.
    tolerance : float
        ``xtol`` of ``scipy.optimize.least_squares`` (relative step).
    max_iterations : int
        At most ``max_iterations (n_dof + 1)`` function evaluations per start.
    restart_residual : float
        m, for a solve without a guess.

    Returns
    -------
    ForwardKinematicsResult

    Raises
    ------
    KinematicsError
        ``lengths`` or ``guess`` of the wrong shape, NaN, inf, negative lengths.
    """
    measured = _lengths(lengths, robot.n_cables)
    rows = np.atleast_2d(measured)
    if guess is not None:
        try:
            starts = np.broadcast_to(robot.layout.check_state("guess", guess), (len(rows), robot.n_dof))
        except (TypeError, ValueError) as error:
            raise KinematicsError(str(error)) from None
    states, residuals = np.empty((len(rows), robot.n_dof)), np.empty(rows.shape)
    iterations, names = np.zeros(len(rows), dtype=np.int64), np.empty(len(rows), dtype=object)
    for k, row in enumerate(rows):
        candidates = planar_starts(robot) if guess is None else starts[k:k + 1]
        best: tuple[FloatArray, FloatArray, int, str] | None = None
        for start in candidates:
            found = _planar_solve(robot, row, start, tolerance, max_iterations)
            iterations[k] += found[2]
            if best is None or (found[3] == KinematicsStatus.CONVERGED.value
                                and np.max(np.abs(found[1])) < np.max(np.abs(best[1]))):
                best = found
            if best[3] == KinematicsStatus.CONVERGED.value and np.max(np.abs(best[1])) <= restart_residual:
                break
        assert best is not None
        states[k], residuals[k], names[k] = best[0], best[1], best[3]
    if measured.ndim == 2:
        return ForwardKinematicsResult(states, residuals, iterations, names.astype(str))
    return ForwardKinematicsResult(states[0], residuals[0], int(iterations[0]), str(names[0]))
