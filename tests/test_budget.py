"""Size estimates before large work (taut.budget): taut workspace and taut sweep estimate memory and time, refuse
past the budget in one line with the estimate and the option that goes on, and never end in a traceback."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import taut.budget
from taut.budget import Estimate, check_budget, format_bytes, format_seconds
from taut.cli import main
from taut.errors import WorkBudgetError

#: The memory these tests say the machine has available: a budget of 4 GB.
AVAILABLE = 8e9


@pytest.fixture
def eight_gigabytes(monkeypatch):
    monkeypatch.setattr(taut.budget, "available_memory", lambda: AVAILABLE)


def _one_error_line(capsys, command: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"taut {command}: error: "), err
    assert "Traceback" not in err[0]
    return err[0]


@pytest.mark.parametrize("step, message", [
    ("1e-9", "893,890,854,498,000,000,000,000,000,000 cells of 1e-09 m x 1 orientation(s): about 4.59e+20 TB of "
             "memory, beyond the budget of 4 GB of memory (50% of what is available); --allow-large runs it anyway"),
    ("1e-3", "893,979,190,200 cells of 0.001 m x 1 orientation(s): about 460 TB of memory, beyond the budget"),
    ("0.02", "111,990,750 cells of 0.02 m x 1 orientation(s): about 57.9 GB of memory, beyond the budget"),
    ("1e308", "step 1e+308 m is larger than the box (its largest side: 14.9802 m)"),
    ("1e-320", "the box holds more cells than a number can count"),
    ("0", "step must be a number > 0 m, got 0.0"),
    ("-1", "step must be a number > 0 m, got -1.0"),
    ("nan", "step must be a number > 0 m, got nan"),
    ("inf", "step must be a number > 0 m, got inf"),
])
def test_a_workspace_grid_too_large_or_a_step_that_makes_none_is_one_line(step, message, tmp_path, capsys,
                                                                          eight_gigabytes):
    """CoGiRo's box is 14.98 x 11.01 x 5.42 m: a 0.02 m step is 1.1e8 cells, 58 GB by the estimate (the library
    would first have asked numpy for 3.7 GB and died); nothing is written."""
    out = tmp_path / "out"
    assert main(["workspace", "cogiro", f"--step={step}", "--out", str(out), "--quiet", "--no-plots"]) == 2
    assert message in _one_error_line(capsys, "workspace")
    assert not out.exists()


def test_a_grid_within_the_budget_prints_its_estimate_and_runs(tmp_path, capsys, eight_gigabytes):
    assert main(["workspace", "cogiro", "--step", "1.0", "--out", str(tmp_path), "--quiet", "--no-plots"]) == 0
    header = capsys.readouterr().err.splitlines()[0]
    assert header.startswith("taut workspace: cogiro (8 cables), 1,080 cells of 1 m x 1 orientation(s): about 301 MB "
                             "of memory and ")
    assert json.loads((tmp_path / "summary.json").read_text())["cells"] == 1080


@pytest.mark.integration
def test_the_memory_estimate_is_above_what_a_run_takes_and_within_twice_it(tmp_path):
    """A 0.2 m grid of CoGiRo (115 500 cells) run in its own process: its peak resident memory (VmHWM, read in
    the child at exit) against the estimate the command printed."""
    script = ("import sys; from taut.cli import main; code = main(sys.argv[1:]); "
              "print([l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1]); sys.exit(code)")
    done = subprocess.run([sys.executable, "-c", script, "workspace", "cogiro", "--step", "0.2", "--out",
                           str(tmp_path), "--quiet", "--no-plots"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    peak = float(done.stdout.split()[-1]) * 1024.0
    estimate = float(done.stderr.split("about ")[1].split(" MB")[0]) * 1e6
    assert peak <= estimate <= 2.0 * peak, (peak, estimate)


SAMPLED = """
scenario = "crane-reduced"
[set]
"simulation.duration" = 1.0
[random]
samples = 1000000000
[random.axes]
"allocation.t_min" = { low = 10.0, high = 100.0 }
"""

GRID = """
scenario = "crane-reduced"
[set]
"simulation.duration" = 10.0
[grid]
"controller.rho" = [%s]
"allocation.t_min" = [%s]
"""


def test_a_sweep_of_a_billion_samples_is_refused_on_its_memory_before_any_is_drawn(tmp_path, capsys, eight_gigabytes):
    path = tmp_path / "sampled.toml"
    path.write_text(SAMPLED)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet", "--no-plots"]) == 2
    line = _one_error_line(capsys, "sweep")
    assert "1,000,000,000 closed-loop cells: about 8.03 TB of memory, beyond the budget of 4 GB" in line
    assert line.endswith("--allow-large runs it anyway")


def test_a_sweep_of_a_million_ten_second_runs_is_refused_on_its_time(tmp_path, capsys, eight_gigabytes):
    """1000 x 100 cells of 10 s each (8 kB of plan each: 0.8 GB, and three processes: 2 GB, within the memory): at
    any speed this machine has it is days of work, beyond the hour; the estimate times 200 ticks of the first
    cell."""
    path = tmp_path / "grid.toml"
    path.write_text(GRID % (", ".join(str(1.0 + k) for k in range(1000)), ", ".join(str(10.0 + k) for k in range(100))))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet", "--no-plots", "--dry-run"]) == 2
    line = _one_error_line(capsys, "sweep")
    assert "100,000 closed-loop cells: about 2 GB of memory and " in line and " days, beyond the budget of 1 h" in line


def test_a_workspace_sweep_with_a_step_of_a_nanometre_is_refused_without_making_its_cells(tmp_path, capsys,
                                                                                        eight_gigabytes):
    path = tmp_path / "ws.toml"
    path.write_text('kind = "workspace"\n[workspace]\nrobot = "cogiro"\n[grid]\nstep = [1e-9]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet", "--no-plots"]) == 2
    assert "workspace cells (1 points of 893,890,854,498,000,000,000,000,000,000 poses): about" in \
        _one_error_line(capsys, "sweep")


def test_the_budget_refuses_memory_or_time_and_the_option_goes_on():
    check_budget(Estimate("small", 1e9, 10.0), memory_budget=2e9)
    with pytest.raises(WorkBudgetError, match=r"^big: about 3 GB of memory and 20 s, beyond the budget of 2 GB of "
                                              r"memory \(50% of what is available\); --allow-large runs it anyway$"):
        check_budget(Estimate("big", 3e9, 20.0), memory_budget=2e9)
    with pytest.raises(WorkBudgetError, match=r"about 1 GB of memory and 2 h, beyond the budget of 1 h;"):
        check_budget(Estimate("long", 1e9, 7200.0), memory_budget=2e9)
    check_budget(Estimate("big", 3e9, 7200.0), True, memory_budget=2e9)
    assert (format_bytes(999.0), format_bytes(4.59e32), format_seconds(59.0), format_seconds(5400.0),
            format_seconds(7200.0), format_seconds(3e5)) == ("999 B", "4.59e+20 TB", "59 s", "1.5 h", "2 h",
                                                              "3.47 days")
