"""The numerical kernels of a planar cable robot: segment geometry, ``W(x)``, ``D(x, xdot, X_A)``, ``xdd``.

Each function is a :func:`taut.jit.kernel` (compiled by numba when it is
installed, the same code as Python otherwise) and works on the constant tables
that :class:`~taut.robots.routing.CompiledRouting` and
:class:`~taut.robots.robot.PlanarRobot` build once from the model:

``ends`` ``(2 k, 4)`` integers
    per segment end (the ``k`` tails, then the ``k`` heads): the indices in
    ``x`` of its body's ``y``, ``z`` and ``psi`` (-1 for an end on frame A;
    ``psi`` -1 also for a point mass) and the cable of its segment;
``end_geometry`` ``(2 k, 4)`` floats
    ``rho`` of the end in its body's frame and the anchor on frame A (m; the
    anchor is used only for ends on frame A, ``rho`` only for ends on bodies);
``bodies`` ``(n_bodies, 3)`` integers and ``body_mass`` ``(n_bodies, 2)`` floats
    the indices of each body's ``y``, ``z``, ``psi`` (-1 for a point mass) and
    its mass (kg) and inertia (kg m^2, 0 for a point mass).

The kernels check what can change from call to call (finite inputs, segment
lengths) and return a status code, 0 when all is well (:data:`OK`); the
Python side turns a code into the error naming the argument or the cable.
Everything is in frame A (``z`` down, ``psi`` about the out-of-plane axis).
"""

from __future__ import annotations

import math

import numpy as np

from taut.jit import kernel
from taut.products import matrix_vector

#: Segments shorter than this (m) have no defined direction; evaluation refuses them.
MIN_SEGMENT_LENGTH = 1e-9

#: Status codes: all good, a non-finite pose, velocity or tension.  A code ``SHORT_SEGMENT + j`` says that
#: segment ``j`` is shorter than :data:`MIN_SEGMENT_LENGTH`.
OK, BAD_X, BAD_XDOT, BAD_TENSIONS, SHORT_SEGMENT = 0, 1, 2, 3, 4


@kernel("f1 i1 f1")
def end_position(x: np.ndarray, end: np.ndarray, geometry: np.ndarray) -> tuple[float, float, float, float]:
    """Position of one segment end in frame A and its offset from its body's centre (m).

    An end at ``rho`` on a body with centre ``p`` and angle ``psi`` sits at
    ``p + R(psi) rho`` with ``R(psi) rho = cos(psi) rho + sin(psi) S rho``; an
    end on frame A at its anchor (offset zero).

    Parameters
    ----------
    x : (n_dof,) array
        Pose, m and rad.
    end : (4,) integer array
        The end's row of ``ends`` (module docstring).
    geometry : (4,) array
        The end's row of ``end_geometry``.

    Returns
    -------
    (y, z, offset_y, offset_z)
    """
    if end[0] < 0:
        return geometry[2], geometry[3], 0.0, 0.0
    if end[2] < 0:
        return x[end[0]], x[end[1]], 0.0, 0.0
    angle = x[end[2]]
    c, s = math.cos(angle), math.sin(angle)
    offset_y = c * geometry[0] + s * -geometry[1]
    offset_z = c * geometry[1] + s * geometry[0]
    return x[end[0]] + offset_y, x[end[1]] + offset_z, offset_y, offset_z


