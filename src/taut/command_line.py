"""What every sub-command of ``taut`` shares: the exit codes, the one-line error, the extras a command
needs before it starts, and the ``--out`` folder.

The command line (:mod:`taut.cli`) and the commands of the packages (``taut sweep``, ``taut workspace``,
``taut view``) refuse bad input with one line on stderr and exit code 2, before any work starts, so that a
missing extra or an output folder that cannot be written is told at once and not after a long run.  Like
the rest of the command line it imports nothing heavy.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from taut.errors import MissingDependencyError
from taut.optional import require_installed

#: Exit codes: a run that failed (or lost work), bad input, interrupted (128 + SIGINT).
EXIT_RUN_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 1, 2, 130


def usage_error(command: str, message: str) -> int:
    """Print ``<command>: error: <message>`` on one line of stderr.

    Parameters
    ----------
    command : str
        Who speaks (``"taut"``, ``"taut sweep"``).
    message : str
        What is wrong; line breaks become spaces.

    Returns
    -------
    int
        :data:`EXIT_USAGE`.
    """
    print(f"{command}: error: {message}".replace("\n", " "), file=sys.stderr)
    return EXIT_USAGE


def missing_extra(module: str, extra: str, purpose: str, instead: str | None = None) -> str | None:
    """Why a command cannot start for want of an optional package, or None when it is installed.

    Checks without importing it (:func:`taut.optional.require_installed`).

    Parameters
    ----------
    module, extra, purpose : str
        The import name (``"matplotlib"``), the extra of taut that brings it (``"plots"``) and what needs it,
        for the message (``"the figures of taut simulate"``).
    instead : str, optional
        What the user may do instead (``"or pass --no-plots"``), added in parentheses.

    Returns
    -------
    str or None
        The one-line message.
    """
    try:
        require_installed(module, extra, purpose)
    except MissingDependencyError as error:
        return str(error) if instead is None else f"{error} ({instead})"
    return None


def missing_figures(command: str, no_plots: bool) -> str | None:
    """Why a command that draws figures cannot start (matplotlib missing), or None; nothing when ``--no-plots``.

    Parameters
    ----------
    command : str
        The command (``"taut sweep"``), for the message.
    no_plots : bool
        The command's ``--no-plots``.

    Returns
    -------
    str or None
        The one-line message.
    """
    if no_plots:
        return None
    return missing_extra("matplotlib", "plots", f"the figures of {command}", "or pass --no-plots")


def output_folder(text: str) -> Path:
    """The ``type`` of an ``--out`` option: a folder path; an empty one would silently mean the current folder.

    Parameters
    ----------
    text : str
        The option's value.

    Returns
    -------
    Path

    Raises
    ------
    argparse.ArgumentTypeError
        For an empty or blank path (argparse reports it as a usage error naming the option).
    """
    if not text.strip():
        raise argparse.ArgumentTypeError("expects a folder path, got an empty string")
    return Path(text)


def output_error(out: Path, given: bool) -> str | None:
    """Why ``out`` cannot take a command's files (None if it can): created if missing, and written to once,
    so that a read-only folder is refused before the work rather than failing after it.

    Parameters
    ----------
    out : Path
        The output folder.
    given : bool
        Whether ``--out`` named it (the message says ``--out``) or it is the default.

    Returns
    -------
    str or None
        The one-line message.
    """
    import tempfile

    name = f"--out {out}" if given else f"output folder {out}"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        return f"{name}: cannot create the output folder: {error.strerror}"
    try:
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as error:
        return f"{name}: cannot write into the output folder: {error.strerror}"
    return None
