"""What a client of ``taut serve`` may set: the server's policy, kept as data.

taut's own policy is the packaged file ``taut/data/serve_policy.toml``: one
table per back-end name (the registry's names) with where its sessions run
(``isolation``), an optional ``deadline`` and the solver options a client may
set, each with a range.  Nothing outside those tables is settable: an option
that names a file, starts threads, writes a log or sets a solver's own time
limit is in no table, so it is refused whatever its value.

A ``[policy]`` table in ``server.toml`` has the same form and replaces the
packaged one, checked against it (:func:`check_against`): it may list fewer
back-ends, move one from ``in-process`` to ``worker``, change deadlines and
ranges, and never add an option, a back-end or in-process isolation that
taut's policy does not have.

:meth:`Policy.settings` applies the policy to an ``open`` request's settings:
the back-end must be listed, every option listed with its value in range,
``time_limit`` and the verification tolerances at most the server's maxima;
anything else is ``bad-settings`` naming the key.
"""

from __future__ import annotations

import json
import math
from functools import cache
from typing import Any, Literal

from pydantic import Field, model_validator

from taut.errors import ConfigError, RequestRefused, did_you_mean
from taut.io import packaged_path, read_toml
from taut.settings import SettingsTable, validate_table

#: Where a back-end's sessions run: in the server's thread, or each in a worker process it can kill.
Isolation = Literal["in-process", "worker"]

#: The allocator settings that are tolerances of its verification, capped by ``limits.rtol``.
TOLERANCE_SETTINGS = ("rtol_residual", "rtol_bound", "rtol_gap")


def _refuse(key: str, message: str) -> RequestRefused:
    return RequestRefused("bad-settings", f"open.settings.{key}: {message}")


class OptionRule(SettingsTable):
    """The values a client may give one solver option: a closed range or a list of choices."""

    min: float | None = Field(None, description="smallest value (with max); integers when both are")
    max: float | None = Field(None, description="largest value (with min)")
    choices: list[str | bool] | None = Field(None, description="the only values allowed (text or true/false)")

    @model_validator(mode="before")
    @classmethod
    def _remember_integers(cls, data: Any) -> Any:
        # TOML keeps 1 and 1.0 apart: a range of two integers is a range of integers.
        if isinstance(data, dict) and all(type(data.get(end)) is int for end in ("min", "max")):
            return {**data, "integer": True}
        return data

    integer: bool = Field(False, description="set by the loader: both ends are integers")

    @model_validator(mode="after")
    def _one_form(self) -> OptionRule:
        has_range = self.min is not None and self.max is not None
        if has_range == (self.choices is not None) or (self.min is None) != (self.max is None):
            raise ConfigError("give either min and max, or choices")
        if has_range and not self.min <= self.max:  # type: ignore[operator]
            raise ConfigError(f"min {self.min} is above max {self.max}")
        if self.choices is not None and not self.choices:
            raise ConfigError("choices must not be empty")
        return self

    def describe(self) -> str:
        """The rule in words (``"1 .. 10000"``, ``"one of 'pott', 'improved'"``)."""
        if self.choices is not None:
            return "one of " + ", ".join(json.dumps(choice) for choice in self.choices)
        kind = "an integer" if self.integer else "a number"
        return f"{kind} in [{self.min:g}, {self.max:g}]"

    def admits(self, value: Any) -> bool:
        """Whether a client's value is allowed.

        Parameters
        ----------
        value : Any
            The value from the request (a bool is never a number).

        Returns
        -------
        bool
        """
        if self.choices is not None:
            return any(type(value) is type(choice) and value == choice for choice in self.choices)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        if self.integer and type(value) is not int:
            return False
        return math.isfinite(value) and self.min <= value <= self.max  # type: ignore[operator]

    def within(self, wider: OptionRule) -> bool:
        """Whether this rule is of the same kind as ``wider`` (choices a subset of its choices).

        Parameters
        ----------
        wider : OptionRule
            taut's rule for the same option.

        Returns
        -------
        bool
        """
        if wider.choices is not None:
            return self.choices is not None and all(wider.admits(choice) for choice in self.choices)
        return self.choices is None and self.integer == wider.integer


