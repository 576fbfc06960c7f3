"""The paper's dual-stage robot (Table 1) and the ``crane`` variant, loaded from ``taut/data``.

Both are ordinary data files (``paper.toml``, ``crane.toml``) read by
:func:`taut.robots.load_robot`; this module only picks the file and sets
gravity.  Frame A has ``z`` pointing down, so gravity acts along ``+z`` of N
(``gravity_sign=+1``, :data:`~taut.robots.gravity.PLANAR_GRAVITY`), the only
sign for which the printed geometry can hold C up with non-negative tensions
(see docs/model.md).
"""

from __future__ import annotations

import dataclasses

from taut.errors import ConfigError, RobotModelError, did_you_mean
from taut.robots.gravity import G, planar_gravity
from taut.robots.loader import load_robot
from taut.robots.robot import PlanarRobot

SCENARIOS = ("paper", "crane")

#: Coordinate dropped in the paper's reduced system (eq. 30): the orientation of B.
REDUCED_DROP = "psi_b"


def dual_stage(scenario: str = "paper", gravity_sign: int = +1, g: float = G) -> PlanarRobot:
    """The dual-stage planar cable robot.

    Parameters
    ----------
    scenario
        ``"paper"``: Table 1 as printed (a4-a6 at ``z = 4`` m, below C).
        ``"crane"``: a4-a6 moved to the top of frame A (``z = 0``) so cables
        4-6 loop under their pulleys on C.
    gravity_sign
        ``+1``: gravity along ``+z`` of N (z down, the default); ``-1``: along ``-z`` (as if
        ``z`` pointed up, :func:`~taut.robots.gravity.planar_gravity`).
    g
        Magnitude of gravity, m/s^2 (``>= 0``).

    Returns
    -------
    PlanarRobot
        State ``x = [y_b, z_b, psi_b, y_c, z_c, psi_c]`` (m, rad, frame A),
        cables ``1..6``.

    Raises
    ------
    ConfigError
        An unknown scenario.
    RobotModelError
        A gravity sign other than +1 or -1, or a negative or non-finite ``g``.
    """
    if scenario not in SCENARIOS:
        raise ConfigError(f"unknown dual-stage scenario {scenario!r}; choose one of "
                          f"{', '.join(SCENARIOS)}{did_you_mean(scenario, SCENARIOS)}")
    if gravity_sign not in (1, -1):
        raise RobotModelError(f"gravity_sign must be +1 or -1, got {gravity_sign!r}")
    gravity = planar_gravity(g, z_down=gravity_sign == 1)
    robot = load_robot(scenario, kind="planar")
    return dataclasses.replace(robot, gravity=gravity)
