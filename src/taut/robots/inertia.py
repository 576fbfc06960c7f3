"""A rigid body's mass properties: mass (kg), centre of mass (m) and the inertia about it (kg m^2).

The checks every inertia tensor passes (symmetric, positive definite, the
triangle inequality of its principal moments), the parallel-axis (Steiner)
term, and a body with a point mass added (a carried payload), all used by the
spatial robot's statics and its Newton-Euler dynamics (docs/spatial.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from taut.errors import RobotModelError
from taut.robots.pose import finite_array
from taut.typing import FloatArray

if TYPE_CHECKING:
    from taut.robots.spatial import SpatialRobot

#: Relative tolerance of the inertia checks (symmetry, triangle inequality).
INERTIA_RTOL = 1e-9


def steiner_term(mass: float, offset: ArrayLike) -> FloatArray:
    """``m (|d|^2 I - d d^T)`` (kg m^2): what the parallel-axis theorem adds to the inertia
    about the centre of mass to give the inertia about the point at ``d`` (m) from it.

    Parameters
    ----------
    mass : float
        kg.
    offset : array_like
        (3,) ``d``, m.

    Returns
    -------
    ndarray
        (3, 3).
    """
    d = np.asarray(offset, dtype=float)
    return mass * (float(d @ d) * np.eye(3) - np.outer(d, d))


def with_point_mass(mass: float, center_of_mass: FloatArray, extra: ArrayLike, point: ArrayLike | None,
                    names: tuple[str, str] = ("payload", "payload_point")) -> tuple[float, FloatArray, FloatArray]:
    """A body (kg, centre of mass m) with a point mass ``extra`` (kg) at ``point`` (default the centre of mass):
    ``(total mass, joint centre of mass, the point)``.

    Parameters
    ----------
    mass : float
        The body's mass, kg.
    center_of_mass : ndarray
        (3,) its centre of mass, m.
    extra : array_like
        The point mass, kg.
    point : array_like or None
        (3,) where it sits, m (same frame as ``center_of_mass``).
    names : tuple of str
        The names of ``extra`` and ``point``, for messages.

    Returns
    -------
    mass : float
    center_of_mass : ndarray
    point : ndarray

    Raises
    ------
    RobotModelError
        Naming ``names`` (the mass, the point): a negative or non-finite mass, a point that is not a finite (3,) vector.
    """
    added = float(finite_array(names[0], extra, ()))
    if added < 0.0:
        raise RobotModelError(f"{names[0]} must be >= 0 kg, got {added}")
    at = center_of_mass if point is None else finite_array(names[1], point, (3,))
    total = mass + added
    return total, (mass * center_of_mass + added * at) / total, at


def check_inertia(name: str, inertia: ArrayLike) -> FloatArray:
    """A 3x3 rigid-body inertia tensor (kg m^2): symmetric, positive definite, and its
    principal moments obey the triangle inequality ``I_1 + I_2 >= I_3`` (every rigid body does).

    Parameters
    ----------
    name : str
        The setting's name, for messages.
    inertia : array_like
        The tensor.

    Returns
    -------
    ndarray
        (3, 3).

    Raises
    ------
    RobotModelError
        Naming ``name`` and what is wrong.
    """
    tensor = finite_array(name, inertia, (3, 3))
    scale = max(float(np.max(np.abs(tensor))), np.finfo(float).tiny)
    asymmetry = float(np.max(np.abs(tensor - tensor.T)))
    if asymmetry > INERTIA_RTOL * scale:
        raise RobotModelError(f"{name} is not symmetric (largest |I - I^T| entry {asymmetry:.3g} kg m^2)")
    moments = np.linalg.eigvalsh(0.5 * (tensor + tensor.T))
    if moments[0] <= 0.0:
        raise RobotModelError(f"{name} is not positive definite (principal moments {moments.tolist()} kg m^2)")
    if moments[0] + moments[1] < moments[2] * (1.0 - INERTIA_RTOL):
        raise RobotModelError(f"{name} is not a rigid body's: principal moments {moments.tolist()} kg m^2 "
                              "violate the triangle inequality I1 + I2 >= I3")
    return tensor



@dataclass(frozen=True, eq=False)
class MassProperties:
    """Mass (kg), centre of mass (platform frame, m) and inertia about it (platform axes, kg m^2).

    Parameters
    ----------
    mass : float
        kg.
    center_of_mass : ndarray
        (3,), platform frame, m.
    inertia : ndarray
        (3, 3) about the centre of mass, platform axes, kg m^2.

    Raises
    ------
    RobotModelError
        On a non-positive mass, a centre of mass that is not a finite (3,)
        vector, or an inertia that is not a rigid body's.
    """

    mass: float
    center_of_mass: FloatArray
    inertia: FloatArray

    def __post_init__(self) -> None:
        mass = float(finite_array("mass", self.mass, ()))
        if mass <= 0.0:
            raise RobotModelError(f"mass must be > 0 kg, got {mass}")
        com = finite_array("center_of_mass", self.center_of_mass, (3,))
        inertia = check_inertia("inertia", self.inertia)
        for value in (com, inertia):
            value.setflags(write=False)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "center_of_mass", com)
        object.__setattr__(self, "inertia", inertia)

    @classmethod
    def of(cls, robot: SpatialRobot) -> MassProperties:
        """The platform's own mass properties.

        Parameters
        ----------
        robot : SpatialRobot
            The robot.

        Returns
        -------
        MassProperties

        Raises
        ------
        RobotModelError
            If the robot has no inertia (``platform.inertia`` of its file): dynamics need it.
        """
        if robot.inertia is None:
            raise RobotModelError(f"robot {robot.name!r} has no inertia (platform.inertia): its dynamics "
                                  "cannot be integrated without it")
        return cls(robot.mass, robot.center_of_mass, robot.inertia)

    def with_point_mass(self, mass: float, point: ArrayLike | None = None) -> MassProperties:
        """These properties with a point mass (kg) added at ``point`` (platform frame, default the centre of mass).

        The inertia about the joint centre of mass ``c'`` is
        ``I_G + m (|c - c'|^2 1 - (c - c')(c - c')^T) + m_p (|b - c'|^2 1 - ...)``
        (parallel-axis theorem for both parts).

        Parameters
        ----------
        mass : float
            kg.
        point : array_like, optional
            (3,), platform frame, m.

        Returns
        -------
        MassProperties

        Raises
        ------
        RobotModelError
            If ``mass`` is negative or not finite, or ``point`` is not a finite (3,) vector.
        """
        total, com, at = with_point_mass(self.mass, self.center_of_mass, mass, point, ("mass", "point"))
        inertia = (self.inertia + steiner_term(self.mass, self.center_of_mass - com)
                   + steiner_term(total - self.mass, at - com))
        return MassProperties(total, com, inertia)


