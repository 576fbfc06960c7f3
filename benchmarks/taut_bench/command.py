"""``taut bench``: run a benchmark suite and write results.json, recommendation.json, report.md and PNG plots.

Called by :mod:`taut.cli` through :func:`add_arguments` and :func:`main`.
Everything that can be checked before the run is checked before it (the
suite validates, the back-ends exist, the output folder takes files), so that
a run of minutes never ends in a usage error.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import tempfile
from pathlib import Path
from typing import Any

from tqdm import tqdm

from taut.atomic import write_text
from taut.errors import ConfigError, MissingDependencyError, UnknownBackendError
from taut.io import dumps_json, write_json
from taut_bench.suite import SET_NAMES, load_suite

EXIT_OK, EXIT_INVALID_RESULTS, EXIT_USAGE = 0, 1, 2
DEFAULT_OUT = "bench-results"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``taut bench``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``bench`` sub-parser.
    """
    parser.add_argument("--quick", action="store_true",
                        help="the small CI suite (packaged suite 'quick') instead of the full one")
    parser.add_argument("--suite", default=None,
                        help="a packaged suite's name (quick, full) or a path to a suite TOML (overrides --quick)")
    parser.add_argument("--backends", nargs="+", default=None, metavar="NAME",
                        help="back-ends to run (default: the suite's list); see `taut backends`")
    parser.add_argument("--sets", nargs="+", default=None, metavar="SET", choices=SET_NAMES,
                        help=f"problem sets to run (default: all of {', '.join(SET_NAMES)})")
    parser.add_argument("--out", default=DEFAULT_OUT, help=f"output folder (default: ./{DEFAULT_OUT})")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--redraw", default=None, metavar="RESULTS",
                        help="run nothing: draw the PNG plots again from a results file (results.json or "
                             "results.json.gz) into --out (default: the results file's folder)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--service", action="store_true",
                        help="benchmark taut serve instead: round trips over ipc and tcp beside the in-process "
                             "Allocator, throughput with 1/4/16 clients, paced 1 kHz clients (writes service.json "
                             "and service.md; --quick for a short run; the first of --backends is the back-end, "
                             "default daqp)")
    parser.add_argument("--paced-s", type=float, default=None, metavar="S",
                        help="with --service: how long each paced run lasts, s (default 60, 2 with --quick)")
    parser.add_argument("--paced-seconds", action=_SpeltOtherwise, nargs="?", help=argparse.SUPPRESS,
                        spelling="--paced-s")
    parser.add_argument("--baseline", default=None, metavar="SRC",
                        help="with --service: also serve the taut of another tree's src folder (PYTHONPATH) over "
                             "ipc and measure it in the same round-trip loops, as path 'ipc (baseline)'")


