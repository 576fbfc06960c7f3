"""The ``daqp`` back-end's tick in one compiled call: DAQP's C solver called from inside the kernel.

``daqp.solve`` fills three C structures and calls ``daqp_quadprog(&result,
&problem, &settings)`` of DAQP's C API (``api.h``), which the ``daqp``
extension module exports.  :func:`daqp_tick` makes the same call from inside
the compiled tick, between :func:`~taut.allocation.tick.prepare_tick` and
:func:`~taut.allocation.tick.finish_tick`, so that a tick is one compiled call
as the closed form's is: no Python between the stages, and none of
``daqp.solve``'s own (its argument conversions, its output arrays and dict).

The structures live in the method's area of the tick's workspace
(:func:`taut.allocation.tick.method_area`), laid out by :mod:`ctypes` from the
declarations below, which are those of DAQP 0.11's ``types.h`` and ``api.h``
(``DAQPProblem``, ``DAQPSettings``, ``DAQPResult``; the back-end's
``HEADER_VERSION``).  A
layout that does not match the library corrupts memory instead of raising, so
this module is used only when the installed ``daqp`` is of that version
(``pyproject.toml`` declares the same range), and only after
:func:`self_check` has found the compiled call and ``daqp.solve`` to give the
same answer to the bit (:mod:`taut.allocation.backends.daqp_backend`).

The kernel calls the function by a symbol of taut's own, registered with
LLVM's symbol table at import (the address ``ctypes`` finds in the extension
module), so its machine code is cached like every kernel's and resolved
again in each process.
"""

from __future__ import annotations

import ctypes
import functools
import inspect
from typing import Any

import llvmlite.binding
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from taut.allocation.kernels import FAILED, INFEASIBLE, OPTIMAL
from taut.allocation.problem import AllocationProblem
from taut.allocation.tick import (
    CHECK,
    EXTRA,
    ITERATIONS,
    NO_TENSIONS,
    STATUS,
    Workspace,
    finish_tick,
    layout,
    method_area,
    prepare_tick,
)
from taut.jit import kernel
from taut.typing import FloatArray

_c_float, _c_int, _pointer = ctypes.c_double, ctypes.c_int, ctypes.c_void_p


class Problem(ctypes.Structure):
    """``DAQPProblem`` of DAQP 0.11 (``types.h``): ``blower <= [I; A] x <= bupper``, the first ``ms`` rows simple."""

    _fields_ = [("n", _c_int), ("m", _c_int), ("ms", _c_int), ("H", _pointer), ("f", _pointer), ("A", _pointer),
                ("bupper", _pointer), ("blower", _pointer), ("sense", _pointer), ("break_points", _pointer),
                ("nh", _c_int), ("problem_type", _c_int)]


class Settings(ctypes.Structure):
    """``DAQPSettings`` of DAQP 0.11 (``types.h``): every field a keyword of ``daqp.solve``."""

    _fields_ = [("primal_tol", _c_float), ("dual_tol", _c_float), ("zero_tol", _c_float), ("pivot_tol", _c_float),
                ("progress_tol", _c_float), ("cycle_tol", _c_int), ("iter_limit", _c_int),
                ("fval_bound", _c_float), ("eps_prox", _c_float), ("eta_prox", _c_float), ("rho_soft", _c_float),
                ("rel_subopt", _c_float), ("abs_subopt", _c_float), ("sing_tol", _c_float),
                ("refactor_tol", _c_float), ("time_limit", _c_float), ("w_soft", _c_float),
                ("eq_reduction", _c_int), ("presolve", _c_int)]


class Result(ctypes.Structure):
    """``DAQPResult`` of DAQP 0.11 (``api.h``): ``x`` and ``lam`` point to the caller's arrays."""

    _fields_ = [("x", _pointer), ("lam", _pointer), ("fval", _c_float), ("soft_slack", _c_float),
                ("exitflag", _c_int), ("iter", _c_int), ("nodes", _c_int), ("solve_time", _c_float),
                ("setup_time", _c_float)]


