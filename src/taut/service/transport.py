"""The ZeroMQ side of ``taut serve``: one ROUTER socket, one thread, worker processes, graceful stop.

A ROUTER socket lets any number of clients (DEALER or REQ sockets, tcp or ipc)
share one server: each message arrives with its sender's identity frame, and
the reply goes back with it.  The server's thread receives every request in
arrival order and answers those of in-process sessions itself, one at a time
(bounded by construction, and the cheapest per round trip); requests of worker
sessions go to their processes (:mod:`taut.service.workers`) and their answers
are sent when they come, while the thread goes on serving everyone else.  A
``zmq.Poller`` waits on the socket and on the workers' pipes together, with a
timeout that wakes the thread at the next request deadline, at the next idle
sweep and at least every :data:`WAKE_MS`.

Frames: ``[identity, payload]`` from a DEALER, ``[identity, b"", payload]``
from a REQ socket; the reply uses the same envelope.  The client identity that
limits count against is the CURVE public key (the ``User-Id`` ZeroMQ's
authenticator gives the message) or, without CURVE, the connection.  A request
larger than ``limits.message_bytes`` is answered with ``too-large``; one larger
than :data:`HARD_LIMIT_FACTOR` times that is cut off by ZeroMQ before it is read
(its connection is dropped without a reply), and ZeroMQ holds at most
:data:`QUEUED_PER_CONNECTION` messages per connection before it stops reading
from it.

Before binding ``ipc://PATH`` the server refuses a PATH that exists and is not
a socket (ZeroMQ would delete it) and a socket another server is listening on
(ZeroMQ would take it over); a socket left by a dead server is reused.

SIGINT and SIGTERM stop the loop after the request in hand (in-process
requests are bounded, so within the deadline); worker processes are killed,
queued replies get :data:`LINGER_MS` to leave, every session is closed with a
log line, and :func:`serve` returns 0, all within 2 s.
"""

from __future__ import annotations

import gc
import logging
import math
import os
import signal
import socket
import stat
import threading
import time
from pathlib import Path
from types import FrameType

import zmq

from taut.allocation.registry import spec_of
from taut.errors import ConfigError
from taut.service import protocol
from taut.service.config import ServerConfig, endpoint_host, is_loopback
from taut.service.dispatch import Dispatcher
from taut.service.keys import secure_server_socket
from taut.service.policy import Policy
from taut.service.warm import warm_up
from taut.service.workers import WorkerPool

log = logging.getLogger("taut.serve")

#: Messages above this multiple of ``limits.message_bytes`` are dropped by ZeroMQ itself (ZMQ_MAXMSGSIZE).
HARD_LIMIT_FACTOR = 2
#: Requests ZeroMQ queues per connection before it stops reading from that client (ZMQ_RCVHWM): with the
#: hard size limit, what one connection can make the server hold is bounded.
QUEUED_PER_CONNECTION = 16
#: The longest the loop waits before it looks at the stop flag, idle sessions and waiting opens, ms.
WAKE_MS = 100
#: How long a stopping server keeps flushing queued replies, ms.
LINGER_MS = 500
#: Seconds between two sweeps for idle sessions.
SWEEP_S = 1.0
#: Requests read from the socket in a row before the workers' pipes are looked at again.
BURST = 64


def check_security(config: ServerConfig, insecure: bool) -> None:
    """Refuse a non-loopback endpoint without CURVE keys unless ``insecure``.

    Parameters
    ----------
    config : ServerConfig
        The server's settings.
    insecure : bool
        ``--insecure``: allow it.

    Raises
    ------
    ConfigError
        Naming the endpoint and the two ways out.
    """
    if config.curve is None and not insecure and not is_loopback(config.bind):
        what = "an abstract socket (no file, so no file permissions keep anyone on this machine out)" \
            if config.bind.startswith("ipc://@") else "not a loopback address"
        raise ConfigError(f"bind: {config.bind} is {what}; anyone who reaches it could drive the allocator: "
                          "configure [curve] keys (taut serve --keygen DIR) or pass --insecure")


def check_ipc_path(endpoint: str) -> None:
    """Refuse an ``ipc://PATH`` that is not free for this server: a file that is not a socket, or a live socket.

    ZeroMQ unlinks whatever lies at PATH before it binds, so without this check
    a server would delete a regular file there, or silently take the socket
    over from another server that is listening on it.  A socket nobody listens
    on (left by a server that was killed) is free.

    Parameters
    ----------
    endpoint : str
        The endpoint to bind (anything but ``ipc://PATH`` passes).

    Raises
    ------
    ConfigError
        Naming the path and what is there.
    """
    if not endpoint.startswith("ipc://") or endpoint.startswith("ipc://@"):
        return
    path = endpoint[len("ipc://"):]
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError as error:
        raise ConfigError(f"bind: cannot inspect {path}: {error.strerror}") from None
    if not stat.S_ISSOCK(mode):
        raise ConfigError(f"bind: {path} exists and is not a socket; taut serve does not replace it (ZeroMQ "
                          "would delete it): choose another path or remove it yourself")
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as probe:
        probe.settimeout(1.0)
        try:
            probe.connect(path)
        except OSError:
            return      # nobody listens: a socket left by a server that is gone
    raise ConfigError(f"bind: {path} is the socket of a server that is running; stop it first or choose "
                      "another path")


