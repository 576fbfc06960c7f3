"""What a worker does with one cell: a closed-loop run or a chunk of workspace poses, and the row it returns.

A closed-loop cell is :func:`taut.config.parse_config` of the base scenario
with the cell's overrides, then :func:`taut.sim.closed_loop.run_closed_loop`
(log in memory, dropped after its summary): the same two calls as
``taut simulate --set``.  Its row holds every figure of the run's
``summary.json`` under its name, list figures as ``name[i]`` and tables as
``name.key`` (:func:`flatten`).  A workspace cell evaluates its chunk of
positions by :func:`taut.workspace.grid.orientation_set_margin` (that is,
:func:`taut.workspace.wrench_feasible` per orientation).

A cell never raises for what its settings do: a run that diverges, a
back-end that refuses the problem, a file that cannot be read is a row with
``status = "failed"`` and the reason.  Only an interrupt (and a dying worker)
leaves a cell without a row, to be run again.
"""

from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from taut.errors import TautError

COMPLETED, FAILED = "completed", "failed"


@dataclass(frozen=True)
class ClosedLoopTask:
    """A closed-loop cell as sent to a worker: the base scenario as data, and the cell's overrides.

    Parameters
    ----------
    index : int
        The cell's index.
    document : dict
        The base scenario, ``extends`` resolved.
    source : str
        The scenario file it came from (relative paths in it are from there).
    overrides : dict
        Dotted key -> value, the cell's settings.
    """

    index: int
    document: dict[str, Any]
    source: str
    overrides: dict[str, Any]


@dataclass(frozen=True)
class WorkspaceTask:
    """A workspace cell as sent to a worker: validated settings (as data) and the flat pose range.

    Parameters
    ----------
    index : int
        The cell's index.
    settings : dict
        The cell's :class:`~taut.sweep.spec.WorkspaceSettings` as data.
    poses : tuple of int
        ``(start, stop)`` of the cell's poses in the flat grid.
    """

    index: int
    settings: dict[str, Any]
    poses: tuple[int, int]


@dataclass(frozen=True)
class CellOutcome:
    """What a worker sends back for one cell.

    Parameters
    ----------
    index : int
    status : str
        ``"completed"`` or ``"failed"``.
    reason : str
        Why it failed ("" when completed): the divergence message, or the error.
    figures : dict
        Column name -> scalar (see the module docstring).
    poses : dict of arrays or None
        Workspace cells: ``x_m, y_m, z_m, feasible, margin_N`` per pose.
    wall_time : float
        Seconds the worker spent on the cell (parsing and building included).
    cpu_time : float
        CPU seconds of the worker process during the cell (``time.process_time``): less than
        ``wall_time`` when other processes share the cores.
    worker : str
        ``host:pid`` of the worker process.
    """

    index: int
    status: str
    reason: str
    figures: dict[str, Any]
    poses: dict[str, np.ndarray] | None
    wall_time: float
    cpu_time: float
    worker: str


