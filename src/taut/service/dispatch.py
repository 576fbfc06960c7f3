"""One request in, one reply out: the operations of ``taut serve`` on its sessions.

:meth:`Dispatcher.handle` is total: whatever bytes arrive, it returns reply
bytes (an error reply with a code when the request cannot be served) and never
raises, so nothing a client sends can stop the server.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping
from typing import Any

from taut.allocation.registry import available_backends
from taut.errors import RequestRefused, UnsupportedProblemError
from taut.service import protocol
from taut.service.config import LimitsConfig
from taut.service.sessions import SessionTable

log = logging.getLogger("taut.serve")


class Dispatcher:
    """Decode a request, apply it to the session table, encode the reply.

    Parameters
    ----------
    limits : LimitsConfig
        The server's limits (sessions, message size, n, m, idle expiry).
    """

    def __init__(self, limits: LimitsConfig) -> None:
        self.limits = limits
        self.sessions = SessionTable(limits.sessions, limits.idle_expiry)
        self._received = 0.0
        # At start, not on the first info: listing them imports the solver packages (cvxpy: about 1 s),
        # which would stall the first request past a control loop's timeout.
        self._backends = available_backends()
        self._operations: dict[str, Callable[[Mapping[str, Any], int | str | None], bytes]] = {
            "open": self._open, "solve": self._solve, "reset": self._reset, "close": self._close,
            "info": self._info,
        }

    def handle(self, payload: bytes) -> bytes:
        """The reply to one request payload (never raises).

        Parameters
        ----------
        payload : bytes
            One MessagePack request.

        Returns
        -------
        bytes
            The MessagePack reply (an error reply for a bad request).
        """
        self._received = time.perf_counter()
        request_id = None
        try:
            message = protocol.unpack(payload, self.limits.message_bytes)
            request_id = protocol.request_id(message)
            return self._operations[protocol.operation(message)](message, request_id)
        except RequestRefused as error:
            return protocol.error_reply(request_id, error)
        except Exception as error:  # a bug in one request must not stop the server
            log.exception("internal error while serving a request")
            return protocol.error_reply(request_id, protocol.refuse(
                "internal", f"the server failed on this request ({type(error).__name__}: {error})"))

    def _open(self, message: Mapping[str, Any], request_id: int | str | None) -> bytes:
        settings, n, m = protocol.open_fields(message, self.limits)
        session = self.sessions.open(settings, n, m)
        return protocol.reply(request_id, session=session.id, backend=session.allocator.backend_name, n=n, m=m)

    def _solve(self, message: Mapping[str, Any], request_id: int | str | None) -> bytes:
        session = self.sessions.get(protocol.session_field(message, "solve"))
        problem = protocol.solve_problem(message, self.limits)
        for name, declared, actual in (("n", session.n, problem.n), ("m", session.m, problem.m)):
            if declared is not None and declared != actual:
                raise protocol.refuse("bad-problem", f"solve.W: shape {problem.W.shape} gives {name} = {actual}, "
                                                     f"but the session was opened with {name} = {declared}")
        try:
            result = session.allocator.solve(problem)
        except UnsupportedProblemError as error:
            raise protocol.refuse("unsupported-problem", f"solve: {error}") from None
        session.solves += 1
        fields = protocol.result_fields(result)
        # The server's share of the round trip (decode, checks, solve, the result's fields): a client can
        # tell it from the transport's.
        return protocol.reply(request_id, **fields, server_time=time.perf_counter() - self._received)

    def _reset(self, message: Mapping[str, Any], request_id: int | str | None) -> bytes:
        session = self.sessions.get(protocol.session_field(message, "reset"))
        session.allocator.reset()
        log.info("session %s reset (previous tensions and warm start dropped)", session.id[:8])
        return protocol.reply(request_id)

    def _close(self, message: Mapping[str, Any], request_id: int | str | None) -> bytes:
        self.sessions.close(protocol.session_field(message, "close"))
        return protocol.reply(request_id)

    def _info(self, message: Mapping[str, Any], request_id: int | str | None) -> bytes:
        protocol.check_keys(message, "info", ())
        from taut import __version__

        return protocol.reply(request_id, protocol=protocol.PROTOCOL_VERSION, taut=__version__,
                              backends=self._backends, operations=list(protocol.OPERATIONS),
                              limits=self.limits.model_dump(), sessions=len(self.sessions))
