"""Smoke run of ``taut bench --quick`` (two back-ends): its JSON validates and its numbers make sense."""

from __future__ import annotations

import copy
import json

import jsonschema
import pytest

from taut.allocation.recommendation import recommendation_table
from taut.cli import main as taut_main
from taut.errors import ConfigError
from taut_bench.recommend import recommend
from taut_bench.report import write_report
from taut_bench.results import SCHEMA_VERSION, load, schema, validate
from taut_bench.suite import load_suite, packaged_suites

pytestmark = pytest.mark.integration

BACKENDS = ["daqp", "closed-form"]


@pytest.fixture(scope="module")
def quick_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    code = taut_main(["bench", "--quick", "--backends", *BACKENDS, "--out", str(out), "--no-progress"])
    assert code == 0
    return out, json.loads((out / "results.json").read_text())


def test_quick_results_validate_against_the_documented_schema(quick_results):
    out, results = quick_results
    validate(results)
    assert (out / "report.md").read_text().startswith("# taut benchmark report")
    for name in ("time_per_backend.png", "time_vs_accuracy.png", "success_rate.png"):
        assert (out / name).stat().st_size > 1000


def test_quick_results_have_every_set_and_exact_backends_agree_with_the_lp(quick_results):
    _, results = quick_results
    assert {s["name"] for s in results["sets"]} == {"crane-trajectory", "paper-trajectory", "static-grid",
                                                     "n+2", "random-dense", "spatial-8"}
    assert results["settings"]["backends"] == BACKENDS
    assert results["runs"], "no runs"
    for run in results["runs"]:
        summary = run["summary"]
        assert summary["false_solved"] == 0, run["backend"]
        assert summary["agreement_rate"] == 1.0, (run["set"], run["backend"], summary["outcomes"])
        if summary["lp_feasible"]:
            assert summary["success_rate"] == 1.0, (run["set"], run["backend"], summary["outcomes"])
            assert summary["gap_max"] <= 1e-6
        for raw in summary["raw"].values():
            # the raw solver and taut solved the same problem
            if raw["max_difference"] is not None:
                assert raw["max_difference"] <= 1e-6, (run["set"], run["backend"])
        columns = run["problems"]
        assert len({len(columns[key]) for key in ("index", "status", "outcome", "time_us", "gap")}) == 1


def test_closed_form_is_not_run_on_redundancy_two(quick_results):
    _, results = quick_results
    closed_form = [run for run in results["runs"] if run["backend"] == "closed-form"]
    assert not any(run["set"] == "n+2" for run in closed_form if run["problems"]["index"])
    random_dense = next(run for run in closed_form if run["set"] == "random-dense")
    assert "2x4" in random_dense["summary"]["skipped_groups"]


def test_fast_path_ratios_are_measured_side_by_side(quick_results):
    _, results = quick_results
    fast = results["fast_path"]
    # both back-ends are exact by their registry capabilities (an active-set solver, a closed form)
    names = {entry["backend"] for entry in fast["exact"]}
    assert names == set(BACKENDS) and fast["persistent"] == []
    assert all(results["capabilities"][name]["exact"] for name in names)
    for entry in fast["exact"]:
        assert entry["raw"] == "daqp"
        assert entry["ratio"] == pytest.approx(entry["taut_median_us"] / entry["raw_median_us"], rel=1e-3)
        # counted by the bench's own re-check against the exact reference, not by the allocator's status
        assert entry["optimal"] == entry["problems"] and entry["raw_failures"] == 0
    assert fast["fastest_exact"] in BACKENDS
    assert fast["lean"]["backend"] == fast["fastest_exact"] and fast["lean"]["optimal"] == fast["problems"]
    budgets = {profile["backend"]: profile["median_us"] for profile in fast["profiles"]}
    assert set(budgets) == {fast["fastest_exact"], "daqp"}   # the fastest and the default
    # daqp does not report m itself: its null-space info is measured (solve with it minus without)
    nullspace = "null-space info (solve minus solve with null_space_info=False)"
    assert budgets["daqp"][nullspace] is not None
    # the closed form reports the m interval itself: nothing to attribute to the allocator's null-space info
    if "closed-form" in budgets:
        assert budgets["closed-form"][nullspace] is None


