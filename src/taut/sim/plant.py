"""The plant: a cable robot on a moving ship, as a first-order ODE in ``[x, xdot]``."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from taut.robots.layout import FloatArray
from taut.robots.robot import CableRobot
from taut.robots.ship import ShipMotion, ShipState


class Plant:
    """``d/dt [x, xdot] = [xdot, M^-1 (W(x) T - D(x, xdot, X_A(t)))]`` (eq. 14).

    Parameters
    ----------
    robot
        The robot model (state ``x`` relative to frame A).
    ship
        Motion of frame A; default: fixed.
    """

    def __init__(self, robot: CableRobot, ship: ShipMotion | None = None) -> None:
        self.robot = robot
        self.ship = ShipMotion.still() if ship is None else ship
        # The last (ship, t, ship.state(t)): RK4 asks for the midpoint twice and a step's end is the next start.
        self._last_ship_state: tuple[ShipMotion, float, ShipState] | None = None

    def derivative(self, t: float, state: ArrayLike, tensions: ArrayLike) -> FloatArray:
        """Time derivative of ``state = [x, xdot]`` (m, rad, m/s, rad/s) under ``tensions`` (N)."""
        state = np.asarray(state, dtype=float)
        n = self.robot.n_dof
        if state.shape != (2 * n,):
            raise ValueError(f"state must be [x, xdot] of shape ({2 * n},), got {state.shape}")
        x, xdot = state[:n], state[n:]
        xddot = self.robot.accelerations(x, xdot, tensions, self.ship_state(t))
        return np.concatenate([xdot, xddot])

    def ship_state(self, t: float) -> ShipState:
        """``self.ship.state(t)``, remembered for the last ``t`` asked."""
        last = self._last_ship_state
        if last is None or last[0] is not self.ship or last[1] != t:
            last = (self.ship, t, self.ship.state(t))
            self._last_ship_state = last
        return last[2]
