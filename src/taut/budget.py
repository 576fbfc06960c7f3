"""Size estimates before large work: memory and time, against a budget, refused past it unless asked.

``taut workspace`` and ``taut sweep`` estimate what a request will take before they start (their own
:func:`~taut.workspace.grid.workspace_estimate` and :func:`~taut.sweep.cells.sweep_estimate`) and refuse,
with the estimate in one line, a request beyond the budget: more memory than :data:`MEMORY_SHARE` of what the
machine has available now (``MemAvailable`` of ``/proc/meminfo``; the physical memory elsewhere), or more
time than :data:`TIME_BUDGET_S`.  ``--allow-large`` runs it anyway.  The estimates are rough (a factor of two
either way); what they must not do is let a request that cannot fit start and fail an hour or 4 GB later.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from taut.errors import WorkBudgetError

#: Share of the memory available at the start that a request may plan to use.
MEMORY_SHARE = 0.5

#: Wall time a request may be estimated to take without ``--allow-large``, s.
TIME_BUDGET_S = 3600.0

#: The option that runs a request beyond the budget.
ALLOW_FLAG = "--allow-large"


def available_memory() -> float:
    """Bytes of memory available to a new allocation now (Linux: ``MemAvailable``; else the physical memory).

    Returns
    -------
    float
        Bytes (inf if the machine does not say).
    """
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return math.inf


def format_bytes(count: float) -> str:
    """``1.2 GB``, ``470 MB``, ``3.1e+04 TB``: bytes for a message.

    Parameters
    ----------
    count : float
        Bytes.

    Returns
    -------
    str
    """
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if count >= size:
            return f"{count / size:.3g} {unit}"
    return f"{count:.0f} B"


def format_seconds(seconds: float) -> str:
    """``20 s``, ``14 min``, ``3.2 h``, ``1.4e+05 days`` (from 2 days on): a duration for a message.

    Parameters
    ----------
    seconds : float
        s.

    Returns
    -------
    str
    """
    for unit, size, start in (("days", 86400.0, 172800.0), ("h", 3600.0, 3600.0), ("min", 60.0, 60.0)):
        if seconds >= start:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.2g} s"


@dataclass(frozen=True)
class Estimate:
    """What a request is estimated to take.

    Parameters
    ----------
    what : str
        The request's size in words ("915 750 cells x 1 orientation").
    memory : float
        Peak memory, bytes.
    seconds : float
        Wall time, s (NaN: not estimated).
    """

    what: str
    memory: float
    seconds: float

    def amounts(self) -> str:
        """``about <memory> of memory and <time>``."""
        time = "" if math.isnan(self.seconds) else f" and {format_seconds(self.seconds)}"
        return f"about {format_bytes(self.memory)} of memory{time}"

    def text(self) -> str:
        """``<what>: about <memory> of memory and <time>``."""
        return f"{self.what}: {self.amounts()}"


def check_budget(estimate: Estimate, allow: bool = False, *, memory_budget: float | None = None,
                 time_budget: float = TIME_BUDGET_S) -> None:
    """Refuse an estimate beyond the budget unless ``allow``.

    Parameters
    ----------
    estimate : Estimate
        What the request would take.
    allow : bool
        ``--allow-large``: never refuse.
    memory_budget : float, optional
        Bytes (default: :data:`MEMORY_SHARE` of :func:`available_memory`).
    time_budget : float
        s.

    Raises
    ------
    WorkBudgetError
        The estimate, the budget it exceeds and the option that runs it anyway.
    """
    if allow:
        return
    memory = MEMORY_SHARE * available_memory() if memory_budget is None else memory_budget
    over = []
    if not estimate.memory <= memory:
        over.append(f"{format_bytes(memory)} of memory ({MEMORY_SHARE:.0%} of what is available)")
    if not math.isnan(estimate.seconds) and not estimate.seconds <= time_budget:
        over.append(format_seconds(time_budget))
    if over:
        raise WorkBudgetError(f"{estimate.text()}, beyond the budget of {' and '.join(over)}; {ALLOW_FLAG} "
                              "runs it anyway")
