"""The wire format of ``taut serve``: MessagePack maps, arrays as raw little-endian float64 bytes.

Every request and every reply is one MessagePack map in one ZeroMQ frame
(docs/service.md has the full specification).  A request carries ``v``
(:data:`PROTOCOL_VERSION`), ``op`` and an optional ``id`` that the reply
echoes; a reply carries ``v``, ``id`` and ``ok``, and either the operation's
fields or ``code`` (one of :data:`ERROR_CODES`) and a one-line ``message``.

An array is the map ``{"shape": [d0, ...], "data": <bin>}``: ``data`` holds
``prod(shape)`` float64 values, little-endian, row-major (C order).

The decoding functions here trust nothing: whatever the bytes, they either
return validated values or raise :class:`~taut.errors.RequestRefused` with a
code and a message naming the field.
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Mapping
from typing import Any

import msgpack
import numpy as np

from taut.allocation.problem import AllocationProblem, QuadraticTerm
from taut.allocation.qp_data import TWO_NORM
from taut.allocation.result import AllocationResult, Status
from taut.errors import RequestRefused, ServiceEncodingError, did_you_mean
from taut.service.config import LimitsConfig
from taut.typing import FloatArray

#: Version of the message format; a request with another ``v`` is refused with ``bad-version``.
PROTOCOL_VERSION = 1

#: Error code -> what it means (the reply's ``code``; the table of docs/service.md).
ERROR_CODES: dict[str, str] = {
    "bad-message": "the frame is not a MessagePack map (truncated, garbage, or not a map), or the "
                   "message has more than one payload frame",
    "bad-version": "field v is missing or not a protocol version this server speaks",
    "unknown-op": "field op is missing or names no operation",
    "bad-field": "a field is missing, has the wrong type, is an unknown key, or an array's shape and "
                 "data disagree",
    "bad-problem": "the fields decode but do not make an allocation problem (NaN or inf, shapes of W "
                   "and w disagree, t_min > t_max, rank-deficient W, or n/m other than the session's)",
    "unsupported-problem": "the session's back-end does not take this problem: its redundancy r = n - m "
                           "(e.g. closed-form or interval with r = 2), its objective (daqp and the 1-norm), or "
                           "an infinite bound (Pott's closed form)",
    "bad-settings": "the open request's settings are not valid Allocator settings (the key is named)",
    "backend-unavailable": "the back-end's package is not installed on the server",
    "unknown-session": "no open session has this id (never opened, closed, or expired)",
    "session-limit": "the server holds as many sessions as its limit allows",
    "too-large": "the message has more bytes, or the problem more cables or wrench rows, than the "
                 "server's limits allow",
    "queue-full": "the client's requests waiting for its worker sessions, or all clients', would hold more "
                  "bytes than the server's limits allow",
    "deadline": "the request took longer than the server's deadline; its session was closed (its worker "
                "process killed)",
    "internal": "the server failed on this request (a bug); it goes on serving",
}

#: Operations a server answers.
OPERATIONS = ("open", "solve", "reset", "close", "info")

#: Keys of a solve request besides v, op, id.
SOLVE_FIELDS = ("session", "W", "w", "t_min", "t_max", "weights", "t_ref", "terms", "objective", "p")

_ENVELOPE = ("v", "op", "id")
_ARRAY_KEYS = frozenset({"shape", "data"})
_FLOAT64_LE = np.dtype("<f8")


def refuse(code: str, message: str) -> RequestRefused:
    """The exception for an error reply (``code`` must be one of :data:`ERROR_CODES`).

    Parameters
    ----------
    code : str
        One of :data:`ERROR_CODES`.
    message : str
        One line for the client.

    Returns
    -------
    RequestRefused
    """
    assert code in ERROR_CODES, code
    return RequestRefused(code, " ".join(message.split()))  # one line, whatever the cause said


def _numpy_scalar(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise ServiceEncodingError(f"cannot send a value of type {type(value).__name__} (only numbers, text, bytes, "
                    "lists and maps)")


def pack(message: Mapping[str, Any]) -> bytes:
    """MessagePack bytes of a message (floats as float64, text as str, bytes as bin, numpy scalars as numbers).

    Parameters
    ----------
    message : Mapping
        The message (text keys).

    Returns
    -------
    bytes

    Raises
    ------
    TypeError
        A value that has no MessagePack form (it names the type).
    """
    return msgpack.packb(message, use_bin_type=True, default=_numpy_scalar)


def unpack(payload: bytes, max_bytes: int) -> dict[str, Any]:
    """Decode one payload frame into a map with text keys.

    Parameters
    ----------
    payload : bytes
        The frame.
    max_bytes : int
        The largest payload accepted.

    Returns
    -------
    dict

    Raises
    ------
    RequestRefused
        ``too-large`` beyond ``max_bytes``; ``bad-message`` for anything that is
        not exactly one MessagePack map with text keys.
    """
    if len(payload) > max_bytes:
        raise refuse("too-large", f"message of {len(payload)} bytes exceeds the server's limit of {max_bytes} "
                                  "bytes (limits.message_bytes)")
    try:
        message = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as error:  # msgpack raises several unrelated types on bad bytes
        raise refuse("bad-message", f"payload is not one MessagePack value ({type(error).__name__}: "
                                    f"{error})") from None
    if not isinstance(message, dict):
        raise refuse("bad-message", f"payload must be a MessagePack map, got {_kind(message)}")
    if not all(isinstance(key, str) for key in message):
        raise refuse("bad-message", "every key of the message map must be text")
    return message


def _kind(value: Any) -> str:
    """A value's type in the protocol's words."""
    if value is None:
        return "nil"
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "int"
    if isinstance(value, float):
        return "float"
    if isinstance(value, str):
        return "str"
    if isinstance(value, (bytes, bytearray)):
        return "bin"
    if isinstance(value, (list, tuple)):
        return "array"
    if isinstance(value, dict):
        return "map"
    return type(value).__name__


def request_id(message: Mapping[str, Any]) -> int | str | None:
    """The ``id`` a reply echoes: an int, a text of at most 64 characters, or nil (else nil).

    Parameters
    ----------
    message : Mapping
        The decoded request.

    Returns
    -------
    int or str or None
    """
    value = message.get("id")
    if isinstance(value, bool):
        return None
    if isinstance(value, int) or (isinstance(value, str) and len(value) <= 64):
        return value
    return None


def operation(message: Mapping[str, Any]) -> str:
    """Check ``v``, ``id`` and ``op`` of a request; return ``op``.

    Parameters
    ----------
    message : Mapping
        The decoded request.

    Returns
    -------
    str

    Raises
    ------
    RequestRefused
        ``bad-version``, ``bad-field`` (id) or ``unknown-op``.
    """
    version = message.get("v")
    if type(version) is not int or version != PROTOCOL_VERSION:   # 1.0 and true are not the int 1
        raise refuse("bad-version", f"v: this server speaks protocol version {PROTOCOL_VERSION}, "
                                    f"got {version!r}")
    if "id" in message and message["id"] is not None and request_id(message) is None:
        raise refuse("bad-field", f"id: must be an int, a str of at most 64 characters or nil, got "
                                  f"{_kind(message['id'])}")
    op = message.get("op")
    if op not in OPERATIONS:
        raise refuse("unknown-op", f"op: must be one of {', '.join(OPERATIONS)}, got {op!r}")
    return op


def check_keys(message: Mapping[str, Any], op: str, allowed: tuple[str, ...]) -> None:
    """Refuse (``bad-field``) any key of the request besides v, op, id and ``allowed``.

    Parameters
    ----------
    message : Mapping
        The decoded request.
    op : str
        Its operation, for the message.
    allowed : tuple of str
        The operation's own fields.

    Raises
    ------
    RequestRefused
        ``bad-field``, naming the key.
    """
    for key in message:
        if key not in _ENVELOPE and key not in allowed:
            raise refuse("bad-field", f"{op}.{key}: unknown key{did_you_mean(key, allowed)} (a {op} request "
                                      f"takes {', '.join(allowed) or 'no fields'})")


def session_field(message: Mapping[str, Any], op: str) -> str:
    """The ``session`` id of a reset/close/solve request.

    Parameters
    ----------
    message : Mapping
        The decoded request.
    op : str
        Its operation, for the message.

    Returns
    -------
    str

    Raises
    ------
    RequestRefused
        ``bad-field`` when there is no text ``session``.
    """
    if op != "solve":
        check_keys(message, op, ("session",))
    value = message.get("session")
    if not isinstance(value, str) or not 0 < len(value) <= 64:
        raise refuse("bad-field", f"{op}.session: must be the session id (str) the open reply gave, got "
                                  f"{_kind(value)}")
    return value


def open_fields(message: Mapping[str, Any], limits: LimitsConfig) -> tuple[dict[str, Any], int | None, int | None]:
    """``settings`` (validated later by the Allocator's own model), ``n`` and ``m`` of an open request.

    Parameters
    ----------
    message : Mapping
        The decoded request.
    limits : LimitsConfig
        The server's limits (sizes ``n``, ``m``).

    Returns
    -------
    settings : dict
    n, m : int or None

    Raises
    ------
    RequestRefused
        ``bad-field`` or ``too-large``.
    """
    check_keys(message, "open", ("settings", "n", "m"))
    settings = message.get("settings", {})
    if not isinstance(settings, dict):
        raise refuse("bad-field", f"open.settings: must be a map of Allocator settings, got {_kind(settings)}")
    sizes = []
    for name, largest in (("n", limits.n), ("m", limits.m)):
        value = message.get(name)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise refuse("bad-field", f"open.{name}: must be a positive int or nil, got {value!r}")
        if value is not None and value > largest:
            raise refuse("too-large", f"open.{name}: {value} exceeds the server's limit of {largest} "
                                      f"(limits.{name})")
        sizes.append(value)
    n, m = sizes
    if n is not None and m is not None and n < m:
        raise refuse("bad-field", f"open.n: {n} cables cannot produce {m} wrench components (n < m)")
    return settings, n, m


def encode_array(array: np.ndarray) -> dict[str, Any]:
    """The protocol map of a float array: shape and raw little-endian float64 bytes, row-major.

    Parameters
    ----------
    array : ndarray
        Any float array.

    Returns
    -------
    dict
        ``{"shape": [...], "data": bytes}``.
    """
    values = np.ascontiguousarray(array, dtype=_FLOAT64_LE)
    return {"shape": list(values.shape), "data": values.tobytes()}


def decode_array(value: Any, field: str, ndim: int, largest: tuple[float, ...]) -> FloatArray:
    """A float64 array from its protocol map, checked against ``ndim`` and the largest size per axis.

    Parameters
    ----------
    value : Any
        The array map (``shape``, ``data``).
    field : str
        The field's name, for messages.
    ndim : int
        The dimensions it must have.
    largest : tuple of float
        The largest size per axis (``inf``: no limit).

    Returns
    -------
    ndarray

    Raises
    ------
    RequestRefused
        ``bad-field`` when it is no array map, the shape is not ``ndim`` sizes,
        or the data's length is not 8 bytes per entry; ``too-large`` beyond
        ``largest``.
    """
    if type(value) is dict and len(value) == 2:
        shape, data = value.get("shape"), value.get("data")
        # The checks of every control tick, in their cheapest form; the reason is worked out below.
        if type(shape) is list and len(shape) == ndim and type(data) is bytes:
            count = 1
            for size, limit in zip(shape, largest):
                if type(size) is not int or not 0 <= size <= limit:
                    break
                count *= size
            else:
                if len(data) == 8 * count:
                    values = np.frombuffer(data, dtype=_FLOAT64_LE).astype(np.float64)  # native, writable
                    return values if ndim == 1 else values.reshape(shape)
    if not isinstance(value, dict) or set(value) != {"shape", "data"}:
        keys = f"keys {sorted(map(str, value))}" if isinstance(value, dict) else _kind(value)
        raise refuse("bad-field", f"{field}: must be an array map {{shape, data}}, got {keys}")
    shape, data = value["shape"], value["data"]
    if (not isinstance(shape, list) or len(shape) != ndim
            or not all(isinstance(d, int) and not isinstance(d, bool) and d >= 0 for d in shape)):
        raise refuse("bad-field", f"{field}.shape: must be {ndim} non-negative ints, got {shape!r}")
    for axis, (size, limit) in enumerate(zip(shape, largest)):
        if size > limit:
            raise refuse("too-large", f"{field}.shape[{axis}] = {size} exceeds the server's limit of {limit}")
    if not isinstance(data, bytes):
        raise refuse("bad-field", f"{field}.data: must be bin (raw float64 bytes), got {_kind(data)}")
    raise refuse("bad-field", f"{field}: shape {shape} needs {8 * math.prod(shape)} bytes of float64 data, got "
                              f"{len(data)}")


def _number(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise refuse("bad-field", f"{field}: must be a number, got {_kind(value)}")
    return float(value)


def _number_or_vector(value: Any, field: str, largest: int) -> float | FloatArray:
    if isinstance(value, dict):
        return decode_array(value, field, 1, (largest,))
    return _number(value, field)


#: Every key a solve request may have.
_SOLVE_KEYS = frozenset((*_ENVELOPE, *SOLVE_FIELDS))
#: The per-cable fields of a solve request and their names in messages.
_PER_CABLE_FIELDS = (("t_min", "solve.t_min"), ("t_max", "solve.t_max"), ("weights", "solve.weights"),
                     ("t_ref", "solve.t_ref"))
_TERM_KEYS = frozenset({"a", "b", "rho"})


def solve_problem(message: Mapping[str, Any], limits: LimitsConfig) -> AllocationProblem:
    """The :class:`AllocationProblem` of a solve request.

    Parameters
    ----------
    message : Mapping
        The decoded request.
    limits : LimitsConfig
        The server's size limits.

    Returns
    -------
    AllocationProblem

    Raises
    ------
    RequestRefused
        ``bad-field`` (a field's type or encoding), ``too-large`` (beyond the
        limits), ``bad-problem`` (the allocator's own checks: NaN, shapes,
        bound order, rank).
    """
    # Every control tick comes through here: the common case is checked in its cheapest form, and the
    # messages naming what is wrong are made only when something is.
    if not _SOLVE_KEYS.issuperset(message):
        check_keys(message, "solve", SOLVE_FIELDS)
    for name in ("W", "w"):
        if name not in message:
            raise refuse("bad-field", f"solve.{name}: required field is missing")
    largest_m, largest_n = limits.m, limits.n
    # Sizes are checked against the limits here and against W by AllocationProblem (the field named).
    W = decode_array(message["W"], "solve.W", 2, (largest_m, largest_n))
    w = decode_array(message["w"], "solve.w", 1, (largest_m,))
    per_cable: dict[str, Any] = {}
    for name, field in _PER_CABLE_FIELDS:
        value = message.get(name)
        if value is not None:
            per_cable[name] = value if type(value) is float else _number_or_vector(value, field, largest_n)
    terms_field = message.get("terms")
    terms: list[QuadraticTerm] = []
    if terms_field is not None:
        if type(terms_field) is not list:
            raise refuse("bad-field", f"solve.terms: must be an array of {{a, b, rho}} maps, got "
                                      f"{_kind(terms_field)}")
        if len(terms_field) > largest_n:
            raise refuse("too-large", f"solve.terms: {len(terms_field)} terms exceed the server's limit of "
                                      f"{largest_n} (limits.n)")
        for k, term in enumerate(terms_field):
            if type(term) is not dict or term.keys() != _TERM_KEYS:
                raise refuse("bad-field", f"solve.terms[{k}]: must be a map with exactly the keys a, b, rho")
            a = decode_array(term["a"], f"solve.terms[{k}].a", 1, (largest_n,))
            b, rho = term["b"], term["rho"]
            if type(b) is not float:
                b = _number(b, f"solve.terms[{k}].b")
            if type(rho) is not float:
                rho = _number(rho, f"solve.terms[{k}].rho")
            try:
                terms.append(QuadraticTerm(a, b, rho))
            except (ValueError, TypeError) as error:
                raise refuse("bad-problem", f"solve.terms[{k}]: {error}") from None
    objective = message.get("objective", TWO_NORM)
    if type(objective) is not str:
        raise refuse("bad-field", f"solve.objective: must be a string, got {_kind(objective)}")
    exponent = message.get("p")
    try:
        return AllocationProblem(W=W, w=w, terms=terms, objective=objective,
                                 p=None if exponent is None else _number(exponent, "solve.p"), **per_cable)
    except (ValueError, TypeError) as error:  # taut's ProblemError and its kin name the argument
        raise refuse("bad-problem", f"solve: {error}") from None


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


def _plain(value: Any) -> Any:
    """A back-end's ``info`` value as MessagePack-able data (arrays as array maps)."""
    if isinstance(value, np.ndarray):
        return encode_array(value)
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    if isinstance(value, dict):
        return {str(key): _plain(item) for key, item in value.items()}
    if value is None or isinstance(value, (bool, int, float, str, bytes)):
        return value
    return str(value)


def _unplain(value: Any) -> Any:
    """Inverse of :func:`_plain` on the client (sequences come back as tuples)."""
    if isinstance(value, dict):
        if value.keys() == _ARRAY_KEYS and isinstance(value["data"], bytes) and isinstance(value["shape"], list):
            return decode_array(value, "reply", len(value["shape"]), (math.inf,) * len(value["shape"]))
        return {key: _unplain(item) for key, item in value.items()}
    if isinstance(value, list):
        return tuple(_unplain(item) for item in value)
    return value


#: The fields of a solve reply: the arguments of AllocationResult, so that the reply follows the result as it
#: grows.
RESULT_FIELDS = tuple(inspect.signature(AllocationResult).parameters)


def result_fields(result: AllocationResult) -> dict[str, Any]:
    """The solve reply fields of an :class:`AllocationResult` (arrays as array maps, status as text).

    Parameters
    ----------
    result : AllocationResult
        A verified result.

    Returns
    -------
    dict
    """
    fields: dict[str, Any] = {}
    for name in RESULT_FIELDS:
        value = getattr(result, name)
        kind = type(value)
        # The types of nearly every field, sent as they are; the rest through the general conversion.
        if kind is float or kind is str or kind is int or value is None:
            fields[name] = value
        elif kind is np.ndarray:
            fields[name] = encode_array(value)
        elif kind is Status:
            fields[name] = value.value
        else:
            fields[name] = _plain(value)
    return fields


def solve_reply(request_id: int | str | None, result: AllocationResult, received: float) -> bytes:
    """A solve reply's bytes: the result's fields and ``server_time`` (s since ``received``, taken last).

    Parameters
    ----------
    request_id : int or str or None
        The request's id, echoed.
    result : AllocationResult
        The verified result.
    received : float
        ``time.perf_counter()`` when the server took the request.

    Returns
    -------
    bytes
    """
    fields = result_fields(result)
    return pack({"v": PROTOCOL_VERSION, "id": request_id, "ok": True, **fields,
                 "server_time": time.perf_counter() - received})


def result_from_reply(reply: Mapping[str, Any]) -> AllocationResult:
    """The :class:`AllocationResult` of a solve reply (client side; fields it does not know are ignored).

    Parameters
    ----------
    reply : Mapping
        The decoded solve reply.

    Returns
    -------
    AllocationResult

    Raises
    ------
    TypeError, ValueError
        A reply without a required field, or with values of the wrong kind.
    """
    values: dict[str, Any] = {}
    for name in RESULT_FIELDS:
        if name in reply:
            value = reply[name]
            kind = type(value)
            # The types of nearly every field, taken as they are; the rest through the general conversion.
            values[name] = value if kind is float or kind is str or kind is int or value is None else _unplain(value)
    values["status"] = Status(values.get("status"))
    return AllocationResult(**values)


def request(op: str, request_id: int | str | None = None, **fields: Any) -> dict[str, Any]:
    """A request map: ``v``, ``op``, ``id`` and the operation's fields.

    Parameters
    ----------
    op : str
        The operation.
    request_id : int or str or None
        The id the reply echoes.
    **fields
        The operation's fields.

    Returns
    -------
    dict
    """
    return {"v": PROTOCOL_VERSION, "op": op, "id": request_id, **fields}


def reply(request_id: int | str | None, **fields: Any) -> bytes:
    """A successful reply's bytes.

    Parameters
    ----------
    request_id : int or str or None
        The request's id, echoed.
    **fields
        The reply's fields.

    Returns
    -------
    bytes
    """
    return pack({"v": PROTOCOL_VERSION, "id": request_id, "ok": True, **fields})


def error_reply(request_id: int | str | None, error: RequestRefused) -> bytes:
    """An error reply's bytes: ``ok`` false, ``code`` and a one-line ``message``.

    Parameters
    ----------
    request_id : int or str or None
        The request's id, echoed.
    error : RequestRefused
        The refusal (its ``code`` and message).

    Returns
    -------
    bytes
    """
    return pack({"v": PROTOCOL_VERSION, "id": request_id, "ok": False, "code": error.code,
                 "message": error.message})
