"""The compiled solves of Irvine's elastic catenary (:mod:`taut.cables.catenary`, whose docstring has the equations).

Forces from a length (``(H, V)`` given ``L0``, :func:`solve_forces`) is
Newton's iteration on ``(X, Z)`` with the Jacobian ``F``, halving a step until
it keeps ``H > 0`` and reduces the residual; it stops when the residual is
below ``RESIDUAL_RTOL (|X| + |Z| + L0)`` (m).  The first guess is the straight
elastic cable, or for a slack one Peyrot and Goulois's ``H = w X / (2
lambda)``, ``lambda = sqrt(3 ((L0^2 - Z^2) / X^2 - 1))`` (1979).  The state
from a tension (:func:`solve_state`) is Newton's iteration on ``L0`` for
``T_b(L0) = T`` inside the bracket of the lengths tried, each ``L0`` solved for
``(H, V)`` from the last.  A cable that is vertical (``X = 0``) is solved in
closed form.  They loop over cables in :func:`catenary_forces` and
:func:`catenary_states`; the flexibilities, energies and sags loop likewise.
Every kernel goes through :mod:`taut.jit`.
"""

from __future__ import annotations

import math

import numpy as np

from taut.jit import kernel

#: Outcome codes of the compiled solves.
SOLVED, NOT_CONVERGED, SLACK = 0, 1, 2

#: Newton stops when the residual of (X, Z) is below this fraction of |X| + |Z| + L0.
RESIDUAL_RTOL = 1e-14

#: Newton iterations before a solve gives up.
MAX_ITERATIONS = 100

#: Peyrot and Goulois's lambda for a cable that is not slack.
TAUT_LAMBDA = 0.2

#: The state from a tension stops when the tension at b is this close, relative, to the one asked.
TENSION_RTOL = 1e-13

#: The spacing of doubles near 1.
EPSILON = 2.220446049250313e-16


@kernel("f f")
def _asinh_slope(p: float, q: float) -> float:
    """``(asinh p - asinh q) / (p - q)`` without cancellation (its limit ``1 / sqrt(1 + p^2)`` at ``p = q``)."""
    if p * q > 0.0:
        rp = math.sqrt(1.0 + p * p)
        rq = math.sqrt(1.0 + q * q)
        ratio = (p + q) / (p * rq + q * rp)
        u = (p - q) * ratio
        if u == 0.0:
            return ratio
        return math.asinh(u) / u * ratio
    if p == q:
        return 1.0
    return (math.asinh(p) - math.asinh(q)) / (p - q)


@kernel("f f")
def _sine_slope(p: float, q: float) -> float:
    """Divided difference of ``p / sqrt(1 + p^2)`` without cancellation."""
    rp = math.sqrt(1.0 + p * p)
    rq = math.sqrt(1.0 + q * q)
    if p * q > 0.0:
        return (p + q) / ((p * rq + q * rp) * rp * rq)
    if p == q:
        return 1.0
    return (p / rp - q / rq) / (p - q)


@kernel("f f")
def _cosine_slope(p: float, q: float) -> float:
    """Divided difference of ``1 / sqrt(1 + p^2)``."""
    rp = math.sqrt(1.0 + p * p)
    rq = math.sqrt(1.0 + q * q)
    return -(p + q) / ((rp + rq) * rp * rq)


@kernel("f f f f f")
def profile(H: float, V: float, length: float, weight: float,
            stiffness: float) -> tuple[float, float, float, float, float, float, float]:
    """Span and flexibility of an elastic catenary (module docstring).

    Parameters
    ----------
    H, V : float
        The force on the platform end, horizontal (> 0) and vertical, N.
    length : float
        Unstrained length ``L0`` (or the arc length ``s`` of a point), m.
    weight : float
        ``w``, N/m.
    stiffness : float
        ``EA``, N.

    Returns
    -------
    tuple of float
        ``(X, Z, F_xx, F_xz, F_zz, dX/dL0, dZ/dL0)``: m, m/N, m/m.
    """
    delta = weight * length
    top = V + delta
    p = top / H
    q = V / H
    g = _asinh_slope(p, q)
    h = _sine_slope(p, q)
    k = _cosine_slope(p, q)
    tension_top = math.hypot(H, top)
    tension_bottom = math.hypot(H, V)
    x = length * (H / stiffness + g)
    z = length * ((V + 0.5 * delta) / stiffness + (top + V) / (tension_top + tension_bottom))
    fxx = length / stiffness + length / H * (g - h)
    fxz = length / H * k
    fzz = length / stiffness + length / H * h
    return x, z, fxx, fxz, fzz, H / stiffness + H / tension_top, top / stiffness + top / tension_top


