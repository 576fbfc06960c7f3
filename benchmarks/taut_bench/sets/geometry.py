"""The planar robot of the ``n+2`` set: a point mass held by 4 cables (2x4).

The frame and the masses are the bench's choice.  The set's spatial robot,
IPAnema 3 (6x8), is the packaged robot data ``taut/data/ipanema3.toml`` (its
sources are cited there), loaded through :mod:`taut.robots`.

Conventions: the x-z plane, gravity ``(0, -9.81)`` m/s^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRAVITY = 9.81  # m/s^2


@dataclass(frozen=True)
class PlanarPointMass:
    """A point mass in the x-z plane (z up, gravity along -z) held by cables from fixed anchors.

    Parameters
    ----------
    name : str
        The geometry's name, in the problems' metadata.
    anchors : (n, 2) array
        Cable exits (x, z) in m.
    mass : float
        kg, without payload.
    t_min, t_max : float
        Tension bounds of every cable, N.
    """

    name: str
    anchors: np.ndarray
    mass: float
    t_min: float
    t_max: float

    @property
    def n_cables(self) -> int:
        """Number of cables n."""
        return self.anchors.shape[0]

    def structure_matrix(self, position: np.ndarray) -> np.ndarray:
        """(2, n): unit vectors from the mass to each anchor.

        Parameters
        ----------
        position : ndarray
            (x, z) of the mass, m.

        Returns
        -------
        ndarray
        """
        cable = self.anchors - position
        return (cable / np.linalg.norm(cable, axis=1, keepdims=True)).T

    def wrench(self, acceleration: np.ndarray, payload: float = 0.0) -> np.ndarray:
        """``(m + payload) (a - g)`` in N: the force the cables must exert.

        Parameters
        ----------
        acceleration : ndarray
            (x, z) acceleration of the mass, m/s^2.
        payload : float
            Extra mass carried, kg.

        Returns
        -------
        ndarray
        """
        return (self.mass + payload) * (acceleration - np.array([0.0, -GRAVITY]))


def planar_four_cable(mass: float = 20.0) -> PlanarPointMass:
    """A point mass in a 4 m x 3 m frame, cables from its corners, 5-2000 N.

    Parameters
    ----------
    mass : float
        kg.

    Returns
    -------
    PlanarPointMass
    """
    anchors = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]])
    return PlanarPointMass("planar-4", anchors, mass, 5.0, 2000.0)
