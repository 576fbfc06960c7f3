"""The wire format of ``taut serve``: MessagePack maps, arrays as raw little-endian float64 bytes.

Every request and every reply is one MessagePack map in one ZeroMQ frame
(docs/service.md has the full specification).  A request carries ``v`` (one
of :data:`PROTOCOL_VERSIONS`), ``op`` and an optional ``id`` that the reply
echoes; a reply carries its request's ``v``, ``id`` and ``ok``, and either the
operation's fields or ``code`` (one of :data:`ERROR_CODES`) and a one-line
``message``.

An array is the map ``{"shape": [d0, ...], "data": <bin>}``: ``data`` holds
``prod(shape)`` float64 values, little-endian, row-major (C order).  Version 2
adds, for a control tick, the packed problem (one bin,
:data:`~taut.service.solve_request.PACKED_HEADER`) and vectors as bin in its
reply, whose multipliers and ``info`` a session asks for at open
(:data:`OPTIONAL_REPLY_FIELDS`).

This module holds what every operation shares: the envelope, the error
replies, the values and arrays; the fields of a solve request and of its reply
are :mod:`taut.service.solve_request` and :mod:`taut.service.solve_reply`.
The decoding functions trust nothing: whatever the bytes, they either return
validated values or raise :class:`~taut.errors.RequestRefused` with a code and
a message naming the field.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from itertools import repeat
from typing import Any

import msgpack
import numpy as np

from taut.errors import RequestRefused, ServiceEncodingError, did_you_mean
from taut.service.config import LimitsConfig
from taut.typing import FloatArray

#: The newest version of the message format (what :func:`request` writes).
PROTOCOL_VERSION = 2
#: The versions a server speaks; a request with another ``v`` is refused with ``bad-version``.  A reply
#: carries its request's version (the newest when the request's could not be read).
PROTOCOL_VERSIONS = (1, 2)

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

#: The keys every request may carry.
ENVELOPE = ("v", "op", "id")
#: The keys of an array map.
ARRAY_KEYS = frozenset({"shape", "data"})
#: The arrays' element type on the wire.
FLOAT64_LE = np.dtype("<f8")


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


def packer() -> msgpack.Packer:
    """A MessagePack packer as :func:`pack` uses, to keep (one per thread: a packer holds its buffer).

    Returns
    -------
    msgpack.Packer
    """
    return msgpack.Packer(use_bin_type=True, default=_numpy_scalar)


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
        raise refuse("bad-message", f"payload must be a MessagePack map, got {value_kind(message)}")
    if not all(map(isinstance, message, repeat(str))):
        raise refuse("bad-message", "every key of the message map must be text")
    return message


def value_kind(value: Any) -> str:
    """A value's type in the protocol's words (``nil``, ``int``, ``bin``, ``map``, ...), for messages.

    Parameters
    ----------
    value : Any
        A decoded MessagePack value.

    Returns
    -------
    str
    """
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


def version(message: Mapping[str, Any]) -> int:
    """The protocol version a reply to this request is written in: the request's ``v`` if this server speaks it,
    else the newest.

    Parameters
    ----------
    message : Mapping
        The decoded request.

    Returns
    -------
    int
    """
    value = message.get("v")
    return value if type(value) is int and value in PROTOCOL_VERSIONS else PROTOCOL_VERSION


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
    given = message.get("v")
    if type(given) is not int or given not in PROTOCOL_VERSIONS:   # 1.0 and true are not the int 1
        raise refuse("bad-version", f"v: this server speaks protocol versions "
                                    f"{', '.join(map(str, PROTOCOL_VERSIONS))}, got {given!r}")
    if "id" in message and message["id"] is not None and request_id(message) is None:
        raise refuse("bad-field", f"id: must be an int, a str of at most 64 characters or nil, got "
                                  f"{value_kind(message['id'])}")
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
        if key not in ENVELOPE and key not in allowed:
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
                                  f"{value_kind(value)}")
    return value


#: The fields of a version 2 solve reply that a session sends only when its open asked for them (``reply``).
OPTIONAL_REPLY_FIELDS = ("multipliers", "info")


def reply_choice(message: Mapping[str, Any]) -> tuple[str, ...]:
    """The optional fields an open request asks its session's solve replies to carry (``reply``, version 2).

    Parameters
    ----------
    message : Mapping
        The decoded open request.

    Returns
    -------
    tuple of str
        A subset of :data:`OPTIONAL_REPLY_FIELDS` (empty when not given).

    Raises
    ------
    RequestRefused
        ``bad-field``: not an array of those names, or given in a version 1 request.
    """
    chosen = message.get("reply")
    if chosen is None:
        return ()
    if message.get("v") == 1:
        raise refuse("bad-field", "open.reply: needs protocol version 2 (a version 1 reply carries every field)")
    if type(chosen) is not list or not all(name in OPTIONAL_REPLY_FIELDS for name in chosen):
        raise refuse("bad-field", f"open.reply: must be an array of {', '.join(OPTIONAL_REPLY_FIELDS)}, got "
                                  f"{chosen!r}"[:200])
    return tuple(name for name in OPTIONAL_REPLY_FIELDS if name in chosen)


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
    check_keys(message, "open", ("settings", "n", "m", "reply"))
    settings = message.get("settings", {})
    if not isinstance(settings, dict):
        raise refuse("bad-field", f"open.settings: must be a map of Allocator settings, got {value_kind(settings)}")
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
    values = np.ascontiguousarray(array, dtype=FLOAT64_LE)
    return {"shape": list(values.shape), "data": values.tobytes()}


def checked_array(value: Any, ndim: int, largest: tuple[float, ...]) -> tuple[list[int], bytes] | None:
    """``(shape, data)`` of an array map that passes every check of :func:`decode_array`, else None.

    The checks of every control tick's arrays, in their cheapest form.

    Parameters
    ----------
    value : Any
        The array map (``shape``, ``data``).
    ndim : int
        The dimensions it must have.
    largest : tuple of float
        The largest size per axis.

    Returns
    -------
    tuple or None
        Its shape and its data bytes (8 per entry).
    """
    if type(value) is dict and len(value) == 2:
        shape, data = value.get("shape"), value.get("data")
        if type(shape) is list and len(shape) == ndim and type(data) is bytes:
            count = 1
            for size, limit in zip(shape, largest):
                if type(size) is not int or not 0 <= size <= limit:
                    return None
                count *= size
            if len(data) == 8 * count:
                return shape, data
    return None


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
    checked = checked_array(value, ndim, largest)
    if checked is not None:
        shape, data = checked
        values = np.frombuffer(data, dtype=FLOAT64_LE).astype(np.float64)  # native, writable
        return values if ndim == 1 else values.reshape(shape)
    # The reason, worked out only now that something is wrong.
    if not isinstance(value, dict) or set(value) != {"shape", "data"}:
        keys = f"keys {sorted(map(str, value))}" if isinstance(value, dict) else value_kind(value)
        raise refuse("bad-field", f"{field}: must be an array map {{shape, data}}, got {keys}")
    shape, data = value["shape"], value["data"]
    if (not isinstance(shape, list) or len(shape) != ndim
            or not all(isinstance(d, int) and not isinstance(d, bool) and d >= 0 for d in shape)):
        raise refuse("bad-field", f"{field}.shape: must be {ndim} non-negative ints, got {shape!r}")
    for axis, (size, limit) in enumerate(zip(shape, largest)):
        if size > limit:
            raise refuse("too-large", f"{field}.shape[{axis}] = {size} exceeds the server's limit of {limit}")
    if not isinstance(data, bytes):
        raise refuse("bad-field", f"{field}.data: must be bin (raw float64 bytes), got {value_kind(data)}")
    raise refuse("bad-field", f"{field}: shape {shape} needs {8 * math.prod(shape)} bytes of float64 data, got "
                              f"{len(data)}")


def number(value: Any, field: str) -> float:
    """A number field (an int or a float, not a bool) as a float.

    Parameters
    ----------
    value : Any
        The decoded value.
    field : str
        The field's name, for the message.

    Returns
    -------
    float

    Raises
    ------
    RequestRefused
        ``bad-field``, naming the field.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise refuse("bad-field", f"{field}: must be a number, got {value_kind(value)}")
    return float(value)


