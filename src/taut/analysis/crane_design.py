"""Choosing the crane's top anchors a4-a6 with the feasibility analysis.

The ``crane`` scenario moves a4-a6 of Table 1 to ``z = 0`` (the top of frame A)
so cables 4-6 loop under their pulleys on C.  :func:`search_crane_anchors`
scans their ``y`` positions on a grid and scores each choice along the paper's
desired trajectory: the reduced system (``psi_b`` row dropped, eq. 30) must be
wrench-feasible with a large margin above ``t_min`` while the full 6-DOF system
should not be.  For speed the scan uses the exact closed forms for one
redundancy (reduced, r = 1) and none (full, r = 0) with no upper bound; the
chosen geometry is then checked with :func:`taut.workspace.feasibility.wrench_feasible`.

``python -m taut.analysis.crane_design`` runs the search and prints the best
choices (the numbers of docs/model.md, "How the crane anchors were chosen").
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from taut.analysis.feasibility import required_wrench
from taut.analysis.trajectory import PAPER_DURATION, paper_desired_trajectory
from taut.errors import RobotModelError
from taut.robots.paper import REDUCED_DROP, dual_stage
from taut.robots.robot import PlanarRobot
from taut.robots.ship import ShipMotion
from taut.typing import FloatArray

#: Null-vector components smaller than this count as zero in the r = 1 closed form.
_NULL_TOL = 1e-9


def square_margin(W: FloatArray, w: FloatArray, t_min: float) -> FloatArray:
    """Margin ``min(W^-1 w) - t_min`` for square ``W`` (``(K, n, n)``); ``-inf`` where singular.

    Parameters
    ----------
    W : ndarray
        ``(K, n, n)`` structure matrices.
    w : ndarray
        ``(K, n)`` wrenches (N, N m).
    t_min : float
        Lower tension bound, N.

    Returns
    -------
    ndarray
        ``(K,)`` margins, N; ``-inf`` where ``W`` is singular.
    """
    singular = np.linalg.cond(W) > 1e12
    safe = np.where(singular[:, None, None], np.eye(W.shape[-1]), W)
    tensions = np.linalg.solve(safe, w[..., None])[..., 0]
    return np.where(singular, -np.inf, tensions.min(axis=-1) - t_min)


def one_redundancy_margin(W: FloatArray, w: FloatArray, t_min: float) -> FloatArray:
    """``max_m min_i (Tbar + n m)_i - t_min`` for ``(K, n-1, n)`` full-rank ``W`` (no upper bound).

    ``Tbar`` is the minimum-norm solution and ``n`` the null vector, both from
    one SVD of each ``W``.  The maximum of the concave piecewise-linear
    function of ``m`` sits at a crossing of two of its lines unless all null
    components have one sign.

    Parameters
    ----------
    W : ndarray
        ``(K, n-1, n)`` structure matrices.
    w : ndarray
        ``(K, n-1)`` wrenches (N, N m), or ``(J, K, n-1)``: J wrenches per
        structure matrix, which share its SVD.
    t_min : float
        Lower tension bound, N.

    Returns
    -------
    ndarray
        ``(K,)`` margins (``(J, K)`` for ``(J, K, n-1)`` wrenches), N: ``inf``
        when the null vector has one sign and no zero component (m raises every
        tension), ``-inf`` where ``W`` is rank deficient.
    """
    u, sigma, vt = np.linalg.svd(W)
    null = vt[:, -1, :]
    rank_deficient = sigma[:, -1] < 1e-12 * sigma[:, 0]
    # The minimum-norm solution V_r diag(1/sigma) U' w of the same SVD (numpy's pinv would factor again).
    coordinates = np.einsum("kij,...ki->...kj", u, w) / np.where(rank_deficient[:, None], 1.0, sigma)
    particular = np.einsum("kji,...kj->...ki", vt[:, :-1, :], coordinates)
    n_cables = W.shape[-1]
    best = np.full(particular.shape[:-1], -np.inf)
    for i, j in itertools.combinations(range(n_cables), 2):
        slope = null[:, i] - null[:, j]
        ok = np.abs(slope) > _NULL_TOL
        m = np.where(ok, (particular[..., j] - particular[..., i]) / np.where(ok, slope, 1.0), 0.0)
        value = (particular + null * m[..., None]).min(axis=-1)
        best = np.where(ok, np.maximum(best, value), best)
    one_sign = np.all(null >= -_NULL_TOL, axis=-1) | np.all(null <= _NULL_TOL, axis=-1)
    flat = np.abs(null) <= _NULL_TOL
    bounded_by_flat = np.where(flat, particular, np.inf).min(axis=-1)
    best = np.where(one_sign, bounded_by_flat, best)
    return np.where(rank_deficient, -np.inf, best - t_min)


def with_top_anchors(robot: PlanarRobot, y_positions: ArrayLike,
                     cables: tuple[str, ...] = ("4", "5", "6")) -> PlanarRobot:
    """``robot`` with the anchors of ``cables`` moved to ``(y, 0)``, keeping their routes.

    Parameters
    ----------
    robot : PlanarRobot
        The robot to copy.
    y_positions : array_like
        New y of each cable's anchor, m (frame A), one per entry of ``cables``.
    cables : tuple of str
        Names of the cables whose anchors move.

    Returns
    -------
    PlanarRobot
        A copy named ``"crane"``.

    Raises
    ------
    RobotModelError
        ``y_positions`` and ``cables`` differ in length.
    """
    y_positions = list(np.asarray(y_positions, dtype=float))
    if len(y_positions) != len(cables):
        raise RobotModelError(f"need one y position per cable {cables}, got {len(y_positions)}")
    moved = dict(zip(cables, y_positions))
    routes = tuple(
        dataclasses.replace(c, anchor=(moved[c.name], 0.0)) if c.name in moved else c for c in robot.cables
    )
    return dataclasses.replace(robot, cables=routes, name="crane")


@dataclass(frozen=True)
class AnchorScore:
    """Minimum margins (N) along the trajectory for one choice of anchors.

    Parameters
    ----------
    anchors : tuple of float
        y of the anchors of cables 4, 5 and 6 on ``z = 0``, m (frame A).
    reduced_static, reduced_dynamic : float
        Smallest margin above ``t_min`` of the reduced system (psi_b dropped,
        eq. 30) under the static and the dynamic wrench, N.
    full_static : float
        Smallest margin of the full 6-DOF (square) system under the static
        wrench, N; ``-inf`` if singular somewhere.
    full_fraction_feasible : float
        Share of the trajectory's samples where the full system is feasible.
    """

    anchors: tuple[float, float, float]
    reduced_static: float
    reduced_dynamic: float
    full_static: float
    full_fraction_feasible: float

    @property
    def reduced_worst(self) -> float:
        """The worse of ``reduced_static`` and ``reduced_dynamic``, N."""
        return min(self.reduced_static, self.reduced_dynamic)


def trajectory_wrenches(robot: PlanarRobot, times: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Poses of the paper's desired trajectory and two required wrenches (``(K, 6)`` each).

    ``static``: gravity only; ``dynamic``: ``M xdd_d + D(x_d, xdot_d, X_A)``
    with the paper's ship motion.

    Parameters
    ----------
    robot : PlanarRobot
        The dual-stage robot.
    times : ndarray
        Sample times, s.

    Returns
    -------
    pose, static, dynamic : ndarray
        ``(K, 6)`` each: the desired poses (m, rad) and the two wrenches (N, N m).
    """
    pose, velocity, acceleration = paper_desired_trajectory(times)
    ship = ShipMotion.paper()
    static = required_wrench(robot, pose)
    dynamic = required_wrench(robot, pose, velocity, acceleration, [ship.state(t) for t in times])
    return pose, static, dynamic


