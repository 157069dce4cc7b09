"""a4wd1_codegen: the runtime of the A4WD1 mobile-manipulator toolchain.

Loads the functions generated from the SymPy derivation (CasADi VM or compiled C),
simulates and controls the robot, and draws the paper's figures. Never imports SymPy.

>>> import a4wd1_codegen as a4
>>> fns = a4.load(backend="c")          # generated functions by their contract names
>>> res = a4.simulate("test3")          # t, x, z, y, y_d, e, tau
"""

from .artifacts import Functions, load
from .control import Controller, make_controller
from .drive import DriveParams
from .errors import InputError, SimulationError, StaleArtifactError
from .estimator import Estimator, EstimatorNoise
from .gains import GainAnalysis, Gains, analyse
from .identify import Identification, identify
from .logs import RobotLog, read_log, write_log
from .params import (
    PARAM_NAMES,
    PARAM_UNITS,
    Params,
    RigidBodyParams,
    SkidSteerParams,
    load_params,
)
from .plan import RunPlan, plan_run, start_pose
from .registry import controller_params_class, params_class
from .scenarios import SCENARIOS, Scenario, get_scenario
from .sensors import SensorSpec
from .servos import ServoParams
from .signals import (
    Circle,
    ConstantPerturbation,
    Ellipse,
    FigureEight,
    FunctionPerturbation,
    FunctionTrajectory,
    Line,
    NoPerturbation,
    RandomPerturbation,
    SinusoidalPerturbation,
)
from .simulate import SimResult, simulate
from .stack import Stack, make_stack

__all__ = [
    "PARAM_NAMES", "PARAM_UNITS", "SCENARIOS",
    "Circle", "ConstantPerturbation", "Controller", "DriveParams", "Ellipse", "Estimator", "EstimatorNoise", "FigureEight",
    "FunctionPerturbation", "FunctionTrajectory", "Identification", "RobotLog",
    "Functions", "GainAnalysis", "Gains", "InputError", "Line", "NoPerturbation", "Params", "RandomPerturbation",
    "RigidBodyParams", "RunPlan", "Scenario", "SensorSpec", "ServoParams", "SimResult", "SimulationError", "SinusoidalPerturbation",
    "SkidSteerParams",
    "Stack", "StaleArtifactError",
    "analyse", "controller_params_class", "get_scenario", "load", "load_params", "make_controller", "make_stack", "params_class",
    "identify", "plan_run", "read_log", "simulate", "start_pose", "write_log",
]
__version__ = "0.1.0"
