"""taut sweep on a real 2-worker Dask cluster (127.0.0.1): the table is what taut simulate gives cell by cell,
the same after a worker is killed mid-sweep and after Ctrl-C and --resume (no finished cell run again), failing
cells are rows with their reasons, bad sweep files are refused before any work, workspace chunks add up to
grid_workspace."""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from distributed import Client, LocalCluster

from taut.cli import main
from taut.sweep.cells import parameter_points, plan, sample
from taut.sweep.engine import run_sweep
from taut.sweep.plots import figure_values, heatmap, heatmap_grid
from taut.sweep.run import flatten
from taut.sweep.spec import PlotSpec, RandomAxis, RandomTable, load_sweep
from taut.sweep.table import CELLS, TABLE, TIMING_COLUMNS, part_name, read_table

#: Every sweep of this file must finish within this many seconds (the cluster is shared by the tests).
SWEEP_TIMEOUT = 240.0

SMALL = """
scenario = "crane-reduced"
[set]
"simulation.duration" = 0.3
"simulation.transient" = 0.1
"ship.spectrum" = "jonswap"
"ship.tp" = 7.0
[grid]
"ship.hs" = [0.5, 3.5]
"ship.seed" = [0, 1]
"allocation.t_min" = [50.0, 100.0]
"""


@pytest.fixture(scope="module")
def cluster():
    """Two worker processes on loopback, started by the test and closed at the end."""
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                      silence_logs=logging.CRITICAL) as local, Client(local) as client:
        client.wait_for_workers(2, timeout=60)
        yield client


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    return _write(tmp_path_factory.mktemp("sweep"), "small.toml", SMALL)


def _rows(table: pa.Table) -> list[dict]:
    """Rows without the timing columns (the only ones that may differ between two runs of a cell)."""
    return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in table.to_pylist()]


@pytest.fixture(scope="module")
def reference(cluster, small, tmp_path_factory):
    """The small sweep run once, undisturbed."""
    out = tmp_path_factory.mktemp("reference")
    run = run_sweep(plan(load_sweep(small)), out, client=cluster, timeout=SWEEP_TIMEOUT)
    assert run.computed == run.total == 8 and run.failed == 0 and not run.lost
    return read_table(out)


def _toml(value) -> str:
    return json.dumps(value)   # numbers, strings and lists of them are the same in TOML and JSON


@pytest.mark.integration
def test_sweep_table_is_taut_simulate_cell_by_cell(reference, small, tmp_path):
    sweep = load_sweep(small)
    rows = reference.to_pylist()
    assert [row["cell"] for row in rows] == list(range(8))
    assert {"ship.hs", "ship.seed", "allocation.t_min", "status", "reason", "fraction_optimal",
            "psi_b_range_deg[0]", "tension_min[5]", "tracking_rms.z_c"} <= set(reference.column_names)
    assert [(r["ship.hs"], r["ship.seed"], r["allocation.t_min"]) for r in rows] == [
        (p["ship.hs"], p["ship.seed"], p["allocation.t_min"]) for p in parameter_points(sweep)]
    for row in rows:
        settings = [f"{key}={_toml(value)}" for key, value in {**sweep.fixed, **{
            key: row[key] for key in sweep.axes}}.items()]
        out = tmp_path / f"cell{row['cell']}"
        argv = ["simulate", "crane-reduced", "--out", str(out), "--quiet", "--no-plots"]
        # exit 1 for a run that is not healthy (relaxed ticks after the transient), as the row says
        flags = [item for setting in settings for item in ("--set", setting)]
        assert main(argv + flags) == (0 if row["healthy"] else 1)
        alone = flatten(json.loads((out / "summary.json").read_text()))
        figures = {k: v for k, v in row.items() if k in alone and k not in TIMING_COLUMNS}
        assert figures == {k: v for k, v in alone.items() if k not in TIMING_COLUMNS}, row["cell"]
        assert row["status"] == "completed" and row["reason"] == ""
    # the sweep's physics is not constant across the axes: a higher T_min raises the least tension
    by_t_min = {t: min(r["tension_min[0]"] for r in rows if r["allocation.t_min"] == t) for t in (50.0, 100.0)}
    assert by_t_min[100.0] >= 100.0 - 1e-6 > by_t_min[50.0]


