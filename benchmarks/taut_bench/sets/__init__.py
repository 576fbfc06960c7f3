"""The benchmark problem sets, each reproducible from a seed.

``build_set(name, sizes, seed)`` builds one of :data:`taut_bench.suite.SET_NAMES`
at the sizes of a suite file.
"""

from __future__ import annotations

from taut.errors import ConfigError
from taut_bench.problems import ProblemSet
from taut_bench.suite import SET_NAMES, SetSizes


def build_set(name: str, sizes: SetSizes, seed: int) -> ProblemSet:
    """Build set ``name`` at the suite's sizes.

    Parameters
    ----------
    name : str
        One of :data:`~taut_bench.suite.SET_NAMES`.
    sizes : SetSizes
        The suite's ``[sets]`` tables.
    seed : int
        The suite's seed.

    Raises
    ------
    ConfigError
        Unknown set name.
    """
    from taut_bench.sets import random_dense, redundancy_two, spatial, static_grid, trajectory

    if name not in SET_NAMES:
        raise ConfigError(f"unknown problem set {name!r}; choose from {list(SET_NAMES)}")
    if name == "random-dense":
        return random_dense.build(sizes.random_dense.per_shape, seed)
    if name == "n+2":
        return redundancy_two.build(sizes.n_plus_2.per_group, seed)
    if name == "static-grid":
        ny, nz = sizes.static_grid.grid
        return static_grid.build(ny, nz, seed, sizes.static_grid.t_max)
    if name == "spatial-8":
        return spatial.build(sizes.spatial_8.ticks, seed)
    recording = sizes.crane_trajectory if name == "crane-trajectory" else sizes.paper_trajectory
    return trajectory.build(name, recording.ticks, recording.skip, seed, recording.t_max)
