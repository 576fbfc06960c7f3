"""taut's kernels, compiled by numba; with ``NUMBA_DISABLE_JIT=1`` the same functions run as plain Python.

Every hot kernel of taut (the factorisation, the closed forms, the
verification, batched allocation, the plant and controller evaluations) is
written once, in the subset of Python and numpy that numba compiles.  An entry
point called from Python is decorated with :func:`kernel` and its argument
types: it is compiled for exactly those types and no others.  Importing its
module loads nothing: a kernel is *loaded* (its machine code read from
numba's cache, or, the first time on a machine, compiled and stored there,
saying so in one line on stderr) when the object that runs it is made — the
allocator its back-end's tick, a plant its period, a controller its law — by
:func:`load`; a kernel called from Python or by a kernel being compiled before
that loads itself then.  So a run loads only what it runs (a planar run none
of the spatial kernels) and, because everything a run calls is loaded before
its first tick, no control tick waits for a compiler or the cache.  A kernel
loaded from the cache holds the code of the kernels it calls, so those are
only loaded (or compiled) when they are themselves called from Python or their
caller has to be compiled.  A helper that only kernels call is decorated with
:func:`inner`: it is compiled into each kernel that calls it, for that
kernel's argument types, and never on its own.  :func:`loads` lists what this
process loaded, how, and how long it took.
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
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any, TypeVar, cast

F = TypeVar("F", bound=Callable[..., Any])

#: True when the kernels are compiled (False with ``NUMBA_DISABLE_JIT=1``).
COMPILED = os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")

#: The Python functions of every taut kernel and inner helper defined in this process.
_KERNELS: set[Callable[..., Any]] = set()


@dataclass(frozen=True)
class Load:
    """One kernel made ready in this process (:func:`loads`).

    Parameters
    ----------
    name : str
        ``module.function`` of the kernel.
    compiled : bool
        True when numba compiled it (a first run on this machine, or an edited source), False when its machine
        code came from the cache.
    seconds : float
        Wall time of the load, s, the loads or compiles of the kernels it needed included.
    """

    name: str
    compiled: bool
    seconds: float


_LOADS: list[Load] = []


def loads() -> list[Load]:
    """The kernels loaded in this process so far, in the order their loads finished.

    Returns
    -------
    list of Load
        Empty with ``NUMBA_DISABLE_JIT=1`` (nothing is compiled).
    """
    return list(_LOADS)


def load(*kernels: Callable[..., Any] | ModuleType) -> None:
    """Load ``kernels`` now (from numba's cache, else by compiling them), so that no later call waits.

    A kernel already loaded costs nothing; with ``NUMBA_DISABLE_JIT=1`` this
    does nothing.

    Parameters
    ----------
    *kernels : callable or module
        Functions decorated with :func:`kernel`, or modules: every kernel a module defines or imports (a
        back-end's module calls both from Python).
    """
    for target in kernels:
        functions = list(vars(target).values()) if isinstance(target, ModuleType) else [target]
        for function in functions:
            ready = getattr(function, "taut_load", None)
            if ready is not None:
                ready()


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
        # the stamp is taken at the first look-up, when every module the kernel's code refers to is imported
        @functools.cached_property
        def _dependencies(self) -> bytes:
            return _source_stamp(self._py_func)

        def _index_key(self, sig: Any, codegen: Any) -> Any:
            return (*super()._index_key(sig, codegen), self._dependencies)

    return DependencyCache


@functools.cache
def _kernel_class() -> type:
    """numba's CPU dispatcher for one declared signature, compiled or read from the cache on first need."""
    from numba.core.registry import CPUDispatcher

    class Kernel(CPUDispatcher):
        taut_signature: tuple[Any, ...]

        def taut_load(self) -> None:
            """Load the declared signature once, then refuse any other (numba compiles no second version)."""
            dispatcher: Any = self      # numba's private state, untyped
            if not dispatcher._can_compile:
                return
            from numba.core.compiler_lock import global_compiler_lock

            # numba's own (reentrant) compiler lock: threads loading one kernel at once load it once, and the
            # loads of the kernels it calls, made while it compiles, take the same lock without waiting on it
            with global_compiler_lock:
                if not dispatcher._can_compile:      # another thread loaded it while this one waited
                    return
                _announce_compiles()
                start = time.perf_counter()
                misses = sum(dispatcher._cache_misses.values())
                dispatcher.compile(self.taut_signature)
                dispatcher.disable_compile()
                compiled = sum(dispatcher._cache_misses.values()) > misses
                _LOADS.append(Load(f"{self.py_func.__module__}.{self.py_func.__qualname__}", compiled,
                                   time.perf_counter() - start))

        def get_call_template(self, args: Any, kws: Any) -> Any:
            # a kernel being compiled calls this one: type the call against the declared signature only
            self.taut_load()
            return super().get_call_template(args, kws)

        def _compile_for_args(self, *args: Any, **kws: Any) -> Any:
            # the first call from Python before a load: load, then take the declared version if the arguments
            # convert to it (later calls find it directly, without coming here)
            self.taut_load()
            dispatcher: Any = self
            types = [dispatcher.typeof_pyval(value) for value in args]
            if kws or not dispatcher.typingctx.install_possible_conversions(types, self.taut_signature):
                dispatcher._explain_matching_error(*args, **kws)
            return dispatcher.overloads[self.taut_signature].entry_point

    return Kernel


def kernel(signature: str) -> Callable[[F], F]:
    """Compile the decorated function for ``signature`` with numba when it is first needed, or leave it as Python.

    Parameters
    ----------
    signature : str
        The argument types, e.g. ``"f2 f1 f"`` (see the module docstring).
    """
    def decorate(function: F) -> F:
        if not COMPILED:
            return function
        _KERNELS.add(function)
        dispatcher = _kernel_class()(py_func=function, locals={},
                                     targetoptions={"nopython": True, "nogil": True, "boundscheck": None})
        dispatcher._cache = _cache_class()(function)
        dispatcher.taut_signature = tuple(_numba_type(code) for code in signature.split())
        return cast(F, dispatcher)

    return decorate


def as_python(function: F) -> F:
    """The plain Python function of a kernel or an inner helper (the function itself with ``NUMBA_DISABLE_JIT=1``).

    For a Python caller of a small helper that kernels also call: calling the
    compiled helper from Python would compile it at the first call, in the
    middle of a run; its Python function is the same code.

    Parameters
    ----------
    function : callable
        Decorated with :func:`kernel` or :func:`inner`.
    """
    return cast(F, getattr(function, "py_func", function))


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
