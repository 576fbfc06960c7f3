"""Sliding-mode law of the paper (eqs. 15-21) on a chosen subset of the states.

With ``e = x - x_d`` on the controlled states the sliding variable is
``s = edot + Lambda e`` (eq. 15) and the requested generalised force is

    u = M_s (xdd_d - Lambda edot - K sat(s / Phi))                 (eq. 21)

with ``M_s`` the rows and columns of M of the controlled states and
``k_i = sum_j |M^-1|_ij Dbar_j + eta_i`` (eq. 19).  With all six states
controlled this is the fully actuated law (T = W^-1 u); with psi_b dropped it
is the reduced law whose u is the wrench W_s T must produce (eq. 32, where D
is left to the robustness term).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from taut.errors import ConfigError
from taut.jit import kernel
from taut.products import inverse, matrix_vector
from taut.typing import FloatArray, IntArray


@kernel("f1 f1 f1 f1 f1 f1 w1 w1")
def sliding_mode_into(error: FloatArray, error_rate: FloatArray, feedforward: FloatArray, lambda_: FloatArray,
                      gains: FloatArray, boundary_layer: FloatArray, acceleration: FloatArray,
                      sliding: FloatArray) -> None:
    """:func:`sliding_mode_acceleration` into ``acceleration`` and ``sliding`` (the kernel every law calls).

    Parameters
    ----------
    error : (m,) array
        ``e = x - x_d`` (m, rad).
    error_rate : (m,) array
        ``e'`` (m/s, rad/s).
    feedforward : (m,) array
        ``xdd_d`` (m/s^2, rad/s^2).
    lambda_ : (m,) array
        Lambda (1/s).
    gains : (m,) array
        K of eq. 19 (m/s^2, rad/s^2).
    boundary_layer : (m,) array
        Phi (m/s, rad/s).
    acceleration : (m,) array
        Overwritten with eq. 21's acceleration (m/s^2, rad/s^2).
    sliding : (m,) array
        Overwritten with s of eq. 15 (m/s, rad/s).
    """
    for i in range(error.shape[0]):
        s = error_rate[i] + lambda_[i] * error[i]
        sliding[i] = s
        acceleration[i] = feedforward[i] - lambda_[i] * error_rate[i] - gains[i] * min(max(s / boundary_layer[i], -1.0),
                                                                                   1.0)


def sliding_mode_acceleration(error: FloatArray, error_rate: FloatArray, feedforward: FloatArray, lambda_: FloatArray,
                              gains: FloatArray, boundary_layer: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The acceleration ``xdd_d - Lambda e' - K sat(s / Phi)`` of eq. 21 and the sliding variable
    ``s = e' + Lambda e`` of eq. 15, for any error ``e`` with rate ``e'`` and feed-forward acceleration.

    Parameters
    ----------
    error : ndarray
        ``e = x - x_d`` (m, rad).
    error_rate : ndarray
        ``e'`` (m/s, rad/s).
    feedforward : ndarray
        ``xdd_d`` (m/s^2, rad/s^2).
    lambda_ : ndarray
        Lambda, the diagonal of the sliding surface (1/s).
    gains : ndarray
        K, the switching gains (m/s^2, rad/s^2), eq. 19.
    boundary_layer : ndarray
        Phi, the boundary layer's width on s (m/s, rad/s).

    Returns
    -------
    (acceleration, sliding)
    """
    acceleration, sliding = np.empty(len(error)), np.empty(len(error))
    error, error_rate, feedforward, lambda_, gains, boundary_layer = (
        np.asarray(value, dtype=float) for value in (error, error_rate, feedforward, lambda_, gains, boundary_layer))
    sliding_mode_into(error, error_rate, feedforward, lambda_, gains, boundary_layer, acceleration, sliding)
    return acceleration, sliding


def switching_gains(mass_matrix: FloatArray, disturbance_bound: FloatArray, eta: FloatArray) -> FloatArray:
    """Gains ``k_i = sum_j |M^-1_ij| Dbar_j + eta_i`` of eq. 19 for all states.

    Parameters
    ----------
    mass_matrix : (n, n) array
        M (kg, kg m^2).
    disturbance_bound : (n,) array
        Dbar (N, N m).
    eta : (n,) array
        Reaching margins (m/s^2, rad/s^2).

    Returns
    -------
    (n,) array in m/s^2 and rad/s^2.
    """
    mass_matrix = np.asarray(mass_matrix, dtype=float)
    out = np.empty(mass_matrix.shape[0])
    switching_gains_into(mass_matrix, np.asarray(disturbance_bound, dtype=float), np.asarray(eta, dtype=float), out)
    return out


@kernel("f2 f1 f1 w1")
def switching_gains_into(mass_matrix: FloatArray, disturbance_bound: FloatArray, eta: FloatArray,
                         out: FloatArray) -> None:
    """:func:`switching_gains` into ``out`` (n,).

    ``M^-1`` is LAPACK's solve of ``M X = 1`` and the product BLAS's, as
    numpy's ``inv`` and ``@`` compute them.

    Parameters
    ----------
    mass_matrix, disturbance_bound, eta : arrays
        As :func:`switching_gains` takes them.
    out : (n,) array
        Overwritten (m/s^2 and rad/s^2).
    """
    n = mass_matrix.shape[0]
    gains = matrix_vector(np.abs(inverse(np.ascontiguousarray(mass_matrix))), np.ascontiguousarray(disturbance_bound))
    for i in range(n):
        out[i] = gains[i] + eta[i]


@dataclass(frozen=True)
class SlidingModeOutput:
    """What the law computed at one sample (all on the controlled states).

    Parameters
    ----------
    force : (m,) array
        Requested generalised force u (N, N m), eq. 21.
    sliding : (m,) array
        s of eq. 15 (m/s, rad/s).
    gains : (m,) array
        k of eq. 19 (m/s^2, rad/s^2).
    """

    force: FloatArray
    sliding: FloatArray
    gains: FloatArray


