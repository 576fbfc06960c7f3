"""One request in, one reply out: the operations of ``taut serve`` on its sessions.

:meth:`Dispatcher.handle` is total: whatever bytes arrive, it returns reply
bytes (an error reply with a code when the request cannot be served), or None
when the request went to a worker process whose answer comes later (through
``send``, when :meth:`Dispatcher.on_worker` reads it); it never raises, so
nothing a client sends can stop the server.

Every ``solve`` and ``reset`` has a deadline (``limits.deadline``, or the
back-end's own in the policy), every ``open`` one too (``limits.open_deadline``,
or the back-end's if longer: an open builds the solver, probe solves included).
A worker session whose request overruns it has its process killed: the request
is answered ``deadline``, the session is closed, and the requests queued behind
it get ``unknown-session`` saying so.
A session in the server's thread is bounded by construction; should one of its
requests take more of the thread's CPU time than its deadline anyway, it is
answered ``deadline`` and closed the same way.
"""

from __future__ import annotations

import logging
import time
from collections import Counter, deque
from collections.abc import Callable, Mapping
from typing import Any

from taut.allocation.registry import available_backends
from taut.errors import RequestRefused
from taut.service import protocol
from taut.service.config import LimitsConfig
from taut.service.policy import Policy, taut_policy
from taut.service.sessions import Entry, Session, SessionTable, new_session_id
from taut.service.workers import (
    OPEN,
    OPENED,
    REQUEST,
    SOLVED,
    WAIT_FOR_WORKER_S,
    Pending,
    Worker,
    WorkerPool,
    open_body,
    request_frame,
)

log = logging.getLogger("taut.serve")

#: Sends a reply to a ROUTER envelope.
Send = Callable[[list[bytes], bytes], None]


