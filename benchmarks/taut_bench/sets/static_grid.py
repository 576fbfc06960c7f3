"""``static-grid``: static wrench-feasibility problems of the crane over a grid of C positions.

B stays at the crane scenario's nominal pose (the trajectory offset, psi_b = 0)
and C moves over a ``ny x nz`` grid of ``(y_c, z_c)`` around its nominal
position (+-1 m in y, -0.6..+0.6 m in z; frame A, z down).  At each pose the
problem is the reduced static allocation of the paper's controller: the five
rows of ``W T = D(x, 0)`` (gravity only, frame A at rest) without psi_b, plus
the psi_b moment balance as the soft term ``rho (W_psi . T - D_psi)^2``.
Poses where no tensions exist are kept: they are infeasible problems.

:func:`grid_arrays` gives the same problems as stacked arrays for batched
allocation (``allocate_batch``), at any grid size.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from taut.allocation.problem import AllocationProblem, QuadraticTerm
from taut.errors import RankDeficientError
from taut_bench.problems import BenchProblem, ProblemSet, bench_problem

SCENARIO = "crane-reduced"
Y_SPAN, Z_SPAN = (-1.0, 1.0), (-0.6, 0.6)   # m around the nominal C position


@dataclass(frozen=True)
class GridArrays:
    """K stacked reduced static problems of the crane over a grid of C positions.

    Parameters
    ----------
    positions : ndarray
        ``(K, 2)`` ``(y_c, z_c)`` of C, m (frame A).
    W : ndarray
        ``(K, 5, 6)`` reduced structure matrices (the psi_b row dropped, eq. 30).
    w : ndarray
        ``(K, 5)`` static wrenches (gravity), N and N m.
    a : ndarray
        ``(K, 6)`` the dropped psi_b rows of the full structure matrix: the
        term rows.
    b : ndarray
        ``(K,)`` their targets, the psi_b components of the static wrench, N m.
    rho : float
        Weight of the psi_b term (the controller's ``rho``; 0: no term).
    t_min, t_max : float
        Tension bounds, N.
    """

    positions: np.ndarray
    W: np.ndarray
    w: np.ndarray
    a: np.ndarray
    b: np.ndarray
    rho: float
    t_min: float
    t_max: float

    def problem(self, k: int) -> AllocationProblem:
        """Problem k as an :class:`AllocationProblem`.

        Parameters
        ----------
        k : int
            Index of the grid point.

        Returns
        -------
        AllocationProblem
        """
        terms = (QuadraticTerm(self.a[k], float(self.b[k]), self.rho),) if self.rho > 0.0 else ()
        return AllocationProblem(W=self.W[k], w=self.w[k], t_min=self.t_min, t_max=self.t_max, terms=terms)


def grid_arrays(ny: int, nz: int) -> GridArrays:
    """The ``ny * nz`` static problems, vectorised over the grid.

    Parameters
    ----------
    ny, nz : int
        Grid points along y_c and z_c.
    """
    from taut.analysis.feasibility import required_wrench
    from taut.config import TrajectoryConfig, load_config
    from taut.control.settings import ControllerConfig
    from taut.robots import REDUCED_DROP, PlanarRobot
    from taut.sim.closed_loop import build_scenario

    config = load_config(SCENARIO)
    scenario = build_scenario(config)
    robot = scenario.robot  # the scenario's own robot, however its file names it
    assert isinstance(robot, PlanarRobot) and isinstance(config.trajectory, TrajectoryConfig) \
        and isinstance(config.controller, ControllerConfig)  # the crane, its sinusoid and the paper's controller
    nominal = np.asarray(config.trajectory.offset, dtype=np.float64)
    names = robot.dof_names
    i_yc, i_zc, i_psi = names.index("y_c"), names.index("z_c"), names.index(REDUCED_DROP)
    keep = [i for i in range(robot.n_dof) if i != i_psi]
    y_values = nominal[i_yc] + np.linspace(*Y_SPAN, ny)
    z_values = nominal[i_zc] + np.linspace(*Z_SPAN, nz)
    poses = np.tile(nominal, (ny * nz, 1))
    poses[:, i_yc] = np.repeat(y_values, nz)
    poses[:, i_zc] = np.tile(z_values, ny)
    W = robot.structure_matrix(poses)
    wrench = required_wrench(robot, poses)
    return GridArrays(positions=poses[:, [i_yc, i_zc]], W=W[:, keep, :], w=wrench[:, keep],
                      a=W[:, i_psi, :], b=wrench[:, i_psi], rho=float(config.controller.rho),
                      t_min=float(scenario.t_min), t_max=float(scenario.t_max))


def build(ny: int, nz: int, seed: int, rating: float | None = None) -> ProblemSet:
    """The per-call static grid: ``ny * nz`` problems less the singular poses.

    Parameters
    ----------
    ny, nz : int
        Grid points along y_c and z_c.
    seed : int
        The suite's seed (recorded; the grid is deterministic).
    rating : float, optional
        A finite ``t_max`` (N) replacing the scenario's (so that the methods built on the middle of the
        bounds apply).
    """
    description = (f"crane, reduced static allocation (5x6 + psi_b term) at a {ny} x {nz} grid of C positions "
                   f"(y_c +-1 m, z_c +-0.6 m around nominal), B at its nominal pose"
                   + (f", t_max = {rating:g} N (a rating; the scenario has none)" if rating is not None else ""))
    arrays = grid_arrays(ny, nz)
    if rating is not None:
        arrays = dataclasses.replace(arrays, t_max=float(rating))
    items: list[BenchProblem] = []
    for k in range(len(arrays.w)):
        try:
            problem = arrays.problem(k)
        except RankDeficientError:  # a singular pose of the grid has no allocation problem
            continue
        items.append(bench_problem(problem, "grid", len(items), y_c=float(arrays.positions[k, 0]),
                                   z_c=float(arrays.positions[k, 1])))
    return ProblemSet("static-grid", description, tuple(items), seed)