class _SpeltOtherwise(argparse.Action):
    """An option spelt outside the house vocabulary (durations end in ``-s``): refused, naming the option."""

    def __init__(self, *args: Any, spelling: str, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.spelling = spelling

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        parser.error(f"{option_string}: unknown option, did you mean {self.spelling}?")


def _usage(message: str) -> int:
    print(f"taut bench: {message}", file=sys.stderr)
    return EXIT_USAGE


def main(args: argparse.Namespace) -> int:
    """Run the suite (or, with ``--service``, the service benchmark); 0 on success, 1 if the results do
    not validate (kept aside), 2 on a bad argument.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of :func:`add_arguments`.
    """
    if args.service:
        return _service(args)
    if args.redraw is not None:
        return _redraw(Path(args.redraw), None if args.out == DEFAULT_OUT else Path(args.out))
    from jsonschema import ValidationError

    from taut_bench.engine import resolve_backends, run_suite
    from taut_bench.plots import write_plots
    from taut_bench.recommend import recommend
    from taut_bench.report import write_report
    from taut_bench.results import validate

    try:
        suite = load_suite(args.suite or ("quick" if args.quick else "full"))
    except ConfigError as error:
        return _usage(f"--suite: {error}" if args.suite else str(error))
    try:
        _, skipped = resolve_backends(suite, args.backends)
    except UnknownBackendError as error:
        return _usage(f"{'--backends' if args.backends else f'suite {suite.name}: backends'}: {error}")
    missing = [f"{name!r} {skipped[name]}" for name in args.backends or [] if name in skipped]
    if missing:
        # asked for by name: a typo in the solver part (qpsolvers:daqpp) must not end in an empty report
        return _usage(f"--backends: {'; '.join(missing)} (see `taut backends`)")
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        # fail now, not after a run of minutes, if the folder cannot take files
        tempfile.TemporaryFile(dir=out).close()
    except OSError as error:
        return _usage(f"--out {args.out}: cannot write there ({error.strerror})")
    command = "taut bench " + " ".join(shlex.quote(arg) for arg in sys.argv[2:]) if len(sys.argv) > 1 else ""
    bar = tqdm(total=0, unit="problem", disable=args.no_progress, desc=f"taut bench ({suite.name})")

    def set_total(total: int) -> None:
        bar.total = total
        bar.refresh()

    try:
        results = run_suite(suite, backends=args.backends, sets=args.sets, quick=suite.name == "quick",
                            command=command.strip(), progress=bar.update, set_total=set_total,
                            log=bar.set_postfix_str)
    finally:
        bar.close()
    # compact separators: the per-problem columns would double the file with indentation
    text = dumps_json(results, compact=True) + "\n"
    try:
        validate(results)
    except ValidationError as error:
        # a bug in the bench, not in the user's input: keep the run, say where the file breaks the schema
        write_text(out / "results.invalid.json", text)
        where = "/".join(map(str, error.absolute_path)) or "(top level)"
        print(f"taut bench: the results do not match the schema at {where}: {error.message}; kept in "
              f"{out / 'results.invalid.json'}", file=sys.stderr)
        return EXIT_INVALID_RESULTS
    recommendation = recommend(results)
    write_text(out / "results.json", text)
    write_json(out / "recommendation.json", recommendation.model_dump(), indent=1)
    write_text(out / "report.md", write_report(results))
    if not args.no_plots:
        write_plots(results, out)
    print(f"taut bench: wrote {out / 'results.json'}, {out / 'recommendation.json'} and {out / 'report.md'} "
          f"({results['wall_time_s']:.0f} s)")
    return EXIT_OK


def _redraw(results_file: Path, out: Path | None) -> int:
    """``taut bench --redraw RESULTS``: the plots of a finished run, drawn again from its results file."""
    from jsonschema import ValidationError

    from taut_bench.plots import write_plots
    from taut_bench.results import load

    try:
        results = load(results_file)
    except OSError as error:
        return _usage(f"--redraw {results_file}: cannot read it ({error.strerror})")
    except (ValueError, ValidationError) as error:
        return _usage(f"--redraw {results_file}: not a results file of this bench ({getattr(error, 'message', error)})")
    out = results_file.parent if out is None else out
    try:
        out.mkdir(parents=True, exist_ok=True)
        paths = write_plots(results, out)
    except OSError as error:
        return _usage(f"--out {out}: cannot write there ({error.strerror})")
    print(f"taut bench: drew {', '.join(str(path) for path in paths) or 'no plots (the results have no runs)'}")
    return EXIT_OK


def _service(args: argparse.Namespace) -> int:
    """``taut bench --service``: see :mod:`taut_bench.service`."""
    from taut.settings import validate_table

    try:
        from taut.service.client import Client  # noqa: F401 -- the service extra must be installed
        from taut_bench import service
    except MissingDependencyError as error:
        return _usage(f"--service: {error}")
    backend = args.backends[0] if args.backends else "daqp"
    settings = (service.ServiceBenchSettings.quick(backend) if args.quick
                else service.ServiceBenchSettings(backend=backend))
    for flag, key, value in (("--paced-s", "paced_s", args.paced_s),
                             ("--baseline", "baseline", args.baseline)):
        if value is not None:
            try:
                settings = validate_table(service.ServiceBenchSettings, {**settings.model_dump(), key: value}, flag)
            except ConfigError as error:
                return _usage(str(error))
    return service.main(Path(args.out), settings)
