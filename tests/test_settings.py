"""Settings files and the files taut writes: one strict reading, one message per problem, one JSON policy.

Every settings table (scenarios, robots, sweeps, ``server.toml``; the bench's suites and sizes in
benchmarks/tests/test_bench_settings.py) is strict: a text or a boolean where a number belongs is refused,
naming the file and the key path.  A problem is told once, with what was expected and the closest known
key or name.  Every JSON file taut writes is standard JSON in which a non-finite number keeps its value and its sign.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from taut.cli import main
from taut.config import load_config
from taut.errors import ConfigError, RobotModelError, UnknownBackendError
from taut.io import NON_FINITE, dumps_json, loads_json, packaged_path, read_json, toml_value
from taut.layering import MAX_EXTENDS_DEPTH
from taut.robots import load_robot
from taut.robots.loader import robot_from_dict
from taut.sim.log import load_log

COGIRO = packaged_path("data", "cogiro.toml")


def _strict_json(text: str) -> object:
    """``text`` parsed as RFC 8259 JSON: the bare NaN and Infinity of Python's json module are refused."""
    def refuse(token: str) -> None:
        raise AssertionError(f"not standard JSON: bare {token}")

    return json.loads(text, parse_constant=refuse)


def _cogiro() -> dict:
    import tomllib

    return tomllib.loads(COGIRO.read_text())


# ------------------------------------------------------------------ JSON

def test_non_finite_numbers_round_trip_through_standard_json_with_their_sign():
    value = {"t_max": math.inf, "t_min": -math.inf, "residual": math.nan, "absent": None, "name": "x",
             "array": np.array([1.5, -np.inf, np.inf]), "float32": np.float32(-np.inf), "count": np.int64(3),
             "nested": [{"a": (math.inf, 2)}]}
    text = dumps_json(value)
    _strict_json(text)
    back = loads_json(text)
    assert back["t_max"] == math.inf and back["t_min"] == -math.inf and math.isnan(back["residual"])
    assert back["absent"] is None and back["name"] == "x" and back["count"] == 3
    assert back["array"] == [1.5, -math.inf, math.inf] and back["float32"] == -math.inf
    assert back["nested"] == [{"a": [math.inf, 2]}]
    # what other readers do with the strings: Python's float() (and JavaScript's Number()) read them back
    assert all(float(text) == value or math.isnan(value) for text, value in NON_FINITE.items())


def test_the_summary_of_a_run_that_blew_up_keeps_its_infinities(tmp_path):
    """Before: the tracking errors of a diverged run were written as null, indistinguishable from "not
    measured"."""
    out = tmp_path / "run"
    settings = {"controller.lambda": "1e7", "controller.eta": "1e9", "controller.mode": '"full"',
                "allocation.t_min": "-inf", "simulation.workspace_min": "[-1e300, -1e300, -1e300, -1e300, -1e300, "
                "-1e300]", "simulation.workspace_max": "[1e300, 1e300, 1e300, 1e300, 1e300, 1e300]",
                "simulation.duration": "0.5"}
    argv = ["simulate", "crane-reduced", "--backend", "closed-form", "--out", str(out), "--quiet", "--no-plots"]
    assert main(argv + [item for key, value in settings.items() for item in ("--set", f"{key}={value}")]) == 1
    text = (out / "summary.json").read_text()
    assert _strict_json(text)["tracking_rms"]["z_c"] == "Infinity"
    summary = read_json(out / "summary.json")
    assert summary["completed"] is False and summary["tracking_rms"]["z_c"] == math.inf
    # the log's metadata is standard JSON too, and gives t_min = -inf back
    log = load_log(out)
    assert log.metadata["config"]["allocation"]["t_min"] == -math.inf


def test_the_workspace_summary_gives_an_infinite_limit_back_as_a_number(tmp_path):
    """Before: ``"inf"``, a string that a reader had to know to convert (and NaN as null)."""
    out = tmp_path / "w"
    assert main(["workspace", "cogiro", "--bounds", "-1", "1", "-1", "1", "1", "2", "--step", "0.5", "--t-max",
                 "inf", "--out", str(out), "--no-plots", "--quiet"]) == 0
    _strict_json((out / "summary.json").read_text())
    summary = read_json(out / "summary.json")
    assert summary["arguments"]["t_max"] == math.inf and summary["completed"] is True


# ------------------------------------------------------------------ strict numbers in robot files

