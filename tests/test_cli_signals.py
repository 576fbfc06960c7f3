"""Ctrl-C and `taut simulate`, in subprocesses: any number of SIGINTs, at any point after main() started,
give exit 130, a complete log and summary.json (or, before the run, one line), and never a traceback.

Where the instant matters it is made deterministic: the child sends SIGINT to itself from a hook on
``zipfile.ZipFile.open`` (while a chunk or log.npz is being written) or on the import system (while a
module is imported); the start-up case waits, through /proc, until main() has taken SIGINT over.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from taut.cli import main
from taut.config import load_config
from taut.sim.closed_loop import run_closed_loop
from taut.sim.log import PARTS_DIR, load_log

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="POSIX signals")]

SIMULATE = ["simulate", "crane-reduced", "--backend", "closed-form", "--quiet", "--no-plots"]


def _launch(args: list[str], code: str | None = None) -> subprocess.Popen:
    head = [sys.executable, "-c", code] if code is not None else [sys.executable, "-m", "taut.cli"]
    return subprocess.Popen([*head, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(condition, child: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert child.poll() is None, f"the child ended first: {child.communicate()}"
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.001)


def _complete_log(out: Path):
    """The run's log, read without anything to recover (a warning would fail), and its summary."""
    assert not (out / PARTS_DIR).exists()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log = load_log(out)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_ticks"] == len(log) and np.array_equal(log["t"], np.arange(len(log)) * 1e-3)
    return log, summary


def _interrupted_run(err: str, ticks_total: int) -> int:
    """Ticks done, from the last line of an interrupted run's stderr (checked for what it must and must not say)."""
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.count("Ctrl-C: stopping at this tick") == 1, err
    last = err.strip().splitlines()[-1]
    found = re.match(rf"taut simulate: interrupted after (\d+) of {ticks_total} ticks; the log is in \S+log\.npz, "
                     r"its summary in \S+summary\.json", last)
    assert found, last
    return int(found.group(1))


@pytest.mark.parametrize("signals", [1, 5], ids=["one SIGINT", "a burst of five"])
def test_sigint_in_the_middle_of_a_run(tmp_path, signals):
    """Real SIGINTs from outside, once the first chunk is on disk: the run stops at a tick boundary."""
    out = tmp_path / "run"
    child = _launch([*SIMULATE, "--duration", "20", "--set", "simulation.log_flush_every=100", "--out", str(out)])
    _wait_for(lambda: (out / PARTS_DIR / "part-00000.npz").exists(), child)
    for _ in range(signals):
        child.send_signal(signal.SIGINT)
        time.sleep(0.003)
    _, err = child.communicate(timeout=120)
    assert child.returncode == 130, err
    ticks = _interrupted_run(err, 20_000)
    log, summary = _complete_log(out)
    assert 100 <= ticks == len(log) < 20_000
    assert summary["stop_reason"] == "interrupted" and summary["completed"] is False


HOOKED_WRITES = """
import os, signal, sys, time, zipfile
real_open = zipfile.ZipFile.open
def open_member(self, name, mode="r", *args, **kwargs):
    if mode == "w" and "part-00001" in str(self.filename) and name == "metadata.npy":
        os.kill(os.getpid(), signal.SIGINT)             # Ctrl-C while the second chunk is written
    if mode == "w" and "log.npz" in str(self.filename) and name == "tensions.npy":
        for _ in range(3):                               # and three more while log.npz is written
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.002)
    return real_open(self, name, mode, *args, **kwargs)
zipfile.ZipFile.open = open_member
from taut.cli import main
sys.exit(main())
"""


def test_sigints_while_a_chunk_and_while_log_npz_are_written(tmp_path):
    """One SIGINT while the 2nd chunk (ticks 100-199) is written, three while log.npz is assembled: the run
    stops at tick 200 exactly, the later ones are ignored, and the log is the uninterrupted run's first 200
    ticks.  Before: a KeyboardInterrupt in each write, a truncated log.npz, chained tracebacks, no summary."""
    out = tmp_path / "run"
    child = _launch([*SIMULATE, "--duration", "0.5", "--set", "simulation.log_flush_every=100", "--out", str(out)],
                    code=HOOKED_WRITES)
    _, err = child.communicate(timeout=120)
    assert child.returncode == 130, err
    assert _interrupted_run(err, 500) == 200
    assert err.strip().endswith("(further Ctrl-C were ignored while it finished)"), err
    log, summary = _complete_log(out)
    assert summary["stop_reason"] == "interrupted" and len(log) == 200
    reference = run_closed_loop(load_config("crane-reduced", {"allocation.backend": "closed-form",
                                                              "simulation.duration": 0.2})).log
    for key in ("x", "xdot", "tensions", "wrench", "status", "alloc_W"):
        assert np.array_equal(log[key], reference[key]), key