@pytest.mark.integration
def test_a_worker_killed_mid_sweep_changes_nothing(cluster, reference, small, tmp_path):
    pids = cluster.run(os.getpid)
    killed: list[int] = []

    def kill_the_other_worker(outcome) -> None:
        if not killed:
            reporter = int(outcome.worker.rsplit(":", 1)[1])
            victim = next(pid for pid in pids.values() if pid != reporter)
            os.kill(victim, signal.SIGKILL)     # a worker process of the cluster this test started
            killed.append(victim)

    run = run_sweep(plan(load_sweep(small)), tmp_path, client=cluster, on_outcome=kill_the_other_worker,
                    timeout=SWEEP_TIMEOUT)
    assert killed and run.computed == 8 and not run.lost
    with pytest.raises(ProcessLookupError):
        os.kill(killed[0], 0)
    # Which workers did the seven cells left is the scheduler's (the survivor may finish them all before the
    # nanny's restarted worker joins); what must not change is the table.
    assert _rows(read_table(tmp_path)) == _rows(reference)
    assert _rows(pq.read_table(tmp_path / TABLE)) == _rows(reference)


def _sigint_at_default() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.integration
def test_interrupted_sweep_resumes_without_running_a_finished_cell(cluster, reference, small, tmp_path):
    out = tmp_path / "out"
    command = [sys.executable, "-m", "taut.cli", "sweep", str(small), "--out", str(out), "--workers", "2",
               "--quiet", "--no-plots"]
    # its own session: Ctrl-C goes to the whole group (client and workers), as from a terminal; SIGINT at its
    # default in the child, as in a terminal's foreground job (a background job, as a CI runner may start
    # this suite, inherits SIGINT ignored, and then taut sweep rightly ignores it too)
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True, preexec_fn=_sigint_at_default)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list((out / CELLS).glob("cell-*.parquet"))) < 2:
            assert process.poll() is None, process.communicate()
            time.sleep(0.05)
        os.killpg(process.pid, signal.SIGINT)
        _, stderr = process.communicate(timeout=90)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and "--resume continues" in stderr
    finished = {path.name: (path.stat().st_ino, path.stat().st_mtime_ns) for path in (out / CELLS).iterdir()}
    assert 2 <= len(finished) < 8 and all(name.startswith("cell-") for name in finished)   # no temporary left
    computed: list[int] = []
    run = run_sweep(plan(load_sweep(small)), out, resume=True, client=cluster, timeout=SWEEP_TIMEOUT,
                    on_outcome=lambda outcome: computed.append(outcome.index))
    assert run.done_before == len(finished) and run.computed == 8 - len(finished)
    assert sorted(computed) == sorted(set(range(8)) - {int(name[5:11]) for name in finished})
    for name, stamp in finished.items():
        path = out / CELLS / name
        assert (path.stat().st_ino, path.stat().st_mtime_ns) == stamp, name
    assert _rows(read_table(out)) == _rows(reference)


