"""Solve requests of ``taut serve``: decoded into the arrays a session keeps, and encoded by clients.

A control loop sends one solve per tick, with the same shapes tick after
tick.  A session's :class:`SolveDecoder` copies each tick's array bytes into
arrays it made for those shapes on the first tick (``W``, ``w``, the term's
row, per-cable vectors), checks the fields in their cheapest form, and makes
the message naming the field only when one is wrong.  The session passes the
arrays to ``Allocator.solve_arrays`` when the request is the control loop's
tick (the 2-norm with at most one quadratic term: :attr:`SolveRequest.door`),
and otherwise builds the :class:`~taut.allocation.problem.AllocationProblem`
of them (:meth:`SolveRequest.problem`) for ``Allocator.solve``; the allocator's
own checks name what is wrong with the values (NaN, bound order, rank).

A version 2 tick may instead carry the whole problem as one ``problem`` bin
(:data:`PACKED_HEADER`, then the float64 values): its header is checked once
per layout (sizes against the limits and the session's, the field codes), and
every tick is then one copy of its bytes into the layout's buffer, whose
views are the arguments of ``Allocator.solve_arrays``.

:func:`problem_fields` and :func:`packed_problem` are the inverses, for
clients: the request fields of an ``AllocationProblem``.
"""

from __future__ import annotations

import struct
import sys
from collections.abc import Mapping
from math import copysign, inf
from typing import Any

import numpy as np

from taut.allocation.problem import AllocationProblem, QuadraticTerm
from taut.allocation.qp_data import TWO_NORM
from taut.service.config import LimitsConfig
from taut.service.protocol import (
    ENVELOPE,
    FLOAT64_LE,
    check_keys,
    checked_array,
    decode_array,
    encode_array,
    number,
    refuse,
    value_kind,
)
from taut.typing import FloatArray

#: Keys of a solve request besides v, op, id.
SOLVE_FIELDS = ("session", "W", "w", "t_min", "t_max", "weights", "t_ref", "terms", "objective", "p", "problem")

#: Every key a solve request may have.
_SOLVE_KEYS = frozenset((*ENVELOPE, *SOLVE_FIELDS))
#: The keys a solve request with a packed problem may have.
_PACKED_KEYS = frozenset((*ENVELOPE, "session", "problem"))
#: The per-cable fields of a solve request, their names in messages, and the number that is the allocator's
#: default (taken as not sent: the allocator then skips writing it into its workspace every tick).
_PER_CABLE_FIELDS = (("t_min", "solve.t_min", None), ("t_max", "solve.t_max", None),
                     ("weights", "solve.weights", 1.0), ("t_ref", "solve.t_ref", 0.0))
_TERM_KEYS = frozenset({"a", "b", "rho"})
#: Arrays one decoder keeps (a client changing shapes every tick makes it start afresh).
_MOST_BUFFERS = 32

#: The header of a packed ``problem`` (16 bytes, little-endian): m and n (uint16 each), a code (uint8) for
#: each of t_min, t_max, weights, t_ref (0: not sent, the default; 1: one number for every cable; 2: n
#: numbers), the number of quadratic terms (uint8, 0 or 1), then 7 zero bytes.  The float64 values follow in
#: that order: W (m x n, row-major), w (m), the per-cable fields as their codes say, the term's a (n), b, rho.
PACKED_HEADER = struct.Struct("<HHBBBBB7x")
#: The fields of a packed problem (and the message's alternative to it: the map fields).
PACKED_FIELDS = ("W", "w", "t_min", "t_max", "weights", "t_ref", "terms")
_ZERO_TAIL = bytes(7)
#: Whether the wire's little-endian float64 bytes are this machine's float64 (then copied as bytes).
_NATIVE = sys.byteorder == "little"


