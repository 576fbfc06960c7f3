from .closed_loop import RunResult as RunResult
from .closed_loop import run_closed_loop as run_closed_loop
from .log import SimulationLog as SimulationLog
from .log import load_log as load_log
from .plant import Plant as Plant
from .plant import SpatialPlant as SpatialPlant
from .scenario import Scenario as Scenario
from .scenario import build_scenario as build_scenario
