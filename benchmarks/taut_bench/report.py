"""``report.md`` from a results dict: the recommendation on the first page, then the measurements as an
appendix (the run, the headline, the fast path, the tables of every set, best first)."""

from __future__ import annotations

from typing import Any

import numpy as np

from taut.allocation.recommendation import RULE, provenance_line, recommendation_table
from taut_bench.metrics import AGREEING, FEASIBLE_ANSWERS
from taut_bench.recommend import recommend
from taut_bench.summary import run_label

#: Objectives in the order the tables list them.
OBJECTIVE_ORDER = ("2-norm", "1-norm", "inf-norm", "max-margin", "p-norm")


def _rules(results: dict[str, Any]) -> dict[str, str]:
    """Back-ends of the run that are not optimisers (registry capability ``optimizer``), with their description."""
    return {name: found["description"] for name, found in results["capabilities"].items() if not found["optimizer"]}


def _rule_notes(results: dict[str, Any], backends: list[str], full: bool = True) -> list[str]:
    """Footnotes for the back-ends among ``backends`` that are not optimisers (their cells carry a †).

    The full note goes under the headline table; the per-set tables get a short one referring to it.
    """
    rules = _rules(results)
    names = [name for name in dict.fromkeys(backends) if name in rules]
    if not names:
        return []
    if full:
        notes = [f"† `{name}` ({rules[name]}) is not an optimiser: it is scored on feasibility (verified feasible "
                 "answers over LP-feasible problems) and on status agreement with the LP, not on success; its "
                 "max gap is its distance from the 2-norm optimum." for name in names]
        return [*notes, ""]
    return [f"† {', '.join(f'`{name}`' for name in names)}: not an optimiser, scored on feasibility (see the note "
            "under the headline table).", ""]


def _name(results: dict[str, Any], backend: str) -> str:
    return f"`{backend}` †" if backend in _rules(results) else f"`{backend}`"


def _success(results: dict[str, Any], backend: str, value: float | None) -> str:
    """The success rate, "–" for a back-end that does not optimise (it has none to speak of)."""
    return "–" if backend in _rules(results) else _pct(value)


def _num(value: Any, digits: int = 3) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def _tol(value: float) -> str:
    """A tolerance as people write it: 1e-6, not 1e-06."""
    return f"{value:g}".replace("e-0", "e-")


def _pct(value: float | None) -> str:
    return "–" if value is None else f"{100.0 * value:.1f} %"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines + [""]


def _machine(results: dict[str, Any]) -> list[str]:
    """Where and with what the run ran: the first section of the appendix."""
    machine = results["machine"]
    versions = ", ".join(f"{name} {version}" for name, version in results["versions"].items() if version)
    source = results.get("source") or {}
    source_line = f"- source: commit {source['commit']}" if source.get("commit") else \
        "- source: an installed taut (not a git checkout)"
    if source.get("modified"):
        source_line += f", with uncommitted changes in {', '.join(source['modified'])}"
    return [
        "## The run", "",
        f"- created: {results['created']}; command: `{results['command']}`",
        f"- machine: {machine['cpu']}, {machine['cores']} logical cores, {machine['os']}, "
        f"Python {machine['python']}; load average at start {_num_list(machine.get('load_average'))}, "
        f"at end {_num_list(machine.get('load_average_end'))}",
        "- the machine may be shared with other jobs: absolute times are this machine's at this moment; "
        "the taut/raw ratios are measured interleaved call by call and are the robust figures",
        f"- versions: {versions}",
        source_line,
        f"- exact reference optimum from: {', '.join(results['reference']['solvers'])}"
        + "".join(f"; {name} left out ({why})" for name, why in results["reference"]["left_out"].items()),
        f"- run time of the whole suite: {results.get('wall_time_s', 0.0):.0f} s", "",
    ]