class SolveRequest:
    """The decoded fields of one solve request (the arrays are its decoder's, refilled by its next decode).

    Attributes
    ----------
    W : (m, n) array
        Structure matrix.
    w : (m,) array
        Wrench.
    t_min, t_max, weights, t_ref : float, (n,) array or None
        Per-cable fields as sent (None: not sent, the allocator's default).
    term_a : (n,) array or None
        The row of the one quadratic term of a :attr:`door` request.
    term_b, rho : float
        Its target and weight.
    terms : list of QuadraticTerm
        The terms of a request that is not a :attr:`door` request.
    objective : str
        The objective's name.
    p : float or None
        The p-norm's exponent.
    door : bool
        Whether ``Allocator.solve_arrays`` takes the request (2-norm, no ``p``,
        at most one term); otherwise :meth:`problem` is solved.
    """

    __slots__ = ("W", "door", "objective", "p", "rho", "t_max", "t_min", "t_ref", "term_a", "term_b", "terms", "w",
                 "weights")

    def __init__(self) -> None:
        self.W: FloatArray = np.empty((0, 0))
        self.w: FloatArray = np.empty(0)
        self.t_min: float | FloatArray | None = None
        self.t_max: float | FloatArray | None = None
        self.weights: float | FloatArray | None = None
        self.t_ref: float | FloatArray | None = None
        self.term_a: FloatArray | None = None
        self.term_b = self.rho = 0.0
        self.terms: list[QuadraticTerm] = []
        self.objective = TWO_NORM
        self.p: float | None = None
        self.door = True

    def door_arguments(self) -> tuple[Any, ...]:
        """The arguments of ``Allocator.solve_arrays`` for a :attr:`door` request (its defaults for fields not sent).

        Returns
        -------
        tuple
            ``(W, w, t_min, t_max, term_a, term_b, rho, weights, t_ref)``.
        """
        given = self.term_a is not None
        return (self.W, self.w, 0.0 if self.t_min is None else self.t_min, inf if self.t_max is None else self.t_max,
                self.term_a, self.term_b if given else None, self.rho, self.weights, self.t_ref)

    def problem(self) -> AllocationProblem:
        """The :class:`AllocationProblem` of the request.

        Returns
        -------
        AllocationProblem

        Raises
        ------
        RequestRefused
            ``bad-problem``, with the problem's own message (NaN, shapes, bound order, rank).
        """
        terms = self.terms if self.term_a is None else [_term(self.term_a, self.term_b, self.rho, 0)]
        per_cable: dict[str, Any] = {name: value for name, value in (("t_min", self.t_min), ("t_max", self.t_max),
                                                     ("weights", self.weights), ("t_ref", self.t_ref))
                     if value is not None}
        try:
            return AllocationProblem(W=self.W, w=self.w, terms=terms, objective=self.objective, p=self.p,
                                     **per_cable)
        except (ValueError, TypeError) as error:  # taut's ProblemError and its kin name the argument
            raise refuse("bad-problem", f"solve: {error}") from None


def _term(a: FloatArray, b: float, rho: float, k: int) -> QuadraticTerm:
    try:
        return QuadraticTerm(a, b, rho)
    except (ValueError, TypeError) as error:
        raise refuse("bad-problem", f"solve.terms[{k}]: {error}") from None


class PackedLayout:
    """One header of packed problems: its buffer, the views the allocator reads, where its scalars are.

    Parameters
    ----------
    header : bytes
        The 16 header bytes (:data:`PACKED_HEADER`), already checked.
    """

    __slots__ = ("buffer", "raw", "request", "scalars", "size")

    def __init__(self, header: bytes) -> None:
        m, n, *codes, terms = PACKED_HEADER.unpack(header)
        count = m * n + m + sum((0, 1, n)[code] for code in codes) + terms * (n + 2)
        self.buffer = np.empty(count)
        self.raw = self.buffer.data.cast("B")
        #: The bytes of a problem of this layout, header included.
        self.size = PACKED_HEADER.size + 8 * count
        request = self.request = SolveRequest()
        request.W = self.buffer[:m * n].reshape(m, n)
        request.w = self.buffer[m * n:m * n + m]
        at = m * n + m
        #: (attribute, index) of the values read as Python floats every tick.
        self.scalars: list[tuple[str, int]] = []
        for (name, _, _), code in zip(_PER_CABLE_FIELDS, codes, strict=True):
            if code == 1:
                self.scalars.append((name, at))
            setattr(request, name, self.buffer[at:at + n] if code == 2 else None)
            at += (0, 1, n)[code]
        if terms:
            request.term_a = self.buffer[at:at + n]
            self.scalars += [("term_b", at + n), ("rho", at + n + 1)]

    def decode(self, data: bytes) -> SolveRequest:
        """The request of one problem of this layout (its values copied into the buffer).

        Parameters
        ----------
        data : bytes
            The whole ``problem`` bin, of :attr:`size` bytes.

        Returns
        -------
        SolveRequest
            This layout's (refilled by its next decode).
        """
        self.raw[:] = memoryview(data)[PACKED_HEADER.size:]
        request, item = self.request, self.buffer.item
        for name, at in self.scalars:
            setattr(request, name, item(at))
        return request


