"""Compiled kernels when numba is installed, the same functions as plain Python when it is not.

Every hot kernel of taut (the closed forms, the verification, batched
allocation, the plant and controller evaluations) is written once, in the
subset of Python and numpy that numba compiles, and decorated with
:func:`kernel` and its argument types.  With numba (``pip install
"taut[fast]"``) the kernel is compiled for exactly those types when its module
is imported (``cache=True``: the first import on a machine compiles and stores
the machine code in ``__pycache__``, later imports load it), so no control tick
ever waits for a compiler.  Without numba, or with ``NUMBA_DISABLE_JIT=1``
(numba's own switch, for a debugger or a coverage tool), the very same function
runs as Python.  There is no second implementation: results are identical
either way, only the speed differs.

Argument types are given as short codes, one per argument, separated by
spaces: ``f`` a float, ``i`` an integer, ``b`` a bool, ``f1``/``f2``/``f3`` a
float array of 1, 2 or 3 dimensions that the kernel only reads (any layout,
read-only or not: one compiled version serves every caller), ``i1`` an integer
array it only reads, ``w1``/``w2``/``w3`` float arrays it writes into,
``wi1`` an integer array it writes into.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Callable
from typing import Any, TypeVar, cast

F = TypeVar("F", bound=Callable[..., Any])

#: True when numba is installed (``pip install "taut[fast]"``).
NUMBA_INSTALLED = importlib.util.find_spec("numba") is not None
#: True when the kernels are compiled (numba installed and not disabled).
COMPILED = NUMBA_INSTALLED and os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")


def _numba_type(code: str) -> Any:
    from numba import types

    scalars = {"f": types.float64, "i": types.int64, "b": types.boolean}
    if code in scalars:
        return scalars[code]
    kind, ndim = code[:-1], int(code[-1])
    element = types.int64 if kind in ("i", "wi") else types.float64
    return types.Array(element, ndim, "A", readonly=kind in ("f", "i"))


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

        argument_types = tuple(_numba_type(code) for code in signature.split())
        return cast(F, numba.njit([argument_types], cache=True, nogil=True)(function))

    return decorate
