"""Workspace conditions of a spatial robot, per pose and batched, each with a margin and a certificate; the metrics
of a pose (orientation workspaces: :mod:`taut.workspace.orientation`).

Every condition returns a :class:`ConditionResult`: ``holds`` per pose and a
``margin`` in the condition's unit that says by how much (``holds`` is ``margin
>= 0`` for the tension conditions, ``margin > CLOSURE_TOL`` for wrench closure,
``margin > 0`` for interference).  Several conditions hold together where each does (their
intersection, :func:`evaluate_conditions`).

``static``
    The cables hold the platform (and a payload) still against gravity within
    their limits: :func:`~taut.workspace.wrench_feasible` of the static wrench.
    Margin: the capacity margin (N), certified as there.
``wrench-feasible``
    The same for the static wrench plus a constant wrench and every wrench of a
    box around it (``wrench``, ``wrench_box``).  Margin: the least capacity
    margin over the box (N).
``dynamic-feasible``
    The same for every acceleration of a set at rest: the cables must supply
    ``w = M(R) (a, alpha) + b`` (Newton-Euler about ``P``,
    :mod:`taut.robots.spatial_dynamics`; ``b`` the static wrench), for each
    vertex of the set (the margin is concave in ``w``, ``w`` affine in the
    acceleration, so the least margin over a polytope of accelerations is at one
    of its vertices).  Margin: the least capacity margin over the vertices (N).
``wrench-closure``
    The cables can produce every wrench with some large enough tensions: ``W``
    has rank 6 and some ``T > 0`` has ``W T = 0``.  Margin: the **closure
    margin** ``n s*``, with ``s*`` the largest least tension ``min T`` over the
    null-space tensions of mean ``1 / n`` (the capacity margin of ``[W; 1^T] T =
    (0, 1)`` in the limits ``[0, 1]``: a problem of redundancy ``n - 7``, solved
    and certified like any other by :func:`~taut.workspace.feasibility.certified_margins`;
    the upper limit is inactive wherever the margin is positive, since ``T_i = 1 -
    sum of the others <= 1 - (n - 1) s``, and it keeps the dual bound finite).
    It is ``min T / mean T`` of the most even positive null-space tensions, at most
    1, and negative where there are none (then the dual half of the certificate
    is a wrench ``y`` with ``W^T y <= 0``: a direction the cables cannot push
    towards).  Holds where it exceeds ``CLOSURE_TOL`` and the smallest singular
    value of ``W`` exceeds ``RANK_RTOL`` times the largest.  (Normalising by the
    sum instead of bounding ``T <= 1`` keeps the optimum away from ``T = 0``, the
    degenerate vertex where every lower limit is active.)
``interference-free``
    No two cables, and no cable and the platform, come closer than the
    clearance (``robot.cable.clearance`` unless given): the exact distances of
    :meth:`~taut.robots.SpatialRobot.cable_distances`.  Pairs of cables that share
    an anchor are left out (they meet there by design).  Margin: the least
    distance minus the clearance (m); the certificate is the closest pair, whose
    distance the brute-force check in the tests reproduces.

The tension conditions use the chords' structure matrix for every cable
model, as CASPR and WireX do (docs/workspace.md, "what taut computes
differently"); :func:`taut.tasks.statics_at` solves a single pose with the
sagging cables' directions.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from taut.errors import WorkspaceError
from taut.robots.pose import Pose
from taut.robots.spatial import SpatialRobot
from taut.typing import BoolArray, FloatArray, IntArray
from taut.workspace.feasibility import DEFAULT_CHUNK, FeasibilityResult, wrench_feasible

#: The conditions, in the order the command line lists them.
CONDITIONS = ("wrench-feasible", "static", "dynamic-feasible", "wrench-closure", "interference-free")

#: Units of each condition's margin.
MARGIN_UNITS = {"wrench-feasible": "N", "static": "N", "dynamic-feasible": "N", "wrench-closure": "1",
                "interference-free": "m"}

#: Wrench closure needs a tension factor above this (a strictly positive null-space vector).
CLOSURE_TOL = 1e-9

#: ... and a smallest singular value of W above this fraction of the largest (rank 6).
RANK_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class ConditionResult:
    """One condition at N poses (module docstring).

    Parameters
    ----------
    name : str
        The condition.
    holds : (N,) bool array
        Where it holds.
    margin : (N,) float array
        Its margin, in ``unit``.
    unit : str
        ``"N"``, ``"1"`` or ``"m"``.
    details : dict
        What certifies it: ``feasibility`` (the :class:`FeasibilityResult` of a tension condition; for several
        wrench or acceleration vertices the last), ``closest_pair`` (interference: (N, 2) cable indices, ``i == j``
        for the platform), ``singular_values`` (wrench closure: (N, 6)), ``n_lp``, ``n_lp_only``.
    """

    name: str
    holds: BoolArray
    margin: FloatArray
    unit: str
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def fraction(self) -> float:
        """The share of the poses where the condition holds (NaN for none)."""
        return float(np.mean(self.holds)) if self.holds.size else float("nan")


def _batch(pose: Pose) -> Pose:
    if not isinstance(pose, Pose):
        raise WorkspaceError(f"poses must be a taut.robots.Pose, got {type(pose).__name__}")
    return pose if pose.is_batch else Pose(pose.position[None], pose.rotation[None])


def _tension_result(name: str, results: Sequence[FeasibilityResult]) -> ConditionResult:
    margin = np.min([result.margin for result in results], axis=0)
    return ConditionResult(name, margin >= 0.0, margin, "N", {
        "feasibility": results[-1], "n_lp": sum(result.n_lp for result in results),
        "n_lp_only": sum(result.n_lp_only for result in results)})


def static(robot: SpatialRobot, poses: Pose, *, payload: float = 0.0, t_min: ArrayLike | None = None,
           t_max: ArrayLike | None = None, method: str = "auto", chunk_size: int = DEFAULT_CHUNK,
           progress: Callable[[float], object] | None = None) -> ConditionResult:
    """The static condition at each pose (module docstring).

    Parameters
    ----------
    robot, poses, payload, t_min, t_max, method, chunk_size, progress
        As for :func:`wrench_feasible_condition`.

    Returns
    -------
    ConditionResult
    """
    return replace(wrench_feasible_condition(robot, poses, payload=payload, t_min=t_min, t_max=t_max, method=method,
                                             chunk_size=chunk_size, progress=progress), name="static")


def wrench_feasible_condition(robot: SpatialRobot, poses: Pose, *, payload: float = 0.0,
                              wrench: ArrayLike | None = None, wrench_box: tuple[ArrayLike, ArrayLike] | None = None,
                              t_min: ArrayLike | None = None, t_max: ArrayLike | None = None, method: str = "auto",
                              chunk_size: int = DEFAULT_CHUNK,
                              progress: Callable[[float], object] | None = None) -> ConditionResult:
    """The wrench-feasible condition: the static wrench plus ``wrench`` and every wrench of ``wrench_box``.

    Parameters
    ----------
    robot : SpatialRobot
        The robot.
    poses : Pose
        One pose or a batch (base frame).
    payload : float
        A point mass at the centre of mass, kg.
    wrench : (6,) array, optional
        A constant wrench on top of the static one, N and N m about ``P``, base frame.
    wrench_box : (lower, upper), optional
        Offsets of the wrench box (:func:`~taut.workspace.wrench_feasible`).
    t_min, t_max : float or (n,) array, optional
        Tension limits, N (default the robot's).
    method, chunk_size, progress
        As for :func:`~taut.workspace.wrench_feasible`.

    Returns
    -------
    ConditionResult
    """
    batch = _batch(poses)
    extra = _wrench("wrench", wrench)
    result = wrench_feasible(robot, batch, robot.static_wrench(batch, payload) + extra, t_min, t_max,
                             wrench_box=wrench_box, method=method, chunk_size=chunk_size, progress=progress)
    return _tension_result("wrench-feasible", [result])


def _wrench(name: str, value: ArrayLike | None) -> FloatArray:
    array = np.zeros(6) if value is None else np.asarray(value, dtype=float)
    if array.shape != (6,) or not np.all(np.isfinite(array)):
        raise WorkspaceError(f"{name} must be 6 finite numbers (N, N m), got {value!r}")
    return array


def acceleration_vertices(accelerations: ArrayLike) -> FloatArray:
    """A set of platform accelerations as its vertices: ``(K, 6)`` rows as given, or the ``2^k`` corners of the box
    ``[-h, h]`` for six half-widths ``h`` (``k`` of them non-zero).

    Parameters
    ----------
    accelerations : array_like
        ``(6,)`` half-widths, or ``(K, 6)`` vertices: ``(a, alpha)`` of ``P``, m/s^2 and rad/s^2, base frame.

    Returns
    -------
    ndarray
        (K, 6).

    Raises
    ------
    WorkspaceError
        A wrong shape, NaN/inf or negative half-widths.
    """
    array = np.asarray(accelerations, dtype=float)
    if array.ndim == 1 and array.shape == (6,):
        if np.any(array < 0.0) or not np.all(np.isfinite(array)):
            raise WorkspaceError(f"accelerations: half-widths must be 6 finite numbers >= 0, got {array.tolist()}")
        return np.array(list(itertools.product(*[(-h, h) if h > 0 else (0.0,) for h in array])))
    if array.ndim != 2 or array.shape[1] != 6 or len(array) == 0 or not np.all(np.isfinite(array)):
        raise WorkspaceError(f"accelerations must be 6 half-widths or (K, 6) finite vertices, got shape {array.shape}")
    return array


def inertial_wrenches(robot: SpatialRobot, rotations: FloatArray, accelerations: FloatArray, payload: float = 0.0,
                      payload_point: ArrayLike | None = None) -> FloatArray:
    """``M(R) (a, alpha)`` at rest for each rotation and acceleration, ``(N, K, 6)``: N and N m about ``P``.

    Parameters
    ----------
    robot : SpatialRobot
        With an inertia.
    rotations : ndarray
        (N, 3, 3) base <- platform.
    accelerations : ndarray
        (K, 6) ``(a, alpha)``, m/s^2 of ``P`` and rad/s^2.
    payload, payload_point
        As for :meth:`taut.robots.SpatialRobot.static_wrench`.

    Returns
    -------
    ndarray

    Raises
    ------
    RobotModelError
        The robot has no inertia.
    """
    from taut.robots.spatial_dynamics import MassProperties, SpatialDynamics

    dynamics = SpatialDynamics(robot, MassProperties.of(robot).with_point_mass(payload, payload_point))
    # M depends on the rotation alone, and a grid's poses share a few rotations
    distinct, index = np.unique(rotations.reshape(len(rotations), 9), axis=0, return_inverse=True)
    matrices = np.stack([dynamics.mass_matrix(rotation.reshape(3, 3)) for rotation in distinct])
    return np.einsum("uij,kj->uki", matrices, accelerations)[index.ravel()]


def dynamic_feasible(robot: SpatialRobot, poses: Pose, accelerations: ArrayLike, *, payload: float = 0.0,
                     wrench: ArrayLike | None = None, t_min: ArrayLike | None = None, t_max: ArrayLike | None = None,
                     method: str = "auto", chunk_size: int = DEFAULT_CHUNK,
                     progress: Callable[[float], object] | None = None) -> ConditionResult:
    """The dynamic-feasible condition: every acceleration of a set at rest (module docstring).

    Parameters
    ----------
    robot : SpatialRobot
        With an inertia (its file's ``platform.inertia``).
    accelerations : array_like
        (6,) half-widths of a box or (K, 6) vertices (:func:`acceleration_vertices`).
    poses, payload, wrench, t_min, t_max, method, chunk_size, progress
        As for :func:`wrench_feasible_condition`; the payload is in the weight and the inertia, and ``progress``
        counts poses once over all vertices.

    Returns
    -------
    ConditionResult
    """
    batch = _batch(poses)
    vertices = acceleration_vertices(accelerations)
    base = robot.static_wrench(batch, payload) + _wrench("wrench", wrench)
    inertial = inertial_wrenches(robot, batch.rotation, vertices, payload)
    share = None if progress is None else (lambda count: progress(count / len(vertices)))
    results = [wrench_feasible(robot, batch, base + inertial[:, k], t_min, t_max, method=method,
                               chunk_size=chunk_size, progress=share) for k in range(len(vertices))]
    outcome = _tension_result("dynamic-feasible", results)
    outcome.details["accelerations"] = vertices
    return outcome


def singular_values(robot: SpatialRobot, poses: Pose, chunk_size: int = DEFAULT_CHUNK) -> FloatArray:
    """The singular values of ``W`` at each pose, descending, ``(N, 6)`` (moment rows in m, force rows unitless).

    Parameters
    ----------
    robot, poses, chunk_size
        As for :func:`wrench_feasible_condition`.

    Returns
    -------
    ndarray
    """
    batch = _batch(poses)
    out = np.empty((len(batch), 6))
    for start in range(0, len(batch), chunk_size):
        out[start:start + chunk_size] = np.linalg.svd(robot.structure_matrix(batch[start:start + chunk_size]),
                                                      compute_uv=False)
    return out


def wrench_closure(robot: SpatialRobot, poses: Pose, *, method: str = "auto", chunk_size: int = DEFAULT_CHUNK,
                   progress: Callable[[float], object] | None = None) -> ConditionResult:
    """The wrench-closure condition and its closure margin at each pose (module docstring).

    Parameters
    ----------
    method : {"auto", "exact", "lp"}
        As for :func:`~taut.workspace.wrench_feasible`, for the redundancy ``n - 7`` of the normalised problem.
    robot, poses, chunk_size, progress
        As for :func:`wrench_feasible_condition`.

    Returns
    -------
    ConditionResult
    """
    from taut.workspace import kernel as exact_kernel
    from taut.workspace.feasibility import _method, certified_margins

    batch = _batch(poses)
    n = robot.n_cables
    used = _method(method, n - 7, robot.name)
    kernel = exact_kernel if used == "exact" else None
    t_lo, t_hi = np.zeros(n), np.ones(n)
    w = np.zeros((min(chunk_size, len(batch)), 7))
    w[:, 6] = 1.0
    margin = np.empty(len(batch))
    sigma = np.empty((len(batch), 6))
    n_lp = n_lp_only = 0
    for start in range(0, len(batch), chunk_size):
        W = robot.structure_matrix(batch[start:start + chunk_size])
        count = len(W)
        sigma[start:start + count] = np.linalg.svd(W, compute_uv=False)
        normalised = np.ascontiguousarray(np.concatenate([W, np.ones((count, 1, n))], axis=1))
        chunk, _, _, lp, lp_only = certified_margins(normalised, np.ascontiguousarray(w[:count]), t_lo, t_hi, kernel)
        margin[start:start + count] = n * chunk
        n_lp += lp
        n_lp_only += lp_only
        if progress is not None:
            progress(count)
    full_rank = sigma[:, -1] > RANK_RTOL * sigma[:, 0]
    margin = np.where(full_rank, margin, np.minimum(margin, 0.0))
    return ConditionResult("wrench-closure", margin > CLOSURE_TOL, margin, "1", {
        "singular_values": sigma, "method": used, "n_lp": n_lp, "n_lp_only": n_lp_only})


def _sharing(robot: SpatialRobot) -> BoolArray:
    """Pairs of cables that share a frame or a platform anchor."""
    same = lambda points: np.linalg.norm(points[:, None] - points[None], axis=-1) <= 1e-9
    return same(robot.frame_anchors) | same(robot.platform_anchors)


def interference_free(robot: SpatialRobot, poses: Pose, *, clearance: float | None = None,
                      chunk_size: int = DEFAULT_CHUNK,
                      progress: Callable[[float], object] | None = None) -> ConditionResult:
    """The interference-free condition at each pose (module docstring).

    Parameters
    ----------
    clearance : float, optional
        m (default ``robot.cable.clearance``).
    robot, poses, chunk_size, progress
        As for :func:`wrench_feasible_condition`.

    Returns
    -------
    ConditionResult

    Raises
    ------
    WorkspaceError
        A negative or non-finite clearance.
    """
    keep = robot.cable.clearance if clearance is None else clearance
    if not (isinstance(keep, (int, float)) and np.isfinite(keep) and keep >= 0.0):
        raise WorkspaceError(f"clearance must be a number >= 0 m, got {clearance!r}")
    batch = _batch(poses)
    n = robot.n_cables
    skip = _sharing(robot) & ~np.eye(n, dtype=bool)
    least = np.empty(len(batch))
    pair: IntArray = np.empty((len(batch), 2), dtype=np.int64)
    for start in range(0, len(batch), chunk_size):
        distances = robot.cable_distances(batch[start:start + chunk_size])
        distances[:, skip] = np.inf
        flat = distances.reshape(len(distances), -1)
        index = np.argmin(flat, axis=1)
        least[start:start + len(distances)] = flat[np.arange(len(flat)), index]
        pair[start:start + len(distances)] = np.stack(np.unravel_index(index, (n, n)), axis=1)
        if progress is not None:
            progress(len(distances))
    margin = least - float(keep)
    return ConditionResult("interference-free", margin > 0.0, margin, "m",
                           {"closest_pair": pair, "clearance_m": float(keep)})


def evaluate_conditions(robot: SpatialRobot, poses: Pose, conditions: Sequence[str] = ("wrench-feasible",), *,
                        payload: float = 0.0, wrench: ArrayLike | None = None,
                        wrench_box: tuple[ArrayLike, ArrayLike] | None = None,
                        accelerations: ArrayLike | None = None, clearance: float | None = None,
                        t_min: ArrayLike | None = None, t_max: ArrayLike | None = None, method: str = "auto",
                        chunk_size: int = DEFAULT_CHUNK,
                        progress: Callable[[float], object] | None = None) -> dict[str, ConditionResult]:
    """Several conditions at the same poses; they hold together where each holds.

    Parameters
    ----------
    conditions : sequence of str
        Names from :data:`CONDITIONS` (each once).
    robot, poses, payload, wrench, wrench_box, t_min, t_max, method, chunk_size
        As for :func:`wrench_feasible_condition`.
    accelerations : array_like, optional
        The set of ``dynamic-feasible`` (required by it).
    clearance : float, optional
        Of ``interference-free`` (default the robot's).
    progress : callable, optional
        Called with poses done; one pass per condition.

    Returns
    -------
    dict
        Condition name -> :class:`ConditionResult`, in the order asked.

    Raises
    ------
    WorkspaceError
        An unknown or repeated condition, ``dynamic-feasible`` without accelerations, bad settings.
    """
    names = list(conditions)
    unknown = [name for name in names if name not in CONDITIONS]
    if unknown or not names or len(set(names)) != len(names):
        raise WorkspaceError(f"conditions must be distinct names from {list(CONDITIONS)}, got {names}")
    if "dynamic-feasible" in names and accelerations is None:
        raise WorkspaceError("dynamic-feasible needs a set of accelerations (six half-widths or (K, 6) vertices)")
    tension: dict[str, Any] = {"t_min": t_min, "t_max": t_max, "method": method, "chunk_size": chunk_size,
                               "progress": progress}
    out: dict[str, ConditionResult] = {}
    for name in names:
        if name == "static":
            out[name] = static(robot, poses, payload=payload, **tension)
        elif name == "wrench-feasible":
            out[name] = wrench_feasible_condition(robot, poses, payload=payload, wrench=wrench,
                                                  wrench_box=wrench_box, **tension)
        elif name == "dynamic-feasible":
            assert accelerations is not None
            out[name] = dynamic_feasible(robot, poses, accelerations, payload=payload, wrench=wrench, **tension)
        elif name == "wrench-closure":
            out[name] = wrench_closure(robot, poses, method=method, chunk_size=chunk_size, progress=progress)
        else:
            out[name] = interference_free(robot, poses, clearance=clearance, chunk_size=chunk_size,
                                          progress=progress)
    return out


def jointly(results: dict[str, ConditionResult]) -> BoolArray:
    """Where every condition of ``results`` holds.

    Parameters
    ----------
    results : dict
        From :func:`evaluate_conditions`.

    Returns
    -------
    ndarray
        (N,) bool.
    """
    return np.logical_and.reduce([result.holds for result in results.values()])


@dataclass(frozen=True, eq=False)
class PoseMetrics:
    """The metrics of :func:`pose_metrics` at N poses.

    Parameters
    ----------
    capacity_margin : (N,) array
        N (the static wrench; :func:`~taut.workspace.wrench_feasible`).
    dexterity : (N,) array
        The condition number of ``W``, ``sigma_max / sigma_min`` (>= 1; inf at a singular pose).
    smallest_stiffness : (N,) array
        N/m, the least translational stiffness with the rotation free
        (:func:`taut.robots.elastostatics.platform_stiffness`) at the capacity margin's tensions; NaN for
        ideal cables or infeasible poses.
    """

    capacity_margin: FloatArray
    dexterity: FloatArray
    smallest_stiffness: FloatArray


def pose_metrics(robot: SpatialRobot, poses: Pose, *, payload: float = 0.0, t_min: ArrayLike | None = None,
                 t_max: ArrayLike | None = None, method: str = "auto",
                 chunk_size: int = DEFAULT_CHUNK) -> PoseMetrics:
    """Capacity margin, dexterity and smallest stiffness at each pose.

    Parameters
    ----------
    robot, poses, payload, t_min, t_max, method, chunk_size
        As for :func:`wrench_feasible_condition` (with ideal cables the stiffness is NaN).

    Returns
    -------
    PoseMetrics
    """
    from taut.robots.elastostatics import platform_stiffness

    batch = _batch(poses)
    feasibility = wrench_feasible(robot, batch, robot.static_wrench(batch, payload), t_min, t_max, method=method,
                                  chunk_size=chunk_size)
    sigma = singular_values(robot, batch, chunk_size)
    with np.errstate(divide="ignore"):
        dexterity = np.where(sigma[:, -1] > 0.0, sigma[:, 0] / sigma[:, -1], np.inf)
    stiffness = np.full(len(batch), np.nan)
    usable = feasibility.feasible & np.all(feasibility.tensions > 0.0, axis=1)
    if robot.cable.model != "ideal" and usable.any():
        for start in range(0, len(batch), chunk_size):
            chunk = np.arange(start, min(start + chunk_size, len(batch)))[usable[start:start + chunk_size]]
            if chunk.size:
                stiffness[chunk] = platform_stiffness(robot, batch[chunk], feasibility.tensions[chunk],
                                                      payload=payload).smallest
    return PoseMetrics(feasibility.margin, dexterity, stiffness)
