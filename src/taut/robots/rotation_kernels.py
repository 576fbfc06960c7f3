"""scipy's rotation conversions as kernels, for the compiled periods and laws that cannot call scipy.

A compiled plant period or tracking law (:mod:`taut.sim.plant_kernels`,
:mod:`taut.control.tracking`) needs the exponential map, a quaternion's
matrix and back, and the log map inside one compiled call, where
:class:`scipy.spatial.transform.Rotation` cannot be called.  These are the
formulas of scipy's own implementation (its Cython back-end,
``_rotation_cy.pyx``), operation for operation, so that on the same machine
they give scipy's numbers to the bit (``tests/test_spatial_kernels.py``
compares them with scipy on random rotations, and the closed loop's logs
with those of the scipy calls they replace).  Everywhere else taut calls scipy.

Quaternions are scipy's: ``(x, y, z, w)``, scalar last.
"""

from __future__ import annotations

import math

import numpy as np

from taut.jit import kernel


@kernel("f f f f w2")
def quaternion_matrix(x: float, y: float, z: float, w: float, out: np.ndarray) -> None:
    """The rotation matrix of the unit quaternion ``(x, y, z, w)`` into ``out`` (3, 3) (scipy's ``as_matrix``).

    Parameters
    ----------
    x, y, z, w : float
        The quaternion, scalar last.
    out : (3, 3) array
        Overwritten.
    """
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    out[0, 0] = x2 - y2 - z2 + w2
    out[1, 0] = 2 * (xy + zw)
    out[2, 0] = 2 * (xz - yw)
    out[0, 1] = 2 * (xy - zw)
    out[1, 1] = -x2 + y2 - z2 + w2
    out[2, 1] = 2 * (yz + xw)
    out[0, 2] = 2 * (xz + yw)
    out[1, 2] = 2 * (yz - xw)
    out[2, 2] = -x2 - y2 + z2 + w2


@kernel("f f f w2")
def rotation_vector_matrix(v0: float, v1: float, v2: float, out: np.ndarray) -> None:
    """``exp([v]x)`` into ``out`` (3, 3): scipy's ``Rotation.from_rotvec(v).as_matrix()``.

    Parameters
    ----------
    v0, v1, v2 : float
        The rotation vector, rad.
    out : (3, 3) array
        Overwritten.
    """
    angle = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if angle <= 1e-3:                       # scipy's small-angle series of sin(angle / 2) / angle
        angle2 = angle * angle
        scale = 0.5 - angle2 / 48 + angle2 * angle2 / 3840
    else:
        scale = math.sin(angle / 2) / angle
    quaternion_matrix(scale * v0, scale * v1, scale * v2, math.cos(angle / 2), out)


@kernel("f1 w2")
def unit_quaternion_matrix(q: np.ndarray, out: np.ndarray) -> bool:
    """The matrix of ``q`` (4,) normalised, into ``out`` (3, 3): scipy's ``Rotation.from_quat(q).as_matrix()``.

    Parameters
    ----------
    q : (4,) array
        A quaternion, scalar last, not zero.
    out : (3, 3) array
        Overwritten.

    Returns
    -------
    bool
        False for a zero quaternion (``out`` untouched).
    """
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if norm == 0.0:
        return False
    quaternion_matrix(q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm, out)
    return True


@kernel("f2 w1")
def matrix_quaternion(matrix: np.ndarray, out: np.ndarray) -> None:
    """The unit quaternion of a rotation matrix into ``out`` (4,): scipy's
    ``Rotation.from_matrix(matrix, assume_valid=True).as_quat()`` (the largest of the diagonal and the trace
    picks the formula).

    Parameters
    ----------
    matrix : (3, 3) array
        A rotation (to round-off).
    out : (4,) array
        Overwritten, scalar last.
    """
    trace = matrix[0, 0] + matrix[1, 1] + matrix[2, 2]
    choice, largest = 0, matrix[0, 0]
    for i in (1, 2):
        if matrix[i, i] > largest:
            choice, largest = i, matrix[i, i]
    if trace > largest:
        choice = 3
    if choice != 3:
        i = choice
        j = (i + 1) % 3
        k = (j + 1) % 3
        out[i] = 1 - trace + 2 * matrix[i, i]
        out[j] = matrix[j, i] + matrix[i, j]
        out[k] = matrix[k, i] + matrix[i, k]
        out[3] = matrix[k, j] - matrix[j, k]
    else:
        out[0] = matrix[2, 1] - matrix[1, 2]
        out[1] = matrix[0, 2] - matrix[2, 0]
        out[2] = matrix[1, 0] - matrix[0, 1]
        out[3] = 1 + trace
    norm = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2] + out[3] * out[3])
    for i in range(4):
        out[i] /= norm


@kernel("f1 w1")
def quaternion_rotation_vector(q: np.ndarray, out: np.ndarray) -> None:
    """The rotation vector (log map, angle in ``[0, pi]``) of the unit quaternion ``q`` into ``out`` (3,):
    scipy's ``as_rotvec``.

    Parameters
    ----------
    q : (4,) array
        A unit quaternion, scalar last.
    out : (3,) array
        Overwritten, rad.
    """
    x, y, z, w = q[0], q[1], q[2], q[3]
    if w < 0 or (w == 0 and (x < 0 or (x == 0 and (y < 0 or (y == 0 and z < 0))))):
        x, y, z, w = -x, -y, -z, -w
    angle = 2 * math.atan2(math.sqrt(x * x + y * y + z * z), w)
    if angle <= 1e-3:                       # scipy's small-angle series of angle / sin(angle / 2)
        angle2 = angle * angle
        scale = 2 + angle2 / 12 + 7 * angle2 * angle2 / 2880
    else:
        scale = angle / math.sin(angle / 2)
    out[0], out[1], out[2] = scale * x, scale * y, scale * z