def score_anchors(
    robot: PlanarRobot, pose: FloatArray, static: FloatArray, dynamic: FloatArray, t_min: float
) -> AnchorScore:
    """Closed-form margins of ``robot`` along the desired trajectory.

    Parameters
    ----------
    robot : PlanarRobot
        The dual-stage robot with the anchors to score.
    pose, static, dynamic : ndarray
        ``(K, 6)`` each, from :func:`trajectory_wrenches`: the desired poses
        (m, rad) and the static and dynamic required wrenches (N, N m).
    t_min : float
        Lower tension bound, N.

    Returns
    -------
    AnchorScore
    """
    W = robot.structure_matrix(pose)
    keep = [i for i in range(robot.n_dof) if i != robot.layout.dof_index(REDUCED_DROP)]
    reduced_static, reduced_dynamic = one_redundancy_margin(
        W[:, keep], np.stack([static[:, keep], dynamic[:, keep]]), t_min
    )
    full = square_margin(W, static, t_min)
    anchors = tuple(c.anchor[0] for c in robot.cables[3:])
    return AnchorScore(
        anchors=anchors,  # type: ignore[arg-type]
        reduced_static=float(reduced_static.min()),
        reduced_dynamic=float(reduced_dynamic.min()),
        full_static=float(full.min()),
        full_fraction_feasible=float(np.mean(full >= 0)),
    )


