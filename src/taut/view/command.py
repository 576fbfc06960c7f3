"""``taut view RUN_DIR``: write ``RUN_DIR/view.html`` (or ``--out``) and, with ``--open``, open it.

Called by :mod:`taut.cli` through :func:`add_arguments` and :func:`main`.  Exit codes: 0 written, 2 a folder
it cannot draw or plotly missing (one line naming the folder or the extra).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from taut.command_line import missing_extra, usage_error
from taut.errors import ViewError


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
    """Write the page.

    Parameters
    ----------
    args : argparse.Namespace
        The options of :func:`add_arguments`.

    Returns
    -------
    int
        0 written, 2 a folder it cannot draw or plotly missing.
    """
    problem = missing_extra("plotly", "view", "taut view")
    if problem is not None:
        return usage_error("taut view", problem)
    from taut.view.page import write_page
    from taut.view.scene import load_scene

    try:
        scene = load_scene(args.folder)
    except ViewError as error:
        return usage_error("taut view", str(error))
    out = args.out if args.out is not None else args.folder / "view.html"
    path = write_page(scene, out)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, works offline)")
    if args.open:
        import webbrowser

        webbrowser.open(path.resolve().as_uri())
    return 0