@pytest.mark.parametrize("value", ["91", True])
def test_a_robot_mass_must_be_a_number_not_a_text_or_a_boolean(value):
    """Before: ``mass = "91"`` was 91 kg and ``mass = true`` 1 kg."""
    spatial = _cogiro()
    spatial["platform"]["mass"] = value
    with pytest.raises(RobotModelError, match=rf"^cogiro.toml: platform.mass: expected a number \(got {value!r}\)$"):
        robot_from_dict(spatial, source="cogiro.toml")
    planar = {"bodies": [{"name": "P", "mass": value}], "cables": []}
    with pytest.raises(RobotModelError, match=r"^p.toml: bodies\[0\].mass: expected a number"):
        robot_from_dict(planar, source="p.toml")


@pytest.mark.parametrize("table, key, value, message", [
    ("platform", "mass", -91.0, "platform.mass: must be > 0 kg (got -91.0)"),
    ("cables", "frame_anchor", [1.0, 2.0], "cables[0].frame_anchor: expected 3 numbers, got 2"),
    ("cables", "platform_anchor", [0.0, 0.0, 0.0, 1.0], "cables[0].platform_anchor: expected 3 numbers, got 4"),
    ("cables", "t_max", "5000", "cables[0].t_max: expected a number (got '5000')"),
    ("platform", "inertia", [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], "platform.inertia: expected 3 lists, got 2"),
])
def test_a_bad_robot_value_is_one_message_with_its_key_path_and_what_was_expected(table, key, value, message):
    data = _cogiro()
    (data[table][0] if table == "cables" else data[table])[key] = value
    with pytest.raises(RobotModelError) as error:
        robot_from_dict(data, source="cogiro.toml")
    assert str(error.value) == f"cogiro.toml: {message}"


def test_a_typo_in_a_robot_key_is_one_problem_with_the_key_it_was_meant_to_be(tmp_path):
    """Before: ``cables.0.platform_anchor: Field required`` and ``... platfrom_anchor: Extra inputs are not
    permitted``, two messages run together."""
    path = tmp_path / "bad_typo.toml"
    path.write_text(COGIRO.read_text().replace("platform_anchor", "platfrom_anchor", 1))
    with pytest.raises(RobotModelError) as error:
        load_robot(path)
    assert str(error.value) == f"{path}: cables[0].platfrom_anchor: unknown key, did you mean 'platform_anchor'?"


def test_a_robot_kind_and_a_robot_name_that_are_close_to_known_ones_are_named():
    with pytest.raises(RobotModelError, match=r"kind: expected 'planar' or 'spatial' \(got 'spacial'\), did you "
                                              r"mean 'spatial'\?"):
        robot_from_dict({**_cogiro(), "kind": "spacial"}, source="cogiro.toml")
    with pytest.raises(FileNotFoundError, match=r"cogiroo: no such file, and not a packaged robot, did you mean "
                                                r"'cogiro'\? \(known: .*caroca, cogiro, "):
        load_robot("cogiroo")


# ------------------------------------------------------------------ messages of the scenario loader and the CLI

def test_an_unknown_scenario_key_is_one_problem_with_the_key_it_was_meant_to_be(tmp_path):
    path = tmp_path / "typo.toml"
    path.write_text('extends = "crane-reduced"\n[simulation]\nduraton = 2.0\n[controller]\nlamda = 3.0\n')
    with pytest.raises(ConfigError) as error:
        load_config(path)
    assert str(error.value) == (f"{path}: controller.lamda: unknown key for law = 'dual-stage', did you mean "
                                f"'lambda'?; "
                                f"{path}: simulation.duraton: unknown key, did you mean 'duration'?")


@pytest.mark.parametrize("overrides, problem", [
    # before: two problems, "controller.lambda: ... valid number (got [...])" and "controller.lambda[0]: ..."
    ({"controller.lambda": ["a", 1, 1, 1, 1, 1]}, "controller.lambda[0]: expected a number (got 'a')"),
    ({"simulation.integrator": "rk5"}, "simulation.integrator: expected 'rk4' or 'continuous' (got 'rk5'), did you "
                                       "mean 'rk4'?"),
    ({"controller.law": "dual_stage"}, "controller.law: expected one of 'computed-torque', 'sliding-mode', "
                                       "'dual-stage' (got 'dual_stage'), did you mean 'dual-stage'?"),
    ({"trajectory.kind": "waypoint"}, "trajectory.kind: expected one of 'sinusoid', 'waypoints', 'helix' (got "
                                      "'waypoint'), did you mean 'waypoints'?"),
])
def test_a_bad_value_is_one_problem_with_the_value_it_was_meant_to_be(overrides, problem):
    with pytest.raises(ConfigError) as error:
        load_config("crane-reduced", overrides, {key: f"--set {key}" for key in overrides})
    assert str(error.value) == f"--set {next(iter(overrides))}: {problem}"


