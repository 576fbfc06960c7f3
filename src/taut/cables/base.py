"""What every cable model offers, computed once from each model's equations in the cable's vertical plane.

A cable runs from its **anchor** ``a`` (the exit point on the frame) to its
**platform end** ``b``; both are points in base-frame coordinates (m).  A
model knows nothing of the robot beyond these two points.  Every method is
vectorised: ``a`` and ``b`` are ``(..., 3)`` arrays and the scalars per cable
(a tension, an unstrained length) ``(...)`` arrays, all broadcast together, so
one call serves every cable of every pose.

The tension ``tension_at_b`` (N) is the magnitude of the force the cable
exerts on the platform at ``b``, the quantity the allocation distributes.  The
**unstrained length** ``L0`` (m) is the length of the cable's free span
without load, the quantity a winch sets.

**The cable's plane.**  With ``up`` the unit vector opposite to gravity and
the span ``d = a - b``, the cable lies in the vertical plane through ``a`` and
``b`` (a straight cable trivially, a sagging one because its load is vertical):
``Z = d . up`` is the rise of ``a`` above ``b``, ``X = |d - Z up|`` the
horizontal span and ``e_h = (d - Z up) / X`` the horizontal direction from
``b`` towards ``a``.  A model solves its equations for the force on the
platform, ``f_b = H e_h + V up`` (``H >= 0`` the horizontal component, constant
along the cable, ``V`` the vertical one at ``b``); the force on the anchor is
``f_a = -f_b - w L0 up`` (the cable's weight ``w L0``, N; zero for a weightless
cable), so that the cable is in equilibrium.

**End stiffness.**  Moving ``b`` by ``db`` with ``a`` and ``L0`` fixed changes
``f_b`` by ``-K_c db`` with

    K_c = [e_h up] k [e_h up]^T + (H / X) e_n e_n^T,      e_n = up x e_h,

where ``k`` (2x2, N/m) is the model's in-plane stiffness ``d(H, V)/d(X, Z)``
and ``H / X`` the stiffness against turning the plane about the vertical
through ``a`` (the out-of-plane motion of ``b`` turns ``e_h`` by ``db_n / X``
and keeps ``H``).  For a straight cable ``k`` and ``H / X = T / l`` give the
familiar ``K_c = (EA / L0) u u^T + (T / l)(1 - u u^T)`` (elastic plus geometric).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from taut.errors import CableModelError
from taut.typing import FloatArray

#: A span shorter than this (m) has no direction.
MIN_SPAN = 1e-9

#: A horizontal span below this fraction of the chord counts as a vertical cable.
VERTICAL_RTOL = 1e-12


def end_points(a: ArrayLike, b: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Anchor and platform end broadcast together, with the span ``d = a - b`` and its length.

    Parameters
    ----------
    a, b : array_like
        ``(..., 3)`` anchor and platform end, m (base frame).

    Returns
    -------
    a, b, span : ndarray
        ``(..., 3)`` each, m.
    chord : ndarray
        ``(...)`` ``|a - b|``, m.

    Raises
    ------
    CableModelError
        Naming ``a``/``b``: not numeric, not 3-vectors, NaN/inf, or a span shorter than ``MIN_SPAN``.
    """
    try:
        a_array, b_array = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    except (TypeError, ValueError):
        raise CableModelError(f"a and b must be (..., 3) arrays of points in m that broadcast together, got shapes "
                              f"{np.shape(a)} and {np.shape(b)}") from None
    if a_array.shape[-1:] != (3,):
        raise CableModelError(f"a and b must be (..., 3) points in m, got shape {a_array.shape}")
    for name, value in (("a", a_array), ("b", b_array)):
        if not np.all(np.isfinite(value)):
            raise CableModelError(f"{name} contains NaN or inf")
    span = a_array - b_array
    chord = np.linalg.norm(span, axis=-1)
    if np.any(chord < MIN_SPAN):
        where = tuple(int(k) for k in np.unravel_index(int(np.argmin(chord)), chord.shape))
        raise CableModelError(f"a and b coincide (span {float(np.min(chord)):.3g} m at index {where}): the cable has "
                              "no direction")
    return a_array, b_array, span, chord


def per_cable(name: str, value: ArrayLike, shape: tuple[int, ...], *, positive: bool = False) -> FloatArray:
    """A finite, non-negative (``positive``: > 0) value per cable broadcast to ``shape``.

    Parameters
    ----------
    name : str
        The argument's name, for messages.
    value : array_like
        A scalar or an array that broadcasts to ``shape``.
    shape : tuple of int
        The shape of the cables' axes.
    positive : bool
        Refuse zero too.

    Returns
    -------
    ndarray

    Raises
    ------
    CableModelError
        Naming ``name``.
    """
    try:
        array = np.broadcast_to(np.asarray(value, dtype=float), shape)
    except (TypeError, ValueError):
        raise CableModelError(f"{name} must be a number or an array that broadcasts to {shape}, got shape "
                              f"{np.shape(value)}") from None
    if not np.all(np.isfinite(array)):
        raise CableModelError(f"{name} contains NaN or inf")
    bad = array <= 0.0 if positive else array < 0.0
    if np.any(bad):
        raise CableModelError(f"{name} must be {'>' if positive else '>='} 0, got {float(array[bad].flat[0])}")
    return np.array(array)


