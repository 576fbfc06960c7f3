"""The request decoder of ``taut serve`` without a server: total on any input, exact on valid input.

Hypothesis throws arbitrary bytes and arbitrary MessagePack values (dressed
as requests of every operation) at :meth:`Dispatcher.handle`; it must always
return one reply map with a documented code and never ``internal`` (that code
is reserved for bugs).  Valid problems must decode to bit-identical arrays.
"""

from __future__ import annotations

import re
import struct
from pathlib import Path

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import ProblemSpec, problems, random_problem
from taut.allocation.allocator import AllocatorConfig
from taut.service.config import LimitsConfig
from taut.service.dispatch import Dispatcher
from taut.service.protocol import ERROR_CODES, OPERATIONS, encode_array, pack, request, unpack
from taut.service.solve_reply import RESULT_FIELDS
from taut.service.solve_request import SOLVE_FIELDS, problem_fields, solve_problem

LIMITS = LimitsConfig(sessions=8, message_bytes=65536, n=16, m=8)


def _dispatcher_with_session() -> tuple[Dispatcher, str]:
    dispatcher = Dispatcher(LIMITS)
    reply = unpack(dispatcher.handle(pack(request("open", 1, settings={"backend": "closed-form"}))), 1 << 20)
    return dispatcher, reply["session"]


DISPATCHER, SESSION = _dispatcher_with_session()

scalars = st.one_of(st.none(), st.booleans(), st.integers(-2**63, 2**64 - 1), st.floats(), st.text(max_size=8),
                    st.binary(max_size=64))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)), max_leaves=12)
arrays = st.builds(lambda shape, data: {"shape": shape, "data": data},
                   st.lists(st.integers(-1, 20), max_size=3), st.binary(max_size=400))
field_values = st.one_of(values, arrays)
requests = st.builds(
    lambda op, fields, session, version: {"v": version, "op": op, "id": 5, **fields,
                                          **({"session": session} if session else {})},
    st.sampled_from(OPERATIONS + ("bogus",)),
    st.dictionaries(st.sampled_from(SOLVE_FIELDS + ("settings", "n", "m", "extra")), field_values, max_size=6),
    st.sampled_from([None, SESSION, "deadbeef"]),
    st.sampled_from([1, 1, 1, 2, "1"]),
)


def _check_reply(payload: bytes) -> dict:
    reply = msgpack.unpackb(DISPATCHER.handle(payload), raw=False)
    assert reply["v"] == 1 and isinstance(reply["ok"], bool)
    if not reply["ok"]:
        assert reply["code"] in ERROR_CODES and reply["code"] != "internal", reply
        assert reply["message"] and "\n" not in reply["message"]
    return reply


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_arbitrary_bytes_always_get_one_error_reply(payload):
    reply = _check_reply(payload)
    assert not reply["ok"] or isinstance(msgpack.unpackb(payload, raw=False), dict)


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(requests)
def test_arbitrary_requests_get_a_documented_reply_never_internal(message):
    if message.get("op") == "close" and message.get("session") == SESSION:
        message["session"] = "deadbeef"  # keep the session the other examples solve on
    _check_reply(msgpack.packb(message, use_bin_type=True))


@settings(max_examples=200, deadline=None)
@given(requests, st.integers(0, 200))
def test_truncated_requests_are_bad_messages(message, cut):
    if message.get("op") == "close" and message.get("session") == SESSION:
        message["session"] = "deadbeef"
    payload = msgpack.packb(message, use_bin_type=True)
    truncated = payload[:min(cut, len(payload) - 1)]
    reply = _check_reply(truncated)
    assert reply["ok"] is False


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problems(m=st.integers(1, 6), r=st.integers(0, 3)))
def test_valid_problems_decode_to_bit_identical_arrays(problem):
    decoded = solve_problem(unpack(pack(request("solve", 1, session=SESSION, **problem_fields(problem))), 1 << 20),
                            LIMITS)
    for name in ("W", "w", "t_min", "t_max", "weights", "t_ref"):
        assert np.array_equal(getattr(decoded, name), getattr(problem, name)), name
    assert len(decoded.terms) == len(problem.terms)
    for mine, theirs in zip(decoded.terms, problem.terms):
        assert np.array_equal(mine.a, theirs.a) and mine.b == theirs.b and mine.rho == theirs.rho


@settings(deadline=None)  # a loaded machine must not fail a property on time
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=24))
def test_array_bytes_are_little_endian_float64_row_major(values):
    array = np.array(values, dtype=float).reshape(1, -1)
    encoded = encode_array(array)
    assert encoded["shape"] == [1, len(values)]
    assert encoded["data"] == struct.pack(f"<{len(values)}d", *values)  # the standard library's own encoder


def test_decoded_problem_is_solved_exactly_as_the_original():
    """The dispatcher's answer equals a local Allocator's on the same problem (closed form, r = 1)."""
    from taut import Allocator

    problem = random_problem(11, ProblemSpec(m=4, r=1, n_terms=1))
    dispatcher, session = _dispatcher_with_session()
    reply = unpack(dispatcher.handle(pack(request("solve", 2, session=session, **problem_fields(problem)))), 1 << 20)
    expected = Allocator("closed-form").solve(problem)
    assert reply["ok"], reply
    assert reply["status"] == expected.status.value
    tensions = np.frombuffer(reply["tensions"]["data"], dtype="<f8")
    np.testing.assert_array_equal(tensions, expected.tensions)


def _doc_table_keys(section: str, header: str) -> list[str]:
    """The backticked names in the first column of the table starting ``header`` under ``section``."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "service.md").read_text()
    start = text.index(header, text.index(section))
    keys = []
    for line in text[start:].splitlines()[2:]:
        if not line.startswith("|"):
            break
        keys.extend(re.findall(r"`([^`]+)`", line.split("|")[1]))
    return keys


def test_docs_list_every_error_code_result_field_and_allocator_setting():
    """docs/service.md must be enough to write a client: its tables follow the code as it grows."""
    assert _doc_table_keys("## Error codes", "| code |") == list(ERROR_CODES)
    assert sorted(_doc_table_keys("### `solve`", "| reply field |")) == sorted((*RESULT_FIELDS, "server_time"))
    assert sorted(_doc_table_keys("### `solve`", "| request field |")) == sorted(SOLVE_FIELDS)
    assert set(_doc_table_keys("### `open`", "| request field |")) == {"settings", "n", "m",
                                                                       *AllocatorConfig.model_fields}


def test_docs_give_taut_policy_as_it_is():
    """The policy table of docs/service.md is taut's policy, row by row (back-end, isolation, deadline, options)."""
    from taut.service.policy import taut_policy

    text = (Path(__file__).resolve().parents[1] / "docs" / "service.md").read_text()
    start = text.index("| back-end | sessions run | deadline, s | options a client may set |")
    rows = [line for line in text[start:].splitlines()[2:] if line.startswith("|")]
    rows = rows[:next((k for k, line in enumerate(rows) if not line.startswith("| `")), len(rows))]
    expected = []
    for name, entry in taut_policy().backends.items():
        options = "; ".join(f"`{key}` {rule.describe()}" for key, rule in entry.options.items()) or "none"
        deadline = "`limits.deadline`" if entry.deadline is None else f"{entry.deadline:g}"
        if entry.time_limit is not None:
            deadline += f" (time_limit ≤ {entry.time_limit:g})"
        expected.append(f"| `{name}` | {entry.isolation} | {deadline} | {options} |")
    assert rows == expected
