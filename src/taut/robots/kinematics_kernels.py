"""Compiled forward kinematics of a spatial robot: Levenberg-Marquardt on the length equations.

Unknown: the pose ``(p, R)``.  Residual: ``f(p, R) = l(p, R) - l_measured`` (n,),
the cables' lengths over their pulleys where they have one
(:func:`taut.robots.pulleys.wrap_cable`).  The Jacobian in twist coordinates
``xi = (dp, dphi)`` (a step moves ``p -> p + dp`` and ``R -> exp([dphi]) R``,
``dphi`` in the base frame) is ``J = -W^T``, the structure matrix the robot's
statics use (``W = -(dl/dxi)^T``, module docstring of :mod:`taut.robots.spatial`).

The solver works on scaled coordinates ``(dp, L dphi)``, ``L`` the platform's
size (the largest ``|b_i|``), so that a step has one unit (m) and one
tolerance.  Each iteration solves ``(J^T J + mu D) delta = -J^T f`` with
Marquardt's scaling ``D = diag(J^T J)`` and Nielsen's update of ``mu`` (the
gain ratio of the actual to the predicted decrease of ``|f|^2 / 2``); it stops
when the Gauss-Newton step ``-(J^T J)^-1 J^T f`` (the distance to the minimum
of the local model, whatever ``mu`` is) is shorter than the tolerance
(converged), after ``max_iterations`` steps (not converged), and reports a Jacobian whose
smallest singular value is below :data:`SINGULAR_RATIO` of its largest at the
end (singular: the lengths do not fix the pose there).

The lengths and the Jacobian are written out here for the same reason, in
:func:`length_residual`: the straight cables' ``a - p - R b`` of
:meth:`SpatialRobot._cables <taut.robots.spatial.SpatialRobot>`, the pulleys
through the same :func:`~taut.robots.pulleys.wrap_cable` the robot uses; the
tests hold them to the robot's lengths and structure matrix to 1e-13.

The exponential map of SO(3) is written out here (Rodrigues' formula) because a
compiled kernel cannot call scipy; :func:`turn` is tested against
``scipy.spatial.transform.Rotation.from_rotvec``, and the Python side of taut
uses scipy for every other rotation.
"""

from __future__ import annotations

import math

import numpy as np

from taut.jit import kernel
from taut.robots.pulleys import OK, WRAP_SIZE, wrap_cable
from taut.typing import FloatArray, IntArray

#: Status codes of :func:`solve_lengths` (the names of :class:`taut.robots.forward_kinematics.KinematicsStatus`).
CONVERGED, NOT_CONVERGED, SINGULAR, UNDEFINED = 0, 1, 2, 3

#: A Jacobian whose singular values span more than this ratio (smallest / largest) is singular.
SINGULAR_RATIO = 1e-9

#: A cable shorter than this (m) has no direction (as :data:`taut.robots.spatial_kernels.MIN_CABLE_LENGTH`).
MIN_LENGTH = 1e-9


@kernel("f2 f1 w2")
def turn(rotation: FloatArray, phi: FloatArray, out: FloatArray) -> None:
    """``out = exp([phi]x) rotation``: turn a rotation by the rotation vector ``phi`` (base frame).

    Rodrigues' formula ``exp([phi]x) = I + (sin t / t) K + ((1 - cos t) / t^2) K^2``, ``K = [phi]x``,
    ``t = |phi|``, with the Taylor series of both factors below ``t = 1e-4``.

    Parameters
    ----------
    rotation : ndarray
        (3, 3).
    phi : ndarray
        (3,) rad.
    out : ndarray
        (3, 3) written (may not be ``rotation``).
    """
    t2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    if t2 < 1e-8:
        a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0
        b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
    else:
        t = math.sqrt(t2)
        a = math.sin(t) / t
        b = (1.0 - math.cos(t)) / t2
    x, y, z = phi[0], phi[1], phi[2]
    e00 = 1.0 - b * (y * y + z * z)
    e11 = 1.0 - b * (x * x + z * z)
    e22 = 1.0 - b * (x * x + y * y)
    e01, e10 = b * x * y - a * z, b * x * y + a * z
    e02, e20 = b * x * z + a * y, b * x * z - a * y
    e12, e21 = b * y * z - a * x, b * y * z + a * x
    for j in range(3):
        r0, r1, r2 = rotation[0, j], rotation[1, j], rotation[2, j]
        out[0, j] = e00 * r0 + e01 * r1 + e02 * r2
        out[1, j] = e10 * r0 + e11 * r1 + e12 * r2
        out[2, j] = e20 * r0 + e21 * r1 + e22 * r2