# osqp is patched when taut imports it, not before main(): importing it here would start numpy's BLAS
# threads before main() blocks SIGINT, and those threads (which a real `taut` does not have) could take it.
SWALLOWED_IN_A_SOLVE = """
import importlib.abc, importlib.util, os, signal, sys
calls = 0
def solve_taking_sigint_over(real_solve):
    def solve(self, *args, **kwargs):
        global calls
        calls += 1
        if calls == 300:
            # What OSQP's C code does around every solve (its interrupt listener), with a Ctrl-C meanwhile.
            previous = signal.signal(signal.SIGINT, lambda signum, frame: print("Solver interrupted"))
            os.kill(os.getpid(), signal.SIGINT)
            signal.signal(signal.SIGINT, previous)
        return real_solve(self, *args, **kwargs)
    return solve
class PatchOsqpWhenImported(importlib.abc.MetaPathFinder):
    # Also asked by importlib.util.find_spec (taut checks that a package is there before importing it).
    def find_spec(self, name, path, target=None):
        if name != "osqp":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec("osqp")
        sys.meta_path.insert(0, self)
        run_module = spec.loader.exec_module
        def exec_module(module):
            run_module(module)
            module.OSQP.solve = solve_taking_sigint_over(module.OSQP.solve)
            sys.meta_path.remove(self)
        spec.loader.exec_module = exec_module
        return spec
sys.meta_path.insert(0, PatchOsqpWhenImported())
from taut.cli import main
sys.exit(main())
"""


def test_a_solver_that_takes_sigint_over_during_a_solve_cannot_swallow_ctrl_c(tmp_path):
    """OSQP installs its own SIGINT handler for the length of each solve; a Ctrl-C that came then was taken
    by it ("Solver interrupted"), and the run went on to exit 0 (3 of 20 Ctrl-C at random instants of a
    `--backend osqp` run).  SIGINT blocked by taut stays pending through the solve and ends the run."""
    out = tmp_path / "run"
    child = _launch(["simulate", "crane-reduced", "--backend", "osqp", "--duration", "0.5", "--quiet", "--no-plots",
                     "--out", str(out)], code=SWALLOWED_IN_A_SOLVE)
    stdout, err = child.communicate(timeout=120)
    assert child.returncode == 130 and "Solver interrupted" not in stdout, (stdout, err)
    assert _interrupted_run(err, 500) == 300
    log, summary = _complete_log(out)
    assert summary["stop_reason"] == "interrupted" and len(log) == 300


def _sigint_blocked(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigBlk:")), 16)
    return bool(mask & (1 << (signal.SIGINT - 1)))


@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="watches the child through /proc (Linux)")
def test_sigint_during_start_up_is_one_line_and_exit_130(tmp_path):
    """A real SIGINT as soon as main() has taken SIGINT over, i.e. while numpy, the solvers and the config are
    still loading: exit 130, exactly one line, nothing written."""
    out = tmp_path / "run"
    child = _launch([*SIMULATE, "--duration", "20", "--out", str(out)])
    _wait_for(lambda: _sigint_blocked(child.pid), child)
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=120)
    assert (child.returncode, err) == (130, "taut: interrupted\n")
    assert not out.exists()


SIGINT_ON_IMPORT = """
import importlib.abc, os, signal, sys
class SigintOnImport(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == sys.argv[1]:
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIGINT)
        return None
sys.meta_path.insert(0, SigintOnImport())
from taut.cli import main
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.parametrize("module", ["numpy", "taut.sim.closed_loop"])
def test_sigint_while_a_module_is_imported(tmp_path, module):
    """SIGINT in the middle of an import of the start-up (an interrupted import is where ImportError tracebacks
    came from): the import completes, the command stops at its next step with one line."""
    out = tmp_path / "run"
    child = _launch([module, *SIMULATE, "--duration", "20", "--out", str(out)], code=SIGINT_ON_IMPORT)
    _, err = child.communicate(timeout=120)
    assert (child.returncode, err) == (130, "taut: interrupted\n")
    assert not out.exists()


def test_commands_that_do_not_poll_get_keyboard_interrupt_back(monkeypatch):
    """Inside `taut backends` SIGINT is Python's again (handler and signal mask), and main() leaves both as it
    found them."""
    from taut.allocation import registry

    seen = {}
    table = registry.backend_table

    def spy():
        seen["handler"] = signal.getsignal(signal.SIGINT)
        seen["blocked"] = signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])
        return table()

    monkeypatch.setattr(registry, "backend_table", spy)
    # Python's own handler to start from, whatever this process inherited (a background job ignores SIGINT)
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        assert main(["backends"]) == 0
        assert seen == {"handler": signal.default_int_handler, "blocked": False}
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])
    finally:
        signal.signal(signal.SIGINT, inherited)
