# %% [markdown]
# # Reading a `taut bench` result
#
# `taut bench` (the taut-bench distribution in `benchmarks/`) runs every back-end on six problem sets and
# writes `results.json` (machine, solver versions, settings, what each back-end can do, and per-problem raw
# figures; its schema ships with the bench, `taut_bench/schema.json`), `recommendation.json`, `report.md`
# and PNG plots. This notebook loads a result, shows its recommendation and plots it:
#
# * the full report committed under `benchmarks/results/` when the repository has one;
# * otherwise a fresh `taut bench --quick` run into a temporary folder (about half a minute; without the
#   `paper-trajectory` set, whose all-infeasible problems would double that).
#
# Problem sets: `crane-trajectory` and `paper-trajectory` (the 5×6 problems, with the ψ_b term, recorded
# tick by tick from closed-loop runs: sequences, so warm starts and continuity matter), `static-grid`
# (static wrench feasibility over a grid of C positions of the crane), `n+2` (redundancy 2: a planar
# 4-cable point mass, 2×4, and a spatial 8-cable robot, 6×8, along trajectories and at random poses) and
# `random-dense` (random feasible and infeasible problems from 2×2 to 6×24), `spatial-8` (the 8-cable spatial
# robots along a circle). Times are in µs.

# %%
# %matplotlib inline
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from taut.allocation.recommendation import recommendation_table
from taut_bench.recommend import recommend
from taut_bench.results import load


def show_table(headers, rows):
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    display(Markdown("\n".join(lines)))


def committed_results_folder(start=Path.cwd()):
    """benchmarks/results of the checkout this notebook runs in, or None (an installed taut has none)."""
    for folder in (start, *start.parents):
        if (folder / "benchmarks" / "results").is_dir():
            return folder / "benchmarks" / "results"
    return None


def committed_full_report(folder):
    """The newest committed results.json(.gz) of a full (not --quick) run, read and validated, or None.

    `load` validates against the schema (a file of another schema version is refused).
    """
    candidates = []
    paths = sorted([*folder.glob("**/results.json"), *folder.glob("**/results.json.gz")]) if folder else []
    for path in paths:
        results = load(path)
        if not results["settings"]["quick"]:
            candidates.append((results["created"], str(path), results))
    return max(candidates)[1:] if candidates else (None, None)

# %%
source, results = committed_full_report(committed_results_folder())
if source is None:
    out = Path(tempfile.mkdtemp(prefix="taut-bench-"))
    # paper-trajectory is left out: every one of its problems is infeasible (notebook 01), so each call
    # ends in taut's LP and least-squares fallback, and it would take half of the quick suite's time.
    command = [sys.executable, "-m", "taut.cli", "bench", "--quick", "--no-plots", "--no-progress",
               "--sets", "crane-trajectory", "static-grid", "n+2", "random-dense", "--out", str(out)]
    print("no committed full report: running", " ".join(command[2:]))
    completed = subprocess.run(command, capture_output=True, text=True)
    print(completed.stdout[-500:], completed.stderr[-2000:])
    completed.check_returncode()
    source = out / "results.json"
    results = load(source)     # raises if the file does not match the schema
machine = results["machine"]
print(f"loaded {source}\nsuite {results['settings']['suite']!r}, created {results['created']}, "
      f"{results['wall_time_s']:.0f} s of benchmarking\nmachine: {machine['cpu']}, {machine['cores']} cores, "
      f"Python {machine['python']}, load average at start {machine['load_average']}")
print("versions:", ", ".join(f"{k} {v}" for k, v in results["versions"].items() if v))
if results["unavailable"]:
    print("unavailable back-ends:", results["unavailable"])
if results["unavailable_sets"]:
    print("problem sets that could not be built here:", results["unavailable_sets"])

# %% [markdown]
# ## Which back-end to use
#
# The report's first page, made from these results (`taut_bench.recommend.recommend`; the committed full
# run's is what `taut backends --recommend` prints): per redundancy r = n − m and objective, among the
# optimisers with the best success rate and no false "solved", the one with the lowest p99 time per call
# for a control loop, and the one with the lowest mean time over every problem (infeasible ones included)
# for analysis. Median µs per call through `Allocator.solve`, the solver called directly in brackets.

# %%
display(Markdown(recommendation_table(recommend(results))))

