"""The ``[trajectory]`` table of a scenario (:mod:`taut.config`): one of the kinds of
:mod:`taut.control.trajectory`, picked by ``kind`` (default ``"sinusoid"``).  Units are given per field."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal

from pydantic import Field, model_validator

from taut.control.settings import PerState
from taut.errors import ConfigError
from taut.settings import SettingsTable, Vector3, tagged_union


class TrajectoryConfig(SettingsTable):
    """Desired x_d(t) = offset + amplitude sin(omega t + phase), one entry per state (planar robots)."""

    kind: Literal["sinusoid"] = Field("sinusoid", description="the trajectory's kind (this table's tag)")
    offset: list[float] = Field(description="m or rad per state")
    amplitude: list[float] = Field(description="m or rad per state")
    omega: list[float] = Field(description="rad/s per state")
    phase: PerState = Field(0.0, description="rad per state")

    @model_validator(mode="after")
    def _finite_motion(self) -> TrajectoryConfig:
        # Finite parts can still give an infinite desired velocity or acceleration (amplitude omega^2
        # overflows past 1.8e308): refused here, naming the state, instead of inf reaching the controller.
        for k, (amplitude, omega) in enumerate(zip(self.amplitude, self.omega)):
            if not math.isfinite(abs(amplitude) * omega * omega):
                raise ConfigError(f"trajectory.omega[{k}]: {omega} rad/s with amplitude {amplitude} gives a "
                                  f"desired acceleration amplitude omega^2 beyond a float")
        return self


class WaypointsConfig(SettingsTable):
    """Rest-to-rest moves between waypoints, each on a quintic time profile (zero velocity and acceleration
    at every waypoint); a waypoint given twice in a row is a dwell.  Before the first time the trajectory
    holds the first point, after the last the last one.

    A planar robot's point has one value per state (m, rad); a spatial robot's is a pose
    ``[x, y, z, a, b, c]`` (m; Euler XYZ in rad, ``R = Rx(a) Ry(b) Rz(c)``), its orientation moving on
    the geodesic of SO(3) between two waypoints.
    """

    kind: Literal["waypoints"] = Field("waypoints", description="the trajectory's kind (this table's tag)")
    times: list[float] = Field(min_length=2, description="s, increasing")
    points: list[list[float]] = Field(min_length=2, description="one per time")

    @model_validator(mode="after")
    def _consistent(self) -> WaypointsConfig:
        if len(self.points) != len(self.times):
            raise ConfigError(f"trajectory.points: {len(self.points)} points for {len(self.times)} times")
        for k in range(1, len(self.times)):
            if not self.times[k] > self.times[k - 1]:
                raise ConfigError(f"trajectory.times[{k}]: {self.times[k]} s must be > trajectory.times[{k - 1}] "
                                 f"= {self.times[k - 1]} s")
        sizes = {len(point) for point in self.points}
        if len(sizes) != 1:
            raise ConfigError(f"trajectory.points: every point needs the same number of values, got {sorted(sizes)}")
        return self


class HelixConfig(SettingsTable):
    """A spatial robot's reference point climbing a helix about a vertical axis, rest to rest on one
    quintic profile from ``start`` to ``start + duration``; the orientation is held."""

    kind: Literal["helix"] = Field("helix", description="the trajectory's kind (this table's tag)")
    center: Vector3 = Field(description="axis point at the start height, m")
    radius: float = Field(gt=0.0, description="m")
    rise: float = Field(description="height climbed from start to end, m (negative: descends)")
    turns: float = Field(gt=0.0, description="turns about the axis")
    start: float = Field(0.0, ge=0.0, description="s")
    duration: float = Field(gt=0.0, description="s")
    orientation: Vector3 = Field(default_factory=lambda: [0.0, 0.0, 0.0], description="Euler XYZ, rad")
    phase: float = Field(0.0, description="angle of the start point about the axis from +x, rad")


if TYPE_CHECKING:
    TrajectorySettings = TrajectoryConfig | WaypointsConfig | HelixConfig
else:
    #: The ``[trajectory]`` table: one of the kinds (``kind`` absent: sinusoid).
    TrajectorySettings = tagged_union("kind", "sinusoid", TrajectoryConfig, WaypointsConfig, HelixConfig)