def _recommendation(results: dict[str, Any]) -> list[str]:
    """The first page: which back-end for which redundancy and objective, in a control loop and for analysis."""
    recommendation = recommend(results)
    rules = _rules(results)
    lines = [f"# taut benchmark report — suite `{results['settings']['suite']}`", "",
             f"From {provenance_line(recommendation)}.", "",
             "## Recommendation", "",
             RULE, ""]
    lines += recommendation_table(recommendation).splitlines() + [""]
    by_class: dict[str, set[str]] = {}
    for entry in recommendation.entries:
        by_class.setdefault(entry.redundancy, set()).update(entry.sets)
    lines += ["The problems of each class come from: " + "; ".join(
        f"r {'>' if redundancy.startswith('>') else '='} {redundancy.lstrip('>')}: "
        f"{', '.join(f'`{name}`' for name in sorted(names))}" for redundancy, names in by_class.items()) + ". "
        "The back-ends run one after the other: their times carry the machine's load of their moment (above); "
        "the taut/raw ratios of the appendix, measured call by call, are the robust figures."]
    if rules:
        lines += ["", "Not candidates: " + ", ".join(f"`{name}`" for name in rules) + " do not optimise (their "
                  "answers are feasible, never optimal; the appendix scores them on feasibility)."]
    incomplete = list(dict.fromkeys(name.split(" on ")[0] for name in results["unavailable"]))
    if incomplete:
        lines += ["", "Not measured in full (stopped by their time budget or an error, the reasons under "
                  "\"Back-ends left out\" below; the problems they did not run count as not solved): "
                  + ", ".join(f"`{name}`" for name in incomplete) + "."]
    lines += ["", "The same table is what `taut backends --recommend` prints (from the committed full run's "
              "`recommendation.json`, packaged with taut) and what docs/backends.md shows.", "",
              "# Appendix: the measurements", ""]
    return lines


def _num_list(values: list[float] | None) -> str:
    return "–" if not values else "/".join(f"{v:.2f}" for v in values)


def headline(results: dict[str, Any]) -> list[str]:
    """Per back-end totals over every set (cold start) and the fast-path figures, in a few lines.

    Parameters
    ----------
    results : dict
        The bench's results (``results.json``).

    Returns
    -------
    list of str
        The lines.
    """
    totals: dict[tuple[str, str], dict[str, Any]] = {}
    for run in results["runs"]:
        if run["mode"] != "cold":
            continue
        entry = totals.setdefault((run["backend"], run["objective"]),
                                  {"problems": 0, "feasible": 0, "optimal": 0, "verified": 0, "agree": 0, "false": 0,
                                   "flagged": 0, "missed": 0, "unverified": 0, "crane": None})
        summary, outcomes = run["summary"], run["summary"]["outcomes"]
        entry["problems"] += summary["problems"]
        entry["feasible"] += summary["lp_feasible"]
        entry["optimal"] += outcomes["optimal"]
        entry["verified"] += sum(outcomes.get(outcome, 0) for outcome in FEASIBLE_ANSWERS)
        entry["agree"] += sum(outcomes.get(outcome, 0) for outcome in AGREEING)
        entry["unverified"] += outcomes.get("unverified", 0)
        entry["false"] += summary["false_solved"]
        entry["flagged"] += outcomes["flagged"]
        entry["missed"] += outcomes["missed"] + outcomes["failed"]
        if run["set"] == "crane-trajectory":
            entry["crane"] = summary["time_us"]["median"]
    rules = _rules(results)
    rows = sorted(totals.items(), key=lambda item: (OBJECTIVE_ORDER.index(item[0][1]), item[0][0] in rules,
                                                    -item[1]["optimal"] / max(1, item[1]["feasible"]),
                                                    item[1]["crane"] or float("inf")))
    lines = ["## Headline", "",
             "Totals over every set, cold start (each problem once per back-end and objective; the problems a "
             "back-end does not take — a redundancy, an objective, an infinite bound — are skipped). Optimisers "
             "run each objective they declare on the sets' problems (the quadratic terms belong to the 2-norm and "
             "are dropped for the others); a method that does not optimise runs once, on the 2-norm problems. "
             "Verified optimal: the bench's check of residual, bounds and objective gap to the exact optimum of "
             "that objective; verified feasible: residual and bounds.", ""]
    lines += _table(["back-end", "objective", "problems", "verified optimal / LP-feasible",
                     "verified feasible / LP-feasible", "status agrees with LP", "false solved", "flagged inaccurate",
                     "missed or failed", "crane-trajectory median µs"],
                    [[_name(results, name), objective, str(e["problems"]),
                      "–" if name in rules else f"{e['optimal']}/{e['feasible']}", f"{e['verified']}/{e['feasible']}",
                      f"{e['agree']}/{e['problems']}", str(e["false"]), str(e["flagged"]), str(e["missed"]),
                      _num(e["crane"])] for (name, objective), e in rows])
    lines += _rule_notes(results, [name for (name, _), _ in rows])
    unverified = {f"{name} ({objective})" if objective != "2-norm" else name: e["unverified"]
                  for (name, objective), e in rows if e["unverified"]}
    if unverified:
        lines += ["Claimed optima the bench could not check (no exact reference optimum for the problem; "
                  "counted as agreeing with the LP, not as a success): "
                  + ", ".join(f"`{name}` {count}" for name, count in unverified.items()) + ".", ""]
    fast = results["fast_path"]
    if fast is not None and fast["exact"] + fast["persistent"]:
        lines += ["Per control tick on `crane-trajectory` (warm, through `Allocator.solve`, verification "
                  "included; in brackets the solver called directly): "
                  + "; ".join(f"`{e['backend']}` {_num(e['taut_median_us'])} µs ({e['raw']} {_num(e['raw_median_us'])})"
                              for e in _by_time(fast)) + ".", ""]
    batch = results["batch"]
    lines += [f"`allocate_batch`: {_num(batch['us_per_problem'])} µs per 5×6 problem in a batch of "
              f"{batch['size']} (median; fastest call {_num(batch.get('us_per_problem_min'))} µs), max relative "
              f"difference to per-call {_num(batch['agreement_max_relative'])}.", ""]
    return lines