# %% [markdown]
# ## How to read the metrics
#
# For every (problem set, back-end, start mode) the result holds one *run*: per-problem columns and a
# summary. The bench has its own exact reference for every problem (the lowest verified objective of two
# active-set solvers called directly, quadprog and DAQP, and for redundancy ≤ 1 taut's closed form; their
# spread is in `reference_spread_max`) and its own verdict of feasibility (an LP, HiGHS).
#
# * **outcome** of one problem: `optimal` (verified: residual and bounds within 1e-6 relative, objective
#   at most 1e-6 relative above the exact optimum), `suboptimal` (feasible but farther above it),
#   `unverified` (feasible, but no exact reference optimum could be computed to check it), `false-solved` (taut's
#   answer says optimal although the LP says infeasible or the bench's checks fail — the dangerous one: the
#   allocator's own verification let it through), `infeasible` (correctly reported on an LP-infeasible
#   problem), `flagged` (taut marked the answer `inaccurate`: it caught a solver's claim — safe, not
#   useful), `missed` (reported infeasible or failed on a feasible problem), `failed` (reported failed on an
#   infeasible one).
# * **success rate** = optimal / LP-feasible problems; **agreement** = share of problems whose status
#   matches the LP's verdict. A back-end that is not an optimiser (registry capability `optimizer`, in
#   `results["capabilities"]`; here the paper's `interval` rule) has a success rate that only counts the
#   ticks where its choice happens to be the QP's optimum (its other feasible answers are `suboptimal`);
#   agreement is the figure that judges it.
# * **time** per call through taut (`Allocator.solve`, verification included): median, p99 and the
#   shifted geometric mean **sgm** = exp(mean log(t + s)) − s with the shift s of `settings.time_shift_us`
#   (qpbenchmark's formula: robust to a few slow outliers without hiding them like the median does; kept
#   in µs here, where qpbenchmark divides it by the best solver's). Each problem's time is the median of
#   its passes; median, p99 and sgm are over the problems of a set.
# * **raw** time: the same solver called directly on the same problem, interleaved call by call with the
#   taut call; the **ratio** taut/raw is taut's overhead and is robust to the machine's load, while the
#   absolute times are this machine's at that moment (the load average is recorded).
# * **max step**: on sequences, the largest |T_k − T_{k−1}| (N) — continuity of the tensions.
# * **cold** runs reset the allocator before every problem; **warm** runs feed a sequence in order.

# %%
runs = results["runs"]
sets = [s["name"] for s in results["sets"]]
backends = [b for b in results["settings"]["backends"] if any(r["backend"] == b for r in runs)]
palette = plt.cm.tab20(np.linspace(0.0, 1.0, 20)) if len(backends) > 10 else [f"C{k}" for k in range(10)]
colour = {backend: palette[k % len(palette)] for k, backend in enumerate(backends)}


def run_of(set_name, backend, mode=None):
    """The warm run of a sequence set when there is one, else the cold run (or the mode asked for)."""
    matches = [r for r in runs if r["set"] == set_name and r["backend"] == backend]
    if mode is not None:
        matches = [r for r in matches if r["mode"] == mode]
    matches.sort(key=lambda r: r["mode"] != "warm")
    return matches[0] if matches else None


for s in results["sets"]:
    rows = []
    for backend in backends:
        run = run_of(s["name"], backend)
        if run is None:
            continue
        summary = run["summary"]
        time = summary["time_us"]
        rate = "–" if summary["success_rate"] is None else f"{summary['success_rate']:.1%}"
        rows.append((time["sgm"] or np.inf, backend, run["mode"], rate, f"{summary['agreement_rate']:.1%}",
                     summary["false_solved"], summary["outcomes"]["flagged"], f"{time['median']:.3g}",
                     f"{time['p99']:.3g}", f"{time['sgm']:.3g}", f"{summary['residual_max'] or 0:.1e}",
                     f"{summary['gap_max'] or 0:.1e}"))
    display(Markdown(f"### `{s['name']}`: {s['description']}"))
    show_table(["back-end", "mode", "success", "agreement", "false solved", "flagged", "median µs", "p99 µs",
                "sgm µs", "max residual", "max gap"], [row[1:] for row in sorted(rows)])

# %% [markdown]
# ## Time per back-end and set
#
# Bars: median time per call; whiskers up to the p99. Log scale: the back-ends span three orders of
# magnitude. A missing bar means the back-end does not apply to that set (`interval` and `closed-form`
# need redundancy ≤ 1).

# %%
fig, ax = plt.subplots(figsize=(max(12, 0.7 * len(backends)), 4.5))
width = 0.8 / len(sets)
for j, set_name in enumerate(sets):
    medians, p99s, positions = [], [], []
    for i, backend in enumerate(backends):
        run = run_of(set_name, backend)
        if run is None or run["summary"]["time_us"]["median"] is None:
            continue
        medians.append(run["summary"]["time_us"]["median"])
        p99s.append(run["summary"]["time_us"]["p99"])
        positions.append(i + (j - len(sets) / 2 + 0.5) * width)
    ax.bar(positions, medians, width, label=set_name)
    ax.errorbar(positions, medians, yerr=[np.zeros(len(medians)), np.subtract(p99s, medians)], fmt="none",
                ecolor="k", elinewidth=0.6, capsize=1.5)