@pytest.mark.integration
def test_resume_runs_again_the_cells_whose_input_files_changed(cluster, tmp_path):
    """Two robot files as an axis: after one of them is edited (its mass), --resume runs again exactly the cells
    that read it, and the table shows the edit in every one of them (the holding tensions scale with the
    mass); the other cells keep their rows; a resume with nothing edited runs nothing."""
    from taut.io import packaged_path

    robot = packaged_path("data", "point_mass_4cable.toml").read_text()
    for name in ("a.toml", "b.toml"):
        _write(tmp_path, name, robot)
    _write(tmp_path, "hold.toml", """
[robot]
file = "a.toml"
[trajectory]
kind = "waypoints"
times = [0.0, 0.1]
points = [[0.0, 1.0], [0.0, 1.0]]
[simulation]
duration = 0.05
transient = 0.0
""")
    sweep = _write(tmp_path, "files.toml", """
scenario = "hold.toml"
[grid]
"robot.file" = ["a.toml", "b.toml"]
"allocation.t_min" = [10.0, 20.0]
""")
    out = tmp_path / "out"
    first = run_sweep(plan(load_sweep(sweep)), out, client=cluster, timeout=SWEEP_TIMEOUT)
    assert first.computed == 4 and not first.rerun
    before = {row["cell"]: row for row in read_table(out).to_pylist()}
    again = run_sweep(plan(load_sweep(sweep)), out, resume=True, client=cluster, timeout=SWEEP_TIMEOUT)
    assert again.computed == 0 and again.done_before == 4 and not again.rerun
    _write(tmp_path, "a.toml", robot.replace("mass = 10.0", "mass = 20.0"))
    edited = run_sweep(plan(load_sweep(sweep)), out, resume=True, client=cluster, timeout=SWEEP_TIMEOUT)
    assert edited.rerun == [0, 1] and edited.computed == 2 and edited.done_before == 2
    assert edited.changed_inputs == [str(tmp_path / "a.toml")]
    after = {row["cell"]: row for row in read_table(out).to_pylist()}
    for cell in (0, 1):
        assert after[cell]["robot.file"] == "a.toml"
        assert after[cell]["tension_max[0]"] > 1.5 * before[cell]["tension_max[0]"]
    assert [after[cell] for cell in (2, 3)] == [before[cell] for cell in (2, 3)]


@pytest.mark.integration
def test_failing_cells_are_rows_with_their_reasons(cluster, tmp_path):
    sweep = _write(tmp_path, "failing.toml", """
scenario = "crane-reduced"
[set]
"simulation.duration" = 0.3
"controller.mode" = "full"
"allocation.t_min" = -inf
[grid]
"allocation.backend" = ["closed-form", "interval"]
"controller.lambda" = [20.0, 5000.0]
""")
    run = run_sweep(plan(load_sweep(sweep)), tmp_path / "out", client=cluster, timeout=SWEEP_TIMEOUT)
    assert run.computed == 4 and run.failed == 3
    rows = {(r["allocation.backend"], r["controller.lambda"]): r for r in read_table(tmp_path / "out").to_pylist()}
    assert rows["closed-form", 20.0]["status"] == "completed"
    diverged = rows["closed-form", 5000.0]
    assert diverged["status"] == "failed" and diverged["reason"].startswith("diverged")
    assert diverged["completed"] is False and 0 < diverged["n_ticks"] < 300   # the partial run's figures are kept
    for lam in (20.0, 5000.0):
        refused = rows["interval", lam]
        assert refused["status"] == "failed"
        assert "back-end 'interval' solves r = 1, this problem has r = 0" in refused["reason"]


@pytest.mark.parametrize(("text", "message"), [
    ('scenario = "crane-reduced"\ngrdi = {}\n[grid]\n"ship.seed" = [1]\n', ": grdi: unknown key"),
    ('scenario = "crane-reduced"\n[grid]\n"controller.lamda" = [1.0, 2.0]\n', "[grid]: controller.lamda: unknown key"),
    ('scenario = "crane-reduced"\n[grid]\n"controller.rho" = []\n', "grid.controller.rho: an axis needs at least "
                                                                      "one value"),
    ('scenario = "crane-reduced"\n[random]\nsamples = 4\n[random.axes]\n"controller.rho" = {low = 5.0, high = 1.0}\n',
     "random.axes.controller.rho: low (5) must be < high (1)"),
    ('scenario = "crane-reduced"\n[random]\nsamples = 0\n[random.axes]\n"controller.rho" = {low = 1.0, high = 5.0}\n',
     "random.samples: must be >= 1"),
    ('scenario = "crane-reduced"\n[set]\n"ship.spectrum" = "jonswap"\n"ship.tp" = 8.0\n[grid]\n'
     '"ship.hs" = [1.0, -1.0]\n', "[grid]: ship.hs: must be > 0 m (got -1.0)"),
    ('scenario = "crane-reduced"\n[grid]\n"ship.hs" = [1.0]\n', "[grid]: ship.hs: a sea-state setting needs "
                                                                "ship.spectrum"),
    ('scenario = "crane-reduced"\n[set]\n"controller.rho" = 1.0\n[grid]\n"controller.rho" = [1.0, 2.0]\n',
     "grid.controller.rho: also fixed in [set]"),
    ('scenario = "crane-reduced"\n[grid]\n"controller.rho" = [1.0]\n[[plots]]\nkind = "heatmap"\n'
     'figure = "fraction_optimal"\nx = "controller.rho"\ny = "ship.hs"\n', "plots[0].y: 'ship.hs' is not an axis"),
    ('scenario = "no-such-scenario"\n[grid]\n"controller.rho" = [1.0]\n', "not a packaged scenario"),
])
def test_bad_sweep_files_are_refused_before_any_work_naming_the_key(tmp_path, capsys, monkeypatch, text, message):
    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started for a sweep file that should have been refused")

    monkeypatch.setattr("taut.sweep.engine.start_client", no_cluster)
    sweep = _write(tmp_path, "bad.toml", text)
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("taut sweep: error: ") and message in err[0], err
    assert not out.exists()