def test_a_results_file_of_another_layout_is_refused_at_its_version(quick_results, tmp_path):
    older = copy.deepcopy(quick_results[1])
    older["schema_version"] = SCHEMA_VERSION - 1
    (tmp_path / "results.json").write_text(json.dumps(older))
    with pytest.raises(jsonschema.ValidationError) as raised:
        load(tmp_path / "results.json")
    assert list(raised.value.absolute_path) == ["schema_version"]


def test_the_recommendation_picks_among_the_backends_that_solved_every_problem(quick_results):
    _, results = quick_results
    by_class = {(entry.redundancy, entry.objective): entry for entry in recommend(results).entries}
    assert {objective for _, objective in by_class} == {"2-norm"}   # neither back-end declares another
    for redundancy in ("2", ">2"):   # closed-form takes r <= 1 only
        entry = by_class[(redundancy, "2-norm")]
        assert entry.success_rate == 1.0 and entry.control_loop.backend == entry.analysis.backend == "daqp"
    one = by_class[("1", "2-norm")]
    assert one.success_rate == 1.0 and one.unsolved == 0 and one.lp_feasible > 0
    assert one.control_loop.warm and not one.analysis.warm   # the crane's ticks are a sequence
    assert one.control_loop.raw == one.analysis.raw == "daqp"   # both are timed beside daqp.solve
    # one refuted claim takes a back-end out, however fast it is
    for use in ("control_loop", "analysis"):
        chosen = getattr(one, use).backend
        tampered = copy.deepcopy(results)
        run = next(run for run in tampered["runs"] if run["backend"] == chosen and run["set"] == "crane-trajectory"
                   and run["mode"] == "warm")
        run["problems"]["outcome"][3] = "false-solved"
        again = {(entry.redundancy, entry.objective): entry for entry in recommend(tampered).entries}
        assert getattr(again[("1", "2-norm")], use).backend == ({"daqp", "closed-form"} - {chosen}).pop()


def test_the_report_leads_with_the_recommendation(quick_results):
    report = write_report(quick_results[1])
    assert report.index("## Recommendation") < report.index("# Appendix") < report.index("## Headline")
    assert recommendation_table(recommend(quick_results[1])) in report


def test_the_packaged_suites_load_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert packaged_suites() == ["full", "quick"]
    quick = load_suite("quick")
    assert quick.name == "quick" and quick.closed_loop.backends
    assert load_suite("full").backends == "all"
    with pytest.raises(ConfigError, match=r"quikc: no such file, and not a packaged suite, did you mean 'quick'\? "
                                          r"\(known: full, quick\)"):
        load_suite("quikc")


def test_batch_agrees_with_per_call_allocation(quick_results):
    _, results = quick_results
    batch = results["batch"]
    assert batch["size"] == 10000 and batch["shape"] == [5, 6]
    assert batch["agreement_compared"] > 0
    assert batch["agreement_status_mismatches"] == 0
    assert batch["agreement_max_relative"] <= 1e-9


def test_an_unknown_backend_name_is_an_error_not_a_silent_skip(tmp_path, capsys):
    code = taut_main(["bench", "--quick", "--backends", "osqpp", "--out", str(tmp_path), "--no-progress"])
    assert code == 2
    assert "unknown back-end 'osqpp'" in capsys.readouterr().err


