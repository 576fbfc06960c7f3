"""Sessions of ``taut serve``: each one is an :class:`~taut.allocation.allocator.Allocator`.

A :class:`Session` keeps what a control loop needs between ticks (previous
tensions for the warm start and the rate limit, the back-end's persistent
workspace) exactly as an ``Allocator`` in the controller's own process would:
it is built with ``Allocator.from_config`` from the client's settings (the
server's policy applied first) and answers a solve with ``Allocator.solve``;
there is no second implementation.  It runs in the server's own thread or in
a worker process (:mod:`taut.service.workers`), with the same code.

The :class:`SessionTable` is the server's book of open sessions: who opened
each (the client identity its limits count against), where it runs, when it was
last used, and what became of the ids that are gone.
"""

from __future__ import annotations

import logging
import secrets
import time
from collections import Counter, OrderedDict
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from taut.allocation.allocator import Allocator
from taut.errors import BackendUnavailable, ConfigError, ProblemError, UnsupportedProblemError
from taut.service.config import LimitsConfig
from taut.service.protocol import refuse
from taut.service.solve_reply import ReplyEncoder
from taut.service.solve_request import SolveDecoder

log = logging.getLogger("taut.serve")

#: How many closed or expired ids are remembered, so that their error says what became of them.
FORGOTTEN_IDS = 4096


class Session:
    """One client's allocator and the requests it answers.

    Parameters
    ----------
    settings : dict
        Allocator settings, the policy already applied (``backend``, ``time_limit``, ...).
    n, m : int or None
        Cables and wrench rows declared at open; problems of other sizes are refused.
    limits : LimitsConfig
        The server's limits (sizes of a solve's arrays, cvxpy's compiled problems).
    reply : tuple of str
        The optional fields its version 2 solve replies carry (``protocol.OPTIONAL_REPLY_FIELDS``).

    Raises
    ------
    RequestRefused
        ``bad-settings`` (the key named by the Allocator's settings model),
        ``backend-unavailable``, ``unsupported-problem`` (declared n, m the
        back-end does not solve).
    """

    def __init__(self, settings: Mapping[str, Any], n: int | None, m: int | None, limits: LimitsConfig,
                 reply: tuple[str, ...] = ()) -> None:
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
        if hasattr(allocator.backend, "max_compiled"):
            allocator.backend.max_compiled = limits.compiled_problems  # a back-end that compiles per structure
        self.allocator = allocator
        self.n = n
        self.m = m
        self.limits = limits
        self._solve_arrays = allocator.solve_arrays
        self._decoder = SolveDecoder(limits, (m, n))
        self._encoder = ReplyEncoder(reply)

    def solve(self, message: Mapping[str, Any], request_id: int | str | None, received: float) -> bytes:
        """The reply to a solve request.

        A control loop's tick (the 2-norm, at most one quadratic term) goes through the allocator's array door,
        ``Allocator.solve_arrays``, on the decoder's arrays; any other request through ``Allocator.solve`` on
        its :class:`~taut.allocation.problem.AllocationProblem`.  Both give what ``Allocator.solve`` gives.

        Parameters
        ----------
        message : Mapping
            The decoded request.
        request_id : int or str or None
            Its id, echoed.
        received : float
            ``time.perf_counter()`` when the server took the request (the start of ``server_time``).

        Returns
        -------
        bytes
            The reply.

        Raises
        ------
        RequestRefused
            ``bad-field``, ``too-large``, ``bad-problem``, ``unsupported-problem``.
        """
        request = self._decoder.decode(message)   # a packed problem's sizes are checked once per layout
        if (self.n is not None or self.m is not None) and "problem" not in message:
            self._check_shape(request.W.shape)
        try:
            if request.door:
                result = self._solve_arrays(*request.door_arguments())
            else:
                result = self.allocator.solve(request.problem())
        except UnsupportedProblemError as error:
            raise refuse("unsupported-problem", f"solve: {error}") from None
        except ProblemError as error:
            request.problem()   # the problem's own message, naming the field (a term's as solve.terms[k])
            raise refuse("bad-problem", f"solve: {error}") from None
        return self._encoder.solve_reply(request_id, result, received, message["v"])

    def _check_shape(self, shape: tuple[int, ...]) -> None:
        """Refuse a W of another shape than the session's declared n and m."""
        for name, declared, actual in (("n", self.n, shape[1]), ("m", self.m, shape[0])):
            if declared is not None and declared != actual:
                raise refuse("bad-problem", f"solve.W: shape {shape} gives {name} = {actual}, but the session was "
                                            f"opened with {name} = {declared}")


@dataclass
class Entry:
    """What the server knows of one open session.

    Parameters
    ----------
    id : str
        Random 128-bit id in hex (what the client sends with every request).
    owner : bytes
        The client identity that opened it (its limits count it).
    backend : str
        The back-end's name as the allocator reports it.
    n, m : int or None
        Declared at open.
    deadline : float
        s, the hard limit of each of its requests.
    session : Session or None
        The session, when it runs in the server's thread.
    worker : Any
        Its :class:`~taut.service.workers.Worker` when it runs in a worker process.
    last_used : float
        ``time.monotonic()`` of its last request, s.
    solves : int
        Solve requests it has answered.
    """

    id: str
    owner: bytes
    backend: str
    n: int | None
    m: int | None
    deadline: float
    session: Session | None = None
    worker: Any = None
    last_used: float = field(default_factory=time.monotonic)
    solves: int = 0


