"""The wrench a planar robot must get from its cables along a motion: ``M xdd + D(x, xdot, X_A)`` (eq. 14).

Whether the cables can supply it, and with what margin, is
:func:`taut.wrench_feasible` (:mod:`taut.workspace.feasibility`), the one
feasibility check of planar and spatial robots; the paper's analyses
(:mod:`taut.analysis.report`, :mod:`taut.analysis.figures`) pass it these wrenches.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from taut.errors import RobotModelError
from taut.robots.robot import PlanarRobot
from taut.robots.ship import ShipState
from taut.typing import FloatArray


def required_wrench(
    robot: PlanarRobot,
    poses: ArrayLike,
    velocities: ArrayLike | None = None,
    accelerations: ArrayLike | None = None,
    ship_states: Sequence[ShipState] | None = None,
) -> FloatArray:
    """Wrench ``W T`` must supply: ``M xdd + D(x, xdot, X_A)``, shape ``(K, n_dof)`` (N, N m).

    With only ``poses`` this is the static wrench (gravity, frame A fixed: :meth:`PlanarRobot.static_wrench`).

    Parameters
    ----------
    robot : PlanarRobot
        The planar robot.
    poses : array_like
        ``(K, n_dof)`` states x (m, rad; frame A).
    velocities, accelerations : array_like, optional
        ``(K, n_dof)`` xdot, xdd (m/s, rad/s; m/s^2, rad/s^2); zero by default.
    ship_states : sequence of ShipState, optional
        Motion of frame A per pose (default: frame A fixed).

    Returns
    -------
    ndarray
        ``(K, n_dof)`` wrenches, N and N m.
    """
    poses = robot.layout.check_state("poses", np.atleast_2d(poses))
    velocities = np.zeros_like(poses) if velocities is None else robot.layout.check_state("velocities", velocities)
    accelerations = (
        np.zeros_like(poses) if accelerations is None else robot.layout.check_state("accelerations", accelerations)
    )
    if velocities.shape != poses.shape or accelerations.shape != poses.shape:
        raise RobotModelError("poses, velocities and accelerations must have the same shape")
    inertial = accelerations @ robot.mass_matrix()
    if ship_states is None:
        return inertial + robot.bias(poses, velocities)
    if len(ship_states) != len(poses):
        raise RobotModelError(f"need one ship state per pose ({len(poses)}), got {len(ship_states)}")
    return inertial + np.array([robot.bias(x, v, s) for x, v, s in zip(poses, velocities, ship_states)])