class SlidingModeLaw:
    """Eq. 21 on the states ``controlled`` (indices into the full state).

    Parameters
    ----------
    mass_matrix : (n, n) array
        Full M.
    controlled : sequence of int
        Indices of the controlled states (all for the full law; psi_b dropped
        for the reduced law, eq. 30).
    lambda_ : (n,) array
        Diagonal of Lambda, 1/s (entries of uncontrolled states are ignored).
    eta : (n,) array
        Reaching margins of eq. 19, m/s^2 and rad/s^2.
    boundary_layer : (n,) array
        Phi of eq. 20, m/s and rad/s (> 0).
    """

    def __init__(self, mass_matrix: ArrayLike, controlled: ArrayLike, lambda_: ArrayLike, eta: ArrayLike,
                 boundary_layer: ArrayLike) -> None:
        self.mass_matrix = np.asarray(mass_matrix, dtype=float)
        n = self.mass_matrix.shape[0]
        if self.mass_matrix.shape != (n, n):
            raise ConfigError(f"mass_matrix must be square, got shape {self.mass_matrix.shape}")
        self.controlled = np.asarray(controlled, dtype=int)
        distinct = np.unique(self.controlled).size == self.controlled.size
        if self.controlled.ndim != 1 or self.controlled.size == 0 or not distinct \
                or self.controlled.min() < 0 or self.controlled.max() >= n:
            raise ConfigError(f"controlled must be distinct state indices in [0, {n}), got {self.controlled.tolist()}")
        arrays = {}
        for name, value in (("lambda_", lambda_), ("eta", eta), ("boundary_layer", boundary_layer)):
            array = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
            if not np.all(np.isfinite(array)):
                raise ConfigError(f"{name} must be finite")
            arrays[name] = array
        if np.any(arrays["lambda_"] <= 0) or np.any(arrays["boundary_layer"] <= 0) or np.any(arrays["eta"] < 0):
            raise ConfigError("lambda_ and boundary_layer must be > 0 and eta >= 0")
        self.lambda_ = arrays["lambda_"]
        self.eta = arrays["eta"]
        self.boundary_layer = arrays["boundary_layer"]
        idx = self.controlled
        self._mass_s = self.mass_matrix[np.ix_(idx, idx)]
        # |M^-1| of eq. 19, rows of the controlled states (M is constant).
        self._abs_inverse_s = np.abs(np.linalg.inv(self.mass_matrix))[idx]
        self._settings = np.stack([self.lambda_, self.eta, self.boundary_layer])

    def evaluate(self, x: FloatArray, xdot: FloatArray, x_d: FloatArray, xdot_d: FloatArray,
                 xddot_d: FloatArray, disturbance_bound: FloatArray) -> SlidingModeOutput:
        """Requested generalised force of eq. 21 at one sample.

        Parameters
        ----------
        x, xdot : (n,) arrays
            Measured state (frame A).
        x_d, xdot_d, xddot_d : (n,) arrays
            Desired state and acceleration.
        disturbance_bound : (n,) array
            Dbar at this state (N, N m).
        """
        out = np.empty((3, self.controlled.size))
        sliding_mode_force(x, xdot, x_d, xdot_d, xddot_d, disturbance_bound, self.controlled, self._abs_inverse_s,
                           self._mass_s, self._settings, out)
        return SlidingModeOutput(force=out[0], sliding=out[1], gains=out[2])


@kernel("f1 f1 f1 f1 f1 f1 i1 f2 f2 f2 w2")
def sliding_mode_force(x: FloatArray, xdot: FloatArray, x_d: FloatArray, xdot_d: FloatArray, xddot_d: FloatArray,
                       disturbance_bound: FloatArray, controlled: IntArray, abs_inverse: FloatArray,
                       mass: FloatArray, settings: FloatArray, out: FloatArray) -> None:
    """Eqs. 15, 19 and 21 on the states ``controlled``: ``out`` (3, m) gets the force u (N, N m), s and k.

    Parameters
    ----------
    x, xdot, x_d, xdot_d, xddot_d : (n,) arrays
        Measured and desired state and the desired acceleration (frame A).
    disturbance_bound : (n,) array
        Dbar (N, N m).
    controlled : (m,) integer array
        Indices of the controlled states.
    abs_inverse : (m, n) array
        ``|M^-1|``, rows of the controlled states.
    mass : (m, m) array
        ``M_s``.
    settings : (3, n) array
        Lambda (1/s), eta (m/s^2, rad/s^2) and Phi (m/s, rad/s) of every state.
    out : (3, m) array
        Overwritten: rows u, s, k.
    """
    m, n = controlled.shape[0], x.shape[0]
    error, error_rate, feedforward = np.empty(m), np.empty(m), np.empty(m)
    lambda_, boundary_layer, acceleration = np.empty(m), np.empty(m), np.empty(m)
    for i in range(m):
        c = controlled[i]
        error[i], error_rate[i], feedforward[i] = x[c] - x_d[c], xdot[c] - xdot_d[c], xddot_d[c]
        lambda_[i], boundary_layer[i] = settings[0, c], settings[2, c]
        gain = 0.0
        for j in range(n):
            gain += abs_inverse[i, j] * disturbance_bound[j]
        out[2, i] = gain + settings[1, c]
    sliding_mode_into(error, error_rate, feedforward, lambda_, out[2], boundary_layer, acceleration, out[1])
    for i in range(m):
        force = 0.0
        for j in range(m):
            force += mass[i, j] * acceleration[j]
        out[0, i] = force