@kernel("f1 i2 f2 i")
def segment(x: np.ndarray, ends: np.ndarray, end_geometry: np.ndarray,
            j: int) -> tuple[float, float, float, float, float, float, float]:
    """Length (m), unit vector tail -> head and the two end offsets (m) of segment ``j`` at pose ``x``.

    Parameters
    ----------
    x : (n_dof,) array
        Pose, m and rad.
    ends, end_geometry : arrays
        The routing tables (module docstring).
    j : int
        The segment.

    Returns
    -------
    (length, unit_y, unit_z, tail_offset_y, tail_offset_z, head_offset_y, head_offset_z)
        The unit vector is NaN when the length is zero (the callers refuse
        lengths below :data:`MIN_SEGMENT_LENGTH`).
    """
    k = ends.shape[0] // 2
    tail_y, tail_z, tail_offset_y, tail_offset_z = end_position(x, ends[j], end_geometry[j])
    head_y, head_z, head_offset_y, head_offset_z = end_position(x, ends[k + j], end_geometry[k + j])
    delta_y, delta_z = head_y - tail_y, head_z - tail_z
    # numpy's hypot is the C library's, compiled or not; Python's math.hypot rounds differently in the last bit
    length = np.hypot(delta_y, delta_z)
    if length == 0.0:
        return length, math.nan, math.nan, tail_offset_y, tail_offset_z, head_offset_y, head_offset_z
    return (length, delta_y / length, delta_z / length, tail_offset_y, tail_offset_z, head_offset_y,
            head_offset_z)


@kernel("f2 i2 f2 w2 w3 w3")
def segment_geometry(poses: np.ndarray, ends: np.ndarray, end_geometry: np.ndarray, length: np.ndarray,
                     unit: np.ndarray, end_offset: np.ndarray) -> int:
    """Segment lengths and directions, and the end offsets, of every pose.

    Parameters
    ----------
    poses : (K, n_dof) array
        Finite poses, m and rad.
    ends, end_geometry : arrays
        The routing tables (module docstring).
    length : (K, k) array
        Overwritten with the segment lengths, m.
    unit : (K, k, 2) array
        Overwritten with the unit vectors tail -> head, frame A.
    end_offset : (K, 2 k, 2) array
        Overwritten with ``R(psi) rho`` of every end (tails, then heads), m; zero on frame A.

    Returns
    -------
    int
        :data:`OK`, or ``SHORT_SEGMENT + j`` for the first segment ``j`` (pose by pose) that is too short.
    """
    k = ends.shape[0] // 2
    code = OK
    for p in range(poses.shape[0]):
        for j in range(k):
            size, uy, uz, ty, tz, hy, hz = segment(poses[p], ends, end_geometry, j)
            length[p, j] = size
            unit[p, j, 0], unit[p, j, 1] = uy, uz
            end_offset[p, j, 0], end_offset[p, j, 1] = ty, tz
            end_offset[p, k + j, 0], end_offset[p, k + j, 1] = hy, hz
            if code == OK and not size >= MIN_SEGMENT_LENGTH:
                code = SHORT_SEGMENT + j
    return code


@kernel("f1 i2 f2 w2")
def pose_structure_matrix(x: np.ndarray, ends: np.ndarray, end_geometry: np.ndarray, W: np.ndarray) -> int:
    """``W(x) = -(dl/dx)^T`` of one pose into ``W`` (n_dof, n_cables), assembled from the segment forces.

    A unit tension pulls a segment's tail body along ``+u`` and its head body
    along ``-u`` (``u`` the unit vector tail -> head), at the ends: force rows
    ``+-u`` (N/N), moment rows ``+-(rho_e x u)`` about the body's centre
    (N m/N), with ``rho_e`` the end's offset ``R(psi) rho``.

    Parameters
    ----------
    x : (n_dof,) array
        A finite pose, m and rad.
    ends, end_geometry : arrays
        The routing tables (module docstring).
    W : (n_dof, n_cables) array
        Overwritten.

    Returns
    -------
    int
        :data:`OK`, or ``SHORT_SEGMENT + j`` for the first segment that is too short.
    """
    for i in range(W.shape[0]):
        for j in range(W.shape[1]):
            W[i, j] = 0.0
    k = ends.shape[0] // 2
    for j in range(k):
        size, uy, uz, ty, tz, hy, hz = segment(x, ends, end_geometry, j)
        if not size >= MIN_SEGMENT_LENGTH:
            return SHORT_SEGMENT + j
        cable = ends[j, 3]
        tail, head = ends[j], ends[k + j]
        if tail[0] >= 0:
            W[tail[0], cable] += uy
            W[tail[1], cable] += uz
            if tail[2] >= 0:
                W[tail[2], cable] += ty * uz - tz * uy
        if head[0] >= 0:
            W[head[0], cable] -= uy
            W[head[1], cable] -= uz
            if head[2] >= 0:
                W[head[2], cable] -= hy * uz - hz * uy
    return OK


