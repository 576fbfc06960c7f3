"""Figures of merit of a closed-loop run (``summary.json`` of ``taut simulate``).

:class:`RunSummary` takes the run chunk by chunk (the closed loop feeds it each
log chunk as it is written, so a run of any length is summarised without
keeping its ticks: it holds per-cable and per-state running extrema and sums,
status counts and the two per-tick time series whose median and 99th
percentile it reports, 16 bytes per tick); :func:`summarize` feeds it a whole
log.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from taut.sim.log import SimulationLog

#: The tick statuses counted (``feasible``: a method that does not optimise; ``singular``: no problem at that pose).
STATUSES = ("optimal", "feasible", "relaxed", "infeasible", "inaccurate", "failed", "singular")
#: Statuses whose tensions are not a verified solution of the tick's problem: after the transient, a run is unhealthy.
UNVERIFIED = ("relaxed", "infeasible", "inaccurate", "failed", "singular")
#: ``stop_reason`` of a run ended by its ``stop`` callable (not a failure of the run).
INTERRUPTED = "interrupted"
#: Ticks per slice when :func:`summarize` feeds a whole log.
_SLICE = 65536


def summarize(log: SimulationLog, wall_time: float | None = None) -> dict[str, Any]:
    """Summary of a run.

    Keys (statistics "after the transient" use ticks with ``t >= transient``):

    ``tension_min``, ``tension_max``
        Per cable, N, after the transient.
    ``tension_min_whole_run``, ``tension_max_whole_run``
        Per cable, N, over every tick (the reaching transient's peaks included).
    ``fraction_optimal``, ``fraction_feasible``, ``fraction_relaxed``, ``fraction_infeasible``,
    ``fraction_inaccurate``, ``fraction_failed``, ``fraction_singular``
        Share of all ticks with that allocation status (``..._after_transient`` too);
        ``feasible`` is the status of the methods that do not optimise (the
        interval rule, the classic closed forms).
    ``ticks_below_t_min_after_transient``, ``ticks_above_t_max_after_transient``
        Ticks after the transient with some tension below its ``t_min`` (above its
        ``t_max``), 1e-6 N slack; the limits are one for all cables or one per cable.
    ``negative_tension_fraction``
        Per cable, share of all ticks with T < 0.
    ``psi_b_range_deg``, ``psi_b_range_deg_after_transient``
        [min, max] of psi_b over the run and after the transient, degrees.
    ``tracking_rms``, ``tracking_max``
        Per state name, |x - x_d| after the transient, in the unit ``tracking_units``
        gives for that name (m or rad); for a run that logs its own ``tracking_error``
        (a spatial platform: the position error and the orientation error angle
        ``|log(R R_d^T)|``), per name of ``tracking_names`` (``x``, ``y``, ``z`` in m,
        ``orientation`` in rad).
    ``transient_s``
    ``allocation_time_median_s``, ``allocation_time_p99_s``
        The whole allocation of a tick (problem construction, back-end,
        verification, LP and fallback), s.
    ``solver_time_median_s``, ``solver_time_p99_s``
        The back-end call alone (``AllocationResult.solve_time``), s.
    ``realtime_factor``
        Simulated time / wall time (> 1: faster than real time).
    ``tracking_bound``
        Per tracking name, the controller's bound on the error after the transient, in its unit (sliding
        mode: the boundary layer over lambda; none for computed torque).
    ``healthy``, ``health_reasons``
        False, with one line per reason, when some tick after the transient has no verified allocation
        (relaxed, infeasible, inaccurate, failed, singular), a tracking error after the transient exceeds
        ``tracking_bound``, or the run stopped early for any reason but ``stop`` (an interrupted run is judged
        on the ticks it ran); True with no reasons otherwise.
    ``backend``, ``completed``, ``stop_reason``, ``duration_s``, ``wall_time_s``, ``n_ticks``

    A figure of a run that blew up may be non-finite (inf, NaN): it is kept as
    it is, and ``summary.json`` holds it as :mod:`taut.io` writes non-finite
    numbers; a figure that does not exist (no ticks to time) is None.

    Parameters
    ----------
    log : SimulationLog
        The run's log.
    wall_time : float, optional
        The run's wall time, s (for ``realtime_factor``).

    Returns
    -------
    dict
    """
    summary = RunSummary(log.metadata)
    n_ticks = len(log)
    for start in range(0, n_ticks, _SLICE):
        summary.add({key: log[key][start:start + _SLICE] for key in summary.fields if key in log})
    return summary.result(log.metadata, wall_time)


class _Window:
    """Running statistics over the ticks of one time window (after the transient, or the whole run)."""

    fields = ("tensions", "x", "x_d", "sliding", "tracking_error")

    def __init__(self) -> None:
        self.ticks = 0
        self.status_counts = dict.fromkeys(STATUSES, 0)
        self.tension_min: NDArray[Any] | None = None
        self.tension_max: NDArray[Any] | None = None
        self.below_t_min = 0
        self.above_t_max = 0
        self.squared_error: NDArray[Any] | None = None
        self.max_error: NDArray[Any] | None = None
        self.in_boundary_layer = 0

    def add(self, chunk: Mapping[str, NDArray[Any]], status: NDArray[Any], t_min: NDArray[Any], t_max: NDArray[Any],
            boundary_layer: NDArray[Any] | None) -> None:
        if not len(status):
            return
        self.ticks += len(status)
        for name in STATUSES:
            self.status_counts[name] += int(np.sum(status == name))
        tensions = chunk["tensions"]
        low, high = tensions.min(axis=0), tensions.max(axis=0)
        self.tension_min = low if self.tension_min is None else np.minimum(self.tension_min, low)
        self.tension_max = high if self.tension_max is None else np.maximum(self.tension_max, high)
        # The limits: one for every cable or one per cable, -inf and inf where there is none.
        self.below_t_min += int(np.sum(np.any(tensions < t_min - 1e-6, axis=1)))
        self.above_t_max += int(np.sum(np.any(tensions > t_max + 1e-6, axis=1)))
        error = np.abs(chunk["tracking_error"] if "tracking_error" in chunk else chunk["x"] - chunk["x_d"])
        squared, worst = np.sum(error ** 2, axis=0), error.max(axis=0)
        self.squared_error = squared if self.squared_error is None else self.squared_error + squared
        self.max_error = worst if self.max_error is None else np.maximum(self.max_error, worst)
        if boundary_layer is not None:
            self.in_boundary_layer += int(np.sum(np.all(np.abs(chunk["sliding"]) <= boundary_layer, axis=1)))


def _widen(known: tuple[float, float] | None, values: NDArray[Any]) -> tuple[float, float] | None:
    """``(min, max)`` of ``known`` and the finite ``values`` (None while there is none)."""
    if not np.any(np.isfinite(values)):
        return known
    low, high = float(np.nanmin(values)), float(np.nanmax(values))
    return (low, high) if known is None else (min(known[0], low), max(known[1], high))


class RunSummary:
    """The figures of :func:`summarize`, accumulated over a run's chunks in tick order.

    Parameters
    ----------
    metadata : mapping
        The run description (``transient``, ``t_min``, ``t_max``, ``dof_names``
        and ``dof_units`` or ``tracking_names`` and ``tracking_units``,
        ``boundary_layer``, ``control_rate``); see :mod:`taut.sim.log`.
    """

    #: The log fields it reads.
    fields = ("t", "tensions", "status", "psi_b", "x", "x_d", "sliding", "tracking_error", "allocation_time",
              "solve_time")

    def __init__(self, metadata: Mapping[str, Any]) -> None:
        self.transient = float(metadata.get("transient", 0.0))
        self.t_min = np.asarray(metadata.get("t_min", -math.inf), dtype=float)
        self.t_max = np.asarray(metadata.get("t_max", math.inf), dtype=float)
        phi = metadata.get("boundary_layer")
        self.boundary_layer = None if phi is None else np.asarray(phi, float)
        self.after, self.whole = _Window(), _Window()
        self.psi_after: tuple[float, float] | None = None
        self.first_times: list[float] = []        # t of the first two ticks (the period, without control_rate)
        self.t_last = 0.0
        self.negative: NDArray[Any] | None = None
        self.psi_range: tuple[float, float] | None = None
        self.times: dict[str, list[NDArray[Any]]] = {"allocation_time": [], "solve_time": []}

    def add(self, chunk: Mapping[str, NDArray[Any]]) -> None:
        """Take the next ticks (field -> array, the fields of :attr:`fields`).

        Parameters
        ----------
        chunk : Mapping
            Field -> array of the chunk's ticks.
        """
        t = np.asarray(chunk["t"])
        if not t.size:
            return
        with np.errstate(over="ignore", invalid="ignore"):
            self._add(chunk, t)

    def _add(self, chunk: Mapping[str, NDArray[Any]], t: NDArray[Any]) -> None:
        self.first_times.extend(t[:2 - len(self.first_times)].tolist())
        self.t_last = float(t[-1])
        status = chunk["status"].astype(str)
        after = t >= self.transient
        self.whole.add(chunk, status, self.t_min, self.t_max, self.boundary_layer)
        self.after.add({key: chunk[key][after] for key in _Window.fields if key in chunk}, status[after],
                       self.t_min, self.t_max, self.boundary_layer)
        negative = np.sum(chunk["tensions"] < 0.0, axis=0)
        self.negative = negative if self.negative is None else self.negative + negative
        self.psi_range = _widen(self.psi_range, chunk["psi_b"])
        self.psi_after = _widen(self.psi_after, chunk["psi_b"][after])
        allocated = status != "singular"
        for key, values in self.times.items():
            values.append(np.asarray(chunk[key])[allocated])

    def result(self, metadata: Mapping[str, Any], wall_time: float | None = None) -> dict[str, Any]:
        """The summary (the keys of :func:`summarize`); ``metadata`` gives ``completed`` and ``stop_reason``.

        Parameters
        ----------
        metadata : Mapping
            The run's final metadata.
        wall_time : float, optional
            The run's wall time, s (for ``realtime_factor``).

        Returns
        -------
        dict
        """
        with np.errstate(over="ignore", invalid="ignore"):
            return self._result(metadata, wall_time)

    def _result(self, meta: Mapping[str, Any], wall_time: float | None) -> dict[str, Any]:
        if "tracking_names" in meta:     # a run that logs its own tracking error (a spatial platform)
            names, units = list(meta["tracking_names"]), list(meta["tracking_units"])
        else:
            names = list(meta.get("dof_names", []))
            units = list(meta.get("dof_units", [""] * len(names)))
        whole = self.whole
        n_ticks = whole.ticks
        out: dict[str, Any] = {"backend": meta.get("backend"), "completed": bool(meta.get("completed", False)),
                               "stop_reason": meta.get("stop_reason", ""), "n_ticks": n_ticks,
                               "transient_s": self.transient}
        if n_ticks == 0:
            out.update(duration_s=0.0, realtime_factor=None)
            return out
        if "control_rate" in meta:
            dt = 1.0 / float(meta["control_rate"])
        else:
            dt = self.first_times[1] - self.first_times[0] if len(self.first_times) == 2 else 0.0
        duration = float(self.t_last + dt)
        after = self.after
        if not after.ticks:
            # A run shorter than the transient: the "after transient" figures cover the whole run, say so.
            after = whole
            out["transient_s"] = 0.0
        for name in STATUSES:
            out[f"fraction_{name}"] = whole.status_counts[name] / n_ticks
            out[f"fraction_{name}_after_transient"] = after.status_counts[name] / after.ticks
        assert after.tension_min is not None and after.tension_max is not None
        assert whole.tension_min is not None and whole.tension_max is not None
        out["tension_min"] = after.tension_min.tolist()
        out["tension_max"] = after.tension_max.tolist()
        out["tension_min_whole_run"] = whole.tension_min.tolist()
        out["tension_max_whole_run"] = whole.tension_max.tolist()
        assert self.negative is not None
        out["negative_tension_fraction"] = (self.negative / n_ticks).tolist()
        out["ticks_below_t_min_after_transient"] = after.below_t_min
        out["ticks_above_t_max_after_transient"] = after.above_t_max
        psi_after = self.psi_after if self.after.ticks else self.psi_range      # as the other figures: see above
        for key, extent in (("psi_b_range_deg", self.psi_range), ("psi_b_range_deg_after_transient", psi_after)):
            out[key] = [float(np.degrees(v)) for v in extent] if extent is not None else None
        assert after.squared_error is not None and after.max_error is not None
        rms = np.sqrt(after.squared_error / after.ticks)
        out["tracking_rms"] = {name: float(v) for name, v in zip(names, rms)}
        out["tracking_max"] = {name: float(v) for name, v in zip(names, after.max_error)}
        out["tracking_units"] = dict(zip(names, units))
        for key, field in (("allocation_time", "allocation_time"), ("solver_time", "solve_time")):
            times = np.concatenate(self.times[field])
            out[f"{key}_median_s"] = float(np.median(times)) if times.size else None
            out[f"{key}_p99_s"] = float(np.percentile(times, 99)) if times.size else None
        wall = wall_time if wall_time is not None else meta.get("wall_time_s")
        out["duration_s"] = duration
        out["wall_time_s"] = float(wall) if wall is not None else None
        out["realtime_factor"] = duration / float(wall) if wall else None
        if self.boundary_layer is not None:
            out["fraction_in_boundary_layer_after_transient"] = after.in_boundary_layer / after.ticks
        bounds = {name: float(value) for name, value in meta.get("tracking_bound", {}).items() if name in names}
        out["tracking_bound"] = bounds
        reasons = self._health(out, names, units, bounds)
        out.update(healthy=not reasons, health_reasons=reasons)
        return out

    def _health(self, out: Mapping[str, Any], names: list[str], units: list[str],
                bounds: Mapping[str, float]) -> list[str]:
        """Why the run is not healthy (``summarize``'s ``healthy``), from the ticks after the transient only."""
        reasons = []
        if not out["completed"] and out["stop_reason"] != INTERRUPTED:
            reasons.append(f"stopped early: {out['stop_reason'] or 'not every tick ran'}")
        after = self.after
        unverified = {name: after.status_counts[name] for name in UNVERIFIED if after.status_counts[name]}
        if unverified:
            count = sum(unverified.values())
            reasons.append(f"{count} of the {after.ticks} ticks after the transient ({count / after.ticks:.1%}) have "
                           "no verified allocation: " + ", ".join(f"{k} {v}" for k, v in unverified.items()))
        if after.ticks and after.max_error is not None:
            unit = dict(zip(names, units))
            for name, worst in zip(names, after.max_error):
                if name in bounds and not worst <= bounds[name]:
                    reasons.append(f"tracking error of {name} up to {worst:.3g} {unit[name]} after the transient, "
                                   f"beyond the controller's bound {bounds[name]:.3g} {unit[name]} (boundary layer "
                                   "over lambda)")
        return reasons
