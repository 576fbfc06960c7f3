from .cells import Cell as Cell
from .cells import Plan as Plan
from .cells import plan as plan
from .engine import SweepRun as SweepRun
from .engine import run_sweep as run_sweep
from .spec import SweepFile as SweepFile
from .spec import load_sweep as load_sweep
from .table import read_table as read_table
