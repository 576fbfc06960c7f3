"""Worker processes of ``taut serve``: sessions whose requests no one can bound in time.

A C solver cannot be interrupted from the thread that called it, and OSQP,
Clarabel, cvxpy or HiGHS can run for as long as their options and data make
them (an ``open`` alone hung for minutes with some options).  So each session of
such a back-end (``isolation = "worker"`` in the policy) lives in a process of
its own, which the server kills when a request overruns its deadline: the
session is lost, and nothing else is.  Sessions of back-ends bounded by
construction stay in the server's thread (no process hop: on this project's
2-core VMs a second ZeroMQ process hop costs 150-215 µs per round trip).

Processes come from a fork server (:mod:`multiprocessing`'s ``forkserver``
start method) that has imported the solver packages once, so a new worker
starts in tens of ms without importing anything; a thread of the server keeps
``limits.spare_workers`` of them started and idle, so that an ``open`` does not
wait for one.  The server talks to a worker over a pipe
(:class:`multiprocessing.connection.Connection`, about 25 µs per round trip
here), one request at a time:

* to the worker: 8 bytes of the request's arrival time (``time.perf_counter``,
  the same clock in both processes on Linux), one byte of kind (:data:`OPEN`
  or :data:`REQUEST`), then the open's validated settings or the client's own
  request bytes;
* back: one byte of outcome (:data:`OPENED`, :data:`OPEN_REFUSED`,
  :data:`SOLVED`, :data:`ANSWERED`), then the reply bytes for the client.

A worker dies with the server (``PR_SET_PDEATHSIG`` on Linux, and an end of file
on its pipe anywhere) and ignores SIGINT: the server stops it.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import struct
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any

from taut.errors import RequestRefused
from taut.service import protocol
from taut.service.config import LimitsConfig

log = logging.getLogger("taut.serve")

#: Kinds of a message to a worker: open its session, or a client's request (solve, reset).
OPEN, REQUEST = b"o", b"r"
#: Outcomes of a worker's answer.
OPENED, OPEN_REFUSED, SOLVED, ANSWERED = b"o", b"x", b"s", b"-"
#: What a new worker sends once it is ready.
READY = b"ready"
#: How long a new worker may take to say it is ready, s (tens of ms usually).
START_TIMEOUT_S = 20.0
#: How long an open waits for a free worker process, s.
WAIT_FOR_WORKER_S = 5.0
#: How much lower a worker's scheduling priority is than the server's (``nice``).
WORKER_NICENESS = 5

_ARRIVAL = struct.Struct("<d")


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent (the fork server) exits with the server."""
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL(None).prctl(pr_set_pdeathsig, signal.SIGKILL)


def worker_main(connection: Connection, limits: LimitsConfig) -> None:
    """The loop of one worker process: build one session, answer its requests until the pipe closes.

    Parameters
    ----------
    connection : Connection
        The worker's end of the pipe to the server.
    limits : LimitsConfig
        The server's limits (array sizes, message size, cvxpy's compiled problems).
    """
    from taut.service.sessions import Session
    from taut.service.warm import warm_up

    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # a terminal's Ctrl-C is the server's to handle
    # Below the server's thread: a worker spinning in a solver until its deadline, or one warming up,
    # must not take a core from the requests the server answers itself.
    os.nice(WORKER_NICENESS)
    warm_up()
    connection.send_bytes(READY)
    session: Session | None = None
    while True:
        try:
            frame = connection.recv_bytes()
        except (EOFError, OSError):
            return
        (received,) = _ARRIVAL.unpack_from(frame)
        kind, body = frame[8:9], frame[9:]
        if kind == OPEN:
            opening = protocol.unpack(body, len(body))
            try:
                session = Session(opening["settings"], opening["n"], opening["m"], limits, tuple(opening["reply"]))
                outcome, answer = OPENED, protocol.reply(
                    opening["id"], opening["v"], session=opening["session"], backend=session.allocator.backend_name,
                    n=opening["n"], m=opening["m"])
            except RequestRefused as error:
                outcome, answer = OPEN_REFUSED, protocol.error_reply(opening["id"], error, opening["v"])
        else:
            outcome, answer = _answer(session, body, received, limits)
        connection.send_bytes(outcome + answer)
        if outcome == OPEN_REFUSED:
            return