ax.set_xticks(range(len(backends)), backends, rotation=30, ha="right")
ax.set(yscale="log", ylabel="time per call through taut (µs)", title="median (bar) and p99 (whisker)")
ax.legend(fontsize=8, ncol=len(sets))
ax.grid(axis="y", alpha=0.3)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## Success, and time against accuracy
#
# Left: success rate per set and back-end (blank: not applicable, or no LP-feasible problem in the set —
# `paper-trajectory`, when present, has none, see notebook 01). Right: each run as a point, median time against its
# largest objective gap to the exact optimum; fast and exact is the bottom-left corner.

# %%
fig, (left, right) = plt.subplots(1, 2, figsize=(14, 4.5), gridspec_kw={"width_ratios": [1, 1.2]})
grid = np.full((len(sets), len(backends)), np.nan)
for j, set_name in enumerate(sets):
    for i, backend in enumerate(backends):
        run = run_of(set_name, backend)
        if run is not None and run["summary"]["success_rate"] is not None:
            grid[j, i] = run["summary"]["success_rate"]
image = left.imshow(grid, vmin=0, vmax=1, cmap="RdYlGn", aspect="auto")
for (j, i), value in np.ndenumerate(grid):
    if np.isfinite(value):
        left.text(i, j, f"{value:.0%}", ha="center", va="center", fontsize=7)
left.set_xticks(range(len(backends)), backends, rotation=40, ha="right", fontsize=8)
left.set_yticks(range(len(sets)), sets)
left.set_title("success rate (verified optimal / LP-feasible)")
fig.colorbar(image, ax=left)

for backend in backends:
    points = [(r["summary"]["time_us"]["median"], max(r["summary"]["gap_max"], 1e-17))
              for r in runs if r["backend"] == backend and r["summary"]["gap_max"] is not None]
    if points:
        right.scatter(*zip(*points), label=backend, s=25, color=colour[backend])
right.axhline(results["settings"]["tolerances"]["gap"], color="r", ls="--", lw=0.8, label="gap tolerance")
right.set(xscale="log", yscale="log", xlabel="median time per call (µs)", ylabel="max relative objective gap",
          title="time against accuracy (one point per set and mode)")
right.legend(fontsize=7, ncol=2)
right.grid(alpha=0.3)
plt.tight_layout()
plt.show()

# %% [markdown]
# A point above the red line is a run with at least one answer farther than 1e-6 from the optimum. For
# `interval` that is by design: the paper's rule chooses m by its own criterion (ψ̈_b towards a target),
# not by minimising the QP's objective, so its "gap" measures how different its choice is.
#
# ## Sequences: per-tick time and continuity
#
# On `crane-trajectory` the problems are consecutive ticks of one closed loop. Per tick: the time
# (warm started) and the tension step |T_k − T_{k−1}| of the `SHOWN` back-ends with the smallest sgm on
# that set, and the paper's `interval` rule.

# %%
SHOWN = 7
warm_runs = {b: run_of("crane-trajectory", b, "warm") for b in backends}
warm_runs = {b: r for b, r in warm_runs.items() if r is not None}
ranked = sorted(warm_runs, key=lambda b: warm_runs[b]["summary"]["time_us"]["sgm"] or np.inf)
shown = ranked[:SHOWN] + [b for b in ("interval",) if b in warm_runs and b not in ranked[:SHOWN]]
fig, (top, bottom) = plt.subplots(2, 1, figsize=(12, 6), sharex=True)
for backend in shown:
    problems = warm_runs[backend]["problems"]
    top.semilogy(problems["index"], problems["time_us"], lw=0.8, label=backend, color=colour[backend])
    steps = np.array([np.nan if s is None else s for s in problems["step"]], dtype=float)
    bottom.semilogy(problems["index"], steps, lw=0.8, color=colour[backend])
top.set(ylabel="time per call (µs)", title="crane-trajectory, warm start")
top.legend(fontsize=7, ncol=4)
bottom.set(xlabel="tick", ylabel="max_i |T_k - T_(k-1)| (N)")
for ax in (top, bottom):
    ax.grid(alpha=0.3)
plt.tight_layout()
plt.show()

# %% [markdown]
# Spikes in time are usually ticks where a solver needed many iterations or failed and taut had to
# confirm with its LP; spikes in the step are ticks where a back-end's answer jumped (the `interval` rule
# switching ends of its interval, or a flagged tick replaced by a feasible point).
#
# ## The fast path: which back-end for a control loop, and batched allocation
#
# The crane's recorded ticks in order, warm started: each back-end made for a control loop (exact, or
# persistent: registry capabilities) through `Allocator.solve`, interleaved call by call with a solver
# called directly — the exact ones beside `daqp.solve`, the persistent ones beside their own solver's
# update-and-solve. Bars: median time per tick through taut; dots: the solver called directly. The gap
# between them is what taut adds (QP assembly, verification, the result).