def request(op: str, request_id: int | str | None = None, v: int = PROTOCOL_VERSION, **fields: Any) -> dict[str, Any]:
    """A request map: ``v``, ``op``, ``id`` and the operation's fields.

    Parameters
    ----------
    op : str
        The operation.
    request_id : int or str or None
        The id the reply echoes.
    v : int
        The protocol version.
    **fields
        The operation's fields.

    Returns
    -------
    dict
    """
    return {"v": v, "op": op, "id": request_id, **fields}


def reply(request_id: int | str | None, v: int = PROTOCOL_VERSION, **fields: Any) -> bytes:
    """A successful reply's bytes.

    Parameters
    ----------
    request_id : int or str or None
        The request's id, echoed.
    v : int
        The protocol version of the request (:func:`version`).
    **fields
        The reply's fields.

    Returns
    -------
    bytes
    """
    return pack({"v": v, "id": request_id, "ok": True, **fields})


def error_reply(request_id: int | str | None, error: RequestRefused, v: int = PROTOCOL_VERSION) -> bytes:
    """An error reply's bytes: ``ok`` false, ``code`` and a one-line ``message``.

    Parameters
    ----------
    request_id : int or str or None
        The request's id, echoed.
    error : RequestRefused
        The refusal (its ``code`` and message).
    v : int
        The protocol version of the request (:func:`version`).

    Returns
    -------
    bytes
    """
    return pack({"v": v, "id": request_id, "ok": False, "code": error.code, "message": error.message})