def unit_vector(name: str, value: ArrayLike) -> FloatArray:
    """A finite non-zero 3-vector, normalised.

    Parameters
    ----------
    name : str
        The argument's name, for messages.
    value : array_like
        (3,).

    Returns
    -------
    ndarray
        (3,), read-only.

    Raises
    ------
    CableModelError
        Naming ``name``.
    """
    try:
        vector = np.asarray(value, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise CableModelError(f"{name} must be a 3-vector, got {value!r}") from None
    norm = float(np.linalg.norm(vector))
    if not np.isfinite(norm) or norm == 0.0:
        raise CableModelError(f"{name} must be a finite non-zero 3-vector, got {vector.tolist()}")
    result = vector / norm
    result.setflags(write=False)
    return result


#: ``(a, b, X, Z, e_h, chord)`` of :meth:`CableModel._plane`.
_Plane = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]


class CableModel:
    """Base of the cable models (:class:`~taut.cables.IdealCable`, :class:`~taut.cables.ElasticCable`,
    :class:`~taut.cables.SaggingCable`): end points in, forces, lengths, stiffnesses and energies out.

    The public methods are written once, here, in terms of four equations each model states in the cable's
    vertical plane (module docstring): ``_forces_from_length`` (``(H, V)`` from ``(X, Z, L0)``),
    ``_state_from_tension`` (``(H, V, L0)`` from ``(X, Z, T_b)``), ``_plane_stiffness`` (``k``) and
    ``_plane_energy``.
    """

    #: ``"ideal"``, ``"elastic"`` or ``"sagging"``.
    name: ClassVar[str] = ""

    #: Unit vector opposite to gravity, base frame.
    up: FloatArray = np.array([0.0, 0.0, 1.0])

    #: Weight per unstrained length, N/m (zero: weightless).
    weight_per_length: float = 0.0

    # ---------------------------------------------------------------- geometry of the plane
    def _plane(self, a: ArrayLike, b: ArrayLike) -> _Plane:
        """``(a, b, X, Z, e_h, chord)`` of broadcast end points (module docstring)."""
        a_array, b_array, span, chord = end_points(a, b)
        rise = span @ self.up
        horizontal = span - rise[..., None] * self.up
        reach = np.linalg.norm(horizontal, axis=-1)
        vertical = reach <= VERTICAL_RTOL * chord
        # a vertical cable has no plane of its own: any horizontal direction serves (its H is zero)
        spare = np.cross(self.up, [1.0, 0.0, 0.0] if abs(self.up[0]) < 0.9 else [0.0, 1.0, 0.0])
        spare /= np.linalg.norm(spare)
        e_h = np.where(vertical[..., None], spare, horizontal / np.where(vertical, 1.0, reach)[..., None])
        return a_array, b_array, np.where(vertical, 0.0, reach), rise, e_h, chord

    def _force(self, e_h: FloatArray, H: FloatArray, V: FloatArray) -> FloatArray:
        return H[..., None] * e_h + V[..., None] * self.up

    # ---------------------------------------------------------------- each model's equations
    def _forces_from_length(self, X: FloatArray, Z: FloatArray, length: FloatArray) -> tuple[FloatArray, FloatArray]:
        raise NotImplementedError

    def _state_from_tension(self, X: FloatArray, Z: FloatArray,
                            tension: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        raise NotImplementedError

    def _plane_stiffness(self, X: FloatArray, Z: FloatArray, H: FloatArray, V: FloatArray,
                         length: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        raise NotImplementedError

    def _plane_energy(self, X: FloatArray, Z: FloatArray, H: FloatArray, V: FloatArray,
                      length: FloatArray) -> FloatArray:
        raise NotImplementedError

    def _tension(self, tension_at_b: ArrayLike, shape: tuple[int, ...]) -> FloatArray:
        return per_cable("tension_at_b", tension_at_b, shape, positive=self.weight_per_length > 0.0)

    def _at_length(self, a: ArrayLike, b: ArrayLike,
                   unstrained_length: ArrayLike) -> tuple[_Plane, FloatArray, FloatArray, FloatArray]:
        """The plane of ``a, b`` (:meth:`_plane`), the checked ``L0`` and ``(H, V)`` at ``b`` for it."""
        plane = self._plane(a, b)
        length = per_cable("unstrained_length", unstrained_length, plane[2].shape, positive=True)
        return (plane, length, *self._forces_from_length(plane[2], plane[3], length))

    # ---------------------------------------------------------------- the public methods
    def direction(self, a: ArrayLike, b: ArrayLike, tension_at_b: ArrayLike) -> FloatArray:
        """Unit vector of the force on the platform at ``b`` when its magnitude is ``tension_at_b``.

        A straight cable pulls along the chord whatever its tension; a sagging
        cable leaves ``b`` below the chord, the more so the lower its tension.

        Parameters
        ----------
        a, b : array_like
            ``(..., 3)`` anchor and platform end, m (base frame).
        tension_at_b : array_like
            ``(...)`` N.

        Returns
        -------
        ndarray
            ``(..., 3)``, base frame.

        Raises
        ------
        CableModelError
            Bad end points or tensions, or no equilibrium found.
        """
        _, _, X, Z, e_h, _ = self._plane(a, b)
        H, V, _ = self._state_from_tension(X, Z, self._tension(tension_at_b, X.shape))
        force = self._force(e_h, H, V)
        return force / np.linalg.norm(force, axis=-1)[..., None]

    def unstrained_length(self, a: ArrayLike, b: ArrayLike, tension_at_b: ArrayLike) -> FloatArray:
        """The unstrained length ``L0`` that gives the tension ``tension_at_b`` at ``b`` between ``a`` and ``b``.

        Parameters
        ----------
        a, b, tension_at_b
            As for :meth:`direction`.

        Returns
        -------
        ndarray
            ``(...)`` m.

        Raises
        ------
        CableModelError
            Bad end points or tensions, or no equilibrium found.
        """
        _, _, X, Z, _, _ = self._plane(a, b)
        return self._state_from_tension(X, Z, self._tension(tension_at_b, X.shape))[2]

    def end_forces(self, a: ArrayLike, b: ArrayLike, unstrained_length: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The forces the cable of unstrained length ``L0`` exerts on the platform at ``b`` and on its anchor ``a``.

        Parameters
        ----------
        a, b : array_like
            ``(..., 3)`` anchor and platform end, m (base frame).
        unstrained_length : array_like
            ``(...)`` ``L0``, m (> 0).

        Returns
        -------
        force_on_b, force_on_a : ndarray
            ``(..., 3)`` each, N, base frame; ``force_on_a = -force_on_b - w L0 up``.

        Raises
        ------
        CableModelError
            Bad input, a model whose tension is no function of its length (ideal), or no equilibrium found.
        """
        (_, _, _, _, e_h, _), length, H, V = self._at_length(a, b, unstrained_length)
        on_b = self._force(e_h, H, V)
        return on_b, -on_b - (self.weight_per_length * length)[..., None] * self.up

    def end_stiffness(self, a: ArrayLike, b: ArrayLike, unstrained_length: ArrayLike) -> FloatArray:
        """``K_c = -d(force on b)/db`` with ``a`` and ``L0`` fixed (module docstring), N/m, base frame.

        Parameters
        ----------
        a, b, unstrained_length
            As for :meth:`end_forces`.

        Returns
        -------
        ndarray
            ``(..., 3, 3)``, symmetric.

        Raises
        ------
        CableModelError
            As :meth:`end_forces`.
        """
        (_, _, X, Z, e_h, chord), length, H, V = self._at_length(a, b, unstrained_length)
        kxx, kxz, kzz = self._plane_stiffness(X, Z, H, V, length)
        # the plane turns about the vertical through a; a vertical cable's lateral stiffness is its mean
        # tension over its length (exact without weight)
        vertical = X == 0.0
        mean_tension = np.hypot(H, V + 0.5 * self.weight_per_length * length)
        lateral = np.where(vertical, mean_tension / chord, H / np.where(vertical, 1.0, X))
        e_n = np.cross(self.up, e_h)
        up = np.broadcast_to(self.up, e_h.shape)
        outer = lambda u, v: u[..., :, None] * v[..., None, :]
        return (kxx[..., None, None] * outer(e_h, e_h) + kxz[..., None, None] * (outer(e_h, up) + outer(up, e_h))
                + kzz[..., None, None] * outer(up, up) + lateral[..., None, None] * outer(e_n, e_n))

    def potential_energy(self, a: ArrayLike, b: ArrayLike, unstrained_length: ArrayLike) -> FloatArray:
        """Strain energy plus the cable's own gravitational energy (height measured along ``up`` from the
        base frame's origin), J: its gradient in ``b`` is minus the force on ``b``.

        Parameters
        ----------
        a, b, unstrained_length
            As for :meth:`end_forces`.

        Returns
        -------
        ndarray
            ``(...)`` J.

        Raises
        ------
        CableModelError
            As :meth:`end_forces`.
        """
        (_, b_array, X, Z, _, _), length, H, V = self._at_length(a, b, unstrained_length)
        return self._plane_energy(X, Z, H, V, length) + self.weight_per_length * length * (b_array @ self.up)
