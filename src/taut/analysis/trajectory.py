"""The paper's desired trajectory (section 4), for analyses along it.

One definition serves the controller and the analyses: this is
:meth:`taut.control.trajectory.SinusoidTrajectory.paper`, called with an array
of times it returns ``(x_d, xdot_d, xddot_d)`` each ``(..., 6)`` in the order
``[y_b, z_b, psi_b, y_c, z_c, psi_c]`` (m, rad; frame A).
"""

from __future__ import annotations

from taut.control.trajectory import SinusoidTrajectory

#: The paper's simulated horizon, s.
PAPER_DURATION = 20.0

#: ``x_d = [0.35 + 0.05 s1, 0.55 + 0.1 s1, 0, 0.1 sin(0.4 pi t), 1.6 + 0.1 s1, 0]``, ``s1 = sin(0.1 pi t)``.
paper_desired_trajectory = SinusoidTrajectory.paper()
