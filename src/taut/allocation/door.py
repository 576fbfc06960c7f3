"""What the array doors of :class:`~taut.allocation.allocator.Allocator` take as they are, and the buffers of
``solve_into``.

``solve_arrays`` and ``solve_into`` take a short way past the problem's checking conversion when their
arguments are float64 arrays and floats the back-end takes as they are (:func:`door_arguments`); the
compiled tick then checks the values.  ``solve_into`` writes a result into the caller's buffers
(:func:`check_buffers`, :func:`written`) in the order of :data:`taut.allocation.result.FIGURES`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from taut.allocation.qp_data import TWO_NORM
from taut.allocation.result import FIGURES, STATUSES, AllocationResult
from taut.errors import ProblemTypeError
from taut.typing import FLOAT64, FloatArray

if TYPE_CHECKING:
    from taut.allocation.allocator import Allocator

_CODES = {status: code for code, status in enumerate(STATUSES)}
_FIGURE_SHAPE = (len(FIGURES),)

#: Markers of the array door's terms: none, or the one given as ``term_a, term_b, rho``; and its modes of
#: :meth:`Allocator._tick` (checked, the one term given or none, the 2-norm, the number of terms).
_NO_TERMS, _ONE_TERM = np.zeros((0, 0)), np.zeros((1, 0))
_DOOR_TERM: tuple[bool, bool, str, float | None, int] = (True, True, TWO_NORM, None, 1)
_DOOR_BARE: tuple[bool, bool, str, float | None, int] = (True, False, TWO_NORM, None, 0)


def door_arguments(allocator: Allocator, W: object, w: object, t_min: object, t_max: object, term_a: object,
                   term_b: object, rho: object, weights: object, t_ref: object) -> tuple[Any, ...] | None:
    """The array doors' short way: ``(workspace, t_lo, t_hi, term_a, term_b, rho, mode)`` of
    :meth:`Allocator._tick`, or None (the problem's checking conversion).

    Parameters
    ----------
    allocator : Allocator
        Whose workspace of the shape (made with its settings if it has none) the tick will use.
    W, w, t_min, t_max, term_a, term_b, rho, weights, t_ref
        As :meth:`Allocator.solve_arrays`.

    Returns
    -------
    tuple or None
        The tick's arguments for float64 arrays and floats the back-end takes as they are, else None.
    """
    if type(W) is np.ndarray and type(w) is np.ndarray and W.dtype is FLOAT64 and w.dtype is FLOAT64 \
            and W.ndim == 2 and w.ndim == 1:
        m, n = W.shape
        if term_a is None:
            terms = _NO_TERMS if term_b is None else None
        elif type(term_a) is np.ndarray and term_a.dtype is FLOAT64 and term_a.shape == (n,) \
                and type(term_b) is float and type(rho) is float:
            terms = _ONE_TERM                    # the kernel takes [term_a, term_b, rho] as the one term
        else:
            terms = None
        if terms is not None and w.shape[0] == m:
            workspace = allocator._workspaces.get((m, n)) or allocator._workspace(m, n, 1)
            constants = workspace.constants
            lower = constants.get(t_min) if type(t_min) is float else None
            upper = constants.get(t_max) if type(t_max) is float else None
            if lower is None:
                lower = workspace.vector(t_min)
            if upper is None:
                upper = workspace.vector(t_max)
            if lower is not None and upper is not None and workspace.door and (
                    (weights is None and t_ref is None and workspace.cost is None
                     and workspace.reference is None) or workspace.costs(weights, t_ref)):
                if terms is _NO_TERMS:
                    return workspace, lower, upper, workspace.zeros, 0.0, 0.0, _DOOR_BARE
                return workspace, lower, upper, term_a, term_b, rho, _DOOR_TERM
    return None


def check_buffers(tensions: Any, figures: Any, shape: tuple[int]) -> None:
    """Refuse buffers :meth:`Allocator.solve_into` cannot write into.

    Parameters
    ----------
    tensions, figures : object
        As :meth:`Allocator.solve_into`: writable float64 arrays of shapes ``shape`` and ``(9,)``.
    shape : tuple of int
        ``(n,)``, the problem's cable count.

    Raises
    ------
    ProblemTypeError
        Naming the buffer that is not such an array.
    """
    if type(tensions) is np.ndarray and type(figures) is np.ndarray and tensions.dtype is FLOAT64 \
            and figures.dtype is FLOAT64 and tensions.shape == shape and figures.shape == _FIGURE_SHAPE \
            and tensions.flags.writeable and figures.flags.writeable:
        return
    for name, buffer, wanted in (("tensions", tensions, shape), ("figures", figures, _FIGURE_SHAPE)):
        if not (type(buffer) is np.ndarray and buffer.dtype is FLOAT64 and buffer.shape == wanted
                and buffer.flags.writeable):
            described = (f"a {'read-only ' if not buffer.flags.writeable else ''}{buffer.dtype} array of shape "
                         f"{buffer.shape}" if isinstance(buffer, np.ndarray) else type(buffer).__name__)
            raise ProblemTypeError(f"{name}: must be a writable float64 array of shape {wanted}, got {described}")


def written(outcome: AllocationResult, tensions: FloatArray, figures: FloatArray) -> int:
    """The result's tensions and figures into the buffers, and its status code.

    Parameters
    ----------
    outcome : AllocationResult
        The tick's result.
    tensions, figures : (n,) and (9,) float64 arrays
        Overwritten: the tensions, N, and the figures in the order of :data:`~taut.allocation.result.FIGURES`.

    Returns
    -------
    int
        The status's index in :data:`~taut.allocation.result.STATUSES`.
    """
    tensions[...] = outcome.tensions
    info = outcome.info
    interval = info.get("m_interval")
    m = info.get("m")
    figures[0], figures[1], figures[2] = outcome.solve_time, outcome.wrench_residual, outcome.bound_violation
    figures[3], figures[4] = outcome.margin, outcome.objective
    figures[5], figures[6] = (math.nan, math.nan) if interval is None else interval
    figures[7] = math.nan if m is None else m
    figures[8] = outcome.iterations or 0
    return _CODES[outcome.status]
