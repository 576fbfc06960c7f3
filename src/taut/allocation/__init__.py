"""The tension-allocation layer: problem, result, back-ends, allocator."""

from __future__ import annotations

from typing import TYPE_CHECKING

from taut.lazy import lazy_exports

#: Public name -> the module that defines it.
_LAZY = {
    "Allocator": "taut.allocation.allocator",
    "AllocatorConfig": "taut.allocation.allocator_settings",
    "allocate": "taut.allocation.allocator",
    "BatchAllocation": "taut.allocation.batch",
    "allocate_batch": "taut.allocation.batch",
    "feasible_tensions": "taut.allocation.feasibility",
    "tension_margin": "taut.allocation.feasibility",
    "NullSpaceInterval": "taut.allocation.nullspace",
    "null_space_interval": "taut.allocation.nullspace",
    "AllocationProblem": "taut.allocation.problem",
    "QPData": "taut.allocation.qp_data",
    "QuadraticTerm": "taut.allocation.problem",
    "available_backends": "taut.allocation.registry",
    "make_backend": "taut.allocation.registry",
    "AllocationResult": "taut.allocation.result",
    "BackendSolution": "taut.allocation.result",
    "Status": "taut.allocation.result",
}

if TYPE_CHECKING:
    from taut.allocation.allocator import Allocator, allocate
    from taut.allocation.allocator_settings import AllocatorConfig
    from taut.allocation.batch import BatchAllocation, allocate_batch
    from taut.allocation.feasibility import feasible_tensions, tension_margin
    from taut.allocation.nullspace import NullSpaceInterval, null_space_interval
    from taut.allocation.problem import AllocationProblem, QuadraticTerm
    from taut.allocation.qp_data import QPData
    from taut.allocation.registry import available_backends, make_backend
    from taut.allocation.result import AllocationResult, BackendSolution, Status

__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())

__all__ = [
    "AllocationProblem",
    "AllocationResult",
    "Allocator",
    "AllocatorConfig",
    "BackendSolution",
    "BatchAllocation",
    "NullSpaceInterval",
    "QPData",
    "QuadraticTerm",
    "Status",
    "allocate",
    "allocate_batch",
    "available_backends",
    "feasible_tensions",
    "make_backend",
    "null_space_interval",
    "tension_margin",
]
