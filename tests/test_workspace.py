"""Wrench-feasible workspaces: exact method = per-pose HiGHS LP on every robot, certificates, margin
definition, boxes and orientation sets, volume under grid refinement, exports, the CLI."""

from __future__ import annotations

import csv
import itertools
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from taut.allocation.feasibility import feasible_tensions
from taut.cli import main
from taut.errors import MissingDependencyError, RobotModelError, WorkspaceError
from taut.robots import Pose, SpatialRobot, load_robot
from taut.workspace import certify, wrench_feasible
from taut.workspace.export import write_table
from taut.workspace.grid import PositionGrid, default_bounds, grid_workspace

SPATIAL = ("cogiro", "ipanema3", "caroca", "cable_robot_simulator")


def first_cables(name: str, count: int) -> SpatialRobot:
    """The packaged robot with only its first ``count`` cables (redundancy count - 6)."""
    robot = load_robot(name, kind="spatial")
    return SpatialRobot(robot.frame_anchors[:count], robot.platform_anchors[:count], robot.mass,
                        robot.center_of_mass, robot.inertia, robot.t_min[:count], robot.t_max[:count],
                        name=f"{name}-{count}")


ROBOTS = {name: (lambda name=name: load_robot(name, kind="spatial")) for name in SPATIAL} | {
    "ipanema3-6 (r=0)": lambda: first_cables("ipanema3", 6),
    "ipanema3-7 (r=1)": lambda: first_cables("ipanema3", 7),
}


