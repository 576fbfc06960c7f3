"""Workspaces on a grid of positions: verdicts and margins over orientation sets, volume with its error.

A :class:`PositionGrid` tiles a box with cubic cells of edge ``h``; each cell
stands for its centre.  A cell is in the workspace when the centre's pose
meets every condition asked (:mod:`taut.workspace.conditions`; by default
wrench feasibility) for **every** orientation of the set and **every** wrench of
the box (the "total orientation workspace" of a set; one orientation gives the
constant-orientation workspace).  Each condition's margin is the least over
them.  :meth:`GridWorkspace.connected` keeps the cells connected (through
faces, edges or corners) to a home position, ``scipy.ndimage.label``.

Volume and its grid-resolution error: ``V = h^3 * (feasible cells)``.  A cell
the workspace boundary passes through is counted whole or not at all, so the
error comes from those cells.  If the grid resolves the boundary (no part of
the workspace or of its complement thinner than a cell), every such cell has a
neighbour (of its 26) with the other verdict, hence
``V_low = V - h^3 * (feasible cells with an infeasible neighbour)`` and
``V_high = V + h^3 * (infeasible cells with a feasible neighbour)`` bracket the
true volume; :attr:`GridWorkspace.volume_error` is the larger distance.  The
bracket shrinks like ``h`` (surface / h^2 cells of volume h^3); the test suite
checks that refined grids stay inside coarser brackets.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage

from taut.budget import Estimate
from taut.errors import WorkspaceError
from taut.robots.pose import Pose
from taut.robots.spatial import SpatialRobot
from taut.typing import BoolArray, FloatArray
from taut.workspace.conditions import MARGIN_UNITS, evaluate_conditions, jointly
from taut.workspace.feasibility import DEFAULT_CHUNK

#: Cells of a grid whose step is not given.
DEFAULT_CELLS = 100_000

#: Memory of ``taut workspace`` (:func:`workspace_estimate`): the interpreter with numpy, scipy and the kernels,
#: and per grid cell (positions, wrenches, margins, the table and its CSV rows; measured 200-400 B on CoGiRo),
#: plus 8 B per cable (the tensions at the margin).
BASE_BYTES = 300e6
CELL_BYTES = 450.0

#: Poses a time estimate evaluates and times.
PROBE_POSES = 2048


@dataclass(frozen=True, eq=False)
class PositionGrid:
    """Cubic cells of edge ``step`` from ``lower``, ``shape`` cells per axis.

    Parameters
    ----------
    lower : ndarray
        (3,) lower corner of the grid, m (base frame).
    step : float
        Cell edge, m.
    shape : tuple of int
        Cells along x, y, z.
    """

    lower: FloatArray
    step: float
    shape: tuple[int, int, int]

    @classmethod
    def covering(cls, lower: ArrayLike, upper: ArrayLike, step: float | None = None) -> PositionGrid:
        """The cells of edge ``step`` that cover the box ``[lower, upper]``.

        The box's upper side is rounded up to whole cells; ``step=None`` gives
        about ``DEFAULT_CELLS`` cells, the step rounded to two significant digits.

        Parameters
        ----------
        lower, upper : array_like
            (3,) corners of the box, m (base frame).
        step : float, optional
            Cell edge, m.

        Returns
        -------
        PositionGrid

        Raises
        ------
        WorkspaceError
            If the bounds are not finite (3,) vectors with ``lower < upper``, or ``step`` is not a number > 0
            and at most the box's largest side.
        """
        low = np.asarray(lower, dtype=float)
        high = np.asarray(upper, dtype=float)
        if low.shape != (3,) or high.shape != (3,) or not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise WorkspaceError(f"bounds must be finite (x, y, z) triples in m, got {lower!r} and {upper!r}")
        if np.any(low >= high):
            axis = "xyz"[int(np.flatnonzero(low >= high)[0])]
            raise WorkspaceError(f"bounds: {axis}_min must be < {axis}_max, got {low.tolist()} .. {high.tolist()}")
        if step is None:
            step = float(f"{(float(np.prod(high - low)) / DEFAULT_CELLS) ** (1.0 / 3.0):.2g}")
        if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
            raise WorkspaceError(f"step must be a number > 0 m, got {step!r}")
        extent = [float(side) for side in high - low]
        if step > max(extent):
            raise WorkspaceError(f"step {step:g} m is larger than the box (its largest side: {max(extent):g} m)")
        with np.errstate(over="ignore"):
            per_axis = [side / step for side in extent]
        if not all(math.isfinite(cells) for cells in per_axis):
            raise WorkspaceError(f"step {step:g} m: the box holds more cells than a number can count")
        # Python integers: a grid too large to evaluate is still counted exactly (and refused by its estimate).
        counts = [max(1, math.ceil(cells - 1e-9)) for cells in per_axis]
        return cls(low, float(step), (counts[0], counts[1], counts[2]))

    @property
    def upper(self) -> FloatArray:
        """(3,) upper corner of the grid, m (base frame)."""
        return self.lower + self.step * np.array(self.shape)

    @property
    def size(self) -> int:
        """Number of cells."""
        return math.prod(self.shape)

    @property
    def cell_volume(self) -> float:
        """Volume of one cell, m^3."""
        return self.step ** 3

    def axes(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Cell centres along x, y, z (m)."""
        x, y, z = (self.lower[k] + self.step * (np.arange(self.shape[k]) + 0.5) for k in range(3))
        return x, y, z

    def positions(self, start: int = 0, stop: int | None = None) -> FloatArray:
        """Cell centres ``start..stop``, x slowest and z fastest (the order of ``reshape(shape)``).

        Parameters
        ----------
        start : int
            First flat cell index.
        stop : int, optional
            One past the last (default: all cells).

        Returns
        -------
        ndarray
            (count, 3), m (base frame).
        """
        index = np.arange(start, self.size if stop is None else min(stop, self.size))
        cells = np.stack(np.unravel_index(index, self.shape), axis=1)
        return self.lower + self.step * (cells + 0.5)


