"""Names and units of what taut shows people: one table for every figure and the browser view.

Every axis label, colour bar and hover text of taut's figures comes from here, so that a quantity has one
name, one symbol and one unit wherever it is drawn.  taut stores SI values (m, rad, N, s); a figure shows
angles in degrees and shares in percent (:data:`SHOWN`), and :meth:`Quantity.shown` converts.

A key is a log field or state name (``tensions``, ``psi_b``, ``x``), a summary or sweep-table column
(``tension_max``, ``psi_b_range_deg``, ``tracking_rms.z_b``, ``tension_max[2]``) or a setting a sweep runs
over (``ship.hs``, ``controller.rho``).  :func:`quantity` resolves each, and gives a quantity marked
``known=False`` (its key as its name, no unit) for what the table does not name, so that a figure of an
unforeseen column still draws; the tests check that taut's own figures use known ones only.

Symbols are written with ``_sub`` or ``_{sub}`` subscripts (``ψ_b``, ``H_s``, ``R_{d}ᵀ``):
:meth:`Quantity.label` renders them as matplotlib mathtext, :meth:`Quantity.html_label` as HTML for plotly.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import numpy as np

from taut.typing import FloatArray

#: Stored unit -> (unit shown to people, factor from stored to shown).
SHOWN: dict[str, tuple[str, float]] = {
    "rad": ("deg", 180.0 / math.pi),
    "rad/s": ("deg/s", 180.0 / math.pi),
    "rad/s^2": ("deg/s²", 180.0 / math.pi),
    "share": ("%", 100.0),
    "m/s^2": ("m/s²", 1.0),
    "1/s^2": ("1/s²", 1.0),
    "1/m^2": ("1/m²", 1.0),
    "m^3": ("m³", 1.0),
}


@dataclass(frozen=True)
class Quantity:
    """One quantity as figures show it.

    Parameters
    ----------
    name : str
        In words ("cable tension"); empty when the symbol says it all (a state's coordinate).
    symbol : str
        With ``_sub`` or ``_{sub}`` subscripts ("T", "ψ_b"); empty for a quantity without one.
    unit : str
        The unit of the stored value ("m", "rad", "N", "s", "share" for a share in [0, 1], "" for a pure
        number or a count).
    known : bool
        False for a key the table does not name (the label is the key).
    display : tuple of (str, float), optional
        The shown unit and the factor from the stored one, where this quantity departs from :data:`SHOWN`
        (a tracking error of metres shown in mm).
    entries : str
        What the entries of a list quantity run over ("of the cables"), for the label of one number reduced
        from them.
    """

    name: str
    symbol: str
    unit: str
    known: bool = True
    display: tuple[str, float] | None = None
    entries: str = ""

    @property
    def shown_unit(self) -> str:
        """The unit figures show (degrees for radians, percent for shares)."""
        return (self.display or SHOWN.get(self.unit, (self.unit, 1.0)))[0]

    @property
    def factor(self) -> float:
        """Shown value per stored value (180/π for radians shown in degrees)."""
        return (self.display or SHOWN.get(self.unit, (self.unit, 1.0)))[1]

    def shown(self, values: FloatArray | float) -> FloatArray:
        """Stored values in the shown unit.

        Parameters
        ----------
        values : ndarray or float
            In the stored unit.

        Returns
        -------
        ndarray
        """
        return np.asarray(values, dtype=float) * self.factor

    def label(self, words: bool = True) -> str:
        """Axis label for matplotlib: name, symbol (mathtext) and shown unit, "cable tension $T$ (N)".

        Parameters
        ----------
        words : bool
            Include the name in words (False: symbol and unit only, for a panel of a figure whose title
            names the quantity); a quantity without a symbol keeps its name.

        Returns
        -------
        str
        """
        return _join(self.name if words or not self.symbol else "", _mathtext(self.symbol), self.shown_unit)

    def html_label(self, words: bool = True) -> str:
        """The :meth:`label` for plotly: subscripts as HTML, "cable tension T (N)".

        Parameters
        ----------
        words : bool
            As :meth:`label`.

        Returns
        -------
        str
        """
        return _join(self.name if words or not self.symbol else "", _html(self.symbol), self.shown_unit)


def _join(name: str, symbol: str, unit: str) -> str:
    text = " ".join(part for part in (name, symbol) if part)
    return f"{text} ({unit})" if unit else text


#: A subscript of a symbol: ``_{...}`` or ``_word``.
_SUBSCRIPT = re.compile(r"_\{([^}]*)\}|_(\w+)")


def _mathtext(symbol: str) -> str:
    if not symbol:
        return ""
    body = _SUBSCRIPT.sub(lambda match: "_{" + (match[1] if match[1] is not None else match[2]) + "}", symbol)
    # mathtext drops spaces: a thin space between two factors (R R_d), none beside an operator (it has its own)
    return "$" + re.sub(r"(?<=[^\s−]) (?=[^\s−])", r"\\,", body).replace(" ", "") + "$"


def _html(symbol: str) -> str:
    return _SUBSCRIPT.sub(lambda match: f"<sub>{match[1] if match[1] is not None else match[2]}</sub>", symbol)


def _q(name: str, symbol: str, unit: str, display: tuple[str, float] | None = None, entries: str = "") -> Quantity:
    return Quantity(name, symbol, unit, display=display, entries=entries)


#: The table: key -> quantity.  Pattern keys (list elements, statistics of a state, a planar body's
#: coordinates) are resolved by :func:`quantity`.
QUANTITIES: dict[str, Quantity] = {
    # time and the allocation
    "t": _q("time", "t", "s"),
    "tensions": _q("cable tension", "T", "N"),
    "t_min": _q("lower tension limit", "T_min", "N"),
    "t_max": _q("upper tension limit", "T_max", "N"),
    "m": _q("null-space coordinate", "m", "N"),
    "wrench_residual": _q("wrench residual", "‖W T − w‖_{∞}", "N"),
    "solve_time": _q("back-end time", "", "s"),
    "allocation_time": _q("allocation time", "", "s"),
    # a spatial platform: its reference point P and its Euler angles, R = Rx(a) Ry(b) Rz(c)
    "x": _q("", "x", "m"),
    "y": _q("", "y", "m"),
    "z": _q("", "z", "m"),
    "a": _q("rotation about x", "a", "rad"),
    "b": _q("rotation about y", "b", "rad"),
    "c": _q("rotation about z", "c", "rad"),
    "position_error": _q("position error", "p − p_d", "m", display=("mm", 1e3)),
    "orientation_error": _q("orientation error", "‖log(R R_{d}ᵀ)‖", "rad"),
    "orientation": _q("orientation error", "‖log(R R_{d}ᵀ)‖", "rad"),
    "height": _q("height", "z", "m"),
    # a planar robot's frame A (y across, z down: docs/model.md)
    "y_A": _q("y in frame A", "", "m"),
    "z_A": _q("z in frame A, down", "", "m"),
    # workspaces
    "capacity_margin": _q("capacity margin", "", "N"),
    "margin": _q("tension margin", "s", "N"),
    "volume": _q("volume", "V", "m^3"),
    "sigma_min": _q("smallest singular value of W", "σ_min", ""),
    # summary.json and the sweep's table
    "tension_min": _q("least tension after the transient", "", "N", entries="of the cables"),
    "tension_max": _q("peak tension after the transient", "", "N", entries="of the cables"),
    "tension_min_whole_run": _q("least tension", "", "N", entries="of the cables"),
    "tension_max_whole_run": _q("peak tension", "", "N", entries="of the cables"),
    "negative_tension_fraction": _q("share of ticks with T < 0", "", "share", entries="of the cables"),
    "psi_b_range_deg": _q("upper-stage orientation", "ψ_b", "deg", entries="over the run"),
    "psi_b_range_deg_after_transient": _q("upper-stage orientation after the transient", "ψ_b", "deg",
                                          entries="after the transient"),
    "realtime_factor": _q("real-time factor", "", ""),
    "n_ticks": _q("ticks", "", ""),
    "ticks_below_t_min_after_transient": _q("ticks below T_min after the transient", "", ""),
    "ticks_above_t_max_after_transient": _q("ticks above T_max after the transient", "", ""),
    "allocation_time_median_s": _q("median allocation time", "", "s"),
    "allocation_time_p99_s": _q("99th percentile allocation time", "", "s"),
    "solver_time_median_s": _q("median back-end time", "", "s"),
    "solver_time_p99_s": _q("99th percentile back-end time", "", "s"),
    "wall_time_s": _q("wall time", "", "s"),
    "duration_s": _q("simulated time", "", "s"),
    "cell_wall_s": _q("cell wall time", "", "s"),
    "cell_cpu_s": _q("cell CPU time", "", "s"),
    "fraction_in_boundary_layer_after_transient": _q("share of ticks in the boundary layer after the transient",
                                                     "", "share"),
    # settings a sweep runs over
    "ship.hs": _q("significant wave height", "H_s", "m"),
    "ship.tp": _q("peak period", "T_p", "s"),
    "ship.gamma": _q("JONSWAP peak enhancement", "γ", ""),
    "ship.seed": _q("seed of the wave phases", "", ""),
    "ship.components": _q("wave components", "", ""),
    "controller.rho": _q("weight of the ψ_b term", "ρ", "1/m^2"),
    "controller.lambda": _q("sliding-surface gain", "Λ", "1/s"),
    "controller.eta": _q("reaching margin", "η", "m/s^2"),
    "controller.boundary_layer": _q("boundary layer", "Φ", "m/s"),
    "controller.psi_kp": _q("ψ_b proportional gain", "k_p", "1/s^2"),
    "controller.psi_kd": _q("ψ_b derivative gain", "k_d", "1/s"),
    "controller.kp": _q("proportional gain", "K_p", "1/s^2"),
    "controller.kd": _q("derivative gain", "K_d", "1/s"),
    "allocation.t_min": _q("lower tension limit", "T_min", "N"),
    "allocation.t_max": _q("upper tension limit", "T_max", "N"),
    "allocation.max_rate": _q("tension rate limit", "", "N"),
    "allocation.backend": _q("back-end", "", ""),
    "payload.mass": _q("payload", "", "kg"),
    "simulation.duration": _q("simulated time", "", "s"),
    "simulation.control_rate": _q("control rate", "", "Hz"),
    "simulation.substeps": _q("integrator steps per tick", "", ""),
    # the benchmark's figures (taut-bench)
    "problem_set": _q("problem set", "", ""),
    "time_per_call": _q("median time per call through taut", "", "s", display=("µs", 1e6)),
    "objective_gap": _q("worst relative objective gap to the exact optimum", "", ""),
    "success_rate": _q("verified optimal", "", "share"),
    "n_cables": _q("number of cables", "n", ""),
}

#: The allocation statuses whose shares summary.json reports (``fraction_<status>[_after_transient]``).
_STATUS = re.compile(r"fraction_(optimal|feasible|relaxed|infeasible|inaccurate|failed|singular)(_after_transient)?")
_PLANAR = re.compile(r"(y|z|psi)_([A-Za-z0-9]+)")
_ELEMENT = re.compile(r"(.+)\[(\d+)\]")
_STATISTIC = re.compile(r"tracking_(rms|max)\.(.+)")


def quantity(key: str) -> Quantity:
    """The quantity a key names (see the module docstring); ``known=False`` for one the table lacks.

    Parameters
    ----------
    key : str
        A log field, state name, summary or sweep-table column, or a setting's dotted key.

    Returns
    -------
    Quantity
    """
    if key in QUANTITIES:
        return QUANTITIES[key]
    if match := _ELEMENT.fullmatch(key):
        return quantity(match[1])
    if match := _STATUS.fullmatch(key):
        return _q(f"share of {match[1]} ticks" + (" after the transient" if match[2] else ""), "", "share")
    if match := _PLANAR.fullmatch(key):
        coordinate, body = match[1], match[2].lower()
        if coordinate == "psi":
            return _q("upper-stage orientation" if body == "b" else f"orientation of {body.upper()}",
                      f"ψ_{body}", "rad")
        return _q("", f"{coordinate}_{body}", "m")
    if match := _STATISTIC.fullmatch(key):
        state = quantity(match[2])
        if not state.known:
            return Quantity(key, "", "", known=False)
        what = "rms" if match[1] == "rms" else "largest"
        return replace(state, name=f"{what} tracking error of {state.name or match[2]}", symbol="")
    return Quantity(key, "", "", known=False)


def label(key: str, words: bool = True) -> str:
    """:meth:`Quantity.label` of ``quantity(key)``.

    Parameters
    ----------
    key : str
        As :func:`quantity`.
    words : bool
        As :meth:`Quantity.label`.

    Returns
    -------
    str
    """
    return quantity(key).label(words)


#: The words of a reduction of a list quantity to one number (the sweep's ``reduce``).
REDUCTIONS = {"min": "least", "max": "largest", "absmax": "largest magnitude"}


def reduced_label(key: str, reduce: str | None) -> str:
    """Label of a list quantity reduced to one number: "peak tension after the transient, largest of the
    cables (N)", "largest |ψ_b| over the run (deg)"; :func:`label` when ``reduce`` is None.

    Parameters
    ----------
    key : str
        As :func:`quantity`.
    reduce : str, optional
        ``min``, ``max`` or ``absmax`` (:data:`REDUCTIONS`).

    Returns
    -------
    str
    """
    q = quantity(key)
    if reduce is None:
        return q.label()
    if reduce == "absmax" and q.symbol:
        # the magnitude of a symbol reads shorter than the words: "largest |ψ_b| over the run (deg)"
        return _join(" ".join(part for part in ("largest", _mathtext(f"|{q.symbol}|"), q.entries) if part), "",
                     q.shown_unit)
    words = " ".join(part for part in (REDUCTIONS[reduce], q.entries) if part)
    return _join(f"{_join(q.name, _mathtext(q.symbol), '')}, {words}", "", q.shown_unit)
