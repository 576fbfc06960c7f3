"""Workspaces: per-pose verdict and capacity margin of planar and spatial robots (wrench feasibility); the other
conditions of spatial robots (static, dynamic-feasible, wrench-closure, interference-free), orientation
workspaces and metrics; grids, volumes and connectivity.

The public names are imported on first use (:mod:`taut.lazy`), so that the command
line starts without loading numpy or scipy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from taut.lazy import lazy_exports

_LAZY = {
    "ConditionResult": "taut.workspace.conditions",
    "evaluate_conditions": "taut.workspace.conditions",
    "jointly": "taut.workspace.conditions",
    "pose_metrics": "taut.workspace.conditions",
    "orientation_grid": "taut.workspace.orientation",
    "orientation_workspace": "taut.workspace.orientation",
    "FeasibilityResult": "taut.workspace.feasibility",
    "certify": "taut.workspace.feasibility",
    "wrench_feasible": "taut.workspace.feasibility",
    "GridWorkspace": "taut.workspace.grid",
    "PositionGrid": "taut.workspace.grid",
    "grid_workspace": "taut.workspace.grid",
}

if TYPE_CHECKING:
    from taut.workspace.conditions import ConditionResult, evaluate_conditions, jointly, pose_metrics
    from taut.workspace.feasibility import FeasibilityResult, certify, wrench_feasible
    from taut.workspace.grid import GridWorkspace, PositionGrid, grid_workspace
    from taut.workspace.orientation import orientation_grid, orientation_workspace


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())


__all__ = ["ConditionResult", "FeasibilityResult", "GridWorkspace", "PositionGrid", "certify", "evaluate_conditions",
           "grid_workspace", "jointly", "orientation_grid", "orientation_workspace", "pose_metrics",
           "wrench_feasible"]