def _answer(session: Any, body: bytes, received: float, limits: LimitsConfig) -> tuple[bytes, bytes]:
    """(outcome, reply) of a client's solve or reset request in a worker."""
    request_id = None
    v = protocol.PROTOCOL_VERSION
    try:
        message = protocol.unpack(body, limits.message_bytes)
        request_id = protocol.request_id(message)
        v = protocol.version(message)
        if protocol.operation(message) == "solve":
            return SOLVED, session.solve(message, request_id, received)
        session.allocator.reset()
        return ANSWERED, protocol.reply(request_id, v)
    except RequestRefused as error:
        return ANSWERED, protocol.error_reply(request_id, error, v)
    except Exception as error:  # a bug in one request must not end the session
        return ANSWERED, protocol.error_reply(request_id, protocol.refuse(
            "internal", f"the server failed on this request ({type(error).__name__}: {error})"), v)


@dataclass
class Pending:
    """A request for a worker session: waiting in its queue or in the worker's hands.

    Parameters
    ----------
    envelope : list of bytes
        The ROUTER envelope to answer to.
    client : bytes
        The client identity whose byte budget it counts against.
    op : str
        ``open``, ``solve``, ``reset`` or ``close``.
    request_id : int or str or None
        The request's id (for a reply the server writes itself).
    frame : bytes
        What goes to the worker (empty for ``close``, which the server handles).
    v : int
        The request's protocol version (that of the replies the server writes itself).
    arrived : float
        ``time.monotonic()`` of its arrival.
    """

    envelope: list[bytes]
    client: bytes
    op: str
    request_id: int | str | None
    frame: bytes
    v: int = protocol.PROTOCOL_VERSION
    arrived: float = field(default_factory=time.monotonic)

    @property
    def size(self) -> int:
        """Bytes it holds (what the client's and the server's byte budgets count)."""
        return len(self.frame)


def request_frame(received: float, kind: bytes, body: bytes) -> bytes:
    """The bytes of one message to a worker.

    Parameters
    ----------
    received : float
        ``time.perf_counter()`` of the request's arrival in the server.
    kind : bytes
        :data:`OPEN` or :data:`REQUEST`.
    body : bytes
        The open's settings (MessagePack) or the client's request.

    Returns
    -------
    bytes
    """
    return _ARRIVAL.pack(received) + kind + body


def open_body(session_id: str, request_id: int | str | None, settings: Mapping[str, Any], n: int | None,
              m: int | None, reply: tuple[str, ...] = (), v: int = protocol.PROTOCOL_VERSION) -> bytes:
    """The body of an :data:`OPEN` message: the id to use, the validated settings and sizes.

    Parameters
    ----------
    session_id : str
        The session's id (the server draws it).
    request_id : int or str or None
        The open request's id.
    settings : Mapping
        Allocator settings, the policy applied.
    n, m : int or None
        Declared sizes.
    reply : tuple of str
        The optional fields of its solve replies.
    v : int
        The open request's protocol version.

    Returns
    -------
    bytes
    """
    return protocol.pack({"session": session_id, "id": request_id, "settings": dict(settings), "n": n, "m": m,
                          "reply": list(reply), "v": v})


class Worker:
    """The server's handle on one worker process and the requests of its session.

    Parameters
    ----------
    process : multiprocessing.Process
        The started process.
    connection : Connection
        The server's end of its pipe.
    """

    def __init__(self, process: Any, connection: Connection) -> None:
        self.process = process
        self.connection = connection
        self.pid: int = process.pid
        #: The pipe's descriptor (readable when the worker answers or dies); kept after the pipe closes.
        self.fd = connection.fileno()
        #: The session it serves (set when its open succeeds).
        self.entry: Any = None
        #: The request it is working on, its deadline (s) and when that passes (``time.monotonic``).
        self.current: Pending | None = None
        self.deadline = 0.0
        self.deadline_at = float("inf")
        self.queue: deque[Pending] = deque()

    def send(self, pending: Pending, deadline: float) -> None:
        """Hand one request to the worker; its deadline starts now.

        Parameters
        ----------
        pending : Pending
            The request (not a close).
        deadline : float
            s.

        Raises
        ------
        OSError
            The worker is gone (its pipe is broken).
        """
        self.current = pending
        self.deadline = deadline
        self.deadline_at = time.monotonic() + deadline
        self.connection.send_bytes(pending.frame)

    def receive(self) -> tuple[bytes, bytes]:
        """The worker's answer to the current request: (outcome, reply bytes).

        Raises
        ------
        EOFError, OSError
            The worker died.
        """
        answer = self.connection.recv_bytes()
        self.deadline_at = float("inf")
        return answer[:1], answer[1:]

    def stop(self) -> None:
        """Kill the process (nothing in it is worth a goodbye) and close the pipe, without waiting for it.

        The fork server, its parent, reaps it; waiting here would hold every other client's reply.
        """
        if self.process.exitcode is None:
            self.process.kill()
        self.connection.close()

    def fate(self) -> str:
        """How the process ended, in words (``was killed by SIGABRT``, ``exited with 1``), waiting at most 0.1 s."""
        self.process.join(0.1)
        code = self.process.exitcode
        if code is None:
            return "stopped answering"
        if code < 0:
            return f"was killed by {signal.Signals(-code).name}"
        return f"exited with {code}"


