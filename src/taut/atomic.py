"""Files written whole or not at all: a temporary name in the same folder, then a rename.

A reader of ``path`` sees the old file or the new one, never a half-written
one, whatever stops the writer (an exception, Ctrl-C, SIGKILL, a full disk):
:func:`atomic_write` writes to ``.<name>.<pid>.<token>.tmp`` next to ``path``
and renames it into place with :func:`os.replace`, which POSIX makes atomic
within one file system.  With ``durable=True`` the data are fsync'ed before the
rename and the folder after it, so that after a power cut the name points at
complete data.  A writer that fails removes its temporary file; one that is
killed leaves it behind, under a name no reader of ``path`` looks at (see
:func:`temporary_glob`).
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, Literal

#: Suffix of the temporary files of :func:`atomic_write`.
TEMPORARY_SUFFIX = ".tmp"


def temporary_name(path: Path) -> Path:
    """A fresh temporary name for ``path``, in the same folder (so that the rename stays on one file system).

    Parameters
    ----------
    path : Path
        The file to be written.

    Returns
    -------
    Path
    """
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}{TEMPORARY_SUFFIX}")


def temporary_glob(name: str) -> str:
    """Glob pattern of the temporary files :func:`atomic_write` makes for files named ``name`` (itself a pattern).

    Parameters
    ----------
    name : str
        A file name, or a glob pattern of names.

    Returns
    -------
    str
    """
    return f".{name}.*{TEMPORARY_SUFFIX}"


@contextmanager
def atomic_write(path: str | Path, mode: Literal["wb", "w"] = "wb", durable: bool = True) -> Iterator[IO[Any]]:
    """Open a temporary file for writing; on a clean exit rename it to ``path``.

    Parameters
    ----------
    path : str or Path
        The file to write; its folder must exist.
    mode : {"wb", "w"}
        ``"wb"`` (binary) or ``"w"`` (UTF-8 text).
    durable : bool
        fsync the data before the rename and the folder after it (for logs and
        summaries; figures, which can be drawn again, skip it).

    Yields
    ------
    file object
        The temporary file.

    Raises
    ------
    OSError
        The folder cannot be written (the temporary file is removed).
    """
    path = Path(path)
    temporary = temporary_name(path)
    # Exclusive creation ("x"), permissions from the umask as for any new file (mkstemp would give 0o600).
    handle: IO[Any] = open(temporary, "x", encoding="utf-8") if mode == "w" else open(temporary, "xb")
    try:
        with handle:
            yield handle
            handle.flush()
            if durable:
                os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    if durable:
        fsync_folder(path.parent)


def save_figure(figure: Any, path: str | Path, dpi: int) -> Path:
    """Write a matplotlib figure whole or not at all: under a temporary name, then renamed.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        The figure (anything with matplotlib's ``savefig``).
    path : str or Path
        The image file; its suffix names the format (``.png``).
    dpi : int
        Dots per inch.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    with atomic_write(path, durable=False) as handle:
        figure.savefig(handle, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    return path


def fsync_folder(folder: Path) -> None:
    """Make a rename or a removal in ``folder`` durable (POSIX; a no-op where folders cannot be opened).

    Parameters
    ----------
    folder : Path
        The folder whose entries changed.
    """
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically and durably.

    Parameters
    ----------
    path : str or Path
        The file.
    text : str
        Its whole content.

    Returns
    -------
    Path
        ``path``.
    """
    with atomic_write(path, "w") as handle:
        handle.write(text)
    return Path(path)