def test_an_unusable_out_folder_is_refused_before_the_run(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    code = taut_main(["bench", "--quick", "--backends", "closed-form", "--out", str(blocker / "sub"),
                      "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err
    assert f"--out {blocker / 'sub'}: cannot write there" in err and len(err.strip().splitlines()) == 1


def test_results_that_break_the_schema_are_kept_aside_with_the_path_and_exit_1(quick_results, tmp_path,
                                                                               monkeypatch, capsys):
    broken = copy.deepcopy(quick_results[1])
    broken["runs"][0]["summary"]["success_rate"] = 1.5
    monkeypatch.setattr("taut_bench.engine.run_suite", lambda *args, **kwargs: broken)
    code = taut_main(["bench", "--quick", "--backends", "closed-form", "--out", str(tmp_path), "--no-progress"])
    assert code == 1
    err = capsys.readouterr().err
    assert "runs/0/summary/success_rate" in err
    assert json.loads((tmp_path / "results.invalid.json").read_text()) == broken   # nothing of the run is lost
    assert not (tmp_path / "results.json").exists()


def test_the_report_follows_the_capabilities_and_what_was_not_measured(quick_results):
    results = copy.deepcopy(quick_results[1])
    results["capabilities"]["closed-form"]["optimizer"] = False   # as if it were a selection rule
    results["fast_path"] = None
    results["unavailable_sets"] = {"static-grid": "MissingDependencyError: needs a package"}
    validate(results)
    report = write_report(results)
    assert "† `closed-form` (" in report and "is not an optimiser" in report
    assert any(line.startswith("| `closed-form` †") for line in report.splitlines())
    assert not any(line.startswith("| `qpsolvers:daqp` †") for line in report.splitlines())
    assert "Not measured: the fast path replays the `crane-trajectory` set" in report
    assert "Problem sets left out: `static-grid` (MissingDependencyError: needs a package)" in report


def test_a_requested_backend_that_is_not_available_is_an_error(tmp_path, capsys):
    code = taut_main(["bench", "--quick", "--backends", "closed-form", "qpsolvers:daqpp", "--out", str(tmp_path),
                      "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err
    assert "--backends: 'qpsolvers:daqpp' not available on this machine" in err
    assert "qpsolvers solver 'daqpp'" in err and len(err.strip().splitlines()) == 1   # the registry's reason
    assert not (tmp_path / "results.json").exists()


@pytest.mark.parametrize("corrupt", ["drop_false_solved", "unknown_outcome", "rate_above_one", "extra_key",
                                     "loop_without_ticks", "loop_feasible_above_one", "loop_unknown_field",
                                     "loop_psi_range_of_three", "set_marked_pending"])
def test_the_schema_rejects_a_corrupted_quick_result(quick_results, corrupt):
    results = copy.deepcopy(quick_results[1])
    run, loop = results["runs"][0], results["closed_loop"]["runs"][0]
    assert "error" not in loop
    if corrupt == "drop_false_solved":
        del run["summary"]["false_solved"]
    elif corrupt == "unknown_outcome":
        run["problems"]["outcome"][0] = "solved"
    elif corrupt == "rate_above_one":
        run["summary"]["agreement_rate"] = 1.5
    elif corrupt == "extra_key":
        results["speedup"] = 2.0
    elif corrupt == "loop_without_ticks":
        del loop["ticks"]
    elif corrupt == "loop_feasible_above_one":
        loop["fraction_feasible"] = 1.2
    elif corrupt == "loop_unknown_field":
        loop["fraction_feasibel"] = 0.9
    elif corrupt == "loop_psi_range_of_three":
        loop["psi_b_range_deg"] = [-1.0, 0.0, 1.0]
    else:
        results["sets"][0]["pending"] = False
    validate(quick_results[1])   # the uncorrupted copy passes
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(results, schema())


def test_redraw_draws_the_plots_of_a_results_file_again(quick_results, tmp_path, capsys):
    """``--redraw`` runs nothing: the four plots come from the results file; a file that is not one is a usage
    error naming the option."""
    out, _ = quick_results
    assert taut_main(["bench", "--redraw", str(out / "results.json"), "--out", str(tmp_path / "again")]) == 0
    drawn = sorted(path.name for path in (tmp_path / "again").iterdir())
    assert drawn == ["success_rate.png", "time_per_backend.png", "time_vs_accuracy.png", "time_vs_cables.png"]
    bad = tmp_path / "results.json"
    bad.write_text('{"schema_version": 0}')
    capsys.readouterr()
    assert taut_main(["bench", "--redraw", str(bad)]) == 2
    assert f"--redraw {bad}: not a results file of this bench" in capsys.readouterr().err
