"""What a hostile or careless local client cannot make ``taut serve`` do: the policy, deadlines, limits, endpoints.

Each test is one way the server could be misused (write files, hang, start
threads, grow, be displaced, verify nothing) tried against a live server in a
subprocess on ipc:// or loopback (taut.service.process.ServerProcess, which
stops by itself); after each, another client must still get the in-process
Allocator's answer.  Timing assertions are the issue's own contract (another
client answered within the deadline + 20 ms, SIGTERM obeyed within 2 s), with
deadlines chosen so that the margins are tens of ms on a loaded 2-core VM.
"""

from __future__ import annotations

import itertools
import os
import re
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgpack
import numpy as np
import pytest
import zmq

from service_server import crane_ticks
from taut import AllocationProblem, Allocator, RequestRefused, ServiceUnavailable, Status
from taut.errors import ConfigError, ProblemError, RankDeficientError, UnknownBackendError
from taut.service import Client
from taut.service.config import parse_server_config
from taut.service.policy import Policy, taut_policy
from taut.service.process import ServerProcess
from taut.service.protocol import encode_array, pack, request
from taut.service.solve_request import problem_fields

#: Every test here but a few policy checks starts taut serve in a subprocess.
pytestmark = pytest.mark.integration

TICKS = crane_ticks()
FEASIBLE = TICKS[5:]
REPLY_S = 10.0
#: The deadlines of the tests that check them, s: far above a normal request here, far below a hang.
DEADLINE_S = 0.05
OPEN_DEADLINE_S = 0.5
#: A policy that lets clients set, far beyond taut's ranges, the options that hang a server without deadlines
#: (an operator may widen ranges; the deadline is what still holds then).
WIDE_POLICY = """
[policy.backends.daqp]
isolation = "in-process"
[policy.backends.osqp]
isolation = "worker"
options.scaling = {min = 0, max = 2147483647}
[policy.backends."qpsolvers:qpalm"]
isolation = "worker"
options.scaling = {min = 0, max = 2147483647}
[policy.backends.clarabel]
isolation = "worker"
options.equilibrate_max_iter = {min = 0, max = 2147483647}
"""


def rss_mb(pid: int) -> float:
    """Resident memory of a process, MB (/proc)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError(f"no VmRSS for {pid}")


def threads_of(pid: int) -> int:
    """Threads of a process (/proc)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("Threads:"):
            return int(line.split()[1])
    raise AssertionError(f"no thread count for {pid}")


def alive(pid: int) -> bool:
    """Whether a process exists and is not a zombie."""
    try:
        return "State:\tZ" not in Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False


def worker_pids(server: ServerProcess) -> list[int]:
    """The worker processes the server's log names, in order of opening."""
    return [int(pid) for pid in re.findall(r"worker pid (\d+)", server.log())]


def assert_answers_as_in_process(endpoint: str) -> None:
    """A fresh client gets the in-process Allocator's answer on a recorded tick."""
    problem = FEASIBLE[7]
    with Client(endpoint, timeout=REPLY_S) as fresh, fresh.open_session(backend="daqp") as session:
        remote = session.solve(problem)
    local = Allocator("daqp", time_limit=0.025).solve(problem)
    assert remote.status is local.status is Status.OPTIMAL
    np.testing.assert_allclose(remote.tensions, local.tensions, rtol=1e-12, atol=1e-9)
    assert np.max(np.abs(problem.W @ remote.tensions - problem.w)) <= 1e-6 * np.max(np.abs(problem.w))


