"""Calls of the top level that join a robot model to the allocation layer (which knows no robots).

:func:`problem_at` is the :class:`~taut.allocation.AllocationProblem` a user would
otherwise assemble from :meth:`structure_matrix`, :meth:`static_wrench` and the
robot's tension limits; :func:`statics_at` solves it consistently with the
robot's cable model (sagging cables: a fixed point on tensions and directions).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from taut.allocation.allocator_settings import DEFAULT_BACKEND
from taut.allocation.problem import AllocationProblem
from taut.errors import RobotModelError
from taut.robots.pose import Pose
from taut.robots.robot import PlanarRobot
from taut.robots.spatial import SpatialRobot
from taut.typing import FloatArray

if TYPE_CHECKING:
    from taut.allocation.result import AllocationResult


def problem_at(robot: PlanarRobot | SpatialRobot, pose: Pose | ArrayLike, wrench: ArrayLike | None = None,
               payload: float = 0.0, *, t_min: ArrayLike | None = None, t_max: ArrayLike | None = None,
               tensions: ArrayLike | None = None, **options: Any) -> AllocationProblem:
    """The allocation problem ``W T = w``, ``t_min <= T <= t_max`` of ``robot`` at one pose.

    ``W`` is the robot's structure matrix at ``pose``, ``w`` the wrench the
    cables must supply: by default the static wrench that holds the robot (and
    ``payload``) still against gravity.

    Frames and units: a :class:`~taut.robots.SpatialRobot` takes a single
    :class:`~taut.robots.Pose` (position of the reference point ``P`` in m and the
    rotation base <- platform); ``W`` is (6, n), its rows force (N per N) and
    moment about ``P`` (N m per N), base frame.  A :class:`~taut.robots.PlanarRobot`
    takes one state ``x`` (n_dof,) in m and rad, frame A (``z`` down); ``W`` is
    (n_dof, n) with force rows in frame A and moment rows about each body's centre.
    Tensions are in N.

    Parameters
    ----------
    robot : PlanarRobot or SpatialRobot
        The robot.
    pose : Pose or array_like
        One pose (a spatial robot's :class:`~taut.robots.Pose`, a planar robot's ``x``).
    wrench : array_like, optional
        ``w`` (n_dof,), N and N m in the frame of ``W``; default
        :meth:`SpatialRobot.static_wrench` / :meth:`PlanarRobot.static_wrench` with ``payload``.
    payload : float
        A point mass (kg) at the centre of mass (a planar robot: of its one body),
        used by the default wrench only.
    t_min, t_max : float or (n,) array, optional
        Tension limits, N (default: a spatial robot's own; 0 and inf for a planar
        robot, which carries none).
    tensions : array_like, optional
        (n,) a spatial robot's tensions at its platform anchors, N: sagging cables'
        columns of ``W`` are their force directions at these tensions
        (:meth:`SpatialRobot.structure_matrix`; :func:`statics_at` iterates on them).
    **options
        Passed to :class:`~taut.allocation.AllocationProblem` (``weights``,
        ``t_ref``, ``terms``, ``objective``, ``p``).

    Returns
    -------
    AllocationProblem

    Raises
    ------
    RobotModelError
        Not a planar or spatial robot, a batch of poses, a bad pose, or a payload
        given together with a wrench (it would not be used).
    ProblemError
        What :class:`~taut.allocation.AllocationProblem` refuses (a wrench or
        limits of the wrong shape, NaN, a singular pose).
    """
    if wrench is not None and payload != 0.0:
        raise RobotModelError("payload: it only enters the default static wrench; add it to the wrench you give")
    if isinstance(robot, SpatialRobot):
        if not isinstance(pose, Pose) or pose.is_batch:
            raise RobotModelError("pose: problem_at takes one taut.robots.Pose of a spatial robot (for many poses: "
                                  "taut.wrench_feasible or taut.allocate_batch)")
        W = robot.structure_matrix(pose, tensions)
        w = robot.static_wrench(pose, payload) if wrench is None else wrench
        lower, upper = robot.t_min, robot.t_max
    elif isinstance(robot, PlanarRobot):
        if tensions is not None:
            raise RobotModelError("tensions: a planar robot's structure matrix does not depend on them")
        if isinstance(pose, Pose):
            raise RobotModelError(f"pose: a planar robot's pose is its state x ({', '.join(robot.dof_names)}), "
                                  "not a taut.robots.Pose")
        x = robot.layout.check_state("pose", pose)
        if x.ndim != 1:
            raise RobotModelError(f"pose: problem_at takes one state of shape ({robot.n_dof},), got {x.shape}")
        W = robot.structure_matrix(x)
        w = robot.static_wrench(x, payload) if wrench is None else wrench
        lower, upper = np.zeros(robot.n_cables), np.full(robot.n_cables, np.inf)
    else:
        raise RobotModelError(f"robot must be a PlanarRobot or a SpatialRobot, got {type(robot).__name__}")
    return AllocationProblem(W, w, lower if t_min is None else t_min, upper if t_max is None else t_max, **options)


#: The fixed point of :func:`statics_at` stops when no tension moves by more than this fraction of the largest.
STATICS_RTOL = 1e-10

#: ... or after this many allocations.
STATICS_MAX_ITERATIONS = 50


@dataclass(frozen=True)
class Statics:
    """The tensions that hold a spatial robot's platform at a pose, with its cable model (:func:`statics_at`).

    Parameters
    ----------
    tensions : (n,) array
        At the platform anchors, N.
    structure_matrix : (6, n) array
        ``W(T)``: each column the direction of the cable's force at its anchor at these tensions.
    allocation : AllocationResult
        The last allocation (its status says whether the tensions are feasible).
    iterations : int
        Allocations solved.
    converged : bool
        Whether the fixed point met ``STATICS_RTOL`` (always true for straight cables: one allocation).
    residual : float
        ``|W(T) T - w|_inf`` with the directions at the final tensions, N and N m.
    t_min : (n,) array
        The lower limits used, N: the robot's, raised by the sag limit where it asks more.
    unstrained_lengths : (n,) array
        That give these tensions, m (the chords for ideal cables).
    sag : (n,) array
        Each cable's largest distance from its chord, m (zeros for straight cables).
    """

    tensions: FloatArray
    structure_matrix: FloatArray
    allocation: AllocationResult
    iterations: int
    converged: bool
    residual: float
    t_min: FloatArray
    unstrained_lengths: FloatArray
    sag: FloatArray


def statics_at(robot: SpatialRobot, pose: Pose, wrench: ArrayLike | None = None, payload: float = 0.0, *,
               backend: str = DEFAULT_BACKEND, **options: Any) -> Statics:
    """The allocation of a spatial robot's cables at one pose, consistent with its cable model.

    A sagging cable's direction at the platform depends on its tension, so
    ``W`` depends on ``T``; the allocation is a fixed point ``T = A(W(T))``
    (``A`` the allocation of :func:`problem_at` with this ``W``): ``T_0`` from the
    chords, then ``T_(k+1) = A(W(T_k))`` until
    ``max |T_(k+1) - T_k| <= STATICS_RTOL max(1, max T)``.  It contracts because
    a direction moves by about ``w l / T`` per unit of relative tension change
    (small while the sag is small); each iteration costs ``n`` catenary solves
    and one allocation (docs/cables.md has the counts).  With a ``sag_limit``
    the lower limits are raised to the least tensions that keep each sag within
    it (:meth:`taut.cables.SaggingCable.minimum_tension`, which depends on the
    pose only).  Straight cables need one allocation.

    Parameters
    ----------
    robot : SpatialRobot
        The robot (its ``cable`` model).
    pose : Pose
        One pose (base frame).
    wrench : array_like, optional
        (6,) the wrench the cables must supply, N and N m about ``P`` (default: the static wrench with ``payload``).
    payload : float
        A point mass (kg) at the centre of mass, for the default wrench.
    backend : str
        The allocation back-end.
    **options
        Passed to :func:`problem_at` (``t_min``, ``t_max``, ``weights``, ...).

    Returns
    -------
    Statics

    Raises
    ------
    RobotModelError
        As :func:`problem_at`.
    CableModelError
        A sagging cable without equilibrium at a tension the allocation asks.
    """
    from taut.allocation.allocator import allocate
    from taut.cables.catenary import SaggingCable

    if not isinstance(robot, SpatialRobot):
        raise RobotModelError(f"robot: statics_at takes a SpatialRobot, got {type(robot).__name__}")
    model = robot.cable_model
    problem = problem_at(robot, pose, wrench, payload, **options)
    ends = robot.anchor_points(pose)
    t_min = problem.t_min
    if robot.cable.sag_limit is not None:
        assert isinstance(model, SaggingCable)
        t_min = np.maximum(t_min, model.minimum_tension(robot.frame_anchors, ends, robot.cable.sag_limit))
        options = options | {"t_min": t_min}
        problem = problem_at(robot, pose, wrench, payload, **options)
    result = allocate(problem, backend)
    iterations, converged = 1, True
    if isinstance(model, SaggingCable):
        converged = False
        while result.usable and iterations < STATICS_MAX_ITERATIONS:
            previous = result.tensions
            problem = problem_at(robot, pose, wrench, payload, tensions=previous, **options)
            result = allocate(problem, backend)
            iterations += 1
            if float(np.abs(result.tensions - previous).max()) <= STATICS_RTOL * max(
                    1.0, float(np.abs(result.tensions).max())):
                converged = True
                break
    tensions = result.tensions
    usable = result.usable
    W = robot.structure_matrix(pose, tensions if usable else None)
    lengths = model.unstrained_length(robot.frame_anchors, ends, np.maximum(tensions, 1e-300)) if usable \
        else np.full(robot.n_cables, np.nan)
    sag = model.sag(robot.frame_anchors, ends, tensions) if usable and isinstance(model, SaggingCable) \
        else np.zeros(robot.n_cables)
    return Statics(tensions, W, result, iterations, converged, float(np.abs(W @ tensions - problem.w).max()),
                   np.asarray(t_min, dtype=float), lengths, sag)
