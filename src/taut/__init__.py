"""taut: optimisation-based tension allocation for cable-driven robots."""

from taut.allocation import (
    AllocationProblem,
    AllocationResult,
    Allocator,
    QuadraticTerm,
    Status,
    allocate,
    allocate_batch,
    available_backends,
    null_space_interval,
)

__all__ = [
    "AllocationProblem",
    "AllocationResult",
    "Allocator",
    "QuadraticTerm",
    "Status",
    "allocate",
    "allocate_batch",
    "available_backends",
    "null_space_interval",
]
__version__ = "0.1.0"