def _slots(structure: type[ctypes.Structure]) -> int:
    """Float64 entries that hold ``structure`` (8-byte aligned, as its pointers and doubles need)."""
    return -(-ctypes.sizeof(structure) // 8)


#: The method's area, in float64 entries from its start: the three structures, then the multipliers
#: (n + m) and the ``sense`` codes (n + m C ints).
PROBLEM, SETTINGS = 0, _slots(Problem)
RESULT = SETTINGS + _slots(Settings)
LAM = RESULT + _slots(Result)

#: Byte offsets of the fields the kernel writes or reads.
P_N, P_M, P_MS, P_H, P_F, P_A, P_BUPPER, P_BLOWER, P_SENSE, P_BREAK_POINTS, P_NH, P_TYPE = (
    getattr(Problem, field[0]).offset for field in Problem._fields_)
R_X, R_LAM, R_EXITFLAG, R_ITER = Result.x.offset, Result.lam.offset, Result.exitflag.offset, Result.iter.offset

#: ``sense`` codes: 0 inequality (a simple bound), 5 equality.
BOUND, EQUALITY = 0, 5

_INT = ctypes.sizeof(_c_int)

#: taut's name for ``daqp_quadprog`` in LLVM's symbol table.
SYMBOL = "taut_daqp_quadprog"


def _library() -> ctypes.CDLL:
    """The ``daqp`` extension module as a C library (the one Python loaded: the same handle)."""
    import daqp

    return ctypes.CDLL(daqp.__file__)


_LIBRARY = _library()
_QUADPROG = _LIBRARY.daqp_quadprog
_QUADPROG.argtypes, _QUADPROG.restype = [_pointer, _pointer, _pointer], None
llvmlite.binding.add_symbol(SYMBOL, ctypes.cast(_QUADPROG, _pointer).value)
_quadprog = types.ExternalFunction(SYMBOL, types.void(types.voidptr, types.voidptr, types.voidptr))


@intrinsic
def _address(typingctx: Any, value: Any) -> Any:
    """The integer address ``value`` as a C pointer (``void *``)."""
    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return types.voidptr(types.uintp), codegen


def area_size(m: int, n: int) -> int:
    """Float64 entries of the method's area for an (m, n) tick.

    Parameters
    ----------
    m, n : int
        Wrench rows and cables.
    """
    return LAM + (n + m) + -(-(n + m) * _INT // 8)


@kernel("f2 f1 f1 f1 f2 f1 f f c1 w1 w1 w1")
def daqp_tick(W: np.ndarray, w: np.ndarray, t_min: np.ndarray, t_max: np.ndarray, terms: np.ndarray,
              term_a: np.ndarray, term_b: float, rho: float, ws: np.ndarray, final: np.ndarray, y: np.ndarray,
              z: np.ndarray) -> int:
    """A whole allocation tick with DAQP as its method, in one compiled call (:mod:`taut.allocation.tick`).

    :func:`~taut.allocation.tick.prepare_tick`, ``daqp_quadprog`` on its H,
    f, ``A = W`` (equality rows) and the tick's bounds (simple bounds), as
    ``daqp.solve(H, f, W, [t_hi; w], [t_lo; w], sense)`` calls it with the
    settings in the method's area, and :func:`~taut.allocation.tick.finish_tick`
    on DAQP's tensions.

    Parameters
    ----------
    W, w, t_min, t_max, terms, term_a, term_b, rho, ws
        As :func:`taut.allocation.tick.prepare_tick` (``ws`` with the method's
        area of :func:`area_size` entries, its settings and ``sense`` written).
    final : (n,) array
        Overwritten with the checked tensions, N.
    y, z : (m,), (n,) arrays
        Overwritten with DAQP's multipliers (``lam[n:]``, ``lam[:n]``) when it found an optimum.

    Returns
    -------
    int
        ``-code`` for a failed check of step 1, else ``PASSED``,
        ``FAILED_CHECK``, ``NOT_FINITE`` or ``NO_TENSIONS`` (DAQP's exit flag
        below 1) of :mod:`taut.allocation.tick`; DAQP's exit flag is in
        ``EXTRA``, its iterations in ``ITERATIONS``, and ``STATUS`` is
        ``OPTIMAL``, ``INFEASIBLE`` (exit flag -1) or ``FAILED``.
    """
    code = prepare_tick(W, w, t_min, t_max, terms, term_a, term_b, rho, ws)
    if code != 0:
        return -code
    m, n = W.shape
    W0, _, _, _, lower0, upper0, H0, f0, work0, _, _ = layout(m, n)
    area = method_area(ws)
    problem, result = 8 * (area + PROBLEM), 8 * (area + RESULT)
    lam0 = area + LAM
    ints, addresses = ws.view(np.int32), ws.view(np.int64)
    base = ws.ctypes.data
    ints[(problem + P_N) // 4] = n
    ints[(problem + P_M) // 4] = n + m
    ints[(problem + P_MS) // 4] = n
    addresses[(problem + P_H) // 8] = base + 8 * H0
    addresses[(problem + P_F) // 8] = base + 8 * f0
    addresses[(problem + P_A) // 8] = base + 8 * W0
    addresses[(problem + P_BUPPER) // 8] = base + 8 * (upper0 + m)
    addresses[(problem + P_BLOWER) // 8] = base + 8 * (lower0 + m)
    addresses[(problem + P_SENSE) // 8] = base + 8 * (lam0 + n + m)
    addresses[(problem + P_BREAK_POINTS) // 8] = 0
    ints[(problem + P_NH) // 4] = 0
    ints[(problem + P_TYPE) // 4] = 0
    for k in range(area + RESULT, area + LAM):
        ws[k] = 0.0                             # as daqp.solve: a problem refused in setup leaves it untouched
    addresses[(result + R_X) // 8] = base + 8 * (work0 + 3 * n)
    addresses[(result + R_LAM) // 8] = base + 8 * lam0
    _quadprog(_address(base + result), _address(base + problem),  # type: ignore[call-arg]
              _address(base + 8 * (area + SETTINGS)))  # type: ignore[call-arg]
    exitflag = ints[(result + R_EXITFLAG) // 4]
    ws[EXTRA] = exitflag
    ws[ITERATIONS] = ints[(result + R_ITER) // 4]
    if exitflag < 1:
        ws[STATUS] = INFEASIBLE if exitflag == -1 else FAILED
        return NO_TENSIONS
    ws[STATUS] = OPTIMAL
    for j in range(n):
        z[j] = ws[lam0 + j]
    for i in range(m):
        y[i] = ws[lam0 + n + i]
    return finish_tick(ws[work0 + 3 * n:work0 + 4 * n], final, ws)


def settings_of(options: dict[str, Any]) -> Settings:
    """DAQP's settings as ``daqp.solve(..., **options)`` makes them: its keyword defaults under ``options``.

    Parameters
    ----------
    options : dict
        Keywords of ``daqp.solve`` that are settings (already accepted by it).

    Raises
    ------
    TypeError, ValueError, OverflowError
        A value ``ctypes`` cannot put into its field.
    """
    defaults = _solve_defaults()
    settings = Settings()
    for field in Settings._fields_:
        setattr(settings, field[0], options.get(field[0], defaults[field[0]]))
    return settings


@functools.cache
def _solve_defaults() -> dict[str, Any]:
    """``daqp.solve``'s keyword defaults."""
    import daqp

    return {name: parameter.default for name, parameter in inspect.signature(daqp.solve).parameters.items()}


def default_settings_agree() -> bool:
    """Whether DAQP's own ``daqp_default_settings``, written into :class:`Settings`, gives ``daqp.solve``'s defaults.

    Each field in its place: a field added, dropped or moved in the library
    shifts the ones after it, which then read another's default.  The library
    writes into a buffer of twice the declared size, zeroed: a structure that
    grew at its end writes past the declared size, into the guard, not into
    memory Python owns, and a guard that is no longer zero refuses it.
    """
    size = ctypes.sizeof(Settings)
    buffer = (ctypes.c_char * (2 * size))()
    _LIBRARY.daqp_default_settings(buffer)
    if any(buffer[size:]):
        return False
    defaults = Settings.from_buffer_copy(buffer, 0)
    expected = settings_of({})
    return all(getattr(defaults, field[0]) == getattr(expected, field[0]) for field in Settings._fields_)


def area(settings: Settings, m: int, n: int) -> FloatArray:
    """The initial content of the method's area for an (m, n) tick: ``settings`` and the ``sense`` codes.

    Parameters
    ----------
    settings : Settings
        The back-end's DAQP settings.
    m, n : int
        Wrench rows and cables.
    """
    content = np.zeros(area_size(m, n))
    ctypes.memmove(content.ctypes.data + 8 * SETTINGS, ctypes.addressof(settings), ctypes.sizeof(Settings))
    sense = content.view(np.int32)[2 * (LAM + n + m):2 * (LAM + n + m) + n + m]
    sense[:n], sense[n:] = BOUND, EQUALITY
    return content


#: The self-check's problems: a 2 x 4 with a quadratic term whose optimum has active bounds, and an infeasible one.
_PROBES = (
    (np.array([[1.0, 1.0, 1.0, 1.0], [1.0, -1.0, 2.0, -2.0]]), np.array([10.0, 3.0]), 0.5, 4.0,
     np.array([[1.0, 0.0, 0.0, 0.0, 6.0, 2.0]])),
    (np.array([[1.0, 1.0, 1.0, 1.0], [1.0, -1.0, 2.0, -2.0]]), np.array([30.0, 3.0]), 0.5, 4.0,
     np.zeros((0, 6))),
)


#: The verdicts of :func:`self_check` in this process, by settings and options (the check is deterministic).
_VERDICTS: dict[tuple[bytes, str], str] = {}


def self_check(settings: Settings, options: dict[str, Any]) -> str:
    """Solve the probe problems through :func:`daqp_tick` and through ``daqp.solve``; what differs, or "".

    Compared: the exit flag, the iterations, and for an optimum the
    tensions and the multipliers to the bit (the same C function on the same
    bytes: any difference is a layout or a setting that is not the same).
    Checked once per process for the same settings and options (about 1 ms).

    Parameters
    ----------
    settings : Settings
        The back-end's settings (as :func:`settings_of` made them from ``options``).
    options : dict
        The same settings as keywords of ``daqp.solve``.
    """
    key = (bytes(settings), repr(sorted(options.items())))
    verdict = _VERDICTS.get(key)
    if verdict is None:
        verdict = _VERDICTS[key] = _differences(settings, options)
    return verdict


def _differences(settings: Settings, options: dict[str, Any]) -> str:
    """:func:`self_check` itself."""
    import daqp

    if not default_settings_agree():
        return "daqp_default_settings does not fill DAQPSettings as declared"
    for W, w, t_min, t_max, terms in _PROBES:
        m, n = W.shape
        problem = AllocationProblem(W, w, t_min, t_max)
        workspace = Workspace(m, n, max(terms.shape[0], 1), area(settings, m, n))
        flat = workspace.flat
        flat[CHECK] = 1.0
        final, y, z = np.empty(n), np.empty(m), np.empty(n)
        t_lo, t_hi = np.full(n, t_min), np.full(n, t_max)
        daqp_tick(W, w, t_lo, t_hi, terms, np.zeros(n), 0.0, 0.0, flat, final, y, z)
        exitflag, iterations = int(flat[EXTRA]), int(flat[ITERATIONS])
        tensions = workspace.work[3]
        sense = np.array([BOUND] * n + [EQUALITY] * m, dtype=np.intc)
        x, _, flag, info = daqp.solve(workspace.H.copy(), workspace.f.copy(), problem.W, np.concatenate([t_hi, w]),
                                      np.concatenate([t_lo, w]), sense, **options)
        if flag != exitflag or info["iterations"] != iterations:
            return (f"exit flag {exitflag} and {iterations} iterations against daqp.solve's {flag} and "
                    f"{info['iterations']}")
        lam = info["lam"]
        if flag >= 1 and not (np.array_equal(tensions, x) and np.array_equal(z, lam[:n])
                              and np.array_equal(y, lam[n:])):
            worst = float(np.max(np.abs(tensions - x)))
            return f"tensions or multipliers differ from daqp.solve's (tensions by up to {worst:.3g} N)"
    return ""

