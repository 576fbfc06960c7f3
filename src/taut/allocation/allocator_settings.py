"""The settings of an :class:`~taut.allocation.allocator.Allocator`: their defaults, their validated table and
the descriptor that checks one set after construction."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, field_validator

from taut.allocation import verify
from taut.allocation.backends.base import DEFAULT_TIME_LIMIT
from taut.allocation.registry import spec_of
from taut.allocation.verify import RTOL_GAP
from taut.settings import SettingsTable, validate_table

#: The project's default back-end (``Allocator()``, ``allocate()``, the packaged scenarios).
DEFAULT_BACKEND = "daqp"

#: What ``Allocator()`` and ``allocate()`` do when no feasible T exists: return the bounded
#: least-squares tensions as ``relaxed`` (``"none"``: the same tensions, status ``infeasible``).
DEFAULT_FALLBACK: Literal["none", "least-squares"] = "least-squares"


class AllocatorConfig(SettingsTable):
    """Validated settings of an :class:`~taut.allocation.allocator.Allocator`: its keyword arguments, or a TOML table.

    Unknown or mistyped keys are errors (a ``true`` where a number belongs
    too); a scenario's ``[allocation]`` table extends this model, so every
    allocator setting can be set from a scenario file.
    """

    backend: str = Field(DEFAULT_BACKEND, description="back-end name, see taut.available_backends()")
    options: dict[str, Any] = Field(default_factory=dict, description="the back-end's own options")
    fallback: Literal["none", "least-squares"] = Field(DEFAULT_FALLBACK, description="see DEFAULT_FALLBACK")
    max_rate: float | None = Field(None, gt=0.0, description="largest tension change per tick, N")
    rtol_residual: float = Field(verify.RTOL_RESIDUAL, gt=0.0, description="relative wrench residual tolerance")
    rtol_bound: float = Field(verify.RTOL_BOUND, gt=0.0, description="relative bound violation tolerance")
    rtol_gap: float = Field(RTOL_GAP, gt=0.0,
                            description="relative duality-gap tolerance certifying optima other than the 2-norm's")
    null_space_info: bool = Field(True, description="fill info['m_interval'] and info['m'] for r = 1")
    time_limit: float = Field(DEFAULT_TIME_LIMIT, gt=0.0,
                              description="wall-time budget of one back-end call, s; a call over it is 'failed'")

    @field_validator("backend")
    @classmethod
    def _known_family(cls, value: str) -> str:
        spec_of(value)  # the family must exist; the back-end itself is built by the Allocator
        return value


class AllocatorSetting:
    """An allocator setting: checked as the constructor checks it (a ``ConfigError`` naming it), kept in its
    :class:`~taut.allocation.verdict.Policy` and written into its workspaces."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, allocator: Any, owner: type | None = None) -> Any:
        return self if allocator is None else getattr(allocator._policy, self.name)

    def __set__(self, allocator: Any, value: Any) -> None:
        # The constructor's checks: a setting changed later is refused as the same one given to it would be.
        checked = validate_table(AllocatorConfig, {self.name: value})
        setattr(allocator._policy, self.name, getattr(checked, self.name))
        allocator._write_settings()