def _by_time(fast: dict[str, Any]) -> list[dict[str, Any]]:
    """The fast path's exact and persistent entries, fastest first."""
    return sorted(fast["exact"] + fast["persistent"], key=lambda entry: entry["taut_median_us"])


def _fast_path(results: dict[str, Any]) -> list[str]:
    fast = results["fast_path"]
    lines = ["## Fast path: the crane's control ticks", ""]
    if fast is None:
        return lines + ["Not measured: the fast path replays the `crane-trajectory` set, which this run did not "
                        "build (see the sets and those left out).", ""]
    capabilities = results["capabilities"]
    lines.append(f"The {fast['problems']} ticks of the `{fast['set']}` set (the crane's 5×6 closed loop, r = 1) in "
                 f"order, warm started as in a control loop, {fast['repeats']} passes. Each back-end made for a "
                 "control loop (exact: closed forms and active-set solvers; persistent: a solver workspace kept "
                 "between ticks) runs through `Allocator.solve` — verification included — interleaved call by "
                 "call with a solver called directly: the exact ones beside `daqp.solve` (the fastest exact solver "
                 "a hand-written controller would call), the persistent ones beside their own solver's "
                 "update-and-solve. Per tick = median over the ticks; overhead = median through taut / median "
                 "raw; optimal = answers the bench re-checked as the exact optimum. Absolute µs are this "
                 "machine's at this moment, the overhead is what transfers.")
    lines.append("")
    rows = []
    for entry in _by_time(fast):
        found = capabilities.get(entry["backend"], {})
        kind = ", ".join(word for word, flag in (("exact", found.get("exact")), ("persistent", found.get("persistent")))
                         if flag) or "–"
        raw_text = entry["raw"] + (f" (raised on {entry['raw_failures']} ticks: {entry['raw_error']})"
                                   if entry.get("raw_failures") else "")
        rows.append([f"`{entry['backend']}`", kind, _num(entry["taut_median_us"]), _num(entry["taut_p99_us"]),
                     raw_text, _num(entry["raw_median_us"]), _num(entry["ratio"]),
                     f"{entry['optimal']}/{entry['problems']}"])
    lines += _table(["back-end", "kind", "per tick µs", "p99 µs", "solver called directly", "its median µs",
                     "overhead ×", "optimal"], rows)
    ticked = sorted(fast.get("per_tick", []), key=lambda entry: entry["taut_median_us"])
    if ticked:
        lines += ["The same, each call building its problem from the arrays first "
                  "(`allocator.solve(AllocationProblem(W, w, t_min, t_max, terms=[QuadraticTerm(a, b, rho)]))`, "
                  "a control tick as a controller writes it, the problem's checks and factorisation included):", ""]
        lines += _table(["back-end", "per tick µs", "p99 µs", "solver called directly", "its median µs",
                         "ratio ×", "optimal"],
                        [[f"`{e['backend']}`", _num(e["taut_median_us"]), _num(e["taut_p99_us"]), e["raw"],
                          _num(e["raw_median_us"]), _num(e["ratio"]), f"{e['optimal']}/{e['problems']}"]
                         for e in ticked])
    if "fastest_exact" in fast:
        fastest = next(entry for entry in fast["exact"] if entry["backend"] == fast["fastest_exact"])
        text = (f"Fastest exact back-end on these ticks: `{fastest['backend']}`, {_num(fastest['taut_median_us'])} µs "
                f"per tick ({fastest['optimal']}/{fastest['problems']} optimal), against "
                f"{_num(fastest['raw_median_us'])} µs for `daqp.solve` alone (×{_num(fastest['ratio'])}).")
        lean = fast.get("lean")
        if lean:
            text += (f" With `Allocator(\"{lean['backend']}\", null_space_info=False)` (no m interval and m in "
                     f"`result.info`), measured again beside `daqp.solve`: {_num(lean['taut_median_us'])} µs against "
                     f"{_num(lean['raw_median_us'])} µs (×{_num(lean['ratio'])}).")
        lines += [text, ""]
    profiles = fast.get("profiles", [])
    if profiles:
        lines += ["### Time budget of one tick", "",
                  "Median µs per call of each part, every part a public call timed on its own: the problem the "
                  "caller builds, the QP assembly, the back-end object (`allocator.backend`), the solver called "
                  "directly on the same QP, the verification, and `Allocator.solve` with and without "
                  "`null_space_info` (timed alternately; their difference is the r = 1 null-space info, – where "
                  "the back-end reports it itself).", ""]
        parts = list(dict.fromkeys(part for profile in profiles for part in profile["median_us"]))
        header = ["part"] + [f"`{profile['backend']}`" + (f" (raw: {profile['raw']})" if "raw" in profile else "")
                             for profile in profiles]
        lines += _table(header, [[part] + [_num(profile["median_us"].get(part)) for profile in profiles]
                                 for part in parts])
        for profile in profiles:
            lines.append(f"Top of a cProfile of `Allocator.solve` with `{profile['backend']}` (own time; the "
                         "profiler's overhead inflates functions called often):")
            lines.append("")
            lines += _table(["function", "calls", "own µs/solve", "cumulative µs/solve"],
                            [[f"`{row['function']}`", str(row["calls"]), _num(row["own_us_per_solve"]),
                              _num(row["cumulative_us_per_solve"])] for row in profile["cprofile_top"][:10]])
    if fast.get("unavailable"):
        lines.append("Not measured: " + "; ".join(f"`{k}` ({v})" for k, v in fast["unavailable"].items()))
        lines.append("")
    return lines


