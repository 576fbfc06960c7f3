"""A back-end that hangs or crashes costs only itself: the forked worker of taut_bench.isolation."""

from __future__ import annotations

import os
import time

from taut_bench.isolation import run_isolated


def test_messages_are_relayed_and_a_finished_worker_reports_none():
    messages = []
    assert run_isolated(lambda send: (send(("progress", 3)), send(("run", {"a": 1}))), 10.0,
                        messages.append) is None
    assert messages == [("progress", 3), ("run", {"a": 1})]


def test_a_hanging_worker_is_stopped_and_says_where_it_was():
    messages = []
    started = time.monotonic()
    reason = run_isolated(lambda send: (send(("where", "solver X on set Y")), time.sleep(30)), 0.5,
                          messages.append)
    assert time.monotonic() - started < 10.0
    assert "time budget" in reason and "solver X on set Y" in reason


def test_a_crash_and_an_exception_are_reported():
    assert "exit code 3" in run_isolated(lambda send: os._exit(3), 10.0, lambda message: None)
    assert "ZeroDivisionError" in run_isolated(lambda send: 1 / 0, 10.0, lambda message: None)