def random_problems(robot: SpatialRobot, count: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions over the frame's box, rotations up to 0.3 rad, static wrenches with a 0-50 kg payload."""
    rng = np.random.default_rng(seed)
    lower, upper = default_bounds(robot)
    positions = rng.uniform(lower, upper, (count, 3))
    rotations = Rotation.from_rotvec(rng.uniform(-0.3, 0.3, (count, 3))).as_matrix()
    wrenches = np.array([robot.static_wrench(Pose(p, R), payload) for p, R, payload in
                         zip(positions, rotations, rng.uniform(0, 50, count))])
    return positions, rotations, wrenches


def scale(robot: SpatialRobot) -> float:
    return float(np.max(np.where(np.isfinite(robot.t_max), robot.t_max, robot.t_min)))


@pytest.mark.parametrize("name", ROBOTS)
def test_exact_verdicts_and_margins_equal_the_per_pose_lp(name: str) -> None:
    robot = ROBOTS[name]()
    positions, rotations, wrenches = random_problems(robot, 150, seed=11)
    exact = wrench_feasible(robot, Pose(positions, rotations), wrenches, method="exact")
    lp = wrench_feasible(robot, Pose(positions, rotations), wrenches, method="lp")
    assert 0.05 < exact.fraction_feasible < 0.95, "the sample must hold feasible and infeasible poses"
    np.testing.assert_array_equal(exact.feasible, lp.feasible)
    # HiGHS decides to its feasibility tolerance 1e-7 (relative to the tension scale)
    np.testing.assert_allclose(exact.margin, lp.margin, rtol=0, atol=1e-7 * scale(robot))
    assert exact.n_lp == 0 and exact.n_lp_only == 0 and lp.n_lp == 150 and lp.n_lp_only == 0
    # the certificate's gap, relative to each problem's tension scale (limits, wrench, tensions)
    problem_scale = np.maximum.reduce([np.full(150, scale(robot)), np.abs(wrenches).max(axis=1),
                                       np.abs(np.nan_to_num(exact.tensions)).max(axis=1)])
    assert np.all(np.abs(exact.certificate_gap) <= 1e-9 * problem_scale)


@pytest.mark.parametrize("name", ["cogiro", "ipanema3", "ipanema3-7 (r=1)", "ipanema3-6 (r=0)"])
def test_margin_is_the_largest_uniform_distance_from_the_limits(name: str) -> None:
    """Definition check with the zero-objective feasibility LP: the limits tightened by margin - eps are
    feasible, by margin + eps not; the returned tensions achieve the margin."""
    robot = ROBOTS[name]()
    positions, rotations, wrenches = random_problems(robot, 40, seed=5)
    result = wrench_feasible(robot, Pose(positions, rotations), wrenches)
    W = robot.structure_matrix(Pose(positions, rotations))
    eps = 1e-5 * scale(robot)
    checked = 0
    for k in np.flatnonzero(np.abs(result.margin) < 0.5 * scale(robot)):
        s, T = result.margin[k], result.tensions[k]
        np.testing.assert_allclose(W[k] @ T, wrenches[k], atol=1e-9 * scale(robot))
        assert np.all(T >= robot.t_min + s - 1e-9 * scale(robot)) and np.all(T <= robot.t_max - s + 1e-9 * scale(robot))
        assert feasible_tensions(W[k], wrenches[k], robot.t_min + s - eps, robot.t_max - s + eps).feasible
        assert not feasible_tensions(W[k], wrenches[k], robot.t_min + s + eps, robot.t_max - s - eps).feasible
        assert result.feasible[k] == feasible_tensions(W[k], wrenches[k], robot.t_min, robot.t_max).feasible
        checked += 1
    assert checked >= 10


def test_certificate_rejects_tensions_or_duals_that_are_not_optimal() -> None:
    robot = load_robot("cogiro", kind="spatial")
    positions, rotations, wrenches = random_problems(robot, 30, seed=2)
    result = wrench_feasible(robot, Pose(positions, rotations), wrenches, method="lp")
    W = robot.structure_matrix(Pose(positions, rotations))
    from taut.allocation.feasibility import tension_margin

    outcomes = [tension_margin(W[k], wrenches[k], robot.t_min, robot.t_max) for k in range(30)]
    T = np.array([o.tensions for o in outcomes])
    y = np.array([o.wrench_dual for o in outcomes])
    s_lo, s_hi, _, scales = certify(W, wrenches, robot.t_min, robot.t_max, T, y)
    np.testing.assert_allclose(s_lo, result.margin, atol=1e-6 * scale(robot))
    assert np.all(s_hi - s_lo <= 1e-6 * scales)
    # any y bounds the margin from above; a perturbed one is no longer tight, perturbed T leave W T = w
    wrong = certify(W, wrenches, robot.t_min, robot.t_max, T, y + np.random.default_rng(0).normal(size=y.shape))
    assert np.all(wrong[1] >= s_lo - 1e-9 * scales) and np.median(wrong[1] - s_lo) > 1.0
    moved = certify(W, wrenches, robot.t_min, robot.t_max, T + 1.0, y)
    assert np.all(moved[2] > 1e-3)


def test_unbounded_margin_without_upper_limits_is_certified_by_a_positive_null_ray() -> None:
    """IPAnema 3 is fully constrained: with no upper limit the margin is infinite in the middle."""
    robot = load_robot("ipanema3", kind="spatial")
    positions = np.array([[0.0, 0.0, 1.0], [1.0, -0.5, 1.5], [0.0, 0.0, 6.0]])
    wrenches = robot.static_wrench(Pose(positions, np.eye(3)))
    exact = wrench_feasible(robot, Pose(positions, np.eye(3)), wrenches, t_max=np.inf, method="exact")
    lp = wrench_feasible(robot, Pose(positions, np.eye(3)), wrenches, t_max=np.inf, method="lp")
    np.testing.assert_array_equal(exact.margin[:2], [np.inf, np.inf])
    np.testing.assert_array_equal(lp.margin[:2], [np.inf, np.inf])
    np.testing.assert_array_equal(exact.feasible, lp.feasible)
    assert exact.n_lp == 0 and not exact.feasible[2]
    T = exact.tensions[0]
    np.testing.assert_allclose(robot.structure_matrix(Pose(positions[0], np.eye(3))) @ T, wrenches[0], atol=1e-6)
    assert np.all(T >= robot.t_min - 1e-9)


def test_singular_poses_go_to_the_lp_which_certifies_them() -> None:
    """All anchors in the plane z = 0: at z = 0 every cable lies in it, W has rank 3 and no tensions hold
    the weight.  The exact method hands those poses to the LP; the least-squares residual certifies -inf."""
    rng = np.random.default_rng(4)   # not on conics: anchors on two circles make every pose singular
    frame = np.column_stack([rng.uniform(-5, 5, (8, 2)), np.zeros(8)])
    platform = np.column_stack([rng.uniform(-0.5, 0.5, (8, 2)), np.zeros(8)])
    robot = SpatialRobot(frame, platform, 10.0, t_min=1.0, t_max=1000.0, name="flat")
    positions = np.array([[0.0, 0.0, 0.0], [0.5, 0.2, 0.0], [0.0, 0.0, -1.0]])
    wrenches = robot.static_wrench(Pose(positions, np.eye(3)))
    result = wrench_feasible(robot, Pose(positions, np.eye(3)), wrenches, method="exact")
    assert result.n_lp == 2 and result.n_lp_only == 0
    np.testing.assert_array_equal(result.margin[:2], [-np.inf, -np.inf])
    assert np.all(np.isnan(result.tensions[:2])) and not result.feasible.any()


def test_wrench_box_margin_is_the_least_over_its_vertices() -> None:
    robot = load_robot("cogiro", kind="spatial")
    positions, rotations, wrenches = random_problems(robot, 40, seed=8)
    lower, upper = np.array([-50.0, 0.0, -100.0, 0, 0, -20]), np.array([50.0, 0.0, 100.0, 0, 0, 20])
    box = wrench_feasible(robot, Pose(positions, rotations), wrenches, wrench_box=(lower, upper))
    vertices = [np.array([fx, 0, fz, 0, 0, mz]) for fx in (-50, 50) for fz in (-100, 100) for mz in (-20, 20)]
    each = np.array([wrench_feasible(robot, Pose(positions, rotations), wrenches + v, method="lp").margin
                     for v in vertices])
    np.testing.assert_allclose(box.margin, each.min(axis=0), atol=1e-7 * scale(robot))
    centre = wrench_feasible(robot, Pose(positions, rotations), wrenches)
    assert np.all(box.margin <= centre.margin + 1e-9) and np.any(box.margin < centre.margin - 1.0)
    np.testing.assert_array_equal(box.feasible, (each >= 0).all(axis=0))


def test_orientation_set_is_the_intersection_of_its_orientations() -> None:
    robot = load_robot("caroca", kind="spatial")
    grid = PositionGrid.covering(*default_bounds(robot), 0.4)
    rotations = Rotation.from_euler("XYZ", [[0, 0, 0], [10, 0, 0], [0, -10, 15]], degrees=True).as_matrix()
    together = grid_workspace(robot, grid, rotations, payload=20.0)
    alone = [grid_workspace(robot, grid, R, payload=20.0) for R in rotations]
    np.testing.assert_array_equal(together.margin, np.minimum.reduce([w.margin for w in alone]))
    np.testing.assert_array_equal(together.feasible, np.logical_and.reduce([w.feasible for w in alone]))
    assert together.volume < min(w.volume for w in alone) and together.volume > 0


def test_volume_converges_under_grid_refinement() -> None:
    """Each refined volume lies within the coarser grid's bracket, and the bracket shrinks like h."""
    robot = load_robot("caroca", kind="spatial")
    lower, upper = default_bounds(robot)
    runs = [grid_workspace(robot, PositionGrid.covering(lower, upper, h), payload=50.0) for h in (0.4, 0.2, 0.1)]
    for coarse, fine in itertools.pairwise(runs):
        low, high = coarse.volume_bounds
        assert low <= fine.volume <= high
        width, fine_width = high - low, fine.volume_bounds[1] - fine.volume_bounds[0]
        assert 0.35 * width < fine_width < 0.65 * width
    assert abs(runs[2].volume - runs[1].volume) < runs[1].volume_error
    assert abs(runs[2].volume - runs[1].volume) < abs(runs[1].volume - runs[0].volume) + runs[2].volume_error


def test_volume_of_a_workspace_that_fills_the_box_is_exact() -> None:
    robot = load_robot("cogiro", kind="spatial")
    grid = PositionGrid.covering([-1.0, -1.0, 1.0], [1.0, 1.0, 2.0], 0.25)
    everywhere = grid_workspace(robot, grid, t_min=0.0, t_max=1e7)   # the middle of CoGiRo holds its weight
    assert everywhere.feasible.all() and everywhere.reaches_bounds
    assert everywhere.volume == pytest.approx(4.0) and everywhere.volume_bounds == (everywhere.volume, 4.0)


@pytest.mark.parametrize(("kwargs", "error", "message"), [
    ({"wrench": np.full(6, np.nan)}, WorkspaceError, "wrench contains NaN"),
    ({"wrench": np.zeros(5)}, WorkspaceError, "wrench must have shape (6,) or (3, 6)"),
    ({"t_min": 600.0, "t_max": 500.0}, WorkspaceError, "t_min > t_max for cable '1'"),
    ({"t_min": np.nan}, WorkspaceError, "t_min contains NaN"),
    ({"method": "simplex"}, WorkspaceError, "method must be one of"),
    ({"wrench_box": ([0, 0, 1, 0, 0, 0], [0, 0, 0, 0, 0, 0])}, WorkspaceError, "lower > upper for component 2"),
    ({"wrench_box": ([0, 0, 0], [0, 0, 0])}, WorkspaceError, "wrench_box bounds must have shape (6,)"),
    ({"positions": [[0, 0, np.nan]] * 3}, RobotModelError, "position contains NaN"),
    ({"rotation": 2 * np.eye(3)}, RobotModelError, "rotation is not orthonormal"),
    ({"chunk_size": 0}, WorkspaceError, "chunk_size must be a positive integer"),
])
def test_bad_workspace_requests_are_refused_naming_the_argument(kwargs: dict, error: type, message: str) -> None:
    import re

    robot = load_robot("cogiro", kind="spatial")
    arguments = {"positions": np.array([[0.0, 0.0, 1.0]] * 3), "rotation": np.eye(3), "wrench": np.zeros(6)}
    arguments |= kwargs
    with pytest.raises(error, match=re.escape(message)):
        poses = Pose(arguments.pop("positions"), arguments.pop("rotation"))
        wrench_feasible(robot, poses, arguments.pop("wrench"), **arguments)


def test_exact_method_refuses_redundancy_three_and_auto_takes_the_lp() -> None:
    robot = load_robot("cogiro", kind="spatial")
    nine = SpatialRobot(np.vstack([robot.frame_anchors, [[0.0, 0.0, 5.5]]]),
                        np.vstack([robot.platform_anchors, [[0.0, 0.0, 1.0]]]), robot.mass, robot.center_of_mass,
                        t_min=100.0, t_max=5000.0)
    positions = np.array([[0.0, 0.0, 2.0]])
    wrench = nine.static_wrench(Pose(positions, np.eye(3)))
    with pytest.raises(WorkspaceError, match="handles redundancy 0..2"):
        wrench_feasible(nine, Pose(positions, np.eye(3)), wrench, method="exact")
    result = wrench_feasible(nine, Pose(positions, np.eye(3)), wrench)
    assert result.method == "lp" and result.feasible[0] and result.n_lp_only == 0


def test_grid_covers_the_box_with_cell_centres() -> None:
    with pytest.raises(WorkspaceError, match="x_min must be < x_max"):
        PositionGrid.covering([1, 0, 0], [0, 1, 1], 0.1)
    with pytest.raises(WorkspaceError, match="step must be a number > 0"):
        PositionGrid.covering([0, 0, 0], [1, 1, 1], 0.0)
    grid = PositionGrid.covering([0, 0, 0], [1.0, 0.5, 0.3], 0.25)
    assert grid.shape == (4, 2, 2) and np.allclose(grid.upper, [1.0, 0.5, 0.5])
    np.testing.assert_allclose(grid.positions()[:3], [[0.125, 0.125, 0.125], [0.125, 0.125, 0.375],
                                                      [0.125, 0.375, 0.125]])


def test_tables_round_trip_through_csv_and_parquet(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    robot = load_robot("caroca", kind="spatial")
    workspace = grid_workspace(robot, PositionGrid.covering(*default_bounds(robot), 0.5))
    table = workspace.table()
    write_table(table, tmp_path / "w.csv", "csv")
    with (tmp_path / "w.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == workspace.grid.size
    np.testing.assert_array_equal([float(r["margin_N"]) for r in rows], table["margin_N"])
    np.testing.assert_array_equal([r["feasible"] == "true" for r in rows], table["feasible"])
    import pyarrow.parquet as pq

    write_table(table, tmp_path / "w.parquet", "parquet", workspace.summary())
    back = pq.read_table(tmp_path / "w.parquet")
    np.testing.assert_array_equal(back.column("margin_N").to_numpy(), table["margin_N"])
    assert json.loads(back.schema.metadata[b"taut.summary"])["volume_m3"] == workspace.volume
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(MissingDependencyError, match=r'pip install "taut\[workspace\]"'):
        write_table(table, tmp_path / "x.parquet", "parquet")


class _Unwritable:
    """A table value whose text cannot be made: a write that fails half-way through the rows."""

    def __repr__(self) -> str:
        raise OSError("disk full")


def test_a_table_write_that_fails_half_way_leaves_the_previous_file(tmp_path: Path) -> None:
    """The CSV's header and first row are written before the second row fails: the old table stays whole
    and no temporary file is left (Parquet goes through the same atomic write)."""
    path = tmp_path / "w.csv"
    write_table({"margin_N": np.arange(3.0)}, path, "csv")
    before = path.read_bytes()
    bad: dict[str, np.ndarray] = {"margin_N": np.array([1.0, _Unwritable(), 2.0], dtype=object)}
    with pytest.raises(OSError, match="disk full"):
        write_table(bad, path, "csv")
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


@pytest.mark.slow
def test_cli_writes_table_summary_and_figures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "caroca"
    code = main(["workspace", "caroca", "--step", "0.3", "--rotation", "5,0,0", "--payload", "20",
                 "--format", "parquet", "--out", str(out), "--quiet"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    robot = load_robot("caroca", kind="spatial")
    expected = grid_workspace(robot, PositionGrid.covering(*default_bounds(robot), 0.3),
                              Rotation.from_euler("XYZ", [5, 0, 0], degrees=True).as_matrix(), payload=20.0)
    assert summary["volume_m3"] == expected.volume and summary["completed"] is True
    assert summary["volume_bounds_m3"] == list(expected.volume_bounds)
    assert {p.name for p in out.iterdir()} == {"workspace.parquet", "summary.json", "slices.png", "workspace_3d.png"}
    assert f"volume {expected.volume:.3f} m^3 (grid step 0.3 m" in capsys.readouterr().out


def test_cli_from_caspr_files(tmp_path: Path) -> None:
    caspr = Path(__file__).parent / "data" / "caspr"
    code = main(["workspace", str(caspr / "CoGiRo_bodies.xml"), "--cables", str(caspr / "CoGiRo_cables.xml"),
                 "--bounds", "-2", "2", "-2", "2", "0.5", "3", "--step", "0.5", "--out", str(tmp_path), "--no-plots",
                 "--quiet", "--format", "csv"])
    assert code == 0
    rows = list(csv.DictReader((tmp_path / "workspace.csv").open()))
    assert len(rows) == 8 * 8 * 5 and all(r["feasible"] == "true" for r in rows)


def test_the_table_is_parquet_where_pyarrow_is_installed_and_csv_without(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Before: a CSV (61 MB for cogiro's default grid) whatever was installed."""
    import pyarrow.parquet as pq

    common = ["cogiro", "--bounds", "-1", "1", "-1", "1", "1", "2", "--step", "0.5", "--no-plots", "--quiet"]
    assert main(["workspace", *common, "--out", str(tmp_path / "a")]) == 0
    assert {p.name for p in (tmp_path / "a").iterdir()} == {"workspace.parquet", "summary.json"}
    parquet = pq.read_table(tmp_path / "a" / "workspace.parquet")
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    assert main(["workspace", *common, "--out", str(tmp_path / "b")]) == 0
    assert {p.name for p in (tmp_path / "b").iterdir()} == {"workspace.csv", "summary.json"}
    rows = list(csv.DictReader((tmp_path / "b" / "workspace.csv").open()))
    np.testing.assert_array_equal([float(r["margin_N"]) for r in rows], parquet.column("margin_N").to_numpy())


@pytest.mark.parametrize(("argv", "message"), [
    (["cogiro", "--bounds", "1,0,0,1,0,1"], "bounds: x_min must be < x_max"),
    (["cogiro", "--bounds", "0,1,0,1"], "--bounds expects 6 finite comma-separated numbers"),
    (["cogiro", "--bounds", "0,1,0,1,0,x"], "--bounds expects 6 comma-separated numbers, got '0,1,0,1,0,x'"),
    (["cogiro", "--step", "-1"], "step must be a number > 0 m"),
    (["cogiro", "--rotation", "1,2"], "--rotation expects 3 finite comma-separated numbers"),
    (["cogiro", "--wrench-box", "1,1,1,1,1,-1"], "--wrench-box half-widths must be >= 0"),
    (["no_such_robot"], "no_such_robot: no such file, and not a packaged robot (known: cable_robot_simulator"),
    (["cogiroo"], "not a packaged robot, did you mean 'cogiro'?"),
    (["crane"], "describes a planar robot, a spatial one is needed"),
    (["cogiro.xml"], "a CASPR bodies file needs its cables file"),
    (["cogiro", "--cable-set", "x"], "a cables file and a cable set go with a CASPR bodies file"),
    (["cogiro", "--t-min", "6000"], "t_min > t_max for cable '1'"),
])
def test_cli_bad_input_is_one_line_and_exit_2(argv: list[str], message: str, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["workspace", *argv, "--out", str(tmp_path), "--quiet", "--no-plots"])
    error = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert error[-1].startswith("taut workspace: error: ") and message in error[-1]


def test_cli_offers_the_methods_and_formats_the_library_has() -> None:
    from taut.workspace import command, export, feasibility

    assert command.METHODS == feasibility.METHODS and command.FORMATS == export.FORMATS


def test_cli_takes_negative_numbers_space_or_comma_separated(tmp_path: Path) -> None:
    common = ["--bounds", "-1", "1", "-1", "1", "1", "2", "--step", "0.5", "--no-plots", "--quiet"]
    assert main(["workspace", "cogiro", "--rotation", "-5", "0", "10", "--out", str(tmp_path / "a"), *common]) == 0
    assert main(["workspace", "cogiro", "--rotation=-5,0,10", "--out", str(tmp_path / "b"), *common]) == 0
    first, second = (json.loads((tmp_path / k / "summary.json").read_text()) for k in "ab")
    assert first["orientations_euler_xyz_deg"] == second["orientations_euler_xyz_deg"]
    np.testing.assert_allclose(first["orientations_euler_xyz_deg"], [[-5.0, 0.0, 10.0]])
    assert first["bounds_m"] == [[-1.0, -1.0, 1.0], [1.0, 1.0, 2.0]]


def test_cli_takes_the_comma_form_with_a_negative_first_number(tmp_path: Path) -> None:
    """``--bounds -1,1,...``, ``--rotation -5,0,10`` and ``--wrench -10,...`` as separate tokens: the same run as the
    ``--flag=value`` form."""
    values = {"--bounds": "-1,1,-1,1,1,2", "--rotation": "-5,0,10", "--wrench": "-10,0,0,0,0,-1"}
    common = ["--step", "0.5", "--no-plots", "--quiet"]
    spaced = [token for flag, value in values.items() for token in (flag, value)]
    joined = [f"{flag}={value}" for flag, value in values.items()]
    assert main(["workspace", "cogiro", *spaced, "--out", str(tmp_path / "a"), *common]) == 0
    assert main(["workspace", "cogiro", *joined, "--out", str(tmp_path / "b"), *common]) == 0
    first, second = (json.loads((tmp_path / k / "summary.json").read_text()) for k in "ab")
    assert first["bounds_m"] == second["bounds_m"] == [[-1.0, -1.0, 1.0], [1.0, 1.0, 2.0]]
    np.testing.assert_allclose(first["orientations_euler_xyz_deg"], [[-5.0, 0.0, 10.0]])
    assert first["settings"]["wrench"] == second["settings"]["wrench"] == [-10.0, 0, 0, 0, 0, -1.0]
    assert first["feasible_cells"] == second["feasible_cells"]