def _batch(results: dict[str, Any]) -> list[str]:
    batch = results["batch"]
    lines = ["## Batched allocation", ""]
    lines.append(f"`allocate_batch` on {batch['size']} crane static-grid problems ({batch['shape'][0]}×"
                 f"{batch['shape'][1]} + ψ_b term): {_num(batch['us_per_problem'])} µs per problem, median of "
                 f"{batch['repeats']} calls (fastest call {_num(batch.get('us_per_problem_min'))} µs; absolute, no "
                 "raw call to interleave with); "
                 f"agreement with per-call `closed-form` on {batch['agreement_compared']} sampled optimal "
                 f"problems: max relative difference {_num(batch['agreement_max_relative'])} "
                 f"(≤ {_tol(batch['agreement_rtol'])}: {'met' if batch['agreement_met'] else '**missed**'}), "
                 f"status mismatches {batch['agreement_status_mismatches']}.")
    lines.append("")
    lines += _table(["function (cProfile of one batch call, own time)", "calls", "own µs/problem",
                     "cumulative µs/problem"],
                    [[f"`{row['function']}`", str(row["calls"]), _num(row["own_us_per_problem"]),
                      _num(row["cumulative_us_per_problem"])] for row in batch.get("cprofile_top", [])[:10]])
    return lines


