"""Run logs: nothing lost to a kill or a cut-off write, the same log on disk as in memory, memory flat in run length.

The reproducers in ``tests/data/logs`` were written by taut before its files were written atomically
(chunks and ``log.npz`` written in place), from 40 ticks of ``crane-reduced`` in chunks of 10, with the
write cut where it was seen to be cut:

- ``second-ctrl-c``: a second Ctrl-C while ``log.npz`` was being written (the KeyboardInterrupt half-way
  through its 9th member): a ``log.npz`` of 8 whole fields of 23 next to the four complete chunks;
- ``killed-in-part-write``: SIGKILL while the 4th chunk was being written: three complete chunks and a
  ``part-00003.npz`` with no zip directory.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
import subprocess
import sys
import threading
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from taut.atomic import atomic_write, temporary_glob
from taut.config import load_config
from taut.errors import RunLogError
from taut.sim.closed_loop import run_closed_loop
from taut.sim.log import LOG_FILE, PARTS_DIR, LogWriter, load_log
from taut.sim.summary import summarize

DATA = Path(__file__).parent / "data" / "logs"
#: Wall-clock fields: they differ between two runs of the same config.
TIMINGS = {"solve_time", "allocation_time"}


def _same_ticks(log, reference, ticks: int) -> None:
    """Every field of ``log`` equals the first ``ticks`` ticks of ``reference``, bit for bit (timings aside)."""
    assert set(log.arrays) == set(reference.arrays)
    assert len(log) == ticks
    for key in set(log.arrays) - TIMINGS:
        assert log[key].dtype == reference[key].dtype, key
        assert np.array_equal(log[key], reference[key][:ticks], equal_nan=log[key].dtype.kind == "f"), key


def _compressions(paths) -> set[int]:
    """The zip compression methods of every member of the archives ``paths``."""
    methods = set()
    for path in paths:
        with zipfile.ZipFile(path) as archive:
            methods |= {member.compress_type for member in archive.infolist()}
    return methods


def _crane(duration: float, **overrides):
    return load_config("crane-reduced", {"simulation.duration": duration, **overrides})


def test_the_log_on_disk_is_the_log_in_memory_bit_for_bit(tmp_path):
    """log.npz is streamed from the chunk files column by column: the same arrays (dtype included) as the
    in-memory log, the chunks gone, no temporary file left; the summary accumulated chunk by chunk is the
    summary of the whole log.  The log read back (its fields read on first access) pickles whole."""
    config = _crane(0.35, **{"simulation.log_flush_every": 100})     # 3 chunks of 100 and one of 50
    in_memory = run_closed_loop(config)
    on_disk = run_closed_loop(config, tmp_path)
    assert not (tmp_path / PARTS_DIR).exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [LOG_FILE]
    assert _compressions([tmp_path / LOG_FILE]) == {zipfile.ZIP_DEFLATED}   # stored chunks, a deflated log
    _same_ticks(on_disk.log, in_memory.log, 350)
    _same_ticks(load_log(tmp_path), in_memory.log, 350)
    _same_ticks(pickle.loads(pickle.dumps(load_log(tmp_path))), in_memory.log, 350)   # e.g. back from a worker
    streamed = on_disk.summary
    _assert_same_summary(streamed, summarize(load_log(tmp_path), wall_time=streamed["wall_time_s"]))


def _assert_same_summary(streamed, whole, path="summary") -> None:
    """Equal, floats to 1e-13 relative (a sum over chunks and one over the whole log round differently)."""
    if isinstance(whole, dict):
        assert streamed.keys() == whole.keys(), path
        for key in whole:
            _assert_same_summary(streamed[key], whole[key], f"{path}.{key}")
    elif isinstance(whole, list):
        assert len(streamed) == len(whole), path
        for a, b in zip(streamed, whole):
            _assert_same_summary(a, b, path)
    elif isinstance(whole, float):
        assert streamed == pytest.approx(whole, rel=1e-13, abs=0.0), path
    else:
        assert streamed == whole, path


def test_strings_of_different_widths_across_chunks_keep_their_full_text(tmp_path):
    """A chunk of 'optimal' and one of 'infeasible' (wider): the assembled column holds both unclipped."""
    writer = LogWriter(tmp_path, flush_every=2)
    for k, status in enumerate(["optimal", "optimal", "infeasible", "relaxed", "infeasible"]):
        writer.append(t=k * 1e-3, status=status)
    log = writer.close()
    assert log["status"].tolist() == ["optimal", "optimal", "infeasible", "relaxed", "infeasible"]
    assert log["status"].dtype == np.dtype("<U10")


def test_a_second_ctrl_c_of_older_taut_loses_nothing(recwarn):
    """Reproducer: log.npz cut short while being written (8 fields of 23 whole), the 4 chunks complete.
    Before: load_log preferred log.npz and failed (ValueError: EOF) or returned the 8 fields."""
    log = load_log(DATA / "second-ctrl-c")
    messages = [str(w.message) for w in recwarn.list if issubclass(w.category, RuntimeWarning)]
    assert len(messages) == 1 and "log.npz: ignored, unreadable" in messages[0]
    assert len(log) == 40 and len(log.arrays) == 23 and log.metadata["parts_skipped"] == 0
    # the ticks are those of the run: the same scenario run again gives them (states, wrenches and tensions to
    # 1e-12 relative, for another machine; derived figures such as m, ~0 N here, to the round-off of the tensions)
    reference = run_closed_loop(_crane(0.04, **{"allocation.backend": "qpsolvers:daqp"})).log   # as recorded
    assert np.array_equal(log["status"], reference["status"])
    round_off = 1e-12 * np.max(np.abs(reference["tensions"]))
    for key in set(log.arrays) - TIMINGS - {"status"}:
        primary = key in ("t", "x", "xdot", "tensions", "wrench", "alloc_W", "alloc_w")
        assert np.allclose(log[key], reference[key], rtol=1e-12, atol=0.0 if primary else round_off,
                           equal_nan=True), key


def test_a_chunk_cut_off_by_sigkill_in_older_taut_is_skipped_saying_so():
    """Reproducer: SIGKILL while the 4th chunk was written in place.  Before: BadZipFile, nothing readable."""
    with pytest.warns(RuntimeWarning, match=r"part-00003\.npz: chunk ignored, unreadable") as caught:
        log = load_log(DATA / "killed-in-part-write")
    assert len(caught) == 1
    assert len(log) == 30 and np.array_equal(log["t"], np.arange(30) * 1e-3)
    recorded_with = {"allocation.backend": "qpsolvers:daqp"}
    assert np.allclose(log["tensions"], run_closed_loop(_crane(0.03, **recorded_with)).log["tensions"], rtol=1e-12,
                       atol=1e-9)
    assert log.metadata["parts_skipped"] == 1 and log.metadata["skipped_files"] == ["part-00003.npz"]


KILL_WHILE_WRITING_THE_THIRD_CHUNK = """
import os, signal, sys, zipfile
real_open = zipfile.ZipFile.open
def open_member(self, name, mode="r", *args, **kwargs):
    member = real_open(self, name, mode, *args, **kwargs)
    if mode == "w" and "part-00002" in str(self.filename) and name == "tensions.npy":
        member.write(b"\\x93NUMPY")                # the chunk file is half written: kill the process now
        os.kill(os.getpid(), signal.SIGKILL)
    return member