@dataclass(frozen=True, eq=False)
class GridWorkspace:
    """The wrench-feasible workspace of a robot on a :class:`PositionGrid`.

    Parameters
    ----------
    robot : SpatialRobot
    grid : PositionGrid
    rotations : (K, 3, 3) array
        The orientation set (every one must be feasible).
    feasible : bool array of ``grid.shape``
        Where every condition holds.
    margin : float array of ``grid.shape``
        Capacity margin (N) of the first tension condition, least over the orientations and the wrench box (NaN
        when no tension condition was asked).
    settings : dict
        What was asked (payload, wrench, wrench box, limits, method) for reports.
    n_lp, n_lp_only : int
        Problems solved by the per-pose LP, and of those the uncertified ones.
    seconds : float
        Wall time of the evaluation.
    margins : dict
        Condition -> its margin (grid shape, least over the orientations), unit in ``MARGIN_UNITS``.
    """

    robot: SpatialRobot
    grid: PositionGrid
    rotations: FloatArray
    feasible: np.ndarray
    margin: FloatArray
    settings: dict[str, Any]
    n_lp: int
    n_lp_only: int
    seconds: float
    margins: dict[str, FloatArray] = field(default_factory=dict)

    @property
    def conditions(self) -> tuple[str, ...]:
        """The conditions every cell of the workspace meets."""
        return tuple(self.margins) or ("wrench-feasible",)

    @property
    def volume(self) -> float:
        """``h^3`` times the feasible cells, m^3."""
        return float(np.count_nonzero(self.feasible)) * self.grid.cell_volume

    @property
    def volume_bounds(self) -> tuple[float, float]:
        """``(V_low, V_high)`` in m^3 (module docstring)."""
        return volume_bracket(self.feasible, self.grid.cell_volume)

    def connected(self, home: ArrayLike) -> BoolArray:
        """The feasible cells connected to the cell that holds ``home`` (through faces, edges or corners).

        Parameters
        ----------
        home : array_like
            (3,) a position, m (base frame).

        Returns
        -------
        ndarray
            Bool of ``grid.shape``; all False when the home cell is not feasible.

        Raises
        ------
        WorkspaceError
            ``home`` outside the grid.
        """
        point = np.asarray(home, dtype=float)
        cell = np.floor((point - self.grid.lower) / self.grid.step).astype(int) if point.shape == (3,) else None
        if cell is None or not np.all(np.isfinite(point)) or np.any(cell < 0) or np.any(cell >= self.grid.shape):
            raise WorkspaceError(f"home must be a position (3,) inside the grid box {self.grid.lower.tolist()} .. "
                                 f"{self.grid.upper.tolist()} m, got {home!r}")
        labels, _ = ndimage.label(self.feasible, structure=np.ones((3, 3, 3), dtype=bool))
        label = labels[tuple(cell)]
        return labels == label if label else np.zeros_like(self.feasible)

    @property
    def volume_error(self) -> float:
        """The larger distance from :attr:`volume` to its bounds, m^3."""
        low, high = self.volume_bounds
        return max(self.volume - low, high - self.volume)

    @property
    def reaches_bounds(self) -> bool:
        """Whether feasible cells touch the grid's box (the workspace may extend beyond it)."""
        f = self.feasible
        return bool(f[0].any() or f[-1].any() or f[:, 0].any() or f[:, -1].any() or f[:, :, 0].any()
                    or f[:, :, -1].any())

    def table(self) -> dict[str, np.ndarray]:
        """One row per cell: ``x_m, y_m, z_m`` (centre), ``feasible``, ``margin_N``; beyond wrench feasibility alone
        one ``margin_<condition>_<unit>`` column per condition."""
        positions = self.grid.positions()
        columns = {"x_m": positions[:, 0], "y_m": positions[:, 1], "z_m": positions[:, 2],
                   "feasible": self.feasible.ravel(), "margin_N": self.margin.ravel()}
        if self.conditions != ("wrench-feasible",):
            for name, margin in self.margins.items():
                columns[f"margin_{name.replace('-', '_')}_{MARGIN_UNITS[name]}"] = margin.ravel()
        return columns

    def summary(self) -> dict[str, Any]:
        """Plain-data summary for ``summary.json``."""
        low, high = self.volume_bounds
        euler = Pose(np.zeros((len(self.rotations), 3)), self.rotations).euler_xyz()
        finite = self.margin[np.isfinite(self.margin)]
        return {
            "robot": self.robot.name,
            "n_cables": self.robot.n_cables,
            # the robot drawn beside the cells (taut view): its anchors, base and platform frames
            "geometry": {"cable_names": list(self.robot.cable_names),
                         "frame_anchors_m": self.robot.frame_anchors.tolist(),
                         "platform_anchors_m": self.robot.platform_anchors.tolist()},
            "orientations_euler_xyz_deg": np.degrees(euler).round(9).tolist(),
            "bounds_m": [self.grid.lower.tolist(), self.grid.upper.tolist()],
            "step_m": self.grid.step,
            "cells": self.grid.size,
            "feasible_cells": int(np.count_nonzero(self.feasible)),
            "volume_m3": self.volume,
            "volume_bounds_m3": [low, high],
            "volume_error_m3": self.volume_error,
            "reaches_bounds": self.reaches_bounds,
            "margin_max_N": float(finite.max()) if finite.size else None,
            "conditions": list(self.conditions),
            "feasible_cells_by_condition": {name: int(np.count_nonzero(self._holds(name)))
                                            for name in self.margins},
            "settings": self.settings,
            "n_lp": self.n_lp,
            "n_lp_only": self.n_lp_only,
            "seconds": self.seconds,
        }


    def _holds(self, name: str) -> BoolArray:
        """Where condition ``name`` alone holds, from its margin."""
        from taut.workspace.conditions import CLOSURE_TOL

        margin = self.margins[name]
        return margin > CLOSURE_TOL if name == "wrench-closure" else margin > 0.0 if name == "interference-free" \
            else margin >= 0.0