class BackendPolicy(SettingsTable):
    """One back-end a client may open: where its sessions run and the options a client may set."""

    isolation: Isolation = Field(description="in-process (bounded by construction) or worker (killable)")
    deadline: float | None = Field(None, gt=0.0, le=60.0,
                                   description="s, this back-end's deadline instead of limits.deadline")
    time_limit: float | None = Field(None, gt=0.0, le=60.0,
                                     description="s, the largest time_limit of its sessions instead of "
                                                 "limits.time_limit")
    options: dict[str, OptionRule] = Field(default_factory=dict, description="settable solver options")


class PolicyConfig(SettingsTable):
    """The ``[policy]`` table: the back-ends a client may open, by registry name."""

    backends: dict[str, BackendPolicy] = Field(description="back-end name -> what a client may do with it")


@cache
def taut_policy() -> PolicyConfig:
    """taut's own policy (the packaged ``serve_policy.toml``)."""
    path = packaged_path("data", "serve_policy.toml")
    return validate_table(PolicyConfig, read_toml(path), str(path))


def check_against(policy: PolicyConfig, reference: PolicyConfig, prefix: str = "policy") -> None:
    """Refuse a policy that allows more than taut's: new back-ends, options, choices or in-process isolation.

    Parameters
    ----------
    policy : PolicyConfig
        A server's ``[policy]`` table.
    reference : PolicyConfig
        taut's own policy (:func:`taut_policy`).
    prefix : str
        Key path of the table, for messages.

    Raises
    ------
    ConfigError
        Naming the key.
    """
    for name, entry in policy.backends.items():
        where = f"{prefix}.backends.{name}"
        known = reference.backends.get(name)
        if known is None:
            raise ConfigError(f"{where}: not a back-end taut's policy offers to clients (its policy lists "
                              f"{', '.join(reference.backends)})")
        if entry.isolation == "in-process" and known.isolation != "in-process":
            raise ConfigError(f"{where}.isolation: {name} cannot be bounded in time, so its sessions run in "
                              "worker processes; 'in-process' is for back-ends taut lists as such")
        for key, rule in entry.options.items():
            wider = known.options.get(key)
            if wider is None:
                raise ConfigError(f"{where}.options.{key}: not an option of the numerical method that taut "
                                  f"lets clients set for {name} (settable: {', '.join(known.options) or 'none'})")
            if not rule.within(wider):
                raise ConfigError(f"{where}.options.{key}: must be {'choices among ' if wider.choices else ''}"
                                  f"{wider.describe() if wider.choices else 'a range of the same kind'} "
                                  f"as taut's ({wider.describe()})")


