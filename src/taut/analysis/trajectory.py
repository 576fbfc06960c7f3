"""The paper's desired trajectory (section 4), with its first two derivatives."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from taut.robots.layout import FloatArray

#: ``(offset, amplitude, omega)`` per coordinate of ``x_d`` (m or rad, rad/s), section 4:
#: ``x_d = [0.35 + 0.05 s1, 0.55 + 0.1 s1, 0, 0.1 sin(0.4 pi t), 1.6 + 0.1 s1, 0]``, ``s1 = sin(0.1 pi t)``.
PAPER_DESIRED = (
    (0.35, 0.05, 0.1 * math.pi),
    (0.55, 0.10, 0.1 * math.pi),
    (0.0, 0.0, 0.0),
    (0.0, 0.10, 0.4 * math.pi),
    (1.60, 0.10, 0.1 * math.pi),
    (0.0, 0.0, 0.0),
)

#: The paper's simulated horizon, s.
PAPER_DURATION = 20.0


def paper_desired_trajectory(t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``x_d(t)``, ``xdot_d(t)``, ``xddot_d(t)`` of the paper, each ``(..., 6)``.

    Order ``[y_b, z_b, psi_b, y_c, z_c, psi_c]`` (m, rad; frame A), ``t`` in s.
    """
    t = np.asarray(t, dtype=float)
    offset, amplitude, omega = (np.array(column) for column in zip(*PAPER_DESIRED))
    phase = t[..., None] * omega
    position = offset + amplitude * np.sin(phase)
    velocity = amplitude * omega * np.cos(phase)
    acceleration = -amplitude * omega**2 * np.sin(phase)
    return position, velocity, acceleration