@kernel("f f f f")
def _vertical_forces(Z: float, length: float, weight: float, stiffness: float) -> tuple[float, float, int]:
    """``(H, V, status)`` of a vertical cable: ``Z = L0 (V + w L0 / 2) / EA + sign(Z) L0`` while ``V`` keeps its
    sign."""
    sign = 1.0 if Z > 0.0 else -1.0
    V = (Z / length - sign) * stiffness - 0.5 * weight * length
    if sign * V <= 0.0 or sign * (V + weight * length) <= 0.0:
        return 0.0, 0.0, SLACK
    return 0.0, V, SOLVED


@kernel("f f f f f f f")
def _newton_forces(X: float, Z: float, length: float, weight: float, stiffness: float, H: float,
                   V: float) -> tuple[float, float, int]:
    """Newton's iteration on the span from the forces ``(H, V)`` (module docstring): ``(H, V, status)``."""
    tolerance = RESIDUAL_RTOL * (abs(X) + abs(Z) + length)
    x, z, fxx, fxz, fzz, _, _ = profile(H, V, length, weight, stiffness)
    rx, rz = x - X, z - Z
    norm = math.hypot(rx, rz)
    for _ in range(MAX_ITERATIONS):
        if norm <= tolerance:
            return H, V, SOLVED
        det = fxx * fzz - fxz * fxz
        dH = -(fzz * rx - fxz * rz) / det
        dV = -(fxx * rz - fxz * rx) / det
        step = 1.0
        H_new, V_new, norm_new, fxx_new, fxz_new, fzz_new = H, V, norm, fxx, fxz, fzz
        while step > 1e-12:
            H_new, V_new = H + step * dH, V + step * dV
            if H_new > 0.0:
                x, z, fxx_new, fxz_new, fzz_new, _, _ = profile(H_new, V_new, length, weight, stiffness)
                norm_new = math.hypot(x - X, z - Z)
                if norm_new < norm or norm_new <= tolerance:
                    break
            step *= 0.5
        if step <= 1e-12:
            return H, V, NOT_CONVERGED
        H, V, norm, fxx, fxz, fzz = H_new, V_new, norm_new, fxx_new, fxz_new, fzz_new
        rx, rz = x - X, z - Z
    return H, V, SOLVED if norm <= tolerance else NOT_CONVERGED


@kernel("f f f f f")
def solve_forces(X: float, Z: float, length: float, weight: float, stiffness: float) -> tuple[float, float, int]:
    """``(H, V, status)`` of the catenary of unstrained length ``length`` spanning ``(X, Z)`` (module docstring).

    Parameters
    ----------
    X, Z : float
        Horizontal span and rise of the anchor above the platform end, m.
    length : float
        ``L0``, m.
    weight, stiffness : float
        The cable's ``w`` (N/m, > 0) and ``EA`` (N).

    Returns
    -------
    tuple
        ``H``, ``V`` (N) and ``SOLVED``, ``NOT_CONVERGED`` or ``SLACK``.
    """
    chord = math.hypot(X, Z)
    if X == 0.0:
        return _vertical_forces(Z, length, weight, stiffness)
    stretched = max(stiffness * (chord - length) / length, 0.0)
    spread = (length * length - Z * Z) / (X * X)
    lam = math.sqrt(3.0 * (spread - 1.0)) if spread > 1.0 + TAUT_LAMBDA ** 2 / 3.0 else TAUT_LAMBDA
    H = max(stretched * X / chord, weight * X / (2.0 * lam))
    return _newton_forces(X, Z, length, weight, stiffness, H, H * Z / X - 0.5 * weight * length)


@kernel("f f f f f")
def _vertical_state(Z: float, tension: float, weight: float, stiffness: float,
                    chord: float) -> tuple[float, float, float, int]:
    """``(H, V, L0, status)`` of a vertical cable with the tension ``tension`` at its platform end."""
    sign = 1.0 if Z > 0.0 else -1.0
    V = sign * tension
    # Z = L0 (V + w L0 / 2) / EA + sign L0: a quadratic in L0, its root that vanishes with Z
    a = 0.5 * weight / stiffness
    b = V / stiffness + sign
    discriminant = b * b + 4.0 * a * Z
    if discriminant < 0.0 or b * Z <= 0.0:
        return 0.0, V, chord, SLACK
    length = 2.0 * Z / (b + sign * math.sqrt(discriminant))
    if length <= 0.0 or sign * (V + weight * length) <= 0.0:
        return 0.0, V, chord, SLACK
    return 0.0, V, length, SOLVED


