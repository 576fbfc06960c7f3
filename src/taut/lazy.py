"""Public names of a package imported on first use (PEP 562), so that importing it stays cheap."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_getattr(package: str, names: dict[str, str], namespace: dict[str, Any]) -> Callable[[str], Any]:
    """A module-level ``__getattr__`` for ``package`` that imports each public name on first use (PEP 562).

    The first look-up of a name imports the module that defines it and stores
    the object in ``namespace``, so later look-ups do not come back here.

    Parameters
    ----------
    package : str
        The package's name, for the error of an unknown attribute.
    names : dict
        Public name -> the module that defines it.
    namespace : dict
        The package's ``globals()``.

    Returns
    -------
    callable
        ``__getattr__(name)``; it raises AttributeError for a name not in
        ``names``.
    """

    def __getattr__(name: str) -> Any:
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    return __getattr__
