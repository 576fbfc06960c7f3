"""Closed loop: sampled controller -> allocator -> plant (RK4), logged per tick.

Each control period ``dt = 1 / control_rate``:

1. stop if the state is non-finite or outside the workspace box;
2. the controller (the paper's :class:`taut.control.CableController` or a
   :class:`taut.control.tracking.TrackingController`) turns the state it
   sees and the reference of the trajectory into an allocation request: the
   true state, or with a ``[sensing]`` table the estimate of the sensing
   stage (measurement -> length observer -> forward kinematics,
   :mod:`taut.sim.sensing`), whose observer then takes the tick's tensions
   for its prediction;
3. the allocator (any back-end) returns tensions, verified; a pose where W
   loses rank is a ``singular`` tick (min-norm least-squares tensions clipped
   to the bounds, counted, never silent);
4. the plant is advanced by ``substeps`` RK4 steps with the tensions held
   (zero-order hold; on SO(3) for a spatial platform), or, with
   ``integrator = "continuous"``, by solve_ivp
   with the controller and allocator evaluated at every right-hand-side call
   (the reference the sampled loop approximates; slow, for checks only).

The log is written as the run goes (:class:`taut.sim.log.LogWriter`) and
closed in a ``finally`` block, so a divergence, an exception or Ctrl-C keeps
every tick recorded so far; the summary is accumulated chunk by chunk as the
log is written (:class:`taut.sim.summary.RunSummary`), so neither holds the
run in memory.

A run is stopped cleanly from outside with ``stop``, a callable checked once
per tick, before the tick (a ``threading.Event``'s ``is_set``, or the flag of
``taut simulate``'s SIGINT handler): the run ends at that tick boundary with
``stop_reason = "interrupted"``, its log and summary complete up to it.  A
``KeyboardInterrupt`` raised into the loop still closes the log (the
``finally``) and propagates, but it may cut a file write short: use ``stop``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from taut.allocation.nullspace import null_space_interval
from taut.allocation.result import STATUSES
from taut.config import ScenarioConfig
from taut.control.controller import REQUEST_NOT_FINITE
from taut.errors import DivergenceError, RankDeficientError
from taut.jit import load
from taut.robots.planar_kernels import OK
from taut.sim import between as compiled
from taut.sim.between import first_outside
from taut.sim.integrators import integrate_reference
from taut.sim.log import LogWriter, SimulationLog
from taut.sim.plant import Plant, SpatialPlant
from taut.sim.scenario import Scenario, build_scenario
from taut.sim.summary import INTERRUPTED, RunSummary
from taut.sim.ticks import ALLOCATION_TIME, M_HI, M_LO, OUTCOME, M, TickLog, TickRow
from taut.sim.trajectory_check import check_trajectory
from taut.typing import FloatArray

__all__ = ["INTERRUPTED", "SINGULAR", "RunResult", "Scenario", "build_scenario", "run_closed_loop"]


#: Status string of a tick whose W was rank deficient (no allocation problem exists).
SINGULAR = "singular"
#: The log's status of each status code of :meth:`~taut.allocation.allocator.Allocator.solve_into`.
_STATUS_VALUES = tuple(status.value for status in STATUSES)


@dataclass
class RunResult:
    """Outcome of :func:`run_closed_loop`.

    Parameters
    ----------
    log : SimulationLog
    summary : dict
        See :func:`taut.sim.summary.summarize` (accumulated as the run goes).
    completed : bool
        False when the run stopped early.
    message : str
        Why it stopped early: "" when completed, :data:`INTERRUPTED` when
        ``stop`` asked it to, else the divergence.
    """

    log: SimulationLog
    summary: dict[str, Any]
    completed: bool
    message: str

    @property
    def stop_reason(self) -> str:
        """The ``stop_reason`` of the summary and the log's metadata (the same as :attr:`message`)."""
        return self.message

    @property
    def interrupted(self) -> bool:
        """Whether ``stop`` ended the run."""
        return self.message == INTERRUPTED

    @property
    def healthy(self) -> bool:
        """The summary's ``healthy``: no tick after the transient without a verified allocation, no tracking
        error beyond the controller's bound, not stopped early (:func:`taut.sim.summary.summarize`)."""
        return bool(self.summary.get("healthy", False))


