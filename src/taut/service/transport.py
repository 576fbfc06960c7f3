"""The ZeroMQ side of ``taut serve``: one ROUTER socket, one thread, graceful stop.

A ROUTER socket lets any number of clients (DEALER or REQ sockets, tcp or ipc)
share one server: each message arrives with its sender's identity frame, and
the reply goes back with it.  The server receives, solves and replies in one
thread, one request at a time and in arrival order.  That makes every session's
requests sequential (a persistent OSQP/Clarabel/cvxpy workspace is never used
by two calls at once) and costs the least per round trip; CPython's global
interpreter lock would serialise the allocator's Python code across threads
anyway.  To use more cores, run one server per robot (each its own endpoint).

Frames: ``[identity, payload]`` from a DEALER, ``[identity, b"", payload]``
from a REQ socket; the reply uses the same envelope.  A request larger than
``limits.message_bytes`` is answered with ``too-large``; one larger than
:data:`HARD_LIMIT_FACTOR` times that is cut off by ZeroMQ before it is read
(its connection is dropped without a reply), so no client can exhaust memory.

SIGINT and SIGTERM stop the loop after the request in hand is answered;
queued replies are flushed (socket linger), every session is closed with a
log line, and :func:`serve` returns 0.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
from pathlib import Path
from types import FrameType

import zmq

from taut.errors import ConfigError
from taut.service import protocol
from taut.service.config import ServerConfig, endpoint_host, is_loopback
from taut.service.dispatch import Dispatcher
from taut.service.keys import secure_server_socket

log = logging.getLogger("taut.serve")

#: Messages above this multiple of ``limits.message_bytes`` are dropped by ZeroMQ itself (ZMQ_MAXMSGSIZE).
HARD_LIMIT_FACTOR = 16
#: Requests ZeroMQ queues per connection before it stops reading from that client (ZMQ_RCVHWM): with the
#: hard size limit, what one connection can make the server hold is bounded.
QUEUED_PER_CONNECTION = 64
#: How long the loop waits for a request before it looks at the stop flag and idle sessions, ms.
WAKE_MS = 100
#: How long a stopping server keeps flushing queued replies, ms.
LINGER_MS = 2000
#: Seconds between two sweeps for idle sessions.
SWEEP_S = 1.0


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
        raise ConfigError(f"bind: {config.bind} is not a loopback address; anyone who reaches it could drive "
                          "the allocator: configure [curve] keys (taut serve --keygen DIR) or pass --insecure")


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
        A non-loopback endpoint without keys, or unusable key files.
    """

    def __init__(self, config: ServerConfig, insecure: bool = False, stop_after: float | None = None) -> None:
        check_security(config, insecure)
        self.config = config
        self.stop_after = stop_after
        self.dispatcher = Dispatcher(config.limits)
        self.endpoint: str | None = None
        self._stop_reason: str | None = None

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

    def run(self) -> int:
        """Serve until stopped; returns the exit code (0).

        Raises
        ------
        ConfigError
            The endpoint cannot be bound, or the CURVE key files are unusable.
        """
        context = zmq.Context()
        router: zmq.Socket[bytes] = context.socket(zmq.ROUTER)
        authenticator = None
        try:
            router.setsockopt(zmq.MAXMSGSIZE, HARD_LIMIT_FACTOR * self.config.limits.message_bytes)
            router.setsockopt(zmq.RCVHWM, QUEUED_PER_CONNECTION)
            host = endpoint_host(self.config.bind)
            if host is not None and ":" in host:
                router.setsockopt(zmq.IPV6, 1)  # an IPv6 literal, tcp://[::1]:PORT (off for IPv4, which it would map)
            router.setsockopt(zmq.RCVTIMEO, WAKE_MS)
            router.setsockopt(zmq.LINGER, LINGER_MS)
            if self.config.curve is not None:
                authenticator = secure_server_socket(context, router, Path(self.config.curve.server_secret_key),
                                                     Path(self.config.curve.authorized_clients))
            try:
                router.bind(self.config.bind)
            except zmq.ZMQError as error:
                raise ConfigError(f"bind: cannot bind {self.config.bind}: {error}") from None
            self.endpoint = router.get_string(zmq.LAST_ENDPOINT)
            if threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, self._on_signal)
                signal.signal(signal.SIGTERM, self._on_signal)
            log.info("listening on %s (%s; limits: %s)", self.endpoint,
                     "CURVE" if authenticator else "no authentication",
                     ", ".join(f"{k}={v}" for k, v in self.config.limits.model_dump().items()))
            self._loop(router)
            log.info("stopping (%s): %d sessions to close", self._stop_reason, len(self.dispatcher.sessions))
        finally:
            self.dispatcher.sessions.close_all("closed at shutdown")
            router.close(linger=LINGER_MS)
            if authenticator is not None:
                authenticator.stop()
            context.term()
        log.info("stopped")
        return 0

    def _loop(self, router: zmq.Socket) -> None:
        deadline = None if self.stop_after is None else time.monotonic() + self.stop_after
        next_sweep = time.monotonic() + SWEEP_S
        while self._stop_reason is None:
            try:
                frames = router.recv_multipart()
            except zmq.Again:
                frames = None
            if frames is not None:
                envelope, payload = envelope_and_payload(frames)
                if payload is None:
                    answer = protocol.error_reply(None, protocol.refuse(
                        "bad-message", f"expected one payload frame after the identity (and an optional empty "
                                       f"delimiter), got {len(frames) - 1} frames"))
                else:
                    answer = self.dispatcher.handle(payload)
                router.send_multipart([*envelope, answer])
            now = time.monotonic()
            if now >= next_sweep:
                self.dispatcher.sessions.expire_idle()
                next_sweep = now + SWEEP_S
            if deadline is not None and now >= deadline:
                self.stop(f"--stop-after {self.stop_after:g} s elapsed")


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