def search_crane_anchors(
    y_grid: ArrayLike = np.arange(-3.0, 3.01, 0.25),
    t_min: float = 50.0,
    n_samples: int = 201,
    min_spacing: float = 0.2,
) -> list[AnchorScore]:
    """Score every ordered choice ``y4 > y5 > y6`` from ``y_grid`` (m); best reduced margin first.

    Choices with an anchor closer than ``min_spacing`` (m) to a1-a3 (which
    stay at their Table 1 places on ``z = 0``) are skipped, and only choices
    whose full 6-DOF system is infeasible somewhere along the trajectory are
    returned.  The score is the worst of the static and dynamic reduced margins.

    Parameters
    ----------
    y_grid : array_like
        Candidate y positions of the anchors, m.
    t_min : float
        Lower tension bound, N.
    n_samples : int
        Samples of the 20 s desired trajectory.
    min_spacing : float
        Smallest distance of a candidate to a1-a3, m.

    Returns
    -------
    list of AnchorScore
        Sorted by ``reduced_worst``, largest first.
    """
    base = dual_stage("paper")
    times = np.linspace(0.0, PAPER_DURATION, n_samples)
    top = np.array([c.anchor[0] for c in base.cables[:3]])
    # The required wrenches depend on the masses alone, not on where the cables are anchored.
    pose, static, dynamic = trajectory_wrenches(base, times)
    scores = []
    for y4, y5, y6 in itertools.combinations(sorted(np.asarray(y_grid, dtype=float), reverse=True), 3):
        if np.min(np.abs(top[:, None] - np.array([y4, y5, y6]))) < min_spacing:
            continue
        try:
            score = score_anchors(with_top_anchors(base, (y4, y5, y6)), pose, static, dynamic, t_min)
        except ValueError:
            continue  # a segment of zero length along the trajectory
        if score.full_fraction_feasible < 1.0:
            scores.append(score)
    return sorted(scores, key=lambda s: -s.reduced_worst)


def main() -> None:
    """Run :func:`search_crane_anchors` with its defaults and print the count and the five best choices."""
    scores = search_crane_anchors()
    print(f"{len(scores)} candidates whose full system is infeasible somewhere; the best by reduced margin:")
    for score in scores[:5]:
        y4, y5, y6 = score.anchors
        print(f"  (y4, y5, y6) = ({y4:5.2f}, {y5:5.2f}, {y6:5.2f}) m: reduced margin {score.reduced_static:6.1f} N "
              f"static, {score.reduced_dynamic:6.1f} N dynamic; full system feasible on "
              f"{100 * score.full_fraction_feasible:.0f} % of the trajectory")


if __name__ == "__main__":
    main()