@kernel("f1 f2 f1 f2 f2 f2 f1 f w1 w2")
def length_residual(lengths: FloatArray, rotation: FloatArray, position: FloatArray, frame: FloatArray,
                    platform: FloatArray, axes: FloatArray, radii: FloatArray, scale: float, residual: FloatArray,
                    jacobian: FloatArray) -> int:
    """``f = l(p, R) - lengths`` and its scaled Jacobian ``[-u_i, -(R b_i x u_i) / L]`` per row.

    Parameters
    ----------
    lengths : ndarray
        (n,) measured lengths, m.
    rotation : ndarray
        (3, 3) ``R``.
    position : ndarray
        (3,) ``p``, m.
    frame, platform : ndarray
        (n, 3) frame anchors (entry points) and platform anchors, m.
    axes : ndarray
        (n, 3) unit swivel axes.
    radii : ndarray
        (n,) pulley radii, m (0: straight).
    scale : float
        ``L``, m.
    residual : ndarray
        (n,) written, m.
    jacobian : ndarray
        (n, 6) written: d residual / d (dp, L dphi).

    Returns
    -------
    int
        0, or 1 + the index of a cable whose geometry is undefined at this pose.
    """
    offset = np.empty(3)
    scratch = np.empty(WRAP_SIZE)
    for i in range(lengths.shape[0]):
        bx = rotation[0, 0] * platform[i, 0] + rotation[0, 1] * platform[i, 1] + rotation[0, 2] * platform[i, 2]
        by = rotation[1, 0] * platform[i, 0] + rotation[1, 1] * platform[i, 1] + rotation[1, 2] * platform[i, 2]
        bz = rotation[2, 0] * platform[i, 0] + rotation[2, 1] * platform[i, 1] + rotation[2, 2] * platform[i, 2]
        offset[0] = frame[i, 0] - position[0] - bx
        offset[1] = frame[i, 1] - position[1] - by
        offset[2] = frame[i, 2] - position[2] - bz
        if radii[i] > 0.0:
            if wrap_cable(offset, axes[i], radii[i], scratch) != OK:
                return i + 1
            cx, cy, cz, free = scratch[0], scratch[1], scratch[2], scratch[3]
            length = free + radii[i] * scratch[4]
        else:
            cx, cy, cz = offset[0], offset[1], offset[2]
            free = math.sqrt(cx * cx + cy * cy + cz * cz)
            length = free
        if free < MIN_LENGTH:
            return i + 1
        ux, uy, uz = cx / free, cy / free, cz / free
        residual[i] = length - lengths[i]
        jacobian[i, 0] = -ux
        jacobian[i, 1] = -uy
        jacobian[i, 2] = -uz
        jacobian[i, 3] = -(by * uz - bz * uy) / scale
        jacobian[i, 4] = -(bz * ux - bx * uz) / scale
        jacobian[i, 5] = -(bx * uy - by * ux) / scale
    return 0


@kernel("f2 f1 w2 w1")
def _normal_equations(jacobian: FloatArray, residual: FloatArray, normal: FloatArray, gradient: FloatArray) -> float:
    """``normal = J^T J`` (6, 6), ``gradient = J^T f`` (6,); returns ``|f|^2 / 2``."""
    for a in range(6):
        total = 0.0
        for i in range(residual.shape[0]):
            total += jacobian[i, a] * residual[i]
        gradient[a] = total
        for b in range(a, 6):
            total = 0.0
            for i in range(residual.shape[0]):
                total += jacobian[i, a] * jacobian[i, b]
            normal[a, b] = normal[b, a] = total
    cost = 0.0
    for i in range(residual.shape[0]):
        cost += residual[i] * residual[i]
    return 0.5 * cost


