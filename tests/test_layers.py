"""Imports go one way: the layer rules of docs/architecture.md, checked on the source's syntax trees.

Every ``import taut.x`` and ``from taut.x import ...`` of every module under ``src/taut`` (at the top, inside
functions and under ``TYPE_CHECKING`` alike) is read with :mod:`ast`; a module may import from its own
package, from its own row when the row is the foundation, and from the rows below its own.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import taut

SOURCE = Path(taut.__file__).parent

#: The rows of docs/architecture.md, top first: a package or a top-level module's name -> its row.
ROWS: list[set[str]] = [
    {"cli"},
    {"sweep", "service", "view", "plots", "tasks"},
    {"sim"},
    {"analysis", "config"},
    {"control", "workspace"},
    {"allocation", "robots"},
    {"cables"},
    {"settings", "layering", "io", "figures", "quantities", "budget", "optional", "atomic", "jit", "products",
     "typing", "errors", "command_line", "machine"},
]
FOUNDATION = len(ROWS) - 1
ROW = {name: number for number, names in enumerate(ROWS) for name in names}


def unit_of(path: Path) -> str:
    """The package or top-level module a file of ``src/taut`` belongs to (``allocation``, ``cli``)."""
    parts = path.relative_to(SOURCE).with_suffix("").parts
    return parts[0]


def taut_imports(text: str) -> list[tuple[int, str]]:
    """(line, first part after ``taut.``) of every import of a taut module in a module's source."""
    found = []
    for node in ast.walk(ast.parse(text)):
        names = [alias.name for alias in node.names] if isinstance(node, ast.Import) else \
            [node.module] if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 else []
        for name in names:
            parts = name.split(".")
            if parts[0] == "taut" and len(parts) > 1:
                found.append((node.lineno, parts[1]))
    return found


def violations(path: Path, text: str) -> list[str]:
    """The imports of one module that break the rules (see the module docstring)."""
    unit = unit_of(path)
    row = ROW[unit]
    broken = []
    for line, target in taut_imports(text):
        if target == unit or target not in ROW:
            continue
        allowed = ROW[target] > row or (ROW[target] == row == FOUNDATION)
        if not allowed:
            broken.append(f"{path.relative_to(SOURCE)}:{line}: {unit} (row {row}) imports taut.{target} "
                          f"(row {ROW[target]})")
    return broken


MODULES = sorted(path for path in SOURCE.rglob("*.py") if path.parent != SOURCE or path.name != "__init__.py")


def test_every_package_and_module_has_a_row():
    assert sorted({unit_of(path) for path in MODULES} - set(ROW)) == []


@pytest.mark.parametrize("unit", sorted(ROW))
def test_imports_go_down_the_rows(unit):
    files = [path for path in MODULES if unit_of(path) == unit]
    assert [broken for path in files for broken in violations(path, path.read_text(encoding="utf-8"))] == []


def test_the_check_catches_an_import_up_the_rows():
    """A robot module importing the closed loop, and one inside a function, are both reported."""
    path = SOURCE / "robots" / "probe.py"
    text = "from taut.errors import RobotModelError\n\ndef f():\n    from taut.sim.closed_loop import run_closed_loop\n"
    assert violations(path, text) == ["robots/probe.py:4: robots (row 5) imports taut.sim (row 2)"]
    assert violations(SOURCE / "allocation" / "probe.py", "import taut.robots.spatial\n") == [
        "allocation/probe.py:1: allocation (row 5) imports taut.robots (row 5)"]
