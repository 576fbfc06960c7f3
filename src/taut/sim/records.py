"""What a closed-loop run logs of its state and its reference, per robot kind, and how a reference is packed.

A :class:`Record` packs a trajectory's value into the tick's row
(:mod:`taut.sim.ticks`), unpacks it for a controller written in Python,
samples a built-in trajectory at the ticks of a whole log chunk at once (the
trajectory is a function of time alone), and turns a chunk's states and
references into the log's fields:

planar
    ``x``, ``xdot`` (the state ``[x, xdot]``), ``x_d``, ``xdot_d``, ``xddot_d``; the reference
    ``(x_d, xdot_d, xddot_d)`` packed end to end;
spatial
    ``x`` (position and the Euler XYZ angles of R), ``xdot`` (the twist), ``x_d``, ``xdot_d``,
    ``xddot_d`` likewise for the reference, ``quaternion``, ``quaternion_d`` (scalar last) and
    ``tracking_error`` (position error, m, and the error angle ``|log(R R_d^T)|``, rad); the reference a
    packed :class:`~taut.robots.pose.RigidMotion` (:func:`taut.control.trajectory.pack_motion`).

The spatial fields are scipy's conversions of the whole chunk at once, each
rotation converted as it would be alone.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from taut.control.trajectory import (
    PACKED_MOTION,
    CoordinateWaypoints,
    Helix,
    PoseWaypoints,
    SinusoidTrajectory,
    motion_at,
    pack_motion,
)
from taut.robots.pose import RigidMotion
from taut.typing import FloatArray


class Record:
    """The robot kind's part of a run's log (module docstring)."""

    #: Length of a packed reference.
    reference_size: int
    #: The built-in trajectories of the kind: they take an array of times at once.
    built_in: tuple[type, ...] = ()

    def pack(self, reference: Any, out: FloatArray) -> None:
        """Write a trajectory's value into ``out``.

        Parameters
        ----------
        reference : object
            What the trajectory returns at one instant.
        out : (reference_size,) array
            Overwritten.
        """
        raise NotImplementedError

    def unpack(self, packed: FloatArray, t: float) -> Any:
        """The trajectory's value a packed reference holds.

        Parameters
        ----------
        packed : (reference_size,) array
            A packed reference.
        t : float
            Its time, s.

        Returns
        -------
        object
        """
        raise NotImplementedError

    def sample(self, trajectory: Any, times: FloatArray) -> FloatArray | None:
        """The packed references at ``times``, or None if ``trajectory`` is not a built-in one (then it is
        called tick by tick, when the tick comes).

        Parameters
        ----------
        trajectory : callable
            The run's trajectory.
        times : (K,) array
            s.

        Returns
        -------
        (K, reference_size) array or None
        """
        if type(trajectory) not in self.built_in:
            return None
        return self._sampled(trajectory, np.asarray(times, dtype=float))

    def _sampled(self, trajectory: Any, times: FloatArray) -> FloatArray:
        """The packed references of a built-in trajectory at ``times``."""
        raise NotImplementedError

    def columns(self, states: FloatArray, references: FloatArray) -> dict[str, NDArray[Any]]:
        """The log's fields of K states and references, in the log's order.

        Parameters
        ----------
        states : (K, state size) array
            The plant's states, one row per tick.
        references : (K, reference_size) array
            The packed references.

        Returns
        -------
        dict of str to ndarray
        """
        raise NotImplementedError


class PlanarRecord(Record):
    """:class:`Record` of a planar robot with ``n`` states.

    Parameters
    ----------
    n : int
        States (``x`` has n, the plant state 2 n).
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self.reference_size = 3 * n
        self.built_in = (SinusoidTrajectory, CoordinateWaypoints)

    def pack(self, reference: tuple[FloatArray, FloatArray, FloatArray], out: FloatArray) -> None:
        """Write ``(x_d, xdot_d, xddot_d)`` into ``out`` (3 n,).

        Parameters
        ----------
        reference : tuple of ndarray
            (n,) each.
        out : ndarray
            Overwritten.
        """
        n = self.n
        for k in range(3):
            out[k * n:(k + 1) * n] = reference[k]

    def unpack(self, packed: FloatArray, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(x_d, xdot_d, xddot_d)`` (copies) of a packed reference.

        Parameters
        ----------
        packed : (3 n,) array
            A packed reference.
        t : float
            Its time, s (not needed).

        Returns
        -------
        tuple of ndarray
        """
        n = self.n
        return packed[:n].copy(), packed[n:2 * n].copy(), packed[2 * n:3 * n].copy()

    def _sampled(self, trajectory: Any, times: FloatArray) -> FloatArray:
        return np.concatenate(trajectory(times), axis=-1)

    def columns(self, states: FloatArray, references: FloatArray) -> dict[str, NDArray[Any]]:
        """``x``, ``xdot``, ``x_d``, ``xdot_d``, ``xddot_d`` of K rows.

        Parameters
        ----------
        states : (K, 2 n) array
            ``[x, xdot]``.
        references : (K, 3 n) array
            Packed references.

        Returns
        -------
        dict of str to ndarray
        """
        n = self.n
        return {"x": states[:, :n].copy(), "xdot": states[:, n:].copy(), "x_d": references[:, :n].copy(),
                "xdot_d": references[:, n:2 * n].copy(), "xddot_d": references[:, 2 * n:].copy()}


class SpatialRecord(Record):
    """:class:`Record` of a spatial platform (state ``[p, q, v, omega]``)."""

    reference_size = PACKED_MOTION
    built_in = (PoseWaypoints, Helix)

    def pack(self, reference: RigidMotion, out: FloatArray) -> None:
        """Write ``reference`` into ``out`` (24,) (:func:`~taut.control.trajectory.pack_motion`).

        Parameters
        ----------
        reference : RigidMotion
            The platform's reference.
        out : ndarray
            Overwritten.
        """
        pack_motion(reference, out)

    def unpack(self, packed: FloatArray, t: float) -> RigidMotion:
        """The :class:`~taut.robots.pose.RigidMotion` of a packed reference.

        Parameters
        ----------
        packed : (24,) array
            A packed reference.
        t : float
            Its time, s.

        Returns
        -------
        RigidMotion
        """
        return motion_at(packed, t)

    def _sampled(self, trajectory: Any, times: FloatArray) -> FloatArray:
        return np.asarray(trajectory.sample(times), dtype=np.float64)

    def columns(self, states: FloatArray, references: FloatArray) -> dict[str, NDArray[Any]]:
        """``x``, ``xdot``, ``x_d``, ``xdot_d``, ``xddot_d``, ``quaternion``, ``quaternion_d``,
        ``tracking_error`` of K rows.

        Parameters
        ----------
        states : (K, 13) array
            ``[p, q, v, omega]``.
        references : (K, 24) array
            Packed references.

        Returns
        -------
        dict of str to ndarray
        """
        count = states.shape[0]
        rotation = Rotation.from_quat(states[:, 3:7]).as_matrix()
        desired = references[:, 3:12].reshape(count, 3, 3)
        # rotations and their product: rotations to round-off
        pose, target = Rotation.from_matrix(rotation, assume_valid=True), Rotation.from_matrix(desired,
                                                                                               assume_valid=True)
        error = np.empty((count, 4))
        error[:, :3] = states[:, :3] - references[:, :3]
        error[:, 3] = Rotation.from_matrix(rotation @ np.transpose(desired, (0, 2, 1)), assume_valid=True).magnitude()
        return {"x": np.concatenate([states[:, :3], pose.as_euler("XYZ")], axis=1),
                "xdot": states[:, 7:13].copy(),
                "x_d": np.concatenate([references[:, :3], target.as_euler("XYZ")], axis=1),
                "xdot_d": references[:, 12:18].copy(), "xddot_d": references[:, 18:24].copy(),
                "quaternion": states[:, 3:7].copy(), "quaternion_d": target.as_quat(), "tracking_error": error}