def packed_layout(header: bytes, limits: tuple[int, int], declared: tuple[int | None, int | None]) -> PackedLayout:
    """The layout of a packed problem's header, checked (once per header and session).

    Parameters
    ----------
    header : bytes
        Its first 16 bytes.
    limits : tuple of int
        The largest m and n (``limits.m``, ``limits.n``).
    declared : tuple of int or None
        The session's m and n from its open (None: any).

    Returns
    -------
    PackedLayout

    Raises
    ------
    RequestRefused
        ``bad-field`` (codes, reserved bytes), ``too-large`` (beyond the limits), ``bad-problem`` (not the
        session's m and n).
    """
    m, n, *codes, terms = PACKED_HEADER.unpack(header)
    if header[9:] != _ZERO_TAIL:
        raise refuse("bad-field", "solve.problem: header bytes 9 to 15 must be zero")
    for name, code in zip(("t_min", "t_max", "weights", "t_ref"), codes, strict=True):
        if code > 2:
            raise refuse("bad-field", f"solve.problem: the code of {name} must be 0, 1 or 2, got {code}")
    if terms > 1:
        raise refuse("bad-field", f"solve.problem: at most one quadratic term can be packed, got {terms} (send "
                                  "terms as map fields)")
    for name, size, largest, known in (("n", n, limits[1], declared[1]), ("m", m, limits[0], declared[0])):
        if size == 0:
            raise refuse("bad-problem", f"solve.problem: {name} must be at least 1, got 0")
        if size > largest:
            raise refuse("too-large", f"solve.problem: {name} = {size} exceeds the server's limit of {largest} "
                                      f"(limits.{name})")
        if known is not None and size != known:
            raise refuse("bad-problem", f"solve.problem: {name} = {size}, but the session was opened with "
                                        f"{name} = {known}")
    return PackedLayout(header)


