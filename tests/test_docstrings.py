"""Every public function, method and class of taut and of its benchmark (taut_bench) has a numpydoc docstring
whose parameters match its signature.

numpydoc's own validator reads each docstring (the model: python-control's
``control/tests/docstrings_test.py``, which walks the package the same way).
Checked: a docstring exists (GL08), every parameter is documented (PR01), no
documented parameter is missing from the signature (PR02).  Settings models
(pydantic) document their fields with ``Field(description=...)`` instead: each
field must have one.

Public means: in a module none of whose dotted parts starts with ``_``, under a
name that does not start with ``_``, and defined in that module (a name a
module imports from another is checked once, where it is defined).  A class's
public members are the functions, class and static methods and (cached)
properties it defines itself; inherited ones are checked on the class that
defines them, and so is a method that overrides a documented one without a
docstring of its own (it inherits it, as ``inspect.getdoc`` and Sphinx read
it: the back-ends' ``solve`` is documented once, on the ``Backend`` protocol);
such an override must not raise a taut error that the inherited Raises
section does not name (else it needs a docstring of its own).
The compiled kernels (numba dispatchers, see :mod:`taut.jit`) are functions
too: their Python source carries the docstring.

An enumeration or a protocol class has no constructor of its own: the
signature numpydoc sees is ``Enum``'s functional API or typing's placeholder
``(*args, **kwargs)``, so only its docstring is required (its members are
documented there, its methods are checked like any other).
"""

from __future__ import annotations

import ast
import enum
import functools
import importlib
import inspect
import pkgutil
import textwrap

import pytest
from numpydoc.docscrape import NumpyDocString
from numpydoc.validate import validate
from pydantic import BaseModel

import taut
import taut.errors
import taut_bench

CHECKED = ("GL08", "PR01", "PR02")

_MEMBER_KINDS = (classmethod, staticmethod, property, functools.cached_property)


def _is_function(obj: object) -> bool:
    # A numba dispatcher keeps the function it compiled as ``py_func``.
    return inspect.isfunction(getattr(obj, "py_func", obj))


def _inherits_docstring(cls: type, member: str, value: object) -> bool:
    """An override without a docstring of a base-class member that has one."""
    return getattr(value, "__doc__", None) is None and any(
        getattr(vars(base).get(member), "__doc__", None) for base in cls.__mro__[1:])


def _public_objects() -> list[tuple[str, object]]:
    found: dict[str, object] = {}
    seen: set[int] = set()

    def add(name: str, obj: object) -> None:
        # An alias (``solve_many = solve``) is the same object under a second name: checked once.
        key = id(getattr(obj, "__func__", obj))
        if key not in seen:
            seen.add(key)
            found[name] = obj

    infos = [info for package in (taut, taut_bench)
             for info in pkgutil.walk_packages(package.__path__, f"{package.__name__}.")]
    for info in infos:
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            qualified = f"{module.__name__}.{name}"
            if _is_function(obj):
                add(qualified, obj)
            elif inspect.isclass(obj):
                add(qualified, obj)
                for member, value in vars(obj).items():
                    if not member.startswith("_") and (_is_function(value) or isinstance(value, _MEMBER_KINDS)) \
                            and not _inherits_docstring(obj, member, value):
                        add(f"{qualified}.{member}", value)
    return sorted(found.items())


OBJECTS = _public_objects()
BY_NAME = dict(OBJECTS)


def test_the_walk_sees_the_whole_package() -> None:
    names = {name for name, _ in OBJECTS}
    expected = {
        "taut.allocation.allocator.Allocator",            # a class
        "taut.allocation.allocator.Allocator.solve",      # a method
        "taut.allocation.backends.closed_form.closed_form",  # a compiled kernel
        "taut.robots.layout.PlanarStateLayout.n_dof",    # a cached property
        "taut.errors.ConfigError",                        # an error class
        "taut.config.load_config",
        "taut.cli.main",
        "taut_bench.runner.run_set",                      # the benchmark
    }
    assert expected <= names, sorted(expected - names)
    # Re-exports are not checked twice: the allocator is defined in one module only.
    assert [name for name in names if name.endswith(".Allocator")] == ["taut.allocation.allocator.Allocator"]
    assert not [name for name in names if any(part.startswith("_") for part in name.split("."))]
    assert len(OBJECTS) > 700


@pytest.mark.parametrize("name", [name for name, obj in OBJECTS
                                  if not (inspect.isclass(obj) and issubclass(obj, BaseModel))])
def test_docstring_matches_signature(name: str) -> None:
    obj = BY_NAME[name]
    borrowed_signature = inspect.isclass(obj) and (issubclass(obj, enum.Enum) or getattr(obj, "_is_protocol", False))
    checked = ("GL08",) if borrowed_signature else CHECKED
    errors = [f"{code}: {message}" for code, message in validate(name)["errors"] if code in checked]
    assert not errors, f"{name}: " + "; ".join(errors)


@pytest.mark.parametrize("name", [name for name, obj in OBJECTS
                                  if inspect.isclass(obj) and issubclass(obj, BaseModel)])
def test_settings_models_describe_every_field(name: str) -> None:
    model = BY_NAME[name]
    assert model.__doc__, f"{name} has no docstring"
    undescribed = [field for field, info in model.model_fields.items() if not info.description]
    assert not undescribed, f"{name}: fields without a description: {undescribed}"


def _raised_taut_errors(function: object) -> set[str]:
    """Names of the taut errors a function's own source raises (``raise SomeError(...)``)."""
    errors = {name for name, value in vars(taut.errors).items() if inspect.isclass(value)
              and issubclass(value, Exception) and value.__module__ == "taut.errors"}
    tree = ast.parse(textwrap.dedent(inspect.getsource(function)))
    return {node.exc.func.id for node in ast.walk(tree) if isinstance(node, ast.Raise)
            and isinstance(node.exc, ast.Call) and isinstance(node.exc.func, ast.Name)} & errors


def test_an_override_that_borrows_its_docstring_raises_only_what_that_docstring_names() -> None:
    undocumented = []
    for name, cls in OBJECTS:
        if not inspect.isclass(cls):
            continue
        for member, value in vars(cls).items():
            if member.startswith("_") or not _is_function(value) or not _inherits_docstring(cls, member, value):
                continue
            named = {entry.type for entry in NumpyDocString(inspect.getdoc(getattr(cls, member)) or "")["Raises"]}
            missing = _raised_taut_errors(getattr(value, "py_func", value)) - named
            if missing:
                undocumented.append(f"{name}.{member}: {sorted(missing)}")
    assert not undocumented, undocumented
