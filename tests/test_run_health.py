"""A run that leaves the wrench-feasible workspace does not report success: the trajectory is checked before the
run (refused with the first time and pose where no tensions exist, exit 2, unless allowed), and a run whose ticks
after the transient have no verified allocation, or whose tracking leaves the controller's bound, is not healthy
(summary.json, a warning line, exit 1)."""

from __future__ import annotations

import json
import re
import tomllib

import numpy as np
import pytest

from taut.allocation.feasibility import tension_margin
from taut.cli import main
from taut.config import load_config, parse_config
from taut.errors import InfeasibleTrajectoryError
from taut.sim.closed_loop import build_scenario, run_closed_loop
from taut.sim.trajectory_check import CHECK_PERIOD, check_trajectory

#: A user's 8-cable robot (the cable robot simulator, 1000-14000 N) sent from the middle of its frame to
#: (1.7, 1.2, 2.8): inside the frame, outside the wrench-feasible workspace.
USER_ROBOT = """
[robot]
name = "cable_robot_simulator"
[trajectory]
kind = "waypoints"
times = [0.5, 2.5]
points = [[5.9, 7.7, 2.0, 0.0, 0.0, 0.0], [1.7, 1.2, 2.8, 0.0, 0.0, 0.0]]
[simulation]
duration = 3.0
"""


def _config(text: str, **overrides):
    return parse_config(tomllib.loads(text), "user.toml", overrides)


def _lp_margin(scenario, t: float) -> float:
    """The margin LP of the allocation layer at the reference of time t, written out here: W and the wrench of the
    inverse dynamics at the reference's pose, twist and acceleration."""
    from taut.robots import Pose

    reference = scenario.trajectory(t)
    wrench = scenario.plant.schedule.at(t).wrench(reference.position, reference.rotation, reference.twist,
                                                  reference.twist_rate)
    W = scenario.robot.structure_matrix(Pose(reference.position, reference.rotation))
    return tension_margin(W, wrench, scenario.t_min, scenario.t_max).margin


def test_the_users_waypoint_outside_the_workspace_is_refused_before_the_run_naming_time_and_pose():
    scenario = build_scenario(_config(USER_ROBOT))
    with pytest.raises(InfeasibleTrajectoryError) as refused:
        run_closed_loop(scenario)
    message = str(refused.value)
    found = re.search(r"at t = ([0-9.]+) s, pose x = ([-0-9.]+) m, y = ([-0-9.]+) m, z = ([-0-9.]+) m", message)
    assert found and "no tensions within 1000-14000 N" in message
    t = float(found.group(1))
    # the named instant has no tensions (an independent LP), the checked instant before it has
    assert _lp_margin(scenario, t) < 0.0 <= _lp_margin(scenario, t - CHECK_PERIOD)
    np.testing.assert_allclose([float(found.group(k)) for k in (2, 3, 4)], scenario.trajectory(t).position,
                               atol=5e-3)
    # the destination itself is outside: the last instant (at rest there, statics alone) too
    assert _lp_margin(scenario, 2.999) < 0.0


@pytest.mark.slow
def test_the_command_refuses_it_in_one_line_and_runs_it_when_asked(tmp_path, capsys):
    path = tmp_path / "user.toml"
    path.write_text(USER_ROBOT)
    out = tmp_path / "run"
    assert main(["simulate", str(path), "--out", str(out), "--quiet", "--no-plots"]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and error[0].startswith("taut: error: the trajectory leaves the wrench-feasible "
                                                   "workspace: at t = ")
    assert error[0].endswith("--allow-infeasible runs it anyway") and not out.exists()
    assert main(["simulate", str(path), "--out", str(out), "--quiet", "--no-plots", "--allow-infeasible"]) == 1
    printed = capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] and not summary["healthy"]
    assert summary["fraction_relaxed_after_transient"] > 0.3
    assert any("ticks after the transient" in reason and "relaxed" in reason for reason in summary["health_reasons"])
    warnings = [line for line in printed.err.splitlines() if line.startswith("taut simulate: warning: ")]
    assert len(warnings) == 1 + len(summary["health_reasons"])      # the check's, then one per reason
    assert "healthy: False" in printed.out


@pytest.mark.slow
def test_the_setting_and_the_keyword_allow_it_from_python():
    """1.6 s: the first infeasible instant is at 1.5 s."""
    config = _config(USER_ROBOT, **{"simulation.duration": 1.6})
    with pytest.raises(InfeasibleTrajectoryError):
        run_closed_loop(config)
    allowed = run_closed_loop(_config(USER_ROBOT, **{"simulation.duration": 1.6, "simulation.allow_infeasible": True}))
    keyword = run_closed_loop(config, allow_infeasible=True)
    for result in (allowed, keyword):
        assert result.completed and result.summary["n_ticks"] == 1600
    assert allowed.summary["fraction_relaxed"] == keyword.summary["fraction_relaxed"]
    # 0.6 s stays inside: nothing to refuse
    assert check_trajectory(build_scenario(_config(USER_ROBOT, **{"simulation.duration": 0.6}))).feasible