class SolveDecoder:
    """The decoder of one session's solve requests: fields checked, array bytes copied into kept arrays.

    Parameters
    ----------
    limits : LimitsConfig
        The server's size limits (``n``, ``m``).
    declared : tuple of int or None
        The session's m and n from its open (None: any), checked once per packed layout.
    """

    def __init__(self, limits: LimitsConfig, declared: tuple[int | None, int | None] = (None, None)) -> None:
        self.largest_m, self.largest_n = limits.m, limits.n
        self.declared = declared
        self._buffers: dict[tuple[str, int, int], tuple[FloatArray, memoryview]] = {}
        self._request = SolveRequest()
        self._layouts: dict[bytes, PackedLayout] = {}

    def _packed(self, message: Mapping[str, Any]) -> SolveRequest:
        """:meth:`decode` of a request with a packed problem (the layout's request, refilled by its next tick)."""
        data = message["problem"]
        if type(data) is not bytes or len(data) < PACKED_HEADER.size:
            raise refuse("bad-field", f"solve.problem: must be bin of at least {PACKED_HEADER.size} bytes (the "
                                      f"header), got {value_kind(data) if type(data) is not bytes else len(data)}")
        if not _PACKED_KEYS.issuperset(message):
            check_keys(message, "solve", SOLVE_FIELDS)
            name = next(key for key in message if key not in _PACKED_KEYS)
            raise refuse("bad-field", f"solve.{name}: not with problem (a packed problem holds the whole "
                                      "2-norm problem; send the map fields instead)")
        layout = self._layouts.get(data[:PACKED_HEADER.size])
        if layout is None:
            if len(self._layouts) >= _MOST_BUFFERS:
                self._layouts.clear()
            header = data[:PACKED_HEADER.size]
            layout = self._layouts[header] = packed_layout(header, (self.largest_m, self.largest_n), self.declared)
        if len(data) != layout.size:
            raise refuse("bad-field", f"solve.problem: its header needs {layout.size} bytes, got {len(data)}")
        return layout.decode(data)

    def _array(self, value: Any, field: str, ndim: int, largest: tuple[float, ...]) -> FloatArray:
        """The array of ``field`` (``decode_array``'s checks and messages), in this decoder's array of its shape."""
        checked = checked_array(value, ndim, largest)
        if checked is not None and checked[1]:       # (a view of no bytes cannot be cast: decoded below)
            shape, data = checked
            key = (field, shape[0], shape[-1])
            kept = self._buffers.get(key)
            if kept is None:
                if len(self._buffers) >= _MOST_BUFFERS:
                    self._buffers.clear()
                array = np.empty(shape)
                kept = self._buffers[key] = (array, array.data.cast("B"))
            array, raw = kept
            if _NATIVE:
                raw[:] = data
            else:
                np.copyto(array, np.frombuffer(data, dtype=FLOAT64_LE).reshape(shape))
            return array
        return decode_array(value, field, ndim, largest)   # no entries, or raises naming what is wrong

    def decode(self, message: Mapping[str, Any]) -> SolveRequest:
        """The fields of a solve request.

        Parameters
        ----------
        message : Mapping
            The decoded request.

        Returns
        -------
        SolveRequest
            This decoder's (its arrays are refilled by the next call).

        Raises
        ------
        RequestRefused
            ``bad-field`` (a field's type or encoding), ``too-large`` (beyond
            the limits), ``bad-problem`` (a term the allocator refuses).
        """
        # Every control tick comes through here: the common case is checked in its cheapest form, and the
        # messages naming what is wrong are made only when something is.
        if "problem" in message:
            if message.get("v") == 1:
                raise refuse("bad-field", "solve.problem: needs protocol version 2 (version 1 sends the map fields)")
            return self._packed(message)
        if not _SOLVE_KEYS.issuperset(message):
            check_keys(message, "solve", SOLVE_FIELDS)
        if "W" not in message or "w" not in message:
            raise refuse("bad-field", f"solve.{'W' if 'W' not in message else 'w'}: required field is missing")
        largest_m, largest_n = self.largest_m, self.largest_n
        terms_field = message.get("terms")
        if terms_field is not None:
            if type(terms_field) is not list:
                raise refuse("bad-field", f"solve.terms: must be an array of {{a, b, rho}} maps, got "
                                          f"{value_kind(terms_field)}")
            if len(terms_field) > largest_n:
                raise refuse("too-large", f"solve.terms: {len(terms_field)} terms exceed the server's limit of "
                                          f"{largest_n} (limits.n)")
        objective = message.get("objective", TWO_NORM)
        if type(objective) is not str:
            raise refuse("bad-field", f"solve.objective: must be a string, got {value_kind(objective)}")
        exponent = message.get("p")
        request = self._request
        request.objective = objective
        request.p = None if exponent is None else number(exponent, "solve.p")
        request.door = door = objective == TWO_NORM and exponent is None and (terms_field is None
                                                                               or len(terms_field) <= 1)
        # Sizes are checked against the limits here and against W by the allocator (the field named).
        request.W = self._array(message["W"], "solve.W", 2, (largest_m, largest_n))
        request.w = self._array(message["w"], "solve.w", 1, (largest_m,))
        for name, field, default in _PER_CABLE_FIELDS:
            value = message.get(name)
            if value is not None and type(value) is not float:
                value = self._array(value, field, 1, (largest_n,)) if type(value) is dict else number(value, field)
            if type(value) is float and value == default and copysign(1.0, value) == 1.0:  # -0.0 stays as sent
                value = None
            setattr(request, name, value)
        request.term_a, request.terms = None, []
        for k, term in enumerate(terms_field or ()):
            if type(term) is not dict or term.keys() != _TERM_KEYS:
                raise refuse("bad-field", f"solve.terms[{k}]: must be a map with exactly the keys a, b, rho")
            b, rho = term["b"], term["rho"]
            if type(b) is not float:
                b = number(b, f"solve.terms[{k}].b")
            if type(rho) is not float:
                rho = number(rho, f"solve.terms[{k}].rho")
            if door:
                request.term_a = self._array(term["a"], "solve.terms[0].a", 1, (largest_n,))
                request.term_b, request.rho = b, rho
            else:
                request.terms.append(_term(decode_array(term["a"], f"solve.terms[{k}].a", 1, (largest_n,)), b, rho, k))
        return request


