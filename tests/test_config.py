"""Scenario files: the packaged ones load, bad ones fail with the key path and what was expected."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from taut.config import load_config, packaged_scenarios, parse_config, scenario_path
from taut.errors import ConfigError, UnsupportedProblemError

REPO = Path(__file__).resolve().parents[1]


def _crane_reduced() -> dict:
    with scenario_path("crane-reduced").open("rb") as handle:
        return tomllib.load(handle)


def test_packaged_scenarios_load_and_match_the_top_level_configs():
    names = {p.stem for p in packaged_scenarios()}
    assert {"paper-full", "paper-reduced", "crane-full", "crane-reduced"} <= names
    for path in packaged_scenarios():
        config = load_config(path.stem)
        assert config.name == path.stem
        top = REPO / "configs" / path.name
        assert top.read_bytes() == path.read_bytes()
    assert load_config().name == "crane-reduced"       # the default scenario


def test_full_scenarios_are_unbounded_and_reduced_ones_are_not():
    for name in ("paper-full", "crane-full"):
        config = load_config(name)
        assert config.controller.mode == "full" and config.allocation.t_min == float("-inf")
    for name in ("paper-reduced", "crane-reduced"):
        config = load_config(name)
        assert config.controller.mode == "reduced" and config.allocation.t_min == 50.0


@pytest.mark.parametrize("mutate, expected", [
    (lambda d: d["controller"].update(lamda=3.0), "controller.lamda: unknown key"),
    (lambda d: d.update(extra_table={}), "extra_table: unknown key"),
    (lambda d: d["controller"].update(eta="fast"), "controller.eta"),
    (lambda d: d["controller"].update({"lambda": [1.0] * 5}), "controller.lambda: expected 6 values"),
    (lambda d: d["allocation"].update(t_min=10.0, t_max=5.0), "t_min (10.0 N) must be <= t_max (5.0 N)"),
    (lambda d: d["controller"].update(mode="half"), "controller.mode: expected 'full' or 'reduced'"),
    (lambda d: d["simulation"].update(control_rate=-1.0), "simulation.control_rate: must be > 0"),
    (lambda d: d.pop("trajectory"), "trajectory: required key is missing"),
    (lambda d: d["ship"].update(y=[[0.05]]), "ship.y"),
    (lambda d: d["robot"].update(file="other.toml"), "robot: give exactly one of 'name' (a packaged robot), 'file'"),
    (lambda d: d["allocation"].update(backend="nosuch"), "allocation.backend: unknown back-end 'nosuch'"),
    (lambda d: d["allocation"].update(max_rate=float("inf")), "allocation.max_rate: expected a finite number"),
    (lambda d: d["controller"].update(rho=float("inf")), "controller.rho: expected a finite number"),
    (lambda d: d["controller"].update(eta=float("nan")), "controller.eta"),
    (lambda d: d["simulation"].update(control_rate=float("inf")), "simulation.control_rate: expected a finite"),
    (lambda d: d["initial"].update(xdot=float("inf")), "initial.xdot"),
    (lambda d: d["allocation"].update(max_rate=True), "allocation.max_rate: expected a number"),
    (lambda d: d["allocation"].update(rtol_bound="1e-6"), "allocation.rtol_bound: expected a number"),
    (lambda d: d["controller"].update(gravity_compensation=1), "controller.gravity_compensation"),
    (lambda d: d["allocation"].update(max_rate=100.0) or d["simulation"].update(integrator="continuous"),
     "allocation.max_rate: a rate limit needs simulation.integrator"),
    (lambda d: d["trajectory"]["omega"].__setitem__(1, 1e160), "trajectory.omega[1]: 1e+160 rad/s with amplitude"),
])
def test_invalid_settings_name_the_key_path(mutate, expected):
    data = _crane_reduced()
    mutate(data)
    with pytest.raises(ConfigError) as error:
        parse_config(data, "scenario.toml")
    message = str(error.value)
    assert message.startswith("scenario.toml: ")
    assert expected in message
    assert "\n" not in message


def test_overrides_are_validated_like_the_file():
    assert load_config("crane-reduced", {"simulation.duration": 2.5}).simulation.duration == 2.5
    with pytest.raises(ConfigError, match="simulation.duration: must be > 0 s"):
        load_config("crane-reduced", {"simulation.duration": -2.0})


def test_unreadable_files_are_config_errors(tmp_path):
    broken = tmp_path / "broken.toml"
    broken.write_text("[robot\nscenario = 'crane'\n")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_config(broken)
    with pytest.raises(ConfigError, match="no such file, and not a packaged scenario"):
        load_config(tmp_path / "missing.toml")


def test_relative_paths_resolve_against_the_file(tmp_path):
    data = _crane_reduced()
    config = parse_config(data, str(tmp_path / "sub" / "scenario.toml"))
    assert config.resolve("ship.csv") == tmp_path / "sub" / "ship.csv"


def test_packaged_scenarios_follow_the_papers_desired_trajectory():
    """The paper's configs' [trajectory] tables and the analyses' x_d (section 4) are the same signal."""
    import numpy as np

    from taut.analysis.trajectory import paper_desired_trajectory
    from taut.sim.closed_loop import build_scenario

    times = np.linspace(0.0, 20.0, 41)
    expected = paper_desired_trajectory(times)
    assert np.allclose(expected[0][0], [0.35, 0.55, 0.0, 0.0, 1.6, 0.0], rtol=0, atol=1e-15)
    paper = [path for path in packaged_scenarios() if load_config(path.stem).robot.scenario is not None]
    assert len(paper) == 4
    for path in paper:
        trajectory = build_scenario(load_config(path.stem)).trajectory
        for k, t in enumerate(times):
            for got, want in zip(trajectory(t), expected):
                np.testing.assert_allclose(got, want[k], rtol=0, atol=1e-12)