def _set_tables(results: dict[str, Any]) -> list[str]:
    lines = ["## Per problem set", "",
             "Success = verified optimal (bench check of residual, bounds and objective gap ≤ 1e-6 to the exact "
             "optimum of the run's objective) over LP-feasible problems (– for a method that does not optimise); "
             "feasible = verified feasible answers (residual and bounds) over LP-feasible problems; "
             "agreement = status matches the HiGHS feasibility LP; "
             "false solved = claimed optimal or feasible on an LP-infeasible problem or with tensions that fail "
             "the check. "
             "Times per call through `Allocator.solve`: a problem's time is the median of its passes; median, "
             "p99 and shifted geometric mean (shift 10 µs, the formula of qpbenchmark, in µs, not divided by the "
             "best back-end's) are over the problems of the set; raw = the solver called directly in the same "
             "run, interleaved; ratio = median taut / median raw; max step = the largest tension change between "
             "ticks of a sequence, TV = the total variation per tick (Σ over cables of |ΔT|). Rows sorted by "
             "objective, success, then median time.", ""]
    for problem_set in results["sets"]:
        name = problem_set["name"]
        lines.append(f"### `{name}`")
        lines.append("")
        lines.append(f"{problem_set['description']}. {problem_set['problems']} problems "
                     f"({problem_set['lp_feasible']} LP-feasible), shapes {', '.join(problem_set['shapes'])}, "
                     f"seed {problem_set['seed']}.")
        if problem_set["note"]:
            lines.append(f"Note: {problem_set['note']}")
        lines.append("")
        for mode in ("cold", "warm"):
            runs = [run for run in results["runs"] if run["set"] == name and run["mode"] == mode]
            if not runs:
                continue
            rules = _rules(results)
            runs.sort(key=lambda run: (OBJECTIVE_ORDER.index(run["objective"]), run["backend"] in rules,
                                       -(run["summary"]["success_rate"] or 0.0),
                                       run["summary"]["time_us"]["median"] or float("inf")))
            rows = []
            for run in runs:
                summary = run["summary"]
                raw_cells = "; ".join(f"{raw_name} {_num(raw['time_us']['median'])} µs (×{_num(raw['ratio'])})"
                                      for raw_name, raw in summary["raw"].items())
                rows.append([_name(results, run["backend"]), run["objective"],
                             _success(results, run["backend"], summary["success_rate"]),
                             _pct(summary["feasibility_rate"]), _pct(summary["agreement_rate"]),
                             str(summary["false_solved"]), str(summary["outcomes"]["flagged"]),
                             _num(summary["time_us"]["median"]), _num(summary["time_us"]["p99"]),
                             _num(summary["time_us"]["sgm"]), raw_cells or "–", _num(summary["residual_max"]),
                             _num(summary["gap_max"]), _by_group(summary["max_step"]),
                             _by_group(summary["total_variation_per_tick"])])
            lines.append(f"{mode} start" + (" (sequence groups, no reset between ticks)" if mode == "warm" else
                                            " (reset before every problem)"))
            lines.append("")
            lines += _table(["back-end", "objective", "success", "feasible", "agreement", "false solved", "flagged",
                             "median µs", "p99 µs", "sgm µs", "raw median (ratio)", "max residual", "max gap",
                             "max step N", "TV N/tick"], rows)
            lines += _rule_notes(results, [run["backend"] for run in runs], full=False)
    return lines


def _by_group(values: dict[str, float | None]) -> str:
    """A per-group figure: the value alone for one group, ``group value`` pairs for several, – for none."""
    if not values:
        return "–"
    return ", ".join(_num(value) if len(values) == 1 else f"{group} {_num(value)}" for group, value in values.items())


