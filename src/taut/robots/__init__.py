"""Robot models: planar robots (:class:`PlanarRobot`: rigid bodies on routed cables, the paper's dual-stage
robot, ship motion) and spatial robots (:class:`SpatialRobot`: one platform on SE(3), swivel pulleys, its
Newton-Euler dynamics, base motion); forward kinematics from cable lengths and its sensitivity; loaders for
TOML files and CASPR's XML.

This layer knows geometry and dynamics only; it never imports a solver.

Frames.  A spatial robot has a **base frame** (fixed to the base, ``z`` up) and a
**platform frame** (origin at the platform's reference point ``P``, turning with
it); when the base moves, it moves in an inertial frame **N** (rotation ``Q``,
N <- base).  A planar robot lives in the paper's frames: the inertial frame
**N** and frame **A** fixed to the ship, both ``(y, z)`` with ``z`` down
(Fig. 1), and one frame per body at its centre (the dual-stage robot's bodies
are B, the upper stage, and C; "B" names that body and nothing else).

Gravity.  Every model holds ``gravity``: the gravitational acceleration ``g``
(m/s^2) in the coordinates of its inertial frame (a spatial robot's base frame,
or N when the base moves; a planar robot's frame N).  The weight of a mass
``m`` is ``m g``, and the cables hold it still with the wrench ``-m g`` (and
its moment).  The magnitude is ``G = 9.81`` m/s^2; the frames differ only in
which way their ``z`` points (:mod:`taut.robots.gravity`):

=========================  ==============  ==================
frame                      ``g``           constant
=========================  ==============  ==================
spatial base, ``z`` up     ``(0, 0, -G)``  ``SPATIAL_GRAVITY``
planar N, ``z`` down       ``(0, +G)``     ``PLANAR_GRAVITY``
=========================  ==============  ==================

A planar frame is the vertical plane of a ``z``-up frame with ``z`` negated
(``z_planar = -z_up``), hence ``g_z = +G``; the planar equations keep the
paper's signs with it (eqs. 8 and 14).  In a moving frame gravity enters in
that frame's coordinates: ``Q^T g`` (spatial base), ``R_A^T g_N`` (ship frame A).
"""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach_stub(__name__, __file__)