class _Allocation:
    """The allocation stage: the packed request of a tick's row to its tensions and figures, in the row.

    ``allocation_time`` covers all of it (problem, solve, checks, fallback); a
    rank-deficient W (a singular pose) gets the min-norm least-squares tensions
    clipped to the bounds, flagged ``singular``.
    """

    def __init__(self, scenario: Scenario, row: TickRow) -> None:
        self.solve_into = scenario.allocator.solve_into
        self.t_min, self.t_max = scenario.t_min, scenario.t_max
        self.row, self.tensions, self.figures, self.outcome = row, row.tensions, row.figures, row.outcome
        views = row.views
        self.W, self.w, self.has_term, self.term_a = views["W"], views["w"], views["has_term"], views["term_a"]
        self.term_b, self.rho = views["term_b"], views["rho"]
        self.null_interval = row.request_layout.cables - row.request_layout.rows == 1

    def __call__(self) -> str:
        """Allocate the row's request; the status."""
        start = time.perf_counter()
        W, w = self.W, self.w
        try:
            if self.has_term[0]:
                code = self.solve_into(self.tensions, self.figures, W, w, self.t_min, self.t_max, self.term_a,
                                       float(self.term_b[0]), float(self.rho[0]))
            else:
                code = self.solve_into(self.tensions, self.figures, W, w, self.t_min, self.t_max)
        except RankDeficientError:
            # No allocation problem exists at a singular pose: take the min-norm least-squares tensions
            # within the bounds and flag the tick.
            with np.errstate(over="ignore", invalid="ignore"):
                tensions = np.clip(np.linalg.lstsq(W, w, rcond=None)[0], self.t_min, self.t_max)
            if not np.all(np.isfinite(tensions)):
                raise DivergenceError(f"the least-squares tensions of a singular pose are not finite (|w| up to "
                                      f"{np.max(np.abs(w)):.3g})") from None
            residual = float(np.max(np.abs(W @ tensions - w)))
            self.row.set_outcome(tensions, 0.0, time.perf_counter() - start, residual, None, None)
            return SINGULAR
        outcome = self.outcome
        if self.null_interval and math.isnan(outcome[M_LO]):
            # r = 1 and no interval from the allocator (null_space_info off): the log's m_interval and m
            space = null_space_interval(W, w, self.t_min, self.t_max)
            outcome[M_LO], outcome[M_HI] = space.m_lo, space.m_hi
            outcome[M] = float(space.direction @ (self.tensions - space.t_particular))
        outcome[ALLOCATION_TIME] = time.perf_counter() - start
        return _STATUS_VALUES[code]


def _own(instance: object, method: str, compiled: str) -> Callable[..., Any] | None:
    """``instance``'s bound ``compiled`` if the ``method`` it stands for is its class's own (neither
    replaced on the instance nor overridden by a subclass that does not override ``compiled`` too)."""
    kind = type(instance)
    if method in vars(instance) or compiled in vars(instance) or not hasattr(kind, compiled):
        return None
    owner = next(cls for cls in kind.__mro__ if method in vars(cls))
    compiled_owner = next(cls for cls in kind.__mro__ if compiled in vars(cls))
    return getattr(instance, compiled) if owner is compiled_owner else None


class _References:
    """The reference stage: the trajectory's value at a tick, packed into its row.

    A built-in trajectory is sampled at the ticks of a whole log chunk at once
    (one vectorised call, the same values); any other is called at each tick.
    """

    def __init__(self, scenario: Scenario, row: TickRow, n_ticks: int, dt: float) -> None:
        self.trajectory, self.record, self.row = scenario.trajectory, scenario.record, row
        self.n_ticks, self.dt = n_ticks, dt
        self.chunk = max(1, scenario.flush_every)
        self.sampled = scenario.record.sample(self.trajectory, np.zeros(1)) is not None
        self.block = np.zeros((0, row.reference.shape[0]))
        self.first = 0

    def __call__(self, k: int, t: float) -> Any:
        """Pack the reference of tick ``k`` (time ``t``) into the row; the trajectory's value when it was
        called for this tick, else None (the row holds it)."""
        if not self.sampled:
            value = self.trajectory(t)
            self.record.pack(value, self.row.reference)
            return value
        i = k - self.first
        if i >= self.block.shape[0]:
            self.first, i = k, 0
            times = np.asarray(np.arange(k, min(k + self.chunk, self.n_ticks)) * self.dt, dtype=np.float64)
            block = self.record.sample(self.trajectory, times)
            assert block is not None  # sampled: a built-in trajectory
            self.block = block
        self.row.reference[...] = self.block[i]
        return None