@kernel("f2 i2 f2 w3")
def structure_matrices(poses: np.ndarray, ends: np.ndarray, end_geometry: np.ndarray, W: np.ndarray) -> int:
    """:func:`pose_structure_matrix` of every pose of ``poses`` (K, n_dof) into ``W`` (K, n_dof, n_cables).

    Parameters
    ----------
    poses : (K, n_dof) array
        Poses, m and rad.
    ends, end_geometry : arrays
        The routing tables (module docstring).
    W : (K, n_dof, n_cables) array
        Overwritten.

    Returns
    -------
    int
        :data:`OK`, :data:`BAD_X` if a pose is not finite, or the first short segment's code.
    """
    for p in range(poses.shape[0]):
        for i in range(poses.shape[1]):
            if not math.isfinite(poses[p, i]):
                return BAD_X
        code = pose_structure_matrix(poses[p], ends, end_geometry, W[p])
        if code != OK:
            return code
    return OK


@kernel("f1 f1 i2 f2 f f f f f f f w1")
def pose_bias(x: np.ndarray, xdot: np.ndarray, bodies: np.ndarray, body_mass: np.ndarray, angle: float,
              angular_velocity: float, angular_acceleration: float, acceleration_y: float, acceleration_z: float,
              gravity_y: float, gravity_z: float, bias: np.ndarray) -> None:
    """``D(x, xdot, X_A)`` of eq. 14 for one state into ``bias`` (n_dof,), N and N m.

    Per body, with ``a = R_A^T (p_A'' - g_N)`` and ``S (p_y, p_z) = (-p_z, p_y)``
    (:mod:`taut.robots.robot` derives it)::

        D_p   = m (a + psi_A'' S p - psi_A'^2 p + 2 psi_A' S p')
        D_psi = I psi_A''

    Parameters
    ----------
    x, xdot : (n_dof,) arrays
        Pose and velocity relative to frame A (m, rad; m/s, rad/s).
    bodies, body_mass : arrays
        The body tables (module docstring).
    angle, angular_velocity, angular_acceleration : float
        ``psi_A`` (rad), ``psi_A'`` (rad/s), ``psi_A''`` (rad/s^2) of frame A in N.
    acceleration_y, acceleration_z : float
        ``p_A''`` in N, m/s^2.
    gravity_y, gravity_z : float
        ``g_N``, m/s^2.
    bias : (n_dof,) array
        Overwritten.
    """
    dy, dz = acceleration_y - gravity_y, acceleration_z - gravity_z
    c, s = math.cos(angle), math.sin(angle)
    frame_y, frame_z = c * dy + s * dz, c * dz - s * dy
    spin = angular_velocity**2
    coriolis = 2.0 * angular_velocity
    for b in range(bodies.shape[0]):
        y, z, psi = bodies[b, 0], bodies[b, 1], bodies[b, 2]
        mass = body_mass[b, 0]
        bias[y] = mass * (frame_y + angular_acceleration * -x[z] - spin * x[y] + coriolis * -xdot[z])
        bias[z] = mass * (frame_z + angular_acceleration * x[y] - spin * x[z] + coriolis * xdot[y])
        if psi >= 0:
            bias[psi] = body_mass[b, 1] * angular_acceleration


