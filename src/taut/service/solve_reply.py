"""Solve replies of ``taut serve``: an :class:`AllocationResult` as reply bytes, and back on the client.

The reply of a solve holds the fields of ``AllocationResult`` (taken from its
signature, so that the reply follows the result as it grows), ``server_time``
and the envelope.  A session's :class:`ReplyEncoder` writes it with one
MessagePack call of a packer it keeps: in version 1 arrays (tensions,
multipliers, those in ``info``) become array maps in the packer's hook for what
MessagePack has no type for; in version 2 the tensions and multipliers are bin
(their float64 bytes: the length gives n or m) and the multipliers and ``info``
are sent only to a session that asked for them at open.  The status is text
already (``Status`` is a ``str``).
"""

from __future__ import annotations

import inspect
import math
import sys
import time
from collections.abc import Mapping
from operator import attrgetter
from typing import Any

import msgpack
import numpy as np

from taut.allocation.result import AllocationResult, Status
from taut.errors import ServiceEncodingError
from taut.service.protocol import ARRAY_KEYS, FLOAT64_LE, decode_array, encode_array, value_kind

#: The fields of a solve reply: the arguments of AllocationResult, so that the reply follows the result as it
#: grows.
RESULT_FIELDS = tuple(inspect.signature(AllocationResult).parameters)
#: The fields of ``AllocationResult`` behind each optional field of a version 2 reply.
OPTIONAL_RESULT_FIELDS = {"multipliers": ("eq_multipliers", "bound_multipliers"), "info": ("info",)}
#: The fields every version 2 solve reply carries (the arrays among them as bin).
TICK_FIELDS = tuple(name for name in RESULT_FIELDS
                    if all(name not in fields for fields in OPTIONAL_RESULT_FIELDS.values()))
#: The fields that hold float64 vectors, sent as bin in version 2.
VECTOR_FIELDS = ("tensions", "eq_multipliers", "bound_multipliers")

_RESULT_VALUES = attrgetter(*RESULT_FIELDS)
#: float64 in this machine's byte order, when that is the wire's (little-endian); else None.
_NATIVE_FLOAT64 = np.dtype(np.float64) if sys.byteorder == "little" else None


def wire_value(value: Any) -> Any:
    """A value of a result that MessagePack has no type for, as protocol data (the packer's ``default``).

    Arrays become array maps (float64), numpy scalars numbers, anything else
    its text (a back-end's ``info`` may hold objects of its own).

    Parameters
    ----------
    value : Any
        A value MessagePack cannot pack as it is.

    Returns
    -------
    Any
    """
    if type(value) is np.ndarray:
        if value.dtype is _NATIVE_FLOAT64 and value.ndim == 1:   # tensions, multipliers: their bytes as they are
            return {"shape": [value.shape[0]], "data": value.tobytes()}
        return encode_array(value)
    if isinstance(value, np.ndarray):
        return encode_array(value)
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


def _bin(values: np.ndarray | None) -> bytes | None:
    """A float64 vector's little-endian bytes (None stays None)."""
    if values is None:
        return None
    return values.tobytes() if values.dtype is _NATIVE_FLOAT64 else values.astype(FLOAT64_LE).tobytes()


class ReplyEncoder:
    """Writes the solve replies of one session (one at a time: its packer is reused from reply to reply).

    Parameters
    ----------
    reply : tuple of str
        The optional fields of its version 2 replies (``protocol.OPTIONAL_REPLY_FIELDS``).
    """

    def __init__(self, reply: tuple[str, ...] = ()) -> None:
        self._pack = msgpack.Packer(use_bin_type=True, default=wire_value).pack
        fields = TICK_FIELDS + tuple(name for choice in reply for name in OPTIONAL_RESULT_FIELDS[choice])
        self._tick_values = attrgetter(*fields)
        self._tick_fields = fields
        #: Where the vectors are among ``fields`` (each turned into bin).
        self._vectors = tuple(k for k, name in enumerate(fields) if name in VECTOR_FIELDS)

    def solve_reply(self, request_id: int | str | None, result: AllocationResult, received: float,
                    v: int = 1) -> bytes:
        """A solve reply's bytes: the result's fields and ``server_time`` (s since ``received``, taken last).

        Parameters
        ----------
        request_id : int or str or None
            The request's id, echoed.
        result : AllocationResult
            The verified result.
        received : float
            ``time.perf_counter()`` when the server took the request.
        v : int
            The request's protocol version: 1, every field, arrays as array maps; 2, the vectors as bin and
            the optional fields only if chosen.

        Returns
        -------
        bytes
        """
        if v == 1:
            reply: dict[str, Any] = {"v": 1, "id": request_id, "ok": True}
            reply.update(zip(RESULT_FIELDS, _RESULT_VALUES(result)))
        else:
            values = list(self._tick_values(result))
            for k in self._vectors:
                values[k] = _bin(values[k])
            reply = {"v": v, "id": request_id, "ok": True}
            reply.update(zip(self._tick_fields, values))
        reply["server_time"] = time.perf_counter() - received
        return self._pack(reply)


def _from_wire(value: Any) -> Any:
    """A reply's value as the result holds it (array maps as arrays, sequences as tuples)."""
    if isinstance(value, dict):
        if value.keys() == ARRAY_KEYS and isinstance(value["data"], bytes) and isinstance(value["shape"], list):
            return decode_array(value, "reply", len(value["shape"]), (math.inf,) * len(value["shape"]))
        return {key: _from_wire(item) for key, item in value.items()}
    if isinstance(value, list):
        return tuple(_from_wire(item) for item in value)
    return value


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
    if reply.get("v") == 2:
        # The fields as they come (numbers, text, nil), the vectors from their bytes, info (if sent) converted.
        values = {name: reply[name] for name in RESULT_FIELDS if name in reply}
        for name in VECTOR_FIELDS:
            value = values.get(name)
            if value is not None:
                if type(value) is not bytes or len(value) % 8:
                    raise ServiceEncodingError(f"{name}: {value_kind(value)} of {len(value)} bytes is no float64 "
                                               "vector")
                values[name] = np.frombuffer(value, dtype=FLOAT64_LE).astype(np.float64)   # writable, native
        if "info" in values:
            values["info"] = _from_wire(values["info"])
    else:
        values = {}
        for name in RESULT_FIELDS:
            if name in reply:
                value = reply[name]
                kind = type(value)
                # The types of nearly every field, taken as they are; the rest through the general conversion.
                values[name] = value if kind is float or kind is str or kind is int or value is None \
                    else _from_wire(value)
    values["status"] = _STATUSES[values.get("status", "")]
    return AllocationResult(**values)


_STATUSES = {status.value: status for status in Status}
