"""Planar body poses and the layout of the generalised coordinates.

Everything that knows the state is planar lives here: the 2-D rotation, the
in-plane cross product, and :class:`PlanarStateLayout`, which maps each body to
its coordinates in the state vector ``x``.  A spatial (SE(3)) robot would get
its own layout class; routing and allocation only see lengths and ``W``.

Conventions (frame A, the frame of the ship): positions are ``(y, z)`` in m
with ``z`` pointing down, angles ``psi`` in rad about the out-of-plane axis
``x`` (right-handed, so a positive ``psi`` turns ``+y`` towards ``+z``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from taut.errors import RobotModelError
from taut.typing import FloatArray, IntArray


def rotation(angle: ArrayLike) -> FloatArray:
    """Rotation matrices ``R(psi) = [[cos, -sin], [sin, cos]]``, shape ``(..., 2, 2)``.

    Parameters
    ----------
    angle : array_like
        psi, rad.

    Returns
    -------
    ndarray
    """
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([np.stack([c, -s], axis=-1), np.stack([s, c], axis=-1)], axis=-2)


def rotate(angle: ArrayLike, vector: ArrayLike) -> FloatArray:
    """``R(angle) @ vector`` broadcast over leading axes (vector shape ``(..., 2)``).

    Parameters
    ----------
    angle : array_like
        rad.
    vector : array_like
        ``(..., 2)``.

    Returns
    -------
    ndarray
    """
    angle = np.asarray(angle, dtype=float)
    vector = np.asarray(vector, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * vector[..., 0] - s * vector[..., 1], s * vector[..., 0] + c * vector[..., 1]], axis=-1)


def cross2(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Out-of-plane component of ``a x b`` for in-plane vectors: ``a_y b_z - a_z b_y``.

    Parameters
    ----------
    a, b : array_like
        In-plane vectors ``(..., 2)``, ``(y, z)``.

    Returns
    -------
    ndarray
        ``(...)``.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


@dataclass(frozen=True)
class PlanarStateLayout:
    """Where each body's coordinates sit in the generalised coordinates ``x``.

    Body ``k`` owns ``y_k, z_k`` (m, frame A) and, if it rotates, ``psi_k``
    (rad, relative to frame A), in that order; bodies follow each other in the
    order given.  A point mass (``rotates[k]`` false) has no ``psi``.

    Parameters
    ----------
    body_names
        Names of the bodies, in state order.  The coordinate names are
        ``y_<name>``, ``z_<name>``, ``psi_<name>`` with the name lower-cased.
    rotates
        Per body: whether it has an orientation coordinate.
    """

    body_names: tuple[str, ...]
    rotates: tuple[bool, ...]

    def __post_init__(self) -> None:
        if len(self.body_names) != len(self.rotates):
            raise RobotModelError("body_names and rotates must have the same length")
        if len(self.body_names) == 0:
            raise RobotModelError("a robot needs at least one body")
        lowered = [name.lower() for name in self.body_names]
        if len(set(lowered)) != len(lowered):
            raise RobotModelError(f"body names must be unique (case-insensitively), got {list(self.body_names)}")

    @property
    def n_bodies(self) -> int:
        """Number of bodies."""
        return len(self.body_names)

    @cached_property   # read on every state check
    def n_dof(self) -> int:
        """Number of coordinates of ``x``: 3 per rotating body, 2 per point mass."""
        return sum(3 if r else 2 for r in self.rotates)

    @property
    def position_index(self) -> IntArray:
        """``(n_bodies, 2)`` indices of ``(y, z)`` of each body in ``x``."""
        return np.array([[start, start + 1] for start in self._starts()], dtype=np.int64)

    @property
    def angle_index(self) -> tuple[int | None, ...]:
        """Index of ``psi`` of each body in ``x`` (``None`` for a point mass)."""
        return tuple(start + 2 if r else None for start, r in zip(self._starts(), self.rotates))

    @property
    def dof_names(self) -> list[str]:
        """Name of each coordinate of ``x``: ``y_<body>``, ``z_<body>``, ``psi_<body>``."""
        names: list[str] = []
        for name, r in zip(self.body_names, self.rotates):
            suffix = name.lower()
            names += [f"y_{suffix}", f"z_{suffix}"] + ([f"psi_{suffix}"] if r else [])
        return names

    @property
    def dof_units(self) -> list[str]:
        """Unit of each coordinate of ``x``: ``"m"`` for y and z, ``"rad"`` for psi."""
        units: list[str] = []
        for r in self.rotates:
            units += ["m", "m"] + (["rad"] if r else [])
        return units

    def body_index(self, name: str) -> int:
        """Index of the body called ``name``; ``KeyError`` naming the known bodies.

        Parameters
        ----------
        name : str
            A body's name.

        Returns
        -------
        int

        Raises
        ------
        KeyError
            Naming the known bodies.
        """
        try:
            return self.body_names.index(name)
        except ValueError:
            raise KeyError(f"unknown body {name!r}; bodies are {list(self.body_names)}") from None

    def dof_index(self, name: str) -> int:
        """Index of the coordinate called ``name`` (e.g. ``"psi_b"``) in ``x``.

        Parameters
        ----------
        name : str
            A coordinate's name (:attr:`dof_names`).

        Returns
        -------
        int
        """
        names = self.dof_names
        if name not in names:
            raise KeyError(f"unknown coordinate {name!r}; coordinates are {names}")
        return names.index(name)

    def check_state(self, name: str, x: ArrayLike) -> FloatArray:
        """``x`` as a float array of shape ``(..., n_dof)``; clear errors on bad shape or NaN.

        Parameters
        ----------
        name, x
            As for :meth:`shaped`.

        Returns
        -------
        ndarray

        Raises
        ------
        RobotModelError
            As :meth:`shaped`, or an entry is NaN or inf.
        """
        array = self.shaped(name, x)
        if not np.isfinite(array).all():
            raise RobotModelError(f"{name} contains NaN or inf: {array}")
        return array

    def shaped(self, name: str, x: ArrayLike) -> FloatArray:
        """``x`` as a float array of shape ``(..., n_dof)``, a clear error naming ``name`` otherwise.

        Its values are not looked at: the robot's kernels check them for NaN and
        inf as they read them (:mod:`taut.robots.planar_kernels`).

        Parameters
        ----------
        name : str
            The argument's name, for messages.
        x : array_like
            The states.

        Returns
        -------
        ndarray

        Raises
        ------
        RobotModelError
            Not numeric, or the last axis is not ``n_dof`` long.
        """
        try:
            array = np.asarray(x, dtype=float)
        except (TypeError, ValueError) as error:
            raise RobotModelError(f"{name} must be a numeric array") from error
        if array.ndim == 0 or array.shape[-1] != self.n_dof:
            raise RobotModelError(
                f"{name} must have length {self.n_dof} ({', '.join(self.dof_names)}) "
                f"along its last axis, got shape {array.shape}"
            )
        return array

    def positions(self, x: FloatArray) -> FloatArray:
        """Body centres in frame A, shape ``(..., n_bodies, 2)`` (m).

        Parameters
        ----------
        x : ndarray
            States ``(..., n_dof)``: positions in m, angles in rad, frame A.

        Returns
        -------
        ndarray
        """
        return x[..., self.position_index]

    def angles(self, x: FloatArray) -> FloatArray:
        """Body orientations relative to A, shape ``(..., n_bodies)`` (rad; 0 for point masses).

        Parameters
        ----------
        x : ndarray
            States ``(..., n_dof)``: positions in m, angles in rad, frame A.

        Returns
        -------
        ndarray
        """
        out = np.zeros(x.shape[:-1] + (self.n_bodies,))
        for k, index in enumerate(self.angle_index):
            if index is not None:
                out[..., k] = x[..., index]
        return out

    def _starts(self) -> Sequence[int]:
        starts, start = [], 0
        for r in self.rotates:
            starts.append(start)
            start += 3 if r else 2
        return starts
