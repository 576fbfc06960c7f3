"""Scenario files: the packaged ones load, bad ones fail with the key path and what was expected."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from taut.config import ConfigError, load_config, packaged_scenarios, parse_config, scenario_path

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
    (lambda d: d["controller"].update(mode="half"), "controller.mode: Input should be 'full' or 'reduced'"),
    (lambda d: d["simulation"].update(control_rate=-1.0), "simulation.control_rate: Input should be greater than 0"),
    (lambda d: d["initial"].pop("x"), "initial.x: required key is missing"),
    (lambda d: d["ship"].update(y=[[0.05]]), "ship.y"),
    (lambda d: d["robot"].update(file="other.toml"), "exactly one of 'scenario'"),
    (lambda d: d["initial"].update(x=[9.0, 0.7, 0.0, 0.0, 1.5, 0.0]), "initial.x[0] = 9.0 lies outside"),
    (lambda d: d["allocation"].update(backend="interval") or d["controller"].update(mode="full"),
     "'interval' needs redundancy r = 1"),
    (lambda d: d["allocation"].update(backend="nosuch"), "allocation.backend: unknown back-end 'nosuch'"),
    (lambda d: d["allocation"].update(max_rate=float("inf")), "allocation.max_rate: Input should be a finite number"),
    (lambda d: d["controller"].update(rho=float("inf")), "controller.rho: Input should be a finite number"),
    (lambda d: d["controller"].update(eta=float("nan")), "controller.eta"),
    (lambda d: d["simulation"].update(control_rate=float("inf")), "simulation.control_rate: Input should be a finite"),
    (lambda d: d["initial"].update(xdot=float("inf")), "initial.xdot"),
    (lambda d: d["allocation"].update(options={"intervall": {"rule": "center"}}),
     "allocation.options: unknown back-end 'intervall'"),
    (lambda d: d["allocation"].update(max_rate=100.0) or d["simulation"].update(integrator="continuous"),
     "allocation.max_rate: a rate limit needs simulation.integrator"),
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
    with pytest.raises(ConfigError, match="simulation.duration: Input should be greater than 0"):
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
    """The configs' [trajectory] tables and the analyses' x_d (section 4) are the same signal."""
    import numpy as np

    from taut.analysis.trajectory import paper_desired_trajectory
    from taut.sim.closed_loop import build_scenario

    times = np.linspace(0.0, 20.0, 41)
    expected = paper_desired_trajectory(times)
    assert np.allclose(expected[0][0], [0.35, 0.55, 0.0, 0.0, 1.6, 0.0], rtol=0, atol=1e-15)
    for path in packaged_scenarios():
        trajectory = build_scenario(load_config(path.stem)).trajectory
        for k, t in enumerate(times):
            for got, want in zip(trajectory(t), expected):
                np.testing.assert_allclose(got, want[k], rtol=0, atol=1e-12)
