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

from taut.allocation import AllocationResult, Status
from taut.allocation.nullspace import null_space_interval
from taut.config import ScenarioConfig
from taut.control import AllocationRequest
from taut.errors import DivergenceError, RankDeficientError
from taut.jit import kernel
from taut.sim.integrators import integrate_reference
from taut.sim.log import LogWriter, SimulationLog
from taut.sim.plant import Plant, SpatialPlant
from taut.sim.scenario import Scenario, build_scenario
from taut.sim.summary import INTERRUPTED, RunSummary
from taut.sim.trajectory_check import check_trajectory
from taut.typing import FloatArray

__all__ = ["INTERRUPTED", "SINGULAR", "RunResult", "Scenario", "TickOutcome", "build_scenario", "run_closed_loop"]


#: Status string of a tick whose W was rank deficient (no allocation problem exists).
SINGULAR = "singular"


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


@dataclass(frozen=True)
class TickOutcome:
    """Tensions of one tick and what produced them.

    Parameters
    ----------
    request : AllocationRequest
        What the controller asked for.
    tensions : ndarray
        (n,) the tensions applied, N.
    status : str
        The allocation's status, or ``"singular"`` at a rank-deficient pose
        (least-squares tensions clipped to the bounds).
    solve_time : float
        The back-end call, s.
    allocation_time : float
        The whole allocation of the tick (problem, solve, checks, fallback), s.
    wrench_residual : float
        ``||W T - w||_inf``, N or N m.
    m_interval : tuple of float
        ``(m_lo, m_hi)`` of the null-space variable for r = 1, N (NaN otherwise).
    m : float
        The chosen m, N (NaN when r != 1).
    """

    request: AllocationRequest
    tensions: FloatArray
    status: str
    solve_time: float
    allocation_time: float
    wrench_residual: float
    m_interval: tuple[float, float]
    m: float


def _allocate(scenario: Scenario, request: AllocationRequest) -> TickOutcome:
    """Tensions for one tick; ``allocation_time`` covers all of it (problem, solve, checks, fallback)."""
    start = time.perf_counter()
    nan_pair = (math.nan, math.nan)
    try:
        problem = request.problem(scenario.t_min, scenario.t_max)
    except RankDeficientError:
        # No allocation problem exists at a singular pose: take the min-norm
        # least-squares tensions within the bounds and flag the tick.
        with np.errstate(over="ignore", invalid="ignore"):
            tensions = np.clip(np.linalg.lstsq(request.W, request.w, rcond=None)[0], scenario.t_min,
                               scenario.t_max)
        if not np.all(np.isfinite(tensions)):
            raise DivergenceError(f"the least-squares tensions of a singular pose are not finite (|w| up to "
                                  f"{np.max(np.abs(request.w)):.3g})") from None
        residual = float(np.max(np.abs(request.W @ tensions - request.w)))
        return TickOutcome(request, tensions, SINGULAR, 0.0, time.perf_counter() - start, residual,
                           nan_pair, math.nan)
    result: AllocationResult = scenario.allocator.solve(problem)
    interval = result.info.get("m_interval")
    m = result.info.get("m")
    if problem.redundancy == 1 and interval is None:
        space = null_space_interval(problem.W, problem.w, problem.t_min, problem.t_max)
        interval = (space.m_lo, space.m_hi)
        m = float(space.direction @ (result.tensions - space.t_particular))
    return TickOutcome(request, np.asarray(result.tensions, float), str(Status(result.status).value),
                       float(result.solve_time), time.perf_counter() - start, float(result.wrench_residual),
                       tuple(interval) if interval is not None else nan_pair,
                       float(m) if m is not None else math.nan)


@kernel("f1 f1 f1 f1")
def _first_outside(state: FloatArray, box: FloatArray, low: FloatArray, high: FloatArray) -> int:
    """-2 if ``state`` is not finite, else the first index of ``box`` (the state's box coordinates) outside
    ``[low, high]``, -1 when none is."""
    for value in state:
        if not math.isfinite(value):
            return -2
    for i in range(box.shape[0]):
        if box[i] < low[i] or box[i] > high[i]:
            return i
    return -1


def _check_state(scenario: Scenario, t: float, state: FloatArray) -> None:
    x = state[scenario.box]
    i = _first_outside(state, x, scenario.workspace_min, scenario.workspace_max)
    if i == -2:
        raise DivergenceError(f"diverged at t = {t:.4f} s: the state is not finite")
    if i >= 0:
        names = scenario.box_names
        raise DivergenceError(f"diverged at t = {t:.4f} s: {names[i]} = {x[i]:.4g} left the workspace box "
                         f"[{scenario.workspace_min[i]:.4g}, {scenario.workspace_max[i]:.4g}]")


def _advance_continuous(scenario: Scenario, plant: Plant | SpatialPlant, t: float, state: FloatArray,
                        dt: float) -> FloatArray:
    """One control period with the controller and allocator inside the ODE's right-hand side."""
    def rhs(tau: float, y: FloatArray) -> FloatArray:
        request = scenario.controller.request_for_state(y, scenario.trajectory(tau))
        return plant.derivative(tau, y, _allocate(scenario, request).tensions)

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
    state = scenario.initial_state.copy()
    scenario.allocator.reset()
    completed, message = False, ""
    psi_index = scenario.psi_index
    no_term = np.zeros(scenario.robot.n_cables)
    wall_start = time.perf_counter()
    try:
        for k in range(n_ticks):
            if stop is not None and stop():
                message = INTERRUPTED
                break
            t = k * dt
            _check_state(scenario, t, state)
            reference = scenario.trajectory(t)
            seen = state if scenario.sensor is None else scenario.sensor.observe(k, state)
            request = scenario.controller.request_for_state(seen, reference)
            if not (np.isfinite(request.w).all() and np.isfinite(request.W).all()):
                raise DivergenceError(f"diverged at t = {t:.4f} s: the requested wrench is not finite "
                                 f"(|x| up to {np.max(np.abs(state[scenario.box])):.3g})")
            outcome = _allocate(scenario, request)
            writer.append(
                t=t, **scenario.record(state, reference),
                wrench=request.w, sliding=request.sliding, gains=request.gains,
                disturbance_bound=request.disturbance_bound, tensions=outcome.tensions,
                status=outcome.status, solve_time=outcome.solve_time, allocation_time=outcome.allocation_time,
                wrench_residual=outcome.wrench_residual, m_interval=np.array(outcome.m_interval),
                m=outcome.m, psi_b=state[psi_index] if psi_index is not None else math.nan,
                psi_target=request.psi_target, alloc_W=request.W, alloc_w=request.w,
                alloc_term_a=request.term_a if request.term_a is not None else no_term,
                alloc_term_b=request.term_b, **({} if scenario.sensor is None else scenario.sensor.record(state)),
            )
            if scenario.sensor is not None:
                scenario.sensor.apply(k, outcome.tensions)
            if scenario.integrator == "continuous":
                state = _advance_continuous(scenario, plant, t, state, dt)
            else:
                # The state and the tensions going in are finite and well-formed (checked above), so a
                # ValueError from the plant here can only be a non-finite intermediate RK4 stage.
                try:
                    state = plant.advance(t, state, outcome.tensions, dt, scenario.substeps)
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
        log = writer.close()
    return RunResult(log, summary.result(log.metadata, wall_time=wall), completed, message)
