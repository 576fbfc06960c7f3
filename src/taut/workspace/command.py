"""``taut workspace``: a spatial robot's workspace on a grid (wrench-feasible, or the conditions of ``--condition``).

Writes ``workspace.parquet`` (``workspace.csv`` without pyarrow or with
``--format csv``), ``summary.json`` and the figures
``slices.png`` and ``workspace_3d.png`` to ``--out``.  Called by :mod:`taut.cli`
through :func:`add_arguments` and :func:`main`.  Exit codes: 0 done, 2 bad
input (one line naming the argument), 130 interrupted.  Like the rest of the
command line it imports numpy and the solvers inside :func:`main` only.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from taut.command_line import EXIT_INTERRUPTED, missing_extra, missing_figures, output_error, output_folder, usage_error
from taut.errors import TautError, WorkspaceError
from taut.io import TABLE_FORMATS, default_table_format

if TYPE_CHECKING:
    import numpy as np

METHODS = ("auto", "exact", "lp")       # taut.workspace.feasibility.METHODS, checked there
CONDITIONS = ("wrench-feasible", "static", "dynamic-feasible", "wrench-closure",
              "interference-free")      # taut.workspace.conditions.CONDITIONS
FORMATS = TABLE_FORMATS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``taut workspace``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``workspace`` sub-command's parser.
    """
    parser.add_argument("robot", help="packaged spatial robot (cogiro, ipanema3, caroca, cable_robot_simulator), "
                                      "a robot TOML file, or a CASPR *_bodies.xml (with --cables)")
    parser.add_argument("--cables", type=Path, default=None, help="CASPR *_cables.xml (when ROBOT is a bodies file)")
    parser.add_argument("--cable-set", default=None, help="CASPR cable set id (default: the file's default set)")
    parser.add_argument("--rotation", action="append", nargs="+", default=None, metavar="A,B,C",
                        help="platform orientation, Euler XYZ angles in degrees (R = Rx(A) Ry(B) Rz(C)), as "
                             "A,B,C or A B C; repeat for an orientation set that must be feasible in every "
                             "orientation (default 0,0,0)")
    parser.add_argument("--bounds", nargs="+", default=None, metavar="XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX",
                        help="grid box in m, comma- or space-separated (default: the frame anchors' bounding "
                             "box, down to z = 0)")
    parser.add_argument("--step", type=float, default=None,
                        help="grid step in m (default: about 10^5 cells in the box)")
    parser.add_argument("--payload", type=float, default=0.0, help="point mass at the centre of mass, kg")
    parser.add_argument("--wrench", nargs="+", default=None, metavar="FX,FY,FZ,MX,MY,MZ",
                        help="constant wrench the cables must supply on top of gravity (N, N m about the "
                             "platform's reference point, base frame)")
    parser.add_argument("--wrench-box", nargs="+", default=None, metavar="DFX,DFY,DFZ,DMX,DMY,DMZ",
                        help="half-widths of a wrench box around the static wrench: every wrench in it must "
                             "be feasible")
    parser.add_argument("--t-min", type=float, default=None, help="lower tension limit of every cable, N "
                                                                  "(default: the robot's)")
    parser.add_argument("--t-max", type=float, default=None, help="upper tension limit of every cable, N "
                                                                  "(default: the robot's)")
    parser.add_argument("--method", choices=METHODS, default="auto",
                        help="exact vertex enumeration (redundancy <= 2), one HiGHS LP per pose, or auto")
    parser.add_argument("--condition", action="append", choices=CONDITIONS, default=None,
                        help="the condition a cell must meet (repeat: all of them; default wrench-feasible); "
                             "dynamic-feasible needs --acceleration-box")
    parser.add_argument("--acceleration-box", nargs="+", default=None, metavar="AX,AY,AZ,ALX,ALY,ALZ",
                        help="half-widths of the accelerations at rest dynamic-feasible asks for, m/s^2 and rad/s^2")
    parser.add_argument("--clearance", type=float, default=None,
                        help="distance (m) interference-free keeps between cables (default: the robot's)")
    parser.add_argument("--home", nargs="+", default=None, metavar="X,Y,Z",
                        help="position whose connected part of the workspace is reported, m (default: the box's "
                             "centre)")
    parser.add_argument("--format", choices=FORMATS, default=None,
                        help="table format (default: parquet where pyarrow is installed, else csv)")
    parser.add_argument("--out", type=output_folder, default=None,
                        help="output folder (default: runs/<robot>-workspace)")
    parser.add_argument("--allow-large", action="store_true",
                        help="run a grid estimated to need more than half the available memory or more than an "
                             "hour (taut.budget)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    # argparse takes a token that starts with "-" for a value only if it is one negative number ("-1"), so
    # "--bounds -1,1,..." would read as a missing value followed by an unknown option.  No option of this command
    # looks like a number, so every token "-<digit>..." or "-.<digit>..." is a value.
    parser._negative_number_matcher = re.compile(r"^-\.?\d")


def _numbers(option: str, tokens: list[str] | None, count: int) -> np.ndarray | None:
    """``count`` finite numbers from the tokens of an option, comma- or space-separated."""
    import numpy as np

    if tokens is None:
        return None
    text = ",".join(tokens)
    try:
        values = np.array([float(part) for part in text.split(",") if part.strip()])
    except ValueError:
        raise WorkspaceError(f"{option} expects {count} comma-separated numbers, got {text!r}") from None
    if values.shape != (count,) or not np.all(np.isfinite(values)):
        raise WorkspaceError(f"{option} expects {count} finite comma-separated numbers, got {text!r}")
    return values




def main(args: argparse.Namespace) -> int:
    """Run the analysis.

    Parameters
    ----------
    args : argparse.Namespace
        The options of :func:`add_arguments`.

    Returns
    -------
    int
        0 done, 2 bad input (one line naming the argument), 130 interrupted.
    """
    import numpy as np
    from scipy.spatial.transform import Rotation
    from tqdm import tqdm

    from taut.budget import check_budget
    from taut.io import write_json
    from taut.robots.loader import load_spatial_robot
    from taut.workspace.export import write_table
    from taut.workspace.grid import PositionGrid, default_bounds, grid_workspace, volume_bracket, workspace_estimate

    def fail(message: str) -> int:
        return usage_error("taut workspace", message)

    try:
        robot = load_spatial_robot(args.robot, args.cables, args.cable_set)
        bounds = _numbers("--bounds", args.bounds, 6)
        lower, upper = default_bounds(robot) if bounds is None else (bounds[0::2], bounds[1::2])
        grid = PositionGrid.covering(lower, upper, args.step)
        angles = [_numbers("--rotation", tokens, 3) for tokens in (args.rotation or [["0,0,0"]])]
        rotations = Rotation.from_euler("XYZ", np.array(angles), degrees=True).as_matrix()
        wrench = _numbers("--wrench", args.wrench, 6)
        half = _numbers("--wrench-box", args.wrench_box, 6)
        if half is not None and np.any(half < 0):
            raise WorkspaceError(f"--wrench-box half-widths must be >= 0, got {','.join(args.wrench_box)}")
        box = None if half is None else (-half, half)
        conditions = args.condition or ["wrench-feasible"]
        accelerations = _numbers("--acceleration-box", args.acceleration_box, 6)
        if ("dynamic-feasible" in conditions) != (accelerations is not None):
            raise WorkspaceError("--acceleration-box goes with --condition dynamic-feasible, and it with it")
        given = _numbers("--home", args.home, 3)
        home = (grid.lower + grid.upper) / 2 if given is None else given
    except (TautError, ValueError, FileNotFoundError) as error:
        return fail(str(error))
    table_format = args.format or default_table_format()
    for problem in (missing_figures("taut workspace", args.no_plots), None if table_format != "parquet" else
                    missing_extra("pyarrow", "workspace", "--format parquet", "or use --format csv")):
        if problem is not None:
            return fail(problem)
    options = {"payload": args.payload, "wrench": wrench, "wrench_box": box, "t_min": args.t_min,
               "t_max": args.t_max, "method": args.method, "conditions": conditions, "accelerations": accelerations,
               "clearance": args.clearance}
    try:
        estimate = workspace_estimate(robot, grid, rotations, **options)
        check_budget(estimate, args.allow_large)
    except TautError as error:
        return fail(str(error))
    out = args.out if args.out is not None else Path("runs") / f"{robot.name}-workspace"
    problem = output_error(out, given=args.out is not None)
    if problem is not None:
        return fail(problem)
    total = grid.size * len(rotations)
    print(f"taut workspace: {robot.name} ({robot.n_cables} cables), {estimate.text()}, method {args.method} -> "
          f"{out}", file=sys.stderr)
    bar = tqdm(total=total, unit="pose", unit_scale=True, disable=args.quiet, mininterval=0.5, file=sys.stderr)
    started = time.perf_counter()
    try:
        workspace = grid_workspace(robot, grid, rotations, progress=bar.update, **options)
        connected = workspace.connected(home)
    except KeyboardInterrupt:
        bar.close()
        write_json(out / "summary.json", {"robot": robot.name, "completed": False, "cells": grid.size,
                                          "step_m": grid.step})
        print(f"taut workspace: interrupted after {bar.n} of {total} poses; nothing but {out / 'summary.json'} "
              "written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except TautError as error:
        bar.close()
        return fail(str(error))
    except (MemoryError, OverflowError, ValueError) as error:     # a grid past its estimate, run with --allow-large
        bar.close()
        return fail(f"{grid.size:,} cells do not fit in memory here ({type(error).__name__}: {error}; the estimate "
                    f"was {estimate.amounts()})")
    finally:
        bar.close()
    elapsed = time.perf_counter() - started
    component = volume_bracket(connected, grid.cell_volume)
    connectivity = {"home_m": home.tolist(), "cells": int(np.count_nonzero(connected)),
                    "volume_m3": float(np.count_nonzero(connected)) * grid.cell_volume,
                    "volume_bounds_m3": list(component)}
    summary = workspace.summary() | {"completed": True, "poses_per_second": total / elapsed,
                                     "connected_to_home": connectivity,
                                     "arguments": {k: str(v) if isinstance(v, Path) else v
                                                   for k, v in vars(args).items() if k != "handler"}}
    try:
        table = write_table(workspace.table(), out / f"workspace.{table_format}", table_format, summary)
    except TautError as error:
        return fail(str(error))
    write_json(out / "summary.json", summary)
    if not args.no_plots:
        from taut.atomic import save_figure
        from taut.workspace.plots import slices, view_3d

        save_figure(slices(workspace), out / "slices.png", dpi=110)
        save_figure(view_3d(workspace), out / "workspace_3d.png", dpi=110)
    low, high = workspace.volume_bounds
    print(f"volume {workspace.volume:.3f} m^3 (grid step {grid.step:g} m; bounds {low:.3f} .. {high:.3f} m^3), "
          f"{summary['feasible_cells']} of {grid.size} cells feasible, {total / elapsed:,.0f} poses/s "
          f"({workspace.settings['method']}; {workspace.n_lp} LP fallbacks, {workspace.n_lp_only} uncertified)")
    if conditions != ["wrench-feasible"]:
        counts = workspace.summary()["feasible_cells_by_condition"]
        print("cells meeting each condition: " + ", ".join(f"{name} {counts[name]}" for name in conditions))
    print(f"connected to home {', '.join(f'{v:g}' for v in home)} m: {connectivity['volume_m3']:.3f} m^3 "
          f"(bounds {component[0]:.3f} .. {component[1]:.3f} m^3)")
    if workspace.reaches_bounds:
        print("note: feasible cells touch the grid box; the volume is that of the workspace inside --bounds")
    print(f"wrote {table}, {out / 'summary.json'}" + ("" if args.no_plots else " and figures"))
    return 0
