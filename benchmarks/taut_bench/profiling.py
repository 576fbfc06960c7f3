"""cProfile of a callable, as a JSON-ready table of the functions with the most own time."""

from __future__ import annotations

import cProfile
import io
import pstats
from collections.abc import Callable
from typing import Any


def top_functions(call: Callable[[], Any], calls: int = 1, top: int = 15) -> list[dict[str, Any]]:
    """Run ``call`` ``calls`` times under cProfile; the ``top`` functions by own time, us per call of ``call``.

    cProfile's own overhead inflates functions that are called often; the
    table says where the time goes, the direct timings say how much.

    Parameters
    ----------
    call : callable
        The call to profile (no arguments).
    calls : int
        How many times to run it.
    top : int
        How many functions to return.

    Returns
    -------
    list of dict
        ``function``, ``calls``, ``own_us_per_solve`` and
        ``cumulative_us_per_solve`` (us per call of ``call``), by own time.
    """
    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(calls):
        call()
    profiler.disable()
    stats = pstats.Stats(profiler, stream=io.StringIO())
    rows = []
    for (filename, line, function), (_, count, own, cumulative, _) in stats.stats.items():  # type: ignore[attr-defined]
        where = filename.split("site-packages/")[-1].split("src/")[-1]
        rows.append({"function": f"{where}:{line}({function})", "calls": count,
                     "own_us_per_solve": own / calls * 1e6, "cumulative_us_per_solve": cumulative / calls * 1e6})
    rows.sort(key=lambda row: row["own_us_per_solve"], reverse=True)
    return rows[:top]
