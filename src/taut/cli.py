"""The ``taut`` command line: ``simulate``, ``backends``, ``bench``, ``workspace``, ``serve``, ``sweep``, ``view``.

Exit codes: 0 success, 1 a run that stopped early (diverged) or is not
healthy (ticks after the transient without a verified allocation, tracking
beyond the controller's bound: one warning line each), 2 invalid input
(config, back-end name, flag, a trajectory that leaves the wrench-feasible
workspace), 130 interrupted (Ctrl-C at any point, start-up included, exits
130 with one line and no traceback).

Ctrl-C is taken at safe points, never in the middle of something
(:class:`Interrupts`): :func:`main` first blocks SIGINT, so that it stays
pending whatever runs (an import, a file write, a solver that would install
its own SIGINT handler for the length of a solve, as OSQP does, and swallow
it), and every thread started later (BLAS pools, solvers) has it blocked
too; a handler that only counts receives it when the command polls.  During
start-up (parsing, imports, the config) a poll after each step ends the
command with ``taut: interrupted``; ``taut simulate`` polls once per tick (the
``stop`` of the closed loop), so the run ends at a tick boundary and the log
and summary.json are written whole; further Ctrl-C while it finishes are
ignored (one line says so).  Subcommands that do not poll (``backends``,
``bench``, ...) get Python's usual KeyboardInterrupt back before they start.
A SIGINT before ``main`` runs (interpreter start-up, ``site`` and its
``.pth`` files, the import of this module, however long the machine's load
makes them) is outside any Python program's reach and gets Python's
default handling (see docs/reliability.md).

Heavy modules (numpy, the solvers) are imported inside the handlers, after
the interrupt handling is in place.
"""

from __future__ import annotations

# Light imports only: a Ctrl-C while this module is imported comes before main() can take it, so the fewer
# milliseconds that takes the better (json, numpy and the rest come inside the handlers).
import argparse
import importlib
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

from taut.command_line import (
    EXIT_INTERRUPTED,
    EXIT_RUN_FAILED,
    missing_figures,
    output_error,
    output_folder,
    usage_error,
)


def _error(message: str) -> int:
    return usage_error("taut", message)


def _interrupted() -> int:
    print("taut: interrupted", file=sys.stderr)
    return EXIT_INTERRUPTED


