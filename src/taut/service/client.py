"""The Python client of ``taut serve``.

```python
from taut.service import Client

with Client("tcp://127.0.0.1:5757", timeout=0.05) as client:
    session = client.open_session(backend="osqp", max_rate=50.0)   # the keywords of Allocator
    result = session.solve(problem)                                  # an AllocationResult
```

``session.solve`` returns the same :class:`~taut.allocation.result.AllocationResult`
as ``Allocator(...).solve`` in-process (same status, tensions equal to
round-off: the server runs that very code).  No reply within ``timeout`` raises
:class:`~taut.errors.ServiceUnavailable`; an error reply raises
:class:`~taut.errors.RequestRefused` with the protocol's code.  A server that
was restarted has forgotten its sessions: ``client.reconnect()`` then
``session.reopen()`` (warm start and rate-limit history start afresh).

A client owns one ZeroMQ DEALER socket and is not thread-safe: use one client
per thread.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import msgpack
import zmq

from taut.allocation.problem import AllocationProblem
from taut.allocation.result import AllocationResult
from taut.errors import ConfigError, ProblemTypeError, RequestRefused, ServiceError, ServiceUnavailable
from taut.service import protocol
from taut.service.keys import secure_client_socket
from taut.service.solve_reply import result_from_reply
from taut.service.solve_request import packed_problem, problem_fields

_VERSIONS = protocol.PROTOCOL_VERSIONS
_packer = protocol.packer     # (Client's parameter ``protocol`` is the version it speaks)


class Client:
    """A connection to one ``taut serve`` endpoint.

    Parameters
    ----------
    endpoint : str
        ``ipc://PATH`` or ``tcp://HOST:PORT``.
    timeout : float
        Seconds to wait for a connection to take a request, and again for its reply
        (the :attr:`timeout` property; settable).
    server_key : path, optional
        The server's public certificate (``server.key``) when it uses CURVE.
    client_key : path, optional
        This client's secret certificate (``client.key_secret``); needed with ``server_key``.
    protocol : int
        The protocol version it speaks (:data:`~taut.service.protocol.PROTOCOL_VERSIONS`; 1 for a server that
        speaks no other).

    Raises
    ------
    ConfigError
        A timeout that is not a positive finite number, or only one of the two keys.
    ConfigError
        An unreadable key file.
    """

    def __init__(self, endpoint: str, timeout: float = 1.0, server_key: str | Path | None = None,
                 client_key: str | Path | None = None, protocol: int = protocol.PROTOCOL_VERSION) -> None:
        if (server_key is None) != (client_key is None):
            raise ConfigError("server_key and client_key go together (CURVE needs both)")
        if protocol not in _VERSIONS:
            raise ConfigError(f"protocol must be one of {_VERSIONS}, got {protocol!r}")
        self.protocol = protocol
        self.endpoint = endpoint
        self._timeout = self._checked(timeout)
        self._server_key = server_key
        self._client_key = client_key
        self._next_id = 0
        self._pack = _packer().pack
        self._socket: zmq.Socket[bytes] | None = None
        self.reconnect()

    @staticmethod
    def _checked(timeout: float) -> float:
        if not (isinstance(timeout, (int, float)) and math.isfinite(timeout) and timeout > 0.0):
            raise ConfigError(f"timeout must be a positive number of seconds, got {timeout!r}")
        return float(timeout)

    @property
    def timeout(self) -> float:
        """Seconds to wait for a connection to take a request, and again for its reply.

        Settable, e.g. long for ``open`` (a back-end may build a workspace) and
        short for the ``solve`` of a control tick.
        """
        return self._timeout

    @timeout.setter
    def timeout(self, seconds: float) -> None:
        self._timeout = self._checked(seconds)
        if self._socket is not None:
            self._apply_timeout(self._socket)

    def _apply_timeout(self, socket: zmq.Socket[bytes]) -> None:
        milliseconds = max(1, round(self._timeout * 1000))
        socket.setsockopt(zmq.SNDTIMEO, milliseconds)
        socket.setsockopt(zmq.RCVTIMEO, milliseconds)

    def reconnect(self) -> None:
        """Drop the socket (and any request still queued in it) and connect a new one."""
        if self._socket is not None:
            self._socket.close(linger=0)
        socket: zmq.Socket[bytes] = zmq.Context.instance().socket(zmq.DEALER)
        socket.setsockopt(zmq.LINGER, 0)
        socket.setsockopt(zmq.IPV6, 1)
        socket.setsockopt(zmq.IMMEDIATE, 1)  # queue only on a live connection: a dead server fails the send
        self._apply_timeout(socket)
        if self._server_key is not None and self._client_key is not None:
            secure_client_socket(socket, self._server_key, self._client_key)
        socket.connect(self.endpoint)
        self._socket = socket

    def close(self) -> None:
        """Close the socket (the server's sessions stay open until closed or expired)."""
        if self._socket is not None:
            self._socket.close(linger=0)
            self._socket = None

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def request(self, op: str, **fields: Any) -> dict[str, Any]:
        """Send one request and wait for its reply; returns the reply's map.

        Parameters
        ----------
        op : str
            The operation (``open``, ``solve``, ``reset``, ``close``, ``info``, ...).
        **fields
            The operation's fields (:mod:`taut.service.protocol`).

        Raises
        ------
        ServiceUnavailable
            No connection took the request, or no reply came, within ``timeout``.
        RequestRefused
            The server answered with an error (``code``, ``message``).
        ServiceError
            The client is closed, or the reply is not a protocol message.
        """
        if self._socket is None:
            raise ServiceError(f"{self.endpoint}: the client is closed")
        self._next_id += 1
        request_id = self._next_id
        try:
            self._socket.send(self._pack(protocol.request(op, request_id, self.protocol, **fields)))
        except zmq.Again:
            raise ServiceUnavailable(
                f"{self.endpoint}: no connection took the {op} request within {self.timeout:g} s (no server "
                "listening, or it refused this client's CURVE keys)") from None
        deadline = time.monotonic() + self.timeout
        while True:
            try:
                raw = self._socket.recv()
            except zmq.Again:
                raise ServiceUnavailable(
                    f"{self.endpoint}: no reply to {op} within {self.timeout:g} s (server gone, hung or "
                    "overloaded); call reconnect() to start afresh once it is back") from None
            try:
                reply = msgpack.unpackb(raw, raw=False)
            except (ValueError, TypeError) as error:  # what msgpack raises on bytes that are no message
                raise ServiceError(f"{self.endpoint}: the reply is not a taut serve message ({error})") from None
            if not isinstance(reply, dict) or "ok" not in reply:
                raise ServiceError(f"{self.endpoint}: the reply is not a taut serve message (no 'ok' field)")
            if reply.get("id") == request_id or (reply.get("id") is None and not reply["ok"]):
                break  # id nil: the server could not read this request's id (e.g. too-large)
            # A late reply to an earlier request that timed out: not ours, wait on for ours.
            remaining = deadline - time.monotonic()
            if remaining <= 0.0 or not self._socket.poll(round(remaining * 1000)):
                raise ServiceUnavailable(f"{self.endpoint}: no reply to {op} within {self.timeout:g} s")
        if not reply["ok"]:
            raise RequestRefused(str(reply.get("code")), str(reply.get("message")))
        return reply

    def info(self) -> dict[str, Any]:
        """The server's protocol version, taut version, back-ends, limits and open session count."""
        reply = self.request("info")
        return {key: value for key, value in reply.items() if key not in ("v", "id", "ok")}

    def open_session(self, n: int | None = None, m: int | None = None,
                     reply: tuple[str, ...] = protocol.OPTIONAL_REPLY_FIELDS, **settings: Any) -> RemoteSession:
        """Open a session: a server-side ``Allocator`` built from the same keywords.

        Parameters
        ----------
        n, m : int, optional
            Cables and wrench rows; when given, the server refuses problems of other sizes.
        reply : tuple of str
            The optional fields its solve replies carry (``"multipliers"``, ``"info"``; default both, so
            that a result is the whole ``AllocationResult``; without them its multipliers are None and its
            ``info`` empty, and each round trip is shorter).
        **settings
            The keywords of :class:`~taut.allocation.allocator.Allocator`: ``backend``,
            ``options``, ``fallback``, ``max_rate``, ``rtol_residual``, ``rtol_bound``, ...
            (validated by the allocator's own settings model on the server).

        Raises
        ------
        RequestRefused
            ``bad-settings`` naming the key, ``backend-unavailable``, ``session-limit``, ``too-large``.
        """
        session = RemoteSession(self, settings, n, m, tuple(reply))
        session.reopen()
        return session


class RemoteSession:
    """A session on the server: solve, reset, close, reopen.

    Use :meth:`Client.open_session` to make one.

    Parameters
    ----------
    client : Client
        The connection its requests go through.
    settings : dict
        The allocator settings it is opened with (``backend``, ...).
    n, m : int or None
        Cables and wrench rows declared at open (None: any size).
    reply : tuple of str
        The optional fields of its solve replies (``protocol.OPTIONAL_REPLY_FIELDS``).
    """

    def __init__(self, client: Client, settings: dict[str, Any], n: int | None, m: int | None,
                 reply: tuple[str, ...] = protocol.OPTIONAL_REPLY_FIELDS) -> None:
        self.client = client
        self.settings = dict(settings)
        self.n = n
        self.m = m
        self.reply = reply
        self.id: str | None = None
        self.backend: str | None = None
        #: Seconds the server spent on the last solve (from its arrival to the reply's encoding), or None.
        self.server_time: float | None = None

    def reopen(self) -> None:
        """Open a new server session with the same settings (after a server restart or expiry)."""
        chosen = {"reply": list(self.reply)} if self.client.protocol > 1 else {}
        reply = self.client.request("open", settings=self.settings, n=self.n, m=self.m, **chosen)
        self.id = reply["session"]
        self.backend = reply["backend"]

    def _session_id(self) -> str:
        if self.id is None:
            raise ServiceError("the session is closed")
        return self.id

    def solve(self, problem: AllocationProblem) -> AllocationResult:
        """Allocate on the server, as ``Allocator.solve(problem)`` does in-process.

        Parameters
        ----------
        problem : AllocationProblem
            The problem (tensions in N).

        Returns
        -------
        AllocationResult
            The server's verified result, as in-process.

        Raises
        ------
        ProblemTypeError
            ``problem`` is not an AllocationProblem.
        ServiceUnavailable, RequestRefused
            See :meth:`Client.request`.
        """
        if not isinstance(problem, AllocationProblem):
            raise ProblemTypeError(f"solve needs an AllocationProblem, got {type(problem).__name__}")
        # A 2-norm tick: one bin (version 2); anything else: the map fields.
        packed = packed_problem(problem) if self.client.protocol > 1 else None
        fields = problem_fields(problem) if packed is None else {"problem": packed}
        reply = self.client.request("solve", session=self._session_id(), **fields)
        self.server_time = reply.get("server_time")
        try:
            return result_from_reply(reply)
        except (KeyError, TypeError, ValueError) as error:
            raise ServiceError(f"{self.client.endpoint}: malformed solve reply ({type(error).__name__}: "
                               f"{error})") from None

    def reset(self) -> None:
        """Forget the previous tensions and the back-end's warm start (``Allocator.reset``)."""
        self.client.request("reset", session=self._session_id())

    def close(self) -> None:
        """Close the session on the server."""
        session_id = self._session_id()
        self.id = None
        self.client.request("close", session=session_id)

    def __enter__(self) -> RemoteSession:
        return self

    def __exit__(self, exc_type: type | None, *exc: object) -> None:
        if self.id is None:
            return
        try:
            self.close()
        except ServiceError:
            if exc_type is None:
                raise  # otherwise the error that left the block matters more than a failed close