@kernel("f1 f1 f1 f f f f f f f i2 f2 i2 f2 f1 w1")
def accelerations(x: np.ndarray, xdot: np.ndarray, tensions: np.ndarray, angle: float, angular_velocity: float,
                  angular_acceleration: float, acceleration_y: float, acceleration_z: float, gravity_y: float,
                  gravity_z: float, ends: np.ndarray, end_geometry: np.ndarray, bodies: np.ndarray,
                  body_mass: np.ndarray, mass_diagonal: np.ndarray, xddot: np.ndarray) -> int:
    """``xdd = M^-1 (W(x) T - D(x, xdot, X_A))`` of eq. 14 for one state into ``xddot`` (m/s^2, rad/s^2).

    Parameters
    ----------
    x, xdot : (n_dof,) arrays
        Pose and velocity relative to frame A.
    tensions : (n_cables,) array
        N.
    angle, angular_velocity, angular_acceleration, acceleration_y, acceleration_z, gravity_y, gravity_z : float
        Frame A's motion and gravity, as for :func:`pose_bias`.
    ends, end_geometry, bodies, body_mass : arrays
        The model's tables (module docstring).
    mass_diagonal : (n_dof,) array
        ``diag(M)``, kg and kg m^2.
    xddot : (n_dof,) array
        Overwritten (``D`` on the way).

    Returns
    -------
    int
        :data:`OK`, :data:`BAD_X`, :data:`BAD_XDOT`, :data:`BAD_TENSIONS`, or the first short segment's code.
    """
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return BAD_X
        if not math.isfinite(xdot[i]):
            return BAD_XDOT
    for j in range(tensions.shape[0]):
        if not math.isfinite(tensions[j]):
            return BAD_TENSIONS
    W = np.empty((x.shape[0], tensions.shape[0]))
    code = pose_structure_matrix(x, ends, end_geometry, W)
    if code != OK:
        return code
    pose_bias(x, xdot, bodies, body_mass, angle, angular_velocity, angular_acceleration, acceleration_y,
              acceleration_z, gravity_y, gravity_z, xddot)
    # W T by BLAS (numpy's product, or numba's call of the same routine): the order of its sum is BLAS's, so
    # the result is the bit-for-bit W @ T of numpy, compiled or not.
    force = matrix_vector(W, np.ascontiguousarray(tensions))
    for i in range(x.shape[0]):
        xddot[i] = (force[i] - xddot[i]) / mass_diagonal[i]
    return OK


@kernel("f2 f2 i2 f2 f f f f f f f w2")
def biases(poses: np.ndarray, velocities: np.ndarray, bodies: np.ndarray, body_mass: np.ndarray, angle: float,
           angular_velocity: float, angular_acceleration: float, acceleration_y: float, acceleration_z: float,
           gravity_y: float, gravity_z: float, bias: np.ndarray) -> int:
    """:func:`pose_bias` of every state: ``poses`` and ``velocities`` (K, n_dof) into ``bias`` (K, n_dof).

    Parameters
    ----------
    poses, velocities : (K, n_dof) arrays
        Poses and velocities relative to frame A (m, rad; m/s, rad/s).
    bodies, body_mass, angle, angular_velocity, angular_acceleration
        As for :func:`pose_bias`.
    acceleration_y, acceleration_z, gravity_y, gravity_z
        As for :func:`pose_bias`.
    bias : (K, n_dof) array
        Overwritten with ``D`` (N, N m).

    Returns
    -------
    int
        :data:`OK`, or :data:`BAD_X` / :data:`BAD_XDOT` if a pose / velocity is not finite.
    """
    for p in range(poses.shape[0]):
        for i in range(poses.shape[1]):
            if not math.isfinite(poses[p, i]):
                return BAD_X
            if not math.isfinite(velocities[p, i]):
                return BAD_XDOT
        pose_bias(poses[p], velocities[p], bodies, body_mass, angle, angular_velocity, angular_acceleration,
                  acceleration_y, acceleration_z, gravity_y, gravity_z, bias[p])
    return OK
