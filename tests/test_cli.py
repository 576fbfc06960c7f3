"""The ``taut`` command line: simulate (outputs, exit codes), backends, bench delegation."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from taut.cli import main
from taut.config import scenario_path
from taut.sim.log import load_log

SUMMARY_KEYS = {"tension_min", "tension_max", "fraction_optimal", "fraction_relaxed", "fraction_infeasible",
                "psi_b_range_deg", "tracking_rms", "tracking_max", "transient_s", "allocation_time_median_s",
                "allocation_time_p99_s", "realtime_factor", "backend", "completed"}


@pytest.mark.slow
def test_simulate_writes_log_summary_and_figures_consistent_with_each_other(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["simulate", "crane-reduced", "--duration", "0.3", "--out", str(out), "--quiet"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["completed"] is True and summary["backend"] == "daqp"
    log = load_log(out)
    assert len(log) == 300
    assert summary["transient_s"] == 0.0   # 0.3 s is shorter than the 0.5 s transient: whole-run figures, said so
    after = log["t"] >= summary["transient_s"]
    assert np.allclose(summary["tension_min"], log["tensions"][after].min(axis=0))
    assert np.allclose(summary["tension_max"], log["tensions"][after].max(axis=0))
    fractions = [summary[f"fraction_{s}"] for s in ("optimal", "feasible", "relaxed", "infeasible", "inaccurate",
                                                      "failed", "singular")]
    assert sum(fractions) == pytest.approx(1.0)
    assert summary["fraction_optimal"] == pytest.approx(np.mean(log["status"] == "optimal"))
    assert np.allclose(summary["psi_b_range_deg"], np.degrees([log["psi_b"].min(), log["psi_b"].max()]))
    for name in ("states.png", "tensions.png", "null_space.png", "psi_b.png"):
        assert (out / name).stat().st_size > 10_000, name
    assert "real-time factor" in capsys.readouterr().out


def test_simulate_backend_flag_picks_the_interval_rule(tmp_path):
    out = tmp_path / "interval"
    assert main(["simulate", "crane-reduced", "--backend", "interval", "--duration", "0.15", "--out", str(out),
                 "--quiet", "--no-plots"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["backend"] == "interval"
    # a rule, not an optimiser: its verified ticks (from 0.122 s, after the reaching transient) are "feasible"
    log = load_log(out)
    assert summary["fraction_optimal"] == 0.0 and summary["fraction_feasible"] > 0.0
    assert summary["fraction_feasible"] == pytest.approx(np.mean(log["status"] == "feasible"))


def test_invalid_config_exits_2_with_a_one_line_message(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    text = scenario_path("crane-reduced").read_text()
    bad.write_text(text.replace("boundary_layer = 0.2", "boundary_layer = 0.2\nboundry = 1.0"))
    assert main(["simulate", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "controller.boundry: unknown key" in err[0] and "Traceback" not in err[0]


def test_unknown_backend_and_interval_without_redundancy_exit_2(capsys):
    assert main(["simulate", "crane-reduced", "--backend", "nope", "--quiet"]) == 2
    assert "unknown back-end 'nope'" in capsys.readouterr().err
    assert main(["simulate", "crane-full", "--backend", "interval", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("taut: error: --backend interval: allocation.backend: back-end 'interval' solves r = 1, "
                   "this problem has r = 0")


def test_a_backend_that_does_not_take_the_loops_problems_exits_2_before_any_tick(capsys):
    # linprog solves the LP objectives, the loop asks for the 2-norm QP; Pott's closed form needs a finite t_max
    assert main(["simulate", "crane-reduced", "--backend", "linprog", "--quiet"]) == 2
    assert ("allocation.backend: back-end 'linprog' solves objectives 1-norm, inf-norm, max-margin, this problem "
            "has objective '2-norm'") in capsys.readouterr().err
    assert main(["simulate", "crane-reduced", "--backend", "closed-form:pott", "--quiet"]) == 2
    assert "back-end 'closed-form:pott' needs finite bounds" in capsys.readouterr().err


def test_eq29_bound_refuses_a_ship_with_several_sinusoids_per_axis(capsys):
    assert main(["simulate", "crane-reduced", "--set", 'controller.bound="eq29"',
                 "--set", "ship.y=[[0.05, 1.57], [0.01, 3.0]]", "--quiet"]) == 2
    assert "one sinusoid per ship axis" in capsys.readouterr().err


def test_missing_robot_file_exits_2_naming_the_key(tmp_path, capsys):
    config = tmp_path / "own_robot.toml"
    config.write_text(scenario_path("crane-reduced").read_text().replace('scenario = "crane"', 'file = "nope.toml"'))
    assert main(["simulate", str(config), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "robot.file: no such file" in err[0]


def test_unusable_out_folder_exits_2_naming_the_flag(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert main(["simulate", "crane-reduced", "--out", str(blocker / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"taut: error: --out {blocker / 'run'}: cannot create")


@pytest.mark.integration
def test_diverging_run_exits_nonzero_and_keeps_the_log(tmp_path, capsys):
    """The console script itself (a subprocess): psi_b swinging out of a tight box stops the run, exit code 1."""
    config = tmp_path / "tiny.toml"
    text = scenario_path("crane-reduced").read_text()
    lines = [line for line in text.splitlines() if not line.startswith(("workspace_min", "workspace_max"))]
    lines.append("workspace_min = [-3.0, -1.0, -0.01, -3.0, -1.0, -1.5]")
    lines.append("workspace_max = [3.0, 5.0, 0.01, 3.0, 5.0, 1.5]")
    config.write_text("\n".join(lines) + "\n")
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "taut.cli", "simulate", str(config), "--out", str(out),
                           "--quiet", "--no-plots"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 1, done.stderr
    assert "left the workspace box" in done.stderr and "Traceback" not in done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False
    assert len(load_log(out)) == summary["n_ticks"] > 0


def test_backends_lists_the_names_and_packages(capsys):
    assert main(["backends"]) == 0
    text = capsys.readouterr().out
    assert "interval" in text and "qpsolvers:daqp" in text and "pip install osqp scipy" in text
    # the kernels line says what this process really runs
    from taut import jit

    assert ("kernels: compiled (numba" in text) is jit.COMPILED
    assert ("kernels: plain Python" in text) is not jit.COMPILED


def test_set_overrides_a_setting_and_is_validated(tmp_path, capsys):
    out = tmp_path / "comp"
    assert main(["simulate", "crane-reduced", "--duration", "0.02", "--out", str(out), "--quiet", "--no-plots",
                 "--set", "controller.gravity_compensation=true",
                 "--set", "controller.eta=[20, 20, 20, 20, 20, 5]"]) == 0
    log = load_log(out)
    assert log.metadata["config"]["controller"]["gravity_compensation"] is True
    assert log.metadata["config"]["controller"]["eta"][5] == 5
    assert main(["simulate", "crane-reduced", "--quiet", "--set", "controller.eta=fast"]) == 2
    assert "controller.eta" in capsys.readouterr().err
    assert main(["simulate", "crane-reduced", "--quiet", "--set", "nonsense"]) == 2
    assert "KEY=VALUE" in capsys.readouterr().err


@pytest.mark.parametrize("args, expected", [
    (["--duration", "-1"], "taut: error: --duration -1: simulation.duration: must be > 0"),
    (["--set", "simulation.control_rate=true"],
     "taut: error: --set simulation.control_rate=true: simulation.control_rate: expected a number"),
    (["--backend", "qpsolvers:nosuch"],
     "taut: error: --backend qpsolvers:nosuch: allocation.backend: qpsolvers solver"),
])
def test_errors_from_flags_name_the_flag(args, expected, capsys):
    assert main(["simulate", "crane-reduced", "--quiet", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(expected), err


def test_version_and_an_empty_out_folder(capsys):
    from taut import __version__

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0 and capsys.readouterr().out.strip() == f"taut {__version__}"
    with pytest.raises(SystemExit) as exit_info:
        main(["simulate", "--out=", "--quiet"])
    assert exit_info.value.code == 2 and "--out: expects a folder path" in capsys.readouterr().err


def test_the_summary_reports_whole_run_peaks_and_tracking_units(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "crane-reduced", "--duration", "0.6", "--out", str(out), "--quiet", "--no-plots"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    log = load_log(out)
    assert np.allclose(summary["tension_max_whole_run"], log["tensions"].max(axis=0))
    assert np.all(np.array(summary["tension_max_whole_run"]) >= np.array(summary["tension_max"]))
    assert summary["tracking_units"] == {"y_b": "m", "z_b": "m", "psi_b": "rad", "y_c": "m", "z_c": "m",
                                         "psi_c": "rad"}
    printed = capsys.readouterr().out
    assert "tension max per cable (whole run, transient included) [N]" in printed
    assert "psi_c" in printed and " rad" in printed.split("tracking rms:")[1].splitlines()[0]


def test_bench_without_its_distribution_says_in_one_line_which_package_to_install():
    # as without taut-bench: no entry point of group taut.commands (whatever the arguments, one line)
    hide = ("import importlib.metadata as m; real = m.entry_points; "
            "m.entry_points = lambda **kw: () if kw.get('group') == 'taut.commands' else real(**kw); "
            "from taut.cli import main; raise SystemExit(main(['bench', '--quick', '--out', 'x']))")
    run = subprocess.run([sys.executable, "-c", hide], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        "taut: error: taut bench needs the package taut-bench: pip install ./benchmarks (the benchmarks/ folder "
        "of a taut checkout)"]
