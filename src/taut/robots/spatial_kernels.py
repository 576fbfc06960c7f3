"""The straight cables of a spatial robot as compiled kernels: cable vectors, lengths and structure matrices
of one pose or many (:mod:`taut.robots.spatial` holds the conventions).
"""

from __future__ import annotations

import math

import numpy as np

from taut.jit import kernel
from taut.products import matrix_product

#: A cable shorter than this (m) has no direction: the structure matrix is undefined.
MIN_CABLE_LENGTH = 1e-9


@kernel("f1 f2 f2 f2 w2 w1")
def pose_cables(position: np.ndarray, rotation: np.ndarray, frame_anchors: np.ndarray,
                platform_columns: np.ndarray, cable: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, int]:
    """The levers ``R b_i`` (3, n), and into ``cable`` and ``length`` the cable vectors ``a_i - p - R b_i``
    (3, n) and their lengths (n,), at one pose; with the first cable shorter than :data:`MIN_CABLE_LENGTH`,
    or -1.

    Parameters
    ----------
    position : (3,) array
        ``p``, m (base frame).
    rotation : (3, 3) array
        ``R``, base <- platform.
    frame_anchors : (n, 3) array
        ``a_i``, base frame, m.
    platform_columns : (3, n) array
        ``b_i`` as columns, platform frame, m.
    cable, length : arrays
        Overwritten.
    """
    # R b_i by BLAS, as numpy's R @ B^T: the same sums, to the bit
    lever = matrix_product(np.ascontiguousarray(rotation), np.ascontiguousarray(platform_columns))
    short = -1
    for i in range(frame_anchors.shape[0]):
        for k in range(3):
            cable[k, i] = frame_anchors[i, k] - position[k] - lever[k, i]
        length[i] = math.sqrt(cable[0, i] * cable[0, i] + cable[1, i] * cable[1, i] + cable[2, i] * cable[2, i])
        if short < 0 and not length[i] >= MIN_CABLE_LENGTH:
            short = i
    return lever, short


@kernel("f1 f2 f2 f2 w2")
def pose_structure_matrix(position: np.ndarray, rotation: np.ndarray, frame_anchors: np.ndarray,
                          platform_columns: np.ndarray, W: np.ndarray) -> int:
    """``W`` (6, n) at one pose, column i ``[u_i; (R b_i) x u_i]`` (:meth:`SpatialRobot.structure_matrix`);
    the first cable shorter than :data:`MIN_CABLE_LENGTH`, or -1.

    Parameters
    ----------
    position, rotation, frame_anchors, platform_columns : arrays
        As :func:`pose_cables`.
    W : (6, n) array
        Overwritten.
    """
    n = frame_anchors.shape[0]
    cable, length = np.empty((3, n)), np.empty(n)
    lever, short = pose_cables(position, rotation, frame_anchors, platform_columns, cable, length)
    for i in range(n):
        u0, u1, u2 = cable[0, i] / length[i], cable[1, i] / length[i], cable[2, i] / length[i]
        W[0, i], W[1, i], W[2, i] = u0, u1, u2
        W[3, i] = lever[1, i] * u2 - lever[2, i] * u1
        W[4, i] = lever[2, i] * u0 - lever[0, i] * u2
        W[5, i] = lever[0, i] * u1 - lever[1, i] * u0
    return short


@kernel("f2 f3 f2 f2 w3")
def structure_matrices(positions: np.ndarray, rotations: np.ndarray, frame_anchors: np.ndarray,
                       platform_columns: np.ndarray, W: np.ndarray) -> int:
    """:func:`pose_structure_matrix` at K poses into ``W`` (K, 6, n); ``k n + i`` for the first pose k whose
    cable i is too short, or -1.

    Parameters
    ----------
    positions : (K, 3) array
        m, base frame.
    rotations : (K, 3, 3) array
        Base <- platform.
    frame_anchors, platform_columns : arrays
        As :func:`pose_cables`.
    W : (K, 6, n) array
        Overwritten.
    """
    n = frame_anchors.shape[0]
    for k in range(positions.shape[0]):
        short = pose_structure_matrix(positions[k], rotations[k], frame_anchors, platform_columns, W[k])
        if short >= 0:
            return k * n + short
    return -1


@kernel("f2 f3 f2 f2 w2")
def cable_lengths(positions: np.ndarray, rotations: np.ndarray, frame_anchors: np.ndarray,
                  platform_columns: np.ndarray, length: np.ndarray) -> int:
    """The cable lengths ``|a_i - p - R b_i|`` (m) at K poses into ``length`` (K, n); ``k n + i`` for the first
    pose k whose cable i is too short, or -1.

    Parameters
    ----------
    positions, rotations, frame_anchors, platform_columns : arrays
        As :func:`structure_matrices`.
    length : (K, n) array
        Overwritten.
    """
    n = frame_anchors.shape[0]
    cable = np.empty((3, n))
    for k in range(positions.shape[0]):
        short = pose_cables(positions[k], rotations[k], frame_anchors, platform_columns, cable, length[k])[1]
        if short >= 0:
            return k * n + short
    return -1
