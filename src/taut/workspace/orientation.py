"""Orientation workspaces: for one position of a spatial robot's platform, the orientations of a set in which
the workspace conditions (:mod:`taut.workspace.conditions`) hold together."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from taut.errors import WorkspaceError
from taut.robots.pose import Pose
from taut.robots.spatial import SpatialRobot
from taut.typing import BoolArray, FloatArray
from taut.workspace.conditions import ConditionResult, evaluate_conditions, jointly


@dataclass(frozen=True, eq=False)
class OrientationWorkspace:
    """The orientations of a set in which a position satisfies the conditions (:func:`orientation_workspace`).

    Parameters
    ----------
    position : (3,) array
        m, base frame.
    rotations : (K, 3, 3) array
        The orientation set.
    holds : (K,) bool array
        Where every condition holds.
    results : dict
        Condition name -> :class:`~taut.workspace.conditions.ConditionResult` over the K orientations.
    """

    position: FloatArray
    rotations: FloatArray
    holds: BoolArray
    results: dict[str, ConditionResult]

    @property
    def fraction(self) -> float:
        """The share of the orientations that satisfy the conditions."""
        return float(np.mean(self.holds))


def orientation_grid(max_angle_deg: float, step_deg: float) -> FloatArray:
    """Rotations ``R = Rx(a) Ry(b) Rz(c)`` for ``a, b, c`` on a grid of ``step_deg`` within ``+-max_angle_deg``.

    Parameters
    ----------
    max_angle_deg : float
        Degrees, >= 0.
    step_deg : float
        Degrees, > 0.

    Returns
    -------
    ndarray
        (K, 3, 3).

    Raises
    ------
    WorkspaceError
        A negative range or a non-positive step.
    """
    from scipy.spatial.transform import Rotation

    if not (np.isfinite(max_angle_deg) and max_angle_deg >= 0.0 and np.isfinite(step_deg) and step_deg > 0.0):
        raise WorkspaceError(f"orientation grid: need max_angle_deg >= 0 and step_deg > 0, got {max_angle_deg}, "
                             f"{step_deg}")
    count = int(np.floor(max_angle_deg / step_deg + 1e-9))
    axis = step_deg * np.arange(-count, count + 1)
    angles = np.array(list(itertools.product(axis, axis, axis)))
    return Rotation.from_euler("XYZ", angles, degrees=True).as_matrix()


def orientation_workspace(robot: SpatialRobot, position: ArrayLike, rotations: ArrayLike,
                          conditions: Sequence[str] = ("static",), **settings: Any) -> OrientationWorkspace:
    """For one position, the orientations of a set (e.g. :func:`orientation_grid`) that satisfy the conditions.

    Parameters
    ----------
    robot : SpatialRobot
        The robot.
    position : array_like
        (3,) m, base frame.
    rotations : array_like
        (K, 3, 3) base <- platform.
    conditions : sequence of str
        As for :func:`~taut.workspace.conditions.evaluate_conditions`.
    **settings
        As for :func:`~taut.workspace.conditions.evaluate_conditions`.

    Returns
    -------
    OrientationWorkspace
    """
    from taut.workspace.grid import orientation_array

    orientation_set = orientation_array(rotations)
    point = np.asarray(position, dtype=float)
    if point.shape != (3,) or not np.all(np.isfinite(point)):
        raise WorkspaceError(f"position must be a finite (3,) vector in m, got {position!r}")
    poses = Pose(np.broadcast_to(point, (len(orientation_set), 3)), orientation_set)
    results = evaluate_conditions(robot, poses, conditions, **settings)
    return OrientationWorkspace(point, orientation_set, jointly(results), results)