class WorkerPool:
    """Started, idle worker processes for new sessions, kept ``limits.spare_workers`` strong.

    Parameters
    ----------
    limits : LimitsConfig
        ``workers`` (sessions in workers at once) and ``spare_workers``.
    preload : list of str
        Modules the fork server imports once (the back-ends of worker sessions and their packages).
    """

    def __init__(self, limits: LimitsConfig, preload: list[str]) -> None:
        self.limits = limits
        self._context = multiprocessing.get_context("forkserver")
        self._context.set_forkserver_preload(["taut.service.sessions", *preload, "taut.service.warm"])  # warm last
        self._spares: deque[Worker] = deque()
        self._wanted = threading.Event()
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._keep_spares, name="taut-serve-spares", daemon=True)
        #: Workers serving a session (or opening one).
        self.busy: dict[int, Worker] = {}

    def start(self) -> None:
        """Start the thread that starts the fork server and keeps the spare workers."""
        self._thread.start()

    def wait_ready(self, give_up: Callable[[], bool]) -> None:
        """Wait until the first spare worker is ready (at most :data:`START_TIMEOUT_S`, or until ``give_up()``).

        Parameters
        ----------
        give_up : callable
            Returns True when waiting is pointless (the server is stopping).
        """
        deadline = time.monotonic() + START_TIMEOUT_S
        while self.limits.spare_workers and not self._spares and time.monotonic() < deadline and not give_up():
            time.sleep(0.01)

    def _keep_spares(self) -> None:
        while not self._stopping.is_set():
            if len(self._spares) < self.limits.spare_workers and \
                    len(self.busy) + len(self._spares) < self.limits.workers + self.limits.spare_workers:
                worker = self._spawn()
                if worker is not None:
                    self._spares.append(worker)
                    continue
                self._stopping.wait(1.0)      # the fork server failed: do not spin
            self._wanted.wait(0.5)
            self._wanted.clear()

    def _spawn(self) -> Worker | None:
        ours, theirs = self._context.Pipe()
        process = self._context.Process(target=worker_main, args=(theirs, self.limits), daemon=True,
                                        name="taut-serve-worker")
        try:
            process.start()
        except OSError as error:
            log.warning("cannot start a worker process: %s", error)
            return None
        finally:
            theirs.close()
        worker = Worker(process, ours)
        try:
            if ours.poll(START_TIMEOUT_S) and ours.recv_bytes() == READY:
                return worker
        except (EOFError, OSError):
            pass
        log.warning("a worker process did not start (it %s)", worker.fate())
        worker.stop()
        return None

    def take(self) -> Worker | None:
        """An idle worker for a new session, or None when none is ready (another is being started).

        Returns
        -------
        Worker or None
        """
        while self._spares:
            worker = self._spares.popleft()
            self._wanted.set()
            if worker.process.exitcode is None:
                self.busy[worker.fd] = worker
                return worker
            worker.stop()
        self._wanted.set()
        return None

    def release(self, worker: Worker) -> None:
        """Forget a worker that was stopped (its session closed, or it overran or died).

        Parameters
        ----------
        worker : Worker
        """
        self.busy.pop(worker.fd, None)
        self._wanted.set()

    def close(self) -> None:
        """Stop the spare keeper and kill every worker process (server shutdown)."""
        self._stopping.set()
        self._wanted.set()
        for worker in [*self._spares, *self.busy.values()]:
            worker.stop()
        self._spares.clear()
        self.busy.clear()
        self._thread.join(0.2)   # a daemon: one caught starting a process ends with the server