@pytest.mark.parametrize("name", ["crane-reduced", "cogiro-pick", "ipanema3-helix"])
def test_the_packaged_trajectories_pass_the_check_with_the_margins_an_lp_gives(name):
    """Every 10 ms of the packaged paths is feasible; the check's margins (the exact kernel) equal the allocation
    layer's margin LP at every 50th instant, for the rows the controller allocates (crane: psi_b dropped)."""
    scenario = build_scenario(load_config(name))
    check = check_trajectory(scenario)
    assert check.feasible and check.margin.min() > 100.0
    rows = scenario.metadata["controlled"]
    for k in range(0, len(check.times), 50):
        t = check.times[k]
        if name == "crane-reduced":
            from taut.analysis.feasibility import required_wrench

            x, xdot, xddot = scenario.trajectory(t)
            w = required_wrench(scenario.robot, x[None], xdot[None], xddot[None], [scenario.plant.ship.state(t)])[0]
            W = scenario.robot.structure_matrix(x)
            lp = tension_margin(W[rows], w[rows], scenario.t_min, scenario.t_max).margin
        else:
            lp = _lp_margin(scenario, t)
        assert check.margin[k] == pytest.approx(lp, rel=1e-6, abs=1e-6), (name, t)


@pytest.mark.slow
def test_paper_reduced_runs_as_it_asks_and_is_refused_without_its_setting():
    """The printed geometry cannot hold the trajectory with T >= 50 N from t = 0: the scenario says
    allow_infeasible to show that; without it the run is refused."""
    with pytest.raises(InfeasibleTrajectoryError, match=r"at t = 0\.000 s, pose y_b = 0\.35 m"):
        run_closed_loop(load_config("paper-reduced", {"simulation.allow_infeasible": False}))
    result = run_closed_loop(load_config("paper-reduced", {"simulation.duration": 0.2}))
    assert result.completed and result.summary["fraction_relaxed"] > 0.9


@pytest.mark.slow
def test_crane_reduced_is_healthy_its_relaxed_ticks_all_in_the_first_eighth_of_a_second():
    result = run_closed_loop(load_config("crane-reduced"))
    summary, log = result.summary, result.log
    assert result.completed and result.healthy and summary["health_reasons"] == []
    relaxed = log["t"][log["status"] == "relaxed"]
    assert summary["fraction_relaxed"] == pytest.approx(0.0061, abs=5e-4) and relaxed.max() < 0.125
    assert summary["fraction_optimal_after_transient"] == 1.0
    # the bound is the boundary layer over lambda (0.2 / 20) on the controlled coordinates, and holds
    assert summary["tracking_bound"] == {name: pytest.approx(0.01) for name in
                                         ("y_b", "z_b", "y_c", "z_c", "psi_c")}
    assert max(summary["tracking_max"][name] for name in summary["tracking_bound"]) < 0.01


@pytest.mark.slow
def test_a_payload_beyond_the_disturbance_bound_takes_the_tracking_out_of_the_boundary_layer():
    """cogiro-pick with a disturbance bound that leaves out the unknown payload (100 N instead of 1200 N): after
    the pick at 3 s the error leaves Phi / lambda = 5 mm, and the summary says so, as the log shows it."""
    config = load_config("cogiro-pick", {"simulation.duration": 4.0,
                                         "controller.disturbance_bound": [100.0] * 3 + [30.0] * 3})
    result = run_closed_loop(config)
    summary, log = result.summary, result.log
    after = log["t"] >= summary["transient_s"]
    worst_z = np.abs(log["tracking_error"][after, 2]).max()
    assert result.completed and not result.healthy and worst_z > 0.005
    assert summary["tracking_bound"]["z"] == pytest.approx(0.005)
    assert f"tracking error of z up to {worst_z:.3g} m after the transient, beyond the controller's bound 0.005 m" \
        in " ".join(summary["health_reasons"])
    # as packaged (Dbar covers the payload) the same 4 s are healthy
    packaged = run_closed_loop(load_config("cogiro-pick", {"simulation.duration": 4.0}))
    assert packaged.healthy and packaged.summary["tracking_max"]["z"] < 0.005


@pytest.mark.slow
def test_an_interrupted_run_is_judged_on_the_ticks_it_ran_and_a_diverged_one_is_not_healthy():
    ticks = iter(range(10_000))
    result = run_closed_loop(load_config("crane-reduced", {"simulation.duration": 2.0}),
                             stop=lambda: next(ticks) >= 800)
    assert result.interrupted and result.healthy
    diverged = run_closed_loop(load_config("paper-full"))
    assert not diverged.completed and not diverged.healthy
    assert diverged.summary["health_reasons"][0].startswith("stopped early: diverged at t = ")


def test_computed_torque_has_no_tracking_bound_to_leave():
    result = run_closed_loop(load_config("ipanema3-helix", {"simulation.duration": 0.6}))
    assert result.summary["tracking_bound"] == {} and result.healthy


@pytest.mark.slow
def test_psi_b_range_after_the_transient_is_the_logs_and_is_kept_beside_the_whole_runs():
    """crane-reduced's psi_b reaches -14.4 deg in its reaching transient (t ~ 0.4 s): the whole-run range shows
    it, the range after the 0.5 s transient does not."""
    result = run_closed_loop(load_config("crane-reduced", {"simulation.duration": 3.0}))
    summary, log = result.summary, result.log
    after = log["t"] >= summary["transient_s"]
    psi = np.degrees(log["psi_b"])
    assert summary["psi_b_range_deg"] == pytest.approx([psi.min(), psi.max()])
    assert summary["psi_b_range_deg_after_transient"] == pytest.approx([psi[after].min(), psi[after].max()])
    assert summary["psi_b_range_deg"][0] < -14.0 < summary["psi_b_range_deg_after_transient"][0]
