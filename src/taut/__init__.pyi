__version__: str

from . import errors as errors
from .allocation.allocator import Allocator as Allocator
from .allocation.allocator import allocate as allocate
from .allocation.backends.base import Backend as Backend
from .allocation.batch import allocate_batch as allocate_batch
from .allocation.nullspace import null_space_interval as null_space_interval
from .allocation.problem import AllocationProblem as AllocationProblem
from .allocation.problem import QuadraticTerm as QuadraticTerm
from .allocation.registry import available_backends as available_backends
from .allocation.result import AllocationResult as AllocationResult
from .allocation.result import Status as Status
from .config import load_config as load_config
from .errors import TautError as TautError
from .robots.caspr import from_caspr as from_caspr
from .robots.loader import load_robot as load_robot
from .robots.pose import Pose as Pose
from .sim.closed_loop import run_closed_loop as run_closed_loop
from .tasks import problem_at as problem_at
from .tasks import statics_at as statics_at
from .workspace.feasibility import wrench_feasible as wrench_feasible