def _continuity(results: dict[str, Any]) -> list[str]:
    """Tension continuity along the sequences (warm runs): largest step and total variation per tick."""
    rules = _rules(results)
    rows = []
    for run in results["runs"]:
        if run["mode"] != "warm":
            continue
        summary = run["summary"]
        for group, step in summary["max_step"].items():
            rows.append((run["set"], group, run["backend"], run["objective"], summary["feasibility_rate"], step,
                         summary["total_variation_per_tick"].get(group), summary["time_us"]["median"]))
    if not rows:
        return []
    rows.sort(key=lambda row: (row[0], row[1], OBJECTIVE_ORDER.index(row[3]), row[5]))
    lines = ["## Tension continuity along the sequences", "",
             "Warm runs, ticks in order. Largest step = max over ticks of ‖T_k − T_(k−1)‖∞ (N); TV = Σ over "
             "ticks and cables of |T_k − T_(k−1)|, divided by the ticks (N per tick). An LP optimum is a vertex "
             "of the feasible set and may jump from one vertex to another between ticks; the 2-norm optimum and "
             "the polygon's centroid move continuously with the problem. Steps include the ticks a back-end did "
             "not answer (their fallback tensions).", ""]
    lines += _table(["set", "group", "back-end", "objective", "feasible", "largest step N", "TV N/tick",
                     "median µs"],
                    [[set_name, group, f"`{backend}`" + (" †" if backend in rules else ""), objective,
                      _pct(feasible), _num(step), _num(tv), _num(median)]
                     for set_name, group, backend, objective, feasible, step, tv, median in rows])
    return lines


def _cold_vs_warm(results: dict[str, Any]) -> list[str]:
    """Median time and largest tension step, cold against warm, on the sequence sets."""
    rows = []
    for warm in (run for run in results["runs"] if run["mode"] == "warm"):
        cold = next((run for run in results["runs"] if run["mode"] == "cold" and run["set"] == warm["set"]
                     and run["backend"] == warm["backend"] and run["objective"] == warm["objective"]), None)
        if cold is None:
            continue
        groups = {warm["groups"][g] for g in warm["problems"]["group"]}
        cold_times = [t for t, g in zip(cold["problems"]["time_us"], cold["problems"]["group"])
                      if cold["groups"][g] in groups]
        cold_median = float(np.median(cold_times)) if cold_times else None
        warm_median = warm["summary"]["time_us"]["median"]
        rows.append((warm["set"], _label(warm), cold_median, warm_median,
                     max(warm["summary"]["max_step"].values(), default=None),
                     max(cold["summary"]["max_step"].values(), default=None)))
    if not rows:
        return []
    rows.sort(key=lambda row: (row[0], row[3] or float("inf")))
    lines = ["## Cold against warm start (sequences)", "",
             "Same ticks, same back-end: reset before every tick (cold) or carried over (warm). The largest "
             "tension step max_k ‖T_k − T_(k−1)‖∞ (N) is a property of the sequence of optima when every "
             "answer is optimal and the optimum unique (the 2-norm); it differs between back-ends only where some "
             "ticks are not, and for an LP between the vertices the solvers pick.", ""]
    lines += _table(["set", "back-end", "cold median µs", "warm median µs", "warm/cold", "max step warm N",
                     "max step cold N"],
                    [[name, backend, _num(cold), _num(warm),
                      _num(warm / cold) if cold and warm else "–", _num(step_warm), _num(step_cold)]
                     for name, backend, cold, warm, step_warm, step_cold in rows])
    return lines


def _label(run: dict[str, Any]) -> str:
    """A run's back-end in code face, with its objective when that is not the 2-norm."""
    label = run_label(run)
    return f"`{run['backend']}`" + label[len(run["backend"]):]


def _scaling(results: dict[str, Any]) -> list[str]:
    """Median time per call by number of cables on random-dense (how each back-end scales)."""
    buckets = ((2, 4), (5, 8), (9, 12), (13, 24))
    rows = []
    for run in results["runs"]:
        if run["set"] != "random-dense" or run["mode"] != "cold":
            continue
        sizes = [int(run["groups"][group].split("x")[1]) for group in run["problems"]["group"]]
        cells = []
        for low, high in buckets:
            columns = run["problems"]
            times = [t for t, n, feasible in zip(columns["time_us"], sizes, columns["lp_feasible"])
                     if feasible and low <= n <= high]
            cells.append(_num(float(np.median(times))) if times else "–")
        rows.append([_label(run), *cells])
    if not rows:
        return []
    rows.sort(key=lambda row: float(row[-1]) if row[-1] != "–" else float("inf"))
    lines = ["## Scaling with the number of cables (`random-dense`, cold, median µs, LP-feasible problems)", "",
             "Infeasible problems are left out here: taut's LP confirmation (~1.5 ms) would hide the solvers.", ""]
    return lines + _table(["back-end", *[f"n = {low}…{high}" for low, high in buckets]], rows)


