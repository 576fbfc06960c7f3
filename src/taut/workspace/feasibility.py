"""Wrench feasibility and capacity margin of a planar or spatial robot, vectorised over poses, every verdict
certified.

For a pose with structure matrix ``W`` and the wrench ``w`` the cables must
supply, the **capacity margin** is the linear programme

    s* = max s   subject to   W T = w,   t_min + s <= T <= t_max - s,

and the pose is **wrench feasible** iff ``s* >= 0`` (some ``T`` within the
limits produces ``w``).  ``s*`` (N) is how far every tension can stay from both
limits; ``+inf`` when it is unbounded (no upper limits and a null-space
direction that tightens every cable), ``-inf`` when no ``T`` at all solves
``W T = w`` (a singular pose).  Whether some ``T`` exists does not depend on
which margin measures it, so the verdict is also that of the margin above
``t_min`` alone (``T >= t_min + s``, ``T <= t_max``); the two margins are equal
when ``t_max`` is infinite.

Both kinds of robot go through the same code: a :class:`~taut.robots.SpatialRobot`
at :class:`~taut.robots.Pose` s (rows of ``W``: force x, y, z and moment about
``P``, named after the twist coordinates ``x, y, z, rx, ry, rz``, base frame), a
:class:`~taut.robots.PlanarRobot` at states ``x`` (one row per coordinate, frame
A); ``drop`` leaves rows out (the paper's reduced system, eq. 30, drops
``psi_b``).

Two methods, the same answers:

``"exact"`` (redundancy 0 <= r = n - m <= 2, m the rows kept)
    the vertex enumeration of :mod:`taut.workspace.kernel`, one compiled kernel;
``"lp"``
    one HiGHS LP per pose, :func:`taut.allocation.feasibility.tension_margin`
    (the margin LP of the allocation layer).

Neither is trusted: each pose's answer is checked here in the original
variables.  The primal half is the tensions ``T``: residual ``|W T - w|`` and
``s_lo = min_i min(T_i - t_min,i, t_max,i - T_i)``, a margin they achieve.  The
dual half is a wrench-space vector ``y`` with ``c = W^T y``: since
``y . w = c . T <= sum_i max(c_i (t_min,i + s), c_i (t_max,i - s))`` for every
feasible ``T``, ``s_hi = (sum_i max(c_i t_min,i, c_i t_max,i) - y . w) / |c|_1``
bounds the margin from above.  ``s_lo >= 0`` makes ``T`` a witness of
feasibility, ``s_hi < 0`` makes ``y`` a Farkas witness of infeasibility.  A pose
of the exact method whose interval ``[s_lo, s_hi]`` is wider than
``EXACT_GAP_RTOL`` (relative to the tension scale), or contains 0, or whose
``W`` is rank deficient, is solved again by the LP; an LP answer whose
certificate fails is counted in ``n_lp_only`` (HiGHS's word alone).

A **wrench box** ``w + [lower, upper]`` asks for every wrench in the box: the
margin is the least over the box's vertices (the margin is concave in ``w``,
so its minimum over a box is at a vertex).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import product
from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike

from taut.allocation.feasibility import tension_margin
from taut.errors import WorkspaceError
from taut.robots.cable_checks import tension_limits
from taut.robots.pose import Pose
from taut.robots.robot import PlanarRobot
from taut.robots.spatial import SpatialRobot
from taut.typing import BoolArray, FloatArray

METHODS = ("auto", "exact", "lp")

#: Largest redundancy the exact method handles (C(2n, r) candidate vertices per pose).
EXACT_MAX_REDUNDANCY = 2

#: Residual |W T - w| accepted, relative to the tension scale.
RESIDUAL_RTOL = 1e-9

#: Width of the certified margin interval [s_lo, s_hi] accepted from the exact method, relative.
EXACT_GAP_RTOL = 1e-9

#: ... and from HiGHS (its primal/dual feasibility tolerances are 1e-7).
LP_GAP_RTOL = 1e-6

#: Entries of c = W^T y below this fraction of |c|_1 are taken as zero (rounding in y).
DUAL_ZERO_RTOL = 1e-13

DEFAULT_CHUNK = 8192


@dataclass(frozen=True, eq=False)
class FeasibilityResult:
    """Per-pose outcome of :func:`wrench_feasible`, for planar and spatial robots alike.

    Parameters
    ----------
    feasible : (N,) bool
        ``margin >= 0``: some tensions within the limits produce the wrench
        (every wrench of the box, if one was given).
    margin : (N,) float
        Capacity margin ``s*`` in N (least over the wrench box).
    tensions : (N, n) float
        Tensions (N) achieving the margin (at the box's worst vertex); NaN rows
        where no tensions solve ``W T = w``.
    certificate_gap : (N,) float
        ``s_hi - s_lo`` of the checked certificate, N (0 where the margin is
        infinite and certified, NaN where only HiGHS's word stands).
    method : str
        ``"exact"`` or ``"lp"``.
    n_lp : int
        Pose-wrench problems solved by the per-pose LP (all of them for
        ``"lp"``; for ``"exact"`` the ones its certificate sent there).
    n_lp_only : int
        Of those, the ones whose LP answer could not be certified.
    rows : tuple of str
        Names of the rows of ``W`` that were required (the robot's coordinates, ``drop`` left out).
    t_min, t_max : (n,) float
        The tension limits used, N.
    """

    feasible: BoolArray
    margin: FloatArray
    tensions: FloatArray
    certificate_gap: FloatArray
    method: str
    n_lp: int
    n_lp_only: int
    rows: tuple[str, ...]
    t_min: FloatArray
    t_max: FloatArray

    @property
    def fraction_feasible(self) -> float:
        """Share of the poses that are feasible, in [0, 1] (NaN for no poses)."""
        return float(np.mean(self.feasible)) if self.feasible.size else float("nan")

    @property
    def min_margin(self) -> float:
        """Smallest margin over the poses, N (NaN for no poses)."""
        return float(np.min(self.margin)) if self.margin.size else float("nan")


def _wrench_offsets(wrench_box: tuple[ArrayLike, ArrayLike] | None, rows: int) -> FloatArray:
    """Vertices of the box ``[lower, upper]`` (V, rows); a single zero offset without a box."""
    if wrench_box is None:
        return np.zeros((1, rows))
    try:
        lower, upper = (np.asarray(v, dtype=float) for v in wrench_box)
    except (TypeError, ValueError):
        raise WorkspaceError(f"wrench_box must be a pair (lower, upper) of {rows} numbers each (N, N m)") from None
    if lower.shape != (rows,) or upper.shape != (rows,):
        raise WorkspaceError(f"wrench_box bounds must have shape ({rows},), got {lower.shape} and {upper.shape}")
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
        raise WorkspaceError("wrench_box contains NaN or inf")
    if np.any(lower > upper):
        k = int(np.flatnonzero(lower > upper)[0])
        raise WorkspaceError(f"wrench_box: lower > upper for component {k}: {lower[k]} > {upper[k]}")
    choices = [(lo,) if lo == hi else (lo, hi) for lo, hi in zip(lower, upper)]
    return np.array(list(product(*choices)))


def certify(W: FloatArray, w: FloatArray, t_lo: FloatArray, t_hi: FloatArray, tensions: FloatArray,
            dual: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Primal and dual bounds of the capacity margin from tensions and a wrench-space dual vector.

    Parameters
    ----------
    W : (P, m, n) array
        Structure matrices.
    w : (P, m) array
        Wrenches the cables must supply (N, N m).
    t_lo, t_hi : (n,) arrays
        Tension limits (N); ``t_hi`` may be inf.
    tensions : (P, n) array
        Candidate tensions (N).
    dual : (P, m) array
        Candidate dual vectors ``y`` (any scale > 0).

    Returns
    -------
    s_lo, s_hi : (P,) arrays
        ``min_i min(T_i - t_lo,i, t_hi,i - T_i)`` and the dual bound (module docstring), N.
    residual : (P,) array
        ``|W T - w|_inf``, N.
    scale : (P,) array
        Tension scale of each problem (N): the largest of 1, ``|w|_inf``, the finite limits and ``|T|_inf``.
    """
    residual = np.abs(np.einsum("pmn,pn->pm", W, tensions) - w).max(axis=1)
    s_lo = np.minimum(tensions - t_lo, t_hi - tensions).min(axis=1)
    c = np.einsum("pmn,pm->pn", W, dual)
    norm = np.abs(c).sum(axis=1)
    c = np.where(np.abs(c) <= DUAL_ZERO_RTOL * norm[:, None], 0.0, c)
    with np.errstate(invalid="ignore"):
        support = np.where(c > 0.0, c * t_hi, np.where(c < 0.0, c * t_lo, 0.0)).sum(axis=1)
        s_hi = np.where(norm > 0.0, (support - np.einsum("pm,pm->p", dual, w)) / np.where(norm > 0, norm, 1.0),
                        np.inf)
    finite_hi = np.where(np.isfinite(t_hi), np.abs(t_hi), 0.0)
    scale = np.maximum.reduce([np.ones(len(w)), np.abs(w).max(axis=1), np.full(len(w), np.abs(t_lo).max()),
                               np.full(len(w), finite_hi.max()), np.abs(tensions).max(axis=1)])
    return s_lo, s_hi, residual, scale


def _lp_pose(W: FloatArray, w: FloatArray, t_lo: FloatArray, t_hi: FloatArray) -> tuple[float, FloatArray, float]:
    """One HiGHS margin LP and its certificate: ``(margin, tensions, gap)``; gap NaN if uncertified."""
    outcome = tension_margin(W, w, t_lo, t_hi, upper="shrink")
    n = W.shape[1]
    if outcome.margin == -np.inf:
        # No T solves W T = w: the least-squares residual y = w - W T_ls has W^T y = 0 and y . w = |y|^2 > 0.
        least = np.linalg.lstsq(W, w, rcond=None)[0]
        y = w - W @ least
        size = max(1.0, float(np.abs(w).max()))
        certified = np.abs(W.T @ y).max() <= RESIDUAL_RTOL * size and float(y @ w) > RESIDUAL_RTOL * size ** 2
        return -np.inf, np.full(n, np.nan), 0.0 if certified else np.nan
    if outcome.tensions is None or outcome.wrench_dual is None or not np.isfinite(outcome.margin):
        return outcome.margin, np.full(n, np.nan) if outcome.tensions is None else outcome.tensions, np.nan
    s_lo, s_hi, residual, scale = certify(W[None], w[None], t_lo, t_hi, outcome.tensions[None],
                                          outcome.wrench_dual[None])
    gap = float(s_hi[0] - s_lo[0])
    ok = residual[0] <= RESIDUAL_RTOL * scale[0] and -LP_GAP_RTOL * scale[0] <= gap <= LP_GAP_RTOL * scale[0]
    return outcome.margin, outcome.tensions, gap if ok else np.nan


def _exact_chunk(kernel: ModuleType, W: FloatArray, w: FloatArray, t_lo: FloatArray,
                 t_hi: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray]:
    """Kernel margins checked by :func:`certify`; returns margin, tensions, gap and the poses left for the LP."""
    count, n = W.shape[0], W.shape[2]
    margin, status = np.empty(count), np.empty(count, dtype=np.int64)
    tensions, multipliers = np.empty((count, n)), np.empty((count, n))
    kernel.capacity_margins(W, w, t_lo, t_hi, margin, tensions, multipliers, status)
    gap = np.full(count, np.nan)
    solved = status == kernel.SOLVED
    # z = W^T y: y from the normal equations (W has full rank where the kernel solved)
    dual = np.zeros((count, W.shape[1]))
    if solved.any():
        Ws = W[solved]
        normal = Ws @ Ws.transpose(0, 2, 1)
        dual[solved] = np.linalg.solve(normal, np.einsum("pmn,pn->pm", Ws, multipliers[solved])[..., None])[..., 0]
    s_lo, s_hi, residual, scale = certify(W, w, t_lo, t_hi, tensions, dual)
    tight = (residual <= RESIDUAL_RTOL * scale) & (np.abs(s_hi - s_lo) <= EXACT_GAP_RTOL * scale)
    decided = (s_lo >= 0.0) | (s_hi < 0.0)
    good = solved & tight & decided
    margin = np.where(good, s_lo, np.nan)
    gap[good] = (s_hi - s_lo)[good]
    unbounded = status == kernel.UNBOUNDED
    if unbounded.any():
        # the kernel's multipliers hold the ray dT/ds: W d = 0, d > 0, and no upper limit
        ray = multipliers[unbounded]
        null = np.abs(np.einsum("pmn,pn->pm", W[unbounded], ray)).max(axis=1)
        ray_scale = np.abs(ray).max(axis=1)
        ok = ((null <= RESIDUAL_RTOL * ray_scale) & (ray.min(axis=1) > RESIDUAL_RTOL * ray_scale)
              & bool(np.all(np.isinf(t_hi))) & (residual[unbounded] <= RESIDUAL_RTOL * scale[unbounded])
              & (s_lo[unbounded] >= 0.0))
        index = np.flatnonzero(unbounded)[ok]
        margin[index] = np.inf
        gap[index] = 0.0
        good[index] = True
    return margin, tensions, gap, ~good


def certified_margins(W: FloatArray, w: FloatArray, t_lo: FloatArray, t_hi: FloatArray,
                      kernel: ModuleType | None = None) -> tuple[FloatArray, FloatArray, FloatArray, int, int]:
    """Certified capacity margins of P problems ``W T = w``, ``t_lo + s <= T <= t_hi - s`` (module docstring).

    The exact kernel's answer where its certificate holds, one HiGHS LP per problem elsewhere (all of them
    without a kernel).

    Parameters
    ----------
    W : (P, m, n) array
        Structure matrices (C-contiguous).
    w : (P, m) array
        Wrenches (C-contiguous).
    t_lo, t_hi : (n,) arrays
        Tension limits, N (``t_hi`` may be inf).
    kernel : module, optional
        :mod:`taut.workspace.kernel` (None: the LP only).

    Returns
    -------
    margin : (P,) array
        N.
    tensions : (P, n) array
        Achieving it, N.
    gap : (P,) array
        ``s_hi - s_lo`` of the checked certificate (NaN: HiGHS's word only).
    n_lp, n_lp_only : int
        Problems the LP solved, and of those the uncertified ones.
    """
    count, n = W.shape[0], W.shape[2]
    if kernel is not None:
        margin, tensions, gap, redo = _exact_chunk(kernel, W, w, t_lo, t_hi)
    else:
        margin, tensions = np.empty(count), np.empty((count, n))
        gap, redo = np.empty(count), np.ones(count, dtype=bool)
    n_lp = n_lp_only = 0
    for j in np.flatnonzero(redo):
        margin[j], tensions[j], gap[j] = _lp_pose(W[j], w[j], t_lo, t_hi)
        n_lp += 1
        n_lp_only += 1 if np.isnan(gap[j]) else 0
    return margin, tensions, gap, n_lp, n_lp_only


def _method(method: str, redundancy: int, name: str) -> str:
    """The method ``method`` names for this redundancy: ``"auto"`` is exact for ``0 <= r <= 2``, the LP otherwise."""
    if method not in METHODS:
        raise WorkspaceError(f"method must be one of {METHODS}, got {method!r}")
    exact_fits = 0 <= redundancy <= EXACT_MAX_REDUNDANCY
    if method == "auto":
        return "exact" if exact_fits else "lp"
    if method == "exact" and not exact_fits:
        raise WorkspaceError(f'method="exact" handles redundancy 0..{EXACT_MAX_REDUNDANCY}; {name} has '
                             f'{redundancy} (use method="lp" or "auto")')
    return method


def wrench_feasible(robot: PlanarRobot | SpatialRobot, poses: Pose | ArrayLike, wrench: ArrayLike | None = None,
                    t_min: ArrayLike | None = None, t_max: ArrayLike | None = None, *, payload: float = 0.0,
                    drop: Sequence[str] = (), wrench_box: tuple[ArrayLike, ArrayLike] | None = None,
                    method: str = "auto", chunk_size: int = DEFAULT_CHUNK,
                    progress: Callable[[int], object] | None = None) -> FeasibilityResult:
    """Verdict and capacity margin at each pose (module docstring), for a planar or a spatial robot.

    Parameters
    ----------
    robot : PlanarRobot or SpatialRobot
        The robot.
    poses : Pose or array_like
        A spatial robot's :class:`~taut.robots.Pose` (one or a batch, base frame); a
        planar robot's states ``x``, ``(n_dof,)`` or ``(N, n_dof)`` (m, rad, frame A).
    wrench : array_like, optional
        The wrench the cables must supply, ``(n_dof,)`` or ``(N, n_dof)`` over all
        the robot's rows (force N, moment N m; spatial: about the reference point,
        base frame): e.g. inverse dynamics along a path.  Default: the static
        wrench (:meth:`SpatialRobot.static_wrench`, :meth:`PlanarRobot.static_wrench`)
        with ``payload``.
    t_min, t_max : float or (n,) array, optional
        Tension limits in N (default: a spatial robot's own; 0 and inf for a
        planar robot, which carries none).
    payload : float
        Point mass (kg) in the default static wrench, at the centre of mass (a
        planar robot: of its one body).
    drop : sequence of str
        Rows (coordinate names, :attr:`dof_names`) not required, e.g.
        ``("psi_b",)`` for the paper's reduced system (eq. 30).
    wrench_box : (lower, upper), optional
        Offsets ``(n_dof,)`` each: the pose must hold every wrench ``wrench + d``
        with ``lower <= d <= upper``.
    method : {"auto", "exact", "lp"}
        ``"auto"``: exact for redundancy 0..2, else the LP
        (the same certified answers, slower).
    chunk_size : int
        Poses per vectorised batch (memory: ~50 n bytes per pose).
    progress : callable, optional
        Called with the number of poses finished after each batch.

    Returns
    -------
    FeasibilityResult
        One entry per pose (a single pose gives arrays of length 1).

    Raises
    ------
    RobotModelError
        Bad poses (shape, NaN, a rotation that is not one), or a payload a planar
        robot of several bodies cannot place.
    WorkspaceError
        Bad robot, wrench, limits, rows to drop, box or method (naming the argument).
    """
    structure: Callable[[int, int], FloatArray]
    static: Callable[[], FloatArray]
    if isinstance(robot, SpatialRobot):
        if not isinstance(poses, Pose):
            raise WorkspaceError(f"poses of a spatial robot must be a taut.robots.Pose, got {type(poses).__name__}")
        spatial, pose = robot, poses if poses.is_batch else Pose(poses.position[None], poses.rotation[None])
        count = len(pose)
        structure = lambda start, stop: spatial.structure_matrix(pose[start:stop])
        static = lambda: spatial.static_wrench(pose, payload)
        default_limits: tuple[ArrayLike, ArrayLike] = (robot.t_min, robot.t_max)
    elif isinstance(robot, PlanarRobot):
        planar, states = robot, robot.layout.check_state("poses", np.atleast_2d(np.asarray(poses, dtype=float)))
        if states.ndim != 2:
            raise WorkspaceError(f"poses of a planar robot must have shape (N, {robot.n_dof}), got {states.shape}")
        count = len(states)
        structure = lambda start, stop: planar.structure_matrix(states[start:stop])
        static = lambda: planar.static_wrench(states, payload)
        default_limits = (0.0, np.inf)
    else:
        raise WorkspaceError(f"robot must be a PlanarRobot or a SpatialRobot, got {type(robot).__name__}")
    names = list(robot.dof_names)
    unknown = [name for name in drop if name not in names]
    if unknown:
        raise WorkspaceError(f"drop: unknown row(s) {unknown}; the rows are {names}")
    keep = [i for i, name in enumerate(names) if name not in set(drop)]
    w_all = static() if wrench is None else np.asarray(wrench, dtype=float)
    try:
        w = np.broadcast_to(w_all, (count, len(names)))[:, keep]
    except (TypeError, ValueError):
        raise WorkspaceError(f"wrench must have shape ({len(names)},) or ({count}, {len(names)}), "
                             f"got {np.shape(w_all)}") from None
    if not np.all(np.isfinite(w)):
        raise WorkspaceError(f"wrench contains NaN or inf (pose {int(np.flatnonzero(~np.isfinite(w).all(1))[0])})")
    n = robot.n_cables
    t_lo, t_hi = tension_limits(default_limits[0] if t_min is None else t_min,
                                default_limits[1] if t_max is None else t_max, robot.cable_names, WorkspaceError)
    offsets = _wrench_offsets(wrench_box, len(names))[:, keep]
    method = _method(method, n - len(keep), robot.name)
    if not isinstance(chunk_size, int) or chunk_size < 1:
        raise WorkspaceError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    kernel: ModuleType | None = None
    if method == "exact":
        from taut.workspace import kernel

    margin = np.full(count, np.inf)
    tensions = np.full((count, n), np.nan)
    gap = np.zeros(count)
    n_lp = n_lp_only = 0
    for start in range(0, count, chunk_size):
        stop = min(start + chunk_size, count)
        W = np.ascontiguousarray(structure(start, stop)[:, keep, :])
        for first, offset in enumerate(offsets):
            margin_chunk, tension_chunk, gap_chunk, lp, lp_only = certified_margins(
                W, np.ascontiguousarray(w[start:stop] + offset), t_lo, t_hi, kernel)
            n_lp += lp
            n_lp_only += lp_only
            worse = (margin_chunk < margin[start:stop]) | (first == 0)
            index = start + np.flatnonzero(worse)
            margin[index], tensions[index], gap[index] = margin_chunk[worse], tension_chunk[worse], gap_chunk[worse]
        if progress is not None:
            progress(stop - start)
    for limit in (t_lo, t_hi):
        limit.setflags(write=False)
    return FeasibilityResult(feasible=margin >= 0.0, margin=margin, tensions=tensions, certificate_gap=gap,
                             method=method, n_lp=n_lp, n_lp_only=n_lp_only, rows=tuple(names[i] for i in keep),
                             t_min=t_lo, t_max=t_hi)
