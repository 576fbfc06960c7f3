"""The plants: a planar cable robot on a moving ship (``[x, xdot]``), a spatial platform on a moving base
(``[p, q, v, omega]``).  Each gives its state derivative (for ``solve_ivp``) and advances one control
period with the tensions held (RK4; on SO(3) for the spatial one)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from taut.errors import RobotModelError
from taut.jit import load
from taut.robots.base_motion import BaseMotion
from taut.robots.pose import RigidMotion
from taut.robots.robot import PlanarRobot
from taut.robots.ship import ShipMotion, ShipState
from taut.robots.spatial import SpatialRobot
from taut.robots.spatial_dynamics import Payload, PayloadSchedule, SpatialDynamics
from taut.sim import plant_kernels
from taut.sim.integrators import advance_rigid_body, advance_rk4
from taut.typing import FloatArray

_NO_SINUSOIDS = (np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64))

# The compiled periods, called with their tables unpacked from a tuple.
_planar_period: Callable[..., int] = plant_kernels.planar_period
_spatial_period: Callable[..., int] = plant_kernels.spatial_period


class Plant:
    """``d/dt [x, xdot] = [xdot, M^-1 (W(x) T - D(x, xdot, X_A(t)))]`` (eq. 14).

    Parameters
    ----------
    robot
        The robot model (state ``x`` relative to frame A).
    ship
        Motion of frame A; default: fixed.
    """

    def __init__(self, robot: PlanarRobot, ship: ShipMotion | None = None) -> None:
        self.robot = robot
        self.ship = ShipMotion.still() if ship is None else ship
        # The last (ship, t, ship.state(t)): RK4 asks for the midpoint twice and a step's end is the next start.
        self._last_ship_state: tuple[ShipMotion, float, ShipState] | None = None
        self._tables = (robot.routing.ends, robot.routing.end_geometry, robot._body_index, robot._body_mass,
                        robot.mass_diagonal)
        self._size = 2 * robot.mass_diagonal.shape[0]
        self._frames = np.zeros((0, plant_kernels.FRAME_COLUMNS))
        load(plant_kernels.planar_period)   # now, not at the first period of a run

    def derivative(self, t: float, state: ArrayLike, tensions: ArrayLike) -> FloatArray:
        """Time derivative of ``state = [x, xdot]`` (m, rad, m/s, rad/s) under ``tensions`` (N).

        Parameters
        ----------
        t : float
            s.
        state : array_like
            ``[x, xdot]`` (2 n_dof,): m, rad, m/s, rad/s, relative to frame A.
        tensions : array_like
            (n,) N.

        Returns
        -------
        ndarray
        """
        state = np.asarray(state, dtype=float)
        n = self.robot.mass_diagonal.shape[0]
        if state.shape != (2 * n,):
            raise RobotModelError(f"state must be [x, xdot] of shape ({2 * n},), got {state.shape}")
        x, xdot = state[:n], state[n:]
        xddot = self.robot.accelerations(x, xdot, tensions, self.ship_state(t))
        return np.concatenate([xdot, xddot])

    def advance(self, t: float, state: FloatArray, tensions: FloatArray, period: float, substeps: int) -> FloatArray:
        """``state`` one control period later, ``tensions`` held, by ``substeps`` RK4 steps.

        Parameters
        ----------
        t : float
            Start of the period, s.
        state : ndarray
            ``[x, xdot]`` (2 n_dof,): m, rad, m/s, rad/s, relative to frame A.
        tensions : ndarray
            (n,) N, held over the period.
        period : float
            The control period, s.
        substeps : int
            Integration steps per period.

        Returns
        -------
        ndarray

        Raises
        ------
        ConfigError
            A period that is not finite and > 0 s, or a substep count < 1.
        RobotModelError
            A state or tensions of the wrong shape, or a non-finite stage (naming what).
        FloatingPointError
            If the state stops being finite.

        Notes
        -----
        One compiled call (:func:`taut.sim.plant_kernels.planar_period`), the
        same arithmetic as :func:`~taut.sim.integrators.advance_rk4` on
        :meth:`derivative` and the same state to the bit; a call it cannot take
        (a bad argument, a stage that fails) goes that way, which raises the error.
        """
        robot = self.robot
        if (type(state) is not np.ndarray or type(tensions) is not np.ndarray or state.dtype != np.float64
                or tensions.dtype != np.float64 or state.shape != (self._size,)
                or tensions.shape != (len(robot.cables),) or type(substeps) is not int or substeps < 1
                or not 0.0 < period < math.inf):
            return advance_rk4(self.derivative, t, state, tensions, period, substeps)
        frames = None
        if self.ship._sinusoids is None:
            frames = np.array([robot._frame_motion(self.ship_state(tau))[:5]
                               for tau in plant_kernels.stage_times(t, period, substeps)])
        out = np.empty(self._size)
        if _planar_period(state, tensions, float(t), float(period), substeps, *self.period_tables(frames),
                          out) != plant_kernels.OK:
            return advance_rk4(self.derivative, t, state, tensions, period, substeps)
        return out

    def period_tables(self, frames: FloatArray | None = None) -> tuple[Any, ...]:
        """:func:`~taut.sim.plant_kernels.planar_period`'s arguments after ``substeps``, but ``out``: the ship's
        sinusoids, or ``frames`` for any other motion, then gravity and the robot's tables.

        A compiled caller that runs the period itself (:mod:`taut.sim.between`) passes these on unchanged.

        Parameters
        ----------
        frames : (S, FRAME_COLUMNS) array, optional
            Frame A's motion at the period's stages (:func:`~taut.sim.plant_kernels.stage_times`); None: the
            ship's sinusoids.

        Returns
        -------
        tuple
        """
        robot = self.robot
        sinusoids = self.ship._sinusoids
        amplitude, omega, phase, starts = _NO_SINUSOIDS if frames is not None or sinusoids is None else sinusoids
        return (amplitude, omega, phase, starts, self._frames if frames is None else frames, robot.gravity[0],
                robot.gravity[1], *self._tables)

    def compiled_period(self, state: FloatArray, tensions: FloatArray, period: float, substeps: int,
                        out: FloatArray) -> Callable[[float], int] | None:
        """:meth:`advance` bound to a loop's buffers: ``step(t)`` writes into ``out`` the state one period after
        ``t`` from the one ``state`` holds then, ``tensions`` held, and returns the compiled period's code.

        Parameters
        ----------
        state : (2 n_dof,) float array
            Read at each call: ``[x, xdot]``, m, rad, m/s, rad/s, frame A.
        tensions : (n,) float array
            Read at each call, N.
        period : float
            The control period, s.
        substeps : int
            RK4 steps per period.
        out : (2 n_dof,) float array
            Written at each call (not ``state``: a failed period leaves it partly written).

        Returns
        -------
        callable or None
            ``step(t) -> code``: :data:`~taut.robots.planar_kernels.OK`, else the period failed and
            :meth:`advance` says why.  None when frame A's motion is not the ship's sinusoids or a buffer is
            not what the kernel takes; then :meth:`advance` is the way.

        Notes
        -----
        The same kernel call as :meth:`advance`'s, without its per-call checks (they are made here, once),
        so the state is the same to the bit.
        """
        if (self.ship._sinusoids is None or any(type(a) is not np.ndarray or a.dtype != np.float64 or a.ndim != 1
                                                for a in (state, tensions, out))
                or state.shape != (self._size,) or out.shape != (self._size,) or out is state
                or tensions.shape != (len(self.robot.cables),) or type(substeps) is not int or substeps < 1
                or not 0.0 < period < math.inf):
            return None
        kernel, period, tables = _planar_period, float(period), (*self.period_tables(), out)
        return lambda t: kernel(state, tensions, t, period, substeps, *tables)

    def ship_state(self, t: float) -> ShipState:
        """``self.ship.state(t)``, remembered for the last ``t`` asked.

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        ShipState
        """
        last = self._last_ship_state
        if last is None or last[0] is not self.ship or last[1] != t:
            last = (self.ship, t, self.ship.state(t))
            self._last_ship_state = last
        return last[2]


class SpatialPlant:
    """A spatial platform on a moving base: ``M(R) xi' + b(p, R, xi, X_base(t)) = W(p, R) T`` (Newton-Euler,
    :mod:`taut.robots.spatial_dynamics`), state ``[p, q, v, omega]`` relative to the base.

    Parameters
    ----------
    robot : SpatialRobot
        With an inertia.
    base : BaseMotion, optional
        Motion of the base frame (default: fixed).
    payload : Payload, optional
        A point mass carried for part of the run; the body that moves over a control
        period is the one at the period's start (held, like the tensions).

    Raises
    ------
    RobotModelError
        If the robot has no inertia.
    """

    def __init__(self, robot: SpatialRobot, base: BaseMotion | None = None, payload: Payload | None = None) -> None:
        self.robot = robot
        self.base = BaseMotion.still() if base is None else base
        self.dynamics = SpatialDynamics(robot)
        #: The body that moves at each instant: the platform, or the platform with its payload.
        self.schedule = PayloadSchedule(self.dynamics, payload)
        self._still = self.base.is_still
        self._last_base_state: tuple[float, RigidMotion] | None = None
        self._still_tables: dict[tuple[int, int], FloatArray] = {}
        load(plant_kernels.spatial_period)  # now, not at the first period of a run

    def base_state(self, t: float) -> RigidMotion | None:
        """``self.base.state(t)`` (None for a fixed base), remembered for the last ``t`` asked.

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        RigidMotion or None
        """
        if self._still:
            return None
        last = self._last_base_state
        if last is None or last[0] != t:
            last = (t, self.base.state(t))
            self._last_base_state = last
        return last[1]

    def derivative(self, t: float, state: ArrayLike, tensions: ArrayLike) -> FloatArray:
        """``d/dt [p, q, v, omega]`` (13,) under ``tensions`` (N) at time ``t`` (for ``solve_ivp``).

        Parameters
        ----------
        t : float
            s.
        state : array_like
            ``[p, q, v, omega]`` (13,): m, unit quaternion (scalar last), m/s, rad/s, relative to the base.
        tensions : array_like
            (n,) N.

        Returns
        -------
        ndarray
        """
        return self.schedule.at(t).state_derivative(state, tensions, self.base_state(t))

    def advance(self, t: float, state: FloatArray, tensions: FloatArray, period: float, substeps: int) -> FloatArray:
        """``state`` one control period later, ``tensions`` (N) and the body held, on SO(3)
        (:func:`~taut.sim.integrators.advance_rigid_body`).

        Parameters
        ----------
        state : ndarray
            ``[p, q, v, omega]`` (13,): m, unit quaternion (scalar last), m/s, rad/s, relative to the base.
        t, tensions, period, substeps
            As for :meth:`Plant.advance`.

        Returns
        -------
        ndarray

        Notes
        -----
        One compiled call (:func:`taut.sim.plant_kernels.spatial_period`), the
        same arithmetic as :func:`~taut.sim.integrators.advance_rigid_body` on
        the dynamics' accelerations and the same state to the bit; a call it
        cannot take (a bad argument, a stage that fails) goes that way, which
        raises the error.
        """
        dynamics = self.schedule.at(t)
        # the compiled period knows straight cables only: a robot with pulleys goes the robot's own way
        if (self.robot.pulleys is None and type(state) is np.ndarray and type(tensions) is np.ndarray
                and state.dtype == np.float64
                and tensions.dtype == np.float64 and state.shape == (13,) and tensions.shape == (self.robot.n_cables,)
                and type(substeps) is int and substeps >= 1 and 0.0 < period < math.inf):
            out = np.empty(13)
            tables = self._period_tables(dynamics, t, period, substeps)
            if _spatial_period(state, tensions, float(t), float(period), substeps, *tables,
                               out) == plant_kernels.OK:
                return out
        tensions = np.asarray(tensions, dtype=float)

        def acceleration(tau: float, position: FloatArray, rotation: FloatArray, twist: FloatArray) -> FloatArray:
            wrench = dynamics.cable_wrench(position, rotation, tensions)
            return dynamics.accelerations(position, rotation, twist, wrench, self.base_state(tau))

        return advance_rigid_body(acceleration, t, state, period, substeps)

    def compiled_period(self, state: FloatArray, tensions: FloatArray, period: float, substeps: int,
                        out: FloatArray) -> Callable[[float], int] | None:
        """:meth:`advance` bound to a loop's buffers: ``step(t)`` writes into ``out`` the state one period after
        ``t`` from the one ``state`` holds then, ``tensions`` and the body held, and returns the compiled
        period's code.

        Parameters
        ----------
        state : (13,) float array
            Read at each call: ``[p, q, v, omega]``, m, unit quaternion (scalar last), m/s, rad/s, base frame.
        out : (13,) float array
            Written at each call (not ``state``: a failed period leaves it written).
        tensions, period, substeps
            As for :meth:`Plant.compiled_period`.

        Returns
        -------
        callable or None
            ``step(t) -> code``: :data:`~taut.robots.planar_kernels.OK`, else the period failed and
            :meth:`advance` says why.  None for a robot with pulleys or a buffer the kernel does not take;
            then :meth:`advance` is the way.

        Notes
        -----
        The same kernel call as :meth:`advance`'s, without its per-call checks (made here, once), so the
        state is the same to the bit.
        """
        if (self.robot.pulleys is not None or any(type(a) is not np.ndarray or a.dtype != np.float64 or a.ndim != 1
                                                   for a in (state, tensions, out))
                or state.shape != (13,) or out.shape != (13,) or out is state
                or tensions.shape != (self.robot.n_cables,) or type(substeps) is not int or substeps < 1
                or not 0.0 < period < math.inf):
            return None
        kernel, at, tables, period = _spatial_period, self.schedule.at, self._period_tables, float(period)

        def step(t: float) -> int:
            return kernel(state, tensions, t, period, substeps, *tables(at(t), t, period, substeps), out)

        return step

    def _period_tables(self, dynamics: SpatialDynamics, t: float, period: float, substeps: int) -> tuple[Any, ...]:
        """:func:`~taut.sim.plant_kernels.spatial_period`'s arguments after ``substeps``, but ``out``."""
        return (dynamics.body_table, dynamics.body.inertia, dynamics.inertia_inverse,
                self._base_table(dynamics, t, period, substeps), self.robot.frame_anchors,
                self.robot._platform_columns)

    def _base_table(self, dynamics: SpatialDynamics, t: float, period: float, substeps: int) -> FloatArray:
        """The base's motion at the stages of a period (:func:`taut.sim.plant_kernels.stage_times`), as
        :meth:`SpatialDynamics.accelerations` takes it, one row each."""
        if self._still:
            table = self._still_tables.get((id(dynamics), substeps))
            if table is None:
                row = np.concatenate(dynamics.base_terms(None))
                table = self._still_tables[(id(dynamics), substeps)] = np.tile(row, (3 * substeps, 1))
            return table
        return np.array([np.concatenate(dynamics.base_terms(self.base_state(tau)))
                         for tau in plant_kernels.stage_times(t, period, substeps)])
