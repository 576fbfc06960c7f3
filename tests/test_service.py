"""``taut serve`` against a live server in a subprocess: equivalence with the in-process Allocator, attacks, faults.

Every server binds ipc in a temporary folder or 127.0.0.1 with a free port,
stops by itself after its lifetime (taut.service.process.ServerProcess), and must exit 0 on SIGTERM.
After each attack the server must still answer a valid request with the
in-process Allocator's tensions.
"""

from __future__ import annotations

import math
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import msgpack
import numpy as np
import pytest
import zmq

from service_server import crane_ticks
from taut import AllocationProblem, Allocator, RequestRefused, ServiceError, ServiceUnavailable, Status
from taut.cli import main
from taut.errors import ConfigError, ProblemTypeError
from taut.service import Client, RemoteSession
from taut.service.process import ServerProcess
from taut.service.protocol import PROTOCOL_VERSION, encode_array, pack, request
from taut.service.solve_request import problem_fields

pytestmark = pytest.mark.integration

TICKS = crane_ticks()
FEASIBLE = [p for p in TICKS[5:]]  # ticks 122 on: every one feasible (docstring of crane_ticks)
REPLY_S = 10.0  # generous per-request timeout: the machine is shared, a hang still ends the test


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """One server for the tests that do not need their own limits."""
    folder = tmp_path_factory.mktemp("serve")
    # Deadlines and time limits far above any solve here (the machine is shared): these tests compare answers
    # with an in-process Allocator of the default time_limit; test_service_limits.py tests the deadlines.
    process = ServerProcess(folder, f"ipc://{folder / 'taut.ipc'}",
                            "[limits]\nsessions = 64\nclient_sessions = 64\nmessage_bytes = 65536\nn = 64\nm = 12\n"
                            "deadline = 5.0\ntime_limit = 1.0\n").start()
    yield process
    assert process.stop() == 0, process.log()
    assert "stopped" in process.log()


@pytest.fixture
def client(server):
    with Client(server.endpoint, timeout=REPLY_S) as connection:
        yield connection


def raw_exchange(endpoint: str, frames: list[bytes] | bytes, timeout: float = REPLY_S) -> dict | None:
    """Send raw frames from a fresh DEALER socket; the decoded reply, or None if none came in time."""
    socket = zmq.Context.instance().socket(zmq.DEALER)
    socket.setsockopt(zmq.LINGER, 0)
    socket.connect(endpoint)
    try:
        socket.send_multipart([frames] if isinstance(frames, bytes) else frames)
        if not socket.poll(round(timeout * 1000)):
            return None
        return msgpack.unpackb(socket.recv(), raw=False)
    finally:
        socket.close()


def assert_still_serves(endpoint: str) -> None:
    """A fresh client gets the in-process Allocator's answer on a recorded tick (after an attack)."""
    problem = FEASIBLE[7]
    with Client(endpoint, timeout=REPLY_S) as fresh:
        with fresh.open_session(backend="qpsolvers:daqp") as session:
            remote = session.solve(problem)
    local = Allocator("qpsolvers:daqp").solve(problem)
    assert remote.status is local.status is Status.OPTIMAL
    np.testing.assert_allclose(remote.tensions, local.tensions, rtol=1e-12, atol=1e-9)
    assert np.max(np.abs(problem.W @ remote.tensions - problem.w)) <= 1e-6 * np.max(np.abs(problem.w))


def solve_message(session: str, problem: AllocationProblem, **changes) -> dict:
    return request("solve", 7, session=session, **{**problem_fields(problem), **changes})


@pytest.mark.parametrize("settings", [
    {"backend": "qpsolvers:daqp", "max_rate": 300.0},
    {"backend": "daqp"},
    {"backend": "osqp", "max_rate": 300.0},
    {"backend": "clarabel"},
    {"backend": "closed-form", "fallback": "none"},
    {"backend": "interval", "options": {"rule": "min-norm"}},
], ids=lambda s: s["backend"])
def test_session_answers_as_the_in_process_allocator_along_the_recorded_ticks(client, settings):
    """Same status, tensions equal to round-off, same residual and m interval, tick by tick with state.

    The rate limit and the persistent OSQP workspace carry state from tick to
    tick, so equality along the sequence also shows that the session is one
    Allocator kept between requests.
    """
    local = Allocator.from_config(settings)
    with client.open_session(n=6, m=5, **settings) as session:
        assert session.backend == local.backend_name
        for tick, problem in enumerate(TICKS):
            sent = time.perf_counter()
            remote = session.solve(problem)
            round_trip = time.perf_counter() - sent
            expected = local.solve(problem)
            # The back-end call lies within the server's part, which lies within the round trip.
            assert remote.solve_time <= session.server_time <= round_trip, tick
            assert remote.status is expected.status, (tick, remote.message, expected.message)
            scale = max(1.0, float(np.max(np.abs(expected.tensions))))
            np.testing.assert_allclose(remote.tensions, expected.tensions, rtol=0, atol=1e-12 * scale,
                                       err_msg=str(tick))
            assert remote.backend == expected.backend and remote.message == expected.message
            assert remote.detail == expected.detail and remote.iterations == expected.iterations
            assert remote.wrench_residual == pytest.approx(expected.wrench_residual, rel=1e-9, abs=1e-9)
            assert remote.objective == pytest.approx(expected.objective, rel=1e-12)
            assert remote.info.get("m_interval") == pytest.approx(expected.info.get("m_interval"))
            if expected.status is Status.OPTIMAL:
                residual = np.max(np.abs(problem.W @ remote.tensions - problem.w))
                assert residual <= 1e-6 * max(1.0, float(np.max(np.abs(problem.w)))), tick
                assert np.all(remote.tensions >= problem.t_min - 1e-9 * scale)
            assert remote.solve_time > 0.0


