"""Straight cables: the ideal (massless, inextensible) one and the elastic (massless, linear spring) one.

Both pull the platform along the chord, ``u = (a - b) / l`` with ``l = |a - b|``.
An **elastic** cable of axial stiffness ``EA`` (N: the force per unit strain)
and unstrained length ``L0`` carries

    T = EA (l - L0) / L0   if l > L0,   0 otherwise (slack),

so ``L0 = l / (1 + T / EA)``, its strain energy is ``EA (l - L0)^2 / (2 L0)``
and its end stiffness ``K_c = (EA / L0) u u^T + (T / l)(1 - u u^T)`` (the axial
spring and the geometric term of a string under tension).  An **ideal** cable
is the limit ``EA -> inf``: its length is its chord and its tension is not a
function of its length, so :meth:`end_forces`, :meth:`end_stiffness` and
:meth:`potential_energy` refuse it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from taut.cables.base import CableModel, per_cable, unit_vector
from taut.errors import CableModelError
from taut.typing import FloatArray


def _chord(X: FloatArray, Z: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    chord = np.hypot(X, Z)
    return chord, X / chord, Z / chord


@dataclass(frozen=True, init=False, eq=False)
class IdealCable(CableModel):
    """A massless inextensible straight cable (module docstring).

    Parameters
    ----------
    up : array_like
        Unit vector opposite to gravity, base frame (only names the cable's plane; default ``(0, 0, 1)``).
    """

    name: ClassVar[str] = "ideal"

    def __init__(self, up: ArrayLike = (0.0, 0.0, 1.0)) -> None:
        object.__setattr__(self, "up", unit_vector("up", up))

    def _state_from_tension(self, X: FloatArray, Z: FloatArray,
                            tension: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        chord, ux, uz = _chord(X, Z)
        return tension * ux, tension * uz, chord

    def _forces_from_length(self, X: FloatArray, Z: FloatArray, length: FloatArray) -> tuple[FloatArray, FloatArray]:
        raise CableModelError("an ideal cable is inextensible: its tension is no function of its length (give the "
                              "cable an axial_stiffness and the elastic or sagging model)")


@dataclass(frozen=True, init=False, eq=False)
class ElasticCable(CableModel):
    """A massless straight cable that stretches like a linear spring (module docstring).

    Parameters
    ----------
    axial_stiffness : float or array_like
        ``EA``, N (> 0): one value, or one per cable (broadcast against the cables' axis).
    up : array_like
        Unit vector opposite to gravity, base frame (names the cable's plane only; default ``(0, 0, 1)``).

    Raises
    ------
    CableModelError
        A non-positive or non-finite stiffness.
    """

    name: ClassVar[str] = "elastic"
    axial_stiffness: FloatArray

    def __init__(self, axial_stiffness: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> None:
        stiffness = per_cable("axial_stiffness", axial_stiffness, np.shape(axial_stiffness), positive=True)
        stiffness.setflags(write=False)
        object.__setattr__(self, "axial_stiffness", stiffness)
        object.__setattr__(self, "up", unit_vector("up", up))

    def _state_from_tension(self, X: FloatArray, Z: FloatArray,
                            tension: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        chord, ux, uz = _chord(X, Z)
        return tension * ux, tension * uz, chord / (1.0 + tension / self.axial_stiffness)

    def _forces_from_length(self, X: FloatArray, Z: FloatArray, length: FloatArray) -> tuple[FloatArray, FloatArray]:
        chord, ux, uz = _chord(X, Z)
        tension = self.axial_stiffness * np.maximum(chord - length, 0.0) / length
        return tension * ux, tension * uz

    def _plane_stiffness(self, X: FloatArray, Z: FloatArray, H: FloatArray, V: FloatArray,
                         length: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        chord, ux, uz = _chord(X, Z)
        taut = chord > length
        axial = np.where(taut, self.axial_stiffness / length, 0.0)
        geometric = np.hypot(H, V) / chord
        return (axial * ux ** 2 + geometric * uz ** 2, (axial - geometric) * ux * uz,
                axial * uz ** 2 + geometric * ux ** 2)

    def _plane_energy(self, X: FloatArray, Z: FloatArray, H: FloatArray, V: FloatArray,
                      length: FloatArray) -> FloatArray:
        stretch = np.maximum(np.hypot(X, Z) - length, 0.0)
        return 0.5 * self.axial_stiffness * stretch ** 2 / length