# %%
fast = results["fast_path"]
if fast is None:
    print("this run did not build the crane-trajectory set, so there is no fast-path section")
else:
    entries = sorted(fast["exact"] + fast["persistent"], key=lambda e: e["taut_median_us"])
    fig, ax = plt.subplots(figsize=(9, 3.5))
    positions = range(len(entries))
    ax.bar(positions, [e["taut_median_us"] for e in entries],
           color=["C0" if results["capabilities"][e["backend"]]["exact"] else "C1" for e in entries],
           label="through Allocator.solve (blue: exact, orange: persistent)")
    raw_points = [(k, e["raw_median_us"]) for k, e in enumerate(entries) if e["raw_median_us"] is not None]
    ax.scatter(*zip(*raw_points), color="k", zorder=3, label="the solver called directly")
    ax.set_xticks(positions, [f"{e['backend']}\n({e['raw']})" for e in entries], fontsize=8)
    ax.set(yscale="log", ylabel="median µs per tick", title=f"{fast['set']}: {fast['problems']} ticks, warm")
    ax.legend(fontsize=8)
    plt.tight_layout()
    plt.show()
    print("verified optimal (the bench's re-check against the exact reference):",
          ", ".join(f"{e['backend']} {e['optimal']}/{e['problems']}" for e in entries))

batch = results["batch"]
print(f"allocate_batch: {batch['us_per_problem']:.3g} µs per {batch['shape'][0]}x{batch['shape'][1]} problem in "
      f"batches of {batch['size']}; agreement with the per-call closed form on "
      f"{batch['agreement_compared']} problems: max relative difference {batch['agreement_max_relative']:.2g}")

# %% [markdown]
# Where the time of one tick goes, for the fastest exact back-end, the default one and the fastest
# persistent one (median µs of each part, every part a public call: the problem the caller builds,
# `problem.qp()`, `allocator.backend.solve(qp)`, the solver called directly, the verification, and
# `Allocator.solve` with and without `null_space_info`):

# %%
profiles = fast.get("profiles", []) if fast is not None else []
if profiles:
    parts = list(profiles[0]["median_us"])
    show_table(["part"] + [p["backend"] for p in profiles],
               [[part] + ["–" if p["median_us"].get(part) is None else f"{p['median_us'][part]:.3g}"
                          for p in profiles] for part in parts])

# %% [markdown]
# ## Scaling with the number of cables (`random-dense`)

# %%
dense = next(s for s in results["sets"] if s["name"] == "random-dense")
fig, ax = plt.subplots(figsize=(10, 4))
for backend in backends:
    run = run_of("random-dense", backend, "cold")
    if run is None:
        continue
    problems = run["problems"]
    cables = np.array([int(dense["groups"][g].split("x")[1]) for g in problems["group"]])
    times = np.array(problems["time_us"], dtype=float)
    feasible = np.array(problems["lp_feasible"])
    n_values = [n for n in np.unique(cables) if np.any((cables == n) & feasible)]
    medians = [np.median(times[(cables == n) & feasible]) for n in n_values]
    ax.plot(n_values, medians, "o-", ms=3, label=backend, color=colour[backend])
ax.set(yscale="log", xlabel="number of cables n", ylabel="median time, feasible problems (µs)",
       title="random-dense: all wrench dimensions m pooled per n")
ax.legend(fontsize=7, ncol=3)
ax.grid(alpha=0.3)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## Closed loop per back-end
#
# The crane's reduced closed loop run once per back-end: tracking, ψ_b, the share of ticks with a
# feasible allocation (the initial transient has none), the allocation's share of the loop's time and
# the real-time factor (simulated seconds per wall-clock second; > 1 is faster than real time).

# %%
loop = results["closed_loop"]
show_table(["back-end", "completed", "ticks", "z_c rms (m)", "ψ_b range (deg)", "feasible ticks",
            "allocation share", "solver share", "solver median µs", "real-time factor"],
           [(r["backend"], r["completed"], r["ticks"], f"{r['tracking_rms']['z_c']:.2e}",
             f"[{r['psi_b_range_deg'][0]:.1f}, {r['psi_b_range_deg'][1]:.1f}]", f"{r['fraction_feasible']:.1%}",
             f"{r['allocation_share']:.1%}", f"{r['solver_share']:.1%}", f"{r['allocation_median_us']:.3g}", f"{r['realtime_factor']:.2f}")
            for r in loop["runs"]])
print(f"scenario {loop['scenario']}, {loop['duration_s']} s simulated per back-end")