def volume_bracket(cells: BoolArray, cell_volume: float) -> tuple[float, float]:
    """``(V_low, V_high)`` (m^3) of a set of cells (module docstring).

    Parameters
    ----------
    cells : ndarray
        Bool of a grid's shape.
    cell_volume : float
        m^3.

    Returns
    -------
    tuple of float
    """
    neighbours = np.ones((3, 3, 3), dtype=bool)
    next_to_outside = ndimage.binary_dilation(~cells, structure=neighbours, border_value=0)
    next_to_inside = ndimage.binary_dilation(cells, structure=neighbours, border_value=0)
    volume = float(np.count_nonzero(cells)) * cell_volume
    inner = np.count_nonzero(cells & next_to_outside)
    outer = np.count_nonzero(~cells & next_to_inside)
    return volume - inner * cell_volume, volume + outer * cell_volume


def default_bounds(robot: SpatialRobot) -> tuple[FloatArray, FloatArray]:
    """The frame anchors' bounding box, extended down to the floor ``z = 0`` (m).

    Parameters
    ----------
    robot : SpatialRobot
        The robot.

    Returns
    -------
    lower, upper : ndarray
        (3,) each, m (base frame).
    """
    lower = robot.frame_anchors.min(axis=0)
    upper = robot.frame_anchors.max(axis=0)
    lower[2] = min(lower[2], 0.0)
    return lower, upper


