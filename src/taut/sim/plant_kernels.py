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

from taut.jit import inner, kernel
from taut.products import matrix_product, matrix_vector
from taut.robots.planar_kernels import OK, accelerations
from taut.robots.rotation_kernels import matrix_quaternion, rotation_vector_matrix, unit_quaternion_matrix
from taut.robots.ship import sums_of_sinusoids
from taut.robots.spatial_dynamics import forward_dynamics
from taut.robots.spatial_kernels import pose_structure_matrix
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
                if s != 2:          # the third stage is at the second's instant: its frame motion is in the row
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


#: Columns of a base-motion row: ``g_base``, ``a_base``, ``Omega``, ``Omega'`` (3 each, base coordinates).
BASE_COLUMNS = 12

#: Status of :func:`spatial_period` for a zero quaternion; a short cable's is ``SHORT_CABLE + i``.
ZERO_QUATERNION, SHORT_CABLE = -2, 1


@inner
def _platform_acceleration(position: FloatArray, rotation: FloatArray, twist: FloatArray, tensions: FloatArray,
                           body: FloatArray, inertia: FloatArray, inertia_inverse: FloatArray, base: FloatArray,
                           frame_anchors: FloatArray, platform_columns: FloatArray, out: FloatArray) -> int:
    """``(a, alpha) = M^-1 (W(p, R) T - b)`` into ``out`` (6,); -1, or the first cable that is too short."""
    W = np.empty((6, tensions.shape[0]))
    short = pose_structure_matrix(position, rotation, frame_anchors, platform_columns, W)
    if short >= 0:
        return short
    # W T by BLAS, as numpy's W @ T: the same sum, to the bit
    wrench = matrix_vector(W, np.ascontiguousarray(tensions))
    forward_dynamics(position, rotation, twist, wrench, body[0], body[1:4], inertia, inertia_inverse, base[0:3],
                     base[3:6], base[6:9], base[9:12], out)
    return -1


@inner
def _turned(rotation_vector: FloatArray, rotation: FloatArray) -> FloatArray:
    """``exp([v]x) R``: the exponential as scipy's, the product by BLAS as numpy's ``@``."""
    turn = np.empty((3, 3))
    rotation_vector_matrix(rotation_vector[0], rotation_vector[1], rotation_vector[2], turn)
    return matrix_product(turn, np.ascontiguousarray(rotation))


@kernel("f1 f1 f f i f1 f2 f2 f2 f2 f2 w1")
def spatial_period(state: FloatArray, tensions: FloatArray, t: float, period: float, substeps: int,
                   body: FloatArray, inertia: FloatArray, inertia_inverse: FloatArray, base: FloatArray,
                   frame_anchors: FloatArray, platform_columns: FloatArray, out: FloatArray) -> int:
    """``[p, q, v, omega]`` one control period later under ``tensions`` held, on SO(3), into ``out``.

    The steps are those of :func:`taut.sim.integrators.rigid_body_rk4_step`
    (the commutator-free Lie group RK4 of Celledoni, Marthinsen and Owren),
    operation for operation, with scipy's conversions as
    :mod:`taut.robots.rotation_kernels` writes them and the matrix products by
    BLAS, so the state is :meth:`~taut.sim.plant.SpatialPlant.advance`'s of
    the Python integrator to the bit.

    Parameters
    ----------
    state : (13,) array
        ``[p, q, v, omega]`` at ``t``: m, unit quaternion (scalar last), m/s, rad/s, base frame.
    tensions : (n,) array
        N.
    t, period : float
        Start of the period and its length, s.
    substeps : int
        Steps per period.
    body : (4,) array
        The moving body's mass (kg) and centre of mass (platform frame, m).
    inertia, inertia_inverse : (3, 3) arrays
        ``I_G`` and its inverse, platform axes.
    base : (3 substeps, 12) array
        The base's motion (:data:`BASE_COLUMNS`) at :func:`stage_times`.
    frame_anchors, platform_columns : arrays
        The robot's anchors (:func:`taut.robots.spatial_kernels.pose_cables`).
    out : (13,) array
        Overwritten with the state at ``t + period``.

    Returns
    -------
    int
        :data:`~taut.robots.planar_kernels.OK`, :data:`ZERO_QUATERNION`, ``SHORT_CABLE + i`` for cable i
        too short at a stage, or :data:`NOT_FINITE`.
    """
    h = period / substeps
    half = h / 2
    rotation = np.empty((3, 3))
    if not unit_quaternion_matrix(state[3:7], rotation):
        return ZERO_QUATERNION
    position = state[0:3].copy()
    twist = state[7:13].copy()
    accelerations = np.empty((4, 6))
    twists = np.empty((4, 6))
    positions = np.empty((4, 3))
    rotations = np.empty((4, 3, 3))
    turn = np.empty(3)
    for step in range(substeps):
        rows = (3 * step, 3 * step + 1, 3 * step + 1, 3 * step + 2)
        twists[0] = twist
        positions[0] = position
        rotations[0] = rotation
        for s in range(4):
            if s > 0:
                weight = h if s == 3 else half
                for i in range(6):
                    twists[s, i] = twist[i] + weight * accelerations[s - 1, i]
                for i in range(3):
                    positions[s, i] = position[i] + weight * twists[s - 1, i]
                if s < 3:
                    for i in range(3):
                        turn[i] = half * twists[s - 1, 3 + i]
                    rotations[s] = _turned(turn, rotation)
                else:
                    for i in range(3):
                        turn[i] = h * twists[2, 3 + i] - half * twist[3 + i]
                    rotations[3] = _turned(turn, rotations[1])
            short = _platform_acceleration(positions[s], rotations[s], twists[s], tensions, body, inertia,
                                           inertia_inverse, base[rows[s]], frame_anchors, platform_columns,
                                           accelerations[s])
            if short >= 0:
                return SHORT_CABLE + short
        twelfth, sixth = h / 12, h / 6
        first, second = np.empty(3), np.empty(3)
        for i in range(3):
            o0, o1, o2, o3 = twists[0, 3 + i], twists[1, 3 + i], twists[2, 3 + i], twists[3, 3 + i]
            first[i] = twelfth * (3 * o0 + 2 * o1 + 2 * o2 - o3)
            second[i] = twelfth * (-o0 + 2 * o1 + 2 * o2 + 3 * o3)
            position[i] = position[i] + sixth * (twists[0, i] + 2 * twists[1, i] + 2 * twists[2, i] + twists[3, i])
        for i in range(6):
            twist[i] = twist[i] + sixth * (accelerations[0, i] + 2 * accelerations[1, i] + 2 * accelerations[2, i]
                                           + accelerations[3, i])
        rotation = _turned(second, _turned(first, rotation))
    quaternion = np.empty(4)
    matrix_quaternion(rotation, quaternion)
    for i in range(3):
        out[i] = position[i]
        out[7 + i] = twist[i]
        out[10 + i] = twist[3 + i]
    for i in range(4):
        out[3 + i] = quaternion[i]
    for i in range(13):
        if not math.isfinite(out[i]):
            return NOT_FINITE
    return OK