def test_a_reply_that_comes_after_its_timeout_is_not_taken_for_the_next_one(client):
    """A cvxpy session's first solve compiles its problem (far more than 5 ms): the client gives up, and
    the late solve reply, which then waits in its socket, must not be returned for the following info."""
    # The server's largest time_limit (1 s here): under load the compile must not turn the first tick into
    # 'failed' on one side only.
    # The compile takes about 10 ms; a client descheduled for longer between its send and its poll finds the
    # reply already there, so a fresh session (a fresh compile) is tried until one reply comes late.
    for _ in range(5):
        client.timeout = REPLY_S
        session = client.open_session(backend="cvxpy", time_limit=1.0)
        client.timeout = 0.002
        try:
            session.solve(FEASIBLE[3])
        except ServiceUnavailable as error:
            assert "no reply to solve within 0.002 s" in str(error)
            break
        client.timeout = REPLY_S
        session.close()
    else:
        pytest.fail("five first solves of cvxpy sessions each replied within 2 ms")
    local = Allocator("cvxpy", time_limit=1.0)
    client.timeout = REPLY_S
    time.sleep(0.5)
    info = client.info()
    assert info["protocol"] == PROTOCOL_VERSION and "tensions" not in info
    local.solve(FEASIBLE[3])  # the server did solve the first request: the session's history has it
    remote, expected = session.solve(FEASIBLE[4]), local.solve(FEASIBLE[4])
    assert remote.status is expected.status is Status.OPTIMAL
    np.testing.assert_allclose(remote.tensions, expected.tensions, rtol=1e-9, atol=1e-6)
    problem = FEASIBLE[4]  # the reply is this tick's, not the late one of the tick before
    assert np.max(np.abs(problem.W @ remote.tensions - problem.w)) <= 1e-6 * np.max(np.abs(problem.w))
    session.close()


