"""What the machine is doing while something is measured: the load averages, read once here for every
measurement of the library (``python -m taut.sweep.speed``, ``python -m taut.workspace.speed``), so that
each timing is reported beside the load it ran under (the machine is shared)."""

from __future__ import annotations

import os


def load_average() -> list[float] | None:
    """The 1-, 5- and 15-minute load averages (``uptime``), to 2 decimals; None where the system has none.

    Returns
    -------
    list of float or None
    """
    try:
        return [round(value, 2) for value in os.getloadavg()]
    except OSError:
        return None
