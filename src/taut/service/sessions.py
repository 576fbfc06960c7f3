"""Sessions of ``taut serve``: each one is an :class:`~taut.allocation.allocator.Allocator`.

A session keeps what a control loop needs between ticks (previous tensions
for the warm start and the rate limit, the back-end's persistent workspace)
exactly as an ``Allocator`` in the controller's own process would: the service
builds it with ``Allocator.from_config`` from the client's settings and calls
its ``solve``; there is no second implementation.

The server handles one request at a time (:mod:`taut.service.transport`), so
the requests of a session never run concurrently; a session that is not used
for ``idle_expiry`` seconds is closed by :meth:`SessionTable.expire_idle`.
"""

from __future__ import annotations

import logging
import secrets
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from taut.allocation.allocator import Allocator
from taut.errors import BackendUnavailable, ConfigError, UnsupportedProblemError
from taut.service.protocol import refuse

log = logging.getLogger("taut.serve")

#: How many closed or expired ids are remembered, so that their error says what became of them.
FORGOTTEN_IDS = 4096


@dataclass
class Session:
    """One client's allocator and what the server knows about it.

    Parameters
    ----------
    id : str
        Random 128-bit id in hex (what the client sends with every request).
    allocator : Allocator
        The session's own allocator (its warm start and rate limit state).
    settings : dict
        The settings it was opened with (for ``info`` and the log).
    n, m : int or None
        Cables and wrench rows declared at open; problems of other sizes are refused.
    last_used : float
        ``time.monotonic()`` of its last request, s.
    solves : int
        Solve requests it has answered.
    """

    id: str
    allocator: Allocator
    settings: dict[str, Any]
    n: int | None
    m: int | None
    last_used: float = field(default_factory=time.monotonic)
    solves: int = 0


class SessionTable:
    """The open sessions, bounded in number and idle time.

    Parameters
    ----------
    max_sessions : int
        Largest number of open sessions.
    idle_expiry : float
        Seconds without a request after which a session is closed.
    clock : callable
        Monotonic time in s (a parameter so that tests can move it).
    """

    def __init__(self, max_sessions: int, idle_expiry: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.max_sessions = max_sessions
        self.idle_expiry = idle_expiry
        self._clock = clock
        self._sessions: dict[str, Session] = {}
        self._gone: OrderedDict[str, str] = OrderedDict()

    def __len__(self) -> int:
        return len(self._sessions)

    def open(self, settings: dict[str, Any], n: int | None, m: int | None) -> Session:
        """Build an Allocator from ``settings`` and register it.

        Parameters
        ----------
        settings : dict
            Allocator settings (``backend``, ...).
        n, m : int or None
            Cables and wrench rows the session will take (None: any).

        Returns
        -------
        Session

        Raises
        ------
        RequestRefused
            ``session-limit`` when full, ``bad-settings`` (the key named by the
            Allocator's settings model), ``backend-unavailable``.
        """
        if len(self._sessions) >= self.max_sessions:
            log.info("open refused: the limit of %d sessions is reached", self.max_sessions)
            raise refuse("session-limit", f"the server already holds {len(self._sessions)} sessions, its limit "
                                          "(limits.sessions); close or let idle ones expire")
        try:
            allocator = Allocator.from_config(settings, path="open.settings")
            if n is not None and m is not None:
                allocator.require(n - m, key="open.n")  # refuse now, not on every tick
        except ConfigError as error:
            raise refuse("bad-settings", str(error)) from None
        except BackendUnavailable as error:
            raise refuse("backend-unavailable", f"open.settings.backend: {error}") from None
        except UnsupportedProblemError as error:
            raise refuse("unsupported-problem", str(error)) from None
        session = Session(secrets.token_hex(16), allocator, dict(settings), n, m, self._clock())
        self._sessions[session.id] = session
        sizes = "".join(f", {name}={value}" for name, value in (("n", n), ("m", m)) if value is not None)
        log.info("session %s opened (backend %s%s; %d open)", session.id[:8], allocator.backend_name, sizes,
                 len(self._sessions))
        return session

    def get(self, session_id: str) -> Session:
        """The open session of that id, marked as used now.

        Parameters
        ----------
        session_id : str
            The session's id.

        Returns
        -------
        Session

        Raises
        ------
        RequestRefused
            ``unknown-session`` (its message says whether it was closed or expired).
        """
        session = self._sessions.get(session_id)
        if session is None:
            fate = self._gone.get(session_id)
            if fate is not None:
                raise refuse("unknown-session", f"session: {session_id} was {fate}; open a new one")
            raise refuse("unknown-session", f"session: no open session has the id {session_id!r}")
        session.last_used = self._clock()
        return session

    def close(self, session_id: str, reason: str = "closed by its client") -> None:
        """Close one session (``unknown-session`` if there is none of that id).

        Parameters
        ----------
        session_id : str
            The session's id.
        reason : str
            For the log and for later requests of that id.
        """
        session = self.get(session_id)
        self._drop(session, reason)

    def _drop(self, session: Session, reason: str) -> None:
        del self._sessions[session.id]
        self._gone[session.id] = reason
        while len(self._gone) > FORGOTTEN_IDS:
            self._gone.popitem(last=False)
        log.info("session %s %s after %d solves (%d open)", session.id[:8], reason, session.solves,
                 len(self._sessions))

    def expire_idle(self) -> int:
        """Close the sessions idle for longer than ``idle_expiry``; returns how many."""
        now = self._clock()
        idle = [s for s in self._sessions.values() if now - s.last_used > self.idle_expiry]
        for session in idle:
            self._drop(session, f"expired after {self.idle_expiry:g} s idle")
        return len(idle)

    def close_all(self, reason: str) -> None:
        """Close every session (server shutdown).

        Parameters
        ----------
        reason : str
            For the log.
        """
        for session in list(self._sessions.values()):
            self._drop(session, reason)
