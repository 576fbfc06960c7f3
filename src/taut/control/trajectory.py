"""Desired trajectories: planar ``x_d(t)`` (sinusoids per state, waypoints) and spatial poses (waypoints, helix).

The paper's set point (section 4) is
``x_d = [0.35 + 0.05 sin(0.1 pi t), 0.55 + 0.1 sin(0.1 pi t), 0, 0.1 sin(0.4 pi t),
1.6 + 0.1 sin(0.1 pi t), 0]``.  A planar trajectory returns ``(x_d, xdot_d, xddot_d)``;
a spatial one a :class:`~taut.robots.pose.RigidMotion` (pose, twist and its rate, base frame).
Point-to-point moves follow the quintic ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``:
rest to rest with zero acceleration at both ends, so the wrench has no steps.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from taut.errors import ConfigError
from taut.robots.pose import RigidMotion
from taut.typing import FloatArray, IntArray

#: Length of a packed :class:`~taut.robots.pose.RigidMotion`: position (3), rotation (9, row-major), velocity,
#: angular velocity, acceleration, angular acceleration (3 each); the twist and its rate are contiguous.
PACKED_MOTION = 24


def pack_motion(motion: RigidMotion, out: FloatArray) -> None:
    """Write ``motion`` packed (:data:`PACKED_MOTION`) into ``out``.

    Parameters
    ----------
    motion : RigidMotion
        A pose and its first two time derivatives.
    out : (24,) array
        Overwritten.
    """
    out[0:3] = motion.position
    out[3:12] = np.reshape(motion.rotation, 9)
    out[12:15] = motion.velocity
    out[15:18] = motion.angular_velocity
    out[18:21] = motion.acceleration
    out[21:24] = motion.angular_acceleration


def motion_at(packed: FloatArray, t: float) -> RigidMotion:
    """The :class:`~taut.robots.pose.RigidMotion` a packed row holds (its arrays copies).

    Parameters
    ----------
    packed : (24,) array
        As :func:`pack_motion` writes it.
    t : float
        Its time, s.

    Returns
    -------
    RigidMotion
    """
    packed = np.array(packed, dtype=float)
    return RigidMotion(t, packed[0:3], packed[3:12].reshape(3, 3), packed[12:15], packed[15:18], packed[18:21],
                       packed[21:24])


@dataclass(frozen=True)
class SinusoidTrajectory:
    """``x_d,i(t) = offset_i + amplitude_i sin(omega_i t + phase_i)``.

    Parameters
    ----------
    offset, amplitude : (n,) arrays
        m or rad per state.
    omega : (n,) array
        rad/s.
    phase : (n,) array
        rad.
    """

    offset: FloatArray
    amplitude: FloatArray
    omega: FloatArray
    phase: FloatArray

    def __post_init__(self) -> None:
        arrays = [np.asarray(getattr(self, name), dtype=float) for name in ("offset", "amplitude", "omega", "phase")]
        n = arrays[0].shape
        for name, array in zip(("offset", "amplitude", "omega", "phase"), arrays):
            if array.ndim != 1 or array.shape != n or not np.all(np.isfinite(array)):
                raise ConfigError(f"trajectory {name} must be a finite 1-D array of shape {n}, got {array.shape}")
            object.__setattr__(self, name, array)

    def __call__(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(x_d, xdot_d, xddot_d)`` at time t (s), each ``(n,)``, or ``(..., n)`` for an array of times."""
        angle = self.omega * np.asarray(t, dtype=float)[..., None] + self.phase
        sine, cosine = np.sin(angle), np.cos(angle)
        return (self.offset + self.amplitude * sine,
                self.amplitude * self.omega * cosine,
                -self.amplitude * self.omega ** 2 * sine)

    @classmethod
    def paper(cls) -> SinusoidTrajectory:
        """The desired trajectory of the paper's section 4."""
        slow, fast = 0.1 * np.pi, 0.4 * np.pi
        return cls(offset=np.array([0.35, 0.55, 0.0, 0.0, 1.6, 0.0]),
                   amplitude=np.array([0.05, 0.1, 0.0, 0.1, 0.1, 0.0]),
                   omega=np.array([slow, slow, 0.0, fast, slow, 0.0]),
                   phase=np.zeros(6))

    @classmethod
    def from_arrays(cls, offset: ArrayLike, amplitude: ArrayLike, omega: ArrayLike,
                    phase: ArrayLike) -> SinusoidTrajectory:
        """A trajectory from array-likes (lists from a config).

        The constructor converts them as well; this names the arguments for the
        scenario builder.

        Parameters
        ----------
        offset, amplitude : array_like
            (n,) m or rad per state.
        omega : array_like
            (n,) rad/s.
        phase : array_like
            (n,) rad.

        Returns
        -------
        SinusoidTrajectory
        """
        return cls(np.asarray(offset, float), np.asarray(amplitude, float), np.asarray(omega, float),
                   np.asarray(phase, float))


