"""Robot models: planar robots (:class:`PlanarRobot`: rigid bodies on routed cables, the paper's dual-stage
robot, ship motion) and spatial robots (:class:`SpatialRobot`: one platform on SE(3), swivel pulleys, its
Newton-Euler dynamics, base motion); forward kinematics from cable lengths and its sensitivity; loaders for
TOML files and CASPR's XML.

This layer knows geometry and dynamics only; it never imports a solver.

Frames.  A spatial robot has a **base frame** (fixed to the base, ``z`` up) and a
**platform frame** (origin at the platform's reference point ``P``, turning with
it); when the base moves, it moves in an inertial frame **N** (rotation ``Q``,
N <- base).  A planar robot lives in the paper's frames: the inertial frame
**N** and frame **A** fixed to the ship, both ``(y, z)`` with ``z`` down
(Fig. 1), and one frame per body at its centre (the dual-stage robot's bodies
are B, the upper stage, and C; "B" names that body and nothing else).

Gravity.  Every model holds ``gravity``: the gravitational acceleration ``g``
(m/s^2) in the coordinates of its inertial frame (a spatial robot's base frame,
or N when the base moves; a planar robot's frame N).  The weight of a mass
``m`` is ``m g``, and the cables hold it still with the wrench ``-m g`` (and
its moment).  The magnitude is ``G = 9.81`` m/s^2; the frames differ only in
which way their ``z`` points (:mod:`taut.robots.gravity`):

=========================  ==============  ==================
frame                      ``g``           constant
=========================  ==============  ==================
spatial base, ``z`` up     ``(0, 0, -G)``  ``SPATIAL_GRAVITY``
planar N, ``z`` down       ``(0, +G)``     ``PLANAR_GRAVITY``
=========================  ==============  ==================

A planar frame is the vertical plane of a ``z``-up frame with ``z`` negated
(``z_planar = -z_up``), hence ``g_z = +G``; the planar equations keep the
paper's signs with it (eqs. 8 and 14).  In a moving frame gravity enters in
that frame's coordinates: ``Q^T g`` (spatial base), ``R_A^T g_N`` (ship frame A).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from taut.lazy import lazy_exports

#: Public name -> the module that defines it.
_LAZY = {
    "BaseMotion": "taut.robots.base_motion",
    "RigidBody": "taut.robots.bodies",
    "from_caspr": "taut.robots.caspr",
    "ForwardKinematicsResult": "taut.robots.forward_kinematics",
    "KinematicsStatus": "taut.robots.forward_kinematics",
    "PoseTracker": "taut.robots.forward_kinematics",
    "pose_covariance": "taut.robots.kinematics",
    "REDUCED_DROP": "taut.robots.paper",
    "SCENARIOS": "taut.robots.paper",
    "dual_stage": "taut.robots.paper",
    "PlanarStateLayout": "taut.robots.layout",
    "load_robot": "taut.robots.loader",
    "robot_from_dict": "taut.robots.loader",
    "PlanarRobot": "taut.robots.robot",
    "SwivelPulleys": "taut.robots.pulleys",
    "BodyPoint": "taut.robots.routing",
    "CableRoute": "taut.robots.routing",
    "ShipMotion": "taut.robots.ship",
    "ShipState": "taut.robots.ship",
    "Sinusoid": "taut.robots.ship",
    "Pose": "taut.robots.pose",
    "RigidMotion": "taut.robots.pose",
    "SpatialRobot": "taut.robots.spatial",
    "MassProperties": "taut.robots.inertia",
    "Payload": "taut.robots.spatial_dynamics",
    "SpatialDynamics": "taut.robots.spatial_dynamics",
}

if TYPE_CHECKING:
    from taut.robots.base_motion import BaseMotion
    from taut.robots.bodies import RigidBody
    from taut.robots.caspr import from_caspr
    from taut.robots.forward_kinematics import ForwardKinematicsResult, KinematicsStatus, PoseTracker
    from taut.robots.inertia import MassProperties
    from taut.robots.kinematics import pose_covariance
    from taut.robots.layout import PlanarStateLayout
    from taut.robots.loader import load_robot, robot_from_dict
    from taut.robots.paper import REDUCED_DROP, SCENARIOS, dual_stage
    from taut.robots.pose import Pose, RigidMotion
    from taut.robots.pulleys import SwivelPulleys
    from taut.robots.robot import PlanarRobot
    from taut.robots.routing import BodyPoint, CableRoute
    from taut.robots.ship import ShipMotion, ShipState, Sinusoid
    from taut.robots.spatial import SpatialRobot
    from taut.robots.spatial_dynamics import Payload, SpatialDynamics

__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())

__all__ = [
    "REDUCED_DROP",
    "SCENARIOS",
    "BaseMotion",
    "BodyPoint",
    "CableRoute",
    "ForwardKinematicsResult",
    "KinematicsStatus",
    "MassProperties",
    "Payload",
    "PlanarRobot",
    "PlanarStateLayout",
    "Pose",
    "PoseTracker",
    "RigidBody",
    "RigidMotion",
    "ShipMotion",
    "ShipState",
    "Sinusoid",
    "SpatialDynamics",
    "SpatialRobot",
    "SwivelPulleys",
    "dual_stage",
    "from_caspr",
    "load_robot",
    "pose_covariance",
    "robot_from_dict",
]