def test_an_initial_state_outside_the_box_is_refused_when_the_scenario_is_built():
    """The box and the initial state (given, or the trajectory's at t = 0) meet when the robot is known."""
    from taut.sim.closed_loop import build_scenario

    config = load_config("crane-reduced", {"initial.x": [9.0, 0.7, 0.0, 0.0, 1.5, 0.0]})
    with pytest.raises(ConfigError, match=r"initial.x\[0\]: y_b = 9 lies outside the workspace box \[-3, 3\]"):
        build_scenario(config)


@pytest.mark.parametrize("overrides, error, expected", [
    ({"allocation.backend": "interval", "controller.mode": "full"}, UnsupportedProblemError,
     "allocation.backend: back-end 'interval' solves r = 1, this problem has r = 0"),
    ({"allocation.backend": "interval", "allocation.options": {"rul": "center"}}, ConfigError,
     "allocation.options: unknown option 'rul' for back-end 'interval'"),
    ({"allocation.backend": "qpsolvers:nosuch"}, ConfigError, "allocation.backend: qpsolvers solver 'nosuch'"),
])
def test_backend_problems_are_refused_when_the_scenario_is_built(overrides, error, expected):
    from taut.sim.closed_loop import build_scenario

    with pytest.raises(error, match=expected):
        build_scenario(load_config("crane-reduced", overrides))


def test_every_allocator_setting_can_be_set_from_the_scenario_file():
    from taut.allocation.allocator import AllocatorConfig
    from taut.sim.closed_loop import build_scenario

    settings = {"max_rate": 40.0, "rtol_residual": 1e-7, "rtol_bound": 1e-8, "null_space_info": False,
                "time_limit": 0.5, "fallback": "none", "backend": "osqp", "options": {"eps_abs": 1e-10},
                "rtol_gap": 1e-7}
    assert set(settings) == set(AllocatorConfig.model_fields)
    allocator = build_scenario(load_config("crane-reduced", {f"allocation.{k}": v for k, v in settings.items()})
                               ).allocator
    assert (allocator.max_rate, allocator.rtol_residual, allocator.rtol_bound, allocator.null_space_info,
            allocator.fallback, allocator.backend_name, allocator.time_limit, allocator.rtol_gap) == (
        40.0, 1e-7, 1e-8, False, "none", "osqp", 0.5, 1e-7)
    assert allocator.backend.settings["eps_abs"] == 1e-10


def test_a_new_backend_from_the_command_line_drops_the_files_options(tmp_path):
    text = scenario_path("crane-reduced").read_text().replace(
        'backend = "daqp"', 'backend = "osqp"\noptions = { eps_abs = 1e-10 }')
    (tmp_path / "osqp.toml").write_text(text)
    assert load_config(tmp_path / "osqp.toml").allocation.options == {"eps_abs": 1e-10}
    assert load_config(tmp_path / "osqp.toml", {"allocation.backend": "qpsolvers:daqp"}).allocation.options == {}
    kept = load_config(tmp_path / "osqp.toml", {"allocation.backend": "clarabel",
                                                "allocation.options.max_iter": 50})
    assert kept.allocation.options == {"eps_abs": 1e-10, "max_iter": 50}


def test_a_scenario_extends_another_and_overrides_only_what_it_names(tmp_path):
    child = tmp_path / "mine.toml"
    child.write_text('extends = "crane-reduced"\n[allocation]\nt_min = 80.0\n[simulation]\nduration = 3.0\n')
    config, base = load_config(child), load_config("crane-reduced")
    assert config.allocation.t_min == 80.0 and config.simulation.duration == 3.0
    assert config.name == "" and config.source == str(child)
    assert config.controller == base.controller and config.trajectory == base.trajectory
    assert config.simulation.control_rate == base.simulation.control_rate
    assert config.allocation.backend == base.allocation.backend
    grandchild = tmp_path / "deeper" / "again.toml"
    grandchild.parent.mkdir()
    grandchild.write_text('extends = "../mine.toml"\n[controller]\nrho = 5.0\n')
    deeper = load_config(grandchild)
    assert deeper.controller.rho == 5.0 and deeper.allocation.t_min == 80.0
    loop = tmp_path / "loop.toml"
    loop.write_text('extends = "loop.toml"\n')
    with pytest.raises(ConfigError, match="extends itself"):
        load_config(loop)
    child.write_text('extends = "no-such-base"\n')
    with pytest.raises(ConfigError, match="not a packaged scenario"):
        load_config(child)


def test_a_base_scenarios_relative_paths_stay_relative_to_the_base(tmp_path):
    base_dir = tmp_path / "base"
    base_dir.mkdir()
    text = scenario_path("crane-reduced").read_text()
    (base_dir / "ship.csv").write_text("t,y,z,psi\n0,0,0,0\n1,0,0,0\n")
    (base_dir / "base.toml").write_text(text.replace("[ship]", '[ship]\ncsv = "ship.csv"'))
    (tmp_path / "child.toml").write_text('extends = "base/base.toml"\n')
    config = load_config(tmp_path / "child.toml")
    assert config.resolve(config.ship.csv) == base_dir / "ship.csv"


def test_errors_from_command_line_overrides_name_the_flag_not_the_file():
    with pytest.raises(ConfigError) as error:
        load_config("crane-reduced", {"simulation.duration": -2.0}, {"simulation.duration": "--duration -2"})
    assert str(error.value).startswith("--duration -2: simulation.duration: must be > 0")
