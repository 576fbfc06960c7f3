"""The recommendation of a run: per redundancy class and objective, the back-end for a control loop and for
analysis (:mod:`taut.allocation.recommendation` says how each is chosen, and reads the result).

Made from the results alone.  A problem's redundancy class comes from its group's shape
(``sets[].group_shapes``).  The problems of a class are every problem some back-end was posed under that
objective (cold start: each once); a back-end that skipped some of them (a redundancy it does not take)
has not solved them.  The success rate and the analysis times are the cold runs'; the control-loop times
are the warm runs' where a problem is a tick of a sequence, the cold runs' elsewhere.  Only optimisers
(registry capability ``optimizer``) are candidates: the classic methods are never optimal.  The times of
different back-ends come from one run but not from the same moment (the back-ends run one after the
other): on a shared machine they carry its load, which the provenance states.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

from taut.allocation.recommendation import (
    REDUNDANCY_CLASSES,
    Choice,
    Entry,
    Provenance,
    Recommendation,
    RedundancyClass,
    redundancy_class,
)
from taut_bench.metrics import time_summary
from taut_bench.summary import rounded

#: A problem of a run: (set, index in the set).
Key = tuple[str, int]


@dataclass
class _Answer:
    """One back-end's answer to one problem: its outcome and times (us; raw None where it was not timed)."""

    outcome: str
    time_us: float
    raw_time_us: float | None


@dataclass
class _Backend:
    """One back-end's answers to the problems of one class and objective, cold and warm."""

    raw: str | None
    cold: dict[Key, _Answer] = field(default_factory=dict)
    warm: dict[Key, _Answer] = field(default_factory=dict)

    def optimal(self, feasible: list[Key]) -> int:
        """How many of ``feasible`` it solved (cold)."""
        return sum(key in self.cold and self.cold[key].outcome == "optimal" for key in feasible)

    def false_solved(self) -> bool:
        """Whether it claimed a solution the bench's checks refuted, cold or warm."""
        return any(answer.outcome == "false-solved" for answer in [*self.cold.values(), *self.warm.values()])

    def choice(self, name: str, feasible: list[Key], warm: bool) -> Choice:
        """Its times on the ``feasible`` problems it answered, warm where it has a warm answer and ``warm``."""
        answers = [self.warm[key] if warm and key in self.warm else self.cold[key] for key in feasible
                   if key in self.cold]
        summary = time_summary(answer.time_us for answer in answers)
        raw = [answer.raw_time_us for answer in answers if answer.raw_time_us is not None]
        return Choice(backend=name, median_us=rounded(summary["median"]), p99_us=rounded(summary["p99"]),
                      warm=warm and any(key in self.warm for key in feasible), raw=self.raw,
                      raw_median_us=rounded(time_summary(raw)["median"]) if raw else None)


def _shape_class(shape: str) -> RedundancyClass:
    m, n = (int(part) for part in shape.split("x"))
    return redundancy_class(n - m)


def _entry(redundancy: RedundancyClass, objective: str, universe: dict[Key, bool], sets: set[str],
           optimisers: dict[str, _Backend]) -> Entry:
    """Pick the two back-ends of one class and objective among the ``optimisers``' answers."""
    feasible = [key for key, lp_feasible in universe.items() if lp_feasible]
    solved = {key for backend in optimisers.values() for key, answer in backend.cold.items()
              if answer.outcome == "optimal"}
    successes = {name: backend.optimal(feasible) for name, backend in optimisers.items()
                 if not backend.false_solved()}
    best = max(successes.values(), default=0)
    control = analysis = None
    if feasible and best > 0:
        eligible = {name: optimisers[name] for name, count in successes.items() if count == best}
        warm = {name: backend.choice(name, feasible, warm=True) for name, backend in eligible.items()}
        cold = {name: backend.choice(name, feasible, warm=False) for name, backend in eligible.items()}
        control = min(warm.values(), key=lambda choice: (choice.p99_us, choice.median_us))
        analysis = min(cold.values(), key=lambda choice: (choice.median_us, choice.p99_us))
    return Entry(redundancy=redundancy, objective=objective, problems=len(universe), lp_feasible=len(feasible),
                 sets=sorted(sets), success_rate=best / len(feasible) if feasible and optimisers else None,
                 unsolved=len(set(feasible) - solved), control_loop=control, analysis=analysis)


def recommend(results: dict[str, Any]) -> Recommendation:
    """The recommendation of a run (see the module docstring).

    Parameters
    ----------
    results : dict
        A results dict (``results.json``).

    Returns
    -------
    Recommendation
        One entry per redundancy class and objective the run posed problems of.
    """
    shapes = {problem_set["name"]: problem_set["group_shapes"] for problem_set in results["sets"]}
    optimisers = {name for name, found in results["capabilities"].items() if found["optimizer"]}
    universe: dict[tuple[RedundancyClass, str], dict[Key, bool]] = defaultdict(dict)
    sets: dict[tuple[RedundancyClass, str], set[str]] = defaultdict(set)
    answers: dict[tuple[RedundancyClass, str], dict[str, _Backend]] = defaultdict(dict)
    for run in results["runs"]:
        columns = run["problems"]
        raw = run["raw_names"][0] if run["raw_names"] else None
        classes = [_shape_class(shapes[run["set"]][group]) for group in run["groups"]]
        for k, index in enumerate(columns["index"]):
            key = (classes[columns["group"][k]], run["objective"])
            problem = (run["set"], index)
            if run["mode"] == "cold":
                universe[key][problem] = columns["lp_feasible"][k]
                sets[key].add(run["set"])
            if run["backend"] not in optimisers:
                continue
            backend = answers[key].setdefault(run["backend"], _Backend(raw))
            answer = _Answer(columns["outcome"][k], columns["time_us"][k],
                             columns["raw_time_us"][raw][k] if raw is not None else None)
            (backend.cold if run["mode"] == "cold" else backend.warm)[problem] = answer
    entries = [_entry(redundancy, objective, universe[(redundancy, objective)], sets[(redundancy, objective)],
                      answers[(redundancy, objective)])
               for redundancy in REDUNDANCY_CLASSES for objective in results["settings"]["objectives"]
               if (redundancy, objective) in universe]
    machine, source = results["machine"], results.get("source") or {}
    run = Provenance(suite=results["settings"]["suite"], created=results["created"], commit=source.get("commit"),
                     command=results["command"], cpu=machine["cpu"], cores=machine["cores"],
                     load_average_start=machine.get("load_average"),
                     load_average_end=machine.get("load_average_end"),
                     wall_time_s=rounded(float(results.get("wall_time_s", 0.0))))
    return Recommendation(run=run, entries=entries)
