"""Rigid planar bodies moved by the cables."""

from __future__ import annotations

import math
from dataclasses import dataclass

from taut.errors import RobotModelError


@dataclass(frozen=True)
class RigidBody:
    """A planar rigid body whose centre of mass is the origin of its frame.

    Parameters
    ----------
    name
        Unique name, used by cable routes and in the coordinate names.
    mass
        Mass in kg, > 0.
    inertia
        Moment of inertia about the out-of-plane axis through the centre of
        mass, kg m^2, > 0; ``None`` makes the body a point mass without an
        orientation coordinate (its cable points must then sit at its centre).
    """

    name: str
    mass: float
    inertia: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise RobotModelError(f"body name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.mass, (int, float)) or not math.isfinite(self.mass) or self.mass <= 0:
            raise RobotModelError(f"body {self.name!r}: mass must be a finite number > 0 kg, got {self.mass!r}")
        if self.inertia is not None and (
            not isinstance(self.inertia, (int, float)) or not math.isfinite(self.inertia) or self.inertia <= 0
        ):
            raise RobotModelError(
                f"body {self.name!r}: inertia must be a finite number > 0 kg m^2 "
                f"(or omitted for a point mass), got {self.inertia!r}"
            )

    @property
    def rotates(self) -> bool:
        """Whether the body has an orientation coordinate."""
        return self.inertia is not None
