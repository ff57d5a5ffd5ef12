"""hetswarm: evolve heterogeneous robot swarms on a CPU (van Diggelen et al., GECCO '24)."""

# first: numba's cache stamps, in place before the package's first cached function is made
from hetswarm import jit_cache  # noqa: F401
from hetswarm.errors import UserError
from hetswarm.model.arenas import ARENAS, Arena, arena, arena_from_array, arena_from_file
from hetswarm.model.controllers import KINDS, Networks, Reservoirs, draw_networks, draw_reservoirs
from hetswarm.model.fitness import FITNESS
from hetswarm.model.regulator import Regulator, regulator_preset
from hetswarm.model.robot import RobotParams
from hetswarm.model.sensors import observe
from hetswarm.model.task import Task
from hetswarm.sim.batch import BatchResult, load_trace, run_batch, save_trace

__version__ = "0.1.0"
__all__ = [
    "ARENAS",
    "FITNESS",
    "KINDS",
    "Arena",
    "BatchResult",
    "Networks",
    "Regulator",
    "Reservoirs",
    "RobotParams",
    "Task",
    "UserError",
    "arena",
    "arena_from_array",
    "arena_from_file",
    "draw_networks",
    "draw_reservoirs",
    "load_trace",
    "observe",
    "regulator_preset",
    "run_batch",
    "save_trace",
]