def new_session_id() -> str:
    """A fresh session id: 128 random bits in hex."""
    return secrets.token_hex(16)


class SessionTable:
    """The open sessions, bounded in number (in all, per client) and in idle time.

    Parameters
    ----------
    limits : LimitsConfig
        ``sessions``, ``client_sessions`` and ``idle_expiry``.
    clock : callable
        Monotonic time in s (a parameter so that tests can move it).
    """

    def __init__(self, limits: LimitsConfig, clock: Callable[[], float] = time.monotonic) -> None:
        self.limits = limits
        self._clock = clock
        self._entries: dict[str, Entry] = {}
        self._gone: OrderedDict[str, str] = OrderedDict()
        self._owned: Counter[bytes] = Counter()   # open and opening sessions per client
        self._opening = 0

    def __len__(self) -> int:
        return len(self._entries)

    def reserve(self, owner: bytes) -> None:
        """Count a session being opened against the limits (``release`` or ``add`` it afterwards).

        Parameters
        ----------
        owner : bytes
            The client identity.

        Raises
        ------
        RequestRefused
            ``session-limit``, naming the limit reached.
        """
        if len(self._entries) + self._opening >= self.limits.sessions:
            log.info("open refused: the limit of %d sessions is reached", self.limits.sessions)
            raise refuse("session-limit", f"the server already holds {len(self._entries)} sessions, its limit "
                                          "(limits.sessions); close or let idle ones expire")
        if self._owned[owner] >= self.limits.client_sessions:
            raise refuse("session-limit", f"this client already holds {self._owned[owner]} sessions, the limit "
                                          "of one client (limits.client_sessions); close one first")
        self._owned[owner] += 1
        self._opening += 1

    def release(self, owner: bytes) -> None:
        """Undo :meth:`reserve` (the open failed).

        Parameters
        ----------
        owner : bytes
            The client identity.
        """
        self._opening -= 1
        self._forget_owner(owner)

    def _forget_owner(self, owner: bytes) -> None:
        self._owned[owner] -= 1
        if self._owned[owner] <= 0:
            del self._owned[owner]  # keep the counter as small as the set of clients holding sessions

    def add(self, entry: Entry) -> None:
        """Register a session opened under a reservation.

        Parameters
        ----------
        entry : Entry
            The new session.
        """
        self._opening -= 1
        entry.last_used = self._clock()
        self._entries[entry.id] = entry
        sizes = "".join(f", {name}={value}" for name, value in (("n", entry.n), ("m", entry.m)) if value is not None)
        where = f"worker pid {entry.worker.pid}" if entry.worker is not None else "in-process"
        log.info("session %s opened (backend %s%s; %s; %d open)", entry.id[:8], entry.backend, sizes, where,
                 len(self._entries))

    def get(self, session_id: str) -> Entry:
        """The open session of that id, marked as used now.

        Parameters
        ----------
        session_id : str
            The session's id.

        Returns
        -------
        Entry

        Raises
        ------
        RequestRefused
            ``unknown-session`` (its message says whether it was closed or expired).
        """
        entry = self._entries.get(session_id)
        if entry is None:
            raise self.unknown(session_id)
        entry.last_used = self._clock()
        return entry

    def unknown(self, session_id: str) -> Exception:
        """The ``unknown-session`` refusal for an id that is not open (saying what became of it).

        Parameters
        ----------
        session_id : str
            The id.

        Returns
        -------
        RequestRefused
        """
        fate = self._gone.get(session_id)
        if fate is not None:
            return refuse("unknown-session", f"session: {session_id} was {fate}; open a new one")
        return refuse("unknown-session", f"session: no open session has the id {session_id!r}")

    def drop(self, entry: Entry, reason: str) -> None:
        """Close one session: forget it and log the reason (its worker process is the caller's to stop).

        Parameters
        ----------
        entry : Entry
            An open session.
        reason : str
            For the log and for later requests of that id (``closed by its client``).
        """
        if self._entries.pop(entry.id, None) is None:
            return
        self._forget_owner(entry.owner)
        self._gone[entry.id] = reason
        while len(self._gone) > FORGOTTEN_IDS:
            self._gone.popitem(last=False)
        log.info("session %s %s after %d solves (%d open)", entry.id[:8], reason, entry.solves, len(self._entries))

    def idle(self) -> list[Entry]:
        """The sessions idle for longer than ``limits.idle_expiry``."""
        now = self._clock()
        return [entry for entry in self._entries.values() if now - entry.last_used > self.limits.idle_expiry]

    def entries(self) -> list[Entry]:
        """Every open session."""
        return list(self._entries.values())
