# %% [markdown]
# # Swapping the allocation back-end with one line of configuration
#
# Every back-end in taut solves the same problem,
# $\min_T \tfrac12 T^\top H T + f^\top T$ subject to $W T = w$, $t_{lo} \le T \le t_{hi}$, and every answer
# is checked by taut itself (wrench residual, bounds) before it is passed on. Which solver runs is one
# line of a config table. This notebook takes **one allocation problem** and **one closed-loop run** of the
# paper's robot and sends them through every back-end installed here, then shows what each does on an
# **infeasible** problem with the two fallbacks `none` and `least-squares`.
#
# Units: tensions in N, wrench rows in N and N·m, times in ms.

# %%
# %matplotlib inline
import time
import tomllib
from collections import Counter

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from taut import AllocationProblem, Allocator, QuadraticTerm, UnsupportedProblemError, available_backends
from taut.allocation.registry import backend_table, capabilities
from taut.config import load_config
from taut.sim.closed_loop import run_closed_loop

np.set_printoptions(precision=2, suppress=True)


def show_table(headers, rows):
    """Render rows as a Markdown table."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    display(Markdown("\n".join(lines)))


AVAILABLE = available_backends()
print(f"{len(AVAILABLE)} back-ends available here:", ", ".join(AVAILABLE))
show_table(["family", "needs", "what", "installed"], backend_table())

# %% [markdown]
# ## The one line
#
# An allocator is built from a table (here TOML text, as in a scenario file's `[allocation]` table). Changing the
# `backend` line is all it takes to change the solver; unknown keys or names are errors that name the key.

# %%
CONFIG = """
[allocator]
backend = "qpsolvers:daqp"   # <- the line to change
fallback = "none"            # "none" or "least-squares": what to return when no feasible T exists
"""


def allocator_for(backend, fallback="none"):
    table = tomllib.loads(CONFIG)["allocator"]
    table["backend"] = backend          # the one line
    table["fallback"] = fallback
    return Allocator.from_config(table)


try:
    Allocator.from_config({"backend": "qpsolvers:daqp", "fallbak": "none"})
except ValueError as error:
    print("a typo is caught at construction:", error)

# %% [markdown]
# ## One problem: a tick of the crane's reduced closed loop
#
# The problem comes from a short closed-loop run of the `crane-reduced` scenario (the paper's robot with
# its cables 4–6 anchored at the top, ψ_b dropped from the controlled states, eq. 30) with the default
# back-end. The log records each tick's allocation inputs: the 5×6 structure matrix $W_s$ of the
# controlled states, the wrench $w$ the sliding-mode law asks for, and the ψ_b term
# $\tfrac12\rho\,(w_\psi\cdot T - b)^2$ (eq. 35). We take the last tick, after the initial transient.

# %%
SHORT_RUN = {"simulation.duration": 0.3, "simulation.transient": 0.15}   # s of simulated time
config = load_config("crane-reduced", SHORT_RUN)
reference_run = run_closed_loop(config)
log = reference_run.log
k = len(log) - 1
meta = log.metadata
problem = AllocationProblem(
    W=log["alloc_W"][k], w=log["alloc_w"][k], t_min=meta["t_min"], t_max=meta["t_max"],
    terms=[QuadraticTerm(log["alloc_term_a"][k], float(log["alloc_term_b"][k]), meta["rho"])],
)
print(f"tick {k} (t = {log['t'][k]:.3f} s), default back-end {meta['backend']!r}")
print("W_s =\n", problem.W)
print("w =", problem.w, "(N, N, N m, N, N)")
print(f"t_min = {meta['t_min']} N, t_max = {meta['t_max']} N, rho = {meta['rho']:g}")

# Each back-end's registry entry says which problems it takes (redundancy, objective, finite bounds); this
# one is a 2-norm QP with r = 1 and t_max = inf. The others refuse it before solving anything.
BACKENDS = [name for name in AVAILABLE if capabilities(name).takes(problem)]
for name in AVAILABLE:
    if name not in BACKENDS:
        try:
            Allocator(name).solve(problem)
        except UnsupportedProblemError as error:
            print("not for this problem:", error)

# %% [markdown]
# ## Every back-end on that problem
#
# For each back-end: the verified status, the tensions, the wrench residual $\|W T - w\|_\infty$, the
# objective's gap to the exact optimum (the `closed-form` back-end, exact for redundancy 1), and the
# median time of 20 calls of `Allocator.solve` (verification included; the allocator warm-starts from
# its previous answer). Back-ends are ordered by that time.

# %%
exact = allocator_for("closed-form").solve(problem)
rows, timing = [], {}
for name in BACKENDS:
    allocator = allocator_for(name)
    result = allocator.solve(problem)
    times = []
    for _ in range(20):
        start = time.perf_counter()
        allocator.solve(problem)
        times.append(time.perf_counter() - start)
    timing[name] = 1e3 * np.median(times)
    gap = (result.objective - exact.objective) / abs(exact.objective)
    rows.append((name, result.status.value, np.array2string(result.tensions, precision=1),
                 f"{result.wrench_residual:.1e}", f"{gap:.1e}", f"{timing[name]:.2f}", result))
rows.sort(key=lambda row: float(row[5]))
show_table(["back-end", "status", "T (N)", "residual", "objective gap", "median ms"], [row[:6] for row in rows])

statuses = Counter(row[1] for row in rows)
print("statuses:", dict(statuses))
for name, status, *_, result in rows:
    # a method that does not optimise (the interval rule) is verified "feasible", never "optimal"
    assert status == ("feasible" if not capabilities(name).optimizer else status), (name, status)
    assert status in ("optimal", "feasible", "inaccurate"), (name, status)
    if status == "inaccurate":
        print(f"{name}: flagged {status}: {result.message[:160]}")
    elif status == "optimal":   # a verified optimum of the same QP: the same tensions as the exact one
        assert np.allclose(result.tensions, exact.tensions, rtol=1e-5, atol=1e-3), name
rule = next(row[-1] for row in rows if row[0] == "interval")
print(f"interval rule: m = {rule.info['m']:.2f} N in {tuple(round(v, 2) for v in rule.info['m_interval'])}, "
      f"the QP optimum has m = {exact.info['m']:.2f} N")

# %% [markdown]
# What to look at: every QP back-end marked `optimal` returns the same tensions (asserted above to 1e-5
# relative) — the choice of solver changes the time, not the answer. The back-ends that solve other
# objectives (`linprog`) or need finite bounds (Pott's closed forms, the puncture and barycentric methods;
# `barycentric` needs r = 2) said above why they do not take this problem. A back-end whose solver claims
# success with a poor answer, or reports its own inaccuracy, is marked `inaccurate` by taut's check
# and its message says why; it is never passed on as `optimal`.
#
# The `interval` back-end is the paper's rule, not a QP solver: it writes $T = \bar T + n\,m$ (eqs. 31–33)
# and picks the null-space variable m inside its feasible interval (eq. 34) so that ψ̈_b moves towards
# its PD target (eq. 35), clipped to the interval. Its answer is verified `feasible` (never `optimal`: it
# is not an optimiser), but it does not
# minimise $\|T\|^2$ plus the ψ_b term, hence its non-zero objective gap; the two coincide only when the
# rule's m lies inside the interval and ρ is large.

# %%
names = [row[0] for row in rows]
fig, ax = plt.subplots(figsize=(10, 4))
ax.bar(range(len(names)), [timing[n] for n in names],
       color=["C0" if row[1] == "optimal" else "C2" if row[1] == "feasible" else "C3" for row in rows])
ax.set_xticks(range(len(names)), names, rotation=75, ha="right", fontsize=8)
ax.set(yscale="log", ylabel="median time per Allocator.solve (ms)",
       title="one 5×6 problem through every back-end (green: verified feasible, red: flagged)")
ax.grid(axis="y", alpha=0.3)
plt.tight_layout()
plt.show()

# %% [markdown]
# These are single-problem timings on a shared machine; `taut bench` (notebook 03) measures them properly
# over whole problem sets, with the raw solver call side by side.
#
# ## One closed-loop run through every back-end
#
# 0.15 s of the same scenario (1 kHz sampled sliding-mode control, RK4 plant), once per back-end, selected
# with the `backend` argument (the same as `allocation.backend` in the file or `taut simulate --backend
# NAME`). To compare the back-ends and nothing else, this run starts **on** the desired trajectory with
# the nominal gravity compensated (`controller.gravity_compensation = true`): then the controller never
# asks for an infeasible wrench and every tick is a genuine QP. (The transient of the default scenario,
# with its fallback ticks, is in notebook 01.)
#
# If two back-ends agree, their runs are identical up to solver tolerance: the table gives each run's
# largest deviation from the default back-end's run in the states and in the tensions, the share of
# each tick status, and the median allocation time.
#
# To keep this notebook under a minute each run gets `RUN_BUDGET_S` seconds of wall time: the `stop`
# callable of `run_closed_loop`, asked before every tick, ends a slower run at a tick boundary (as Ctrl-C
# ends `taut simulate`), and the run's log holds the ticks done so far (its `stop_reason` is
# `"interrupted"`). Set `RUN_BUDGET_S = np.inf` to run every back-end to the end.

# %%
x_start, xdot_start = reference_run.log["x_d"][0], reference_run.log["xdot_d"][0]
loop_settings = {
    "simulation.duration": 0.15, "simulation.transient": 0.0, "controller.gravity_compensation": True,
    "initial.x": x_start.tolist(), "initial.xdot": xdot_start.tolist()}
default_run = run_closed_loop(load_config("crane-reduced", loop_settings))
x_default, t_default = default_run.log["x"], default_run.log["tensions"]
RUN_BUDGET_S = 1.5


def over_budget(seconds):
    """A `stop` for run_closed_loop: True once `seconds` of wall time have passed."""
    deadline = time.perf_counter() + seconds
    return lambda: time.perf_counter() > deadline


loop_rows, deviations = [], {}
for name in BACKENDS:
    start = time.perf_counter()
    loop_config = load_config("crane-reduced", {**loop_settings, "allocation.backend": name})
    run_log = run_closed_loop(loop_config, stop=over_budget(RUN_BUDGET_S)).log
    wall = time.perf_counter() - start
    ticks = len(run_log)
    counts = Counter(run_log["status"].tolist())
    dx = np.max(np.abs(run_log["x"] - x_default[:ticks]))
    dT = np.max(np.abs(run_log["tensions"] - t_default[:ticks]))
    deviations[name] = (counts, dx)
    loop_rows.append((name, f"{ticks}/{len(x_default)}",
                      ", ".join(f"{s} {n / ticks:.0%}" for s, n in counts.most_common()),
                      f"{dx:.1e}", f"{dT:.1e}", f"{1e3 * np.median(run_log['solve_time']):.2f}", f"{wall:.1f}"))
show_table(["back-end", "ticks run", "tick statuses", "max |x - x_default| (m, rad)", "max |T - T_default| (N)",
            "median alloc ms", "wall s"], loop_rows)
for name, (counts, dx) in deviations.items():
    if name != "interval" and set(counts) == {"optimal"}:   # verified optima every tick: the same closed loop
        assert dx < 1e-6, (name, dx)

# %% [markdown]
# What to look at: the QP back-ends that are `optimal` on every tick reproduce the default run to
# rounding (asserted: states within 1e-6). The `interval` rule picks its own point of the same feasible
# set (above): its run coincides with the QP's only on ticks where its clipped m equals the QP's. A back-end whose solver fails
# on some ticks shows it in the status column: `inaccurate` ticks keep the solver's tensions with the
# violation in the message, `failed` ticks use the feasible point of taut's LP instead, which is feasible
# but not optimal — so its tensions, and then the states, drift from the default run. None of this is
# silent, and the closed loop keeps running. A run cut short by the budget shows fewer ticks: that
# back-end's solver costs more per tick than this notebook affords (its median time is in the table).

# ## An infeasible problem, with each fallback
#
# The same tick with cables rated $t_{max}$ = 2000 N: the tensions above need more than that, and no
# tension vector within the bounds produces the wrench. Every back-end is asked with `fallback = "none"`
# and `fallback = "least-squares"`.

# %%
rated = AllocationProblem(problem.W, problem.w, t_min=meta["t_min"], t_max=2000.0, terms=problem.terms)
infeasible_rows = []
for name in BACKENDS:
    for fallback in ("none", "least-squares"):
        result = allocator_for(name, fallback).solve(rated)
        infeasible_rows.append((name, fallback, result.status.value, np.array2string(result.tensions, precision=0),
                                f"{result.wrench_residual:.1f}", f"{result.bound_violation:.1e}", result.message[:70]))
        assert result.status.value == ("infeasible" if fallback == "none" else "relaxed"), (name, fallback)
        assert np.all(np.isfinite(result.tensions)) and result.bound_violation <= 1e-6
show_table(["back-end", "fallback", "status", "T (N)", "residual", "bound violation", "message (start)"],
           infeasible_rows)

# %% [markdown]
# Every back-end reports the same thing, whatever its solver said (some solvers report "primal
# infeasible", others just "no solution" or hit an iteration limit; the full message is kept in
# `result.message`): taut confirms infeasibility with its own LP (HiGHS) and
#
# - with `fallback = "none"` returns status `infeasible`, with best-effort tensions that are **within the
#   bounds** but flagged;
# - with `fallback = "least-squares"` returns status `relaxed`: the bounded least-squares tensions
#   (minimise $\|W T - w\|^2$ within the bounds), whose wrench error is the `residual` column.
#
# Both are finite, never NaN; the controller decides what to do with the flag. The scenario files use
# `least-squares`: in the transient of a closed-loop run (notebook 01) the `relaxed` ticks are these.