def _request_stage(scenario: Scenario, row: TickRow) -> Callable[[FloatArray, Any, float], int]:
    """The controller stage: ``stage(state, reference, t)`` writes the tick's request into the row and says
    whether it is finite (0, else :data:`~taut.control.controller.REQUEST_NOT_FINITE`).

    A built-in controller runs compiled on the row; any other (or one whose
    ``request_for_state`` was replaced) is called and its request packed.
    """
    controller, record, layout = scenario.controller, scenario.record, scenario.request_layout
    compiled = _own(controller, "request_for_state", "request_into")
    if compiled is not None:
        state, reference, request = row.state, row.reference, row.request
        if scenario.sensor is None:
            return lambda _state, _reference, t: compiled(t, state, reference, request)
        # with a sensing stage the controller sees the estimate, while the row keeps the true state for the log
        seen = np.empty_like(state)

        def observed(estimate: FloatArray, _reference: Any, t: float) -> int:
            seen[...] = estimate
            return compiled(t, seen, reference, request)

        return observed

    def python(state: FloatArray, reference: Any, t: float) -> int:
        if reference is None:
            reference = record.unpack(row.reference, t)
        request = controller.request_for_state(state, reference)
        layout.pack(request, row.request)
        finite = np.isfinite(request.w).all() and np.isfinite(request.W).all()
        return 0 if finite else REQUEST_NOT_FINITE

    return python


def _columns(scenario: Scenario, row: TickRow) -> Callable[[FloatArray, list[str]], dict[str, Any]]:
    """The log's fields of a block of rows (:mod:`taut.sim.log` lists them), in the log's order."""
    parts, layout, record, psi = row.parts, row.request_layout, scenario.record, scenario.psi_index
    W0, w0, a0, b0, _, _, s0, k0, d0, p0, _ = layout.offsets
    m, n = layout.rows, layout.cables

    def columns(rows: FloatArray, status: list[str]) -> dict[str, Any]:
        request = rows[:, parts["request"]]
        outcome = dict(zip(OUTCOME, rows[:, parts["outcome"]].T))
        count = rows.shape[0]
        return {"t": rows[:, 0].copy(), **record.columns(rows[:, parts["state"]], rows[:, parts["reference"]]),
                "wrench": request[:, w0:a0].copy(), "sliding": request[:, s0:k0].copy(),
                "gains": request[:, k0:d0].copy(), "disturbance_bound": request[:, d0:p0].copy(),
                "tensions": rows[:, parts["tensions"]].copy(), "status": np.asarray(status),
                "solve_time": outcome["solve_time"].copy(), "allocation_time": outcome["allocation_time"].copy(),
                "wrench_residual": outcome["wrench_residual"].copy(),
                "m_interval": np.stack([outcome["m_lo"], outcome["m_hi"]], axis=1), "m": outcome["m"].copy(),
                "psi_b": rows[:, parts["state"].start + psi].copy() if psi is not None else np.full(count, math.nan),
                "psi_target": request[:, p0].copy(), "alloc_W": request[:, W0:w0].reshape(count, m, n).copy(),
                "alloc_w": request[:, w0:a0].copy(), "alloc_term_a": request[:, a0:b0].copy(),
                "alloc_term_b": request[:, b0].copy()}

    return columns