@kernel("f f f f f")
def solve_state(X: float, Z: float, tension: float, weight: float,
                stiffness: float) -> tuple[float, float, float, int]:
    """``(H, V, L0, status)`` of the catenary spanning ``(X, Z)`` with the tension ``tension`` at its platform end.

    Newton's iteration on ``L0`` for ``T_b(L0) = tension`` (``T_b`` falls as ``L0`` grows; its slope from the
    flexibility, ``d(H, V) = -F^-1 d(X, Z)/dL0 dL0``), kept inside the bracket of the lengths tried, each
    ``L0`` solved for ``(H, V)`` from the previous ones; it stops when ``|T_b - tension| <= TENSION_RTOL
    tension`` or the step is below the rounding of ``L0``.

    Parameters
    ----------
    X, Z : float
        Horizontal span and rise of the anchor above the platform end, m.
    tension : float
        ``T_b``, N (> 0).
    weight, stiffness : float
        The cable's ``w`` (N/m, > 0) and ``EA`` (N).

    Returns
    -------
    tuple
        ``H``, ``V`` (N), ``L0`` (m) and ``SOLVED``, ``NOT_CONVERGED`` or ``SLACK``.
    """
    chord = math.hypot(X, Z)
    if X == 0.0:
        return _vertical_state(Z, tension, weight, stiffness, chord)
    length = chord / (1.0 + tension / stiffness)
    H, V, status = solve_forces(X, Z, length, weight, stiffness)
    shorter, longer = 0.0, math.inf
    for _ in range(MAX_ITERATIONS):
        if status != SOLVED:
            return H, V, length, status
        actual = math.hypot(H, V)
        excess = actual - tension
        if abs(excess) <= TENSION_RTOL * tension:
            return H, V, length, SOLVED
        if excess > 0.0:
            shorter = length
        else:
            longer = length
        _, _, fxx, fxz, fzz, xl, zl = profile(H, V, length, weight, stiffness)
        det = fxx * fzz - fxz * fxz
        dH = -(fzz * xl - fxz * zl) / det
        dV = -(fxx * zl - fxz * xl) / det
        slope = (H * dH + V * dV) / actual
        trial = length - excess / slope if slope < 0.0 else -1.0
        if not shorter < trial < longer:
            trial = 0.5 * (shorter + longer) if longer < math.inf else 2.0 * length
        if abs(trial - length) <= 4.0 * EPSILON * length:
            return H, V, length, SOLVED
        length = trial
        H, V, status = _newton_forces(X, Z, length, weight, stiffness, H, V)
        if status != SOLVED:
            H, V, status = solve_forces(X, Z, length, weight, stiffness)
    return H, V, length, NOT_CONVERGED


@kernel("f1 f1 f1 f1 f1 w1 w1 wi1")
def catenary_forces(X: np.ndarray, Z: np.ndarray, length: np.ndarray, weight: np.ndarray, stiffness: np.ndarray,
                    H: np.ndarray, V: np.ndarray, status: np.ndarray) -> None:
    """:func:`solve_forces` over cables (flat arrays of one length).

    Parameters
    ----------
    X, Z, length, weight, stiffness : ndarray
        The cables: spans and ``L0`` (m), ``w`` (N/m), ``EA`` (N).
    H, V, status : ndarray
        Output: the forces (N) and the outcome codes.
    """
    for i in range(X.shape[0]):
        H[i], V[i], status[i] = solve_forces(X[i], Z[i], length[i], weight[i], stiffness[i])


@kernel("f1 f1 f1 f1 f1 w1 w1 w1 wi1")
def catenary_states(X: np.ndarray, Z: np.ndarray, tension: np.ndarray, weight: np.ndarray, stiffness: np.ndarray,
                    H: np.ndarray, V: np.ndarray, length: np.ndarray, status: np.ndarray) -> None:
    """:func:`solve_state` over cables (flat arrays of one length).

    Parameters
    ----------
    X, Z, tension, weight, stiffness : ndarray
        The cables: spans (m), ``T_b`` (N), ``w`` (N/m), ``EA`` (N).
    H, V, length, status : ndarray
        Output: the forces (N), ``L0`` (m) and the outcome codes.
    """
    for i in range(X.shape[0]):
        H[i], V[i], length[i], status[i] = solve_state(X[i], Z[i], tension[i], weight[i], stiffness[i])


