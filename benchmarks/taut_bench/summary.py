"""Per-run aggregates (the numbers in the report's tables) and the JSON form of a run."""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

import numpy as np

from taut_bench.metrics import AGREEING, FEASIBLE_ANSWERS, outcome_counts, time_summary
from taut_bench.runner import Run


def _finite(values: list[float | None]) -> np.ndarray:
    return np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)


def summarize_run(run: Run) -> dict[str, Any]:
    """Success, agreement, false-solved, times, raw ratios, accuracy and continuity of one run.

    ``success_rate`` is optimal answers (for the run's objective) over
    LP-feasible problems, None for a back-end that does not optimise (it is
    scored on feasibility); ``feasibility_rate`` the LP-feasible problems
    answered with verified feasible tensions (optimal, suboptimal, feasible or
    unverified); ``agreement_rate`` the share of problems where the status
    matches the LP verdict (a verified answer on feasible, infeasible on
    infeasible); ``total_variation_per_tick`` the total variation of each
    sequence group divided by its steps (N per tick, summed over the cables);
    ``raw[name]["ratio"]`` the median taut time over the median raw time on the
    problems both timed, ``raw[name]["failures"]`` the problems on which that
    raw call raised (its first error in ``raw[name]["error"]``).

    Parameters
    ----------
    run : Run
        The per-problem columns of one back-end on one set in one mode.
    """
    counts = outcome_counts(run.outcome)
    feasible = sum(run.lp_feasible)
    agree = sum(counts[outcome] for outcome in AGREEING)
    claimed = [k for k, status in enumerate(run.status) if status in ("optimal", "feasible")]
    residuals = _finite([run.residual[k] for k in claimed])
    violations = _finite([run.bound_violation[k] for k in claimed])
    gaps = _finite([run.gap[k] for k in claimed])
    steps = {group: run.group.count(group) - 1 for group in run.total_variation}
    summary: dict[str, Any] = {
        "problems": len(run),
        "lp_feasible": feasible,
        "outcomes": counts,
        "success_rate": counts["optimal"] / feasible if feasible and run.optimizer else None,
        "feasibility_rate": sum(counts[outcome] for outcome in FEASIBLE_ANSWERS) / feasible if feasible else None,
        "agreement_rate": agree / len(run) if len(run) else None,
        "false_solved": counts["false-solved"],
        "time_us": time_summary(run.time_us),
        "residual_max": float(residuals.max()) if residuals.size else None,
        "bound_violation_max": float(violations.max()) if violations.size else None,
        "gap_median": float(np.median(gaps)) if gaps.size else None,
        "gap_max": float(gaps.max()) if gaps.size else None,
        "max_step": dict(run.max_step),
        "total_variation_per_tick": {group: value / steps[group] if steps[group] > 0 else 0.0
                                     for group, value in run.total_variation.items()},
        "skipped_groups": list(run.skipped_groups),
        "skipped_problems": run.skipped_problems,
        "raw": {},
    }
    taut_times = np.array(run.time_us)
    for name in run.raw_names:
        raw_times = np.array([np.nan if v is None else v for v in run.raw_time_us[name]], dtype=float)
        both = np.isfinite(raw_times)
        differences = _finite(run.raw_difference[name])
        summary["raw"][name] = {
            "time_us": time_summary(raw_times[both]),
            "ratio": (float(np.median(taut_times[both]) / np.median(raw_times[both])) if both.any() else None),
            "max_difference": float(differences.max()) if differences.size else None,
            "failures": run.raw_failures[name],
            "error": run.raw_errors[name],
        }
    return summary


def rounded(value: Any) -> Any:
    """Finite floats to 5 significant digits (keeps results.json small), recursively; NaN, the bench's mark of
    a figure it has no data for, to None (absent), an infinity kept (:mod:`taut.io` writes it with its sign).

    Parameters
    ----------
    value : Any
        A float, or a dict, list or tuple of them (anything else is returned
        as it is).

    Returns
    -------
    Any
    """
    if isinstance(value, float):
        return float(f"{value:.5g}") if math.isfinite(value) else None if math.isnan(value) else value
    if isinstance(value, dict):
        return {key: rounded(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [rounded(item) for item in value]
    return value


def run_to_json(run: Run) -> dict[str, Any]:
    """The run's summary and its per-problem columns (``group`` as an index into ``groups``), JSON-ready.

    Parameters
    ----------
    run : Run
        One back-end on one set in one mode.

    Returns
    -------
    dict
    """
    columns = asdict(run)
    header = {key: columns.pop(key) for key in ("set_name", "backend", "mode", "raw_names", "max_step",
                                                  "skipped_groups", "objective", "optimizer", "total_variation",
                                                  "skipped_problems")}
    # per-problem raw-vs-taut differences and raw failures are summarised; groups are stored once, by index
    for summarised in ("raw_difference", "raw_failures", "raw_errors"):
        columns.pop(summarised)
    groups = list(dict.fromkeys(run.group))
    columns["group"] = [groups.index(group) for group in run.group]
    return rounded({"set": header["set_name"], "backend": header["backend"], "objective": header["objective"],
                    "mode": header["mode"], "raw_names": header["raw_names"], "groups": groups,
                    "summary": summarize_run(run), "problems": columns})



def run_label(run: dict[str, Any]) -> str:
    """A run's back-end, with its objective when that is not the 2-norm (``linprog (1-norm)``).

    Parameters
    ----------
    run : dict
        A run of results.json.
    """
    return run["backend"] + ("" if run["objective"] == "2-norm" else f" ({run['objective']})")