def test_reset_forgets_the_rate_limit_history(client):
    """With max_rate 1 N a second tick cannot reach its optimum (relaxed/inaccurate); after reset it does."""
    first, second = FEASIBLE[0], FEASIBLE[10]
    with client.open_session(backend="qpsolvers:daqp", max_rate=1.0) as session:
        session.solve(first)
        limited = session.solve(second)
        session.reset()
        fresh = session.solve(second)
    reference = Allocator("qpsolvers:daqp").solve(second)
    assert np.max(np.abs(limited.tensions - reference.tensions)) > 10.0
    assert fresh.status is Status.OPTIMAL
    np.testing.assert_allclose(fresh.tensions, reference.tensions, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("frames", [
    b"", b"\xc1", b"\x93\x01\x02", b"\x85\xa1v\x01", b"\xde\xff\xff", bytes(range(256)) * 4,
    pack(request("info", 1))[:-3], msgpack.packb([1, "solve"]), msgpack.packb({1: 2}), msgpack.packb("info"),
    [pack(request("info", 1)), b"second payload frame"],
], ids=["empty", "reserved-byte", "list", "truncated-map", "map32-header-only", "garbage", "truncated-info",
        "array", "int-keys", "text", "two-frames"])
def test_garbage_and_truncated_bytes_get_bad_message(server, frames):
    reply = raw_exchange(server.endpoint, frames)
    assert reply is not None and reply["ok"] is False and reply["code"] == "bad-message", reply
    assert "\n" not in reply["message"]
    assert_still_serves(server.endpoint)


@pytest.fixture
def session_id(client):
    session = client.open_session(backend="qpsolvers:daqp")
    yield session.id
    session.close()


WRONG_TYPES = [
    ({"v": "1"}, "bad-version", "v"),
    ({"v": None}, "bad-version", "v"),
    ({"v": 1.0}, "bad-version", "v"),
    ({"v": True}, "bad-version", "v"),
    ({"op": 5}, "unknown-op", "op"),
    ({"op": "shutdown"}, "unknown-op", "op"),
    ({"id": [1]}, "bad-field", "id"),
    ({"session": 12}, "bad-field", "solve.session"),
    ({"W": "matrix"}, "bad-field", "solve.W"),
    ({"W": {"shape": ["5", 6], "data": b""}}, "bad-field", "solve.W.shape"),
    ({"W": {"shape": [5, 6], "data": "text"}}, "bad-field", "solve.W.data"),
    ({"W": {"shape": [5, 6], "data": b"\0" * 240, "dtype": "<f4"}}, "bad-field", "solve.W"),
    ({"w": [1.0, 2.0, 3.0, 4.0, 5.0]}, "bad-field", "solve.w"),
    ({"t_min": "50"}, "bad-field", "solve.t_min"),
    ({"t_max": True}, "bad-field", "solve.t_max"),
    ({"terms": {"a": 1}}, "bad-field", "solve.terms"),
    ({"terms": [{"a": encode_array(np.ones(6)), "b": 1.0}]}, "bad-field", "solve.terms[0]"),
    ({"terms": [{"a": encode_array(np.ones(6)), "b": "x", "rho": 1.0}]}, "bad-field", "solve.terms[0].b"),
    ({"tmin": 5.0}, "bad-field", "solve.tmin"),
]


@pytest.mark.parametrize("change, code, field", WRONG_TYPES, ids=[f"{c[2]}-{i}" for i, c in enumerate(WRONG_TYPES)])
def test_valid_msgpack_of_wrong_types_is_refused_naming_the_field(server, session_id, change, code, field):
    reply = raw_exchange(server.endpoint, pack({**solve_message(session_id, FEASIBLE[0]), **change}))
    assert reply["ok"] is False and reply["code"] == code, reply
    assert reply["message"].startswith(f"{field}:") or f"{field}:" in reply["message"], reply["message"]
    assert_still_serves(server.endpoint)


@pytest.mark.parametrize("message, code, field", [
    ({"settings": [1, 2]}, "bad-field", "open.settings"),
    ({"settings": {"max_rate": -1.0}}, "bad-settings", "open.settings.max_rate"),
    ({"settings": {"backend": "qpsolvers:nosuch"}}, "bad-settings", "open.settings.backend"),
    ({"settings": {"backend": "osqp", "options": {"eps_abs": "tight"}}}, "bad-settings",
     "open.settings.options.eps_abs"),
    ({"settings": {"max_rat": 5.0}}, "bad-settings", "open.settings.max_rat"),
    ({"n": -6}, "bad-field", "open.n"),
    ({"n": 4, "m": 5}, "bad-field", "open.n"),
    ({"n": 65}, "too-large", "open.n"),
    ({"session": "abc"}, "bad-field", "open.session"),
])
def test_open_refuses_bad_settings_naming_the_key(server, message, code, field):
    reply = raw_exchange(server.endpoint, pack(request("open", 3, **message)))
    assert reply["ok"] is False and reply["code"] == code and reply["id"] == 3, reply
    assert f"{field}:" in reply["message"], reply["message"]
    assert_still_serves(server.endpoint)


@pytest.mark.parametrize("message, expected", [
    (request("open", 3, settings={"max_rat": 5.0}), "open.settings.max_rat: unknown key, did you mean 'max_rate'?"),
    (request("open", 3, settings={"backend": "qpsolvers:daqpp"}), "did you mean 'qpsolvers:daqp'?"),
    (request("open", 3, settings={"backend": "osqpp"}), "unknown back-end 'osqpp', did you mean 'osqp'?"),
    (request("open", 3, setings={}), "open.setings: unknown key, did you mean 'settings'?"),
])
def test_a_refused_request_names_the_key_or_back_end_the_client_meant(server, message, expected):
    """Before: the unknown key or name alone, without the one closest to it."""
    reply = raw_exchange(server.endpoint, pack(message))
    assert reply["ok"] is False and expected in reply["message"], reply
    assert_still_serves(server.endpoint)


@pytest.mark.parametrize("field, value, needle", [
    ("W", np.full((5, 6), np.nan), "W contains NaN"),
    ("W", np.where(np.eye(5, 6) > 0, np.inf, 1.0), "W contains NaN or inf"),
    ("w", np.array([1.0, np.inf, 0.0, 0.0, 0.0]), "w contains NaN or inf"),
    ("t_min", np.full(6, np.nan), "t_min contains NaN"),
    ("t_min", math.nan, "t_min contains NaN"),
    ("t_max", -math.inf, "t_max must be > -inf"),
    ("weights", np.zeros(6), "weights must be finite and > 0"),
    ("t_ref", np.full(6, np.inf), "t_ref must be finite"),
])
def test_nan_and_inf_arrays_are_refused_and_never_solved(server, session_id, field, value, needle):
    encoded = encode_array(value) if isinstance(value, np.ndarray) else value
    reply = raw_exchange(server.endpoint, pack(solve_message(session_id, FEASIBLE[0], **{field: encoded})))
    assert reply["ok"] is False and reply["code"] == "bad-problem", reply
    assert needle in reply["message"]
    assert_still_serves(server.endpoint)


def test_nan_in_a_term_is_refused_naming_the_term(server, session_id):
    term = {"a": encode_array(np.full(6, np.nan)), "b": 1.0, "rho": 1.0}
    reply = raw_exchange(server.endpoint, pack(solve_message(session_id, FEASIBLE[0], terms=[term])))
    assert reply["code"] == "bad-problem" and "solve.terms[0]:" in reply["message"], reply


@pytest.mark.parametrize("change, code, needle", [
    ({"W": {"shape": [5, 6], "data": b"\0" * 232}}, "bad-field", "solve.W: shape [5, 6] needs 240 bytes"),
    ({"W": {"shape": [5, 6, 1], "data": b"\0" * 240}}, "bad-field", "solve.W.shape"),
    ({"w": encode_array(np.ones(4))}, "bad-problem", "w must have shape (5,)"),
    ({"t_min": encode_array(np.ones(5))}, "bad-problem", "t_min must be a scalar or have shape (6,)"),
    ({"terms": [{"a": encode_array(np.ones(7)), "b": 0.0, "rho": 1.0}]}, "bad-problem",
     "terms[0].a must have shape (6,)"),
    ({"W": encode_array(np.ones((5, 6)))}, "bad-problem", "W is rank deficient"),
    ({"W": encode_array(np.ones((6, 5)))}, "bad-problem", "W has more rows than cables"),
    ({"W": encode_array(np.ones((5, 65))), "w": encode_array(np.ones(5))}, "too-large", "solve.W.shape[1] = 65"),
])
def test_shapes_that_disagree_are_refused(server, session_id, change, code, needle):
    reply = raw_exchange(server.endpoint, pack(solve_message(session_id, FEASIBLE[0], **change)))
    assert reply["ok"] is False and reply["code"] == code and needle in reply["message"], reply
    assert_still_serves(server.endpoint)


def test_back_end_that_cannot_solve_the_redundancy_is_refused_at_open_or_solve(client):
    with pytest.raises(RequestRefused) as at_open:
        client.open_session(backend="closed-form", n=7, m=5)
    assert at_open.value.code == "unsupported-problem" and "open.n:" in at_open.value.message
    planar = AllocationProblem(W=[[1.0, -1.0, 0.6, -0.6], [0.8, 0.8, 0.8, 0.8]], w=[10.0, 981.0], t_min=10.0)
    with client.open_session(backend="closed-form") as session:
        with pytest.raises(RequestRefused) as at_solve:
            session.solve(planar)  # r = 2
        assert at_solve.value.code == "unsupported-problem" and "r = 2" in at_solve.value.message
        assert session.solve(FEASIBLE[0]).status is Status.OPTIMAL  # r = 1 in the same session


def test_a_session_solves_the_objective_its_problem_carries_and_refuses_one_it_does_not(client):
    margin = AllocationProblem(W=[[1.0, -1.0, 0.6, -0.6], [0.8, 0.8, 0.8, 0.8]], w=[10.0, 981.0], t_min=10.0,
                               t_max=900.0, objective="max-margin")
    assert "objective" not in problem_fields(FEASIBLE[0])     # a 2-norm request is what it always was
    with client.open_session(backend="linprog") as session:
        remote = session.solve(margin)
    local = Allocator("linprog").solve(margin)
    assert remote.status is Status.OPTIMAL and np.array_equal(remote.tensions, local.tensions)
    assert remote.objective == pytest.approx(local.objective) and remote.objective > 0.0
    with client.open_session(backend="daqp") as session:
        with pytest.raises(RequestRefused) as refused:
            session.solve(margin)
        assert refused.value.code == "unsupported-problem" and "objective 'max-margin'" in refused.value.message
        assert session.solve(FEASIBLE[0]).status is Status.OPTIMAL


def test_problem_of_another_size_than_declared_at_open_is_refused(client):
    small = AllocationProblem(W=[[1.0, -1.0, 0.5], [1.0, 1.0, 1.0]], w=[0.0, 30.0], t_min=1.0)
    with client.open_session(backend="qpsolvers:daqp", n=6, m=5) as session:
        with pytest.raises(RequestRefused) as refused:
            session.solve(small)
        assert refused.value.code == "bad-problem" and "opened with n = 6" in refused.value.message
        assert session.solve(FEASIBLE[0]).status is Status.OPTIMAL


def test_oversized_messages_get_too_large_or_are_cut_off_and_the_server_goes_on(server, session_id):
    padding = {"W": encode_array(np.ones((5, 6))),
               "terms": [{"a": encode_array(np.ones(60)), "b": 0.0, "rho": 1.0}] * 200}
    big = pack(solve_message(session_id, FEASIBLE[0], **padding))
    assert 65536 < len(big) < 16 * 65536
    reply = raw_exchange(server.endpoint, big)
    assert reply["ok"] is False and reply["code"] == "too-large" and reply["id"] is None
    assert f"message of {len(big)} bytes" in reply["message"]
    # Beyond 16x the limit ZeroMQ drops the connection before the server reads a byte: no reply at all.
    assert raw_exchange(server.endpoint, b"\0" * (16 * 65536 + 1), timeout=1.0) is None
    assert_still_serves(server.endpoint)


def test_unknown_and_closed_sessions_are_refused(client):
    session = client.open_session(backend="qpsolvers:daqp")
    session_id = session.id
    session.close()
    with pytest.raises(RequestRefused) as closed:
        client.request("solve", session=session_id, **problem_fields(FEASIBLE[0]))
    assert closed.value.code == "unknown-session" and "closed by its client" in closed.value.message
    for op in ("solve", "reset", "close"):
        fields = problem_fields(FEASIBLE[0]) if op == "solve" else {}
        with pytest.raises(RequestRefused) as unknown:
            client.request(op, session="0123456789abcdef", **fields)
        assert unknown.value.code == "unknown-session" and "0123456789abcdef" in unknown.value.message
    assert_still_serves(client.endpoint)


def test_req_socket_clients_are_answered_with_their_envelope(server):
    """A REQ socket (e.g. MATLAB's) adds an empty delimiter frame; the reply must come back through it."""
    socket = zmq.Context.instance().socket(zmq.REQ)
    socket.setsockopt(zmq.LINGER, 0)
    socket.connect(server.endpoint)
    try:
        socket.send(pack(request("info", "req-1")))
        assert socket.poll(round(REPLY_S * 1000))
        reply = msgpack.unpackb(socket.recv(), raw=False)
    finally:
        socket.close()
    assert reply["ok"] is True and reply["id"] == "req-1" and reply["protocol"] == PROTOCOL_VERSION
    assert "qpsolvers:daqp" in reply["backends"] and reply["limits"]["sessions"] == 64


def test_a_client_killed_mid_request_affects_no_other_session(server, client):
    """A child opens a session, fires 200 solves without reading and is SIGKILLed; others are unaffected."""
    survivor = client.open_session(backend="osqp", max_rate=300.0)
    local = Allocator.from_config({"backend": "osqp", "max_rate": 300.0})
    for problem in FEASIBLE[:5]:
        np.testing.assert_allclose(survivor.solve(problem).tensions, local.solve(problem).tensions, atol=1e-9)
    child = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from service_server import crane_ticks
        from taut.service import Client
        from taut.service.protocol import pack, request
        from taut.service.solve_request import problem_fields
        client = Client({server.endpoint!r}, timeout=10)
        session = client.open_session(backend="osqp")
        socket = client._socket
        ticks = crane_ticks()
        for k in range(200):
            fields = problem_fields(ticks[5 + k % 40])
            socket.send(pack(request("solve", 10_000 + k, session=session.id, **fields)))
        print("sent", flush=True)
        time.sleep(60)
    """)
    process = subprocess.Popen([sys.executable, "-c", child], stdout=subprocess.PIPE)
    try:
        assert process.stdout.readline().strip() == b"sent"
    finally:
        process.kill()
        process.wait(10)
    for problem in FEASIBLE[5:15]:
        remote, expected = survivor.solve(problem), local.solve(problem)
        assert remote.status is expected.status
        np.testing.assert_allclose(remote.tensions, expected.tensions, atol=1e-9)
    survivor.close()
    assert_still_serves(server.endpoint)


def test_two_clients_hammering_their_own_sessions_get_only_their_own_answers(server):
    """Two threads, two sessions with different problems and rate limits; every reply is its own request's.

    Client B asks for 1.3 times client A's wrenches, so a reply crossed over
    would fail W T = w; both sequences must also equal their own in-process
    Allocator tick by tick (the rate limit makes each answer depend on that
    session's own history).
    """
    rounds = 150
    failures: list[str] = []

    def hammer(factor: float, max_rate: float) -> None:
        problems = [AllocationProblem(W=p.W, w=factor * p.w, t_min=p.t_min, t_max=p.t_max, terms=p.terms)
                    for p in FEASIBLE]
        local = Allocator("qpsolvers:daqp", max_rate=max_rate)
        with Client(server.endpoint, timeout=REPLY_S) as own, own.open_session(backend="qpsolvers:daqp",
                                                                               max_rate=max_rate) as session:
            for k in range(rounds):
                problem = problems[k % len(problems)]
                remote, expected = session.solve(problem), local.solve(problem)
                if remote.status is Status.OPTIMAL and np.max(np.abs(problem.W @ remote.tensions - problem.w)) > \
                        1e-6 * np.max(np.abs(problem.w)):
                    failures.append(f"factor {factor} tick {k}: W T != w")
                if remote.status is not expected.status or not np.allclose(remote.tensions, expected.tensions,
                                                                           rtol=1e-12, atol=1e-9):
                    failures.append(f"factor {factor} tick {k}: differs from its in-process allocator")

    threads = [threading.Thread(target=hammer, args=args) for args in ((1.0, 400.0), (1.3, 250.0))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(120)
    assert not any(thread.is_alive() for thread in threads)
    assert not failures, failures[:5]


def test_thousand_sessions_opened_at_once_respect_the_limit(tmp_path):
    """1000 pipelined open requests: exactly `sessions` succeed, the rest get session-limit; closing frees slots."""
    limit = 256
    process = ServerProcess(tmp_path, "tcp://127.0.0.1:*",
                            f"[limits]\nsessions = {limit}\nclient_sessions = 1000\n").start()
    assert process.endpoint.startswith("tcp://127.0.0.1:")  # the endpoint as bound, plain IPv4
    try:
        socket = zmq.Context.instance().socket(zmq.DEALER)
        socket.setsockopt(zmq.LINGER, 0)
        socket.connect(process.endpoint)
        for k in range(1000):
            socket.send(pack(request("open", k, settings={"backend": "closed-form"})))
        replies = []
        deadline = time.monotonic() + 60.0
        while len(replies) < 1000 and time.monotonic() < deadline:
            if socket.poll(1000):
                replies.append(msgpack.unpackb(socket.recv(), raw=False))
        socket.close()
        assert len(replies) == 1000
        assert sorted(r["id"] for r in replies) == list(range(1000))
        opened = [r["session"] for r in replies if r["ok"]]
        refused = [r for r in replies if not r["ok"]]
        assert len(opened) == limit and len(set(opened)) == limit
        assert {r["code"] for r in refused} == {"session-limit"} and len(refused) == 1000 - limit
        with Client(process.endpoint, timeout=REPLY_S) as client:
            assert client.info()["sessions"] == limit
            with pytest.raises(RequestRefused, match="session-limit"):
                client.open_session(backend="qpsolvers:daqp")
            for session in opened[:10]:
                client.request("close", session=session)
        assert_still_serves(process.endpoint)
    finally:
        assert process.stop() == 0
    assert process.log().count("opened (backend closed-form") == limit


def test_idle_sessions_expire_and_say_so(tmp_path):
    endpoint = f"ipc://{tmp_path / 'expiry.ipc'}"
    process = ServerProcess(tmp_path, endpoint, "[limits]\nidle_expiry = 0.5\n").start()
    try:
        with Client(endpoint, timeout=REPLY_S) as client:
            session = client.open_session(backend="qpsolvers:daqp")
            assert session.solve(FEASIBLE[0]).status is Status.OPTIMAL
            deadline = time.monotonic() + 20.0
            while client.info()["sessions"] and time.monotonic() < deadline:
                time.sleep(0.2)
            with pytest.raises(RequestRefused) as expired:
                session.solve(FEASIBLE[0])
            assert expired.value.code == "unknown-session" and "expired after 0.5 s idle" in expired.value.message
            session.reopen()
            assert session.solve(FEASIBLE[0]).status is Status.OPTIMAL
    finally:
        assert process.stop() == 0
    assert "expired after 0.5 s idle" in process.log()


def test_killed_and_restarted_server_is_reported_and_the_client_reconnects_on_request(tmp_path):
    endpoint = f"ipc://{tmp_path / 'restart.ipc'}"
    process = ServerProcess(tmp_path, endpoint).start()
    client = Client(endpoint, timeout=0.5)
    try:
        session = client.open_session(backend="osqp", max_rate=300.0)
        session.solve(FEASIBLE[0])
        process.kill()  # SIGKILL: no goodbye, sessions lost
        started = time.monotonic()
        with pytest.raises(ServiceUnavailable, match="restart.ipc"):
            session.solve(FEASIBLE[1])
        assert time.monotonic() - started < 5.0
        process = ServerProcess(tmp_path, endpoint).start()
        client.reconnect()
        with pytest.raises(RequestRefused) as lost:
            session.solve(FEASIBLE[1])
        assert lost.value.code == "unknown-session"
        session.reopen()
        expected = Allocator.from_config({"backend": "osqp", "max_rate": 300.0}).solve(FEASIBLE[1])
        remote = session.solve(FEASIBLE[1])
        assert remote.status is expected.status is Status.OPTIMAL
        np.testing.assert_allclose(remote.tensions, expected.tensions, atol=1e-9)
    finally:
        client.close()
        assert process.stop() == 0


def test_sigterm_mid_stream_delivers_every_reply_it_computed_closes_sessions_and_exits_zero(tmp_path):
    """500 pipelined solves, SIGTERM right after sending them: the server stops after the request in
    hand, and every solve it performed (its log line counts them) has its reply delivered, in order."""
    process = ServerProcess(tmp_path, "tcp://127.0.0.1:*").start()
    with Client(process.endpoint, timeout=REPLY_S) as client:
        session = client.open_session(backend="qpsolvers:daqp")
        other = client.open_session(backend="daqp")
    socket = zmq.Context.instance().socket(zmq.DEALER)
    socket.setsockopt(zmq.LINGER, 0)
    socket.connect(process.endpoint)
    fields = [problem_fields(FEASIBLE[k % len(FEASIBLE)]) for k in range(500)]
    for k in range(500):
        socket.send(pack(request("solve", k, session=session.id, **fields[k])))
    process.process.send_signal(signal.SIGTERM)
    replies = []
    while len(replies) < 500 and socket.poll(3000):
        replies.append(msgpack.unpackb(socket.recv(), raw=False))
    socket.close()
    assert process.stop() == 0
    log = process.log()
    solved = int(re.search(rf"session {session.id[:8]} closed at shutdown after (\d+) solves", log).group(1))
    assert solved >= 1 and len(replies) == solved, (solved, len(replies))
    assert [reply["id"] for reply in replies] == list(range(solved))
    assert all(reply["ok"] and reply["status"] == "optimal" for reply in replies)
    assert f"session {other.id[:8]} closed at shutdown after 0 solves" in log
    assert "stopping (SIGTERM)" in log and log.rstrip().endswith("stopped")


def test_session_events_are_logged_one_line_each_and_sigint_exits_zero(tmp_path):
    process = ServerProcess(tmp_path, "tcp://127.0.0.1:*").start()
    with Client(process.endpoint, timeout=REPLY_S) as client:
        session = client.open_session(backend="qpsolvers:daqp", n=6, m=5)
        session.solve(FEASIBLE[0])
        session.reset()
        short = session.id[:8]
        session.close()
        client.open_session(backend="daqp")
    assert process.stop(signal.SIGINT) == 0
    log = process.log()
    lines = [line for line in log.splitlines() if f"session {short}" in line]
    assert len(lines) == 3, lines
    assert "opened (backend qpsolvers:daqp, n=6, m=5" in lines[0]
    assert "reset" in lines[1] and "closed by its client after 1 solves" in lines[2]
    assert "stopping (SIGINT): 1 sessions to close" in log and "closed at shutdown after 0 solves" in log


@pytest.mark.parametrize("bind", ["tcp://0.0.0.0:5757", "tcp://*:5757", "tcp://[::]:5757", "tcp://eth0:5757"])
def test_non_loopback_bind_without_keys_is_refused_before_binding(bind, capsys):
    assert main(["serve", "--bind", bind, "--stop-after", "5"]) == 2  # refused before any socket exists
    error = capsys.readouterr().err
    assert "is not a loopback address" in error and "--insecure" in error and "listening" not in error


def test_curve_admits_only_clients_with_the_keys(tmp_path, capsys):
    keys, stranger = tmp_path / "keys", tmp_path / "stranger"
    assert main(["serve", "--keygen", str(keys)]) == 0
    assert main(["serve", "--keygen", str(keys)]) == 2
    assert "never overwritten" in capsys.readouterr().err
    assert main(["serve", "--keygen", str(stranger)]) == 0
    config = ('[curve]\nserver_secret_key = "keys/server.key_secret"\n'
              'authorized_clients = "keys/authorized_clients"\n')
    process = ServerProcess(tmp_path, "tcp://127.0.0.1:*", config).start()
    try:
        assert "(CURVE;" in process.log()
        with Client(process.endpoint, timeout=REPLY_S, server_key=keys / "server.key",
                    client_key=keys / "client.key_secret") as admitted:
            with admitted.open_session(backend="qpsolvers:daqp") as session:
                remote = session.solve(FEASIBLE[2])
        np.testing.assert_allclose(remote.tensions, Allocator().solve(FEASIBLE[2]).tensions, atol=1e-9)
        with Client(process.endpoint, timeout=0.5) as plain, pytest.raises(ServiceUnavailable):
            plain.info()
        assert raw_exchange(process.endpoint, pack(request("info", 1)), timeout=0.5) is None
        with Client(process.endpoint, timeout=0.5, server_key=keys / "server.key",
                    client_key=stranger / "client.key_secret") as unknown, pytest.raises(ServiceUnavailable):
            unknown.info()
        with Client(process.endpoint, timeout=REPLY_S, server_key=keys / "server.key",
                    client_key=keys / "client.key_secret") as admitted:
            assert admitted.info()["protocol"] == PROTOCOL_VERSION
    finally:
        assert process.stop() == 0


def test_bench_round_trips_compare_the_same_answers(server, tmp_path):
    """taut bench --service's interleaved loop: every path solves the same ticks with the same result."""
    from taut_bench.service_settings import ServiceBenchSettings
    from taut_bench.service_trips import round_trips, start_echo

    echo, echo_endpoint = start_echo(f"ipc://{tmp_path / 'echo.ipc'}", 60.0)
    try:
        settings = ServiceBenchSettings(backend="osqp", rounds=2)
        trips = round_trips(FEASIBLE[:6], {"ipc": server.endpoint}, echo_endpoint, settings)
    finally:
        echo.kill()
        echo.wait(10)
    assert trips["samples_per_path"] == 12 and trips["status_mismatches"] == 0
    assert trips["max_tension_difference_N"] <= 1e-9
    assert set(trips["table"]) == {"in-process", "in-process incl. building the problem",
                                   "in-process Allocator.solve_arrays", "ipc", "zmq echo (ipc)"}


def test_without_pyzmq_taut_serve_names_the_extra_in_one_line():
    hide = ("import importlib.util as u; find = u.find_spec; "
            "u.find_spec = lambda name, *rest: None if name == 'zmq' else find(name, *rest); "
            "from taut.cli import main; raise SystemExit(main(['serve']))")
    run = subprocess.run([sys.executable, "-c", hide], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        'taut: error: taut serve and its client (taut.service) needs the package zmq: pip install "taut[service]"']


def _ipv6_loopback() -> bool:
    import socket

    try:
        with socket.socket(socket.AF_INET6) as probe:
            probe.bind(("::1", 0))
        return True
    except OSError:
        return False


@pytest.mark.skipif(not _ipv6_loopback(), reason="this machine has no IPv6 loopback (::1)")
def test_ipv6_loopback_endpoint_serves_without_keys(tmp_path):
    process = ServerProcess(tmp_path, "tcp://[::1]:*").start()
    try:
        assert process.endpoint.startswith("tcp://[::1]:")
        assert_still_serves(process.endpoint)
    finally:
        assert process.stop() == 0


def test_a_peer_that_answers_garbage_is_a_service_error_not_a_crash(tmp_path):
    """The client trusts no reply either: a ROUTER that answers bytes that are no message."""
    router = zmq.Context.instance().socket(zmq.ROUTER)
    router.setsockopt(zmq.LINGER, 0)
    endpoint = f"ipc://{tmp_path / 'liar.ipc'}"
    router.bind(endpoint)
    replies = [b"\xc1", msgpack.packb([1, 2]), {"v": 1, "ok": True, "status": "optimal"}]  # the last one: no tensions

    def answer() -> None:
        for reply in replies:
            if router.poll(10_000):
                identity, request_bytes = router.recv_multipart()
                if isinstance(reply, dict):  # a well-formed envelope answering this very request
                    reply = msgpack.packb({**reply, "id": msgpack.unpackb(request_bytes)["id"]})
                router.send_multipart([identity, reply])

    thread = threading.Thread(target=answer)
    thread.start()
    try:
        with Client(endpoint, timeout=REPLY_S) as client:
            for _ in range(2):
                with pytest.raises(ServiceError, match="not a taut serve message"):
                    client.info()
            session = RemoteSession(client, {}, None, None)
            session.id = "0" * 32
            with pytest.raises(ServiceError, match="malformed solve reply"):
                session.solve(FEASIBLE[0])
    finally:
        thread.join(30)
        router.close()


def test_a_client_refuses_bad_options_and_a_session_a_non_problem(tmp_path):
    """Caught before a socket opens: a timeout that is not a positive number of seconds, one CURVE key without
    the other, and a solve of something that is not an AllocationProblem; each message names the argument."""
    endpoint = f"ipc://{tmp_path / 'nobody.ipc'}"
    for timeout in (0.0, -1.0, float("nan"), "1"):
        with pytest.raises(ConfigError, match="timeout must be a positive number of seconds"):
            Client(endpoint, timeout=timeout)
    with pytest.raises(ConfigError, match="server_key and client_key go together"):
        Client(endpoint, server_key=tmp_path / "server.key")
    with Client(endpoint, timeout=REPLY_S) as client:
        with pytest.raises(ProblemTypeError, match="solve needs an AllocationProblem, got dict"):
            RemoteSession(client, {}, None, None).solve({"W": [[1.0]], "w": [1.0]})
