"""The outer loop: the paper's sliding-mode law (eqs. 15-21), disturbance bound (eqs. 22-29) and reduced
redundant system with the psi_b soft term (eqs. 30-35); tracking laws for any robot (computed torque, sliding
mode) and their trajectories."""

from taut.control.controller import AllocationRequest, CableController
from taut.control.disturbance import (
    BodyCoordinates,
    ShipMotionBounds,
    body_coordinates,
    computed_bound,
    eq29_bound,
    gravity_bound,
    printed_bound,
)
from taut.control.settings import ComputedTorqueConfig, ControllerConfig, SlidingModeConfig, per_state
from taut.control.sliding_mode import SlidingModeLaw, SlidingModeOutput, saturation, switching_gains
from taut.control.tracking import PlanarModel, SpatialModel, TrackingController
from taut.control.trajectory import CoordinateWaypoints, Helix, PoseWaypoints, SinusoidTrajectory

__all__ = [
    "AllocationRequest",
    "BodyCoordinates",
    "CableController",
    "ComputedTorqueConfig",
    "ControllerConfig",
    "CoordinateWaypoints",
    "Helix",
    "PlanarModel",
    "PoseWaypoints",
    "ShipMotionBounds",
    "SinusoidTrajectory",
    "SlidingModeConfig",
    "SlidingModeLaw",
    "SlidingModeOutput",
    "SpatialModel",
    "TrackingController",
    "body_coordinates",
    "computed_bound",
    "eq29_bound",
    "gravity_bound",
    "per_state",
    "printed_bound",
    "saturation",
    "switching_gains",
]
