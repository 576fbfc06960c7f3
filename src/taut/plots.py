"""Figures of a closed-loop run (matplotlib, Agg back-end), after the paper's Figs. 4-8; for a spatial robot
also its tracking error and a 3-D picture of frame, cables, platform and path.

matplotlib is imported when a figure is made, so that :data:`FIGURES` can be read without it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from taut.atomic import save_figure
from taut.sim.log import SimulationLog

#: The figures of a run, by file name (what :func:`plot_run` writes; a run has those it has data for).
FIGURES = ("states.png", "tensions.png", "null_space.png", "psi_b.png", "tracking.png", "scene.png")


def _figure(**kwargs: Any) -> Any:
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def _units(log: SimulationLog) -> dict[str, str]:
    return dict(zip(log.metadata["dof_names"], log.metadata.get("dof_units", [])))


def _symlog_if_spiky(ax, values: np.ndarray) -> str:
    """Symmetric-log y axis when a few spikes (near-singular poses) dwarf the typical values.

    Returns the note to add to the axis label ("" when the axis stays linear).
    """
    magnitude = np.abs(values[np.isfinite(values)])
    if magnitude.size == 0:
        return ""
    typical = float(np.percentile(magnitude, 90))
    if typical > 0 and magnitude.max() > 50.0 * typical:
        ax.set_yscale("symlog", linthresh=typical)
        return f" (symlog, linear below {typical:.3g})"
    return ""


def plot_states(log: SimulationLog, path: str | Path) -> Path:
    """States (solid) against the desired trajectory (dashed), one panel per state (Figs. 4 and 6).

    Parameters
    ----------
    log : SimulationLog
        The run's log.
    path : str or Path
        The PNG file to write (atomically).

    Returns
    -------
    Path
        The file written.
    """
    names = log.metadata["dof_names"]
    controlled = set(log.metadata.get("controlled", range(len(names))))
    units = _units(log)
    t = log["t"]
    columns = 3
    rows = math.ceil(len(names) / columns)
    fig = _figure(figsize=(4.0 * columns, 2.6 * rows))
    axes = fig.subplots(rows, columns, sharex=True, squeeze=False)
    for i, name in enumerate(names):
        ax = axes.flat[i]
        ax.plot(t, log["x"][:, i], label="actual", lw=1.2)
        if i in controlled:
            ax.plot(t, log["x_d"][:, i], "--", label="desired", lw=1.0)
        else:
            ax.set_title("(not controlled)", fontsize=8, loc="right")
        ax.set_ylabel(f"{name} [{units.get(name, '')}]")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(f"states vs desired ({log.metadata.get('mode')}, {log.metadata.get('backend')})")
    return _save(fig, path)


def plot_tensions(log: SimulationLog, path: str | Path) -> Path:
    """Cable tensions with the T_min line (Figs. 5 and 7).

    Parameters
    ----------
    log : SimulationLog
        The run's log.
    path : str or Path
        The PNG file to write (atomically).

    Returns
    -------
    Path
        The file written.
    """
    t = log["t"]
    fig = _figure(figsize=(8, 4))
    ax = fig.subplots()
    for j, name in enumerate(log.metadata["cable_names"]):
        ax.plot(t, log["tensions"][:, j], lw=1.0, label=f"T{name}" if str(name).isdigit() else str(name))
    for key, style in (("t_min", "--"), ("t_max", ":")):
        # One line per distinct limit (the limits are one for all cables or one per cable).
        for level in sorted(set(np.atleast_1d(np.asarray(log.metadata.get(key, math.nan), dtype=float)).tolist())):
            if math.isfinite(level):
                ax.axhline(level, color="k", ls=style, lw=1.0, label=f"{key.replace('t_', 'T_')} = {level:g} N")
    ax.axhline(0.0, color="grey", lw=0.6)
    note = _symlog_if_spiky(ax, log["tensions"])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tension [N]" + note)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=4)
    ax.set_title(f"cable tensions ({log.metadata.get('mode')}, {log.metadata.get('backend')})", loc="left")
    return _save(fig, path)


def plot_null_space(log: SimulationLog, path: str | Path) -> Path | None:
    """Feasible interval [m_lo, m_hi] of the null-space variable over time with the chosen m (Fig. 8).

    Returns None when the run has no r = 1 interval (full actuation).

    Parameters
    ----------
    log : SimulationLog
        The run's log.
    path : str or Path
        The PNG file to write (atomically).

    Returns
    -------
    Path or None
        The file written, or None (see above).
    """
    interval = log["m_interval"]
    if not np.any(np.isfinite(interval)):
        return None
    t = log["t"]
    lo, hi = interval[:, 0], interval[:, 1]
    fig = _figure(figsize=(8, 4))
    ax = fig.subplots()
    finite_lo, finite_hi = np.where(np.isfinite(lo), lo, np.nan), np.where(np.isfinite(hi), hi, np.nan)
    feasible = lo <= hi
    ax.fill_between(t, finite_lo, finite_hi, where=feasible, color="tab:green", alpha=0.25, label="feasible m")
    ax.plot(t, finite_lo, color="tab:green", lw=0.8)
    ax.plot(t, finite_hi, color="tab:green", lw=0.8)
    ax.plot(t, log["m"], color="tab:blue", lw=1.0, label="chosen m")
    note = _symlog_if_spiky(ax, np.concatenate([finite_lo[feasible], finite_hi[feasible], log["m"][feasible]]))
    if np.any(~feasible):
        ax.plot(t[~feasible], log["m"][~feasible], "rx", ms=3, label="empty interval")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("m [N]" + note)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("null-space variable m: feasible interval and choice (r = 1)", loc="left")
    return _save(fig, path)


def plot_psi_b(log: SimulationLog, path: str | Path) -> Path | None:
    """The orientation psi_b of the upper stage, with the paper's +-20 degree band.

    Parameters
    ----------
    log : SimulationLog
        The run's log.
    path : str or Path
        The PNG file to write (atomically).

    Returns
    -------
    Path or None
        The file written, or None when the run logs no psi_b (not a dual-stage robot).
    """
    psi = log["psi_b"]
    if not np.any(np.isfinite(psi)):
        return None
    fig = _figure(figsize=(8, 3))
    ax = fig.subplots()
    ax.plot(log["t"], np.degrees(psi), lw=1.0)
    for level in (-20.0, 20.0):
        ax.axhline(level, color="k", ls="--", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("psi_b [deg]")
    ax.grid(alpha=0.3)
    ax.set_title("upper-stage orientation psi_b (paper: within +-20 deg)")
    return _save(fig, path)


def plot_tracking(log: SimulationLog, path: str | Path) -> Path | None:
    """The tracking error a run logs (a spatial platform: position error, orientation error angle).

    Returns None when the run logs none (a planar run: states.png shows x against x_d).

    Parameters
    ----------
    log : SimulationLog
        The run's log.
    path : str or Path
        The PNG file to write (atomically).

    Returns
    -------
    Path or None
        The file written, or None (see above).
    """
    if "tracking_error" not in log:
        return None
    names, units = log.metadata["tracking_names"], log.metadata["tracking_units"]
    t, error = log["t"], log["tracking_error"]
    fig = _figure(figsize=(8, 5))
    axes = fig.subplots(2, 1, sharex=True)
    for i, (name, unit) in enumerate(zip(names, units)):
        ax = axes[0] if unit == "m" else axes[1]
        ax.plot(t, 1e3 * error[:, i], lw=1.0, label=name)
        ax.set_ylabel(f"error [m{unit}]")
    for ax in axes:
        _mark_payload(ax, log)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title(f"tracking error: position p - p_d, orientation |log(R R_d^T)| ({log.metadata.get('mode')}, "
                      f"{log.metadata.get('backend')})", loc="left", fontsize=10)
    axes[1].set_xlabel("t [s]")
    return _save(fig, path)


def _mark_payload(ax, log: SimulationLog) -> None:
    payload = log.metadata.get("payload")
    if payload:
        for key in ("pick", "place"):
            value = payload.get(key)
            if value is not None and math.isfinite(value) and value <= log["t"][-1]:
                ax.axvline(value, color="tab:purple", ls="-.", lw=0.8)
                ax.text(value, 0.98, f" {key}", transform=ax.get_xaxis_transform(), va="top", fontsize=7,
                        color="tab:purple")


def plot_scene(log: SimulationLog, path: str | Path) -> Path | None:
    """3-D: frame anchors, cables and platform at the start, the end and the payload's pick, with the
    reference point's path (actual and desired).  None for a planar run.

    Parameters
    ----------
    log : SimulationLog
        The run's log.
    path : str or Path
        The PNG file to write (atomically).

    Returns
    -------
    Path or None
        The file written, or None (see above).
    """
    from mpl_toolkits.mplot3d.axes3d import Axes3D  # noqa: F401 (registers the 3-D projection)

    from taut.robots.spatial import Pose, SpatialRobot
    from taut.workspace.plots import draw_robot, equal_box

    meta = log.metadata
    if meta.get("robot_kind") != "spatial":
        return None
    robot = SpatialRobot(meta["frame_anchors"], meta["platform_anchors"], 1.0, cable_names=meta["cable_names"])
    t, x, quaternion = log["t"], log["x"], log["quaternion"]
    instants = {0, len(t) - 1}
    payload = meta.get("payload")
    if payload and payload.get("pick", math.inf) <= t[-1]:
        instants.add(int(np.searchsorted(t, payload["pick"])))
    fig = _figure(figsize=(8, 6.5))
    ax = fig.add_subplot(projection="3d")
    for k in sorted(instants):
        draw_robot(ax, robot, Pose.from_quaternion(x[k, :3], quaternion[k]))
    ax.plot(*log["x_d"][:, :3].T, "--", color="tab:orange", lw=1.0, label="desired path")
    ax.plot(*x[:, :3].T, color="tab:green", lw=1.2, label="reference point P")
    equal_box(ax, np.vstack([robot.frame_anchors, x[:, :3], [[0.0, 0.0, 0.0]]]))
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(f"{meta.get('scenario') or 'run'}: cables and platform at t = "
                 + ", ".join(f"{t[k]:.1f}" for k in sorted(instants)) + " s", fontsize=10)
    return _save(fig, path)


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
    if len(log) == 0:
        return []
    states, tensions, null_space, psi_b, tracking, scene = (folder / name for name in FIGURES)
    made = [plot_states(log, states), plot_tensions(log, tensions), plot_null_space(log, null_space),
            plot_psi_b(log, psi_b), plot_tracking(log, tracking), plot_scene(log, scene)]
    return [p for p in made if p is not None]


def _save(fig, path: str | Path) -> Path:
    """PNG under a temporary name, renamed into place: a figure on disk is whole or absent."""
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
