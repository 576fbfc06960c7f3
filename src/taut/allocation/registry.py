"""Registry of back-end names.

A name picks a back-end: ``interval``, ``closed-form``, ``closed-form:pott``,
``closed-form:improved``, ``puncture``, ``barycentric``, ``daqp``, ``osqp``,
``clarabel``, ``linprog``, ``cvxpy`` / ``cvxpy:<SOLVER>`` and ``qpsolvers:<solver>``.
Back-end modules are imported lazily so that a missing optional package only
matters for the back-end that needs it.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from taut.allocation.backends.base import DEFAULT_TIME_LIMIT, Backend, check_option_values
from taut.allocation.qp_data import OBJECTIVES, TWO_NORM
from taut.errors import BackendUnavailable, UnknownBackendError, did_you_mean

#: Every objective (:data:`taut.allocation.qp_data.OBJECTIVES`).
ALL_OBJECTIVES = frozenset(OBJECTIVES)
#: The objectives that are linear programmes.
LP_OBJECTIVES = frozenset({"1-norm", "inf-norm", "max-margin"})


@dataclass(frozen=True)
class Capabilities:
    """What a back-end can do, declared in the registry (not checked by name elsewhere).

    Parameters
    ----------
    min_redundancy, max_redundancy : int, int or None
        The redundancies ``r = n - m`` it solves (``max_redundancy=None``: any).
    objectives : frozenset of str
        The objectives of the problems it takes (:data:`~taut.allocation.qp_data.OBJECTIVES`;
        ``"2-norm"``: the weighted QP of :class:`~taut.allocation.problem.AllocationProblem`).
        An optimiser solves each of them exactly; a method that is not an
        optimiser does not use the objective and declares all of them.
    optimizer : bool
        True when its answers are optima of the objective; False for a rule or
        a classic method whose answer is feasible but not optimal (the
        allocator then never reports ``optimal`` for it, only ``feasible``).
    bounded : bool
        It needs finite bounds (``t_min > -inf`` and ``t_max < inf`` for every
        cable), e.g. the middle of the bounds of Pott's closed form.
    exact : bool
        Its optimum is exact to round-off (closed forms, active-set and
        simplex methods), not to an iterative tolerance (interior-point,
        ADMM); False for a method that does not optimise.
    warm_start : bool
        It uses the previous tensions (``QPData.t_warm``) as a starting point.
    persistent : bool
        It keeps a solver workspace between calls (set up once per shape).
    """

    min_redundancy: int = 0
    max_redundancy: int | None = None
    objectives: frozenset[str] = frozenset({TWO_NORM})
    optimizer: bool = True
    bounded: bool = False
    exact: bool = False
    warm_start: bool = False
    persistent: bool = False

    def supports_redundancy(self, redundancy: int) -> bool:
        """Whether a problem with ``r = redundancy`` is within this back-end's range.

        Parameters
        ----------
        redundancy : int
            r = n - m of a problem.

        Returns
        -------
        bool
        """
        return redundancy >= self.min_redundancy and (self.max_redundancy is None
                                                      or redundancy <= self.max_redundancy)

    def takes(self, problem: Any) -> bool:
        """Whether a problem is within these capabilities.

        Its redundancy, its objective, and finite bounds where they are needed.

        Parameters
        ----------
        problem : AllocationProblem
            The problem (anything with ``redundancy``, ``objective`` and ``bounded``).

        Returns
        -------
        bool
        """
        redundancy = problem.redundancy
        return (redundancy >= self.min_redundancy and (self.max_redundancy is None or redundancy <= self.max_redundancy)
                and problem.objective in self.objectives and (not self.bounded or problem.bounded))

    def supports_objective(self, objective: str) -> bool:
        """Whether a problem with this objective is among those it takes.

        Parameters
        ----------
        objective : str
            An objective name (``"2-norm"``, ``"1-norm"``, ...).

        Returns
        -------
        bool
        """
        return objective in self.objectives

    def describe_objectives(self) -> str:
        """The objectives in words, for error messages (``"objective 2-norm"``, ``"objectives 1-norm, ..."``)."""
        names = [name for name in OBJECTIVES if name in self.objectives]
        return ("objective " if len(names) == 1 else "objectives ") + ", ".join(names)

    def describe_redundancy(self) -> str:
        """The supported range in words, for error messages (``"r = 1"``, ``"r <= 1"``, ``"any r"``)."""
        if self.max_redundancy is None:
            return "any r" if self.min_redundancy == 0 else f"r >= {self.min_redundancy}"
        if self.max_redundancy == self.min_redundancy:
            return f"r = {self.min_redundancy}"
        return f"r <= {self.max_redundancy}" if self.min_redundancy == 0 else \
            f"{self.min_redundancy} <= r <= {self.max_redundancy}"


@dataclass(frozen=True)
class BackendSpec:
    """How to build one family of back-ends, and what its members can do.

    Parameters
    ----------
    family : str
        The name before ``:`` (``"qpsolvers"``, ``"closed-form"``, ...).
    module : str
        Imported lazily; it must define ``make_backend(variant, options,
        time_limit) -> Backend``, ``variant`` the part of the name after ``:``
        (or None).
    packages : tuple of str
        The import names the family needs.
    description : str
        One line for ``taut backends``; the bare name's when the family has
        ``variant_descriptions``.
    capabilities : Capabilities
        What every member can do, unless ``variant_capabilities`` says otherwise.
    extra : str or None
        The ``pip install "taut[extra]"`` that brings ``packages`` (None: they are
        in the core).
    variants : callable or None
        Lists the usable ``family:<variant>`` names (None: no variants).  The
        bare family name is a back-end of its own when the family has no
        variants or a ``default_variant``.
    default_variant : str or None
        The variant the bare family name means.
    variant_capabilities : callable or None
        The capabilities of one variant, a function of its name.
    bare : bool
        A family with variants also has a back-end under the bare family name
        that is not one of its variants (``closed-form`` beside
        ``closed-form:pott``).
    variant_descriptions : dict or None
        Variant -> its own one-line description.
    """

    family: str
    module: str
    packages: tuple[str, ...]
    description: str
    capabilities: Capabilities
    extra: str | None = None
    variants: Callable[[], list[str]] | None = None
    default_variant: str | None = None
    variant_capabilities: Callable[[str], Capabilities] | None = None
    bare: bool = False
    variant_descriptions: dict[str, str] | None = None


def _qpsolvers_variants() -> list[str]:
    # qpsolvers' installed solvers minus those taut excludes (listed with reasons there).
    from taut.allocation.backends.qpsolvers_backend import offered_solvers

    return offered_solvers()


def _qpsolvers_capabilities(variant: str) -> Capabilities:
    from taut.allocation.backends.qpsolvers_backend import ACTIVE_SET_SOLVERS, WARM_START_SOLVERS

    solver = variant.lower()
    return Capabilities(exact=solver in ACTIVE_SET_SOLVERS, warm_start=solver in WARM_START_SOLVERS)


def _cvxpy_variants() -> list[str]:
    # Only solvers that take a QP (not the LP-only GLPK/GLPK_MI/SCIPY, nor ECOS_BB).
    from taut.allocation.backends.cvxpy_backend import qp_capable_solvers

    return qp_capable_solvers()


def _cvxpy_capabilities(variant: str) -> Capabilities:
    from taut.allocation.backends.cvxpy_backend import COLD_START_ONLY, OBJECTIVES_BY_SOLVER
    from taut.allocation.backends.qpsolvers_backend import ACTIVE_SET_SOLVERS

    return Capabilities(objectives=OBJECTIVES_BY_SOLVER.get(variant.upper(), frozenset({TWO_NORM})),
                        exact=variant.lower() in ACTIVE_SET_SOLVERS, warm_start=variant.upper() not in COLD_START_ONLY,
                        persistent=True)


#: The classic closed forms, variants of ``closed-form`` (Pott et al. 2009; Pott 2013), with their descriptions.
CLOSED_FORM_VARIANTS = {
    "pott": "Pott's closed form T = T_m + W^+ (w - W T_m) (Pott et al. 2009; any r, finite bounds, not optimal)",
    "improved": "Pott's improved closed form, fixing the worst cable at its bound (Pott 2013; any r, finite bounds, "
                "not optimal)",
}


def _closed_form_variants() -> list[str]:
    return list(CLOSED_FORM_VARIANTS)


def _closed_form_capabilities(variant: str) -> Capabilities:
    # Not optimisers: a solution of W T = w nearest the middle of the bounds, which needs finite bounds.
    return Capabilities(objectives=ALL_OBJECTIVES, optimizer=False, bounded=True)


_SPECS: dict[str, BackendSpec] = {
    spec.family: spec
    for spec in (
        BackendSpec("interval", "taut.allocation.backends.interval", ("numpy",),
                    "the paper's interval rule on the null-space variable m (r = 1, eqs. 31-35)",
                    Capabilities(min_redundancy=1, max_redundancy=1, objectives=ALL_OBJECTIVES, optimizer=False)),
        BackendSpec("closed-form", "taut.allocation.backends.closed_form", ("numpy",),
                    "exact optimum for r = 0 and r = 1 (variants :pott and :improved: Pott's closed forms)",
                    Capabilities(max_redundancy=1, exact=True),
                    variants=_closed_form_variants, variant_capabilities=_closed_form_capabilities, bare=True,
                    variant_descriptions=CLOSED_FORM_VARIANTS),
        BackendSpec("puncture", "taut.allocation.backends.puncture", ("numpy",),
                    "the puncture method (Mueller et al. 2015): from the minimum-norm solution towards Pott's "
                    "closed form up to the bounds (any r, not optimal)",
                    Capabilities(objectives=ALL_OBJECTIVES, optimizer=False, bounded=True)),
        BackendSpec("barycentric", "taut.allocation.backends.barycentric", ("numpy",),
                    "centroid of the feasible polygon (Lamaury and Gouttefarde 2013; r = 2, not optimal)",
                    Capabilities(min_redundancy=2, max_redundancy=2, objectives=ALL_OBJECTIVES, optimizer=False,
                                 bounded=True)),
        BackendSpec("linprog", "taut.allocation.backends.linprog_backend", ("scipy",),
                    "scipy's HiGHS LP (linprog, dual simplex): 1-norm, inf-norm, max-margin",
                    Capabilities(objectives=LP_OBJECTIVES, exact=True)),
        BackendSpec("daqp", "taut.allocation.backends.daqp_backend", ("daqp",),
                    "direct DAQP API (daqp.solve), exact active-set method",
                    Capabilities(exact=True, warm_start=True)),
        BackendSpec("osqp", "taut.allocation.backends.osqp_backend", ("osqp", "scipy"),
                    "direct OSQP API, persistent workspace, warm start, polish",
                    Capabilities(warm_start=True, persistent=True)),
        BackendSpec("clarabel", "taut.allocation.backends.clarabel_backend", ("clarabel", "scipy"),
                    "direct Clarabel API: the QP in a persistent solver updated in place; LP, SOC and power "
                    "cones for the other objectives",
                    Capabilities(objectives=ALL_OBJECTIVES, persistent=True)),
        BackendSpec("cvxpy", "taut.allocation.backends.cvxpy_backend", ("cvxpy",),
                    "parameterised DPP problem compiled once per shape",
                    Capabilities(persistent=True), extra="cvxpy",
                    variants=_cvxpy_variants, default_variant="CLARABEL",
                    variant_capabilities=_cvxpy_capabilities),
        BackendSpec("qpsolvers", "taut.allocation.backends.qpsolvers_backend", ("qpsolvers",),
                    "any solver qpsolvers finds installed", Capabilities(),
                    variants=_qpsolvers_variants, variant_capabilities=_qpsolvers_capabilities),
    )
}

def _split(name: str) -> tuple[str, str | None]:
    if not isinstance(name, str) or not name:
        raise UnknownBackendError(f"back-end name must be a non-empty string, got {name!r}")
    family, _, variant = name.partition(":")
    return family, (variant or None)


def _missing_packages(spec: BackendSpec) -> list[str]:
    return [pkg for pkg in spec.packages if importlib.util.find_spec(pkg) is None]


def install_hint(spec: BackendSpec, missing: list[str] | None = None) -> str:
    """How to install a family: ``pip install "taut[extra]"``, or its packages when it is in the core.

    Parameters
    ----------
    spec : BackendSpec
        The family.
    missing : list of str, optional
        The packages found missing (default: all of ``spec.packages``).

    Returns
    -------
    str
        The ``pip install`` command.
    """
    if spec.extra:
        return f'pip install "taut[{spec.extra}]"'
    return f"pip install {' '.join(missing or spec.packages)}"


def spec_of(name: str) -> BackendSpec:
    """The :class:`BackendSpec` of a back-end name.

    Parameters
    ----------
    name : str
        A back-end name; its family is the part before ``:``.

    Raises
    ------
    UnknownBackendError
        No family of that name.
    """
    family, _ = _split(name)
    if family not in _SPECS:
        raise UnknownBackendError(
            f"unknown back-end {name!r}{did_you_mean(family, _SPECS)} (known families: {', '.join(sorted(_SPECS))}; "
            f"taut.available_backends() gives the names usable here)"
        )
    return _SPECS[family]


def _checked_variant(name: str) -> tuple[BackendSpec, str | None]:
    """The spec and variant of ``name``, with its packages and variant checked."""
    spec = spec_of(name)
    missing = _missing_packages(spec)
    if missing:
        raise BackendUnavailable(f"back-end {name!r} needs the package(s) {', '.join(missing)}: "
                                 f"{install_hint(spec, missing)}")
    _, variant = _split(name)
    if variant is None and spec.variants is not None and spec.default_variant is None and not spec.bare:
        raise UnknownBackendError(f"the {spec.family} back-end needs a variant: '{spec.family}:<solver>', "
                                  f"one of {spec.variants()}")
    if variant is not None:
        if spec.variants is None:
            raise UnknownBackendError(f"back-end {spec.family!r} takes no ':<variant>', got {name!r}")
        known = spec.variants()
        if variant not in known and variant.upper() not in known:
            error = importlib.import_module(spec.module).variant_error(variant)
            hint = did_you_mean(variant, known)
            raise UnknownBackendError(f"{error}{hint}") if hint and isinstance(error, UnknownBackendError) else error
    return spec, variant


def capabilities(name: str) -> Capabilities:
    """What the back-end called ``name`` can do (its registry entry).

    Parameters
    ----------
    name : str
        A back-end name (``"osqp"``, ``"qpsolvers:daqp"``, ...).

    Raises
    ------
    UnknownBackendError, BackendUnavailable
        As :func:`make_backend`.
    """
    spec, variant = _checked_variant(name)
    variant = variant or spec.default_variant
    if variant is not None and spec.variant_capabilities is not None:
        return spec.variant_capabilities(variant)
    return spec.capabilities


def description(name: str) -> str:
    """The one-line description of the back-end called ``name`` (its variant's, where it has its own).

    Parameters
    ----------
    name : str
        A back-end name.

    Raises
    ------
    UnknownBackendError
        No family of that name.
    """
    spec = spec_of(name)
    _, variant = _split(name)
    if variant is not None and spec.variant_descriptions and variant in spec.variant_descriptions:
        return spec.variant_descriptions[variant]
    return spec.description


def make_backend(name: str, options: dict[str, Any] | None = None,
                 time_limit: float = DEFAULT_TIME_LIMIT) -> Backend:
    """Build the back-end called ``name`` with solver ``options``.

    Parameters
    ----------
    name : str
        A name of :func:`available_backends`.
    options : dict, optional
        The solver's own options, over taut's defaults (checked here and by the back-end).
    time_limit : float
        Wall-time budget of one solve, s, imposed through the solver's own
        time-limit option where it has one (and an iteration cap always).

    Raises
    ------
    UnknownBackendError
        Unknown name, or a variant that taut does not offer.
    BackendUnavailable
        The package the back-end needs is not installed (the message names the extra).
    BackendOptionError
        An option the back-end does not take, or a bad value.
    """
    spec, variant = _checked_variant(name)
    options = dict(options or {})
    check_option_values(name, options)
    module = importlib.import_module(spec.module)
    backend: Backend = module.make_backend(variant, options, time_limit)
    return backend


def available_backends() -> list[str]:
    """Back-end names that work on this machine (their packages import)."""
    names: list[str] = []
    for spec in _SPECS.values():
        if _missing_packages(spec):
            continue
        if spec.variants is None or spec.default_variant is not None or spec.bare:
            names.append(spec.family)
        if spec.variants is not None:
            names.extend(f"{spec.family}:{variant}" for variant in spec.variants())
    return names


def backend_table() -> list[tuple[str, str, str, bool]]:
    """(family, install command, description, installed) rows for ``taut backends``."""
    return [(spec.family, install_hint(spec), spec.description, not _missing_packages(spec))
            for spec in _SPECS.values()]