def test_a_sweep_folder_is_not_mixed_with_another_sweep(tmp_path, capsys, monkeypatch, small):
    out = tmp_path / "out"
    monkeypatch.setattr("taut.sweep.engine.start_client", lambda *a, **k: pytest.fail("no cluster needed"))
    # a sweep that recorded one cell
    from taut.sweep.run import CellOutcome
    from taut.sweep.table import SweepStore

    built = plan(load_sweep(small))
    store = SweepStore(out)
    store.open(built, resume=False)
    store.record(built.cells[0], CellOutcome(0, "completed", "", {"fraction_optimal": 1.0}, None, 0.1, 0.1, "here:1"))
    assert main(["sweep", str(small), "--out", str(out), "--quiet", "--no-plots"]) == 2
    assert "holds a sweep already (1 of 8 cells done); --resume continues it" in capsys.readouterr().err
    changed = _write(tmp_path, "changed.toml", SMALL.replace("[0.5, 3.5]", "[0.5, 4.0]"))
    assert main(["sweep", str(changed), "--out", str(out), "--quiet", "--no-plots", "--resume"]) == 2
    err = capsys.readouterr().err
    assert "holds another sweep" in err and "grid.ship.hs" in err


def test_missing_dask_is_one_line_naming_the_extra(tmp_path, capsys, monkeypatch, small):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "distributed" else real(name, *a))
    assert main(["sweep", str(small), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == 'taut sweep: error: taut sweep needs the package distributed: pip install "taut[sweep]"'


def test_latin_hypercube_puts_one_point_in_every_stratum_of_every_axis():
    table = RandomTable(samples=20, method="latin-hypercube", seed=3, axes={
        "controller.rho": RandomAxis(low=1.0, high=1e4, scale="log"),
        "allocation.t_min": RandomAxis(low=10.0, high=110.0),
        "ship.seed": RandomAxis(low=0, high=19, integer=True),
        "allocation.backend": RandomAxis(choices=["daqp", "osqp", "clarabel", "closed-form"])})
    points = sample(table)
    assert points == sample(table) != sample(table.model_copy(update={"seed": 4}))
    strata = lambda values: sorted(np.floor(np.asarray(values) * 20).astype(int).tolist())
    assert strata([(p["allocation.t_min"] - 10.0) / 100.0 for p in points]) == list(range(20))
    assert strata([np.log(p["controller.rho"]) / np.log(1e4) for p in points]) == list(range(20))
    assert sorted(p["ship.seed"] for p in points) == list(range(20))   # 20 integers, 20 strata
    assert sorted({p["allocation.backend"] for p in points}) == ["clarabel", "closed-form", "daqp", "osqp"]
    assert [p["allocation.backend"] for p in points].count("daqp") == 5


def test_grid_is_crossed_with_the_sample(tmp_path):
    sweep = load_sweep(_write(tmp_path, "mixed.toml", """
scenario = "crane-reduced"
[grid]
"controller.rho" = [1.0, 10.0, 100.0]
[random]
samples = 4
method = "uniform"
[random.axes]
"allocation.t_min" = {low = 10.0, high = 90.0}
"""))
    points = parameter_points(sweep)
    assert len(points) == 12 and len(plan(sweep).cells) == 12
    assert [p["controller.rho"] for p in points[:5]] == [1.0] * 4 + [10.0]
    assert [p["allocation.t_min"] for p in points[:4]] == [p["allocation.t_min"] for p in points[4:8]]


def test_heatmap_numbers_are_the_statistic_over_the_completed_cells_of_each_square(tmp_path):
    table = pa.table({
        "cell": [0, 1, 2, 3, 4, 5],
        "ship.hs": [1.0, 1.0, 2.0, 2.0, 2.0, 1.0],
        "ship.tp": [6.0, 6.0, 6.0, 6.0, 8.0, 8.0],
        "status": ["completed", "completed", "completed", "failed", "completed", "completed"],
        "psi_b_range_deg[0]": [-3.0, -15.0, -25.0, -90.0, -1.0, -2.0],
        "psi_b_range_deg[1]": [4.0, 2.0, 1.0, 0.0, 30.0, 1.0],
    })
    plot = PlotSpec(kind="heatmap", figure="psi_b_range_deg", reduce="absmax", x="ship.hs", y="ship.tp",
                    statistic="max")
    np.testing.assert_array_equal(figure_values(table, plot), [4.0, 15.0, 25.0, 90.0, 30.0, 2.0])
    x_labels, y_labels, grid, failed = heatmap_grid(table, plot)
    assert (x_labels, y_labels) == (["1", "2"], ["6", "8"])
    np.testing.assert_array_equal(grid, [[15.0, 25.0], [2.0, 30.0]])   # the failed cell's 90 is left out
    np.testing.assert_array_equal(failed, [[0, 1], [0, 0]])
    assert heatmap(table, plot, tmp_path / "map.png").stat().st_size > 5_000
    minimum = plot.model_copy(update={"figure": "psi_b_range_deg", "reduce": "min", "statistic": "median"})
    np.testing.assert_array_equal(heatmap_grid(table, minimum)[2], [[-9.0, -25.0], [-2.0, -1.0]])
    with pytest.raises(Exception, match=r"is a list \(psi_b_range_deg\[0\], psi_b_range_deg\[1\]\): give reduce"):
        figure_values(table, plot.model_copy(update={"reduce": None}))
    with pytest.raises(Exception, match=r"no figure 'nope' in the table \(columns: cell, ship.hs"):
        figure_values(table, plot.model_copy(update={"figure": "nope", "reduce": None}))


@pytest.mark.slow
def test_the_sea_state_heat_map_measures_psi_b_after_the_transient_and_the_table_keeps_both():
    """The packaged sweep's psi_b heat map reads psi_b_range_deg_after_transient: on a cell of the calmest sea
    (2 s of it), its number is the log's largest |psi_b| after the transient, 11-13 deg, and the whole run's,
    kept beside it, is the reaching transient's -15.3 deg at t ~ 0.4 s."""
    from taut.config import parse_config
    from taut.sim.closed_loop import run_closed_loop
    from taut.sweep.engine import task_of
    from taut.sweep.run import run_cell
    from taut.sweep.table import row

    built = plan(load_sweep("sea-states"))
    psi_plot = next(p for p in built.sweep.plots if "psi_b" in p.figure)
    assert psi_plot.figure == "psi_b_range_deg_after_transient" and psi_plot.reduce == "absmax"
    cell = built.cells[0]
    cell = type(cell)(cell.index, cell.values, {**cell.overrides, "simulation.duration": 2.0})
    table = pa.Table.from_pylist([row(cell, run_cell(task_of(built, cell)))])
    log = run_closed_loop(parse_config(built.document, built.source, cell.overrides)).log
    after = log["t"] >= 0.5
    psi = np.degrees(np.abs(log["psi_b"]))
    np.testing.assert_allclose(figure_values(table, psi_plot), [psi[after].max()])
    whole = figure_values(table, psi_plot.model_copy(update={"figure": "psi_b_range_deg"}))
    np.testing.assert_allclose(whole, [psi.max()])
    assert 11.0 < psi[after].max() < 13.5 < 15.0 < psi.max() and np.argmax(psi) < 500


@pytest.mark.integration
def test_workspace_chunks_add_up_to_the_grid_workspace(cluster, tmp_path):
    from taut.robots import load_robot
    from taut.workspace.feasibility import EXACT_GAP_RTOL
    from taut.workspace.grid import PositionGrid, default_bounds, grid_workspace

    sweep = _write(tmp_path, "workspace.toml", """
kind = "workspace"
chunk = 700
[workspace]
robot = "cogiro"
step = 0.8
[grid]
payload = [0.0, 200.0]
t_min = [100.0, 300.0]
""")
    out = tmp_path / "out"
    built = plan(load_sweep(sweep))
    assert len(built.cells) == 4 * 3       # 1862 grid cells in chunks of 700
    run_sweep(built, out, client=cluster, timeout=SWEEP_TIMEOUT)
    rows = read_table(out).to_pylist()
    robot = load_robot("cogiro")
    grid = PositionGrid.covering(*default_bounds(robot), 0.8)
    for payload in (0.0, 200.0):
        for t_min in (100.0, 300.0):
            reference = grid_workspace(robot, grid, payload=payload, t_min=t_min)
            mine = sorted((r for r in rows if (r["payload"], r["t_min"]) == (payload, t_min)), key=lambda r: r["chunk"])
            assert [r["status"] for r in mine] == ["completed"] * 3
            assert sum(r["feasible_poses"] for r in mine) == int(np.count_nonzero(reference.feasible))
            poses = pa.concat_tables([pq.read_table(out / "poses" / part_name(r["cell"])) for r in mine])
            np.testing.assert_array_equal(poses.column("feasible").to_numpy(), reference.feasible.ravel())
            # the exact method starts each pose from its neighbour's vertex, so a chunk boundary may change
            # which certified vertex answers: margins agree within the certificate's width (EXACT_GAP_RTOL)
            scale = float(np.max(robot.t_max))      # the certificate's tension scale: the largest limit
            np.testing.assert_allclose(poses.column("margin_N").to_numpy(), reference.margin.ravel(), rtol=0,
                                       atol=EXACT_GAP_RTOL * scale)
            np.testing.assert_array_equal(np.stack([poses.column(c).to_numpy() for c in ("x_m", "y_m", "z_m")], 1),
                                          grid.positions())


def test_dry_run_validates_and_runs_nothing(tmp_path, capsys, monkeypatch, small):
    monkeypatch.setattr("taut.sweep.engine.start_client", lambda *a, **k: pytest.fail("a dry run starts no cluster"))
    out = tmp_path / "out"
    assert main(["sweep", str(small), "--out", str(out), "--dry-run"]) == 0
    err = capsys.readouterr().err
    assert "8 closed-loop cells over ship.hs (2 values), ship.seed (2 values), allocation.t_min (2 values)" in err
    assert not out.exists()


def test_paths_in_a_sweep_file_are_relative_to_it(tmp_path):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "base.toml").write_text('extends = "crane-reduced"\n[simulation]\nduration = 0.1\n')
    sweep = load_sweep(_write(folder, "rao.toml", """
scenario = "base.toml"
[set]
"ship.spectrum" = "jonswap"
"ship.tp" = 8.0
"ship.rao" = "my_rao.csv"
[grid]
"ship.hs" = [1.0, 2.0]
"""))
    built = plan(sweep)
    assert built.source == str(folder / "base.toml")
    assert {cell.overrides["ship.rao"] for cell in built.cells} == {str(folder / "my_rao.csv")}
    assert built.document["simulation"]["duration"] == 0.1 and "extends" not in built.document


@pytest.mark.integration
def test_an_existing_cluster_runs_the_sweep_and_must_run_the_same_taut(cluster, tmp_path, capsys, monkeypatch):
    sweep = _write(tmp_path, "tiny.toml", 'scenario = "crane-reduced"\n[set]\n"simulation.duration" = 0.05\n'
                                          '[grid]\n"controller.rho" = [10.0, 100.0]\n')
    address = cluster.scheduler.address
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--scheduler", address, "--quiet"]) == 0
    assert [row["status"] for row in read_table(tmp_path / "out").to_pylist()] == ["completed"] * 2
    assert cluster.status == "running"           # a cluster taut did not start is not closed by taut
    monkeypatch.setattr("taut.__version__", "0.0.0-other")
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "other"), "--scheduler", address, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"--scheduler {address}: worker tcp://127.0.0.1:" in err and "this is taut 0.0.0-other" in err
