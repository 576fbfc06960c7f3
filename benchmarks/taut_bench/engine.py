"""One ``taut bench`` run: build the sets, run every back-end, the fast path, batch and closed loop.

The result is one JSON-ready dict (its schema is the package data
``taut_bench/schema.json``, see :mod:`taut_bench.results`); the report and the
plots are made from it alone.  What cannot run here is recorded with its
reason, never dropped silently: back-ends (``settings.skipped_backends``,
``unavailable``), problem sets whose building needs a package that is missing
(``unavailable_sets``), closed-loop back-ends not chosen (``closed_loop.left_out``).
"""

from __future__ import annotations

import datetime as _dt
import time
import warnings
from collections.abc import Callable
from typing import Any

from taut.errors import BackendError, ConfigError
from taut_bench import batch, closedloop, fastpath
from taut_bench.contenders import describe_backends, make_contender, objectives_of
from taut_bench.isolation import run_isolated
from taut_bench.machine import machine_info, package_versions, source_state
from taut_bench.metrics import TIME_SHIFT_US, Tolerances
from taut_bench.problems import ProblemSet, set_for_objective
from taut_bench.raw import raw_solvers_for
from taut_bench.reference import OBJECTIVE_REFERENCES, ReferenceSolver
from taut_bench.results import SCHEMA_VERSION
from taut_bench.runner import run_set
from taut_bench.sets import build_set
from taut_bench.suite import SET_NAMES, Suite
from taut_bench.summary import rounded, run_to_json


def resolve_backends(suite: Suite, requested: list[str] | None) -> tuple[list[str], dict[str, str]]:
    """Back-ends to run (in order) and those left out with the reason.

    Parameters
    ----------
    suite : Suite
        Its ``backends`` (a list or ``"all"`` minus ``exclude``) apply when nothing is requested.
    requested : list of str or None
        Names asked for on the command line.

    Raises
    ------
    UnknownBackendError
        A name whose family taut does not know (e.g. a typo).
    """
    from taut import available_backends
    from taut.allocation.registry import capabilities, spec_of

    available = available_backends()
    skipped: dict[str, str] = {}
    if requested:
        names = list(requested)
    elif suite.backends == "all":
        names = [name for name in available if name not in suite.exclude]
        skipped.update({name: reason for name, reason in suite.exclude.items() if name in available})
    else:
        names = list(suite.backends)
    chosen = []
    for name in names:
        if name in available:
            chosen.append(name)
            continue
        spec_of(name)  # an unknown family is a typo: UnknownBackendError naming the known ones
        try:
            capabilities(name)  # says why: the package to install, or the variants offered
        except BackendError as error:
            skipped[name] = f"not available on this machine: {error}"
        else:
            skipped[name] = "not available on this machine"
    return chosen, skipped


def build_sets(names: list[str], suite: Suite) -> tuple[dict[str, ProblemSet], dict[str, str]]:
    """The problem sets ``names`` at the suite's sizes, and those that cannot be built here with why.

    A set whose building needs a package that is not installed (an
    ``ImportError``, e.g. :class:`~taut.errors.MissingDependencyError` or
    :class:`~taut.errors.BackendUnavailable`) is left out with the reason; any
    other error is a bug and propagates.

    Parameters
    ----------
    names : list of str
        Set names of :data:`~taut_bench.suite.SET_NAMES`.
    suite : Suite
        Sizes and seed.
    """
    built: dict[str, ProblemSet] = {}
    unavailable: dict[str, str] = {}
    for name in names:
        try:
            built[name] = build_set(name, suite.sets, suite.seed)
        except ImportError as error:
            unavailable[name] = f"{type(error).__name__}: {error}"
    return built, unavailable


def _set_json(problem_set: ProblemSet) -> dict[str, Any]:
    return {"name": problem_set.name, "description": problem_set.description, "seed": problem_set.seed,
            "problems": len(problem_set.problems), "lp_feasible": sum(p.lp_feasible for p in problem_set.problems),
            "groups": problem_set.groups, "sequence_groups": list(problem_set.sequence_groups),
            "note": problem_set.note,
            "shapes": sorted({f"{p.problem.m}x{p.problem.n}" for p in problem_set.problems}),
            "group_shapes": problem_set.group_shapes}


#: A problem set under one objective: ``(set name, objective)``.
SetKey = tuple[str, str]


def _planned_calls(problem_set: ProblemSet, backend: str) -> int:
    from taut.allocation.registry import capabilities

    takes = capabilities(backend).takes
    return sum((2 if item.group in problem_set.sequence_groups else 1)
               for item in problem_set.problems if takes(item.problem))


def _run_backend(backend: str, built: dict[SetKey, ProblemSet], references: dict, suite: Suite,
                 tolerances: Tolerances, send: Callable[[tuple], None]) -> None:
    """Every set, under every objective it runs, for one back-end (in the worker of :func:`run_isolated`);
    results go through ``send``."""
    contender, why = make_contender(backend)
    if contender is None:
        send(("unavailable", backend, why))
        return
    repeats = suite.repeats_override.get(backend, suite.repeats)
    raws = raw_solvers_for(backend)
    objectives = objectives_of(backend, suite.objectives)
    for (name, objective), problem_set in built.items():
        if not problem_set.problems or objective not in objectives:
            continue
        for mode in ("cold", "warm") if problem_set.sequence_groups else ("cold",):
            where = name if objective == "2-norm" else f"{name}, {objective}"
            send(("where", f"{backend} on {where} ({mode})"))
            started = time.perf_counter()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    run = run_set(problem_set, contender, raws, references[(name, objective)], repeats, mode,
                                  tolerances, lambda count: send(("progress", count)))
            except Exception as error:
                send(("unavailable", f"{backend} on {where} ({mode})", f"raised {type(error).__name__}: {error}"))
                continue
            if len(run):
                entry = run_to_json(run)
                entry["wall_s"] = round(time.perf_counter() - started, 2)
                send(("run", entry))