@kernel("f1 f1 f1 f1 f1 f1 f1 w1")
def catenary_sags(X: np.ndarray, Z: np.ndarray, H: np.ndarray, V: np.ndarray, length: np.ndarray,
                  weight: np.ndarray, stiffness: np.ndarray, sag: np.ndarray) -> None:
    """The largest distance (m) of each cable from its chord (module docstring).

    Parameters
    ----------
    X, Z, H, V, length, weight, stiffness : ndarray
        The cables: spans (m), forces on the platform ends (N), ``L0`` (m), ``w`` (N/m), ``EA`` (N).
    sag : ndarray
        Output, m.
    """
    for i in range(X.shape[0]):
        if X[i] == 0.0:
            sag[i] = 0.0
            continue
        s = min(max((H[i] * Z[i] / X[i] - V[i]) / weight[i], 0.0), length[i])
        x, z, _, _, _, _, _ = profile(H[i], V[i], s, weight[i], stiffness[i])
        sag[i] = (x * Z[i] - z * X[i]) / math.hypot(X[i], Z[i])


@kernel("f1 f1 f1 f1 f1 w1 w1 w1")
def catenary_flexibilities(H: np.ndarray, V: np.ndarray, length: np.ndarray, weight: np.ndarray,
                           stiffness: np.ndarray, fxx: np.ndarray, fxz: np.ndarray, fzz: np.ndarray) -> None:
    """The flexibility ``d(X, Z)/d(H, V)`` of each cable (module docstring); a vertical one (``H = 0``) has
    ``F_xx = inf``, ``F_xz = 0`` and ``F_zz = L0 / EA``.

    Parameters
    ----------
    H, V, length, weight, stiffness : ndarray
        The cables: forces on the platform ends (N), ``L0`` (m), ``w`` (N/m), ``EA`` (N).
    fxx, fxz, fzz : ndarray
        Output, m/N.
    """
    for i in range(H.shape[0]):
        if H[i] == 0.0:
            fxx[i], fxz[i], fzz[i] = np.inf, 0.0, length[i] / stiffness[i]
        else:
            _, _, fxx[i], fxz[i], fzz[i], _, _ = profile(H[i], V[i], length[i], weight[i], stiffness[i])


@kernel("f1 f1 f1 f1 f1 f1 f1 w1")
def catenary_energies(X: np.ndarray, Z: np.ndarray, H: np.ndarray, V: np.ndarray, length: np.ndarray,
                      weight: np.ndarray, stiffness: np.ndarray, energy: np.ndarray) -> None:
    """Strain energy ``int T^2 / 2EA ds`` plus the gravitational ``w int z ds`` (heights from the platform end) of
    each cable, J.

    With ``T_a - T_b = w L0 (V_a + V_b) / (T_a + T_b)`` and ``int T ds = (L0 / 2)(V_b (V_a + V_b) / (T_a + T_b) +
    T_a + H g)`` (``g`` of the module docstring), ``w int z ds = w (V L0^2 / 2 + w L0^3 / 6) / EA + int (T -
    T_b) ds`` is computed without dividing by ``w``; what is left of cancellation is of order ``eps T_b L0``.
    The solves leave the span ``(X, Z)`` off by a residual ``(dX, dZ)`` (below ``RESIDUAL_RTOL``); the energy is
    that of the spanned cable to first order, ``+ H dX + (V + w L0) dZ`` (the anchor's force times its move).

    Parameters
    ----------
    X, Z, H, V, length, weight, stiffness : ndarray
        The cables: the spans the forces were solved for (m), the forces on the platform ends (N), ``L0`` (m),
        ``w`` (N/m), ``EA`` (N).
    energy : ndarray
        Output, J.
    """
    for i in range(H.shape[0]):
        h, v, l0, w, ea = H[i], V[i], length[i], weight[i], stiffness[i]
        top = v + w * l0
        strain = l0 * (h * h + (top * top + top * v + v * v) / 3.0) / (2.0 * ea)
        if h == 0.0:
            rise = (w * l0 * l0 / 2.0) if v > 0.0 else -(w * l0 * l0 / 2.0)
            span_x = 0.0
            span_z = l0 * (v + 0.5 * w * l0) / ea + (l0 if v > 0.0 else -l0)
        else:
            tension_top, tension_bottom = math.hypot(h, top), math.hypot(h, v)
            total = tension_top + tension_bottom
            g = _asinh_slope(top / h, v / h)
            rise = 0.5 * l0 * (v * (top + v) / total + w * l0 * (top + v) / total + h * g - tension_bottom)
            span_x, span_z, _, _, _, _, _ = profile(h, v, l0, w, ea)
        energy[i] = (strain + w * (v * l0 * l0 / 2.0 + w * l0 ** 3 / 6.0) / ea + rise + h * (X[i] - span_x)
                     + top * (Z[i] - span_z))
