"""Checks over a robot's set of cables (taut.robots.cable_checks): no cable twice, planar or spatial, found by a
k-d tree with the answer of the comparison of every pair; at most MAX_CABLES cables in a robot file."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from taut.errors import RobotModelError
from taut.robots import Pose, robot_from_dict
from taut.robots.cable_checks import MAX_CABLES, first_coincident_pair

TOL = 1e-9


def _every_pair(points: np.ndarray, tol: float) -> tuple[int, int] | None:
    """The definition: the first (i, j) in loop order whose points all lie within tol."""
    for i, j in itertools.combinations(range(len(points)), 2):
        if np.all(np.linalg.norm(points[i] - points[j], axis=1) <= tol):
            return i, j
    return None


@pytest.mark.parametrize("seed", range(40))
def test_the_tree_finds_the_pair_that_comparing_every_pair_finds(seed):
    """Random cables (2 points of 3 coordinates, or 3 of 2), some copied with offsets just inside or just outside
    the tolerance in one point, in one coordinate or spread over all (the max-norm prefilter must not lose a pair
    the Euclidean test keeps, nor keep one it drops)."""
    rng = np.random.default_rng(seed)
    shape = [(2, 3), (3, 2)][seed % 2]
    n = int(rng.integers(2, 40))
    points = rng.uniform(-1.0, 1.0, (n, *shape))
    for _ in range(int(rng.integers(0, 4))):
        i, j = rng.choice(n, 2, replace=False)
        points[j] = points[i]
        direction = rng.normal(size=shape[1]) if rng.random() < 0.5 else np.eye(shape[1])[0]
        scale = TOL * rng.choice([0.5, 0.999, 1.001, 2.0]) / np.linalg.norm(direction)
        points[j, rng.integers(shape[0])] += scale * direction
    assert first_coincident_pair(points, TOL) == _every_pair(points, TOL)


def _spatial(frame: np.ndarray, platform: np.ndarray) -> dict:
    return {"kind": "spatial", "name": "many", "t_min": 10.0, "t_max": 1000.0, "platform": {"mass": 10.0},
            "cables": [{"name": f"c{k}", "frame_anchor": a.tolist(), "platform_anchor": b.tolist()}
                       for k, (a, b) in enumerate(zip(frame, platform))]}


def _planar(anchors: np.ndarray, ends: np.ndarray, pulley_bodies: list[str | None] | None = None) -> dict:
    cables = []
    for k, (anchor, end) in enumerate(zip(anchors, ends)):
        cable = {"name": f"c{k}", "anchor": anchor.tolist(), "end": {"body": "P", "point": end.tolist()}}
        body = None if pulley_bodies is None else pulley_bodies[k]
        if body is not None:
            cable["pulleys"] = [{"body": body, "point": [0.0, 0.0]}]
        cables.append(cable)
    return {"name": "many", "bodies": [{"name": "P", "mass": 10.0, "inertia": 1.0}, {"name": "Q", "mass": 1.0}],
            "cables": cables}


def test_four_thousand_spatial_cables_load_and_a_copy_among_them_is_named():
    rng = np.random.default_rng(1)
    frame, platform = rng.uniform(-5.0, 5.0, (4000, 3)), rng.uniform(-0.5, 0.5, (4000, 3))
    robot = robot_from_dict(_spatial(frame, platform))
    # the structure matrix of a pose: unit forces towards the anchors
    W = robot.structure_matrix(Pose(np.zeros(3), np.eye(3)))
    assert W.shape == (6, 4000) and np.allclose(np.linalg.norm(W[:3], axis=0), 1.0)
    frame[3999], platform[3999] = frame[1234] + 0.4 * TOL, platform[1234]
    with pytest.raises(RobotModelError, match="cables 'c1234' and 'c3999' have coincident frame anchors"):
        robot_from_dict(_spatial(frame, platform))


def test_a_planar_cable_twice_is_refused_as_a_spatial_one_is():
    rng = np.random.default_rng(2)
    anchors, ends = rng.uniform(-2.0, 2.0, (6, 2)), rng.uniform(-0.3, 0.3, (6, 2))
    robot_from_dict(_planar(anchors, ends))
    anchors[4], ends[4] = anchors[1], ends[1] + [0.0, 0.5 * TOL]
    with pytest.raises(RobotModelError, match="robot: cables 'c1' and 'c4' have the same anchor and the same "
                                              "points on the same bodies: the same cable twice"):
        robot_from_dict(_planar(anchors, ends))
    # the same points over another pulley body are another cable
    robot = robot_from_dict(_planar(anchors, ends, [None, "P", None, None, "Q", None]))
    assert robot.n_cables == 6


@pytest.mark.parametrize("kind", ["planar", "spatial"])
def test_a_robot_file_with_more_cables_than_the_limit_is_refused(kind):
    n = MAX_CABLES + 1
    rng = np.random.default_rng(3)
    data = (_planar(rng.uniform(-2, 2, (n, 2)), rng.uniform(-0.3, 0.3, (n, 2))) if kind == "planar"
            else _spatial(rng.uniform(-5, 5, (n, 3)), rng.uniform(-0.5, 0.5, (n, 3))))
    with pytest.raises(RobotModelError, match=f"robot: cables: {n} cables, more than the {MAX_CABLES} a robot "
                                              "file may have"):
        robot_from_dict(data)
    data["cables"].pop()
    assert robot_from_dict(data).n_cables == MAX_CABLES