def grid_workspace(robot: SpatialRobot, grid: PositionGrid, rotations: ArrayLike | None = None, *,
                   payload: float = 0.0, wrench: ArrayLike | None = None,
                   wrench_box: tuple[ArrayLike, ArrayLike] | None = None, t_min: ArrayLike | None = None,
                   t_max: ArrayLike | None = None, method: str = "auto", chunk_size: int = DEFAULT_CHUNK,
                   progress: Callable[[float], object] | None = None,
                   conditions: Sequence[str] = ("wrench-feasible",), accelerations: ArrayLike | None = None,
                   clearance: float | None = None) -> GridWorkspace:
    """Evaluate the workspace of ``conditions`` on a grid (module docstring).

    Parameters
    ----------
    robot : SpatialRobot
    grid : PositionGrid
    rotations : (3, 3) or (K, 3, 3) array, optional
        Orientation set, base <- platform (default: the identity).
    payload : float
        Point mass (kg) at the platform's centre of mass, added to the static wrench.
    wrench : (6,) array, optional
        A constant wrench (N, N m about the reference point, base frame) the
        cables must supply on top of the static one (e.g. a process force).
    wrench_box : (lower, upper), optional
        Offsets of the wrench box (see :func:`~taut.workspace.feasibility.wrench_feasible`).
    t_min, t_max : float or (n,) array, optional
        Tension limits (default: the robot's).
    method, chunk_size, progress
        As for :func:`~taut.workspace.feasibility.wrench_feasible`; ``progress``
        counts positions times orientations (each condition adds its share).
    conditions : sequence of str
        From :data:`taut.workspace.conditions.CONDITIONS`; a cell must meet all.
    accelerations : array_like, optional
        The acceleration set of ``dynamic-feasible``.
    clearance : float, optional
        Of ``interference-free``, m (default the robot's).

    Returns
    -------
    GridWorkspace

    Raises
    ------
    WorkspaceError, RobotModelError
        On bad arguments, naming them.
    """
    started = time.perf_counter()
    orientation_set = orientation_array(rotations)
    extra = np.zeros(6) if wrench is None else np.asarray(wrench, dtype=float)
    holds, margins, n_lp, n_lp_only, used = orientation_set_conditions(
        robot, grid.positions(), orientation_set, conditions, payload=payload, wrench=extra, wrench_box=wrench_box,
        accelerations=accelerations, clearance=clearance, t_min=t_min, t_max=t_max, method=method,
        chunk_size=chunk_size, progress=progress)
    settings = {"payload_kg": float(payload), "wrench": extra.tolist(),
                "wrench_box": None if wrench_box is None else [np.asarray(v, dtype=float).tolist()
                                                               for v in wrench_box],
                "t_min_N": (robot.t_min if t_min is None else np.broadcast_to(t_min, robot.t_min.shape)).tolist(),
                "t_max_N": (robot.t_max if t_max is None else np.broadcast_to(t_max, robot.t_max.shape)).tolist(),
                "method": used, "gravity_m_s2": robot.gravity.tolist(), "conditions": list(conditions),
                "accelerations": None if accelerations is None else np.asarray(accelerations, float).tolist(),
                "clearance_m": robot.cable.clearance if clearance is None else float(clearance)}
    tension = next((margins[name] for name in margins if MARGIN_UNITS[name] == "N"), np.full(grid.size, np.nan))
    return GridWorkspace(robot=robot, grid=grid, rotations=orientation_set, feasible=holds.reshape(grid.shape),
                         margin=tension.reshape(grid.shape), settings=settings, n_lp=n_lp, n_lp_only=n_lp_only,
                         seconds=time.perf_counter() - started,
                         margins={name: margin.reshape(grid.shape) for name, margin in margins.items()})


