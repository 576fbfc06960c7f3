"""The arrays of one closed-loop tick as one float row, and the log's chunks made of such rows.

A tick of :func:`taut.sim.closed_loop.run_closed_loop` goes through its
stages in order — the state the controller sees, the reference, the
controller's request, the allocation, the log, the plant — and each stage
reads what the earlier ones wrote into the tick's row and writes its own part:

``t`` | ``state`` | ``reference`` | ``request`` | ``tensions`` | ``solve_time``, ``allocation_time``,
``wrench_residual``, ``m_lo``, ``m_hi``, ``m``

(the state as the plant gives it; the reference packed by the robot kind's
:class:`~taut.sim.records.Record`; the request packed by
:class:`~taut.control.controller.RequestLayout`).  A compiled controller writes
its request straight into the row and the allocator reads W, w and the term
from it, so nothing is copied between stages; a Python controller's request is
packed into it.  :class:`TickLog` keeps the rows of one log chunk in a block and
turns the block into the chunk's columns (the fields of
:mod:`taut.sim.log`) when it is full: the log's append is one row copy.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from taut.control.controller import RequestLayout
from taut.sim.log import LogWriter
from taut.typing import FloatArray

#: The allocation's scalars after the tensions, in the row's order.
OUTCOME = ("solve_time", "allocation_time", "wrench_residual", "m_lo", "m_hi", "m")

#: ``columns(rows, status)``: the log fields of a block of rows, in the log's order.
Columns = Callable[[FloatArray, list[str]], dict[str, NDArray[np.generic]]]


class TickRow:
    """One tick's row and views of its parts (module docstring).

    Parameters
    ----------
    state_size : int
        The plant state's length.
    reference_size : int
        The packed reference's length.
    request : RequestLayout
        The packed request's layout.
    """

    def __init__(self, state_size: int, reference_size: int, request: RequestLayout) -> None:
        self.request_layout = request
        cables = request.cables
        starts = np.cumsum([0, 1, state_size, reference_size, request.size, cables, len(OUTCOME)])
        self.width = int(starts[-1])
        self.row = np.zeros(self.width)
        part = [slice(int(a), int(b)) for a, b in itertools.pairwise(starts)]
        #: Where each part sits in the row.
        self.parts = dict(zip(("t", "state", "reference", "request", "tensions", "outcome"), part))
        self.state = self.row[part[1]]
        self.reference = self.row[part[2]]
        self.request = self.row[part[3]]
        self.tensions = self.row[part[4]]
        #: The request's parts (:meth:`RequestLayout.views`), views of the row.
        self.views = request.views(self.request)
        self.outcome = self.row[part[5]]

    def set_outcome(self, tensions: FloatArray, solve_time: float, allocation_time: float, wrench_residual: float,
                    null_interval: tuple[float, float] | None, null_coordinate: float | None) -> None:
        """Write the allocation's part of the row.

        Parameters
        ----------
        tensions : (n,) array
            N.
        solve_time, allocation_time : float
            The back-end call and the whole allocation, s.
        wrench_residual : float
            ``||W T - w||_inf``.
        null_interval, null_coordinate : optional
            For r = 1 the interval of the null-space coordinate and the coordinate (the paper's ``m``,
            eq. 34; the log's ``m_interval`` and ``m`` columns), N; None gives NaN.
        """
        self.tensions[...] = tensions
        outcome = self.outcome
        outcome[0], outcome[1], outcome[2] = solve_time, allocation_time, wrench_residual
        outcome[3], outcome[4] = (math.nan, math.nan) if null_interval is None else null_interval
        outcome[5] = math.nan if null_coordinate is None else null_coordinate


class TickLog:
    """The rows of the ticks not yet written, one log chunk at a time.

    Parameters
    ----------
    row : TickRow
        The row the stages write.
    capacity : int
        Ticks per chunk (the writer's ``flush_every``).
    columns : callable
        ``columns(rows, status)``: the chunk's fields from its rows (``(K, width)``) and statuses.
    writer : LogWriter
        Where the chunks go.
    """

    def __init__(self, row: TickRow, capacity: int, columns: Columns, writer: LogWriter) -> None:
        self.row = row
        self.block = np.empty((capacity, row.width))
        self.status: list[str] = []
        self.extras: list[dict[str, Any]] = []
        self.columns = columns
        self.writer = writer

    def commit(self, status: str, extra: dict[str, Any] | None = None, copied: bool = False) -> None:
        """Keep the row as the next tick, with its allocation ``status``; a full block becomes a chunk.

        Parameters
        ----------
        status : str
            The allocation's status (or ``"singular"``).
        extra : dict, optional
            The tick's fields beyond the row (a sensing stage's estimate), the same keys every tick.
        copied : bool
            The row is in the block already, as its next row (:func:`taut.sim.between.planar_between`).
        """
        count = len(self.status)
        if not copied:
            self.block[count] = self.row.row
        self.status.append(status)
        if extra is not None:
            self.extras.append(extra)
        if count + 1 == self.block.shape[0]:
            self.flush()

    def flush(self) -> None:
        """Hand the ticks kept so far to the writer as one chunk."""
        if self.status:
            fields = self.columns(self.block[:len(self.status)], self.status)
            for key in self.extras[0] if self.extras else ():
                fields[key] = np.asarray([extra[key] for extra in self.extras])
            self.writer.write_chunk(fields)
            self.status, self.extras = [], []
