"""Figures of a closed-loop run (matplotlib, Agg back-end), after the paper's Figs. 4-8; for a spatial robot
also its tracking error and a 3-D picture of frame, cables, platform and path.

Every label comes from :mod:`taut.quantities` (angles in degrees).  A start-up transient whose peaks dwarf
the rest of the run (the crane's reaching phase) gets a panel of its own, so that it does not set the scale
of the run after it; the split is the run's ``transient`` (the summary's statistics "after the transient"
use the same one).  matplotlib is imported when a figure is made, so that :data:`FIGURES` can be read
without it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from taut.atomic import save_figure
from taut.figures import draw_cables, draw_frame, draw_platform, equal_box, legend_outside, new_figure
from taut.quantities import label, quantity
from taut.sim.log import SimulationLog
from taut.typing import FloatArray

#: The figures of a run, by file name (what :func:`plot_run` writes; a run has those it has data for).
FIGURES = ("states.png", "tensions.png", "null_space.png", "psi_b.png", "tracking.png", "scene.png")

#: A start-up peak this many times the largest value after the transient gets a panel of its own.
TRANSIENT_PEAK_RATIO = 1.25

#: The paper's band for the upper stage's orientation (section 4), degrees.
PSI_B_BAND_DEG = 20.0


def _title(log: SimulationLog, what: str) -> str:
    meta = log.metadata
    return f"{meta.get('scenario') or 'run'}: {what} ({meta.get('mode')}, back-end {meta.get('backend')})"


def _symlog_if_spiky(ax: Any, values: FloatArray, unit: str) -> str:
    """Symmetric-log y axis when a few spikes (near-singular poses) dwarf the typical values.

    Returns the note for the panel's title ("" when the axis stays linear).
    """
    magnitude = np.abs(values[np.isfinite(values)])
    if magnitude.size == 0:
        return ""
    typical = float(np.percentile(magnitude, 90))
    if typical > 0 and magnitude.max() > 50.0 * typical:
        ax.set_yscale("symlog", linthresh=typical)
        return f"symlog scale, linear below {typical:.3g} {unit}"
    return ""


def _start_up_split(log: SimulationLog, values: FloatArray) -> float | None:
    """The transient's end (s) when the run's start-up peaks dwarf what follows, else None."""
    transient = float(log.metadata.get("transient", 0.0))
    t = log["t"]
    after = t >= transient
    if transient <= 0.0 or after.all() or not after.any():
        return None
    late = np.abs(values[after][np.isfinite(values[after])])
    early = np.abs(values[~after][np.isfinite(values[~after])])
    if late.size == 0 or early.size == 0:
        return None
    return transient if early.max() > TRANSIENT_PEAK_RATIO * late.max() else None


def _time_panels(fig: Any, log: SimulationLog, values: FloatArray, unit: str) -> list[tuple[Any, np.ndarray]]:
    """One panel over the whole run, or a narrow start-up panel beside the run after the transient.

    Returns (axes, mask of the ticks it shows) per panel.
    """
    t = log["t"]
    split = _start_up_split(log, values)
    if split is None:
        return [(fig.subplots(), np.ones(len(t), dtype=bool))]
    early_ax, late_ax = fig.subplots(1, 2, width_ratios=[1, 4])
    early_ax.set_title(f"start-up, t < {split:g} s", fontsize=9, loc="left")
    late_ax.set_title(f"after the transient (own scale; start-up peak {np.nanmax(np.abs(values)):.4g} {unit})",
                      fontsize=9, loc="left")
    # The start-up panel shows the first tick after the transient too, so that its curves meet the other's.
    first_after = int(np.argmax(t >= split))
    early = np.arange(len(t)) <= first_after
    return [(early_ax, early), (late_ax, t >= split)]


def _states_figure(log: SimulationLog) -> Any:
    """States (solid) against the desired trajectory (dashed), one panel per state (Figs. 4 and 6)."""
    names = log.metadata["dof_names"]
    controlled = set(log.metadata.get("controlled", range(len(names))))
    t = log["t"]
    columns = 3
    rows = math.ceil(len(names) / columns)
    fig = new_figure(4.0 * columns, 2.6 * rows + 0.4)
    axes = fig.subplots(rows, columns, sharex=True, squeeze=False)
    for i, name in enumerate(names):
        ax, q = axes.flat[i], quantity(name)
        ax.plot(t, q.shown(log["x"][:, i]), label="actual", lw=1.2)
        if i in controlled:
            ax.plot(t, q.shown(log["x_d"][:, i]), "--", label="desired", lw=1.0)
        ax.set_title(" ".join(part for part in (q.name, "" if i in controlled else "(not controlled)") if part),
                     fontsize=9, loc="left")
        ax.set_ylabel(q.label(words=False))
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel(label("t"))
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    fig.legend(*axes.flat[0].get_legend_handles_labels(), loc="outside upper right", fontsize=8, ncols=2,
               frameon=False)
    fig.suptitle(_title(log, "states and desired trajectory"), fontsize=11)
    return fig


def _limit_lines(axes: list[Any], log: SimulationLog, values: FloatArray) -> list[Any]:
    """T_min and T_max lines on every panel where they are on the data's scale; a legend entry saying
    so for one that is not (a T_max far above the tensions would set the scale otherwise)."""
    from matplotlib.lines import Line2D

    handles = []
    top = float(np.nanmax(values)) if np.any(np.isfinite(values)) else 0.0
    for key, style in (("t_min", "--"), ("t_max", ":")):
        levels = np.atleast_1d(np.asarray(log.metadata.get(key, math.nan), dtype=float))
        # One line per distinct limit (the limits are one for all cables or one per cable).
        for level in sorted(set(levels[np.isfinite(levels)].tolist())):
            symbol = "$T_{min}$" if key == "t_min" else "$T_{max}$"
            if level <= 1.15 * max(top, 0.0) or key == "t_min":
                for ax in axes:
                    ax.axhline(level, color="k", ls=style, lw=1.0)
                handles.append(Line2D([], [], color="k", ls=style, lw=1.0, label=f"{symbol} = {level:g} N"))
            else:
                handles.append(Line2D([], [], color="none", label=f"{symbol} = {level:g} N (above the scale)"))
    return handles


def _tensions_figure(log: SimulationLog) -> Any:
    """Cable tensions with the tension limits (Figs. 5 and 7); a start-up transient in a panel of its own."""
    t, tensions = log["t"], log["tensions"]
    fig = new_figure(9.5, 4.2)
    panels = _time_panels(fig, log, tensions, quantity("tensions").shown_unit)
    for ax, shown in panels:
        for j, name in enumerate(log.metadata["cable_names"]):
            ax.plot(t[shown], tensions[shown, j], lw=1.0, label=f"cable {name}")
        ax.axhline(0.0, color="grey", lw=0.6)
        ax.set_xlabel(label("t"))
        ax.grid(alpha=0.3)
    last = panels[-1][0]
    note = _symlog_if_spiky(last, tensions[panels[-1][1]], quantity("tensions").shown_unit)
    if note:
        last.set_title(f"{last.get_title(loc='left')}; {note}".lstrip("; "), fontsize=9, loc="left")
    for ax, _ in panels:
        ax.set_ylabel(label("tensions"))
    limits = _limit_lines([ax for ax, _ in panels], log, tensions[panels[-1][1]])
    handles, _ = last.get_legend_handles_labels()
    legend_outside(last, handles=handles + limits)
    fig.suptitle(_title(log, "cable tensions"), fontsize=11)
    return fig


def _null_space_figure(log: SimulationLog) -> Any | None:
    """Feasible interval [m_lo, m_hi] of the null-space coordinate over time with the chosen m (Fig. 8).

    None when the run has no r = 1 interval (full actuation).
    """
    interval = log["m_interval"]
    if not np.any(np.isfinite(interval)):
        return None
    t, chosen = log["t"], log["m"]
    lo = np.where(np.isfinite(interval[:, 0]), interval[:, 0], np.nan)
    hi = np.where(np.isfinite(interval[:, 1]), interval[:, 1], np.nan)
    feasible = interval[:, 0] <= interval[:, 1]
    fig = new_figure(9.5, 4.2)
    panels = _time_panels(fig, log, np.column_stack([np.where(feasible, lo, np.nan), np.where(feasible, hi, np.nan),
                                                     chosen]), quantity("m").shown_unit)
    for ax, shown in panels:
        ax.fill_between(t[shown], lo[shown], hi[shown], where=feasible[shown], color="tab:green", alpha=0.25,
                        label="feasible m")
        ax.plot(t[shown], lo[shown], color="tab:green", lw=0.8)
        ax.plot(t[shown], hi[shown], color="tab:green", lw=0.8)
        ax.plot(t[shown], chosen[shown], color="tab:blue", lw=1.0, label="chosen m")
        empty = shown & ~feasible
        if np.any(empty):
            ax.plot(t[empty], chosen[empty], "rx", ms=3, label="empty interval")
        ax.set_xlabel(label("t"))
        ax.grid(alpha=0.3)
    last, shown = panels[-1]
    keep = shown & feasible
    note = _symlog_if_spiky(last, np.concatenate([lo[keep], hi[keep], chosen[keep]]), quantity("m").shown_unit)
    if note:
        last.set_title(f"{last.get_title(loc='left')}; {note}".lstrip("; "), fontsize=9, loc="left")
    for ax, _ in panels:
        ax.set_ylabel(label("m"))
    handles: dict[str, Any] = {}
    for ax, _ in panels:
        handles |= dict(zip(*reversed(ax.get_legend_handles_labels())))
    legend_outside(last, handles=list(handles.values()), labels=list(handles))
    fig.suptitle(_title(log, "null-space coordinate m (r = 1): feasible interval and choice"), fontsize=11)
    return fig


def _psi_b_figure(log: SimulationLog) -> Any | None:
    """The orientation psi_b of the upper stage, with the paper's ±20° band.

    None when the run logs no psi_b (not a dual-stage robot).
    """
    psi = log["psi_b"]
    if not np.any(np.isfinite(psi)):
        return None
    q = quantity("psi_b")
    fig = new_figure(9.5, 3.2)
    ax = fig.subplots()
    ax.plot(log["t"], q.shown(psi), lw=1.0, label=r"$\psi_b$")
    for sign in (-1.0, 1.0):
        ax.axhline(sign * PSI_B_BAND_DEG, color="k", ls="--", lw=0.8,
                   label=f"paper's band ±{PSI_B_BAND_DEG:g}°" if sign > 0 else None)
    ax.set_xlabel(label("t"))
    ax.set_ylabel(q.label())
    ax.grid(alpha=0.3)
    legend_outside(ax)
    fig.suptitle(_title(log, "upper-stage orientation"), fontsize=11)
    return fig


def _tracking_figure(log: SimulationLog) -> Any | None:
    """The tracking error a run logs (a spatial platform: position error, orientation error angle).

    None when the run logs none (a planar run: states.png shows x against x_d).
    """
    if "tracking_error" not in log:
        return None
    names, units = log.metadata["tracking_names"], log.metadata["tracking_units"]
    t, error = log["t"], log["tracking_error"]
    fig = new_figure(9.5, 5.2)
    axes = fig.subplots(2, 1, sharex=True)
    position, orientation = quantity("position_error"), quantity("orientation_error")
    for i, (name, unit) in enumerate(zip(names, units)):
        if unit == "m":
            axes[0].plot(t, position.shown(error[:, i]), lw=1.0, label=f"${name}$")
        else:
            axes[1].plot(t, orientation.shown(error[:, i]), lw=1.0, label=name)
    axes[0].set_ylabel(position.label())
    axes[1].set_ylabel(orientation.label())
    for ax in axes:
        _mark_payload(ax, log)
        ax.grid(alpha=0.3)
        legend_outside(ax)
    axes[1].set_xlabel(label("t"))
    fig.suptitle(_title(log, "tracking error"), fontsize=11)
    return fig


def _mark_payload(ax: Any, log: SimulationLog) -> None:
    payload = log.metadata.get("payload")
    if payload:
        for key in ("pick", "place"):
            value = payload.get(key)
            if value is not None and math.isfinite(value) and value <= log["t"][-1]:
                ax.axvline(value, color="tab:purple", ls="-.", lw=0.8)
                ax.text(value, 0.98, f" {key}", transform=ax.get_xaxis_transform(), va="top", fontsize=7,
                        color="tab:purple")


def _scene_figure(log: SimulationLog) -> Any | None:
    """3-D, equal scales: the frame (posts, anchors), the cables coloured by tension and the platform at
    the start, the payload's pick and the end, and the reference point's desired and actual paths.

    None for a planar run.
    """
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D

    from taut.robots.pose import Pose

    meta = log.metadata
    if meta.get("robot_kind") != "spatial":
        return None
    frame, platform = np.asarray(meta["frame_anchors"], float), np.asarray(meta["platform_anchors"], float)
    t, x, quaternion, tensions = log["t"], log["x"], log["quaternion"], log["tensions"]
    instants = {0, len(t) - 1}
    payload = meta.get("payload")
    if payload and payload.get("pick", math.inf) <= t[-1]:
        instants.add(min(int(np.searchsorted(t, payload["pick"])), len(t) - 1))
    from matplotlib.figure import Figure

    # Axes placed by hand: constrained layout shrinks a 3-D axes well inside the room it is given.
    fig = Figure(figsize=(10.0, 5.8))
    ax: Any = fig.add_axes((0.0, 0.07, 0.86, 0.86), projection="3d")
    ax.computed_zorder = False      # draw order decides what is in front: the desired path last
    floor = min(0.0, float(frame[:, 2].min()))
    draw_frame(ax, frame, floor)
    shown = tensions[sorted(instants)]
    norm = Normalize(float(np.nanmin(shown)), float(np.nanmax(shown)))
    cables: Any = None
    for k in sorted(instants):
        pose = Pose.from_quaternion(x[k, :3], quaternion[k])
        ends = pose.position + platform @ pose.rotation.T
        alpha = 1.0 if k == len(t) - 1 else 0.45
        cables = draw_cables(ax, frame, ends, tensions[k], norm, alpha=alpha)
        draw_platform(ax, platform, ends, alpha=alpha)
    ax.plot(*x[:, :3].T, color="tab:green", lw=3.0, alpha=0.6, label="actual path of P")
    ax.plot(*log["x_d"][:, :3].T, color="k", ls=(0, (4, 3)), lw=1.0, label="desired path of P")
    equal_box(ax, np.vstack([frame, x[:, :3], [[frame[:, 0].mean(), frame[:, 1].mean(), floor]]]), zoom=1.1)
    ax.view_init(elev=22, azim=-58)
    fig.colorbar(cables, cax=fig.add_axes((0.88, 0.25, 0.015, 0.5)), label=label("tensions"))
    handles, _ = ax.get_legend_handles_labels()
    handles.append(Line2D([], [], color="tab:blue", lw=0.7, label="platform"))
    fig.legend(handles=handles, loc="lower center", ncols=4, fontsize=8, frameon=False)
    fig.suptitle(f"{meta.get('scenario') or 'run'}: cables and platform at t = "
                 + ", ".join(f"{t[k]:.1f}" for k in sorted(instants)) + " s (the last one opaque)", fontsize=11,
                 y=0.97)
    return fig


#: What draws each figure of :data:`FIGURES`.
_DRAWERS = dict(zip(FIGURES, (_states_figure, _tensions_figure, _null_space_figure, _psi_b_figure, _tracking_figure,
                              _scene_figure)))


def run_figures(log: SimulationLog) -> dict[str, Any]:
    """Every figure a run has data for, by file name (:data:`FIGURES`).

    Each is a matplotlib figure of the log, drawn only where the run logs what it shows: ``null_space.png`` for
    r = 1, ``psi_b.png`` for the dual-stage robot, ``tracking.png`` and ``scene.png`` for spatial runs.

    Parameters
    ----------
    log : SimulationLog
        The run's log.

    Returns
    -------
    dict of str -> matplotlib.figure.Figure
    """
    if len(log) == 0:
        return {}
    figures = {name: draw(log) for name, draw in _DRAWERS.items()}
    return {name: figure for name, figure in figures.items() if figure is not None}


def plot_run(log: SimulationLog, folder: str | Path) -> list[Path]:
    """All figures of a run into ``folder``: states.png, tensions.png, null_space.png and psi_b.png (when the
    run has them), tracking.png and scene.png (a spatial run).

    Parameters
    ----------
    log : SimulationLog
        The run's log.
    folder : str or Path
        Where to write them.

    Returns
    -------
    list of Path
        The files written.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    return [save_figure(figure, folder / name, dpi=110) for name, figure in run_figures(log).items()]
