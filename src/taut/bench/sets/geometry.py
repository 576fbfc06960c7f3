"""Cable-robot geometries of the ``n+2`` set and their structure matrices.

Two robots with redundancy r = 2:

* a planar point mass held by 4 cables from the corners of a rectangular frame
  (2x4; frame and masses chosen for the bench);
* IPAnema 3, the 8-cable spatial robot of Fraunhofer IPA (6x8).  IPAnema 3 is
  described in A. Pott, *Cable-Driven Parallel Robots: Theory and Application*,
  Springer Tracts in Advanced Robotics 120, 2018, and in A. Pott, H. Mütherich,
  W. Kraus, V. Schmidt, P. Miermeister, A. Verl, "IPAnema: A family of
  cable-driven parallel robots for industrial applications", Cable-Driven
  Parallel Robots (CableCon 2012), Springer, pp. 119-134.  The anchor
  coordinates below are those of the IPAnema 3 model set up for IPA's WireX /
  WiPy software (base frame anchors A_i and platform anchors B_i, m; tension
  limits 100-3000 N), as used in a public thesis on motion cueing with
  IPAnema 3.  Platform mass, inertia and payload are the bench's choice, not
  data of the real robot.

Conventions: base frame with z up, gravity ``(0, 0, -9.81)`` m/s^2 (planar:
``(0, -9.81)`` in the x-z plane).  The platform's reference point is its
centre of mass.  Column i of the structure matrix is ``[u_i; (R b_i) x u_i]``
with ``u_i`` the unit vector from the platform anchor to the base anchor, so
``W T = w`` with ``w = [m (a - g); I alpha + omega x I omega]`` (Newton-Euler).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRAVITY = 9.81  # m/s^2

#: IPAnema 3 base anchors A_i in the base frame, m (WireX model, see module docstring).
IPANEMA3_BASE = np.array([
    [7.6029, 5.5952, 3.5665],
    [7.5238, -5.5789, 3.5745],
    [-7.4614, -5.5621, 3.7536],
    [-7.3114, 5.6113, 3.7408],
    [7.6126, 5.5812, -0.7817],
    [7.5427, -5.5851, -0.8525],
    [-7.7641, -5.5694, -0.9384],
    [-7.6959, 5.6008, -0.9036],
])

#: IPAnema 3 platform anchors B_i in the platform frame, m.  Cables 1-4 leave
#: the bottom of the platform for the upper frame corners, 5-8 the top for the
#: lower ones (the crossed layout that gives IPAnema 3 its orientation workspace).
IPANEMA3_PLATFORM = np.array([
    [0.5488, 0.46, -0.48],
    [0.5488, -0.46, -0.48],
    [-0.5488, -0.46, -0.48],
    [-0.5488, 0.46, -0.48],
    [0.36, 0.7488, 0.48],
    [0.36, -0.7488, 0.48],
    [-0.36, -0.7488, 0.48],
    [-0.36, 0.7488, 0.48],
])

#: IPAnema 3 tension limits of the WireX model, N.
IPANEMA3_TENSIONS = (100.0, 3000.0)


@dataclass(frozen=True)
class SpatialRobot:
    """A 6-DOF platform driven by cables from fixed base anchors.

    Attributes
    ----------
    base_anchors : (n, 3) array
        A_i in the base frame, m.
    platform_anchors : (n, 3) array
        B_i in the platform frame (origin at the centre of mass), m.
    mass : float
        Platform mass without payload, kg.
    inertia : (3, 3) array
        Platform inertia about its centre of mass in the platform frame, kg m^2.
    t_min, t_max : float
        Tension bounds, N.
    """

    name: str
    base_anchors: np.ndarray
    platform_anchors: np.ndarray
    mass: float
    inertia: np.ndarray
    t_min: float
    t_max: float

    @property
    def n_cables(self) -> int:
        return self.base_anchors.shape[0]

    def structure_matrix(self, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """(6, n) structure matrix at the pose (``position`` m, ``rotation`` base<-platform)."""
        lever = self.platform_anchors @ rotation.T            # R b_i, base frame
        cable = self.base_anchors - position - lever          # B_i -> A_i
        units = cable / np.linalg.norm(cable, axis=1, keepdims=True)
        return np.vstack([units.T, np.cross(lever, units).T])

    def wrench(self, rotation: np.ndarray, acceleration: np.ndarray, angular_velocity: np.ndarray,
               angular_acceleration: np.ndarray, payload: float = 0.0) -> np.ndarray:
        """Newton-Euler wrench ``[m (a - g); I alpha + omega x I omega]`` the cables must supply.

        ``payload`` (kg) is a point mass at the centre of mass; base-frame
        quantities (m/s^2, rad/s, rad/s^2).
        """
        mass = self.mass + payload
        gravity = np.array([0.0, 0.0, -GRAVITY])
        inertia = rotation @ self.inertia @ rotation.T
        force = mass * (acceleration - gravity)
        moment = inertia @ angular_acceleration + np.cross(angular_velocity, inertia @ angular_velocity)
        return np.concatenate([force, moment])


@dataclass(frozen=True)
class PlanarPointMass:
    """A point mass in the x-z plane held by cables from fixed anchors.

    Attributes
    ----------
    anchors : (n, 2) array
        Cable exits (x, z) in m.
    mass : float
        kg, without payload.
    """

    name: str
    anchors: np.ndarray
    mass: float
    t_min: float
    t_max: float

    @property
    def n_cables(self) -> int:
        return self.anchors.shape[0]

    def structure_matrix(self, position: np.ndarray) -> np.ndarray:
        """(2, n): unit vectors from the mass to each anchor."""
        cable = self.anchors - position
        return (cable / np.linalg.norm(cable, axis=1, keepdims=True)).T

    def wrench(self, acceleration: np.ndarray, payload: float = 0.0) -> np.ndarray:
        """``(m + payload) (a - g)`` in N."""
        return (self.mass + payload) * (acceleration - np.array([0.0, -GRAVITY]))


def ipanema3(mass: float = 30.0) -> SpatialRobot:
    """IPAnema 3 (8 cables, 6 DOF) with a platform of ``mass`` kg (bench's choice).

    The inertia is that of a uniform 1.1 x 1.5 x 0.96 m box of that mass (the
    platform anchors' bounding box).
    """
    size = np.ptp(IPANEMA3_PLATFORM, axis=0)
    inertia = mass / 12.0 * np.diag([size[1] ** 2 + size[2] ** 2, size[0] ** 2 + size[2] ** 2,
                                     size[0] ** 2 + size[1] ** 2])
    return SpatialRobot("ipanema3", IPANEMA3_BASE.copy(), IPANEMA3_PLATFORM.copy(), mass, inertia,
                        *IPANEMA3_TENSIONS)


def planar_four_cable(mass: float = 20.0) -> PlanarPointMass:
    """A point mass of ``mass`` kg in a 4 m x 3 m frame, cables from its corners."""
    anchors = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]])
    return PlanarPointMass("planar-4", anchors, mass, 5.0, 2000.0)


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix ``Rz(yaw) Ry(pitch) Rx(roll)`` (base <- platform)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])
