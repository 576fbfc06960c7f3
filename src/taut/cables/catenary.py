"""The sagging cable: Irvine's elastic catenary, solved in the cable's vertical plane and compiled.

A cable of weight ``w`` per unstrained length (N/m), axial stiffness ``EA`` (N)
and unstrained length ``L0`` hangs from its anchor ``a`` to the platform end
``b``.  In the vertical plane of the two (:mod:`taut.cables.base`: ``X`` the
horizontal span, ``Z`` the rise of ``a`` above ``b``), let ``s`` be the
unstrained arc length from ``b`` and ``F_b = (H, V)`` the force the cable exerts
on the platform.  The piece ``[0, s]`` is in equilibrium under ``-F_b``, its
weight ``w s`` and the pull of the rest, so the tension vector at ``s`` is
``(H, V + w s)``, of magnitude ``T(s)``; with Hooke's law (strain ``T / EA``)
the cable's tangent gives ``dx/ds = (H / T)(1 + T / EA)``, ``dz/ds = ((V + w s) /
T)(1 + T / EA)``.  Integrated from ``b`` to ``a`` (Irvine 1981, *Cable
Structures*, eqs. 2.4-2.5, with the origin at the lower end):

    X = H L0 / EA + (H / w) [asinh((V + w L0) / H) - asinh(V / H)]
    Z = (V L0 + w L0^2 / 2) / EA + (T_a - T_b) / w,     T_b = |(H, V)|, T_a = |(H, V + w L0)|.

Both are written without cancellation so that ``w -> 0`` is the straight
elastic cable and ``EA -> inf`` the inextensible catenary: with ``p, q = (V + w
L0) / H, V / H`` and the divided difference ``g = (asinh p - asinh q) / (p - q)``
(evaluated as ``asinh(u) / u`` times a ratio of positive terms, ``u = (p - q)(p
+ q) / (p sqrt(1 + q^2) + q sqrt(1 + p^2))``, when ``p q > 0``),

    X = L0 (H / EA + g),       Z = L0 ((V + w L0 / 2) / EA + (2 V + w L0) / (T_a + T_b)).

The Jacobian ``F = d(X, Z)/d(H, V)`` is the cable's flexibility, symmetric
(``(X, Z)`` is the gradient of the complementary energy ``int (T + T^2 / 2EA) ds``):

    F_xx = L0 / EA + (L0 / H)(g - h),   F_xz = (L0 / H) k,   F_zz = L0 / EA + (L0 / H) h,

with ``h`` and ``k`` the divided differences of ``p / sqrt(1 + p^2)`` and ``1 /
sqrt(1 + p^2)``; and ``d(X, Z)/dL0 = (H, V_a)(1 / EA + 1 / T_a)``.

**Solves.**  Forces from a length and the state from a tension are Newton
iterations, compiled by :mod:`taut.jit` (:mod:`taut.cables.catenary_kernels`
says how they start, step and stop).

**Sag.**  The largest distance between the cable and its chord is where the
tangent is parallel to the chord, ``V + w s* = H Z / X``; the sag is the
distance of that point from the chord.  The least tension at ``b`` that keeps
the sag within a limit solves ``sag(T) = limit`` (the sag falls as the tension
grows), by scipy's vectorised secant in ``log T`` from the parabola's
``T = w X l / (8 limit)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from taut.cables.base import CableModel, per_cable, unit_vector
from taut.cables.catenary_kernels import (
    SLACK,
    SOLVED,
    catenary_energies,
    catenary_flexibilities,
    catenary_forces,
    catenary_sags,
    catenary_states,
)
from taut.errors import CableModelError
from taut.typing import FloatArray, IntArray

#: Relative tolerance of the sag-limit tension's secant (in log T).
SAG_LIMIT_RTOL = 1e-12


def _flat(*arrays: FloatArray) -> list[FloatArray]:
    shape = np.broadcast_shapes(*(np.shape(a) for a in arrays))
    return [np.ascontiguousarray(np.broadcast_to(a, shape), dtype=float).ravel() for a in arrays]


def _check(status: IntArray, what: str) -> None:
    bad = np.flatnonzero(status != SOLVED)
    if bad.size:
        kind = "is slack (a vertical cable longer than its span)" if status[bad[0]] == SLACK else \
            "has no equilibrium the Newton iteration found"
        raise CableModelError(f"{what}: {bad.size} cable(s) fail, the first (flat index {int(bad[0])}) {kind}")


@dataclass(frozen=True, init=False, eq=False)
class SaggingCable(CableModel):
    """A heavy elastic cable: Irvine's elastic catenary (module docstring).

    Parameters
    ----------
    weight_per_length : float
        ``w``, N per m of unstrained cable (> 0): its mass per length times ``|g|``.
    axial_stiffness : float or array_like
        ``EA``, N (> 0): one value, or one per cable (broadcast against the cables' axis).
    up : array_like
        Unit vector opposite to gravity, base frame (default ``(0, 0, 1)``).

    Raises
    ------
    CableModelError
        A non-positive or non-finite weight or stiffness, or a zero ``up``.
    """

    name: ClassVar[str] = "sagging"
    weight_per_length: float
    axial_stiffness: FloatArray

    def __init__(self, weight_per_length: float, axial_stiffness: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> None:
        weight = float(per_cable("weight_per_length", weight_per_length, (), positive=True))
        stiffness = per_cable("axial_stiffness", axial_stiffness, np.shape(axial_stiffness), positive=True)
        stiffness.setflags(write=False)
        object.__setattr__(self, "weight_per_length", weight)
        object.__setattr__(self, "axial_stiffness", stiffness)
        object.__setattr__(self, "up", unit_vector("up", up))

    def _forces_from_length(self, X: FloatArray, Z: FloatArray, length: FloatArray) -> tuple[FloatArray, FloatArray]:
        shape = np.broadcast_shapes(X.shape, length.shape, self.axial_stiffness.shape)
        x, z, l0, w, ea = _flat(X, Z, length, np.full(shape, self.weight_per_length), self.axial_stiffness)
        H, V, status = np.empty_like(x), np.empty_like(x), np.empty(x.shape, dtype=np.int64)
        catenary_forces(x, z, l0, w, ea, H, V, status)
        _check(status, "end forces")
        return H.reshape(shape), V.reshape(shape)

    def _state_from_tension(self, X: FloatArray, Z: FloatArray,
                            tension: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        shape = np.broadcast_shapes(X.shape, tension.shape, self.axial_stiffness.shape)
        x, z, t, w, ea = _flat(X, Z, tension, np.full(shape, self.weight_per_length), self.axial_stiffness)
        H, V, length = np.empty_like(x), np.empty_like(x), np.empty_like(x)
        status = np.empty(x.shape, dtype=np.int64)
        catenary_states(x, z, t, w, ea, H, V, length, status)
        _check(status, "tension at b")
        return H.reshape(shape), V.reshape(shape), length.reshape(shape)

    def _plane_stiffness(self, X: FloatArray, Z: FloatArray, H: FloatArray, V: FloatArray,
                         length: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The inverse of the flexibility; a vertical cable (``X = 0``) resists along ``up`` with ``1 / F_zz`` and
        sideways with its mean tension over its length (the base's lateral term)."""
        shape = np.broadcast_shapes(H.shape, length.shape, self.axial_stiffness.shape)
        h, v, l0, w, ea = _flat(H, V, length, np.full(shape, self.weight_per_length), self.axial_stiffness)
        fxx, fxz, fzz = (np.empty_like(h) for _ in range(3))
        catenary_flexibilities(h, v, l0, w, ea, fxx, fxz, fzz)
        fxx, fxz, fzz = (f.reshape(shape) for f in (fxx, fxz, fzz))
        vertical = X == 0.0
        det = np.where(vertical, 1.0, fxx * fzz - fxz * fxz)
        lateral = np.hypot(H, V + 0.5 * self.weight_per_length * length) / np.abs(np.where(vertical, Z, 1.0))
        return (np.where(vertical, lateral, fzz / det), np.where(vertical, 0.0, -fxz / det),
                np.where(vertical, 1.0 / fzz, fxx / det))

    def _plane_energy(self, X: FloatArray, Z: FloatArray, H: FloatArray, V: FloatArray,
                      length: FloatArray) -> FloatArray:
        shape = np.broadcast_shapes(X.shape, H.shape, length.shape, self.axial_stiffness.shape)
        x, z, h, v, l0, w, ea = _flat(X, Z, H, V, length, np.full(shape, self.weight_per_length),
                                      self.axial_stiffness)
        energy = np.empty_like(h)
        catenary_energies(x, z, h, v, l0, w, ea, energy)
        return energy.reshape(shape)

    def sag(self, a: ArrayLike, b: ArrayLike, tension_at_b: ArrayLike) -> FloatArray:
        """The largest distance between the cable and its chord when its tension at ``b`` is ``tension_at_b``.

        Parameters
        ----------
        a, b : array_like
            ``(..., 3)`` anchor and platform end, m (base frame).
        tension_at_b : array_like
            ``(...)`` N (> 0).

        Returns
        -------
        ndarray
            ``(...)`` m, >= 0 (below the chord).

        Raises
        ------
        CableModelError
            Bad input, or no equilibrium found.
        """
        _, _, X, Z, _, _ = self._plane(a, b)
        tension = self._tension(tension_at_b, X.shape)
        H, V, length = self._state_from_tension(X, Z, tension)
        return self._sag(X, Z, H, V, length)

    def _sag(self, X: FloatArray, Z: FloatArray, H: FloatArray, V: FloatArray, length: FloatArray) -> FloatArray:
        shape = np.broadcast_shapes(X.shape, H.shape, self.axial_stiffness.shape)
        x, z, h, v, l0, w, ea = _flat(X, Z, H, V, length, np.full(shape, self.weight_per_length),
                                      self.axial_stiffness)
        sag = np.empty_like(h)
        catenary_sags(x, z, h, v, l0, w, ea, sag)
        return sag.reshape(shape)

    def minimum_tension(self, a: ArrayLike, b: ArrayLike, sag_limit: ArrayLike) -> FloatArray:
        """The least tension at ``b`` that keeps the sag within ``sag_limit``: a pose-dependent ``t_min``.

        Solves ``sag(T) = sag_limit`` (module docstring) for every cable at once.

        Parameters
        ----------
        a, b : array_like
            ``(..., 3)`` anchor and platform end, m (base frame).
        sag_limit : array_like
            ``(...)`` m (> 0).

        Returns
        -------
        ndarray
            ``(...)`` N; 0 for a vertical cable (it does not sag).

        Raises
        ------
        CableModelError
            Bad input, or a secant that did not converge.
        """
        from scipy.optimize import newton

        _, _, X, Z, _, _ = self._plane(a, b)
        limit = per_cable("sag_limit", sag_limit, X.shape, positive=True)
        vertical = (X == 0.0).ravel()
        reach, rise, bound = (np.broadcast_to(v, X.shape).ravel() for v in (np.where(X == 0.0, 1.0, X), Z, limit))
        guess = np.log(self.weight_per_length * reach * np.hypot(reach, rise) / (8.0 * bound))

        def excess(log_tension: FloatArray) -> FloatArray:
            H, V, length = self._state_from_tension(reach, rise, np.exp(log_tension))
            return np.log(self._sag(reach, rise, H, V, length)) - np.log(bound)

        if guess.size == 1:   # scipy's scalar secant
            root, info = newton(lambda u: float(excess(np.array([u]))[0]), float(guess[0]), tol=SAG_LIMIT_RTOL,
                                maxiter=50, full_output=True)
            roots, converged = np.array([root]), np.array([info.converged])
        else:
            roots, converged, _ = newton(excess, guess, tol=SAG_LIMIT_RTOL, maxiter=50, full_output=True)
        if not np.all(converged | vertical):
            raise CableModelError(f"sag_limit: the secant for the least tension did not converge for "
                                  f"{int(np.count_nonzero(~(converged | vertical)))} cable(s)")
        return np.where(vertical, 0.0, np.exp(roots)).reshape(X.shape)