def solve_problem(message: Mapping[str, Any], limits: LimitsConfig) -> AllocationProblem:
    """The :class:`AllocationProblem` of a solve request's fields (arrays of its own).

    Parameters
    ----------
    message : Mapping
        The decoded request (or its fields, :func:`problem_fields`).
    limits : LimitsConfig
        The server's size limits.

    Returns
    -------
    AllocationProblem

    Raises
    ------
    RequestRefused
        ``bad-field``, ``too-large``, ``bad-problem`` (the problem's own checks).
    """
    return SolveDecoder(limits).decode(message).problem()


def _number_or_array(values: FloatArray) -> float | dict[str, Any]:
    """One number when every entry of a per-cable vector is the same (the usual bounds and weights), else the
    array."""
    data = values.tobytes()   # the same bits for every cable (-0.0 and 0.0 differ: sent as an array, exactly)
    return float(values[0]) if data == data[:8] * values.shape[0] else encode_array(values)


def problem_fields(problem: AllocationProblem) -> dict[str, Any]:
    """The solve request fields of a problem (the inverse of :func:`solve_problem`; the objective only when it
    is not the default 2-norm, so that a 2-norm request is what it always was).

    Parameters
    ----------
    problem : AllocationProblem
        The problem.

    Returns
    -------
    dict
    """
    fields: dict[str, Any] = {
        "W": encode_array(problem.W),
        "w": encode_array(problem.w),
        "t_min": _number_or_array(problem.t_min),
        "t_max": _number_or_array(problem.t_max),
        "weights": _number_or_array(problem.weights),
        "t_ref": _number_or_array(problem.t_ref),
        "terms": [{"a": encode_array(term.a), "b": term.b, "rho": term.rho} for term in problem.terms or ()],
    }
    if problem.objective != TWO_NORM:
        fields["objective"] = problem.objective
        if problem.p is not None:
            fields["p"] = problem.p
    return fields


def _le_bytes(values: FloatArray) -> bytes:
    """A float64 array's values as little-endian bytes, row-major."""
    return values.tobytes() if _NATIVE and values.dtype == np.float64 else values.astype(FLOAT64_LE).tobytes()


#: The per-cable fields in packed order, with the bytes of their defaults (a field equal to it is not sent).
_PACKED_DEFAULTS = tuple((name, struct.pack("<d", default)) for name, default in (("t_min", 0.0), ("t_max", inf),
                                                                                   ("weights", 1.0), ("t_ref", 0.0)))


def packed_problem(problem: AllocationProblem) -> bytes | None:
    """The ``problem`` bin of a 2-norm problem with at most one term (:data:`PACKED_HEADER`), else None.

    Parameters
    ----------
    problem : AllocationProblem
        The problem.

    Returns
    -------
    bytes or None
        None when the problem needs the map fields (another objective, more than one term).
    """
    terms = problem.terms
    if problem.objective != TWO_NORM or (terms and len(terms) > 1):
        return None
    m, n = problem.W.shape
    codes = []
    parts = [b"", _le_bytes(problem.W), _le_bytes(problem.w)]
    for name, default in _PACKED_DEFAULTS:
        data = _le_bytes(getattr(problem, name))
        if data != data[:8] * n:          # the same bits for every cable, or not (-0.0 and 0.0 differ)
            codes.append(2)
            parts.append(data)
        elif data[:8] == default:
            codes.append(0)
        else:
            codes.append(1)
            parts.append(data[:8])
    if terms:
        term = terms[0]
        parts += [_le_bytes(term.a), struct.pack("<2d", term.b, term.rho)]
    parts[0] = PACKED_HEADER.pack(m, n, *codes, 1 if terms else 0)
    return b"".join(parts)
