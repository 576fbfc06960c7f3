"""taut's kernels, compiled by numba; with ``NUMBA_DISABLE_JIT=1`` the same functions run as plain Python.

Every hot kernel of taut (the factorisation, the closed forms, the
verification, batched allocation, the plant and controller evaluations) is
written once, in the subset of Python and numpy that numba compiles.  An entry
point called from Python is decorated with :func:`kernel` and its argument
types: it is compiled for exactly those types when its module is imported (the
first import on a machine compiles and stores the machine code in
``__pycache__``, saying so in one line on stderr; later imports load it), so no
control tick ever waits for a compiler.  The modules of a back-end's kernels are
imported when the back-end is made, so only those are loaded.  A helper that
only kernels call is decorated with :func:`inner`: it is compiled into each
kernel that calls it, for that kernel's argument types, and never on its own.
With ``NUMBA_DISABLE_JIT=1`` (numba's own switch, for a debugger or a coverage
tool) the very same functions run as Python, many times slower: a debugging
mode, tested (``tests/test_kernels_as_python.py``), not a way taut is run.
There is no second implementation: results are identical either way.

A kernel's cached machine code holds the code of the kernels it calls, also
those of other modules; numba itself only compares the calling kernel's own
source file with the cache.  The cache of a taut kernel is therefore keyed on
the source files of every taut kernel it calls as well (found through the
names its code refers to), so that editing a shared kernel recompiles its
callers instead of leaving them with the old code.

Argument types are given as short codes, one per argument, separated by
spaces: ``f`` a float, ``i`` an integer, ``b`` a bool, ``f1``/``f2``/``f3`` a
float array of 1, 2 or 3 dimensions that the kernel only reads (any layout,
read-only or not: one compiled version serves every caller), ``i1`` an integer
array it only reads, ``w1``/``w2``/``w3`` float arrays it writes into,
``wi1`` an integer array it writes into, ``c1`` a C-contiguous float array it
writes into and views parts of (a workspace).  Read-only arrays are slower to
pass (numba's dispatcher types them in Python), so the arrays passed on every
tick are writable.
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
from collections.abc import Callable
from types import ModuleType
from typing import Any, TypeVar, cast

F = TypeVar("F", bound=Callable[..., Any])

#: True when the kernels are compiled (False with ``NUMBA_DISABLE_JIT=1``).
COMPILED = os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")

#: The Python functions of every taut kernel and inner helper compiled in this process.
_KERNELS: set[Callable[..., Any]] = set()


def _numba_type(code: str) -> Any:
    from numba import types

    scalars = {"f": types.float64, "i": types.int64, "b": types.boolean}
    if code in scalars:
        return scalars[code]
    kind, ndim = code[:-1], int(code[-1])
    element = types.int64 if kind in ("i", "wi") else types.float64
    return types.Array(element, ndim, "C" if kind == "c" else "A", readonly=kind in ("f", "i"))


@functools.cache
def _file_hash(path: str) -> bytes:
    with open(path, "rb") as source:
        return hashlib.sha256(source.read()).digest()


def _callees(function: Callable[..., Any]) -> list[Callable[..., Any]]:
    """The taut kernels ``function`` refers to, as globals or as attributes of a module it refers to."""
    names = function.__code__.co_names
    found = []
    for name in names:
        value = function.__globals__.get(name)
        candidates = [getattr(value, attribute, None) for attribute in names] if isinstance(value, ModuleType) \
            else [value]
        for candidate in candidates:
            py_func = getattr(candidate, "py_func", candidate)
            if py_func in _KERNELS:
                found.append(py_func)
    return found


def _source_stamp(function: Callable[..., Any]) -> bytes:
    """A hash of the source files of ``function`` and of every taut kernel it calls, directly or not."""
    files, pending, seen = set(), [function], {function}
    while pending:
        current = pending.pop()
        files.add(current.__code__.co_filename)
        for callee in _callees(current):
            if callee not in seen:
                seen.add(callee)
                pending.append(callee)
    return hashlib.sha256(b"".join(_file_hash(path) for path in sorted(files))).digest()


@functools.cache
def _announce_compiles() -> None:
    """Say once, on stderr, when numba compiles instead of loading from its cache (a first run, an edit)."""
    from numba.core import event

    class FirstCompile(event.Listener):
        said = False

        def on_start(self, compiling: Any) -> None:
            dispatcher = (compiling.data or {}).get("dispatcher")
            if not self.said and getattr(getattr(dispatcher, "py_func", None), "__module__", "").startswith("taut."):
                self.said = True
                print("taut: compiling its numba kernels for this machine, once (they are cached for later runs)",
                      file=sys.stderr, flush=True)

        def on_end(self, _: Any) -> None:
            pass

    event.register("numba:compile", FirstCompile())


@functools.cache
def _cache_class() -> Any:
    """numba's function cache with the source stamp of :func:`_source_stamp` in its index key."""
    from numba.core.caching import FunctionCache

    class DependencyCache(FunctionCache):
        def __init__(self, py_func: Callable[..., Any]) -> None:
            self._dependencies = _source_stamp(py_func)
            super().__init__(py_func)

        def _index_key(self, sig: Any, codegen: Any) -> Any:
            return (*super()._index_key(sig, codegen), self._dependencies)

    return DependencyCache


def kernel(signature: str) -> Callable[[F], F]:
    """Compile the decorated function for ``signature`` with numba, or leave it as Python.

    Parameters
    ----------
    signature : str
        The argument types, e.g. ``"f2 f1 f"`` (see the module docstring).
    """
    def decorate(function: F) -> F:
        if not COMPILED:
            return function
        import numba

        _announce_compiles()
        _KERNELS.add(function)
        dispatcher = numba.njit(nogil=True)(function)
        dispatcher._cache = _cache_class()(function)  # type: ignore[attr-defined]
        dispatcher.compile(tuple(_numba_type(code) for code in signature.split()))
        dispatcher.disable_compile()
        return cast(F, dispatcher)

    return decorate


def inner(function: F) -> F:
    """A helper only kernels call: compiled into each caller for its argument types, or left as Python.

    Parameters
    ----------
    function : callable
        Written in the subset of Python numba compiles.
    """
    if not COMPILED:
        return function
    import numba

    _KERNELS.add(function)
    return cast(F, numba.njit(nogil=True)(function))