@kernel("f1 f2 f2 f2 f1 f i f w1 w2 w1 wi1")
def solve_lengths(lengths: FloatArray, frame: FloatArray, platform: FloatArray, axes: FloatArray,
                  radii: FloatArray, scale: float, max_iterations: int, tolerance: float, position: FloatArray,
                  rotation: FloatArray, residual: FloatArray, iterations: IntArray) -> int:
    """Levenberg-Marquardt from the guess in ``position``, ``rotation`` (module docstring).

    Parameters
    ----------
    lengths, frame, platform, axes, radii
        As for :func:`length_residual`.
    scale : float
        ``L``, m: the rotation's share of a step is ``L |dphi|``.
    max_iterations : int
        Damped steps tried at most.
    tolerance : float
        m: a scaled step shorter than this ends the solve as converged.
    position : ndarray
        (3,) the guess on entry, the solution on exit, m.
    rotation : ndarray
        (3, 3) likewise.
    residual : ndarray
        (n,) written: ``l(solution) - lengths``, m.
    iterations : ndarray
        (1,) integer, written: the damped steps tried (accepted or not) before the Gauss-Newton step
        passed the tolerance.

    Returns
    -------
    int
        :data:`CONVERGED`, :data:`NOT_CONVERGED`, :data:`SINGULAR`, or :data:`UNDEFINED` when the guess
        itself puts a platform anchor where a cable has no direction.
    """
    n = lengths.shape[0]
    jacobian = np.empty((n, 6))
    trial_jacobian = np.empty((n, 6))
    trial_residual = np.empty(n)
    trial_position = np.empty(3)
    trial_rotation = np.empty((3, 3))
    normal = np.empty((6, 6))
    gradient = np.empty(6)
    damped = np.empty((6, 6))
    phi = np.empty(3)
    iterations[0] = 0
    if length_residual(lengths, rotation, position, frame, platform, axes, radii, scale, residual, jacobian) != 0:
        return UNDEFINED
    cost = _normal_equations(jacobian, residual, normal, gradient)
    longest = 0.0
    for i in range(n):
        longest = max(longest, lengths[i])
    mu = -1.0
    nu = 2.0
    status = NOT_CONVERGED
    for iteration in range(max_iterations):
        iterations[0] = iteration
        largest = 0.0
        for a in range(6):
            largest = max(largest, normal[a, a])
        # the Gauss-Newton step: the distance to the minimum of the local model, the convergence test
        for a in range(6):
            for b in range(6):
                damped[a, b] = normal[a, b]
            damped[a, a] += 1e-14 * largest
        step = np.linalg.solve(damped, -gradient)
        if math.sqrt(np.sum(step * step)) <= tolerance:
            # take that last step: it costs one evaluation and brings the pose to round-off
            for a in range(3):
                trial_position[a] = position[a] + step[a]
                phi[a] = step[3 + a] / scale
            turn(rotation, phi, trial_rotation)
            if length_residual(lengths, trial_rotation, trial_position, frame, platform, axes, radii, scale,
                               trial_residual, trial_jacobian) == 0:
                position[:] = trial_position
                rotation[:, :] = trial_rotation
                residual[:] = trial_residual
                jacobian[:, :] = trial_jacobian
                _normal_equations(jacobian, residual, normal, gradient)
            status = CONVERGED
            break
        if mu < 0.0:
            mu = 1e-6 * largest
        for a in range(6):
            # a floor on the scaling keeps the damped matrix definite when a direction has no length change
            damped[a, a] = normal[a, a] + mu * max(normal[a, a], 1e-12 * largest)
        step = np.linalg.solve(damped, -gradient)
        predicted = 0.0
        for a in range(6):
            predicted -= step[a] * gradient[a]
            for b in range(6):
                predicted -= 0.5 * step[a] * normal[a, b] * step[b]
        for a in range(3):
            trial_position[a] = position[a] + step[a]
            phi[a] = step[3 + a] / scale
        turn(rotation, phi, trial_rotation)
        defined = length_residual(lengths, trial_rotation, trial_position, frame, platform, axes, radii, scale,
                                  trial_residual, trial_jacobian) == 0
        trial_cost = 0.0
        if defined:
            for i in range(n):
                trial_cost += trial_residual[i] * trial_residual[i]
            trial_cost *= 0.5
        # a decrease below the cost's round-off (each residual is ~16 eps l off, so the cost is off by
        # ~16 eps l sum |f_i|) cannot be seen: such a step is taken on the model's word, as if it were exact
        spread = 0.0
        for i in range(n):
            spread += abs(residual[i])
        unseen = predicted <= 16.0 * 2.220446049250313e-16 * longest * spread
        if defined and (trial_cost <= cost or unseen):
            position[:] = trial_position
            rotation[:, :] = trial_rotation
            residual[:] = trial_residual
            jacobian[:, :] = trial_jacobian
            gain = 1.0 if unseen else (cost - trial_cost) / predicted
            cost = _normal_equations(jacobian, residual, normal, gradient)
            mu *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
            nu = 2.0
        else:
            mu *= nu
            nu *= 2.0
            if mu > 1e30 * largest:
                break
    else:
        iterations[0] = max_iterations
    # the squared singular values of J are the eigenvalues of J^T J
    eigenvalues = np.linalg.eigvalsh(normal)
    if eigenvalues[0] <= SINGULAR_RATIO * SINGULAR_RATIO * eigenvalues[5]:
        return SINGULAR
    return status


@kernel("f2 f2 f2 f2 f1 f i f w2 w3 w2 wi1 wi1")
def solve_lengths_batch(lengths: FloatArray, frame: FloatArray, platform: FloatArray, axes: FloatArray,
                        radii: FloatArray, scale: float, max_iterations: int, tolerance: float,
                        positions: FloatArray, rotations: FloatArray, residuals: FloatArray, iterations: IntArray,
                        statuses: IntArray) -> None:
    """:func:`solve_lengths` for each row of ``lengths`` (N, n), from the guesses in ``positions`` (N, 3)
    and ``rotations`` (N, 3, 3), which receive the solutions.

    Parameters
    ----------
    lengths : ndarray
        (N, n) m.
    frame, platform : ndarray
        (n, 3) m.
    axes : ndarray
        (n, 3).
    radii : ndarray
        (n,) m.
    scale : float
        m.
    max_iterations : int
        Per solve.
    tolerance : float
        m.
    positions : ndarray
        (N, 3) guesses in, solutions out, m.
    rotations : ndarray
        (N, 3, 3) likewise.
    residuals : ndarray
        (N, n) written, m.
    iterations : ndarray
        (N,) integer, written.
    statuses : ndarray
        (N,) integer, written: the codes of :func:`solve_lengths`.
    """
    count = np.empty(1, dtype=np.int64)
    for k in range(lengths.shape[0]):
        statuses[k] = solve_lengths(lengths[k], frame, platform, axes, radii, scale, max_iterations, tolerance,
                                    positions[k], rotations[k], residuals[k], count)
        iterations[k] = count[0]
