"""Which back-end to use, by redundancy and objective: the measured recommendation that ships with taut.

The benchmark (``taut bench``, the taut-bench distribution beside the
library) measures every back-end on every problem set and writes
``recommendation.json`` next to its report; the recommendation of the
committed full run is package data, ``taut/data/recommendation.json``, read
here, so that ``taut backends --recommend`` and a program can ask without the
bench installed.  The file says where it comes from (suite, date, commit,
machine and its load): the times are that machine's at that moment.

For each redundancy class r = n - m (``"0"``, ``"1"``, ``"2"``, ``">2"``) and
objective, the candidates are the optimisers with the best success rate
(verified optima over the LP-feasible problems of the class) and no false
"solved"; of those it names two, each with its median and p99 time per call
through ``Allocator.solve`` on the feasible problems and the median of the
solver called directly on the same problems in the same run:

``control loop``
    the lowest p99 per call, warm started along the sequences of control
    ticks where the class has them (a control loop has a deadline every tick
    and carries its state from one to the next);
``analysis``
    the lowest median per call, cold (independent problems, as a workspace,
    a sweep or a planner poses them).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field

from taut.allocation.qp_data import OBJECTIVES
from taut.io import packaged_path, read_json
from taut.settings import SettingsTable, validate_table

#: A redundancy class of the recommendation.
RedundancyClass = Literal["0", "1", "2", ">2"]

#: The redundancy classes, in order.
REDUNDANCY_CLASSES: tuple[RedundancyClass, ...] = ("0", "1", "2", ">2")

#: What a recommended back-end is for.
USES = ("control loop", "analysis")

#: How the two back-ends of a class are chosen, in one paragraph (the report, ``taut backends --recommend``).
RULE = ("Per redundancy r = n - m and objective, the candidates are the optimisers with the best success rate "
        "(verified optima over the LP-feasible problems of that class, cold start) and no false \"solved\". "
        "For a control loop: the one with the lowest p99 time per call, warm started along the sequences of "
        "control ticks where the class has them (a tick has a deadline); for analysis (workspaces, sweeps, "
        "planning): the one with the lowest median time per call, cold. Times in µs per call through "
        "Allocator.solve (verification included) on the feasible problems, median / p99, in brackets the "
        "median of the solver called directly on the same problems in the same run. \"none\": no optimiser "
        "solved a problem of that class.")

Use = Literal["control loop", "analysis"]


def redundancy_class(redundancy: int) -> RedundancyClass:
    """The class of ``r = n - m`` in :data:`REDUNDANCY_CLASSES`.

    Parameters
    ----------
    redundancy : int
        r >= 0.

    Returns
    -------
    str
        ``"0"``, ``"1"``, ``"2"`` or ``">2"``.
    """
    classes: dict[int, RedundancyClass] = {0: "0", 1: "1", 2: "2"}
    return classes.get(redundancy, ">2")


class Choice(SettingsTable):
    """One recommended back-end and its times on the feasible problems of its class (µs per call)."""

    backend: str = Field(description="the back-end's registry name")
    median_us: float = Field(ge=0.0, description="median time per call through Allocator.solve")
    p99_us: float = Field(ge=0.0, description="p99 time per call through Allocator.solve")
    warm: bool = Field(description="times of warm-started sequences where the class has them (else cold)")
    raw: str | None = Field(description="the solver called directly beside it (None: none)")
    raw_median_us: float | None = Field(description="its median time per call on the same problems")


class Entry(SettingsTable):
    """The recommendation for one redundancy class and objective."""

    redundancy: RedundancyClass = Field(description="the redundancy class r = n - m")
    objective: str = Field(description="the objective (taut.allocation.qp_data.OBJECTIVES)")
    problems: int = Field(ge=0, description="problems of this class in the run")
    lp_feasible: int = Field(ge=0, description="of which LP-feasible")
    sets: list[str] = Field(description="the problem sets they come from")
    success_rate: float | None = Field(ge=0.0, le=1.0, description="the candidates' success rate: verified "
                                                                   "optima over the LP-feasible problems")
    unsolved: int = Field(ge=0, description="LP-feasible problems no optimiser solved (e.g. a margin without "
                                            "bound, whose LP has no optimum)")
    control_loop: Choice | None = Field(description="for a control loop (None: no optimiser solved any)")
    analysis: Choice | None = Field(description="for analysis (None: no optimiser solved any)")


class Provenance(SettingsTable):
    """The benchmark run a recommendation comes from."""

    suite: str = Field(description="the suite (full, quick, ...)")
    created: str = Field(description="when the run started (ISO 8601, UTC): the run's id")
    commit: str | None = Field(description="git commit of the taut checkout that ran (None: an installed taut)")
    command: str = Field(description="the command line")
    cpu: str = Field(description="the machine's CPU")
    cores: int | None = Field(description="its logical cores")
    load_average_start: list[float] | None = Field(description="1/5/15-min load averages at the start")
    load_average_end: list[float] | None = Field(description="1/5/15-min load averages at the end")
    wall_time_s: float = Field(ge=0.0, description="the run's wall time, s")


class Recommendation(SettingsTable):
    """The recommendation of one benchmark run: an entry per redundancy class and objective."""

    run: Provenance = Field(description="where the figures come from")
    entries: list[Entry] = Field(description="one per redundancy class and objective measured")

    def choice(self, redundancy: int, objective: str = "2-norm", use: Use = "control loop") -> Choice | None:
        """The back-end recommended for problems of ``redundancy`` and ``objective``.

        Parameters
        ----------
        redundancy : int
            r = n - m of the problems.
        objective : str
            Their objective.
        use : {"control loop", "analysis"}
            What for (the module docstring says how each is chosen).

        Returns
        -------
        Choice or None
            None when the run measured no such problems or no optimiser solved any.
        """
        wanted = redundancy_class(redundancy)
        for entry in self.entries:
            if entry.redundancy == wanted and entry.objective == objective:
                return entry.control_loop if use == "control loop" else entry.analysis
        return None


#: The packaged recommendation (the committed full run's).
PACKAGED = "recommendation.json"


def load_recommendation(path: str | Path | None = None) -> Recommendation:
    """Read a ``recommendation.json`` (default: the one that ships with taut).

    Parameters
    ----------
    path : str or Path, optional
        A file written by ``taut bench``; None for the packaged one.

    Returns
    -------
    Recommendation

    Raises
    ------
    ConfigError
        The file does not hold a recommendation (naming the key path).
    """
    source = packaged_path("data", PACKAGED) if path is None else Path(path)
    return validate_table(Recommendation, read_json(source), str(source))


def _us(value: float) -> str:
    """µs as people read them: three significant digits below 100, whole µs above."""
    return f"{value:.0f}" if value >= 100.0 else f"{value:.3g}"


def _figures(choice: Choice | None) -> list[str]:
    if choice is None:
        return ["none", "–"]
    raw = "" if choice.raw is None or choice.raw_median_us is None else f" ({choice.raw} {_us(choice.raw_median_us)})"
    return [f"`{choice.backend}`", f"{_us(choice.median_us)} / {_us(choice.p99_us)}{raw}"]


def recommendation_table(recommendation: Recommendation) -> str:
    """The recommendation as one Markdown table (the report's first page, ``taut backends --recommend``,
    docs/backends.md): per redundancy class and objective, the candidates' success rate and the back-end for
    a control loop and for analysis, each with its median and p99 µs per call and, in brackets, the solver
    called directly.

    Parameters
    ----------
    recommendation : Recommendation
        A run's recommendation.

    Returns
    -------
    str
        The table's lines, each ending in a newline.
    """
    order = {objective: k for k, objective in enumerate(OBJECTIVES)}
    entries = sorted(recommendation.entries, key=lambda entry: (REDUNDANCY_CLASSES.index(entry.redundancy),
                                                                order.get(entry.objective, len(order))))
    header = ["r", "objective", "problems (feasible)", "success", "control loop", "µs median / p99 (raw)",
              "analysis", "µs median / p99 (raw)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for entry in entries:
        unsolved = f", {entry.unsolved} solved by none" if entry.unsolved else ""
        success = "–" if entry.success_rate is None else f"{100.0 * entry.success_rate:.1f} %"
        cells = [entry.redundancy, entry.objective, f"{entry.problems} ({entry.lp_feasible}{unsolved})", success,
                 *_figures(entry.control_loop), *_figures(entry.analysis)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def provenance_line(recommendation: Recommendation) -> str:
    """One line naming the run: suite, date, commit, machine, load before and after, run time.

    Parameters
    ----------
    recommendation : Recommendation
        A run's recommendation.

    Returns
    -------
    str
    """
    run = recommendation.run

    def load(values: list[float] | None) -> str:
        return "–" if not values else "/".join(f"{value:.2f}" for value in values)

    commit = f"commit {run.commit[:10]}" if run.commit else "an installed taut"
    return (f"taut bench, suite {run.suite}, run of {run.created} ({commit}, {run.wall_time_s:.0f} s) on "
            f"{run.cpu}, {run.cores} cores, load average {load(run.load_average_start)} at the start, "
            f"{load(run.load_average_end)} at the end")