def _per_group(results: dict[str, Any], set_name: str = "n+2") -> list[str]:
    """Median and p99 through taut and the first raw call's median, per group of ``set_name`` (cold)."""
    runs = [run for run in results["runs"] if run["set"] == set_name and run["mode"] == "cold"]
    if not runs:
        return []
    groups = list(dict.fromkeys(group for run in runs for group in run["groups"]))
    rows = []
    for run in sorted(runs, key=lambda run: run["summary"]["time_us"]["median"] or float("inf")):
        cells = [_label(run)]
        columns = run["problems"]
        raw_name = run["raw_names"][0] if run["raw_names"] else None
        for group in groups:
            if group not in run["groups"]:
                cells.append("–")
                continue
            g = run["groups"].index(group)
            picks = [k for k, value in enumerate(columns["group"]) if value == g]
            times = np.array([columns["time_us"][k] for k in picks])
            text = f"{_num(float(np.median(times)))} / {_num(float(np.percentile(times, 99)))}"
            if raw_name is not None:
                raw = np.array([columns["raw_time_us"][raw_name][k] for k in picks], dtype=float)
                raw = raw[np.isfinite(raw)]
                if raw.size:
                    text += f" (raw {_num(float(np.median(raw)))}, ×{_num(float(np.median(times) / np.median(raw)))})"
            cells.append(text)
        rows.append(cells)
    lines = [f"## `{set_name}` per group (cold; median / p99 µs through taut, raw = first raw call's median)", ""]
    return lines + _table(["back-end", *groups], rows)


def _closed_loop(results: dict[str, Any]) -> list[str]:
    loop = results["closed_loop"]
    lines = ["## Closed loop", ""]
    lines.append(f"Scenario `{loop['scenario']}`, {loop['duration_s']} s simulated per back-end. Allocation share "
                 "= time inside `Allocator.solve` (verification included) / wall time of the loop; solver share = "
                 "the back-end calls alone (`AllocationResult.solve_time`).")
    lines.append("")
    rows = []
    for run in loop["runs"]:
        if "error" in run:
            rows.append([f"`{run['backend']}`", run["error"], "", "", "", "", "", ""])
            continue
        rms = run["tracking_rms"] or {}
        rms_text = ", ".join(f"{k} {_num(v)}" for k, v in rms.items() if k != "psi_b")
        psi = run["psi_b_range_deg"]
        rows.append([f"`{run['backend']}`", rms_text, "–" if psi is None else f"{psi[0]:.1f} … {psi[1]:.1f}",
                     _pct(run["fraction_feasible"]), _pct(run["allocation_share"]), _pct(run["solver_share"]),
                     _num(run["allocation_median_us"]), _num(run["realtime_factor"])])
    lines += _table(["back-end", "tracking RMS (m, rad)", "ψ_b range °", "ticks feasible", "allocation share",
                     "solver share",
                     "solve median µs", "real-time factor"], rows)
    if loop.get("left_out"):
        lines += ["Not run in the loop: " + "; ".join(f"`{k}` ({v})" for k, v in loop["left_out"].items()), ""]
    return lines


def write_report(results: dict[str, Any]) -> str:
    """The markdown report of ``results``.

    Parameters
    ----------
    results : dict
        A results dict (``results.json``).
    """
    lines = _recommendation(results) + _machine(results)
    settings = results["settings"]
    if settings["skipped_backends"] or results["unavailable"]:
        skipped = {**settings["skipped_backends"], **results["unavailable"]}
        lines += ["Back-ends left out: " + "; ".join(f"`{k}` ({v})" for k, v in skipped.items()), ""]
    if results["unavailable_sets"]:
        lines += ["Problem sets left out: " + "; ".join(f"`{k}` ({v})" for k, v in results["unavailable_sets"].items()),
                  ""]
    lines += (headline(results) + _fast_path(results) + _batch(results) + _set_tables(results) + _continuity(results)
              + _cold_vs_warm(results)
              + _per_group(results) + _scaling(results) + _closed_loop(results))
    lines += ["Plots next to this file: `time_per_backend.png`, `time_vs_accuracy.png`, `success_rate.png`, "
              "`time_vs_cables.png`.", ""]
    return "\n".join(lines)
