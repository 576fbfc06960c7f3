"""The packaged spatial scenarios (cogiro-pick, ipanema3-helix): their paths lie in the wrench-feasible workspace,
``taut simulate`` writes their summary and figures, and every bad input is refused naming its key."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

from taut.cli import main
from taut.config import load_config, parse_config, scenario_path
from taut.errors import ConfigError
from taut.sim.closed_loop import build_scenario
from taut.sim.log import load_log
from taut.sim.trajectory_check import check_trajectory


@pytest.mark.parametrize("name, margin", [("cogiro-pick", 100.0), ("ipanema3-helix", 500.0)])
def test_packaged_paths_are_wrench_feasible_with_their_accelerations_and_payload(name, margin):
    """Every 10 ms of the desired path: the wrench of the inverse dynamics at the reference's acceleration, with
    the payload while it is carried, has tensions within the robot's limits, at least ``margin`` N inside both
    (the check every run makes, taut.sim.trajectory_check: taut.workspace's certified capacity margin)."""
    scenario = build_scenario(load_config(name))
    check = check_trajectory(scenario)
    assert len(check.times) == round(scenario.duration * 100) + 1
    assert check.feasible
    assert check.margin.min() >= margin


@pytest.mark.slow
def test_simulate_a_spatial_scenario_writes_a_summary_consistent_with_its_log(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "cogiro-pick", "--duration", "0.6", "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    log = load_log(out)
    after = log["t"] >= summary["transient_s"]
    assert summary["completed"] and summary["n_ticks"] == 600 == len(log)
    assert summary["tracking_units"] == {"x": "m", "y": "m", "z": "m", "orientation": "rad"}
    error = np.abs(log["tracking_error"][after])
    assert np.allclose(list(summary["tracking_max"].values()), error.max(axis=0))
    assert np.allclose(list(summary["tracking_rms"].values()), np.sqrt(np.mean(error ** 2, axis=0)))
    assert np.allclose(summary["tension_min"], log["tensions"][after].min(axis=0))
    assert summary["fraction_optimal_after_transient"] == 1.0
    assert summary["ticks_below_t_min_after_transient"] == 0 == summary["ticks_above_t_max_after_transient"]
    assert summary["realtime_factor"] > 0 and summary["allocation_time_median_s"] > 0
    assert log.metadata["t_min"] == [100.0] * 8 and log.metadata["t_max"] == [5000.0] * 8
    # the orientation error is the angle of R R_d^T, from the logged quaternions
    from scipy.spatial.transform import Rotation
    angle = (Rotation.from_quat(log["quaternion"]) * Rotation.from_quat(log["quaternion_d"]).inv()).magnitude()
    assert np.allclose(angle, log["tracking_error"][:, 3], atol=1e-12)
    for figure in ("states.png", "tensions.png", "tracking.png", "scene.png"):
        assert (out / figure).stat().st_size > 10_000
    assert not (out / "psi_b.png").exists() and not (out / "null_space.png").exists()
    printed = capsys.readouterr()
    assert "tracking rms: x" in printed.out and "orientation" in printed.out
    assert printed.err.startswith("taut simulate: cogiro-pick (sliding-mode, back-end daqp, 0.6 s at 1000 Hz)")


def _cogiro(**changes) -> dict:
    with scenario_path("cogiro-pick").open("rb") as handle:
        data = tomllib.load(handle)
    for dotted, value in changes.items():
        table, _, key = dotted.rpartition(".")
        target = data
        for part in table.split(".") if table else []:
            target = target.setdefault(part, {})
        if value is None:
            target.pop(key, None)
        else:
            target[key] = value
    return data


NO_INERTIA = """kind = "spatial"
name = "bare"
[platform]
mass = 30.0
""" + "".join(f"""[[cables]]
name = "{k}"
frame_anchor = [{x}, {y}, {z}]
platform_anchor = [{0.1 * x:.2f}, {0.1 * y:.2f}, 0.0]
""" for k, (x, y, z) in enumerate([(-5, -5, 4), (5, -5, 4), (5, 5, 4), (-5, 5, 4), (-5, -5, 0.1), (5, -5, 0.1),
                                  (5, 5, 0.1), (-5, 5, 0.1)]))


@pytest.mark.parametrize("changes, expected", [
    ({"controller.kp": [100.0, 100.0, 100.0], "controller.law": "computed-torque", "controller.lambda": None,
      "controller.eta": None, "controller.boundary_layer": None, "controller.disturbance_bound": None},
     "controller.kp: expected 6 values (one per coordinate x, y, z, rx, ry, rz), got 3"),
    ({"controller.disturbance_bound": [1.0, 2.0]}, "controller.disturbance_bound: expected 6 values"),
    ({"trajectory.points": [[-2.0, -1.5, 2.0, 0.0, 0.0, 0.0]] * 4 + [[9.0, 1.5, 2.5, 0.0, 0.0, 0.5]] * 4},
     "trajectory.points[4][0]: x = 9 lies outside the workspace box [-7.4594, 7.5208]"),
    ({"trajectory.points": [[-2.0, -1.5, 2.0, 0.0, 0.0]] * 8}, "trajectory.points: expected 6 values"),
    ({"simulation.workspace_min": [-1.0, -1.0, 0.0], "simulation.workspace_max": [1.0, 1.0, 3.0]},
     "trajectory.points[0][0]: x = -2 lies outside the workspace box [-1, 1]"),
    ({"initial.x": [0.0, 0.0, 6.0, 0.0, 0.0, 0.0]}, "initial.x[2]: z = 6 lies outside the workspace box"),
    ({"initial.xdot": [0.0] * 5}, "initial.xdot: expected 6 values"),
    ({"controller.law": "dual-stage", "controller.lambda": None, "controller.eta": None,
      "controller.boundary_layer": None, "controller.disturbance_bound": None},
     "controller.law: 'dual-stage' is the paper's controller"),
    ({"trajectory": {"offset": [0.0] * 6, "amplitude": [0.0] * 6, "omega": [0.0] * 6}},
     "trajectory.kind: a spatial robot takes 'waypoints'"),
    ({"ship.y": [[0.05, 1.57]]}, "ship: a spatial robot's base moves by the [base] table"),
    ({"trajectory": {"kind": "helix", "center": [0.0, 0.0, 1.0], "radius": 9.0, "rise": 1.0, "turns": 1.0,
                     "duration": 5.0}},
     "trajectory.center[0]: x = -9 (the helix's lowest point along the axis) lies outside"),
])
def test_bad_spatial_scenarios_are_refused_naming_the_key(changes, expected):
    with pytest.raises(ConfigError) as error:
        build_scenario(parse_config(_cogiro(**changes), "cogiro.toml"))
    assert expected in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize("changes, expected", [
    ({"controller.law": "pid"}, "controller.law: expected one of 'computed-torque', 'sliding-mode', 'dual-stage' "
                                "(got 'pid')"),
    ({"controller.law": None}, "controller.lambda: unknown key for law = 'computed-torque', a key of "
                               "law = 'sliding-mode' and law = 'dual-stage'"),
    ({"controller.boundary_layer": 0.0}, "controller.boundary_layer: must be > 0"),
    ({"payload.place": 2.0}, "payload.place: 2.0 s must be > payload.pick = 3.0 s"),
    ({"payload.mass": -5.0}, "payload.mass: must be >= 0 kg"),
    ({"trajectory.times": [0.5, 2.5, 2.5, 5.5, 9.5, 11.5, 12.5, 14.5]}, "trajectory.times[2]: 2.5 s must be >"),
    ({"trajectory.kind": "spline"}, "trajectory.kind: expected one of 'sinusoid', 'waypoints', 'helix'"),
    ({"simulation.workspace_max": [1.0, 1.0, 1.0]}, "simulation.workspace_min: give both"),
    ({"robot.file": "x.toml"}, "robot: give exactly one of 'name'"),
])
def test_bad_settings_are_refused_when_read_naming_the_key(changes, expected):
    with pytest.raises(ConfigError) as error:
        parse_config(_cogiro(**changes), "cogiro.toml")
    assert expected in str(error.value)


def test_a_spatial_robot_without_inertia_is_refused_for_a_simulation(tmp_path, capsys):
    (tmp_path / "bare.toml").write_text(NO_INERTIA)
    scenario = tmp_path / "scenario.toml"
    scenario.write_text('[robot]\nfile = "bare.toml"\n[trajectory]\nkind = "waypoints"\ntimes = [0.0, 1.0]\n'
                        'points = [[0.0, 0.0, 2.0, 0.0, 0.0, 0.0], [0.5, 0.0, 2.0, 0.0, 0.0, 0.0]]\n')
    assert main(["simulate", str(scenario), "--quiet", "--no-plots", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "robot.file: robot 'bare' has no inertia (platform.inertia)" in err[0]
    assert "needs its inertia" in err[0]


@pytest.mark.parametrize("changes, expected", [
    ({"payload": {"mass": 5.0}}, "payload: a payload is carried by a spatial robot's platform"),
    ({"base": {"z": [[0.1, 1.0]]}}, "base: a planar robot's frame A moves by the [ship] table"),
    ({"trajectory": {"kind": "helix", "center": [0.0, 0.0, 1.0], "radius": 0.1, "rise": 0.1, "turns": 1.0,
                     "duration": 5.0}}, "trajectory.kind: a helix is a path of a spatial robot's platform"),
    ({"controller": {"law": "sliding-mode", "lambda": [1.0, 2.0]}},
     "controller.lambda: expected 6 values (one per state, as trajectory.offset), got 2"),
    ({"trajectory": {"kind": "waypoints", "times": [0.0, 1.0], "points": [[0.35, 0.55, 0.0, 0.0, 1.6, 0.0],
                                                                          [0.35, 0.55, 0.0, 0.0, 9.0, 0.0]]}},
     "trajectory.points[1][4]: z_c = 9 lies outside the workspace box [-1, 5]"),
])
def test_planar_scenarios_refuse_what_only_spatial_robots_have(changes, expected):
    with scenario_path("crane-reduced").open("rb") as handle:
        data = tomllib.load(handle)
    data.update(changes)
    with pytest.raises(ConfigError) as error:
        build_scenario(parse_config(data, "crane.toml"))
    assert expected in str(error.value)
