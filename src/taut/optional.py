"""Optional packages: import one, or say in one line which extra of taut installs it."""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

from taut.errors import MissingDependencyError


def require_installed(module: str, extra: str, purpose: str) -> None:
    """Raise naming the extra that installs ``module`` if it is not installed; import nothing.

    Parameters
    ----------
    module : str
        Import name (``"matplotlib"``; for ``"pyarrow.parquet"`` the top-level package is looked for).
    extra : str
        The extra of taut that brings it (``"plots"``).
    purpose : str
        What needs it, for the message (``"the figures of taut simulate"``).

    Raises
    ------
    MissingDependencyError
        ``"<purpose> needs the package <module>: pip install "taut[<extra>]""``.
    """
    package = module.partition(".")[0]
    if importlib.util.find_spec(package) is None:
        raise MissingDependencyError(f'{purpose} needs the package {package}: pip install "taut[{extra}]"')


def require(module: str, extra: str, purpose: str) -> ModuleType:
    """Import ``module``, or raise naming the extra that installs it (:func:`require_installed`).

    Parameters
    ----------
    module, extra, purpose : str
        The import name (``"matplotlib"``), the extra of taut that brings it (``"plots"``) and what needs it,
        for the message (``"the figures of taut simulate"``).

    Returns
    -------
    module
        The imported module.

    Raises
    ------
    MissingDependencyError
        ``"<purpose> needs the package <module>: pip install "taut[<extra>]""``.
    """
    require_installed(module, extra, purpose)
    return importlib.import_module(module)