def orientation_array(rotations: ArrayLike | None) -> FloatArray:
    """An orientation set as a (K, 3, 3) array of rotations (default: the identity alone).

    Parameters
    ----------
    rotations : array_like or None
        One (3, 3) rotation or a (K, 3, 3) stack (platform frame to base frame).

    Returns
    -------
    ndarray

    Raises
    ------
    WorkspaceError, RobotModelError
        A wrong shape, or a matrix that is not a rotation.
    """
    orientation_set = np.eye(3)[None] if rotations is None else np.asarray(rotations, dtype=float)
    if orientation_set.ndim == 2:
        orientation_set = orientation_set[None]
    if orientation_set.ndim != 3 or orientation_set.shape[1:] != (3, 3) or len(orientation_set) == 0:
        raise WorkspaceError(f"rotations must have shape (3, 3) or (K, 3, 3), got {orientation_set.shape}")
    Pose(np.zeros((len(orientation_set), 3)), orientation_set)   # validates every rotation
    return orientation_set


def orientation_set_conditions(robot: SpatialRobot, positions: FloatArray, rotations: FloatArray,
                               conditions: Sequence[str] = ("wrench-feasible",), *, payload: float = 0.0,
                               wrench: ArrayLike | None = None,
                               wrench_box: tuple[ArrayLike, ArrayLike] | None = None,
                               accelerations: ArrayLike | None = None, clearance: float | None = None,
                               t_min: ArrayLike | None = None, t_max: ArrayLike | None = None,
                               method: str = "auto", chunk_size: int = DEFAULT_CHUNK,
                               progress: Callable[[float], object] | None = None
                               ) -> tuple[BoolArray, dict[str, FloatArray], int, int, str]:
    """Where each position meets every condition in every orientation of a set, and each condition's least margin.

    Parameters
    ----------
    robot : SpatialRobot
    positions : (N, 3) array
        Positions of the reference point, m, base frame.
    rotations : (K, 3, 3) array
        The orientation set (:func:`orientation_array`).
    conditions : sequence of str
        As for :func:`taut.workspace.conditions.evaluate_conditions`.
    payload, wrench, wrench_box, accelerations, clearance, t_min, t_max, method, chunk_size, progress
        As for :func:`grid_workspace`.

    Returns
    -------
    holds : (N,) bool array
    margins : dict
        Condition -> (N,) least margin over the orientations.
    n_lp, n_lp_only : int
        Problems solved by the LP, and of those the uncertified ones.
    method : str
        The method of the tension conditions (``"exact"`` or ``"lp"``; ``method`` when there is none).
    """
    holds = np.ones(len(positions), dtype=bool)
    margins: dict[str, FloatArray] = {}
    share = None if progress is None else (lambda count: progress(count / len(conditions)))
    n_lp = n_lp_only = 0
    used = method
    for rotation in rotations:
        results = evaluate_conditions(robot, Pose(positions, rotation), conditions, payload=payload, wrench=wrench,
                                      wrench_box=wrench_box, accelerations=accelerations, clearance=clearance,
                                      t_min=t_min, t_max=t_max, method=method, chunk_size=chunk_size,
                                      progress=share)
        holds &= jointly(results)
        for name, result in results.items():
            margins[name] = np.minimum(margins.get(name, np.inf), result.margin)
            n_lp += result.details.get("n_lp", 0)
            n_lp_only += result.details.get("n_lp_only", 0)
            if "feasibility" in result.details:
                used = result.details["feasibility"].method
    return holds, margins, n_lp, n_lp_only, used


