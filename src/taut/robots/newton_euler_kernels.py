"""The compiled kernels of the platform's Newton-Euler dynamics (:mod:`taut.robots.spatial_dynamics`).

The spatial inertia about the reference point ``P``, the bias wrench ``b``,
the forward solve (accelerations from the cable wrench, through the Schur
complement of ``m 1``) and the inverse one (the wrench an acceleration needs);
the equations and frames are :mod:`taut.robots.spatial_dynamics`'s docstring
and docs/spatial.md ("Dynamics").  All go through :mod:`taut.jit`, so the
closed loop's compiled tick (:mod:`taut.sim.plant_kernels`) calls them too.
"""

from __future__ import annotations

import numpy as np

from taut.jit import inner, kernel
from taut.products import matrix_product, matrix_vector


@kernel("f1 f1")
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors (componentwise: at this size numpy's cross costs far more than the arithmetic).

    Parameters
    ----------
    a, b : ndarray
        (3,) each.

    Returns
    -------
    ndarray
    """
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


# The kernels below work on 3-vectors held as triples of floats (no array is made per product); each helper
# computes what its array form computes, term by term in the same order.
@inner
def _cross(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
    """``a x b`` of two triples."""
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


@inner
def _times(matrix: np.ndarray, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """``matrix @ v`` for a 3x3 matrix (loops: BLAS costs more than the product at this size)."""
    return (matrix[0, 0] * v[0] + matrix[0, 1] * v[1] + matrix[0, 2] * v[2],
            matrix[1, 0] * v[0] + matrix[1, 1] * v[1] + matrix[1, 2] * v[2],
            matrix[2, 0] * v[0] + matrix[2, 1] * v[1] + matrix[2, 2] * v[2])


@inner
def _times_transposed(matrix: np.ndarray, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """``matrix.T @ v`` for a 3x3 matrix."""
    return (matrix[0, 0] * v[0] + matrix[1, 0] * v[1] + matrix[2, 0] * v[2],
            matrix[0, 1] * v[0] + matrix[1, 1] * v[1] + matrix[2, 1] * v[2],
            matrix[0, 2] * v[0] + matrix[1, 2] * v[1] + matrix[2, 2] * v[2])


@inner
def _inertia_times(rotation: np.ndarray, inertia: np.ndarray,
                   v: tuple[float, float, float]) -> tuple[float, float, float]:
    """``R I R^T v``: a platform-axes inertia (or its inverse) applied to a base-frame vector."""
    return _times(rotation, _times(inertia, _times_transposed(rotation, v)))


@inner
def _triple(vector: np.ndarray, start: int = 0) -> tuple[float, float, float]:
    """``vector[start:start + 3]`` as a triple."""
    return vector[start], vector[start + 1], vector[start + 2]


@kernel("f1 f2 f1 f f1 f2 f1 f1 f1 f1")
def _bias(position: np.ndarray, rotation: np.ndarray, twist: np.ndarray, mass: float, center_of_mass: np.ndarray,
          inertia: np.ndarray, gravity: np.ndarray, base_acceleration: np.ndarray, base_angular_velocity: np.ndarray,
          base_angular_acceleration: np.ndarray) -> tuple[tuple[float, float, float], tuple[float, float, float],
                                                          tuple[float, float, float]]:
    """``(zeta - g_base, the moment rows of b, r)``: :func:`bias_wrench` as triples, with ``r = R c``."""
    r = _times(rotation, _triple(center_of_mass))
    v, omega = _triple(twist), _triple(twist, 3)
    big_omega, big_alpha, a_base = _triple(base_angular_velocity), _triple(base_angular_acceleration), \
        _triple(base_acceleration)
    r_g = (position[0] + r[0], position[1] + r[1], position[2] + r[2])
    inner_rate = _cross(omega, r)
    centripetal = _cross(omega, inner_rate)
    coriolis = _cross(big_omega, (v[0] + inner_rate[0], v[1] + inner_rate[1], v[2] + inner_rate[2]))
    euler = _cross(big_alpha, r_g)
    transport = _cross(big_omega, _cross(big_omega, r_g))
    specific = (centripetal[0] + a_base[0] + 2.0 * coriolis[0] + euler[0] + transport[0] - gravity[0],
                centripetal[1] + a_base[1] + 2.0 * coriolis[1] + euler[1] + transport[1] - gravity[1],
                centripetal[2] + a_base[2] + 2.0 * coriolis[2] + euler[2] + transport[2] - gravity[2])
    omega_abs = (big_omega[0] + omega[0], big_omega[1] + omega[1], big_omega[2] + omega[2])
    relative = _cross(big_omega, omega)
    frame = _inertia_times(rotation, inertia, (big_alpha[0] + relative[0], big_alpha[1] + relative[1],
                                               big_alpha[2] + relative[2]))
    gyroscopic = _cross(omega_abs, _inertia_times(rotation, inertia, omega_abs))
    lever = _cross(r, specific)
    moment = (mass * lever[0] + frame[0] + gyroscopic[0], mass * lever[1] + frame[1] + gyroscopic[1],
              mass * lever[2] + frame[2] + gyroscopic[2])
    return specific, moment, r


@kernel("f2 f f1 f2 w2")
def spatial_inertia(rotation: np.ndarray, mass: float, center_of_mass: np.ndarray, inertia: np.ndarray,
                    out: np.ndarray) -> None:
    """``M(R)`` (module docstring) into ``out`` (6, 6): kg, kg m, kg m^2, base coordinates about ``P``.

    Parameters
    ----------
    rotation, mass, center_of_mass, inertia
        As for :func:`bias_wrench`.
    out : (6, 6) array
        Overwritten.
    """
    R = np.ascontiguousarray(rotation)
    # the products by BLAS, as numpy's @: the same sums, to the bit
    r = matrix_vector(R, np.ascontiguousarray(center_of_mass))
    cross = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    rotated = matrix_product(matrix_product(R, np.ascontiguousarray(inertia)), np.ascontiguousarray(R.T))
    steiner = matrix_product(mass * cross, cross)
    for i in range(3):
        for j in range(3):
            out[i, j] = mass * (1.0 if i == j else 0.0)
            out[i, 3 + j] = -mass * cross[i, j]
            out[3 + i, j] = mass * cross[i, j]
            out[3 + i, 3 + j] = rotated[i, j] - steiner[i, j]


@kernel("f1 f2 f1 f f1 f2 f1 f1 f1 f1 w1")
def bias_wrench(position: np.ndarray, rotation: np.ndarray, twist: np.ndarray, mass: float,
                center_of_mass: np.ndarray, inertia: np.ndarray, gravity: np.ndarray, base_acceleration: np.ndarray,
                base_angular_velocity: np.ndarray, base_angular_acceleration: np.ndarray,
                bias: np.ndarray) -> None:
    """``b(p, R, xi)`` of the module docstring into ``bias`` (6,): N, N m about ``P``, base coordinates.

    Parameters
    ----------
    position : (3,) array
        ``p``, m.
    rotation : (3, 3) array
        ``R``, base <- platform.
    twist : (6,) array
        ``(v, omega)``, m/s and rad/s.
    mass : float
        kg.
    center_of_mass : (3,) array
        ``c``, platform frame, m.
    inertia : (3, 3) array
        ``I_G``, platform axes, kg m^2.
    gravity : (3,) array
        ``g_base``, m/s^2.
    base_acceleration, base_angular_velocity, base_angular_acceleration : (3,) arrays
        ``a_base``, ``Omega``, ``Omega'`` (zeros on a fixed base).
    bias : (6,) array
        Overwritten.
    """
    specific, moment, _ = _bias(position, rotation, twist, mass, center_of_mass, inertia, gravity, base_acceleration,
                                base_angular_velocity, base_angular_acceleration)
    for k in range(3):
        bias[k] = mass * specific[k]
        bias[3 + k] = moment[k]


@kernel("f1 f2 f1 f1 f f1 f2 f2 f1 f1 f1 f1 w1")
def forward_dynamics(position: np.ndarray, rotation: np.ndarray, twist: np.ndarray, wrench: np.ndarray,
                     mass: float, center_of_mass: np.ndarray, inertia: np.ndarray, inertia_inverse: np.ndarray,
                     gravity: np.ndarray, base_acceleration: np.ndarray, base_angular_velocity: np.ndarray,
                     base_angular_acceleration: np.ndarray, acceleration: np.ndarray) -> None:
    """``(a, alpha) = M^-1 (W T - b)`` into ``acceleration`` (6,): m/s^2 of ``P`` and rad/s^2, base coordinates.

    Parameters
    ----------
    position, rotation, twist, mass, center_of_mass, inertia, gravity
        As for :func:`bias_wrench`.
    base_acceleration, base_angular_velocity, base_angular_acceleration
        As for :func:`bias_wrench`.
    wrench : (6,) array
        The cable wrench ``W T``, N and N m about ``P``.
    inertia_inverse : (3, 3) array
        ``I_G^-1``, platform axes.
    acceleration : (6,) array
        Overwritten.
    """
    specific, bias_moment, r = _bias(position, rotation, twist, mass, center_of_mass, inertia, gravity,
                                     base_acceleration, base_angular_velocity, base_angular_acceleration)
    force = (wrench[0] - mass * specific[0], wrench[1] - mass * specific[1], wrench[2] - mass * specific[2])
    lever = _cross(r, force)
    alpha = _inertia_times(rotation, inertia_inverse, (wrench[3] - bias_moment[0] - lever[0],
                                                       wrench[4] - bias_moment[1] - lever[1],
                                                       wrench[5] - bias_moment[2] - lever[2]))
    turning = _cross(r, alpha)
    for k in range(3):
        acceleration[k] = force[k] / mass + turning[k]
        acceleration[3 + k] = alpha[k]


@kernel("f1 f2 f1 f1 f f1 f2 f1 f1 f1 f1 w1")
def inverse_dynamics(position: np.ndarray, rotation: np.ndarray, twist: np.ndarray, acceleration: np.ndarray,
                     mass: float, center_of_mass: np.ndarray, inertia: np.ndarray, gravity: np.ndarray,
                     base_acceleration: np.ndarray, base_angular_velocity: np.ndarray,
                     base_angular_acceleration: np.ndarray, wrench: np.ndarray) -> None:
    """``W T = M (a, alpha) + b`` into ``wrench`` (6,): the cable wrench that gives ``acceleration``.

    Parameters
    ----------
    acceleration : (6,) array
        ``(a, alpha)``, m/s^2 of ``P`` and rad/s^2.
    position, rotation, twist, mass, center_of_mass, inertia, gravity
        As for :func:`bias_wrench`.
    base_acceleration, base_angular_velocity, base_angular_acceleration
        As for :func:`bias_wrench`.
    wrench : (6,) array
        Overwritten: N and N m about ``P``, base coordinates.
    """
    specific, bias_moment, r = _bias(position, rotation, twist, mass, center_of_mass, inertia, gravity,
                                     base_acceleration, base_angular_velocity, base_angular_acceleration)
    alpha = _triple(acceleration, 3)
    turning = _cross(r, alpha)
    linear = (acceleration[0] - turning[0], acceleration[1] - turning[1], acceleration[2] - turning[2])
    lever = _cross(r, linear)
    rotational = _inertia_times(rotation, inertia, alpha)
    for k in range(3):
        wrench[k] = mass * specific[k] + mass * linear[k]
        wrench[3 + k] = bias_moment[k] + (mass * lever[k] + rotational[k])
