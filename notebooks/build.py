"""Build the notebooks from their sources: ``notebooks/src/NN_name.py`` -> ``notebooks/NN_name.ipynb``.

The sources are plain Python in the "percent" format (what jupytext and VS Code
read): a line ``# %%`` starts a code cell, ``# %% [markdown]`` a markdown cell
whose lines are comments (``# `` is removed); in code cells a line ``# %magic``
becomes the IPython magic ``%magic``.  The notebooks are written
without outputs, so the committed files stay small and diff cleanly; run them
in Jupyter to see the figures.

    python notebooks/build.py            # rewrite every notebook from its source
    python notebooks/build.py --check    # exit 1 if a notebook is out of date

Edit the ``.py`` sources, not the ``.ipynb`` files.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import nbformat

HERE = Path(__file__).resolve().parent
SOURCES = HERE / "src"

KERNELSPEC = {"name": "python3", "display_name": "Python 3 (ipykernel)", "language": "python"}


def _cell(kind: str, lines: list[str]) -> nbformat.NotebookNode | None:
    while lines and not lines[0].strip():
        lines.pop(0)
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        return None
    if kind == "markdown":
        text = "\n".join(line[2:] if line.startswith("# ") else line.lstrip("#") for line in lines)
        return nbformat.v4.new_markdown_cell(text)
    # "# %magic" lines are IPython magics commented out so the source stays valid Python.
    code = [line[2:] if line.startswith("# %") else line for line in lines]
    return nbformat.v4.new_code_cell("\n".join(code))


def notebook_from_source(text: str) -> nbformat.NotebookNode:
    """A notebook (no outputs) from a percent-format source."""
    cells, kind, lines = [], None, []
    for line in text.splitlines():
        if line.startswith("# %%"):
            if kind is not None and (cell := _cell(kind, lines)) is not None:
                cells.append(cell)
            kind, lines = ("markdown" if "[markdown]" in line else "code"), []
        elif kind is not None:
            lines.append(line)
    if kind is not None and (cell := _cell(kind, lines)) is not None:
        cells.append(cell)
    notebook = nbformat.v4.new_notebook(cells=cells)
    notebook.metadata["kernelspec"] = dict(KERNELSPEC)
    notebook.metadata["language_info"] = {"name": "python"}
    # Stable cell ids so a rebuild of an unchanged source is byte-identical.
    for index, cell in enumerate(notebook.cells):
        cell["id"] = f"cell-{index:02d}"
    return notebook


def rendered(source: Path) -> str:
    """The ``.ipynb`` text built from ``source``."""
    notebook = notebook_from_source(source.read_text())
    nbformat.validate(notebook)
    return nbformat.writes(notebook) + "\n"


def targets() -> dict[Path, Path]:
    """Source -> notebook path for every source in ``notebooks/src``."""
    return {source: HERE / f"{source.stem}.ipynb" for source in sorted(SOURCES.glob("[0-9][0-9]_*.py"))}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only report notebooks that differ from their source")
    args = parser.parse_args(argv)
    stale = []
    for source, notebook in targets().items():
        text = rendered(source)
        if notebook.exists() and notebook.read_text() == text:
            continue
        if args.check:
            stale.append(notebook.name)
        else:
            notebook.write_text(text)
            print(f"wrote {notebook.relative_to(HERE.parent)}")
    if stale:
        print(f"out of date (run python notebooks/build.py): {', '.join(stale)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
