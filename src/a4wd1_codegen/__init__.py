"""a4wd1_codegen: the runtime of the A4WD1 mobile-manipulator toolchain.

Loads the functions generated from the SymPy derivation (CasADi VM or compiled C),
simulates and controls the robot, and draws the paper's figures. Never imports SymPy.
"""

from .artifacts import Functions, load
from .errors import InputError, SimulationError, StaleArtifactError
from .params import PARAM_NAMES, PARAM_UNITS, Params, load_params

__all__ = [
    "Functions",
    "InputError",
    "PARAM_NAMES",
    "PARAM_UNITS",
    "Params",
    "SimulationError",
    "StaleArtifactError",
    "load",
    "load_params",
]
__version__ = "0.1.0"
