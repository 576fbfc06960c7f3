"""Motion of a spatial robot's base frame in the inertial frame N: six axes, the ship of the planar scenarios in 3-D.

``X_base(t) = (x, y, z, roll, pitch, yaw)``: the position of the base frame's origin in N (m)
and the rotation ``Q = Rx(roll) Ry(pitch) Rz(yaw)`` N <- base (rad; the Euler XYZ
convention of :class:`~taut.robots.Pose`).  Each axis is a sum of sinusoids or a
recorded series (the signals of :mod:`taut.robots.ship`); velocities and
accelerations are exact derivatives, the angular ones from
:func:`~taut.robots.pose.euler_xyz_motion`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from taut.errors import ConfigError, RobotModelError
from taut.robots.pose import RigidMotion, euler_xyz_motion
from taut.robots.ship import AxisSignal, SinusoidSignal, sinusoid_signal

AXES = ("x", "y", "z", "roll", "pitch", "yaw")


class BaseMotion:
    """``X_base(t)``, one signal per axis ``x, y, z`` (m) and ``roll, pitch, yaw`` (rad).

    Use :meth:`still` or :meth:`sinusoids`, or pass signals (e.g. the recorded
    splines of :mod:`taut.robots.ship`) per axis; a missing axis is motionless.

    Parameters
    ----------
    **signals : AxisSignal
        One per axis named ``x``, ``y``, ``z`` (m) or ``roll``, ``pitch``,
        ``yaw`` (rad); a missing axis is motionless.

    Raises
    ------
    ConfigError
        An axis of another name.
    """

    def __init__(self, **signals: AxisSignal) -> None:
        unknown = sorted(set(signals) - set(AXES))
        if unknown:
            raise ConfigError(f"base motion axes are {AXES}, got {unknown}")
        self.signals: dict[str, AxisSignal] = {axis: signals.get(axis, SinusoidSignal()) for axis in AXES}

    @classmethod
    def still(cls) -> BaseMotion:
        """The base frame fixed in N."""
        return cls()

    @classmethod
    def sinusoids(cls, **axes: Sequence[Sequence[float]]) -> BaseMotion:
        """Sums of sinusoids per axis, each ``(amplitude, omega[, phase])`` (m or rad, rad/s, rad).

        Parameters
        ----------
        **axes : sequence of sequence of float
            Axis name -> its sinusoids.

        Returns
        -------
        BaseMotion
        """
        return cls(**{axis: sinusoid_signal(f"base axis {axis}", parts) for axis, parts in axes.items()})

    @property
    def is_still(self) -> bool:
        """Whether every axis is a sum of no sinusoids."""
        return all(isinstance(s, SinusoidSignal) and not s.components for s in self.signals.values())

    def state(self, t: float) -> RigidMotion:
        """Position and rotation of the base frame in N and their derivatives at time ``t``.

        Every vector is in N coordinates, the rotation ``Q`` is N <- base
        (``Rx(roll) Ry(pitch) Rz(yaw)``).

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        RigidMotion
        """
        t = float(t)
        if not math.isfinite(t):
            raise RobotModelError(f"t must be a finite time in s, got {t}")
        values = np.array([self.signals[axis].evaluate(t) for axis in AXES])   # (6, 3): value, rate, accel
        rotation, omega, omega_dot = euler_xyz_motion(values[3:, 0], values[3:, 1], values[3:, 2])
        return RigidMotion(time=t, position=values[:3, 0], rotation=rotation, velocity=values[:3, 1],
                           angular_velocity=omega, acceleration=values[:3, 2], angular_acceleration=omega_dot)