def test_names_of_scenarios_suites_and_back_ends_close_to_known_ones_are_named(capsys):
    with pytest.raises(ConfigError, match=r"crane-reducd: no such file, and not a packaged scenario, did you mean "
                                          r"'crane-reduced'\?"):
        load_config("crane-reducd")
    from taut.allocation.registry import make_backend

    with pytest.raises(UnknownBackendError, match=r"unknown back-end 'osqpp', did you mean 'osqp'\?"):
        make_backend("osqpp")
    with pytest.raises(UnknownBackendError, match=r"did you mean 'pott'\?"):
        make_backend("closed-form:pot")
    assert main(["simulate", "crane-reduced", "--backend", "closed-from", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("taut: error: --backend closed-from: allocation.backend: unknown "
                                               "back-end 'closed-from', did you mean 'closed-form'?"), err


def test_text_after_a_set_value_is_refused_naming_the_flag(capsys, tmp_path):
    """Before: ``--set $'simulation.duration=0.1\\n[robot]\\nname="cogiro"'`` ran with the duration only."""
    item = 'simulation.duration=0.1\n[robot]\nname="cogiro"'
    assert main(["simulate", "crane-reduced", "--set", item, "--out", str(tmp_path), "--quiet", "--no-plots"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"taut: error: --set {item!r}: text after the value (it defines 'robot'); one --set holds one "
                   "setting, give each setting its own"]
    assert not (tmp_path / "log.npz").exists()
    with pytest.raises(ConfigError, match=r"^--set x: expected one value, got several lines"):
        toml_value("0.1\nnot toml", "--set x")
    assert toml_value('"""two\nlines"""', "--set x") == "two\nlines"     # one value over two lines is one value
    assert toml_value("cogiro", "--set x") == "cogiro" and toml_value("1 # a comment", "--set x") == 1


def test_overrides_leave_the_document_they_are_laid_over_unchanged():
    """Before: ``parse_config`` wrote the overrides into the caller's tables (a sweep's one base document
    for all its cells)."""
    import copy

    from taut.config import parse_config, read_scenario

    document, source = read_scenario("crane-reduced")
    before = copy.deepcopy(document)
    config = parse_config(document, source, {"allocation.t_min": 80.0, "payload.mass": 1.0,
                                             "allocation.backend": "osqp"})
    assert config.allocation.t_min == 80.0 and config.allocation.backend == "osqp"
    assert document == before


def test_an_extends_chain_past_its_depth_is_one_line_not_a_recursion_error(tmp_path):
    """Before: a 1000-deep chain ended in RecursionError."""
    (tmp_path / "s0.toml").write_text('extends = "crane-reduced"\n[simulation]\nduration = 0.5\n')
    for k in range(1, 1000):
        (tmp_path / f"s{k}.toml").write_text(f'extends = "s{k - 1}.toml"\n')
    with pytest.raises(ConfigError) as error:
        load_config(tmp_path / "s999.toml")
    message = str(error.value)
    assert "\n" not in message and message.startswith(f"{tmp_path / 's999.toml'}: extends: a chain of more than "
                                                      f"{MAX_EXTENDS_DEPTH} files")
    # the longest chain allowed loads: s{D-2} .. s0 and crane-reduced are D files
    assert load_config(tmp_path / f"s{MAX_EXTENDS_DEPTH - 2}.toml").simulation.duration == 0.5
    (tmp_path / "a.toml").write_text('extends = "b.toml"\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    with pytest.raises(ConfigError, match=r"b.toml: extends: 'a.toml' extends itself"):
        load_config(tmp_path / "a.toml")


# ------------------------------------------------------------------ the other settings tables

def test_a_server_toml_that_is_not_utf8_is_one_line_naming_the_file(tmp_path):
    """Before: a UnicodeDecodeError traceback."""
    from taut.service.config import load_server_config

    path = tmp_path / "server.toml"
    path.write_bytes(b'bind = "tcp://127.0.0.1:5757"\n# \xff\n')
    with pytest.raises(ConfigError, match=rf"^{path}: not UTF-8 text"):
        load_server_config(path)
    path.write_text("[limits]\nsesions = 4\n")
    with pytest.raises(ConfigError, match=rf"^{path}: limits.sesions: unknown key, did you mean 'sessions'\?$"):
        load_server_config(path)
