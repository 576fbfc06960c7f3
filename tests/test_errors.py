"""Errors raised on purpose are TautError subclasses (taut.errors), and bad input still reads as a ValueError.

The source walk reads each module's syntax tree and lists every ``raise ValueError(...)``,
``raise TypeError(...)`` and ``raise RuntimeError(...)``: a builtin raised on purpose would reach a user who
catches ``TautError`` as something taut did not mean.  The walk covers every module of the package.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import taut
from taut import errors

SOURCE = Path(taut.__file__).parent
BUILTINS = {"ValueError", "TypeError", "RuntimeError"}


def bare_raises(text: str, name: str) -> list[str]:
    """``name:line: raise Name`` for every builtin in :data:`BUILTINS` raised in the module source ``text``."""
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(text, filename=name)):
        if not isinstance(node, ast.Raise) or node.exc is None:
            continue
        target = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
        if isinstance(target, ast.Name) and target.id in BUILTINS:
            found.append((node.lineno, f"{name}:{node.lineno}: raise {target.id}"))
    return [line for _, line in sorted(found)]


def test_no_bare_builtin_raise() -> None:
    files = sorted(SOURCE.rglob("*.py"))
    assert len(files) > 100
    assert [line for path in files
            for line in bare_raises(path.read_text(encoding="utf-8"), str(path.relative_to(SOURCE)))] == []


def test_the_walk_finds_a_bare_raise() -> None:
    """The walk itself: a module with both forms of a bare raise, a re-raise and a TautError it must not list."""
    text = ("def f(x):\n    if x:\n        raise ValueError('x')\n    raise TypeError\n\n"
            "def g():\n    try:\n        pass\n    except KeyError:\n        raise\n    raise ConfigError('k: bad')\n")
    assert bare_raises(text, "probe.py") == ["probe.py:3: raise ValueError", "probe.py:4: raise TypeError"]


@pytest.mark.parametrize("name", [name for name in errors.__all__ if name[0].isupper()])
def test_every_error_is_a_taut_error_importable_from_the_top(name: str) -> None:
    cls = getattr(errors, name)
    assert issubclass(cls, errors.TautError)
    assert getattr(taut, name) is cls


@pytest.mark.parametrize("name", ["ConfigError", "RobotModelError", "ProblemError", "ProblemTypeError"])
def test_bad_input_errors_stay_value_errors(name: str) -> None:
    """The documented contract of taut.errors: ``except ValueError`` (TypeError for types) keeps working."""
    cls = getattr(errors, name)
    assert issubclass(cls, TypeError if name.endswith("TypeError") else ValueError)