def flatten(summary: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A summary as scalar columns: ``{"a": [1, 2], "b": {"c": 3}}`` -> ``{"a[0]": 1, "a[1]": 2, "b.c": 3}``.

    Parameters
    ----------
    summary : dict
        A run's summary.
    prefix : str
        Prefix of the column names.

    Returns
    -------
    dict
    """
    out: dict[str, Any] = {}
    for key, value in summary.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, f"{name}."))
        elif isinstance(value, list):
            out.update(flatten({f"{key}[{i}]": item for i, item in enumerate(value)}, prefix))
        else:
            out[name] = value
    return out


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split())
    return text if isinstance(error, (TautError, ValueError)) else f"{type(error).__name__}: {text}"


def run_cell(task: ClosedLoopTask | WorkspaceTask) -> CellOutcome:
    """Run one cell (on a worker) and return its outcome; never raises for what the settings do.

    Parameters
    ----------
    task : ClosedLoopTask or WorkspaceTask
    """
    started, cpu_started = time.perf_counter(), time.process_time()
    poses = None
    try:
        if isinstance(task, ClosedLoopTask):
            figures, reason = _closed_loop(task)
        else:
            figures, poses = _workspace(task)
            reason = ""
    except Exception as error:   # a cell's failure is data, never the sweep's end
        figures, reason = {}, _one_line(error)
    status = FAILED if reason else COMPLETED
    return CellOutcome(task.index, status, reason, figures, poses, time.perf_counter() - started,
                       time.process_time() - cpu_started, f"{socket.gethostname()}:{os.getpid()}")


def _closed_loop(task: ClosedLoopTask) -> tuple[dict[str, Any], str]:
    from taut.config import parse_config
    from taut.sim.closed_loop import run_closed_loop

    config = parse_config(task.document, task.source, task.overrides)
    result = run_closed_loop(config)
    return flatten(result.summary), "" if result.completed else (result.message or "stopped early")


def workspace_grid(settings: Any) -> tuple[Any, Any]:
    """The robot and the grid of positions of a workspace cell's :class:`~taut.sweep.spec.WorkspaceSettings`.

    Parameters
    ----------
    settings : WorkspaceSettings
        The cell's settings.

    Returns
    -------
    robot : SpatialRobot
    grid : PositionGrid

    Raises
    ------
    RobotModelError, WorkspaceError, FileNotFoundError
        An unusable robot, bounds or step.
    """
    from taut.robots.loader import load_spatial_robot
    from taut.workspace.grid import PositionGrid, default_bounds

    robot = load_spatial_robot(settings.robot, settings.cables, settings.cable_set)
    if settings.bounds is None:
        lower, upper = default_bounds(robot)
    else:
        lower, upper = np.array(settings.bounds[0::2]), np.array(settings.bounds[1::2])
    return robot, PositionGrid.covering(lower, upper, settings.step)


def euler_rotations(rotation: list[float] | list[list[float]]) -> np.ndarray:
    """Euler XYZ angles in degrees (one triple or a list) as a (K, 3, 3) orientation set.

    Parameters
    ----------
    rotation : list of float or list of list of float
        ``[a, b, c]`` or a list of them, deg (``R = Rx(a) Ry(b) Rz(c)``).

    Returns
    -------
    ndarray
    """
    from scipy.spatial.transform import Rotation

    angles = np.array(rotation if rotation and isinstance(rotation[0], list) else [rotation], dtype=float)
    return Rotation.from_euler("XYZ", angles, degrees=True).as_matrix()


def _workspace(task: WorkspaceTask) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    from taut.sweep.spec import WorkspaceSettings
    from taut.workspace.grid import orientation_array, orientation_set_margin

    settings = WorkspaceSettings.model_validate(task.settings)
    robot, grid = workspace_grid(settings)
    positions = grid.positions(*task.poses)
    half = None if settings.wrench_box is None else np.array(settings.wrench_box)
    margin, n_lp, n_lp_only, method = orientation_set_margin(
        robot, positions, orientation_array(euler_rotations(settings.rotation)), payload=settings.payload,
        wrench=settings.wrench, wrench_box=None if half is None else (-half, half), t_min=settings.t_min,
        t_max=settings.t_max, method=settings.method)
    feasible = margin >= 0.0
    count = int(np.count_nonzero(feasible))
    figures = {"poses": len(positions), "feasible_poses": count,
               "fraction_feasible": count / len(positions),
               "volume_m3": count * grid.cell_volume, "step_m": grid.step,
               "margin_min_N": float(margin.min()), "margin_max_N": float(margin.max()),
               "n_lp": n_lp, "n_lp_only": n_lp_only, "method": method}
    poses = {"x_m": positions[:, 0], "y_m": positions[:, 1], "z_m": positions[:, 2], "feasible": feasible,
             "margin_N": margin}
    return figures, poses