def envelope_and_payload(frames: list[bytes]) -> tuple[list[bytes], bytes | None]:
    """Split a ROUTER message into the envelope to answer to and the payload (None if malformed).

    Parameters
    ----------
    frames : list of bytes
        The frames received.

    Returns
    -------
    envelope : list of bytes
    payload : bytes or None
    """
    if len(frames) == 2:
        return frames[:1], frames[1]
    if len(frames) == 3 and frames[1] == b"":
        return frames[:2], frames[2]
    return frames[:1], None


def worker_modules(policy: Policy) -> list[str]:
    """The modules a worker process needs: the back-end modules and packages of the policy's worker back-ends.

    (A fork server skips those it cannot import: back-ends not installed here.)

    Parameters
    ----------
    policy : Policy
        The server's policy.

    Returns
    -------
    list of str
    """
    specs = [spec_of(name) for name, entry in policy.config.backends.items() if entry.isolation == "worker"]
    return sorted({spec.module for spec in specs} | {package for spec in specs for package in spec.packages})


class Server:
    """``taut serve``: bind, serve until stopped, close every session.

    Parameters
    ----------
    config : ServerConfig
    insecure : bool
        Allow a non-loopback endpoint without CURVE (the ``--insecure`` flag).
    stop_after : float, optional
        Stop by itself after this many seconds (tests, benchmarks).

    Raises
    ------
    ConfigError
        A non-loopback endpoint without keys.
    """

    def __init__(self, config: ServerConfig, insecure: bool = False, stop_after: float | None = None) -> None:
        check_security(config, insecure)
        self.config = config
        self.stop_after = stop_after
        limits = config.limits
        self.policy = Policy(config.policy, limits.deadline, limits.time_limit, limits.rtol)
        self.endpoint: str | None = None
        self._stop_reason: str | None = None
        self._router: zmq.Socket[bytes] | None = None

    def stop(self, reason: str = "stop requested") -> None:
        """Ask the loop to stop after the request in hand (safe from a signal handler or another thread).

        Parameters
        ----------
        reason : str
            For the log.
        """
        self._stop_reason = self._stop_reason or reason

    def _on_signal(self, number: int, frame: FrameType | None) -> None:
        self.stop(signal.Signals(number).name)

    def _send(self, envelope: list[bytes], reply: bytes) -> None:
        assert self._router is not None
        self._router.send_multipart([*envelope, reply])

    def run(self) -> int:
        """Serve until stopped; returns the exit code (0).

        Raises
        ------
        ConfigError
            The endpoint cannot be bound (or is taken), or the CURVE key files are unusable.
        """
        limits = self.config.limits
        check_ipc_path(self.config.bind)
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, self._on_signal)
            signal.signal(signal.SIGTERM, self._on_signal)
        def stopping() -> bool:
            return self._stop_reason is not None

        pool = None
        modules = worker_modules(self.policy)
        if modules and limits.workers:
            pool = WorkerPool(limits, modules)
            pool.start()   # the fork server imports the solver packages while this thread does the same
        dispatcher = Dispatcher(limits, self.policy, pool, self._send)
        offered = dispatcher.offered
        warm_up((name for name in offered if self.policy.config.backends[name].isolation == "in-process"),
                stopping)
        if pool is not None:
            pool.wait_ready(stopping)
        context = zmq.Context()
        router: zmq.Socket[bytes] = context.socket(zmq.ROUTER)
        self._router = router
        authenticator = None
        try:
            router.setsockopt(zmq.MAXMSGSIZE, HARD_LIMIT_FACTOR * limits.message_bytes)
            router.setsockopt(zmq.RCVHWM, QUEUED_PER_CONNECTION)
            host = endpoint_host(self.config.bind)
            if host is not None and ":" in host:
                router.setsockopt(zmq.IPV6, 1)  # an IPv6 literal, tcp://[::1]:PORT (off for IPv4, which it would map)
            router.setsockopt(zmq.LINGER, LINGER_MS)
            router.setsockopt(zmq.RCVTIMEO, WAKE_MS)
            if self.config.curve is not None:
                authenticator = secure_server_socket(context, router, Path(self.config.curve.server_secret_key),
                                                     Path(self.config.curve.authorized_clients))
            try:
                router.bind(self.config.bind)
            except zmq.ZMQError as error:
                raise ConfigError(f"bind: cannot bind {self.config.bind}: {error}") from None
            self.endpoint = router.get_string(zmq.LAST_ENDPOINT)
            log.info("listening on %s (%s; limits: %s; %d back-ends offered, %s)", self.endpoint,
                     "CURVE" if authenticator else "no authentication",
                     ", ".join(f"{k}={v}" for k, v in limits.model_dump().items()), len(offered),
                     "worker processes ready" if pool else "no worker processes")
            # Everything imported so far lives as long as the server: the garbage collector need not scan it
            # again (a full collection of the solver packages' objects takes tens of ms, on some request's clock).
            gc.collect()
            gc.freeze()
            if self._stop_reason is None:
                self._loop(router, dispatcher, authenticator is not None)
            log.info("stopping (%s): %d sessions to close", self._stop_reason, len(dispatcher.sessions))
        finally:
            if pool is not None:
                pool.close()
            dispatcher.close_all("closed at shutdown")
            router.close(linger=LINGER_MS)
            if authenticator is not None:
                authenticator.stop()
            context.term()
            self._router = None
            gc.unfreeze()   # so that the interpreter's exit frees them as it would have (nanobind counts leaks)
        log.info("stopped")
        return 0

    def _loop(self, router: zmq.Socket, dispatcher: Dispatcher, curve: bool) -> None:
        deadline = None if self.stop_after is None else time.monotonic() + self.stop_after
        next_sweep = time.monotonic() + SWEEP_S
        poller = zmq.Poller()
        poller.register(router, zmq.POLLIN)
        watched: set[int] = set()
        while self._stop_reason is None:
            if not dispatcher.working and not dispatcher.waiting:
                # Nothing to wait for but the socket: a blocking receive (RCVTIMEO), the cheapest wait; a
                # zmq.Poller costs 10-20 µs more per round trip on this project's machine.
                self._serve_one(router, dispatcher, curve, 0)
            else:
                if watched != dispatcher.working.keys():
                    for fd in watched - dispatcher.working.keys():
                        poller.unregister(fd)
                    for fd in dispatcher.working.keys() - watched:
                        poller.register(fd, zmq.POLLIN)
                    watched = set(dispatcher.working)
                until_deadline = dispatcher.check_deadlines()
                wait = WAKE_MS if until_deadline > WAKE_MS / 1000.0 else math.ceil(max(0.0, until_deadline) * 1000.0)
                for source, _ in poller.poll(wait):
                    if source is router:
                        for _ in range(BURST):
                            if not self._serve_one(router, dispatcher, curve, zmq.NOBLOCK):
                                break
                    elif source in dispatcher.working:
                        dispatcher.on_worker(dispatcher.working[source])
                dispatcher.check_deadlines()
                dispatcher.assign_workers()
            now = time.monotonic()
            if now >= next_sweep:
                dispatcher.expire_idle()
                next_sweep = now + SWEEP_S
            if deadline is not None and now >= deadline:
                self.stop(f"--stop-after {self.stop_after:g} s elapsed")

    def _serve_one(self, router: zmq.Socket, dispatcher: Dispatcher, curve: bool, flags: int) -> bool:
        """Receive one request (``flags``: 0 waits up to RCVTIMEO) and answer it; False when none came."""
        try:
            if curve:
                parts = router.recv_multipart(flags, copy=False)
                client = str(parts[-1].get("User-Id")).encode()
                frames = [part.bytes for part in parts]
            else:
                frames = router.recv_multipart(flags)
                client = frames[0]
        except zmq.Again:
            dispatcher.cpu_mark = time.thread_time()
            return False
        envelope, payload = envelope_and_payload(frames)
        if payload is None:
            answer: bytes | None = protocol.error_reply(None, protocol.refuse(
                "bad-message", f"expected one payload frame after the identity (and an optional empty "
                               f"delimiter), got {len(frames) - 1} frames"))
        else:
            answer = dispatcher.handle(payload, client, envelope)
        if answer is not None:
            router.send_multipart([*envelope, answer])
        # Read now, while the client reads its reply, not on the next request's path (Dispatcher.cpu_mark).
        dispatcher.cpu_mark = time.thread_time()
        return True


def serve(config: ServerConfig, insecure: bool = False, stop_after: float | None = None) -> int:
    """Run a server until SIGINT/SIGTERM (or ``stop_after`` s); returns the exit code.

    Parameters
    ----------
    config : ServerConfig
        The server's settings.
    insecure : bool
        Allow a non-loopback endpoint without CURVE keys.
    stop_after : float, optional
        Stop by itself after this many s.

    Raises
    ------
    ConfigError
        See :class:`Server`.
    """
    return Server(config, insecure, stop_after).run()