def _between(scenario: Scenario, row: TickRow, ticks: TickLog, references: _References, check: _StateCheck,
             advanced: FloatArray) -> Callable[[int, float], int] | None:
    """The stages between two allocations as one compiled call (:mod:`taut.sim.between`), when every one of
    them is the built-in kind it compiles: the planar plant on the ship's sinusoids, the paper's controller
    with its computed bound, a built-in trajectory, no sensing, RK4; else None (the loop's stages)."""
    plant, controller = scenario.plant, scenario.controller
    dt = 1.0 / scenario.control_rate
    law = _own(controller, "request_into", "compiled_law")
    if (not isinstance(plant, Plant) or _own(plant, "advance", "compiled_period") is None or law is None
            or _own(controller, "request_for_state", "request_into") is None or not references.sampled
            or scenario.sensor is not None or scenario.integrator != "rk4"
            or plant.compiled_period(row.state, row.tensions, dt, scenario.substeps, advanced) is None):
        return None
    bound = law()
    if bound is None or bound[0] is not compiled.dual_stage_request:
        return None
    load(compiled.planar_between)
    tables = (*plant.period_tables(), *bound[1])
    parts = np.array([getattr(row.parts[name], end) for name in ("state", "reference", "request", "tensions")
                      for end in ("start", "stop")], dtype=np.int64)
    data, substeps, kernel = row.row, scenario.substeps, compiled.planar_between

    def between(k: int, t: float) -> int:
        return kernel(data, ticks.block, len(ticks.status), t, (k + 1) * dt, advanced, parts, check.box, check.low,
                      check.high, references.block, k + 1 - references.first, dt, substeps, *tables)

    return between


def _row(scenario: Scenario) -> TickRow:
    return TickRow(scenario.initial_state.shape[0], scenario.record.reference_size, scenario.request_layout)


class _StateCheck:
    """The state check: a :class:`~taut.errors.DivergenceError` for a state that is not finite or outside the
    workspace box (one compiled call while it is neither)."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.box = np.arange(scenario.initial_state.shape[0], dtype=np.int64)[scenario.box]
        self.low, self.high = scenario.workspace_min, scenario.workspace_max

    def __call__(self, t: float, state: FloatArray) -> None:
        """Raise if ``state`` (at ``t``, s) is not finite or outside the box."""
        i = first_outside(state, self.box, self.low, self.high)
        if i == -2:
            raise DivergenceError(f"diverged at t = {t:.4f} s: the state is not finite")
        if i >= 0:
            names = self.scenario.box_names
            raise DivergenceError(f"diverged at t = {t:.4f} s: {names[i]} = {state[self.box[i]]:.4g} left the "
                                  f"workspace box [{self.low[i]:.4g}, {self.high[i]:.4g}]")


def _advance_continuous(scenario: Scenario, plant: Plant | SpatialPlant, t: float, state: FloatArray,
                        dt: float) -> FloatArray:
    """One control period with the controller and allocator inside the ODE's right-hand side."""
    row = _row(scenario)
    allocate = _Allocation(scenario, row)

    def rhs(tau: float, y: FloatArray) -> FloatArray:
        request = scenario.controller.request_for_state(y, scenario.trajectory(tau))
        scenario.request_layout.pack(request, row.request)
        allocate()
        return plant.derivative(tau, y, row.tensions.copy())

    try:
        _, states = integrate_reference(rhs, (t, t + dt), state, t_eval=[t + dt], rtol=1e-9, atol=1e-11)
    except RuntimeError as error:
        raise DivergenceError(f"at t = {t:.4f} s: {error}") from None
    return states[-1]