class Policy:
    """The policy of one server: its back-end table and its maxima.

    Parameters
    ----------
    config : PolicyConfig
        The back-ends a client may open.
    deadline : float
        ``limits.deadline``, s: the deadline of a back-end without its own.
    time_limit : float
        ``limits.time_limit``, s: the largest (and default) ``time_limit`` of a session.
    rtol : float
        ``limits.rtol``: the largest verification tolerance a client may set.
    """

    def __init__(self, config: PolicyConfig, deadline: float, time_limit: float, rtol: float) -> None:
        self.config = config
        self.deadline = deadline
        self.time_limit = time_limit
        self.rtol = rtol

    def offered(self, available: list[str]) -> list[str]:
        """The back-ends a client may open here: in the policy and installed, in the registry's order.

        Parameters
        ----------
        available : list of str
            :func:`taut.allocation.registry.available_backends`.

        Returns
        -------
        list of str
        """
        return [name for name in available if name in self.config.backends]

    def entry(self, backend: str) -> BackendPolicy:
        """The policy of one back-end (``bad-settings`` if clients may not open it).

        Parameters
        ----------
        backend : str
            A back-end name.

        Returns
        -------
        BackendPolicy

        Raises
        ------
        RequestRefused
            ``bad-settings`` naming ``open.settings.backend``.
        """
        entry = self.config.backends.get(backend)
        if entry is None:
            listed = {name.lower(): name for name in self.config.backends}
            if backend.lower() in listed:
                raise _refuse("backend", f"{backend!r} is not a back-end name: names are case-sensitive, "
                                         f"{listed[backend.lower()]!r} is offered")
            if backend in taut_policy().backends:
                raise _refuse("backend", f"{backend!r} is not a back-end this server lets clients open; info "
                                         "lists those it offers")
            raise _refuse("backend", f"unknown back-end {backend!r}{did_you_mean(backend, self.config.backends)} "
                                     "(info lists those this server offers)")
        return entry

    def limits_of(self, backend: str) -> tuple[float, float]:
        """The deadline of a request of a session of ``backend`` and the largest (and default) ``time_limit``
        of the session, s: the back-end's own in the policy, or the server's; the time limit at most the
        deadline.

        Parameters
        ----------
        backend : str
            A back-end name of the policy.

        Returns
        -------
        deadline, time_limit : float
        """
        entry = self.config.backends[backend]
        deadline = self.deadline if entry.deadline is None else entry.deadline
        return deadline, min(self.time_limit if entry.time_limit is None else entry.time_limit, deadline)

    def settings(self, settings: dict[str, Any]) -> tuple[dict[str, Any], BackendPolicy]:
        """The allocator settings of an ``open`` request, with the policy applied.

        Parameters
        ----------
        settings : dict
            The request's ``settings`` map (``backend``, ``options``, ...).

        Returns
        -------
        settings : dict
            The same settings with the back-end named and ``time_limit`` set
            (the server's maximum when the client gave none).
        entry : BackendPolicy
            The back-end's policy.

        Raises
        ------
        RequestRefused
            ``bad-settings`` naming the key: a back-end or option the policy
            does not list, a value out of range, a ``time_limit`` or tolerance
            above the server's maximum.
        """
        from taut.allocation.allocator import DEFAULT_BACKEND

        backend = settings.get("backend", DEFAULT_BACKEND)
        if not isinstance(backend, str):
            raise _refuse("backend", f"must be a back-end name (str), got {type(backend).__name__}")
        entry = self.entry(backend)
        options = settings.get("options", {})
        if not isinstance(options, dict):
            raise _refuse("options", f"must be a map of solver options, got {type(options).__name__}")
        for key, value in options.items():
            rule = entry.options.get(key)
            if rule is None:
                raise _refuse(f"options.{key}", f"not an option clients may set for {backend} on this server "
                                                f"(settable: {', '.join(entry.options) or 'none'})")
            if not rule.admits(value):
                raise _refuse(f"options.{key}", f"must be {rule.describe()}, got {value!r}")
        cap = self.limits_of(backend)[1]
        time_limit = settings.get("time_limit")
        if isinstance(time_limit, (int, float)) and not isinstance(time_limit, bool) and time_limit > cap:
            raise _refuse("time_limit", f"{time_limit:g} s exceeds this server's maximum of {cap:g} s for "
                                        f"{backend} (limits.time_limit or the policy's, at most the deadline)")
        for key in TOLERANCE_SETTINGS:
            value = settings.get(key)
            if isinstance(value, (int, float)) and not isinstance(value, bool) and value > self.rtol:
                raise _refuse(key, f"{value:g} exceeds this server's maximum of {self.rtol:g} (limits.rtol): "
                                   "a looser verification could pass wrong tensions as optimal")
        # Other types and values are the Allocator's own settings model's to refuse, naming the key.
        return {"time_limit": cap, **settings, "backend": backend}, entry
