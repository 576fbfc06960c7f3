"""Platform poses and rigid motions of a spatial robot (docs/spatial.md).

A :class:`Pose` is ``(p, R)``: ``p`` the position of the platform's reference
point ``P`` (m, base frame) and ``R`` the rotation matrix base <- platform
(``x_base = p + R x_platform``), one pose or a batch.  A :class:`RigidMotion` is
a frame's pose with its first two time derivatives at one instant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from taut.errors import RobotModelError, RobotTypeError
from taut.typing import FloatArray

#: Largest ``|R^T R - I|`` entry accepted for a rotation matrix (float32 data reach ~1e-7).
ORTHONORMAL_TOL = 1e-6


def finite_array(name: str, value: ArrayLike, shape: tuple[int, ...] | None = None) -> FloatArray:
    """``value`` as a new float array, refused with a message naming ``name`` when it is not numeric, not of
    ``shape`` or not finite.

    Parameters
    ----------
    name : str
        What the value is, for the message (``"position"``, ``"cables[2].platform_anchor"``).
    value : array_like
        The value.
    shape : tuple of int, optional
        The shape it must have (None: any).

    Returns
    -------
    ndarray

    Raises
    ------
    RobotModelError
        Not numeric, of another shape, or holding NaN or inf (the message gives the first index).
    """
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise RobotModelError(f"{name} must be numeric, got {value!r}") from None
    if shape is not None and array.shape != shape:
        raise RobotModelError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        if array.ndim == 0:
            raise RobotModelError(f"{name} contains NaN or inf: {float(array)}")
        where = tuple(int(k) for k in np.argwhere(~np.isfinite(array))[0])
        raise RobotModelError(f"{name} contains NaN or inf (at index {where if len(where) > 1 else where[0]})")
    return array


@dataclass(frozen=True, init=False, eq=False)
class Pose:
    """Platform pose(s): position of the reference point ``P`` and rotation base <- platform.

    ``Pose(position, rotation)`` with ``position`` (3,) m and ``rotation`` (3, 3)
    is one pose; ``position`` (N, 3) with ``rotation`` (N, 3, 3) — or one (3, 3)
    shared by all — is a batch of N poses.

    Parameters
    ----------
    position : array_like
        (3,) or (N, 3): ``p``, m (base frame).
    rotation : array_like
        (3, 3) or (N, 3, 3): ``R``, base <- platform.

    Raises
    ------
    RobotModelError
        On a wrong shape, NaN/inf, or a rotation that is not orthonormal with
        determinant +1 (largest ``|R^T R - I|`` entry above ``ORTHONORMAL_TOL``).
    """

    position: FloatArray
    rotation: FloatArray

    def __init__(self, position: ArrayLike, rotation: ArrayLike) -> None:
        position = finite_array("position", position)
        rotation = finite_array("rotation", rotation)
        if position.ndim not in (1, 2) or position.shape[-1] != 3:
            raise RobotModelError(f"position must have shape (3,) or (N, 3), got {position.shape}")
        if rotation.shape[-2:] != (3, 3) or rotation.ndim not in (2, 3):
            raise RobotModelError(f"rotation must have shape (3, 3) or (N, 3, 3), got {rotation.shape}")
        if position.ndim == 1 and rotation.ndim == 3:
            raise RobotModelError(f"a single position (3,) needs a single rotation (3, 3), got {rotation.shape}")
        if position.ndim == 2:
            if rotation.ndim == 3 and rotation.shape[0] != position.shape[0]:
                raise RobotModelError(f"{position.shape[0]} positions but {rotation.shape[0]} rotations")
            rotation = np.broadcast_to(rotation, (position.shape[0], 3, 3))
        error = np.abs(np.einsum("...ji,...jk->...ik", rotation, rotation) - np.eye(3)).max(axis=(-2, -1))
        worst = int(np.argmax(error)) if error.ndim else 0
        if np.max(error) > ORTHONORMAL_TOL:
            where = f" (pose {worst})" if error.ndim else ""
            raise RobotModelError(f"rotation is not orthonormal{where}: largest |R^T R - I| entry "
                                  f"{float(np.max(error)):.3g} > {ORTHONORMAL_TOL:g}")
        negative = np.flatnonzero(np.atleast_1d(np.linalg.det(rotation)) < 0.0)
        if negative.size:
            where = f" (pose {negative[0]})" if rotation.ndim == 3 else ""
            raise RobotModelError(f"rotation has determinant -1{where}: a reflection, not a rotation")
        position.setflags(write=False)
        rotation = np.array(rotation)
        rotation.setflags(write=False)
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "rotation", rotation)

    @classmethod
    def from_rotation(cls, position: ArrayLike, rotation: Rotation) -> Pose:
        """From a :class:`scipy.spatial.transform.Rotation` (single or stacked).

        Parameters
        ----------
        position : array_like
            (3,) or (N, 3), m (base frame).
        rotation : scipy.spatial.transform.Rotation
            Base <- platform.

        Returns
        -------
        Pose
        """
        return cls(position, rotation.as_matrix())

    @classmethod
    def from_euler_xyz(cls, x: ArrayLike, y: ArrayLike, z: ArrayLike, a: ArrayLike, b: ArrayLike, c: ArrayLike,
                       *, degrees: bool = False) -> Pose:
        """``p = (x, y, z)`` m and ``R = Rx(a) Ry(b) Rz(c)`` (CASPR's SPATIAL_EULER_XYZ joint).

        Scalars give one pose, equal-length arrays a batch.  Angles in rad
        (``degrees=True``: degrees).  ``R = Rx(a) Ry(b) Rz(c)`` is scipy's
        intrinsic ``"XYZ"`` sequence.

        Parameters
        ----------
        x, y, z : array_like
            Position of ``P``, m (base frame).
        a, b, c : array_like
            The Euler angles, rad (or degrees).
        degrees : bool
            Angles in degrees.

        Returns
        -------
        Pose
        """
        position = np.stack(np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, z))), axis=-1)
        angles = np.stack(np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (a, b, c))), axis=-1)
        finite_array("Euler angles (a, b, c)", angles)
        return cls(position, Rotation.from_euler("XYZ", angles, degrees=degrees).as_matrix())

    @classmethod
    def from_quaternion(cls, position: ArrayLike, quaternion: ArrayLike, *, scalar_first: bool = False) -> Pose:
        """From unit quaternion(s) ``(x, y, z, w)`` (``scalar_first=True``: ``(w, x, y, z)``).

        The quaternion is normalised (as scipy does); a zero, NaN or inf one is an error.

        Parameters
        ----------
        position : array_like
            (3,) or (N, 3), m (base frame).
        quaternion : array_like
            (4,) or (N, 4), the rotation base <- platform.
        scalar_first : bool
            The scalar part comes first.

        Returns
        -------
        Pose

        Raises
        ------
        RobotModelError
            A zero or non-finite quaternion.
        """
        q = finite_array("quaternion", quaternion)
        if q.shape[-1:] != (4,) or q.ndim not in (1, 2):
            raise RobotModelError(f"quaternion must have shape (4,) or (N, 4), got {q.shape}")
        if np.any(np.linalg.norm(q, axis=-1) == 0.0):
            raise RobotModelError("quaternion has zero norm: it is no rotation")
        return cls(position, Rotation.from_quat(q, scalar_first=scalar_first).as_matrix())

    @property
    def is_batch(self) -> bool:
        """Whether this is a batch of poses (``position`` of shape (N, 3))."""
        return self.position.ndim == 2

    def __len__(self) -> int:
        if not self.is_batch:
            raise RobotTypeError("a single Pose has no length")
        return int(self.position.shape[0])

    def __getitem__(self, index: Any) -> Pose:
        if not self.is_batch:
            raise RobotTypeError("a single Pose cannot be indexed")
        return Pose(self.position[index], self.rotation[index])

    def euler_xyz(self) -> FloatArray:
        """Angles ``(a, b, c)`` rad with ``R = Rx(a) Ry(b) Rz(c)``, shape (3,) or (N, 3)."""
        return Rotation.from_matrix(self.rotation).as_euler("XYZ")


@dataclass(frozen=True)
class RigidMotion:
    """A frame's pose and its first two time derivatives at one instant: a spatial platform's reference
    (in the base frame), or the base frame's own motion (in the inertial frame).

    Parameters
    ----------
    time : float
        s.
    position, velocity, acceleration : (3,) arrays
        Of the frame's origin: m, m/s, m/s^2.
    rotation : (3, 3) array
        Of the frame (into the coordinates of the others).
    angular_velocity, angular_acceleration : (3,) arrays
        rad/s (``R' = [omega]x R``), rad/s^2.
    """

    time: float
    position: FloatArray
    rotation: FloatArray
    velocity: FloatArray
    angular_velocity: FloatArray
    acceleration: FloatArray
    angular_acceleration: FloatArray

    @classmethod
    def still(cls, time: float = 0.0) -> RigidMotion:
        """At the origin, not turned, at rest.

        Parameters
        ----------
        time : float
            s.

        Returns
        -------
        RigidMotion
        """
        zero = np.zeros(3)
        return cls(time, zero, np.eye(3), zero, zero, zero, zero)

    @property
    def twist(self) -> FloatArray:
        """``(v, omega)`` (6,)."""
        return np.concatenate([self.velocity, self.angular_velocity])

    @property
    def twist_rate(self) -> FloatArray:
        """``(a, alpha)`` (6,)."""
        return np.concatenate([self.acceleration, self.angular_acceleration])


def euler_xyz_motion(angles: ArrayLike, rates: ArrayLike,
                     accelerations: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Rotation, angular velocity and angular acceleration of ``R = Rx(a) Ry(b) Rz(c)`` moving in time.

    Each elementary rotation turns about an axis the rotations before it have
    moved: ``n_1 = e_x``, ``n_2 = Rx(a) e_y``, ``n_3 = Rx(a) Ry(b) e_z``, so
    ``omega = a' n_1 + b' n_2 + c' n_3`` and, since ``n_k' = omega_{k-1} x n_k``
    (``omega_{k-1}`` the angular velocity of the rotations before k),
    ``omega' = a'' n_1 + b'' n_2 + c'' n_3 + b' (a' n_1) x n_2 + c' (a' n_1 + b' n_2) x n_3``.

    Parameters
    ----------
    angles, rates, accelerations : (3,) or (K, 3) arrays
        ``(a, b, c)`` (rad), their first (rad/s) and second (rad/s^2) time derivatives.

    Returns
    -------
    (rotation, angular_velocity, angular_acceleration)
        ``(3, 3)``/``(K, 3, 3)``, and ``(3,)``/``(K, 3)`` in the frame ``R`` maps into
        (``R' = [omega]x R``).
    """
    angles = np.asarray(angles, dtype=float)
    rate = np.asarray(rates, dtype=float)
    acceleration = np.asarray(accelerations, dtype=float)
    n1 = np.broadcast_to(np.array([1.0, 0.0, 0.0]), angles.shape)
    n2 = Rotation.from_euler("X", angles[..., 0:1]).apply([0.0, 1.0, 0.0])
    n3 = Rotation.from_euler("XY", angles[..., :2]).apply([0.0, 0.0, 1.0])
    a, b, c = (rate[..., k : k + 1] for k in range(3))
    omega = a * n1 + b * n2 + c * n3
    omega_dot = (acceleration[..., 0:1] * n1 + acceleration[..., 1:2] * n2 + acceleration[..., 2:3] * n3
                 + b * np.cross(a * n1, n2) + c * np.cross(a * n1 + b * n2, n3))
    return Rotation.from_euler("XYZ", angles).as_matrix(), omega, omega_dot