class Interrupts:
    """SIGINT held pending and taken at the points the command chooses (see the module docstring).

    :meth:`install` blocks SIGINT in the calling (main) thread, and so in
    every thread it starts later, and installs a handler that counts;
    :meth:`poll` unblocks it for an instant, which runs the handler for a
    pending one.  Several SIGINTs between two polls count as one.  Without
    ``signal.pthread_sigmask`` (Windows) the handler counts as they come.
    """

    def __init__(self) -> None:
        self.count = 0
        self._previous_handler: object = None
        self._previous_mask: set[int | signal.Signals] | None = None
        self._installed = False

    def _handle(self, signum: int, frame: object) -> None:
        self.count += 1

    def install(self) -> None:
        """Take over SIGINT (only the main thread can; elsewhere this does nothing)."""
        try:
            self._previous_handler = signal.signal(signal.SIGINT, self._handle)
        except ValueError:
            return
        self._installed = True
        if hasattr(signal, "pthread_sigmask"):
            self._previous_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})

    def poll(self) -> int:
        """Take a pending SIGINT; the number taken so far."""
        # sigpending is one system call, the mask's unblocking and blocking two: a run polls every tick
        if self._previous_mask is not None and signal.SIGINT in signal.sigpending():
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})   # runs the handler for a pending one
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        return self.count

    def requested(self) -> bool:
        """Whether a SIGINT has arrived (polls)."""
        return self.poll() > 0

    def release(self) -> None:
        """Give SIGINT back: the previous signal mask and handler (a pending one is taken first)."""
        if not self._installed:
            return
        self.poll()
        if self._previous_mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, self._previous_mask)
            self._previous_mask = None
        signal.signal(signal.SIGINT, self._previous_handler)  # type: ignore[arg-type]
        self._installed = False


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("simulate", help="run one closed-loop scenario",
                            description="Run a closed-loop scenario (default: crane, reduced controller, "
                                        "qpsolvers:daqp) and write log.npz, summary.json and figures.")
    parser.add_argument("config", nargs="?", default=None,
                        help="scenario TOML file or packaged scenario name (default: crane-reduced; "
                             "packaged: paper-full, paper-reduced, crane-full, crane-reduced)")
    parser.add_argument("--backend", help="allocation back-end, e.g. interval, closed-form, osqp, qpsolvers:daqp "
                                          "(the file's allocation.options are for its own back-end and are dropped)")
    parser.add_argument("--duration", type=float, help="simulated time, s")
    parser.add_argument("--out", type=output_folder, default=None,
                        help="output folder (default: runs/<scenario>)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="settings",
                        help="override one setting, value in TOML syntax, e.g. "
                             "--set controller.gravity_compensation=true (repeatable)")
    parser.add_argument("--allow-infeasible", action="store_true",
                        help="run even if the trajectory leaves the wrench-feasible workspace (checked before the "
                             "run; as simulation.allow_infeasible = true)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=_simulate, stops_on_interrupt=True)


def _overrides(args: argparse.Namespace) -> tuple[dict[str, object], dict[str, str]]:
    """The ``--set``/``--duration``/``--backend`` overrides and, per key, the flag that gave it."""
    overrides, labels = _parse_settings(args.settings)
    if args.duration is not None:
        overrides["simulation.duration"] = args.duration
        labels["simulation.duration"] = f"--duration {args.duration:g}"
    if args.backend is not None:
        overrides["allocation.backend"] = args.backend
        labels["allocation.backend"] = f"--backend {args.backend}"
    return overrides, labels


def _simulate(args: argparse.Namespace) -> int:
    interrupts: Interrupts = getattr(args, "interrupts", None) or Interrupts()
    from tqdm import tqdm

    from taut.config import attribute, load_config
    from taut.errors import TautError
    from taut.io import write_json
    from taut.sim.closed_loop import build_scenario, run_closed_loop
    from taut.sim.trajectory_check import check_trajectory

    if interrupts.requested():
        return _interrupted()
    try:
        overrides, labels = _overrides(args)
        config = load_config(args.config, overrides, labels)
    except ValueError as error:
        return _error(str(error))
    if interrupts.requested():
        return _interrupted()
    try:
        scenario = build_scenario(config)
    except (TautError, ValueError) as error:
        return _error(attribute(str(error).replace("\n", " "), str(config.source), labels))
    if interrupts.requested():
        return _interrupted()
    check = check_trajectory(scenario)
    if not check.feasible:
        if not (args.allow_infeasible or scenario.allow_infeasible):
            return _error(f"{check.message}; --allow-infeasible runs it anyway")
        print(f"taut simulate: warning: {check.message}; running it as asked "
              f"({'--allow-infeasible' if args.allow_infeasible else 'simulation.allow_infeasible'})", file=sys.stderr)
    problem = missing_figures("taut simulate", args.no_plots)
    if problem is not None:
        return _error(problem)
    name = config.name or Path(str(config.source)).stem
    out = args.out if args.out is not None else Path("runs") / name
    if interrupts.requested():
        return _interrupted()
    problem = output_error(out, given=args.out is not None)
    if problem is not None:
        return _error(problem)
    # The folder holds this run's files only: a summary or a figure of an earlier run must not stand next to
    # a log of this one if this run stops before it writes its own (the log writer clears the old log).
    from taut.plots import FIGURES

    for stale in ("summary.json", *FIGURES):
        (out / stale).unlink(missing_ok=True)
    n_ticks = round(scenario.duration * scenario.control_rate)
    print(f"taut simulate: {name} ({scenario.metadata['mode']}, back-end {scenario.backend}, "
          f"{scenario.duration:g} s at {scenario.control_rate:g} Hz) -> {out}", file=sys.stderr)
    bar = tqdm(total=n_ticks, unit="tick", disable=args.quiet, mininterval=0.5, file=sys.stderr)

    def stop() -> bool:
        if not interrupts.poll():
            return False
        bar.write("taut simulate: Ctrl-C: stopping at this tick; writing the log and the summary (further Ctrl-C "
                  "are ignored)", file=sys.stderr)
        return True

    try:
        result = run_closed_loop(scenario, out, progress=bar.update, stop=stop, allow_infeasible=True)  # checked
    finally:
        bar.close()
    summary = result.summary
    write_json(out / "summary.json", summary)
    seen = interrupts.count
    figures = not args.no_plots and not interrupts.poll()
    if figures:
        from taut.plots import plot_run

        plot_run(result.log, out)
    if interrupts.poll():
        when = (f"after {summary['n_ticks']} of {n_ticks} ticks" if result.interrupted
                else "after the run ended" + ("" if figures or args.no_plots else " (figures not drawn)"))
        ignored = " (further Ctrl-C were ignored while it finished)" if 0 < seen < interrupts.count else ""
        print(f"taut simulate: interrupted {when}; the log is in {out / 'log.npz'}, its summary in "
              f"{out / 'summary.json'}{ignored}", file=sys.stderr)
        return EXIT_INTERRUPTED
    _print_summary(summary, out, figures=not args.no_plots)
    if not result.completed:
        print(f"taut simulate: stopped early: {result.message} (log kept in {out / 'log.npz'})", file=sys.stderr)
        return EXIT_RUN_FAILED
    for reason in summary["health_reasons"]:
        print(f"taut simulate: warning: {reason}", file=sys.stderr)
    return 0 if result.healthy else EXIT_RUN_FAILED


def _parse_settings(settings: list[str]) -> tuple[dict[str, object], dict[str, str]]:
    """``["a.b=1", "c.d=\"x\""]`` -> ``{"a.b": 1, "c.d": "x"}`` and, per key, the flag that set it
    (the last one, for a key given twice); a value that is not TOML is a string, text after a value an error."""
    import re

    from taut.errors import ConfigError
    from taut.io import toml_value

    values: dict[str, object] = {}
    labels: dict[str, str] = {}
    for item in settings:
        key, sep, text = item.partition("=")
        parts = [part.strip() for part in key.split(".")]
        # Every key of a scenario (and of a back-end's options) is a TOML bare key: letters, digits, _ and -.
        if not sep or not all(re.fullmatch(r"[A-Za-z0-9_-]+", part) for part in parts):
            raise ConfigError(f"--set expects KEY=VALUE with a dotted key such as controller.eta, got {item!r}")
        key = ".".join(parts)
        values[key] = toml_value(text, f"--set {item if item.isprintable() else repr(item)}")
        labels[key] = f"--set {item}"
    return values, labels


def _print_summary(summary: dict, out: Path, figures: bool) -> None:
    def fmt(values: list[float]) -> str:
        return "[" + ", ".join(f"{v:.1f}" for v in values) + "]"

    psi = summary.get("psi_b_range_deg")
    factor = summary.get("realtime_factor")
    lines = [f"completed: {summary['completed']}   healthy: {summary['healthy']}   ticks: {summary['n_ticks']}   "
             "real-time factor: " + (f"{factor:.2f}" if factor else "-")]
    if summary["n_ticks"]:
        lines += [
            f"tension min per cable (after {summary['transient_s']:g} s) [N]: {fmt(summary['tension_min'])}",
            f"tension max per cable (after {summary['transient_s']:g} s) [N]: {fmt(summary['tension_max'])}",
            f"tension max per cable (whole run, transient included) [N]: {fmt(summary['tension_max_whole_run'])}",
            f"allocation status: optimal {summary['fraction_optimal']:.4f}, "
            f"feasible {summary['fraction_feasible']:.4f}, relaxed {summary['fraction_relaxed']:.4f}, "
            f"infeasible {summary['fraction_infeasible']:.4f}, singular {summary['fraction_singular']:.4f}",
            "tracking rms: " + ", ".join(f"{k} {v:.2e} {summary['tracking_units'].get(k, '')}".rstrip()
                                         for k, v in summary["tracking_rms"].items()),
        ]
        if psi:
            lines.append(f"psi_b range [deg]: {psi[0]:.2f} .. {psi[1]:.2f}")
        if any(summary["negative_tension_fraction"]):
            lines.append("share of ticks with negative tension per cable: "
                         + ", ".join(f"{v:.3f}" for v in summary["negative_tension_fraction"]))
        if summary.get("allocation_time_median_s") is not None:
            lines.append(f"allocation time median {summary['allocation_time_median_s'] * 1e6:.0f} us, "
                         f"p99 {summary['allocation_time_p99_s'] * 1e6:.0f} us (back-end call alone: median "
                         f"{summary['solver_time_median_s'] * 1e6:.0f} us, p99 "
                         f"{summary['solver_time_p99_s'] * 1e6:.0f} us)")
    lines.append(f"wrote {out}/log.npz, summary.json" + (" and figures" if figures else ""))
    print("\n".join(lines))


def _add_backends(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("backends", help="list the allocation back-ends and the packages they need")
    parser.add_argument("--recommend", action="store_true",
                        help="which back-end to use per redundancy and objective, in a control loop and for "
                             "analysis, as the committed benchmark run measured it")
    parser.set_defaults(handler=_backends)


def _backends(args: argparse.Namespace) -> int:
    from taut.allocation.registry import available_backends, backend_table

    if args.recommend:
        from taut.allocation.recommendation import RULE, load_recommendation, provenance_line, recommendation_table

        recommendation = load_recommendation()
        print(f"Measured by {provenance_line(recommendation)}: the times are that machine's.\n\n{RULE}\n")
        print(recommendation_table(recommendation), end="")
        return 0

    rows = backend_table()
    width = max(len(r[0]) for r in rows)
    pkg_width = max(len(r[1]) for r in rows)
    print(f"{'family':<{width}}  {'packages':<{pkg_width}}  installed  description")
    for family, packages, description, installed in rows:
        print(f"{family:<{width}}  {packages:<{pkg_width}}  {'yes' if installed else 'no ':<9}  {description}")
    print("\nusable names here: " + ", ".join(available_backends()))
    print(_kernels_line())
    return 0


def _kernels_line() -> str:
    """Whether taut's kernels are compiled here (as plain Python, a debugging mode, they are many times slower)."""
    from taut import jit

    if jit.COMPILED:
        from importlib.metadata import version

        return f"kernels: compiled (numba {version('numba')})"
    return "kernels: plain Python, many times slower per tick (NUMBA_DISABLE_JIT is set: a debugging mode)"



#: Subcommands whose arguments and handler live in their package's ``command`` module: (help, description).
_PACKAGE_COMMANDS = {
    "workspace": ("wrench-feasible workspace of a spatial robot on a grid",
                  "Verdict and capacity margin on a grid of positions for one orientation or a set; writes the "
                  "table, summary.json (volume with its grid error) and figures."),
    "view": ("a run or a workspace as one self-contained HTML page with a 3-D scene",
             "Write FOLDER/view.html: the frame, anchors and cables coloured by tension, the platform along the "
             "run with a time slider, desired and actual paths, or a workspace's cells coloured by capacity "
             "margin with a slice slider (plotly.js embedded: works offline)."),
    "sweep": ("run a sweep file's cells on Dask into a Parquet table",
              "Closed-loop runs (or workspace chunks) over a grid or a random sample of settings, on a local "
              "Dask cluster or an existing one; one Parquet row per cell, resumable, and the sweep file's "
              "figures."),
}


def _add_package_command(sub: argparse._SubParsersAction, name: str) -> None:
    command = importlib.import_module(f"taut.{name}.command")
    help_text, description = _PACKAGE_COMMANDS[name]
    parser = sub.add_parser(name, help=help_text, description=description)
    command.add_arguments(parser)
    parser.set_defaults(handler=command.main)


#: Subcommands of other distributions, found through the entry points of group ``taut.commands`` (a module
#: with ``add_arguments`` and ``main``): name -> (help, distribution, how to install it).
_PLUGIN_COMMANDS = {
    "bench": ("benchmark the allocation back-ends", "taut-bench",
              "pip install ./benchmarks (the benchmarks/ folder of a taut checkout)"),
}


def _add_plugin_command(sub: argparse._SubParsersAction, name: str) -> None:
    from importlib.metadata import entry_points

    help_text, distribution, install = _PLUGIN_COMMANDS[name]
    found = entry_points(group="taut.commands", name=name)
    if not found:
        # Every argument is taken as it is (no option prefix), so that the one line below comes instead of a
        # usage error about the options of a command that is not there.
        parser = sub.add_parser(name, help=f"{help_text} (needs {distribution})", add_help=False, prefix_chars="\0")
        parser.add_argument("arguments", nargs="*")
        parser.set_defaults(handler=lambda args: _error(f"taut {name} needs the package {distribution}: {install}"))
        return
    command = next(iter(found)).load()
    parser = sub.add_parser(name, help=help_text)
    command.add_arguments(parser)
    parser.set_defaults(handler=command.main)


def _add_serve(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("serve", help="serve the allocator to controllers outside Python (ZeroMQ)",
                            description="Serve allocation sessions over ZeroMQ with MessagePack messages "
                                        "(docs/service.md). Binds loopback only unless told otherwise; a "
                                        "non-loopback endpoint needs CURVE keys or --insecure. Stops on "
                                        "SIGINT/SIGTERM after answering the request in hand (exit 0).")
    parser.add_argument("--config", type=Path, default=None, metavar="FILE",
                        help="server.toml: bind, [limits], [curve] (default: built-in defaults)")
    parser.add_argument("--bind", default=None, metavar="ENDPOINT",
                        help="ipc://PATH or tcp://HOST:PORT (overrides the config; default tcp://127.0.0.1:5757)")
    parser.add_argument("--insecure", action="store_true",
                        help="allow a non-loopback endpoint without CURVE authentication")
    parser.add_argument("--keygen", type=Path, default=None, metavar="DIR",
                        help="write a server and a client CURVE key pair into DIR and exit")
    parser.add_argument("--stop-after", type=float, default=None, metavar="SECONDS",
                        help="stop by itself after this long (tests, benchmarks)")
    parser.set_defaults(handler=_serve)


def _serve(args: argparse.Namespace) -> int:
    import logging
    import os

    from taut.errors import ConfigError, MissingDependencyError

    try:
        from taut.service.config import load_server_config
        from taut.service.keys import generate_keys
        from taut.service.transport import serve
    except MissingDependencyError as error:
        return _error(str(error))
    if args.keygen is not None:
        try:
            paths = generate_keys(args.keygen)
        except ConfigError as error:
            return _error(str(error))
        print(f"wrote {paths['server_secret']} (server, keep secret), {paths['server_public']} (give to clients), "
              f"{paths['client_secret']} (client, keep secret) and {paths['authorized_clients']}/ (admitted "
              f"clients). In server.toml:\n[curve]\nserver_secret_key = \"{paths['server_secret']}\"\n"
              f"authorized_clients = \"{paths['authorized_clients']}\"")
        return 0
    if args.stop_after is not None and not args.stop_after > 0.0:
        return _error(f"--stop-after must be > 0 s, got {args.stop_after}")
    logging.basicConfig(stream=sys.stderr, level=logging.INFO, format="taut serve: %(message)s")
    try:
        config = load_server_config(args.config)
        if args.bind is not None:
            from taut.service.config import endpoint_host

            try:
                endpoint_host(args.bind)
            except ValueError as error:
                return _error(f"--bind: {error}")
            config = config.model_copy(update={"bind": args.bind})
        code = serve(config, insecure=args.insecure, stop_after=args.stop_after)
    except ConfigError as error:
        return _error(str(error))
    # Everything is closed (sessions, sockets, worker processes killed): what is left is the interpreter's
    # teardown of the solver packages, 1-2 s on a loaded machine, and the server stops within 2 s.
    logging.shutdown()
    sys.stdout.flush()
    os._exit(code)


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``taut``."""
    from taut import __version__

    parser = argparse.ArgumentParser(prog="taut", description="Tension allocation for cable-driven robots.")
    parser.add_argument("--version", action="version", version=f"taut {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_simulate(sub)
    _add_backends(sub)
    _add_plugin_command(sub, "bench")
    _add_package_command(sub, "workspace")
    _add_serve(sub)
    _add_package_command(sub, "sweep")
    _add_package_command(sub, "view")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``taut`` script; returns the exit code.

    SIGINT is blocked and taken at safe points from the first line on (see the
    module docstring).  The previous handler and signal mask are put back on
    return when ``argv`` is given (a caller inside Python); as the program
    (``argv`` None) SIGINT stays blocked until the interpreter exits, so that a
    late Ctrl-C cannot raise on the way out.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``).
    """
    interrupts = Interrupts()
    interrupts.install()
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if interrupts.requested():
            return _interrupted()
        if getattr(args, "stops_on_interrupt", False):
            args.interrupts = interrupts
        else:
            interrupts.release()
        return int(args.handler(args) or 0)
    except KeyboardInterrupt:
        return _interrupted()
    finally:
        if argv is not None:
            interrupts.release()


if __name__ == "__main__":
    sys.exit(main())
