"""One control period of a built-in plant in one compiled call: RK4 with the tensions held.

:meth:`taut.sim.plant.Plant.advance` is :func:`taut.sim.integrators.advance_rk4` on
:meth:`~taut.sim.plant.Plant.derivative`; :func:`planar_period` is the same
arithmetic with the derivative's kernel (:func:`taut.robots.planar_kernels.accelerations`)
called inside the step instead of from Python, operation for operation in the
order numpy applies them (``y + h / 2 * k1`` is ``y + (h / 2) k1``, the final
sum ``((k1 + 2 k2) + 2 k3) + k4``), so the two give the same state to the bit.

Frame A's motion at the stages comes either from the ship's sums of sinusoids,
evaluated inside the kernel by the kernel :meth:`~taut.robots.ship.ShipMotion.state`
calls, or, for any other motion, from a table the caller fills by
``ShipMotion.state`` at the instants :func:`stage_times` lists.
"""

from __future__ import annotations

import math

import numpy as np

from taut.jit import kernel
from taut.robots.planar_kernels import OK, accelerations
from taut.robots.ship import sums_of_sinusoids
from taut.typing import FloatArray, IntArray

#: Status of :func:`planar_period` when the state stops being finite (the kernels' own codes otherwise).
NOT_FINITE = -1

#: Columns of a frame-motion row: ``psi_A`` (rad), ``psi_A'`` (rad/s), ``psi_A''`` (rad/s^2), ``p_A''`` (m/s^2).
FRAME_COLUMNS = 5


def stage_times(t: float, period: float, substeps: int) -> list[float]:
    """The instants at which RK4 evaluates the derivative over one period: ``t_k``, ``t_k + h/2``, ``t_k + h``
    of every step ``k`` (``t_k = t + k h``, ``h = period / substeps``), as :func:`advance_rk4` computes them.

    Parameters
    ----------
    t : float
        Start of the period, s.
    period : float
        s.
    substeps : int
        RK4 steps.

    Returns
    -------
    list of float
        ``3 substeps`` instants, s.
    """
    h = period / substeps
    out = []
    for k in range(substeps):
        start = t + k * h
        out += [start, start + h / 2, start + h]
    return out


@kernel("f1 f1 f1 i1 f w1")
def _frame_motion(amplitude: FloatArray, omega: FloatArray, phase: FloatArray, starts: IntArray, t: float,
                  row: FloatArray) -> None:
    """Frame A's motion at ``t`` from the ship's sinusoids into ``row`` (:data:`FRAME_COLUMNS`)."""
    values = np.empty((3, 3))
    sums_of_sinusoids(amplitude, omega, phase, starts, t, values)
    row[0], row[1], row[2], row[3], row[4] = values[0, 2], values[1, 2], values[2, 2], values[2, 0], values[2, 1]


@kernel("f1 f1 f f i f1 f1 f1 i1 f2 f f i2 f2 i2 f2 f1 w1")
def planar_period(state: FloatArray, tensions: FloatArray, t: float, period: float, substeps: int,
                  amplitude: FloatArray, omega: FloatArray, phase: FloatArray, starts: IntArray,
                  frames: FloatArray, gravity_y: float, gravity_z: float, ends: IntArray, end_geometry: FloatArray,
                  bodies: IntArray, body_mass: FloatArray, mass_diagonal: FloatArray, out: FloatArray) -> int:
    """``[x, xdot]`` one control period later under ``tensions`` held (RK4, eq. 14), into ``out``.

    Parameters
    ----------
    state : (2 n_dof,) array
        ``[x, xdot]`` at ``t``: m, rad, m/s, rad/s, frame A.
    tensions : (n_cables,) array
        N.
    t, period : float
        Start of the period and its length, s.
    substeps : int
        RK4 steps per period.
    amplitude, omega, phase : arrays
        The ship's sinusoids, every axis's after the other (m or rad, rad/s, rad); empty with ``starts`` of
        length 0 when frame A's motion is given by ``frames`` instead.
    starts : integer array
        Where each axis's sinusoids start (y, z, psi) and their total, as ``sums_of_sinusoids`` takes them.
    frames : (3 substeps, 5) array
        Frame A's motion at :func:`stage_times` (read when ``starts`` is empty).
    gravity_y, gravity_z : float
        ``g_N``, m/s^2.
    ends, end_geometry, bodies, body_mass, mass_diagonal : arrays
        The robot's tables (:mod:`taut.robots.planar_kernels`).
    out : (2 n_dof,) array
        Overwritten with the state at ``t + period``.

    Returns
    -------
    int
        :data:`~taut.robots.planar_kernels.OK`, the first failing derivative's code, or :data:`NOT_FINITE`.
    """
    size = state.shape[0]
    n = size // 2
    h = period / substeps
    half = h / 2
    sixth = h / 6
    y = np.empty(size)
    for i in range(size):
        y[i] = state[i]
    stage = np.empty(size)
    k = np.empty((4, size))
    xddot = np.empty(n)
    row = np.empty(FRAME_COLUMNS)
    sinusoids = starts.shape[0] > 0
    for step in range(substeps):
        start = t + step * h
        times = (start, start + half, start + half, start + h)
        for s in range(4):
            if s == 0:
                for i in range(size):
                    stage[i] = y[i]
            else:
                weight = h if s == 3 else half
                for i in range(size):
                    stage[i] = y[i] + weight * k[s - 1, i]
            if sinusoids:
                _frame_motion(amplitude, omega, phase, starts, times[s], row)
            else:
                index = 3 * step + (s + 1) // 2
                for c in range(FRAME_COLUMNS):
                    row[c] = frames[index, c]
            code = accelerations(stage[:n], stage[n:], tensions, row[0], row[1], row[2], row[3], row[4], gravity_y,
                                 gravity_z, ends, end_geometry, bodies, body_mass, mass_diagonal, xddot)
            if code != OK:
                return code
            for i in range(n):
                k[s, i] = stage[n + i]
                k[s, n + i] = xddot[i]
        for i in range(size):
            y[i] = y[i] + sixth * (k[0, i] + 2 * k[1, i] + 2 * k[2, i] + k[3, i])
    for i in range(size):
        if not math.isfinite(y[i]):
            return NOT_FINITE
        out[i] = y[i]
    return OK
