"""Run one back-end's share of a suite in a forked worker, so that a hang or a crash costs only that back-end.

A solver stuck inside its C code cannot be interrupted from Python (observed:
a full run spent minutes inside proxqp on the static-grid set, whose default
iteration limits allowed 10-18 s per marginally infeasible problem).  The worker
inherits the problem sets by ``fork`` and sends back messages through a pipe;
the parent relays them and kills the worker when the back-end's time budget
is spent.
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable
from typing import Any

Message = tuple[Any, ...]


def run_isolated(work: Callable[[Callable[[Message], None]], None], timeout_s: float,
                 on_message: Callable[[Message], None]) -> str | None:
    """Run ``work(send)`` in a forked process; ``on_message`` gets everything it sends.

    ``work`` may send ``("where", text)`` to say what it is doing (quoted when
    it has to be stopped).  Returns None when ``work`` finished, else why it
    did not: its exception, a crash of the worker, or the time budget.

    Parameters
    ----------
    work : callable
        ``work(send)``: the job; ``send`` passes one picklable message to this
        process.
    timeout_s : float
        Wall-time budget, s; past it the worker is killed.
    on_message : callable
        Gets each message ``work`` sends, in order.

    Returns
    -------
    str or None
        None when ``work`` finished, else why it did not.
    """
    context = multiprocessing.get_context("fork")
    receiver, sender = context.Pipe(duplex=False)

    def target() -> None:
        try:
            work(sender.send)
            sender.send(("done",))
        except BaseException as error:
            sender.send(("error", f"{type(error).__name__}: {error}"))
        finally:
            sender.close()

    process = context.Process(target=target, daemon=True)
    process.start()
    sender.close()
    deadline = time.monotonic() + timeout_s
    where = "starting"
    try:
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                process.kill()
                return f"stopped after its time budget of {timeout_s:.0f} s, while at: {where}"
            if not receiver.poll(min(remaining, 1.0)):
                if not process.is_alive() and not receiver.poll():
                    return f"the worker exited with code {process.exitcode}, while at: {where}"
                continue
            try:
                message = receiver.recv()
            except EOFError:
                process.join(5.0)
                return f"the worker died (exit code {process.exitcode}), while at: {where}"
            if message[0] == "done":
                return None
            if message[0] == "error":
                return f"{message[1]} (while at: {where})"
            if message[0] == "where":
                where = message[1]
            on_message(message)
    finally:
        receiver.close()
        process.join(5.0)
