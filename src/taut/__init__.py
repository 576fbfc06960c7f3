"""taut: optimisation-based tension allocation for cable-driven robots."""

from taut.allocation import (
    AllocationProblem,
    AllocationResult,
    QuadraticTerm,
    Status,
    available_backends,
)

__all__ = [
    "AllocationProblem",
    "AllocationResult",
    "QuadraticTerm",
    "Status",
    "available_backends",
]
__version__ = "0.1.0"