zipfile.ZipFile.open = open_member
from taut.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.integration
def test_sigkill_while_a_chunk_is_written_loses_only_that_chunk(tmp_path):
    """taut simulate killed (SIGKILL) half-way through writing its third chunk: the two complete chunks are
    read back, bit for bit the ticks of an uninterrupted run, and the cut-off write is named in a warning.
    Before (chunks written in place): the half-written chunk made load_log fail with BadZipFile."""
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-c", KILL_WHILE_WRITING_THE_THIRD_CHUNK, "simulate", "crane-reduced",
                           "--backend", "closed-form", "--duration", "0.5", "--set", "simulation.log_flush_every=100",
                           "--out", str(out), "--quiet", "--no-plots"], capture_output=True, text=True, timeout=120)
    assert done.returncode == -9, done.stderr
    assert list((out / PARTS_DIR).glob(temporary_glob("part-*.npz")))      # the write that was cut off
    complete = sorted((out / PARTS_DIR).glob("part-*.npz"))
    assert [p.name for p in complete] == ["part-00000.npz", "part-00001.npz"]
    assert _compressions(complete) == {zipfile.ZIP_STORED}                  # chunks are stored as they are
    with pytest.warns(RuntimeWarning, match=r"\.part-00002\.npz\.\d+\.\w+\.tmp: chunk ignored, incomplete"):
        log = load_log(out)
    assert log.metadata["parts_skipped"] == 1
    reference = run_closed_loop(_crane(0.2, **{"allocation.backend": "closed-form"}))
    _same_ticks(log, reference.log, 200)


def test_a_damaged_log_with_nothing_to_recover_is_a_clear_error(tmp_path):
    shutil.copy(DATA / "second-ctrl-c" / LOG_FILE, tmp_path / LOG_FILE)
    with pytest.raises(RunLogError, match=r"no readable log \(log\.npz unreadable: ValueError: EOF"):
        load_log(tmp_path)
    with pytest.raises(RunLogError, match="not a readable log"):
        load_log(DATA / "killed-in-part-write" / PARTS_DIR / "part-00003.npz")
    with pytest.raises(FileNotFoundError):
        load_log(tmp_path / "nothing")


def test_a_writer_that_fails_leaves_the_previous_file_and_no_temporary(tmp_path):
    target = tmp_path / "summary.json"
    target.write_text("previous")
    with pytest.raises(OSError):
        with atomic_write(target, "w") as handle:
            handle.write("half of the new")
            raise OSError("disk full")
    assert target.read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_stop_ends_a_run_at_a_tick_boundary_and_keeps_a_consistent_log(tmp_path):
    """stop() is checked before each tick: True after 123 checks gives 123 ticks, the same as those of an
    uninterrupted run, stop_reason 'interrupted' in the result, the summary and the log on disk."""
    config = _crane(0.3, **{"simulation.log_flush_every": 50})
    calls = 0

    def stop() -> bool:
        nonlocal calls
        calls += 1
        return calls > 123

    result = run_closed_loop(config, tmp_path, stop=stop)
    assert result.interrupted and not result.completed and result.stop_reason == "interrupted"
    assert result.summary["stop_reason"] == "interrupted" and result.summary["n_ticks"] == 123
    stored = load_log(tmp_path)
    assert stored.metadata["stop_reason"] == "interrupted" and stored.metadata["completed"] is False
    _same_ticks(stored, run_closed_loop(config).log, 123)


