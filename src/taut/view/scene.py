"""What ``taut view`` draws, read from a run or a workspace folder: a :class:`Scene` of plain arrays.

A closed-loop run of a spatial robot (``log.npz``) gives the frame anchors, and per shown instant every
cable as a polyline (a straight cable is its two end points, frame anchor ``a_i`` and ``p + R b_i``; a
cable model that bends gives more points, and the page draws any number), the platform's anchors, the
tensions, and the desired and actual paths of the reference point P.  A workspace folder
(``summary.json`` and ``workspace.csv`` or ``.parquet``) gives the cells with their capacity margin and
the robot at the centroid of the feasible cells, in the workspace's first orientation.

All positions are in the base frame, m; tensions in N; times in s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from taut.errors import ViewError
from taut.io import read_json
from taut.typing import BoolArray, FloatArray

#: At most this many instants of a run are shown (evenly spaced ticks, the first and the last included).
MAX_INSTANTS = 150


@dataclass
class Cells:
    """Workspace cells.

    Parameters
    ----------
    positions : ndarray
        (N, 3) cell centres, base frame, m.
    margin : ndarray
        (N,) capacity margin, N (negative: infeasible).
    feasible : ndarray
        (N,) bool, the verdict per cell.
    step : float
        The grid step, m.
    """

    positions: FloatArray
    margin: FloatArray
    feasible: BoolArray
    step: float


@dataclass
class Scene:
    """A robot and what it did, ready to draw.

    Parameters
    ----------
    title : str
        What the page is about (scenario or robot name and the folder's kind).
    cable_names : list of str
        One per cable.
    frame_anchors : ndarray
        (n, 3) a_i, m.
    platform_anchors : ndarray
        (n, 3) b_i in the platform frame, m (their convex hull is the platform drawn).
    times : ndarray
        (F,) the instants shown, s (one for a workspace).
    cables : ndarray
        (F, n, k, 3) every cable as a polyline of k points at every instant, m.
    platform : ndarray
        (F, n, 3) the platform's anchors in the base frame at every instant, m.
    reference : ndarray
        (F, 3) the reference point P at every instant, m.
    tensions : ndarray, optional
        (F, n) N; None for a workspace (no tensions were computed for the pose drawn).
    t_min, t_max : ndarray, optional
        (n,) the tension limits, N.
    actual_path, desired_path : ndarray, optional
        (K, 3) P's path over the whole run and the path asked of it, m.
    cells : Cells, optional
        The workspace's cells.
    notes : list of str
        Lines under the title (a workspace's volume).
    """

    title: str
    cable_names: list[str]
    frame_anchors: FloatArray
    platform_anchors: FloatArray
    times: FloatArray
    cables: FloatArray
    platform: FloatArray
    reference: FloatArray
    tensions: FloatArray | None = None
    t_min: FloatArray | None = None
    t_max: FloatArray | None = None
    actual_path: FloatArray | None = None
    desired_path: FloatArray | None = None
    cells: Cells | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def n_cables(self) -> int:
        """How many cables the robot has."""
        return len(self.cable_names)


def straight_cables(frame_anchors: FloatArray, platform_points: FloatArray) -> FloatArray:
    """Straight cables as two-point polylines from each frame anchor to its platform anchor.

    Parameters
    ----------
    frame_anchors : ndarray
        (n, 3) a_i, m.
    platform_points : ndarray
        (F, n, 3) the platform anchors p + R b_i at F instants, m.

    Returns
    -------
    ndarray
        (F, n, 2, 3).
    """
    starts = np.broadcast_to(frame_anchors, platform_points.shape)
    return np.stack([starts, platform_points], axis=2)


def load_scene(folder: str | Path) -> Scene:
    """The scene of a run folder (``log.npz``) or a workspace folder (``summary.json`` with a table).

    Parameters
    ----------
    folder : str or Path
        The folder ``taut simulate`` or ``taut workspace`` wrote.

    Returns
    -------
    Scene

    Raises
    ------
    ViewError
        Not a folder, neither kind, a planar run (the PNG figures show it), or geometry missing; the
        message names the folder and what it lacks.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ViewError(f"{folder}: not a folder (give the folder taut simulate or taut workspace wrote)")
    if (folder / "log.npz").exists() or (folder / "log.parts").is_dir():
        return _run_scene(folder)
    if (folder / "summary.json").exists() and any((folder / f"workspace.{kind}").exists()
                                                  for kind in ("csv", "parquet")):
        return _workspace_scene(folder)
    raise ViewError(f"{folder}: neither a closed-loop run (log.npz) nor a workspace (summary.json and "
                    "workspace.csv or workspace.parquet)")


def _instants(count: int) -> np.ndarray:
    if count <= MAX_INSTANTS:
        return np.arange(count)
    return np.unique(np.linspace(0, count - 1, MAX_INSTANTS).round().astype(int))


def _run_scene(folder: Path) -> Scene:
    from taut.sim.log import load_log

    log = load_log(folder)
    meta = log.metadata
    if meta.get("robot_kind") != "spatial":
        raise ViewError(f"{folder}: a {meta.get('robot_kind', 'planar')} run; taut view draws spatial robots in "
                        "3-D (the run's PNG figures show a planar one)")
    if len(log) == 0:
        raise ViewError(f"{folder}: the run's log has no ticks")
    frame = np.asarray(meta["frame_anchors"], dtype=float)
    platform = np.asarray(meta["platform_anchors"], dtype=float)
    shown = _instants(len(log))
    x, quaternion = log["x"], log["quaternion"]
    rotations = Rotation.from_quat(quaternion[shown]).as_matrix()
    positions = x[shown, :3]
    points = positions[:, None, :] + np.einsum("fij,nj->fni", rotations, platform)
    n = len(meta["cable_names"])
    return Scene(
        title=f"{meta.get('scenario') or folder.name}: closed-loop run ({meta.get('mode')}, back-end "
              f"{meta.get('backend')})",
        cable_names=[str(name) for name in meta["cable_names"]], frame_anchors=frame, platform_anchors=platform,
        times=log["t"][shown], cables=straight_cables(frame, points), platform=points, reference=positions,
        tensions=log["tensions"][shown], t_min=np.broadcast_to(np.asarray(meta["t_min"], float), (n,)),
        t_max=np.broadcast_to(np.asarray(meta["t_max"], float), (n,)), actual_path=x[:, :3],
        desired_path=log["x_d"][:, :3])


def _read_table(path: Path) -> dict[str, np.ndarray]:
    if path.suffix == ".parquet":
        from taut.optional import require

        require("pyarrow", "workspace", "reading workspace.parquet")
        import pyarrow.parquet as pq

        table = pq.read_table(path, columns=["x_m", "y_m", "z_m", "feasible", "margin_N"])
        return {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}
    data = np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding="utf-8")
    return {name: np.asarray(data[name]) for name in ("x_m", "y_m", "z_m", "feasible", "margin_N")}


def _workspace_scene(folder: Path) -> Scene:
    try:
        summary = read_json(folder / "summary.json")
    except ValueError as error:
        raise ViewError(f"{folder / 'summary.json'}: not JSON ({error})") from None
    geometry = summary.get("geometry")
    if not geometry:
        raise ViewError(f"{folder / 'summary.json'}: no 'geometry' (the robot's anchors); run taut workspace "
                        "again to write it")
    table_path = next(folder / f"workspace.{kind}" for kind in ("parquet", "csv")
                      if (folder / f"workspace.{kind}").exists())
    columns = _read_table(table_path)
    positions = np.column_stack([columns["x_m"], columns["y_m"], columns["z_m"]]).astype(float)
    feasible = np.array([str(v).lower() in ("true", "1") for v in columns["feasible"]], dtype=bool)
    margin = np.array([float(v) if str(v) not in ("", "nan", "None") else np.nan for v in columns["margin_N"]])
    frame = np.asarray(geometry["frame_anchors_m"], dtype=float)
    platform = np.asarray(geometry["platform_anchors_m"], dtype=float)
    centre = positions[feasible].mean(axis=0) if feasible.any() else frame.mean(axis=0)
    euler = summary.get("orientations_euler_xyz_deg") or [[0.0, 0.0, 0.0]]
    rotation = Rotation.from_euler("XYZ", euler[0], degrees=True).as_matrix()
    points = (centre + platform @ rotation.T)[None]
    notes = [f"volume {summary['volume_m3']:.1f} m³ (step {summary['step_m']:g} m), "
             f"{summary['feasible_cells']} of {summary['cells']} cells feasible"] if "volume_m3" in summary else []
    return Scene(
        title=f"{summary.get('robot', folder.name)}: wrench-feasible workspace",
        cable_names=[str(name) for name in geometry["cable_names"]],
        frame_anchors=frame, platform_anchors=platform, times=np.zeros(1), cables=straight_cables(frame, points),
        platform=points, reference=centre[None], cells=Cells(positions, margin, feasible, float(summary["step_m"])),
        notes=notes)