def run_closed_loop(config: ScenarioConfig | Scenario, out_dir: str | Path | None = None, *,
                    progress: Callable[[int], None] | None = None,
                    stop: Callable[[], bool] | None = None, allow_infeasible: bool | None = None) -> RunResult:
    """Run one scenario and return its log and summary.

    Before the first tick the trajectory is checked against the robot's wrench-feasible workspace
    (:func:`taut.sim.trajectory_check.check_trajectory`); a trajectory with an instant where no tensions
    within the limits give the wrench it needs is refused, unless allowed.

    Parameters
    ----------
    config : ScenarioConfig or Scenario
    out_dir : path, optional
        Folder for ``log.npz`` (written in chunks as the run goes; memory use
        does not grow with the run's length).  None keeps the log in memory
        (every tick, about 2.8 KB each for the crane).
    progress : callable, optional
        Called with the number of ticks done since the last call (a tqdm ``update``).
    stop : callable, optional
        Called before each tick; when it returns True the run ends there
        (``stop_reason`` :data:`INTERRUPTED`), e.g. ``threading.Event().is_set``.
    allow_infeasible : bool, optional
        Run without that check (None: the scenario's ``simulation.allow_infeasible``).

    Returns
    -------
    RunResult
        ``completed`` is False when the state diverged or ``stop`` ended the
        run; the log then holds every tick up to that point.  With
        ``out_dir`` its fields are read from ``log.npz`` on first access.
        The summary's ``healthy`` says whether the run did what it was asked.

    Raises
    ------
    InfeasibleTrajectoryError
        The trajectory leaves the wrench-feasible workspace (naming the first time and pose), before anything
        is run or written.
    """
    scenario = config if isinstance(config, Scenario) else build_scenario(config)
    if not (scenario.allow_infeasible if allow_infeasible is None else allow_infeasible):
        check_trajectory(scenario).raise_if_infeasible()
    plant = scenario.plant
    dt = 1.0 / scenario.control_rate
    n_ticks = round(scenario.duration * scenario.control_rate)
    summary = RunSummary(scenario.metadata)
    writer = LogWriter(out_dir, scenario.flush_every, scenario.metadata, on_chunk=summary.add)
    row = _row(scenario)
    ticks = TickLog(row, scenario.flush_every, _columns(scenario, row), writer)
    references = _References(scenario, row, n_ticks, dt)
    request = _request_stage(scenario, row)
    allocate = _Allocation(scenario, row)
    state = scenario.initial_state.copy()
    check = _StateCheck(scenario)
    continuous = scenario.integrator == "continuous"
    # a built-in plant's compiled period on the row's state and tensions (into its own buffer), else advance()
    bind = None if continuous else _own(plant, "advance", "compiled_period")
    advanced = np.empty_like(state)
    step = None if bind is None else bind(row.state, row.tensions, dt, scenario.substeps, advanced)
    between = _between(scenario, row, ticks, references, check, advanced)
    scenario.allocator.reset()
    load(first_outside)
    # The infeasibility LP and the least-squares fallback of an infeasible tick use scipy.optimize, which the
    # allocator imports at its first infeasible tick: imported here, so that no tick of a run waits for it.
    import scipy.optimize  # noqa: F401
    completed, message = False, ""
    sensor = scenario.sensor
    times = row.row
    prepared = False
    wall_start = time.perf_counter()
    try:
        for k in range(n_ticks):
            if stop is not None and stop():
                message = INTERRUPTED
                break
            t = k * dt
            # the stages of a tick (taut.sim.ticks): the state the controller sees, the reference, the request,
            # the allocation, the log, the plant's period; those after the allocation and those before the next
            # one's in one compiled call when they are all built in (between), which prepares the next tick
            if not prepared:
                times[0] = t
                row.state[...] = state
                check(t, state)
                reference = references(k, t)
                seen = state if sensor is None else sensor.observe(k, state)
                if request(seen, reference, t):
                    raise DivergenceError(f"diverged at t = {t:.4f} s: the requested wrench is not finite "
                                          f"(|x| up to {np.max(np.abs(state[scenario.box])):.3g})")
            status = allocate()
            if between is not None:
                code = between(k, t)
                ticks.commit(status, copied=True)
                prepared = code == compiled.PREPARED
                if code != compiled.PERIOD_FAILED:
                    state = advanced
                    if progress is not None:
                        progress(1)
                    continue
            else:
                ticks.commit(status, None if sensor is None else sensor.record(state))
            if sensor is not None:
                sensor.apply(k, row.tensions)
            if step is not None and step(t) == OK:
                state = advanced
            elif continuous:
                state = _advance_continuous(scenario, plant, t, state, dt)
            else:
                # The state and the tensions going in are finite and well-formed (checked above), so a
                # ValueError from the plant here can only be a non-finite intermediate RK4 stage.
                try:
                    # after a compiled period that failed (it wrote into its buffer), from the row's state
                    state = plant.advance(t, state if step is None else row.state.copy(), row.tensions, dt,
                                          scenario.substeps)
                except (FloatingPointError, ValueError) as error:
                    raise DivergenceError(f"diverged between t = {t:.4f} s and {t + dt:.4f} s: {error}") from None
            if progress is not None:
                progress(1)
        else:
            completed = True
    except DivergenceError as error:
        message = str(error)
    except KeyboardInterrupt:
        message = INTERRUPTED
        raise
    finally:
        wall = time.perf_counter() - wall_start
        writer.metadata.update(completed=completed, stop_reason=message, wall_time_s=wall)
        ticks.flush()
        log = writer.close()
    return RunResult(log, summary.result(log.metadata, wall_time=wall), completed, message)
