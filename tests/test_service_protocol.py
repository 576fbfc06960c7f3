"""The request decoder of ``taut serve`` without a server: total on any input, exact on valid input.

Hypothesis throws arbitrary bytes and arbitrary MessagePack values (dressed
as requests of every operation) at :meth:`Dispatcher.handle`; it must always
return one reply map with a documented code and never ``internal`` (that code
is reserved for bugs).  Valid problems must decode to bit-identical arrays.
"""

from __future__ import annotations

import re
import struct
import time
from pathlib import Path

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import ProblemSpec, problems, random_infeasible_problem, random_problem
from taut.allocation.allocator import Allocator, AllocatorConfig
from taut.allocation.result import Status
from taut.errors import UnsupportedProblemError
from taut.service.config import LimitsConfig
from taut.service.dispatch import Dispatcher
from taut.service.protocol import ERROR_CODES, OPERATIONS, PROTOCOL_VERSIONS, encode_array, pack, request, unpack
from taut.service.solve_reply import RESULT_FIELDS, result_from_reply
from taut.service.solve_request import SOLVE_FIELDS, SolveDecoder, packed_problem, problem_fields, solve_problem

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
    st.sampled_from([1, 1, 2, 2, 3, "1"]),
)


def _check_reply(payload: bytes) -> dict:
    reply = msgpack.unpackb(DISPATCHER.handle(payload), raw=False)
    assert reply["v"] in PROTOCOL_VERSIONS and isinstance(reply["ok"], bool)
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
    reply = unpack(dispatcher.handle(pack(request("solve", 2, 1, session=session, **problem_fields(problem)))), 1 << 20)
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
    assert set(_doc_table_keys("### `open`", "| request field |")) == {"settings", "n", "m", "reply",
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


def _ticks() -> list:
    """A session's sequence of 4x5 ticks (r = 1) taking every way through the server: the array door (no term,
    one term), the problem (two terms, per-cable weights and reference), an infeasible tick (the LP and the
    fallback), and a tick of another shape in between (the decoder's and the allocator's other arrays)."""
    specs = [ProblemSpec(m=4, r=1), ProblemSpec(m=4, r=1, n_terms=1), ProblemSpec(m=4, r=1, n_terms=2),
             ProblemSpec(m=4, r=1, weighted=True), ProblemSpec(m=4, r=1, n_terms=1, finite_max=False)]
    ticks = [random_problem(seed, specs[seed % len(specs)]) for seed in range(20)]
    ticks.insert(7, random_infeasible_problem(3, 4, 1))
    ticks.insert(12, random_problem(40, ProblemSpec(m=3, r=2, n_terms=1)))
    return ticks


def _solve_fields(problem, form: str) -> dict:
    """A problem's solve fields in one of the protocol's forms: the map fields, or (version 2) packed when it
    can be (a 2-norm tick with at most one term; else the map fields, as the client does)."""
    packed = packed_problem(problem) if form == "v2 packed" else None
    return problem_fields(problem) if packed is None else {"problem": packed}


@pytest.mark.parametrize("form", ["v1", "v2", "v2 packed"])
@pytest.mark.parametrize("backend", ["daqp", "closed-form", "qpsolvers:daqp"])
def test_a_session_answers_every_tick_exactly_as_an_in_process_allocator(backend, form):
    """Each reply, tick after tick of one session with a rate limit (so the previous tensions the session keeps
    shape every answer), equals the in-process ``Allocator.solve`` of the same settings on the same problems:
    status, tensions and multipliers bit for bit, every figure, message, back-end and info (the closed form
    refuses r = 2 in both); in each form of the protocol (version 2 with its optional fields asked for)."""
    dispatcher = Dispatcher(LIMITS)
    v = 1 if form == "v1" else 2
    chosen = {} if v == 1 else {"reply": ["multipliers", "info"]}
    opened = unpack(dispatcher.handle(pack(request("open", 1, v, settings={"backend": backend, "max_rate": 80.0},
                                                   **chosen))), 1 << 20)
    local = Allocator(backend, max_rate=80.0)
    seen = set()
    for k, problem in enumerate(_ticks()):
        reply = unpack(dispatcher.handle(pack(request("solve", k, v, session=opened["session"],
                                                      **_solve_fields(problem, form)))), 1 << 20)
        assert reply["v"] == v
        try:
            expected = local.solve(problem)
        except UnsupportedProblemError:
            assert reply["code"] == "unsupported-problem", reply
            continue
        assert reply["ok"], reply
        remote = result_from_reply(reply)
        assert remote.status is expected.status, (k, remote.message, expected.message)
        seen.add(remote.status)
        for name in ("tensions", "eq_multipliers", "bound_multipliers"):
            mine, theirs = getattr(remote, name), getattr(expected, name)
            assert (mine is None and theirs is None) or np.array_equal(mine, theirs), (k, name)
        for name in ("wrench_residual", "bound_violation", "margin", "objective", "backend", "message", "detail",
                     "iterations"):
            assert getattr(remote, name) == getattr(expected, name), (k, name)
        assert remote.info == {key: tuple(value) if isinstance(value, list) else value
                               for key, value in expected.info.items()}, k
    assert {Status.OPTIMAL, Status.RELAXED} <= seen, seen   # the door, the problem, and the fallback were taken


def test_a_tick_cannot_see_the_arrays_of_the_one_before():
    """The decoder refills the same arrays every tick: the problem it gives for a tick is that tick's, whatever
    came before (a shorter term list, absent fields back to their defaults)."""
    decoder = SolveDecoder(LIMITS)
    first = random_problem(1, ProblemSpec(m=4, r=1, n_terms=1, weighted=True))
    second = random_problem(2, ProblemSpec(m=4, r=1))
    decoder.decode(problem_fields(first))
    fields = problem_fields(second)
    del fields["weights"], fields["t_ref"], fields["terms"]
    decoded = decoder.decode(fields)
    assert decoded.door and decoded.term_a is None and decoded.weights is None and decoded.t_ref is None
    rebuilt = decoded.problem()
    for name in ("W", "w", "t_min", "t_max", "weights", "t_ref"):
        assert np.array_equal(getattr(rebuilt, name), getattr(second, name)), name
    assert len(rebuilt.terms) == 0


def test_a_control_tick_takes_the_array_door_and_anything_else_the_problem(monkeypatch):
    """A 2-norm tick with at most one term goes through ``Allocator.solve_arrays`` without an
    ``AllocationProblem``; two terms or another objective through ``Allocator.solve`` (the only doors)."""
    dispatcher = Dispatcher(LIMITS)
    session = unpack(dispatcher.handle(pack(request("open", 1, settings={"backend": "daqp"}))), 1 << 20)["session"]
    calls = []
    monkeypatch.setattr(Allocator, "solve", lambda self, problem: calls.append(problem) or 1 / 0)
    tick = random_problem(4, ProblemSpec(m=4, r=1, n_terms=1))
    reply = unpack(dispatcher.handle(pack(request("solve", 2, session=session, **problem_fields(tick)))), 1 << 20)
    assert reply["ok"] and reply["status"] == "optimal" and calls == [], reply
    two_terms = random_problem(4, ProblemSpec(m=4, r=1, n_terms=2))
    reply = unpack(dispatcher.handle(pack(request("solve", 3, session=session, **problem_fields(two_terms)))),
                   1 << 20)
    assert reply["code"] == "internal" and len(calls) == 1 and len(calls[0].terms) == 2, reply


@pytest.mark.parametrize("marked", [False, True])
def test_an_in_process_request_is_judged_by_the_cpu_time_it_took_not_the_wall_clock(monkeypatch, marked):
    """With a 5 ms deadline: a solve that waits 30 ms without computing (the machine's other processes had the
    core) is answered; one that computes for 30 ms is answered ``deadline`` and its session closed; whether the
    CPU clock is read as the request comes or (``marked``) by the server's loop after the reply before, with
    the thread blocked 30 ms in between as it is in its receive."""
    dispatcher = Dispatcher(LimitsConfig(deadline=0.005, time_limit=0.005, message_bytes=65536, n=16, m=8))

    def mark() -> None:
        if marked:
            dispatcher.cpu_mark = time.thread_time()
            time.sleep(0.03)

    session = unpack(dispatcher.handle(pack(request("open", 1, settings={"backend": "daqp"}))), 1 << 20)["session"]
    payload = pack(request("solve", 2, session=session, **problem_fields(random_problem(5, ProblemSpec(m=4, r=1)))))
    solve = Allocator.solve_arrays

    def waits(self, *args, **kwargs):
        time.sleep(0.03)
        return solve(self, *args, **kwargs)

    def computes(self, *args, **kwargs):
        end = time.thread_time() + 0.03
        while time.thread_time() < end:
            pass
        return solve(self, *args, **kwargs)

    monkeypatch.setattr(Allocator, "solve_arrays", waits)
    entry = dispatcher.sessions.get(session)
    entry.session._solve_arrays = entry.session.allocator.solve_arrays
    mark()
    reply = unpack(dispatcher.handle(payload), 1 << 20)
    assert reply["ok"] and reply["server_time"] > 0.03, reply
    monkeypatch.setattr(Allocator, "solve_arrays", computes)
    entry.session._solve_arrays = entry.session.allocator.solve_arrays
    mark()
    reply = unpack(dispatcher.handle(payload), 1 << 20)
    assert reply["code"] == "deadline" and "over the server's deadline of 0.005 s" in reply["message"], reply
    assert unpack(dispatcher.handle(payload), 1 << 20)["code"] == "unknown-session"


@pytest.mark.parametrize("shape", [[0, 6], [4, 0], [0, 0]])
def test_an_empty_w_is_refused_as_a_problem_not_a_failure_of_the_server(shape):
    """Arrays of no entries decode (there is nothing to copy) and the problem's checks refuse them."""
    message = request("solve", 2, session=SESSION, W={"shape": shape, "data": b""},
                      w={"shape": [shape[0]], "data": bytes(8 * shape[0])})
    reply = _check_reply(msgpack.packb(message, use_bin_type=True))
    assert reply["ok"] is False and reply["code"] == "bad-problem", reply


def _packed_session(v: int = 2, **fields) -> tuple[Dispatcher, str]:
    dispatcher = Dispatcher(LIMITS)
    reply = unpack(dispatcher.handle(pack(request("open", 1, v, settings={"backend": "daqp"}, **fields))), 1 << 20)
    assert reply["ok"], reply
    return dispatcher, reply["session"]


def _packed_reply(dispatcher: Dispatcher, session: str, data: bytes, v: int = 2, **fields) -> dict:
    return unpack(dispatcher.handle(pack(request("solve", 7, v, session=session, problem=data, **fields))), 1 << 20)


def test_a_packed_problem_is_its_header_and_little_endian_float64_values():
    """The packed bytes of a problem are the documented layout, written here with the standard library alone
    (struct), and the server solves them as the map fields: same tensions, bit for bit."""
    from taut import AllocationProblem, QuadraticTerm

    rng = np.random.default_rng(3)
    m, n = 4, 5
    W, w, a = rng.normal(size=(m, n)), rng.normal(size=m), rng.normal(size=n)
    t_max, weights = rng.uniform(50.0, 60.0, n), rng.uniform(1.0, 2.0, n)
    problem = AllocationProblem(W=W, w=w, t_min=10.0, t_max=t_max, weights=weights,
                                terms=[QuadraticTerm(a, 0.5, 3.0)])   # t_ref: the default, not sent
    expected = struct.pack("<HHBBBBB7x", m, n, 1, 2, 2, 0, 1) + struct.pack(
        f"<{m * n + m + 1 + n + n + n + 2}d", *W.ravel(), *w, 10.0, *t_max, *weights, *a, 0.5, 3.0)
    assert packed_problem(problem) == expected
    dispatcher, session = _packed_session()
    packed = _packed_reply(dispatcher, session, expected)
    other, other_session = _packed_session()
    mapped = unpack(other.handle(pack(request("solve", 7, session=other_session, **problem_fields(problem)))), 1 << 20)
    assert packed["ok"] and packed["tensions"] == mapped["tensions"] and packed["status"] == mapped["status"]
    assert set(packed) == set(mapped) and "eq_multipliers" not in packed and "info" not in packed   # none asked


def _header(m: int = 4, n: int = 5, codes: tuple = (1, 1, 0, 0), terms: int = 0, tail: bytes = bytes(7)) -> bytes:
    return struct.pack("<HHBBBBB", m, n, *codes, terms) + tail


@pytest.mark.parametrize(("data", "fields", "code", "names"), [
    (_header(codes=(3, 1, 0, 0)) + bytes(8 * 26), {}, "bad-field", "code of t_min must be 0, 1 or 2, got 3"),
    (_header(tail=b"\x01" + bytes(6)) + bytes(8 * 26), {}, "bad-field", "header bytes 9 to 15 must be zero"),
    (_header(terms=2) + bytes(8 * 26), {}, "bad-field", "at most one quadratic term"),
    (_header(m=9) + bytes(8 * 56), {}, "too-large", "m = 9 exceeds the server's limit of 8 (limits.m)"),
    (_header(n=17, m=4) + bytes(8 * 91), {}, "too-large", "n = 17 exceeds the server's limit of 16 (limits.n)"),
    (_header(m=0) + bytes(8 * 2), {}, "bad-problem", "m must be at least 1"),
    (_header() + bytes(8 * 25), {}, "bad-field", "its header needs 224 bytes, got 216"),
    (b"\x04\x00", {}, "bad-field", "must be bin of at least 16 bytes"),
    ("text", {}, "bad-field", "must be bin of at least 16 bytes (the header), got str"),
    (_header() + bytes(8 * 26), {"W": encode_array(np.eye(4, 5))}, "bad-field", "solve.W: not with problem"),
    (_header() + bytes(8 * 26), {"objective": "1-norm"}, "bad-field", "solve.objective: not with problem"),
    (_header() + bytes(8 * 26), {"extra": 1}, "bad-field", "solve.extra: unknown key"),
])
def test_a_bad_packed_problem_is_refused_naming_what_is_wrong(data, fields, code, names):
    """Every check of a packed problem's header and length, each refusal naming the field and the limit; the
    session then answers a good tick as if nothing had happened."""
    dispatcher, session = _packed_session()
    reply = _packed_reply(dispatcher, session, data, **fields)
    assert reply["ok"] is False and reply["code"] == code and names in reply["message"], reply
    assert "solve." in reply["message"]
    problem = random_problem(8, ProblemSpec(m=4, r=1))
    good = _packed_reply(dispatcher, session, packed_problem(problem))
    expected = Allocator("daqp").solve(problem)
    assert good["ok"] and np.array_equal(np.frombuffer(good["tensions"], "<f8"), expected.tensions)


def test_a_packed_problem_needs_version_2_and_the_sessions_sizes():
    """Version 1 has no packed problem; a session opened with n and m refuses a packed header of other sizes
    (checked once per header: the second tick of it is refused the same way)."""
    problem = random_problem(2, ProblemSpec(m=4, r=1))
    dispatcher, session = _packed_session(1)
    reply = _packed_reply(dispatcher, session, packed_problem(problem), v=1)
    assert reply["v"] == 1 and reply["code"] == "bad-field" and "needs protocol version 2" in reply["message"]
    sized = Dispatcher(LIMITS)
    opened = unpack(sized.handle(pack(request("open", 1, settings={"backend": "daqp"}, n=6, m=4))), 1 << 20)
    for _ in range(2):
        reply = _packed_reply(sized, opened["session"], packed_problem(problem))
        assert reply["code"] == "bad-problem" and "n = 5, but the session was opened with n = 6" in reply["message"]


@pytest.mark.parametrize("bad", ["nan", "inf", "bounds"])
def test_non_finite_or_disordered_packed_values_are_refused_never_passed_on(bad):
    """NaN or inf in the packed W, or t_min > t_max, is the problem's to refuse (``bad-problem`` with its
    message naming the argument): no reply carries a tension, and the next good tick is answered exactly."""
    problem = random_problem(4, ProblemSpec(m=4, r=1, n_terms=1))
    data = bytearray(packed_problem(problem))
    if bad == "bounds":
        struct.pack_into("<2d", data, 16 + 8 * (4 * 5 + 4), 100.0, 50.0)   # t_min = 100 > t_max = 50
    else:
        struct.pack_into("<d", data, 16 + 8 * 7, float(bad))              # W[1, 2]
    dispatcher, session = _packed_session(reply=["multipliers", "info"])
    reply = _packed_reply(dispatcher, session, bytes(data))
    assert reply["code"] == "bad-problem" and "tensions" not in reply, reply
    assert ("W" if bad != "bounds" else "t_min") in reply["message"], reply
    good = result_from_reply(_packed_reply(dispatcher, session, packed_problem(problem)))
    expected = Allocator("daqp").solve(problem)
    assert good.status is expected.status and np.array_equal(good.tensions, expected.tensions)
    assert np.array_equal(good.eq_multipliers, expected.eq_multipliers) and good.info == expected.info


@pytest.mark.parametrize(("chosen", "v"), [(["objective"], 2), ("info", 2), (["info"], 1)])
def test_an_open_asking_for_other_reply_fields_is_refused_naming_the_key(chosen, v):
    """``reply`` lists optional fields of version 2 only."""
    reply = unpack(Dispatcher(LIMITS).handle(pack(request("open", 1, v, settings={"backend": "daqp"},
                                                          reply=chosen))), 1 << 20)
    assert reply["code"] == "bad-field" and reply["message"].startswith("open.reply:"), reply