def test_a_threading_event_stops_a_run_from_another_thread(tmp_path):
    event = threading.Event()
    timer = threading.Timer(0.3, event.set)
    timer.start()
    try:
        result = run_closed_loop(_crane(20.0), tmp_path, stop=event.is_set)
    finally:
        timer.cancel()
    assert result.interrupted and 0 < len(result.log) < 20_000
    with warnings.catch_warnings():
        warnings.simplefilter("error")            # a complete log: nothing to recover, nothing said
        stored = load_log(tmp_path)
    assert len(stored) == len(result.log) == result.summary["n_ticks"]
    assert np.array_equal(stored["t"], np.arange(len(stored)) * 1e-3)


# The peak RSS of this process's memory map (VmHWM): getrusage's ru_maxrss would also count the parent's
# pages the child held between fork and exec, i.e. the size of the pytest process that started it.
PEAK_RSS = """
import sys
from taut.cli import main
code = main(sys.argv[1:])
with open("/proc/self/status") as status:
    print(next(line.split()[1] for line in status if line.startswith("VmHWM:")))   # kB
sys.exit(code)
"""


@pytest.mark.integration
@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="reads the peak RSS from /proc (Linux)")
def test_memory_stays_flat_in_run_length(tmp_path):
    """Peak RSS of `taut simulate crane-reduced --backend closed-form --no-plots` for 2 s and 12 s of
    simulated time (1 kHz: 2 000 and 12 000 ticks), each in its own process, run side by side.  Before, the
    writer kept every chunk: 103 and 126 MB (+23 MB, 2.3 KB per tick); now the 12 s run must peak within
    20 % of the 2 s run and grow by less than 4 MB (0.4 KB per tick).  The ratio is 6:1 as for 60 s vs
    10 s, on shorter runs: those take 12 and 45-70 s of wall time here."""
    children = {}
    for seconds in (2, 12):
        children[seconds] = subprocess.Popen(
            [sys.executable, "-c", PEAK_RSS, "simulate", "crane-reduced", "--backend", "closed-form", "--duration",
             str(seconds), "--no-plots", "--quiet", "--out", str(tmp_path / f"run{seconds}")],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    peak = {}
    for seconds, child in children.items():
        out, err = child.communicate(timeout=300)
        assert child.returncode == 0, err
        peak[seconds] = int(out.strip().splitlines()[-1]) / 1024.0     # MiB
    assert len(load_log(tmp_path / "run12")) == 12_000
    assert peak[12] <= 1.2 * peak[2], peak
    assert peak[12] - peak[2] < 4.0, peak


def test_a_new_run_clears_the_summary_and_figures_of_an_earlier_one(tmp_path):
    """A run that stops before writing its own summary or figures must not leave an earlier run's next to its
    log (before, they stayed: a summary of another run beside this one's ticks)."""
    from taut.cli import main

    for name in ("summary.json", "states.png", "null_space.png"):
        (tmp_path / name).write_text("from an earlier run")
    assert main(["simulate", "crane-full", "--duration", "0.01", "--no-plots", "--quiet", "--out", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [LOG_FILE, "summary.json"]
    assert json.loads((tmp_path / "summary.json").read_text())["n_ticks"] == 10


def test_every_chunk_is_fsynced_with_its_folder_and_a_failed_fsync_is_raised(tmp_path, monkeypatch):
    """A chunk is renamed into place when written and made durable by the writer's thread: each chunk file
    and the parts folder are fsync'ed before the writer closes, and an fsync that fails (a full or failing
    disk) is raised by the writer (at the next chunk or at close), never lost in the thread."""
    from taut.sim import log as log_module

    synced: list[str] = []
    real_fsync = os.fsync

    def fsync(descriptor: int) -> None:
        synced.append(os.readlink(f"/proc/self/fd/{descriptor}"))
        real_fsync(descriptor)

    monkeypatch.setattr(log_module.os, "fsync", fsync)
    writer = LogWriter(tmp_path, flush_every=10)
    for k in range(25):
        writer.append(t=k * 1e-3)
    assert len(writer.close()) == 25
    parts = str(tmp_path / PARTS_DIR)
    assert [name for name in synced if name.startswith(parts + "/part-")] == \
        [f"{parts}/part-{i:05d}.npz" for i in range(3)]
    assert synced.count(parts) == 3

    def failing(descriptor: int) -> None:
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(log_module.os, "fsync", failing)
    writer = LogWriter(tmp_path / "again", flush_every=10)
    for k in range(15):
        writer.append(t=k * 1e-3)
    with pytest.raises(OSError, match="Input/output error"):
        writer.close()