def run_suite(suite: Suite, backends: list[str] | None = None, sets: list[str] | None = None,
              quick: bool = False, command: str = "", progress: Callable[[int], None] | None = None,
              set_total: Callable[[int], None] | None = None,
              log: Callable[[str], None] = lambda _: None) -> dict[str, Any]:
    """Run ``suite`` (restricted to ``backends``/``sets`` if given) and return the results dict.

    Parameters
    ----------
    suite : Suite
        The validated suite.
    backends : list of str, optional
        Back-ends to run instead of the suite's.
    sets : list of str, optional
        Problem sets to run (default: all of :data:`~taut_bench.suite.SET_NAMES`).
    quick : bool
        Recorded in the settings (the quick suite).
    command : str
        The command line, recorded.
    progress : callable, optional
        Called with the number of problems done.
    set_total : callable, optional
        Called once with the number of problem calls planned.
    log : callable
        Told what runs.

    Raises
    ------
    ConfigError
        An unknown set name.
    UnknownBackendError
        An unknown back-end family.
    """
    started = time.perf_counter()
    tolerances = Tolerances()
    chosen, skipped = resolve_backends(suite, backends)
    set_names = list(sets) if sets else list(SET_NAMES)
    unknown = [name for name in set_names if name not in SET_NAMES]
    if unknown:
        raise ConfigError(f"unknown problem set(s) {unknown}; choose from {list(SET_NAMES)}")
    results: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "command": command,
        "machine": machine_info(),
        "versions": package_versions(),
        "source": source_state(),
        "settings": {"suite": suite.name, "quick": quick, "seed": suite.seed, "repeats": suite.repeats,
                     "repeats_override": suite.repeats_override, "backends": chosen,
                     "objectives": suite.objectives, "p": suite.p,
                     "skipped_backends": skipped, "sets": set_names,
                     "tolerances": vars(tolerances), "time_shift_us": TIME_SHIFT_US,
                     "fast_path": suite.fast_path.model_dump(), "closed_loop": suite.closed_loop.model_dump()},
        "capabilities": describe_backends(chosen),
        "sets": [], "runs": [], "unavailable": {},
    }
    log("building problem sets")
    sets_built, results["unavailable_sets"] = build_sets(set_names, suite)
    results["sets"] = [_set_json(problem_set) for problem_set in sets_built.values()]
    # every set under every objective some chosen back-end runs (the sets' own problems are 2-norm)
    objectives = [objective for objective in suite.objectives
                  if any(objective in objectives_of(backend, suite.objectives) for backend in chosen)]
    built = {(name, objective): set_for_objective(problem_set, objective, suite.p)
             for name, problem_set in sets_built.items() for objective in objectives}
    reference = ReferenceSolver(tolerances)
    results["reference"] = {"solvers": reference.sources, "left_out": reference.left_out,
                            "objectives": {objective: OBJECTIVE_REFERENCES[objective] for objective in objectives
                                           if objective != "2-norm"}}
    log("reference optima")
    references = {key: {item.index: reference(item.problem, item.lp_feasible) for item in problem_set.problems}
                  for key, problem_set in built.items()}
    results["reference_spread_max"] = {
        name if objective == "2-norm" else f"{name} ({objective})":
            max((ref.spread for ref in refs.values() if ref.objective is not None), default=None)
        for (name, objective), refs in references.items()}
    if set_total is not None:
        set_total(sum(_planned_calls(built[(name, objective)], backend) for backend in chosen
                      for objective in objectives_of(backend, suite.objectives)
                      for name in sets_built if (name, objective) in built))
    for backend in chosen:
        def work(send: Callable[[tuple], None], backend: str = backend) -> None:
            _run_backend(backend, built, references, suite, tolerances, send)

        def relay(message: tuple) -> None:
            kind = message[0]
            if kind == "run":
                results["runs"].append(message[1])
            elif kind == "progress" and progress is not None:
                progress(message[1])
            elif kind == "unavailable":
                results["unavailable"][message[1]] = message[2]
            elif kind == "where":
                log(message[1])

        stopped = run_isolated(work, suite.backend_timeout_s, relay)
        if stopped is not None:
            results["unavailable"][backend] = stopped
    # The fast path replays the crane's control ticks: without that set (not chosen, or not buildable) it is null.
    trajectory = built.get((fastpath.SET, "2-norm"))
    results["fast_path"] = None
    if trajectory is not None and trajectory.problems:
        log("fast path")
        results["fast_path"] = rounded(fastpath.measure(trajectory, chosen, references[(fastpath.SET, "2-norm")],
                                                        suite.fast_path.repeats, suite.fast_path.profile,
                                                        tolerances, log))
    log("batch")
    results["batch"] = rounded(batch.measure(suite.fast_path.batch_size, suite.fast_path.batch_repeats,
                                             suite.seed))
    log("closed loop")
    results["closed_loop"] = rounded(closedloop.measure(suite.closed_loop, chosen, skipped, log))
    results["wall_time_s"] = time.perf_counter() - started
    results["machine"]["load_average_end"] = machine_info()["load_average"]
    return results