def quintic(tau: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The rest-to-rest profile ``s = 10 tau^3 - 15 tau^4 + 6 tau^5`` on ``[0, 1]`` (clamped outside),
    with ``ds/dtau`` and ``d2s/dtau2``; zero velocity and acceleration at both ends.

    Parameters
    ----------
    tau : array_like
        Normalised time.

    Returns
    -------
    s, ds, dds : ndarray
        The profile and its first two derivatives with respect to ``tau``.
    """
    u = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    return (u ** 3 * (10.0 + u * (-15.0 + 6.0 * u)),
            30.0 * squared(u) * squared(1.0 - u),
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u))


def squared(value: ArrayLike) -> FloatArray:
    """``value ** 2`` elementwise as the C library's ``pow`` rounds it, for an array as for a number.

    numpy computes an array's ``** 2`` as a product and a number's as ``pow``,
    which round differently in the last bit now and then; a trajectory
    evaluated at many instants at once is the same as one evaluated instant by
    instant only if both take one of them.

    Parameters
    ----------
    value : array_like
        Any shape.

    Returns
    -------
    ndarray or float
    """
    value = np.asarray(value, dtype=float)
    return np.power(value, np.full(value.shape, 2.0))


def _segment(times: FloatArray, t: ArrayLike) -> tuple[IntArray, FloatArray, FloatArray, FloatArray]:
    """Segment ``k`` of the increasing ``times`` that holds each ``t`` and its quintic ``s, s', s''`` (1/s,
    1/s^2), elementwise."""
    t = np.asarray(t, dtype=float)
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    span = times[k + 1] - times[k]
    s, ds, dds = quintic((t - times[k]) / span)
    return k, s, ds / span, dds / squared(span)


@dataclass(frozen=True)
class CoordinateWaypoints:
    """Rest-to-rest quintic moves between waypoints in a vector space (a planar robot's states).

    Parameters
    ----------
    times : (K,) array
        s, strictly increasing.
    points : (K, n) array
        m or rad per coordinate; a point repeated is a dwell.
    """

    times: FloatArray
    points: FloatArray

    def __post_init__(self) -> None:
        times, points = np.asarray(self.times, dtype=float), np.asarray(self.points, dtype=float)
        if times.ndim != 1 or times.size < 2 or np.any(np.diff(times) <= 0) or not np.all(np.isfinite(times)):
            raise ConfigError("waypoint times must be at least two finite, strictly increasing values")
        if points.ndim != 2 or points.shape[0] != times.size or not np.all(np.isfinite(points)):
            raise ConfigError(f"waypoint points must be finite, one row per time: shape ({times.size}, n), "
                             f"got {points.shape}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "points", points)

    def __call__(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(x_d, xdot_d, xddot_d)`` at time t (s), each ``(n,)``, or ``(..., n)`` for an array of times."""
        k, s, ds, dds = _segment(self.times, t)
        step = self.points[k + 1] - self.points[k]
        return self.points[k] + s[..., None] * step, ds[..., None] * step, dds[..., None] * step

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """Smallest and largest value of each coordinate along the path (it never leaves the waypoints' box)."""
        return self.points.min(axis=0), self.points.max(axis=0)


class SampledMotion:
    """A spatial reference given at many instants at once: :meth:`sample` packs it, a call reads one instant."""

    def __call__(self, t: float) -> RigidMotion:
        """The reference at time ``t`` (s)."""
        return motion_at(self.sample(np.array([float(t)]))[0], float(t))

    def sample(self, times: ArrayLike) -> FloatArray:
        """The reference at each of ``times`` (K,), packed (K, 24) (:func:`motion_at` reads a row).

        Parameters
        ----------
        times : array_like
            (K,) s.

        Returns
        -------
        ndarray
        """
        raise NotImplementedError


@dataclass(frozen=True)
class PoseWaypoints(SampledMotion):
    """Rest-to-rest moves between poses: the reference point on straight lines, the orientation on the
    geodesics of SO(3), both on one quintic profile per segment.

    On segment k, ``p = p_k + s (p_k+1 - p_k)`` and ``R = exp(s [phi_k]x) R_k`` with
    ``phi_k = log(R_k+1 R_k^T)`` (scipy's rotation vector), so ``omega = s' phi_k`` and
    ``omega' = s'' phi_k`` (base frame).

    Parameters
    ----------
    times : (K,) array
        s, strictly increasing.
    positions : (K, 3) array
        m.
    rotations : scipy Rotation of K rotations
        Base <- platform.
    """

    times: FloatArray
    positions: FloatArray
    rotations: Rotation
    path: CoordinateWaypoints = field(init=False, repr=False)
    #: ``phi_k = log(R_k+1 R_k^T)`` per segment, base frame (rad).
    increments: FloatArray = field(init=False, repr=False)
    #: ``R_k`` as (K, 3, 3) matrices.
    matrices: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        path = CoordinateWaypoints(self.times, self.positions)
        if path.points.shape[1] != 3 or len(self.rotations) != path.times.size:
            raise ConfigError(f"pose waypoints need one (3,) position and one rotation per time, got "
                             f"{path.points.shape} positions and {len(self.rotations)} rotations")
        object.__setattr__(self, "path", path)
        object.__setattr__(self, "increments", (self.rotations[1:] * self.rotations[:-1].inv()).as_rotvec())
        object.__setattr__(self, "matrices", self.rotations.as_matrix())

    @classmethod
    def from_euler_xyz(cls, times: ArrayLike, points: ArrayLike) -> PoseWaypoints:
        """From rows ``[x, y, z, a, b, c]`` (m; ``R = Rx(a) Ry(b) Rz(c)``, rad).

        Parameters
        ----------
        times : array_like
            (K,) s, increasing.
        points : array_like
            (K, 6) poses.

        Returns
        -------
        PoseWaypoints
        """
        points = np.asarray(points, dtype=float)
        if points.ndim != 2 or points.shape[1] != 6:
            raise ConfigError(f"pose waypoints are rows [x, y, z, a, b, c], got shape {points.shape}")
        return cls(np.asarray(times, dtype=float), points[:, :3], Rotation.from_euler("XYZ", points[:, 3:]))

    def sample(self, times: ArrayLike) -> FloatArray:
        times = np.asarray(times, dtype=float)
        position, velocity, acceleration = self.path(times)
        k, s, ds, dds = _segment(self.path.times, times)
        phi = self.increments[k]
        out = np.empty((times.shape[0], PACKED_MOTION))
        out[:, 0:3] = position
        out[:, 3:12] = (Rotation.from_rotvec(s[:, None] * phi).as_matrix() @ self.matrices[k]).reshape(-1, 9)
        out[:, 12:15] = velocity
        out[:, 15:18] = ds[:, None] * phi
        out[:, 18:21] = acceleration
        out[:, 21:24] = dds[:, None] * phi
        return out

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """Smallest and largest x, y, z of the reference point along the path (m)."""
        return self.path.bounds()


@dataclass(frozen=True)
class Helix(SampledMotion):
    """The reference point on a helix about a vertical axis, rest to rest on one quintic profile.

    ``theta = phase + 2 pi turns s``, ``p = center + (r cos theta, r sin theta, rise s)`` with
    ``s`` the quintic of ``(t - start) / duration``; the orientation is held at ``rotation``.

    Parameters
    ----------
    center : (3,) array
        Point of the axis at the start height, m.
    radius, rise : float
        m (rise: height climbed, negative to descend).
    turns : float
        Turns about the axis.
    start, duration : float
        s.
    rotation : (3, 3) array
        The held orientation, base <- platform.
    phase : float
        Angle of the start point from +x, rad.
    """

    center: FloatArray
    radius: float
    rise: float
    turns: float
    start: float
    duration: float
    rotation: FloatArray
    phase: float = 0.0

    def sample(self, times: ArrayLike) -> FloatArray:
        times = np.asarray(times, dtype=float)
        s, ds, dds = quintic((times - self.start) / self.duration)
        ds, dds = ds / self.duration, dds / squared(self.duration)
        sweep = 2.0 * np.pi * self.turns
        theta, rate, angular = self.phase + sweep * s, sweep * ds, sweep * dds
        c, n = np.cos(theta), np.sin(theta)
        r = self.radius
        out = np.zeros((times.shape[0], PACKED_MOTION))
        out[:, 0:3] = np.asarray(self.center, dtype=float) + np.stack([r * c, r * n, self.rise * s], axis=-1)
        out[:, 3:12] = np.asarray(self.rotation, dtype=float).reshape(9)
        out[:, 12:15] = np.stack([-r * n * rate, r * c * rate, self.rise * ds], axis=-1)
        out[:, 18:21] = np.stack([-r * (c * squared(rate) + n * angular), r * (c * angular - n * squared(rate)),
                                  self.rise * dds], axis=-1)
        return out

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """A box holding the path (m): the axis +- radius, the heights swept."""
        centre = np.asarray(self.center, dtype=float)
        reach = np.array([self.radius, self.radius, 0.0])
        heights = np.array([0.0, 0.0, min(0.0, self.rise)]), np.array([0.0, 0.0, max(0.0, self.rise)])
        return centre - reach + heights[0], centre + reach + heights[1]
