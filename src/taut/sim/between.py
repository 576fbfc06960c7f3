"""The closed loop's stages between two allocations as one compiled call, for the built-in planar plant on
the ship's sinusoids and the paper's controller with its computed bound.

After tick k's allocation, :func:`planar_between` keeps tick k's row in the log's block, advances the plant
by the period (:func:`taut.sim.plant_kernels.planar_period`), and prepares tick k+1 in the row: its time
and state, the state check (:func:`first_outside`), its reference (from the block a built-in trajectory was
sampled into) and the controller's request (:func:`taut.control.controller.dual_stage_request`).  These are
the kernels the loop calls one by one otherwise, with the same arguments, so the row and the log are the
same to the bit.  Whatever the call cannot finish it leaves to the loop's own stages: a period that fails
(the plant's :meth:`~taut.sim.plant.Plant.advance` then says why), a state outside the box or not finite,
a reference block used up, a request the controller refuses — there the loop prepares tick k+1 stage by
stage, which raises the error it raises without this call, after its stop check.
"""

from __future__ import annotations

import math

from taut.control.controller import dual_stage_request
from taut.jit import kernel
from taut.robots.planar_kernels import OK
from taut.sim.plant_kernels import planar_period
from taut.typing import FloatArray, IntArray

#: What :func:`planar_between` returns: tick k+1 prepared in the row; the period done but tick k+1 left to
#: the loop's stages; the period failed (the row's state is still tick k's).
PREPARED, NOT_PREPARED, PERIOD_FAILED = 0, 1, 2


@kernel("f1 i1 f1 f1")
def first_outside(state: FloatArray, box: IntArray, low: FloatArray, high: FloatArray) -> int:
    """-2 if ``state`` is not finite, else the first ``i`` with ``state[box[i]]`` (the state's box coordinates)
    outside ``[low[i], high[i]]``, -1 when none is.

    Parameters
    ----------
    state : array
        The plant's state.
    box : integer array
        The indices of the box's coordinates in it.
    low, high : arrays
        The box (m, rad).

    Returns
    -------
    int
    """
    for value in state:
        if not math.isfinite(value):
            return -2
    for i in range(box.shape[0]):
        if state[box[i]] < low[i] or state[box[i]] > high[i]:
            return i
    return -1


@kernel("w1 w2 i f f w1 i1 i1 f1 f1 f2 i f i f1 f1 f1 i1 f2 f f i2 f2 i2 f2 f1 f1 i2 f1 f1 i1 f2 f2 f2 i2 f2 f1")
def planar_between(row: FloatArray, block: FloatArray, count: int, t: float, t_next: float, advanced: FloatArray,
                   parts: IntArray, box: IntArray, low: FloatArray, high: FloatArray, references: FloatArray,
                   reference_index: int, period: float, substeps: int, amplitude: FloatArray, omega: FloatArray,
                   phase: FloatArray, starts: IntArray, frames: FloatArray, gravity_y: float, gravity_z: float,
                   ends: IntArray, end_geometry: FloatArray, bodies: IntArray, body_mass: FloatArray,
                   mass_diagonal: FloatArray, scalars: FloatArray, bound_bodies: IntArray, masses: FloatArray,
                   gravity_bound: FloatArray, controlled: IntArray, abs_inverse: FloatArray, mass: FloatArray,
                   settings: FloatArray, law_ends: IntArray, law_end_geometry: FloatArray,
                   nominal_gravity: FloatArray) -> int:
    """Tick k's row kept as ``block[count]``, the period from ``t`` (s) with its tensions held, tick k+1 (at
    ``t_next``) prepared in ``row`` (module docstring).

    Parameters
    ----------
    row : array
        The tick's row (:class:`taut.sim.ticks.TickRow`).
    block : (K, width) array
        The log's block (:class:`taut.sim.ticks.TickLog`); ``block[count]`` is overwritten.
    count : int
        The ticks in the block so far.
    t, t_next : float
        Tick k's and tick k+1's time, s.
    advanced : array
        The plant's state after the period, overwritten (and copied into the row).
    parts : integer array
        Where the row's state, reference, request and tensions start and end (8 offsets).
    box, low, high : arrays
        :func:`first_outside`'s.
    references : (K, reference size) array
        The packed references of a chunk of ticks.
    reference_index : int
        Tick k+1's row of ``references``, if it is inside it.
    period : float
        The control period, s.
    substeps : int
        RK4 steps per period.
    amplitude, omega, phase, starts, frames, gravity_y, gravity_z, ends, end_geometry, bodies, body_mass, \
mass_diagonal
        :func:`~taut.sim.plant_kernels.planar_period`'s, between ``substeps`` and ``out``.
    scalars, bound_bodies, masses, gravity_bound, controlled, abs_inverse, mass, settings, law_ends, \
law_end_geometry, nominal_gravity
        :func:`~taut.control.controller.dual_stage_request`'s, between the reference and ``out``.

    Returns
    -------
    int
        :data:`PREPARED`, :data:`NOT_PREPARED` or :data:`PERIOD_FAILED`.
    """
    for j in range(row.shape[0]):
        block[count, j] = row[j]
    s0, s1, r0, r1, q0, q1, c0, c1 = parts[0], parts[1], parts[2], parts[3], parts[4], parts[5], parts[6], parts[7]
    state = row[s0:s1]
    if planar_period(state, row[c0:c1], t, period, substeps, amplitude, omega, phase, starts, frames, gravity_y,
                     gravity_z, ends, end_geometry, bodies, body_mass, mass_diagonal, advanced) != OK:
        return PERIOD_FAILED
    for i in range(s1 - s0):
        state[i] = advanced[i]
    row[0] = t_next
    if first_outside(state, box, low, high) != -1 or reference_index >= references.shape[0]:
        return NOT_PREPARED
    for i in range(r1 - r0):
        row[r0 + i] = references[reference_index, i]
    if dual_stage_request(state, row[r0:r1], scalars, bound_bodies, masses, gravity_bound, controlled, abs_inverse,
                          mass, settings, law_ends, law_end_geometry, nominal_gravity, row[q0:q1]) != OK:
        return NOT_PREPARED
    return PREPARED
