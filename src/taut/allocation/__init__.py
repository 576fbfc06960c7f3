"""The tension-allocation layer: problem, result, back-ends, allocator."""

from taut.allocation.problem import AllocationProblem, QPData, QuadraticTerm
from taut.allocation.registry import available_backends, make_backend
from taut.allocation.result import AllocationResult, BackendSolution, Status

__all__ = [
    "AllocationProblem",
    "AllocationResult",
    "BackendSolution",
    "QPData",
    "QuadraticTerm",
    "Status",
    "available_backends",
    "make_backend",
]
