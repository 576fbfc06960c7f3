"""``taut view RUN_DIR``: write ``RUN_DIR/view.html`` (or ``--out``) and, with ``--open``, open it.

Called by :mod:`taut.cli` through :func:`add_arguments` and :func:`main`.  Exit codes: 0 written, 2 a folder
it cannot draw or plotly missing (one line naming the folder or the extra).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from taut.errors import MissingDependencyError, ViewError

EXIT_USAGE = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``taut view``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``view`` sub-command's parser.
    """
    parser.add_argument("folder", type=Path, help="a folder taut simulate (spatial robot) or taut workspace wrote")
    parser.add_argument("--out", type=Path, default=None, help="the HTML file (default: FOLDER/view.html)")
    parser.add_argument("--open", action="store_true", help="open the page in the default web browser")


def main(args: argparse.Namespace) -> int:
    """Write the page; see the module docstring for the exit codes.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.

    Returns
    -------
    int
        The exit code.
    """
    from taut.optional import require

    try:
        require("plotly", "view", "taut view")
        from taut.view.page import write_page
        from taut.view.scene import load_scene

        scene = load_scene(args.folder)
    except (MissingDependencyError, ViewError) as error:
        print(f"taut view: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    out = args.out if args.out is not None else args.folder / "view.html"
    path = write_page(scene, out)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, works offline)")
    if args.open:
        import webbrowser

        webbrowser.open(path.resolve().as_uri())
    return 0
