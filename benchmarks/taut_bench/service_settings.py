"""The sizes of a ``taut bench --service`` run and the problems it sends (:mod:`taut_bench.service`)."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from taut.allocation.problem import AllocationProblem
from taut.settings import SettingsTable
from taut_bench.metrics import time_summary

#: A reply later than this after its request is late for a 1 kHz loop, s.
LATE_S = 1e-3


class ServiceBenchSettings(SettingsTable):
    """Sizes of one ``taut bench --service`` run (``--quick`` shrinks them)."""

    backend: str = Field("daqp", description="the back-end every session and the in-process allocator use")
    ticks: int = Field(150, ge=1, description="crane problems taken from the closed loop")
    rounds: int = Field(40, ge=1, description="passes over the ticks in the interleaved round trips (part 1)")
    hot_burst: int = Field(50, ge=2, description="ticks each path solves back to back in the hot loop of part 1")
    throughput_s: float = Field(5.0, gt=0.0, description="duration of each throughput run (part 2), s")
    client_counts: tuple[int, ...] = Field((1, 4, 16), min_length=1,
                                           description="client processes of the throughput runs")
    paced_s: float = Field(60.0, gt=0.0, description="duration of each paced run (part 3), s")
    paced_clients: tuple[int, ...] = Field((1, 4), min_length=1, description="client processes of the paced runs")
    rate_hz: float = Field(1000.0, gt=0.0, description="request rate of each paced client, Hz")
    baseline: str | None = Field(None, description="another tree's src folder: its taut serve is measured over ipc "
                                                   "in the same loops as this one's (path 'ipc (baseline)')")

    @classmethod
    def quick(cls, backend: str = "daqp") -> ServiceBenchSettings:
        """The ``--quick`` sizes: 40 ticks, 5 rounds, 1 s throughput runs of 1 and 4 clients, one 2 s paced client.

        Parameters
        ----------
        backend : str
            The back-end.

        Returns
        -------
        ServiceBenchSettings
        """
        return cls(backend=backend, ticks=40, rounds=5, hot_burst=20, throughput_s=1.0, client_counts=(1, 4),
                   paced_s=2.0, paced_clients=(1,))


#: The round-trip path of the server started from ``ServiceBenchSettings.baseline``.
BASELINE = "ipc (baseline)"


def crane_problems(ticks: int) -> list[AllocationProblem]:
    """``ticks`` consecutive 5x6 problems of the crane closed loop from t = 0.5 s (the bench set).

    Parameters
    ----------
    ticks : int
        How many.

    Returns
    -------
    list of AllocationProblem

    Raises
    ------
    RuntimeError
        The set holds no problem (its closed loop logged no tick).
    """
    from taut_bench.sets.trajectory import build

    problems = [item.problem for item in build("crane-trajectory", ticks, 0.5, 0).problems]
    if not problems:
        raise RuntimeError("the crane-trajectory set built no problems (its closed loop logged no tick)")
    return problems


def fresh_copy(problem: AllocationProblem) -> AllocationProblem:
    """The same problem as a new object: nothing cached from an earlier solve.

    Parameters
    ----------
    problem : AllocationProblem
        The problem to copy.

    Returns
    -------
    AllocationProblem
    """
    return AllocationProblem(W=problem.W, w=problem.w, t_min=problem.t_min, t_max=problem.t_max,
                             weights=problem.weights, t_ref=problem.t_ref, terms=problem.terms)


def summary_us(seconds: list[float] | np.ndarray) -> dict[str, float]:
    """:func:`~taut_bench.metrics.time_summary` of durations given in s (the summary is in us).

    Parameters
    ----------
    seconds : list of float or ndarray
        Durations, s.

    Returns
    -------
    dict
    """
    return time_summary(np.asarray(seconds, dtype=float) * 1e6)