def refusal(client: Client, **settings) -> RequestRefused:
    with pytest.raises(RequestRefused) as refused:
        client.open_session(**settings)
    return refused.value


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A server with taut's own policy and default limits but the deadline (the machine is shared; the
    deadline tests have their own server)."""
    folder = tmp_path_factory.mktemp("limits")
    process = ServerProcess(folder, f"ipc://{folder / 'taut.ipc'}", "[limits]\ndeadline = 5.0\n").start()
    yield process
    assert process.stop() == 0, process.log()


@pytest.fixture
def client(server):
    with Client(server.endpoint, timeout=REPLY_S) as connection:
        yield connection


# -- the policy ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("backend, option", [
    ("qpsolvers:scs", "log_csv_filename"), ("qpsolvers:highs", "solution_file"),
    ("qpsolvers:highs", "write_model_file"), ("qpsolvers:highs", "log_file"), ("cvxpy:SCS", "write_data_filename"),
])
def test_options_that_name_a_file_are_refused_and_the_file_is_untouched(server, client, tmp_path, backend, option):
    """Solver options that write files (scs overwrote a file with 68 kB of CSV as the server's user)."""
    if backend not in client.info()["backends"]:
        pytest.skip(f"{backend} is not installed here")
    target = tmp_path / "victim.txt"
    target.write_text("precious\n")
    refused = refusal(client, backend=backend, options={option: str(target)})
    assert refused.code == "bad-settings" and refused.message.startswith(f"open.settings.options.{option}:")
    fresh = tmp_path / "new.txt"
    refused = refusal(client, backend=backend, options={option: str(fresh)})
    assert refused.code == "bad-settings"
    time.sleep(0.2)
    assert target.read_text() == "precious\n" and not fresh.exists()
    assert_answers_as_in_process(server.endpoint)


@pytest.mark.parametrize("backend, option, value", [
    ("qpsolvers:highs", "threads", 1000), ("clarabel", "max_threads", 64), ("qpsolvers:piqp", "num_threads", 64),
    ("osqp", "verbose", True), ("osqp", "time_limit", 1e6), ("osqp", "check_termination", 0),
])
def test_threads_logs_and_solver_time_limits_are_not_settable(server, client, backend, option, value):
    """HiGHS threads = 1000 started 1004 threads in the server; verbose prints; a solver's own time limit
    would override the session's capped one."""
    threads = threads_of(server.process.pid)
    refused = refusal(client, backend=backend, options={option: value})
    assert refused.code == "bad-settings" and refused.message.startswith(f"open.settings.options.{option}:")
    assert "not an option clients may set" in refused.message
    assert threads_of(server.process.pid) <= threads + 2


@pytest.mark.parametrize("key", ["rtol_residual", "rtol_bound", "rtol_gap", "time_limit"])
def test_tolerances_and_time_limit_above_the_servers_maxima_are_refused(client, key):
    refused = refusal(client, backend="daqp", **{key: 1e300})
    assert refused.code == "bad-settings" and refused.message.startswith(f"open.settings.{key}: 1e+300")
    assert "maximum" in refused.message


def test_a_session_at_the_tolerance_cap_still_verifies(server, client):
    """proxqp with eps_rel = 1e-2 (a settable option) claims optimal with a residual of ~0.25 N on this
    problem; at the server's largest rtol_residual (1e-5 of a wrench scale of ~6400: 0.064 N) the session
    must still report it inaccurate, where rtol_residual = 1e300 (accepted before) passed it as optimal."""
    if "qpsolvers:proxqp" not in client.info()["backends"]:
        pytest.skip("proxqp is not installed here")
    cap = client.info()["limits"]["rtol"]
    problem = AllocationProblem(W=[[1.0, -1.0, 0.6, -0.6], [0.8, 0.8, 0.8, 0.8]], w=[10.0, 981.0], t_min=10.0,
                                t_max=2000.0)
    with client.open_session(backend="qpsolvers:proxqp", options={"eps_rel": 1e-2}, rtol_residual=cap,
                             rtol_bound=cap) as session:
        result = session.solve(problem)
    tolerance = cap * problem.tolerance_units[0]
    residual = float(np.max(np.abs(problem.W @ result.tensions - problem.w)))
    assert residual > tolerance and result.status is Status.INACCURATE, (residual, tolerance, result.message)
    assert result.wrench_residual == pytest.approx(residual, rel=1e-6, abs=1e-12)
    reference = Allocator("daqp").solve(problem)
    assert reference.status is Status.OPTIMAL


def test_a_back_end_the_policy_does_not_list_or_an_option_out_of_range_is_refused(client):
    refused = refusal(client, backend="daqp", options={"iter_limit": 10**9})
    assert refused.code == "bad-settings"
    assert refused.message == "open.settings.options.iter_limit: must be an integer in [1, 10000], got 1000000000"
    # Iteration counts that held a server without deadlines for 40 s (osqp) and over 90 s (piqp, at open).
    for backend, top in (("osqp", 100000), ("qpsolvers:piqp", 250)):
        if backend in client.info()["backends"]:
            refused = refusal(client, backend=backend, options={"max_iter": 10**9})
            assert refused.code == "bad-settings"
            assert refused.message == (f"open.settings.options.max_iter: must be an integer in [1, {top}], "
                                       "got 1000000000")
    refused = refusal(client, backend="daqp", options={"primal_tol": True})
    assert refused.code == "bad-settings" and "open.settings.options.primal_tol:" in refused.message
    refused = refusal(client, backend="qpsolvers:DAQP")
    assert refused.code == "bad-settings" and "case-sensitive, 'qpsolvers:daqp' is offered" in refused.message
    with client.open_session(backend="daqp", options={"iter_limit": 10000}) as session:
        assert session.solve(FEASIBLE[0]).status is Status.OPTIMAL


def test_the_case_of_a_qpsolvers_name_is_explained_in_process_too():
    with pytest.raises(UnknownBackendError, match="lower case.*'qpsolvers:daqp', not 'qpsolvers:DAQP'"):
        Allocator("qpsolvers:DAQP")


def test_a_server_policy_may_narrow_taut_policy_but_never_add_to_it(tmp_path, capsys):
    narrow = parse_server_config({"policy": {"backends": {"daqp": {"isolation": "in-process",
                                                                   "options": {"iter_limit": {"min": 1, "max": 50}}}}}})
    assert list(narrow.policy.backends) == ["daqp"]
    for policy, key in [
        ({"qpsolvers:scs": {"isolation": "worker", "options": {"log_csv_filename": {"choices": ["x"]}}}},
         "policy.backends.qpsolvers:scs.options.log_csv_filename"),
        ({"osqp": {"isolation": "in-process"}}, "policy.backends.osqp.isolation"),
        ({"daqp": {"isolation": "in-process", "options": {"iter_limit": {"min": 1.0, "max": 5.5}}}},
         "policy.backends.daqp.options.iter_limit"),
        ({"interval": {"isolation": "in-process", "options": {"rule": {"choices": ["mine"]}}}},
         "policy.backends.interval.options.rule"),
        ({"qpsolvers:nosuch": {"isolation": "worker"}}, "policy.backends.qpsolvers:nosuch"),
    ]:
        with pytest.raises(ConfigError, match=re.escape(key + ":")):
            parse_server_config({"policy": {"backends": policy}}, "server.toml")
    config = tmp_path / "server.toml"
    config.write_text('[policy.backends.highs]\nisolation = "worker"\n')
    from taut.cli import main

    assert main(["serve", "--config", str(config), "--stop-after", "5"]) == 2
    assert "policy.backends.highs:" in capsys.readouterr().err


def test_a_server_offers_only_what_its_policy_lists(tmp_path):
    process = ServerProcess(tmp_path, f"ipc://{tmp_path / 'narrow.ipc'}",
                            '[limits]\ndeadline = 5.0\n[policy.backends.daqp]\nisolation = "in-process"\n'
                            '[policy.backends.osqp]\nisolation = "worker"\noptions.max_iter = {min = 1, max = 50}\n'
                            ).start()
    try:
        with Client(process.endpoint, timeout=REPLY_S) as client:
            assert client.info()["backends"] == ["daqp", "osqp"]
            assert refusal(client, backend="clarabel").code == "bad-settings"
            refused = refusal(client, backend="osqp", options={"max_iter": 51})
            assert "must be an integer in [1, 50], got 51" in refused.message
            with client.open_session(backend="osqp", options={"max_iter": 50}) as session:
                result = session.solve(FEASIBLE[2])
            assert result.iterations is None or result.iterations <= 50
        assert_answers_as_in_process(process.endpoint)
    finally:
        assert process.stop() == 0


def test_every_option_of_taut_policy_is_taken_by_its_back_end_at_both_ends_of_its_range():
    """The policy must be true: each settable option, at each end of its range or each of its choices, builds
    the back-end and gives a verified answer (or an honest downgrade) on a feasible 2x4 or 2x3 problem."""
    from taut import available_backends

    available = set(available_backends())
    offered = [name for name in taut_policy().backends if name in available]
    assert len(offered) >= 10
    wide = AllocationProblem(W=[[1.0, -1.0, 0.6, -0.6], [0.8, 0.8, 0.8, 0.8]], w=[10.0, 981.0], t_min=10.0,
                             t_max=2000.0)
    narrow = AllocationProblem(W=[[1.0, -1.0, 0.6], [0.8, 0.8, 0.8]], w=[10.0, 981.0], t_min=10.0, t_max=2000.0)
    margin = AllocationProblem(W=wide.W, w=wide.w, t_min=10.0, t_max=2000.0, objective="1-norm")
    for name in offered:
        for key, rule in taut_policy().backends[name].options.items():
            for value in rule.choices if rule.choices is not None else [rule.min, rule.max]:
                value = int(value) if rule.integer else value
                allocator = Allocator(name, options={key: value}, time_limit=1.0)
                problem = narrow if allocator.capabilities.max_redundancy == 1 else wide
                if not allocator.capabilities.supports_objective("2-norm"):
                    problem = margin
                result = allocator.solve(problem)
                assert np.all(np.isfinite(result.tensions)), (name, key, value)
                if result.status is Status.OPTIMAL:
                    tolerance = 1e-6 * problem.tolerance_units[0]
                    assert np.max(np.abs(problem.W @ result.tensions - problem.w)) <= tolerance, (name, key, value)


def test_taut_policy_lets_no_client_name_a_file_start_threads_log_or_set_a_time_limit():
    """A review of the data, by the words solvers use for such options."""
    words = ("file", "thread", "log", "verbose", "print", "output", "path", "dir", "time", "write", "dump")
    for name, entry in taut_policy().backends.items():
        for key, rule in entry.options.items():
            assert not any(word in key.lower() for word in words), (name, key)
            assert all(not isinstance(choice, str) or "/" not in choice for choice in rule.choices or ()), (name, key)


def test_policy_settings_fill_the_servers_time_limit_and_keep_other_keys_for_the_allocator():
    policy = Policy(taut_policy(), deadline=0.05, time_limit=0.025, rtol=1e-5)
    settings, entry = policy.settings({"backend": "osqp", "max_rate": 5.0})
    assert settings == {"backend": "osqp", "max_rate": 5.0, "time_limit": 0.025} and entry.isolation == "worker"
    settings, _ = policy.settings({"backend": "cvxpy", "time_limit": 0.02})
    assert settings["time_limit"] == 0.02
    assert policy.limits_of("cvxpy") == (2.0, 1.0) and policy.limits_of("daqp") == (0.05, 0.025)


# -- deadlines -------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def wide_server(tmp_path_factory):
    """A server whose policy lets clients set the options that hung the server, with the default deadline."""
    folder = tmp_path_factory.mktemp("wide")
    process = ServerProcess(folder, f"ipc://{folder / 'wide.ipc'}",
                            f"[limits]\ndeadline = {DEADLINE_S}\nopen_deadline = {OPEN_DEADLINE_S}\n"
                            + WIDE_POLICY).start()
    yield process
    assert process.stop() == 0, process.log()


def _hammer(endpoint: str, stop: threading.Event, latencies: list[float]) -> None:
    with Client(endpoint, timeout=REPLY_S) as other, other.open_session(backend="daqp") as session:
        k = 0
        while not stop.is_set():
            problem = FEASIBLE[k % len(FEASIBLE)]
            sent = time.perf_counter()
            result = session.solve(problem)
            latencies.append(time.perf_counter() - sent)
            assert result.status is Status.OPTIMAL
            k += 1


@pytest.mark.parametrize("backend, options, hangs_at", [
    ("osqp", {"scaling": 2**31 - 1}, "open"),
    ("qpsolvers:qpalm", {"scaling": 2**31 - 1}, "open"),
    ("clarabel", {"equilibrate_max_iter": 2**31 - 1}, "solve"),
])
def test_a_hanging_request_costs_only_its_own_session(wide_server, backend, options, hangs_at):
    """Options that hang a server without deadlines (minutes, SIGKILL only): the request is answered `deadline`
    at its deadline (the open's or the solve's), its session is closed and its worker process killed, and a
    client solving all along on another session never waits more than the (solve) deadline + 20 ms."""
    latencies: list[float] = []
    stop = threading.Event()
    hammer = threading.Thread(target=_hammer, args=(wide_server.endpoint, stop, latencies))
    hammer.start()
    try:
        while len(latencies) < 5 and hammer.is_alive():
            time.sleep(0.01)
        before = len(worker_pids(wide_server))
        with Client(wide_server.endpoint, timeout=REPLY_S) as client:
            started = time.monotonic()
            with pytest.raises(RequestRefused) as overran:
                session = client.open_session(backend=backend, options=options)
                started = time.monotonic()
                session.solve(FEASIBLE[0])
            took = time.monotonic() - started
            deadline = OPEN_DEADLINE_S if hangs_at == "open" else DEADLINE_S
            assert overran.value.code == "deadline", overran.value
            assert f"{hangs_at}: no answer within the server's deadline of {deadline:g} s" in overran.value.message
            assert took < deadline + 0.5
            if hangs_at == "solve":
                with pytest.raises(RequestRefused) as gone:
                    session.solve(FEASIBLE[0])
                assert gone.value.code == "unknown-session" and "overran the deadline" in gone.value.message
        time.sleep(0.2)
    finally:
        stop.set()
        hammer.join(30)
    assert len(latencies) > 10
    assert max(latencies) <= DEADLINE_S + 0.020, sorted(latencies)[-5:]
    hung = worker_pids(wide_server)[before]
    assert not alive(hung)
    assert_answers_as_in_process(wide_server.endpoint)


def test_requests_queued_behind_an_overrunning_one_are_told_what_happened(wide_server):
    """Pipelined behind a hanging solve: the solve gets `deadline`, the queued ones `unknown-session`."""
    with Client(wide_server.endpoint, timeout=REPLY_S) as client:
        session = client.open_session(backend="clarabel", options={"equilibrate_max_iter": 2**31 - 1})
    socket = zmq.Context.instance().socket(zmq.DEALER)
    socket.setsockopt(zmq.LINGER, 0)
    socket.connect(wide_server.endpoint)
    try:
        for k in range(5):
            socket.send(pack(request("solve", k, session=session.id, **problem_fields(FEASIBLE[k]))))
        replies = []
        while len(replies) < 5 and socket.poll(5000):
            replies.append(msgpack.unpackb(socket.recv(), raw=False))
    finally:
        socket.close()
    assert [reply["id"] for reply in replies] == list(range(5))
    assert replies[0]["code"] == "deadline"
    assert {reply["code"] for reply in replies[1:]} == {"unknown-session"}
    assert all("overran the deadline" in reply["message"] for reply in replies[1:])


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_the_server_within_two_seconds_while_a_worker_hangs(tmp_path, sig):
    """A worker stuck in a C solver (deadline 60 s, so it is still stuck) does not delay the stop."""
    process = ServerProcess(tmp_path, f"ipc://{tmp_path / 'stuck.ipc'}",
                            WIDE_POLICY.replace('[policy.backends.clarabel]\nisolation = "worker"\n',
                                                '[policy.backends.clarabel]\nisolation = "worker"\n'
                                                'deadline = 60.0\n')).start()
    client = Client(process.endpoint, timeout=0.5)
    try:
        session = client.open_session(backend="clarabel", options={"equilibrate_max_iter": 2**31 - 1})
        hung = worker_pids(process)[-1]
        client.timeout = 0.3
        with pytest.raises(ServiceUnavailable):
            session.solve(FEASIBLE[0])
        assert alive(hung)
        started = time.monotonic()
        assert process.stop(sig, timeout=2.0) == 0
        assert time.monotonic() - started < 2.0
    finally:
        client.close()
        process.kill()
    time.sleep(0.2)
    assert not alive(hung)
    assert f"stopping ({signal.Signals(sig).name})" in process.log() and process.log().rstrip().endswith("stopped")


def test_stop_after_ends_the_server_within_two_seconds_while_a_worker_hangs(tmp_path):
    """--stop-after, like a signal, is obeyed while a worker is stuck in a C solver (deadline 60 s): without
    the deadline a hang made it do nothing."""
    lifetime = 6.0
    process = ServerProcess(tmp_path, f"ipc://{tmp_path / 'stuck.ipc'}",
                            WIDE_POLICY.replace('[policy.backends.clarabel]\nisolation = "worker"\n',
                                                '[policy.backends.clarabel]\nisolation = "worker"\n'
                                                'deadline = 60.0\n'), lifetime=lifetime).start()
    listening = time.monotonic()  # the server's clock for --stop-after started before this
    client = Client(process.endpoint, timeout=0.3)
    try:
        session = client.open_session(backend="clarabel", options={"equilibrate_max_iter": 2**31 - 1})
        hung = worker_pids(process)[-1]
        with pytest.raises(ServiceUnavailable):
            session.solve(FEASIBLE[0])
        assert alive(hung)
        assert process.process is not None
        assert process.process.wait(max(0.1, listening + lifetime + 2.0 - time.monotonic())) == 0
    finally:
        client.close()
        process.kill()
    time.sleep(0.2)
    assert not alive(hung)
    assert process.log().rstrip().endswith("stopped")


@pytest.mark.parametrize("busy", [False, True], ids=["idle", "in-a-solve"])
def test_a_worker_that_dies_costs_only_its_own_session(tmp_path, busy):
    """A worker process aborting (as HiGHS did under an address-space limit, taking the server with it) is
    reported on its session's next or current request as `internal` naming the signal; the session is
    closed, and every other session goes on."""
    process = ServerProcess(tmp_path, f"ipc://{tmp_path / 'abort.ipc'}", "[limits]\ndeadline = 5.0\n" +
                            WIDE_POLICY.replace('[policy.backends.clarabel]\nisolation = "worker"\n',
                                                '[policy.backends.clarabel]\nisolation = "worker"\n'
                                                'deadline = 30.0\n')).start()
    try:
        with Client(process.endpoint, timeout=REPLY_S) as client:
            survivor = client.open_session(backend="osqp")
            options = {"equilibrate_max_iter": 2**31 - 1} if busy else {}
            doomed = client.open_session(backend="clarabel", options=options)
            pid = worker_pids(process)[-1]
            if busy:
                threading.Timer(0.3, os.kill, (pid, signal.SIGABRT)).start()
            else:
                os.kill(pid, signal.SIGABRT)
                time.sleep(0.3)
            with pytest.raises(RequestRefused) as died:
                doomed.solve(FEASIBLE[0])
            assert died.value.code == "internal" and "was killed by SIGABRT" in died.value.message
            with pytest.raises(RequestRefused) as gone:
                doomed.solve(FEASIBLE[0])
            assert gone.value.code == "unknown-session" and "SIGABRT" in gone.value.message
            local = Allocator("osqp", time_limit=0.025)
            for problem in FEASIBLE[:5]:
                remote, expected = survivor.solve(problem), local.solve(problem)
                assert remote.status is expected.status is Status.OPTIMAL
                np.testing.assert_allclose(remote.tensions, expected.tensions, atol=1e-6)
        assert_answers_as_in_process(process.endpoint)
    finally:
        assert process.stop() == 0


@pytest.mark.parametrize("after", [0.5, 2.5], ids=["importing", "starting-workers"])
def test_a_signal_stops_a_server_that_is_still_starting_within_two_seconds(tmp_path, after):
    config = tmp_path / "server.toml"
    config.write_text("")
    process = subprocess.Popen([sys.executable, "-m", "taut.cli", "serve", "--config", str(config), "--bind",
                                f"ipc://{tmp_path / 'early.ipc'}", "--stop-after", "60"],
                               stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(after)
        assert process.poll() is None
        process.send_signal(signal.SIGTERM)
        started = time.monotonic()
        code = process.wait(5.0)
        assert time.monotonic() - started < 2.0
        assert code in (0, -signal.SIGTERM)     # -SIGTERM: before the server's own handler was installed
    finally:
        process.kill()
        process.wait(10)


def test_an_in_process_request_over_its_deadline_closes_its_session(tmp_path):
    """A bounded back-end is still measured: with a 1 ms deadline a 12x64 infeasible tick (LP and least
    squares, several ms) is answered `deadline` and its session closed; the server goes on."""
    process = ServerProcess(tmp_path, f"ipc://{tmp_path / 'tight.ipc'}",
                            "[limits]\ndeadline = 0.001\ntime_limit = 0.001\n").start()
    rng = np.random.default_rng(5)
    W = rng.normal(size=(12, 64))
    infeasible = AllocationProblem(W=W, w=1e6 * rng.normal(size=12), t_min=0.0, t_max=1.0)
    try:
        with Client(process.endpoint, timeout=REPLY_S) as client:
            session = client.open_session(backend="daqp")     # an open has limits.open_deadline, 1 s
            with pytest.raises(RequestRefused) as overran:
                session.solve(infeasible)
            assert overran.value.code == "deadline" and "over the server's deadline of 0.001 s" in overran.value.message
            with pytest.raises(RequestRefused) as gone:
                session.solve(infeasible)
            assert gone.value.code == "unknown-session"
            assert client.info()["sessions"] == 0
    finally:
        assert process.stop() == 0
    assert "served in-process) took" in process.log()


# -- bounded resources -----------------------------------------------------------------------------------


def test_one_client_cannot_hold_every_session(tmp_path):
    process = ServerProcess(tmp_path, f"ipc://{tmp_path / 'share.ipc'}",
                            "[limits]\nsessions = 6\nclient_sessions = 4\nworkers = 1\ndeadline = 5.0\n").start()
    try:
        with Client(process.endpoint, timeout=REPLY_S) as greedy, Client(process.endpoint, timeout=REPLY_S) as fair:
            held = [greedy.open_session(backend="daqp") for _ in range(4)]
            refused = refusal(greedy, backend="daqp")
            assert refused.code == "session-limit" and "limits.client_sessions" in refused.message
            mine = [fair.open_session(backend="closed-form") for _ in range(2)]
            refused = refusal(fair, backend="daqp")
            assert refused.code == "session-limit" and "limits.sessions" in refused.message
            held.pop().close()
            worker = fair.open_session(backend="osqp")
            assert worker.solve(FEASIBLE[1]).status is Status.OPTIMAL
            worker.close()
            for session in held + mine:
                assert session.solve(FEASIBLE[3]).status is Status.OPTIMAL
        with Client(process.endpoint, timeout=REPLY_S) as other:
            other.open_session(backend="osqp")
            refused = refusal(other, backend="clarabel")
            assert refused.code == "session-limit" and "limits.workers" in refused.message
    finally:
        assert process.stop() == 0


def test_requests_waiting_for_a_worker_are_bounded_per_client(tmp_path):
    """A client pipelining solves to a worker session gets `queue-full` past limits.client_bytes; another
    client is served meanwhile, and the first client's session answers correctly afterwards."""
    process = ServerProcess(tmp_path, f"ipc://{tmp_path / 'queue.ipc'}",
                            "[limits]\nclient_bytes = 8192\ndeadline = 5.0\ntime_limit = 1.0\n").start()
    try:
        with Client(process.endpoint, timeout=REPLY_S) as client:
            session = client.open_session(backend="osqp")
        socket = zmq.Context.instance().socket(zmq.DEALER)
        socket.setsockopt(zmq.LINGER, 0)
        socket.connect(process.endpoint)
        payloads = [pack(request("solve", k, session=session.id, **problem_fields(FEASIBLE[k % 40])))
                    for k in range(100)]
        for payload in payloads:
            socket.send(payload)
        replies = []
        while len(replies) < 100 and socket.poll(5000):
            replies.append(msgpack.unpackb(socket.recv(), raw=False))
        socket.close()
        assert len(replies) == 100
        full = [reply for reply in replies if not reply["ok"]]
        assert full and {reply["code"] for reply in full} == {"queue-full"}
        assert all("limits.client_bytes" in reply["message"] for reply in full)
        solved = [reply for reply in replies if reply["ok"]]
        assert len(solved) >= 8192 // len(payloads[0]) and all(reply["status"] == "optimal" for reply in solved)
        assert_answers_as_in_process(process.endpoint)
    finally:
        assert process.stop() == 0


def test_a_flood_of_large_messages_from_many_connections_keeps_the_server_small(tmp_path):
    """24 connections sending 1 MiB messages and messages of the largest accepted size as fast as they can
    for 3 s (with ZeroMQ's default bounds a server went from 258 MB to 1.86 GB): the server's memory grows
    by less than 100 MB, and a client solving meanwhile is answered correctly every time.

    Bound: ZeroMQ holds at most 16 messages of at most 2 x 64 KiB per connection (2.1 MiB), 24 connections
    50 MiB at worst; the server reads them as fast as they come, so far less stays.
    """
    process = ServerProcess(tmp_path, f"ipc://{tmp_path / 'flood.ipc'}").start()
    before = rss_mb(process.process.pid)
    stop = threading.Event()
    latencies: list[float] = []
    hammer = threading.Thread(target=_hammer, args=(process.endpoint, stop, latencies))
    hammer.start()
    context = zmq.Context()
    sockets = []
    try:
        for _ in range(24):
            flooder = context.socket(zmq.DEALER)
            flooder.setsockopt(zmq.LINGER, 0)
            flooder.setsockopt(zmq.SNDHWM, 4)
            flooder.connect(process.endpoint)
            sockets.append(flooder)
        huge, largest = b"\x81" + b"\0" * 2**20, b"\xc4" + b"\0" * (65536 - 1)
        peak = before
        finish = time.monotonic() + 3.0
        while time.monotonic() < finish:
            for k, flooder in enumerate(sockets):
                try:
                    flooder.send(huge if k % 2 else largest, zmq.NOBLOCK)
                except zmq.Again:
                    pass
                while flooder.poll(0):
                    flooder.recv()
            peak = max(peak, rss_mb(process.process.pid))
    finally:
        for flooder in sockets:
            flooder.close()
        context.term()
        stop.set()
        hammer.join(30)
    try:
        assert peak - before < 100.0, (before, peak)
        assert len(latencies) > 10
        assert_answers_as_in_process(process.endpoint)
    finally:
        assert process.stop() == 0


def test_cvxpy_keeps_at_most_its_cap_of_compiled_problems(tmp_path):
    """400 solves cycling through bound patterns: each pattern is a compiled problem (about 0.15 MB each; 62 MB
    over these 400 without a cap, measured).  With limits.compiled_problems = 16 the worker grows by under
    20 MB (16 x 0.15 MB plus allocator noise)."""
    process = ServerProcess(tmp_path, f"ipc://{tmp_path / 'cvxpy.ipc'}", "[limits]\ncompiled_problems = 16\n").start()
    base = FEASIBLE[3]
    patterns = list(itertools.product([False, True], repeat=6))
    try:
        with Client(process.endpoint, timeout=REPLY_S) as client, client.open_session(backend="cvxpy") as session:
            session.solve(base)
            pid = worker_pids(process)[-1]
            before = rss_mb(pid)
            for k in range(400):
                lower, upper = patterns[k % 64], patterns[(k // 64 + 7 * k) % 64]
                problem = AllocationProblem(W=base.W, w=base.w, t_min=np.where(lower, -np.inf, base.t_min),
                                            t_max=np.where(upper, np.inf, 1e6), terms=base.terms)
                result = session.solve(problem)
                assert np.all(np.isfinite(result.tensions)) and result.status is not Status.INFEASIBLE
                if result.status is Status.OPTIMAL:
                    assert result.wrench_residual <= 1e-6 * problem.tolerance_units[0]
            grown = rss_mb(pid) - before
        assert grown < 20.0, grown
    finally:
        assert process.stop() == 0


def test_the_compiled_problem_cache_is_least_recently_used():
    allocator = Allocator("cvxpy")
    backend = allocator.backend
    backend.max_compiled = 2
    W = np.array([[1.0, -1.0, 0.6, -0.6], [0.8, 0.8, 0.8, 0.8]])
    first, second, third = (AllocationProblem(W=W, w=[10.0, 981.0], t_min=10.0, t_max=t_max)
                            for t_max in (2000.0, [2000.0, np.inf, 2000.0, 2000.0], np.inf))
    for problem in (first, second, first, third):   # first is used again, so second is the one to go
        assert allocator.solve(problem).status is Status.OPTIMAL
    assert backend.compiled == 2 and backend.build_count == 3
    allocator.solve(first)
    assert backend.build_count == 3      # still compiled
    allocator.solve(second)
    assert backend.build_count == 4      # compiled again


def test_memory_is_returned_when_sessions_close(tmp_path):
    """Worker sessions: their processes end with them (all their memory returned).  In-process sessions:
    64 daqp sessions solving 40 ticks each, closed; the server's memory comes back to within 10 MB of where
    it was after a first such round (the first round warms numpy's and Python's pools)."""
    process = ServerProcess(tmp_path, f"ipc://{tmp_path / 'memory.ipc'}",
                            "[limits]\nclient_sessions = 64\nworkers = 4\ndeadline = 5.0\n").start()
    try:
        with Client(process.endpoint, timeout=REPLY_S) as client:
            workers = [client.open_session(backend=name) for name in ("osqp", "clarabel", "cvxpy", "osqp")]
            for session in workers:
                session.solve(FEASIBLE[0])
            pids = worker_pids(process)[-4:]
            assert all(alive(pid) for pid in pids)
            held = sum(rss_mb(pid) for pid in pids)
            for session in workers:
                session.close()
            time.sleep(0.3)
            assert not any(alive(pid) for pid in pids) and held > 100.0

            def round_of_sessions() -> None:
                sessions = [client.open_session(backend="daqp") for _ in range(64)]
                for session in sessions:
                    for problem in FEASIBLE[:40]:
                        assert session.solve(problem).status is Status.OPTIMAL
                for session in sessions:
                    session.close()

            round_of_sessions()
            settled = rss_mb(process.process.pid)
            for _ in range(2):
                round_of_sessions()
            assert rss_mb(process.process.pid) - settled < 10.0
            assert client.info()["sessions"] == 0
    finally:
        assert process.stop() == 0


# -- endpoints and keys ----------------------------------------------------------------------------------


def _serve(*arguments: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "taut.cli", "serve", *arguments], capture_output=True, text=True,
                          timeout=timeout)


def test_ipc_bind_refuses_a_path_that_is_not_a_socket(tmp_path):
    victim = tmp_path / "notes.txt"
    victim.write_text("precious\n")
    run = _serve("--bind", f"ipc://{victim}", "--stop-after", "5")
    assert run.returncode == 2 and str(victim) in run.stderr and "is not a socket" in run.stderr
    assert victim.read_text() == "precious\n"


def test_ipc_bind_refuses_the_socket_of_a_live_server_and_reuses_a_dead_ones(tmp_path):
    endpoint = f"ipc://{tmp_path / 'taken.ipc'}"
    first = ServerProcess(tmp_path, endpoint).start()
    try:
        run = _serve("--bind", endpoint, "--stop-after", "5")
        assert run.returncode == 2 and str(tmp_path / "taken.ipc") in run.stderr and "running" in run.stderr
        assert_answers_as_in_process(endpoint)
        first.kill()                                    # SIGKILL: its socket file stays behind
        assert stat.S_ISSOCK(os.lstat(tmp_path / "taken.ipc").st_mode)
        second = ServerProcess(tmp_path, endpoint).start()
        try:
            assert_answers_as_in_process(endpoint)
        finally:
            assert second.stop() == 0
    finally:
        first.kill()


def test_an_abstract_ipc_socket_counts_as_reachable_by_anyone():
    """ipc://@NAME has no file, so no permissions: it needs CURVE keys or --insecure, as a public address does."""
    name = f"ipc://@taut-test-{os.getpid()}-{time.monotonic_ns()}"
    run = _serve("--bind", name, "--stop-after", "5")
    assert run.returncode == 2 and "abstract socket" in run.stderr and "--insecure" in run.stderr
    assert "listening" not in run.stderr
    run = _serve("--bind", name, "--insecure", "--stop-after", "0.5")
    assert run.returncode == 0 and f"listening on {name}" in run.stderr


def test_key_files_are_created_readable_by_their_owner_only(tmp_path, monkeypatch):
    """The secret files must be 0600 from their creation: with chmod made a no-op, any mode set only
    afterwards would show."""
    from taut.service.keys import generate_keys

    monkeypatch.setattr(os, "chmod", lambda *args, **kwargs: None)
    old = os.umask(0o022)
    try:
        paths = generate_keys(tmp_path / "keys")
    finally:
        os.umask(old)
    for role in ("server_secret", "client_secret"):
        assert stat.S_IMODE(os.stat(paths[role]).st_mode) == 0o600, role
    assert os.umask(0o022) == 0o022


# -- nits ------------------------------------------------------------------------------------------------


def test_a_full_rank_w_of_huge_entries_is_refused_for_its_size_not_its_rank(server, client):
    scaled = AllocationProblem(W=FEASIBLE[0].W, w=FEASIBLE[0].w, t_min=0.0)
    with pytest.raises(ProblemError, match="too large for float64") as huge:
        AllocationProblem(W=scaled.W * 1e300, w=scaled.w)
    assert not isinstance(huge.value, RankDeficientError) and "nan" not in str(huge.value)
    with client.open_session(backend="daqp") as session:
        fields = {**problem_fields(scaled), "W": encode_array(scaled.W * 1e300)}
        with pytest.raises(RequestRefused) as refused:
            client.request("solve", session=session.id, **fields)
    assert refused.value.code == "bad-problem" and "too large for float64" in refused.value.message