def orientation_set_margin(robot: SpatialRobot, positions: FloatArray, rotations: FloatArray, *,
                           payload: float = 0.0, wrench: ArrayLike | None = None,
                           wrench_box: tuple[ArrayLike, ArrayLike] | None = None, t_min: ArrayLike | None = None,
                           t_max: ArrayLike | None = None, method: str = "auto", chunk_size: int = DEFAULT_CHUNK,
                           progress: Callable[[float], object] | None = None) -> tuple[FloatArray, int, int, str]:
    """Capacity margin of each position, least over an orientation set: what a grid cell's verdict is made of.

    Parameters
    ----------
    robot, positions, rotations
        As for :func:`orientation_set_conditions`.
    payload, wrench, wrench_box, t_min, t_max, method, chunk_size, progress
        As for :func:`grid_workspace`.

    Returns
    -------
    margin : (N,) array
        N; ``>= 0`` where every orientation is feasible.
    n_lp, n_lp_only : int
        Problems solved by the LP, and of those the uncertified ones.
    method : str
        The method used (``"exact"`` or ``"lp"``).

    Raises
    ------
    WorkspaceError, RobotModelError
        On bad arguments, naming them.
    """
    _, margins, n_lp, n_lp_only, used = orientation_set_conditions(
        robot, positions, rotations, ("wrench-feasible",), payload=payload, wrench=wrench, wrench_box=wrench_box,
        t_min=t_min, t_max=t_max, method=method, chunk_size=chunk_size, progress=progress)
    return margins["wrench-feasible"], n_lp, n_lp_only, used


def workspace_estimate(robot: SpatialRobot, grid: PositionGrid, rotations: ArrayLike | None = None, *,
                       method: str = "auto", **options: Any) -> Estimate:
    """Memory and time :func:`grid_workspace` is estimated to take (:mod:`taut.budget`).

    Memory: :data:`BASE_BYTES` and, per cell, :data:`CELL_BYTES` plus 8 B per cable and per condition beyond the
    first.  Time: up to :data:`PROBE_POSES` cells spread over the grid are evaluated at the first orientation, for
    every condition asked (after a few untimed ones, so that loading the compiled kernel is not counted), and
    their rate is extrapolated to every cell and orientation.  A grid beyond :data:`taut.budget.MEMORY_SHARE` of
    the memory is not probed (the time is then NaN: the memory refuses it already).

    Parameters
    ----------
    robot : SpatialRobot
    grid : PositionGrid
    rotations : (3, 3) or (K, 3, 3) array, optional
        The orientation set (default: the identity).
    method : str
        As for :func:`grid_workspace`.
    **options
        ``payload``, ``wrench``, ``wrench_box``, ``t_min``, ``t_max``, ``conditions``, ``accelerations``,
        ``clearance`` as for :func:`grid_workspace`.

    Returns
    -------
    Estimate
    """
    from taut.budget import MEMORY_SHARE, available_memory

    orientation_set = orientation_array(rotations)
    cells, count = grid.size, len(orientation_set)
    # CELL_BYTES holds one condition's margin; each further condition keeps its own
    extra = 8.0 * max(len(options.get("conditions") or ()) - 1, 0)
    memory = BASE_BYTES + cells * (CELL_BYTES + 8.0 * robot.n_cables + extra)
    what = f"{cells:,} cells of {grid.step:g} m x {count} orientation(s)"
    if not memory <= MEMORY_SHARE * available_memory():
        return Estimate(what, memory, math.nan)
    probe = min(cells, PROBE_POSES)
    stride = max(1, cells // probe)
    index = np.arange(probe) * stride
    cell_index = np.stack(np.unravel_index(index, grid.shape), axis=1)
    positions = grid.lower + grid.step * (cell_index + 0.5)
    orientation_set_conditions(robot, positions[:8], orientation_set[:1], method=method, **options)    # warm up
    started = time.perf_counter()
    orientation_set_conditions(robot, positions, orientation_set[:1], method=method, **options)
    rate = probe / max(time.perf_counter() - started, 1e-9)
    return Estimate(what, memory, cells * count / rate)