class Dispatcher:
    """Decode a request, apply it to its session (here or in its worker process), encode the reply.

    Parameters
    ----------
    limits : LimitsConfig
        The server's limits.
    policy : Policy, optional
        What clients may open and set (default: taut's policy with ``limits``' maxima).
    workers : WorkerPool, optional
        Where sessions of ``worker`` back-ends run; without one (tests of the
        decoder, the bench's breakdown) every session runs in this thread.
    send : callable, optional
        ``send(envelope, reply)`` for the replies of worker processes.
    """

    def __init__(self, limits: LimitsConfig, policy: Policy | None = None, workers: WorkerPool | None = None,
                 send: Send | None = None) -> None:
        self.limits = limits
        self.policy = policy or Policy(taut_policy(), limits.deadline, limits.time_limit, limits.rtol)
        self.sessions = SessionTable(limits)
        self.workers = workers
        self.send: Send = send or (lambda envelope, reply: None)
        # At start, not on the first info: listing them imports the solver packages (cvxpy: about 1 s),
        # which would stall the first request past a control loop's timeout.
        #: The back-ends clients may open here (the policy's, installed), in the registry's order.
        self.offered = self.policy.offered(available_backends())
        self._queued_bytes: Counter[bytes] = Counter()
        self._total_bytes = 0
        #: Opens waiting for a worker process.
        self.waiting: deque[tuple[Pending, Entry]] = deque()
        #: The workers with a request in hand, by pipe descriptor (what the server's loop must watch).
        self.working: dict[int, Worker] = {}
        #: ``time.thread_time()`` read by the server's loop after its last reply left (None: read it when the
        #: next request comes).  The thread is blocked between the two, so the CPU time since is the request's,
        #: plus the microseconds of its receive: the supervision's clock read off the request's path.
        self.cpu_mark: float | None = None

    # -- requests ---------------------------------------------------------------------------------------

    def handle(self, payload: bytes, client: bytes = b"", envelope: list[bytes] | None = None) -> bytes | None:
        """The reply to one request payload, or None when a worker process will answer it (never raises).

        Parameters
        ----------
        payload : bytes
            One MessagePack request.
        client : bytes
            The client's identity (its CURVE key, or its connection): what its limits count against.
        envelope : list of bytes, optional
            Where a later reply goes (``send``).

        Returns
        -------
        bytes or None
            The MessagePack reply (an error reply for a bad request), or None.
        """
        received = time.perf_counter()
        spent = self.cpu_mark
        if spent is None:      # no loop marked the CPU clock since the last request: read it now
            spent = time.thread_time()
        self.cpu_mark = None
        request_id = None
        v = protocol.PROTOCOL_VERSION
        try:
            message = protocol.unpack(payload, self.limits.message_bytes)
            request_id = protocol.request_id(message)
            v = protocol.version(message)
            op = protocol.operation(message)
            if op == "solve":
                entry = self.sessions.get(protocol.session_field(message, "solve"))
                if entry.session is None:
                    self._to_worker(entry, Pending(envelope or [], client, op, request_id,
                                                   request_frame(received, REQUEST, payload), v))
                    return None
                answer = entry.session.solve(message, request_id, received)
                entry.solves += 1
                return self._in_time(entry, answer, op, request_id, received, spent, v)
            if op == "open":
                return self._open(message, request_id, received, spent, client, envelope or [], v)
            if op == "info":
                return self._info(message, request_id, v)
            entry = self.sessions.get(protocol.session_field(message, op))
            if entry.session is None:
                frame = request_frame(received, REQUEST, payload) if op == "reset" else b""
                self._to_worker(entry, Pending(envelope or [], client, op, request_id, frame, v))
                return None
            if op == "close":
                self._drop(entry, "closed by its client")
                return protocol.reply(request_id, v)
            entry.session.allocator.reset()
            log.info("session %s reset (previous tensions and warm start dropped)", entry.id[:8])
            return self._in_time(entry, protocol.reply(request_id, v), op, request_id, received, spent, v)
        except RequestRefused as error:
            return protocol.error_reply(request_id, error, v)
        except Exception as error:  # a bug in one request must not stop the server
            log.exception("internal error while serving a request")
            return protocol.error_reply(request_id, protocol.refuse(
                "internal", f"the server failed on this request ({type(error).__name__}: {error})"), v)

    def _open_deadline(self, entry: Entry) -> float:
        """The deadline of a session's open, s: ``limits.open_deadline``, or its back-end's deadline if longer."""
        return max(self.limits.open_deadline, entry.deadline)

    def _in_time(self, entry: Entry, answer: bytes, op: str, request_id: int | str | None, received: float,
                 spent: float, v: int) -> bytes:
        """``answer``, or ``deadline`` (and the session closed) if a request served here took too long.

        Judged by this thread's CPU time since ``spent`` (``time.thread_time``: read by the server's loop
        after its previous reply left, :attr:`cpu_mark`, or as the request came), not the wall clock: what
        the request itself cost (and its receive), not how long the machine's other processes kept the
        thread waiting.  The CPU time is read again only when the wall clock since ``received``
        (``time.perf_counter``) is over the deadline: the request's own CPU time cannot be more than that
        (reading it is a system call, 1.4-2.5 µs here, where the wall clock costs 0.1 µs).
        """
        deadline = self._open_deadline(entry) if op == "open" else entry.deadline
        if time.perf_counter() - received <= deadline:
            return answer
        took = time.thread_time() - spent
        if took <= deadline:
            return answer
        log.warning("session %s (backend %s, served in-process) took %.3g s of CPU for one %s, over its deadline "
                    "of %g s", entry.id[:8], entry.backend, took, op, deadline)
        reason = f"closed: its {op} took {took:.3g} s, over the deadline of {deadline:g} s"
        self._drop(entry, reason)
        return protocol.error_reply(request_id, protocol.refuse(
            "deadline", f"{op}: took {took:.3g} s, over the server's deadline of {deadline:g} s; the session "
                        "was closed, open a new one"), v)

    def _open(self, message: Mapping[str, Any], request_id: int | str | None, received: float, spent: float,
              client: bytes, envelope: list[bytes], v: int) -> bytes | None:
        requested, n, m = protocol.open_fields(message, self.limits)
        reply = protocol.reply_choice(message)
        settings, backend_policy = self.policy.settings(requested)
        backend = settings["backend"]
        deadline = self.policy.limits_of(backend)[0]
        in_worker = backend_policy.isolation == "worker" and self.workers is not None
        if in_worker and len(self.workers.busy) + len(self.waiting) >= self.limits.workers:  # type: ignore[union-attr]
            raise protocol.refuse("session-limit", f"the server already runs {self.limits.workers} sessions in "
                                                   f"worker processes, its limit (limits.workers); {backend} "
                                                   "sessions need one each")
        self.sessions.reserve(client)
        session_id = new_session_id()
        if not in_worker:
            try:
                session = Session(settings, n, m, self.limits, reply)
            except RequestRefused:
                self.sessions.release(client)
                raise
            entry = Entry(session_id, client, session.allocator.backend_name, n, m, deadline, session=session)
            self.sessions.add(entry)
            answer = protocol.reply(request_id, v, session=session_id, backend=entry.backend, n=n, m=m)
            return self._in_time(entry, answer, "open", request_id, received, spent, v)
        pending = Pending(envelope, client, "open", request_id,
                          request_frame(received, OPEN, open_body(session_id, request_id, settings, n, m, reply, v)),
                          v)
        try:
            self._charge(pending)
        except RequestRefused:
            self.sessions.release(client)
            raise
        self.waiting.append((pending, Entry(session_id, client, backend, n, m, deadline)))
        self.assign_workers()
        return None

    def _info(self, message: Mapping[str, Any], request_id: int | str | None, v: int) -> bytes:
        protocol.check_keys(message, "info", ())
        from taut import __version__

        return protocol.reply(request_id, v, protocol=protocol.PROTOCOL_VERSION,
                              protocols=list(protocol.PROTOCOL_VERSIONS), taut=__version__,
                              backends=self.offered, operations=list(protocol.OPERATIONS),
                              limits=self.limits.model_dump(), sessions=len(self.sessions))

    # -- worker sessions --------------------------------------------------------------------------------

    def _charge(self, pending: Pending) -> None:
        """Count a request waiting for a worker against its client's and the server's byte budgets."""
        size = pending.size
        if self._queued_bytes[pending.client] + size > self.limits.client_bytes:
            raise protocol.refuse("queue-full", f"this client's requests waiting for its sessions would hold "
                                                f"{self._queued_bytes[pending.client] + size} bytes, over its "
                                                "limit (limits.client_bytes): wait for the replies first")
        if self._total_bytes + size > self.limits.total_bytes:
            raise protocol.refuse("queue-full", "the requests waiting for worker sessions fill the server's "
                                                "buffer (limits.total_bytes): try again shortly")
        self._queued_bytes[pending.client] += size
        self._total_bytes += size

    def _uncharge(self, pending: Pending) -> None:
        self._queued_bytes[pending.client] -= pending.size
        self._total_bytes -= pending.size
        if self._queued_bytes[pending.client] <= 0:
            del self._queued_bytes[pending.client]

    def _to_worker(self, entry: Entry, pending: Pending) -> None:
        worker: Worker = entry.worker
        self._charge(pending)
        if worker.current is None and not worker.queue:
            self._dispatch(worker, pending)
        else:
            worker.queue.append(pending)

    def _dispatch(self, worker: Worker, pending: Pending) -> None:
        """Give the worker its next request; a close is the server's own to carry out."""
        if pending.op == "close":
            self._uncharge(pending)
            self._drop(worker.entry, "closed by its client")
            self.send(pending.envelope, protocol.reply(pending.request_id, pending.v))
            return
        try:
            worker.send(pending, self._open_deadline(worker.entry) if pending.op == "open" else worker.entry.deadline)
            self.working[worker.fd] = worker
        except OSError:
            self._end(worker, "internal", f"the worker process of this session {worker.fate()}")

    def assign_workers(self) -> None:
        """Hand waiting opens to ready workers; refuse those that waited too long (called by the loop)."""
        while self.waiting and self.workers is not None:
            pending, entry = self.waiting[0]
            if time.monotonic() - pending.arrived > WAIT_FOR_WORKER_S:
                self.waiting.popleft()
                self._uncharge(pending)
                self.sessions.release(entry.owner)
                self.send(pending.envelope, protocol.error_reply(pending.request_id, protocol.refuse(
                    "session-limit", f"no worker process for a {entry.backend} session became free within "
                                     f"{WAIT_FOR_WORKER_S:g} s; try again"), pending.v))
                continue
            worker = self.workers.take()
            if worker is None:
                return
            self.waiting.popleft()
            entry.worker, worker.entry = worker, entry
            self._dispatch(worker, pending)

    def on_worker(self, worker: Worker) -> None:
        """Read a worker's answer (or its death) and pass it on; start its next request.

        Parameters
        ----------
        worker : Worker
            A worker whose pipe is readable.
        """
        try:
            outcome, answer = worker.receive()
        except (EOFError, OSError):
            self._end(worker, "internal", f"the worker process of this session {worker.fate()}")
            return
        pending, entry = worker.current, worker.entry
        worker.current = None
        del self.working[worker.fd]
        if pending is None:
            return
        self._uncharge(pending)
        if pending.op == "open":
            if outcome == OPENED:
                entry.backend = protocol.unpack(answer, len(answer))["backend"]
                self.sessions.add(entry)
            else:
                self.sessions.release(entry.owner)
                self._stop(worker)
        elif outcome == SOLVED:
            entry.solves += 1
        elif pending.op == "reset":
            log.info("session %s reset (previous tensions and warm start dropped)", entry.id[:8])
        self.send(pending.envelope, answer)
        while worker.current is None and worker.queue and worker.entry is not None:
            self._dispatch(worker, worker.queue.popleft())

    def check_deadlines(self) -> float:
        """Kill the workers whose request overran its deadline; the seconds until the next deadline.

        Returns
        -------
        float
            s until the earliest deadline still running (inf: none).
        """
        now = time.monotonic()
        earliest = float("inf")
        for worker in list(self.working.values()):
            if now >= worker.deadline_at and worker.current is not None:
                op, deadline = worker.current.op, worker.deadline
                self._end(worker, "deadline", f"{op}: no answer within the server's deadline of {deadline:g} s; "
                                              "its worker process was killed and the session closed",
                          reason=f"closed: its {op} overran the deadline of {deadline:g} s (worker process killed)")
            else:
                earliest = min(earliest, worker.deadline_at - now)
        return earliest

    def _end(self, worker: Worker, code: str, message: str, reason: str = "") -> None:
        """A worker overran or died: answer its request and its queue, close its session, forget it."""
        worker.process.kill()
        entry = worker.entry
        reason = reason or f"closed: {message}"
        log.warning("session %s (backend %s, worker pid %d): %s", entry.id[:8], entry.backend, worker.pid, message)
        if worker.current is not None:
            pending, worker.current = worker.current, None
            self.working.pop(worker.fd, None)     # not there when the pipe broke as the request was sent
            self._uncharge(pending)
            if pending.op == "open":
                self.sessions.release(entry.owner)
            self.send(pending.envelope, protocol.error_reply(pending.request_id, protocol.refuse(code, message),
                                                             pending.v))
        self.sessions.drop(entry, reason)   # nothing to drop when the open itself overran
        self._stop(worker)
        self._refuse_queue(worker, entry.id, reason)

    def _refuse_queue(self, worker: Worker, session_id: str, reason: str) -> None:
        while worker.queue:
            pending = worker.queue.popleft()
            self._uncharge(pending)
            self.send(pending.envelope, protocol.error_reply(pending.request_id, protocol.refuse(
                "unknown-session", f"session: {session_id} was {reason}; open a new one"), pending.v))

    def _stop(self, worker: Worker) -> None:
        worker.stop()
        if self.workers is not None:
            self.workers.release(worker)

    def _drop(self, entry: Entry, reason: str) -> None:
        """Close a session; a worker session's process is stopped, its queued requests refused."""
        self.sessions.drop(entry, reason)
        worker = entry.worker
        if worker is not None:
            self._stop(worker)
            self._refuse_queue(worker, entry.id, reason)

    def expire_idle(self) -> int:
        """Close the sessions idle for longer than ``limits.idle_expiry``; returns how many."""
        idle = [entry for entry in self.sessions.idle()
                if entry.worker is None or (entry.worker.current is None and not entry.worker.queue)]
        for entry in idle:
            self._drop(entry, f"expired after {self.limits.idle_expiry:g} s idle")
        return len(idle)

    def close_all(self, reason: str) -> None:
        """Close every session (server shutdown); waiting opens are dropped unanswered.

        Parameters
        ----------
        reason : str
            For the log.
        """
        for entry in self.sessions.entries():
            self._drop(entry, reason)
        self.waiting.clear()
