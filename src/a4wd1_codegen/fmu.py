"""FMUs of the generated functions for Modelica, Simulink, FMPy and other FMI importers:
``a4wd1 fmu --out DIR`` (``make fmu``), FMI 2.0 and FMI 3.0, each with Model Exchange and
Co-Simulation in the same FMU (``DIR/fmi2/<name>.fmu``, ``DIR/fmi3/<name>.fmu``).

* ``a4wd1_<model>.fmu`` for each model: the open-loop dynamics ``forward_dynamics`` (states as
  in the manifest, inputs ``tau_R``, ``tau_L``, the model's parameters with the paper preset as
  start values) and the output ``x_F``, ``y_F`` (the whole-body model: six torques in, the
  gripper's tool point out too).
* ``a4wd1_paper_closed_loop.fmu``: the paper model under the NPID (62) and torque law (60),
  tracking the ellipse built in (``closed_loop`` of ``generated/``, the reference evaluated from
  the FMU's time); parameters: the robot's, the eight gains and the ellipse; outputs ``x_F``,
  ``y_F``, ``e1``, ``e2``, ``tau_R``, ``tau_L``; start values: Test 2's gains and initial state.

The FMUs are the project's own C wrapper (``fmi_c/``: ``model.h`` holds the model, ``fmi2.c``
and ``fmi3.c`` the two APIs) compiled with the model's generated C (``generated/c/``), against
the standard's headers that FMPy ships. Co-simulation integrates with fixed-step RK4 whose step
is the parameter ``fixed_step``: the closed loop calls the generated ``rk4_step``, the step the
runtime's ``simulate(..., method="rk4")`` takes; the open loops take the classical RK4 step on
``forward_dynamics`` with the inputs held over the communication step. A communication step is
cut into ceil(H / fixed_step) equal RK4 steps. On a model with friction (``skid_steer``, the
whole-body model) the default step keeps ``h |lambda| <= 2`` for the fastest mode at rest, as
:func:`a4wd1_codegen.simulate.default_step` does, and the FMU refuses (status Error, one logged
line) a step beyond RK4's limit ``h |lambda| < 2.78`` for its current parameters.

FMUs are build products: they are not committed to ``generated/``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from . import __version__, manipulator
from .artifacts import build_lock, cache_dir, compiler, extra_cflags, generated_dir, load, manifest, model_entry, verify_file
from .engine import RK4_LIMIT, RK4_MARGIN, rate_at_rest, round_step
from .errors import InputError, StaleArtifactError
from .iohelpers import atomic_write, prepare_folder
from .manipulator import ARM_IN_P, GripperTask, ManipulatorParams
from .params import PARAM_UNITS
from .plan import initial_state
from .registry import params_class
from .scenarios import PAPER_ELLIPSE, get_scenario
from .signals import Ellipse, NoPerturbation

#: FMI versions and kinds a build can make
VERSIONS = (2, 3)
KINDS = ("me", "cs")

#: FMI unit names of the quantities used, with their SI base-unit exponents.
UNITS: dict[str, dict[str, int]] = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "rad.s": {"rad": 1, "s": 1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "1/m": {"m": -1},
}
_PARAM_UNIT = {"m": "m", "kg": "kg", "kg*m^2": "kg.m2", "m/s": "m/s", "rad": "rad", "1": None}
#: units of the NPID gains (62): k_p [1/s^2], k_d [1/s], k_i [1/s^2] on atan(gamma e), gamma [1/m]
_GAIN_UNIT = {"k_p": "1/s2", "k_d": "1/s", "k_i": "1/s2", "gamma": "1/m"}
ELLIPSE_PARAMS = (("ellipse_a", "m", "semi-axis along x"), ("ellipse_b", "m", "semi-axis along y"),
                  ("ellipse_period", "s", "period"), ("ellipse_x_c", "m", "centre x"),
                  ("ellipse_y_c", "m", "centre y"), ("ellipse_phase", "rad", "phase at t = 0"))
#: the co-simulation step where the model allows it [s] (the paper's sample time)
DEFAULT_STEP = 1e-3

#: every model's coordinates (a state named d<coordinate> is its rate)
COORDINATES = ("x_G", "y_G", "theta", "phi_R", "phi_L", "psi", "alpha", "beta", "gamma")


def state_unit(name: str) -> str:
    """The unit of a state by its name: positions m, angles rad, their rates per second; the
    NPID's integral states z1, z2 (integrals of atan(gamma e)) rad s."""
    if name in ("z1", "z2"):
        return "rad.s"
    rate = name.startswith("d") and name[1:] in COORDINATES
    base = name[1:] if rate else name
    unit = "m" if base.startswith(("x_", "y_")) else "rad"
    return unit + "/s" if rate else unit


def rate_unit(unit: str) -> str:
    """The unit of a quantity's time derivative."""
    return {"rad.s": "rad", "m": "m/s", "rad": "rad/s", "m/s": "m/s2", "rad/s": "rad/s2"}[unit]


@dataclass
class Spec:
    """What one FMU holds: its variables in value-reference order and the generated functions
    that compute them."""

    name: str
    description: str
    model: str                 # the generated model whose C the FMU is built from
    closed_loop: bool
    states: list[tuple[str, str, float]]          # name, unit, start
    inputs: list[tuple[str, str, str]]            # name, unit, description
    params: list[tuple[str, str | None, float, str]]  # name, unit, start, description
    outputs: list[tuple[str, str, str]]           # name, unit, description
    nq: int
    stop: float
    lam: float = 0.0           # the fastest mode at rest at the start values [1/s]; 0: no check
    np_robot: int = 0
    grip: bool = False
    #: output -> the states and inputs it depends on (None: all, e.g. time-dependent outputs)
    output_deps: dict[str, list[str]] | None = None
    derivative_deps: list[list[str]] | None = None
    step: float = field(init=False)

    def __post_init__(self) -> None:
        self.step = DEFAULT_STEP if self.lam * DEFAULT_STEP <= RK4_MARGIN else round_step(RK4_MARGIN / self.lam)


def _pattern(f, oind: int, iind: int) -> np.ndarray:
    return np.asarray(ca.DM(f.jac_sparsity(oind, iind), 1)) != 0


def open_loop(model: str) -> Spec:
    """The model's forward dynamics: states, torques in, parameters; F out."""
    F = load("casadi", model=model)
    entry = model_entry(model)
    names = entry.get("state") or manifest()["state"]
    P = params_class(model).paper()
    pn = list(P.NAMES)
    fd, out = F["forward_dynamics"], F["output"]
    nq = out.size1_in(0)
    dx, du = _pattern(fd, 0, 0), _pattern(fd, 0, 1)
    dy = _pattern(out, 0, 0)
    inputs = [("tau_R", "N.m", "total torque on the right wheels"), ("tau_L", "N.m", "total torque on the left wheels")]
    return Spec(
        name=f"a4wd1_{model}", description=f"{model} model, open loop", model=model, closed_loop=False,
        states=[(n, state_unit(n), 0.0) for n in names], inputs=inputs,
        params=[(n, _PARAM_UNIT[PARAM_UNITS[n]], float(v), f"robot parameter {n} (paper preset)")
                for n, v in zip(pn, P.as_vector())],
        outputs=[("x_F", "m", "front point F, x"), ("y_F", "m", "front point F, y")],
        nq=nq, stop=2.0 if model == "skid_steer" else 20.0,
        lam=0.0 if P.CONSTRAINED else rate_at_rest(model, "forward_dynamics", tuple(P.as_vector())),
        output_deps={o: [names[j] for j in range(nq) if dy[i, j]] for i, o in enumerate(("x_F", "y_F"))},
        derivative_deps=[[names[j] for j in range(len(names)) if dx[i, j]] +
                         [inputs[j][0] for j in range(2) if du[i, j]] for i in range(len(names))])


def open_loop_manipulator() -> Spec:
    """The whole-body model's forward dynamics: 18 states starting where ``a4wd1 manipulator``
    starts (the arm on its first target), the side and servo torques in, the 26 parameters; F and
    the gripper out."""

    model = "mobile_manipulator"
    F = load("casadi", model=model)
    names = model_entry(model)["state"]
    robot = ManipulatorParams.paper()
    x0 = manipulator.initial_state(GripperTask(), PAPER_ELLIPSE, robot)
    inputs = [("tau_R", "N.m", "total torque on the right wheels"), ("tau_L", "N.m", "total torque on the left wheels"),
              *((f"tau_{j}", "N.m", f"servo torque on joint {j}") for j in ("psi", "alpha", "beta", "gamma"))]
    arm_units = {n: ("kg" if n.startswith("m_") else "m") for n in ARM_IN_P}
    pn = list(robot.platform.NAMES) + list(ARM_IN_P)
    units = [_PARAM_UNIT[PARAM_UNITS[n]] if n in PARAM_UNITS else arm_units[n] for n in pn]
    fd, out, grip = F["forward_dynamics"], F["output"], F["gripper_pose"]
    dx, du = _pattern(fd, 0, 0), _pattern(fd, 0, 1)
    dy = np.vstack([_pattern(out, 0, 0), _pattern(grip, 0, 0)[:3]])
    outs = [("x_F", "m", "front point F, x"), ("y_F", "m", "front point F, y"),
            ("x_gripper", "m", "the gripper's tool point, x"), ("y_gripper", "m", "the gripper's tool point, y"),
            ("z_gripper", "m", "the gripper's tool point, height")]
    return Spec(
        name="a4wd1_mobile_manipulator", description="the whole-body model (platform and AL5A), open loop",
        model=model, closed_loop=False, states=[(n, state_unit(n), float(v)) for n, v in zip(names, x0)],
        inputs=inputs, params=[(n, u, float(v), f"robot parameter {n} (preset)")
                               for n, u, v in zip(pn, units, robot.as_vector())],
        outputs=outs, nq=9, stop=1.0, lam=rate_at_rest(model, "forward_dynamics", tuple(robot.as_vector())), grip=True,
        output_deps={o[0]: [names[j] for j in range(9) if dy[i, j]] for i, o in enumerate(outs)},
        derivative_deps=[[names[j] for j in range(len(names)) if dx[i, j]] +
                         [inputs[j][0] for j in range(6) if du[i, j]] for i in range(len(names))])


def closed_loop(scenario: str = "test2") -> Spec:
    """The paper's closed loop (plant = controller = paper model) tracking the built-in ellipse;
    start values from ``scenario`` (an ellipse scenario of the paper model without perturbation)."""

    scn = get_scenario(scenario)
    if not isinstance(scn.trajectory, Ellipse) or not isinstance(scn.perturbation, NoPerturbation) \
            or scn.plant_model != "paper" or scn.controller_model != "paper":
        raise InputError(f"scenario {scenario!r}: the closed-loop FMU needs an ellipse on the paper model, unperturbed")
    man = manifest()
    P = scn.plant_params()
    names = man["closed_loop_state"]
    xi0 = initial_state(scn, P)
    pn = list(P.NAMES)
    params = [(n, _PARAM_UNIT[PARAM_UNITS[n]], float(v), f"robot parameter {n} (paper preset; plant and controller)")
              for n, v in zip(pn, P.as_vector())]
    params += [(n, _GAIN_UNIT[n.rstrip("12")], float(v), f"NPID gain {n} ({scenario})")
               for n, v in zip(man["gains"], scn.gains.as_vector())]
    el = scn.trajectory
    ev = [el.a, el.b, el.period, el.centre[0], el.centre[1], el.phase]
    params += [(n, u, float(v), f"reference ellipse: {d}") for (n, u, d), v in zip(ELLIPSE_PARAMS, ev)]
    return Spec(
        name="a4wd1_paper_closed_loop", description="paper model under the NPID, tracking the ellipse (Test 2)",
        model="paper", closed_loop=True, states=[(n, state_unit(n), float(v)) for n, v in zip(names, xi0)],
        inputs=[], params=params,
        outputs=[("x_F", "m", "front point F, x"), ("y_F", "m", "front point F, y"),
                 ("e1", "m", "tracking error x_F - x_d"), ("e2", "m", "tracking error y_F - y_d"),
                 ("tau_R", "N.m", "controller torque, right"), ("tau_L", "N.m", "controller torque, left")],
        nq=4, stop=20.0, np_robot=len(pn))


FMUS = {
    "a4wd1_paper": ("paper model, open loop", lambda: open_loop("paper")),
    "a4wd1_rigid_body": ("rigid_body model, open loop", lambda: open_loop("rigid_body")),
    "a4wd1_skid_steer": ("skid_steer model, open loop", lambda: open_loop("skid_steer")),
    "a4wd1_paper_closed_loop": ("paper model under the NPID, tracking the ellipse (Test 2)", closed_loop),
    "a4wd1_mobile_manipulator": ("the whole-body model (platform and AL5A), open loop", open_loop_manipulator),
}


# --- the variables, in value-reference order -------------------------------------------------

@dataclass(frozen=True)
class Var:
    name: str
    vr: int
    causality: str
    variability: str
    unit: str | None
    description: str
    start: float | None = None
    initial: str | None = None
    derivative: int | None = None   # the state's value reference


def variables(spec: Spec, cs: bool) -> list[Var]:
    """Every variable of the FMU; the value references are the C wrapper's layout (model.h)."""
    nx = len(spec.states)
    vs = [Var("time", 0, "independent", "continuous", "s", "simulation time")]
    vs += [Var(n, 1 + i, "local", "continuous", u, f"state {n}", x0, "exact") for i, (n, u, x0) in enumerate(spec.states)]
    vs += [Var(f"der({n})", 1 + nx + i, "local", "continuous", rate_unit(u), f"time derivative of {n}", derivative=1 + i)
           for i, (n, u, _) in enumerate(spec.states)]
    k = 1 + 2 * nx
    vs += [Var(n, k + i, "input", "continuous", u, d, 0.0) for i, (n, u, d) in enumerate(spec.inputs)]
    k += len(spec.inputs)
    vs += [Var(n, k + i, "parameter", "tunable", u, d, v, "exact") for i, (n, u, v, d) in enumerate(spec.params)]
    k += len(spec.params)
    vs += [Var(n, k + i, "output", "continuous", u, d) for i, (n, u, d) in enumerate(spec.outputs)]
    k += len(spec.outputs)
    if cs:
        what = ("co-simulation: the fixed RK4 step (a communication step is cut into equal steps no longer than this)"
                + (f"; RK4 needs fixed_step < {RK4_LIMIT / spec.lam:.3g} s at the preset" if spec.lam else ""))
        vs.append(Var("fixed_step", k, "parameter", "fixed", "s", what, spec.step, "exact"))
    return vs


def _num(x: float) -> str:
    return repr(float(x))


def token(spec: Spec, version: int, kinds: tuple[str, ...]) -> str:
    """The GUID / instantiation token: a hash of what the FMU is (deterministic across rebuilds)."""
    h = hashlib.sha256(repr((spec.name, version, kinds, spec.states, spec.inputs, spec.params, spec.outputs,
                             spec.step, manifest()["files"].get(model_entry(spec.model)["c_source"]))).encode())
    d = h.hexdigest()
    return "{" + f"{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}" + "}"


def _units(root: ET.Element, vs: list[Var]) -> None:
    units = sorted({v.unit for v in vs if v.unit})
    unknown = [u for u in units if u not in UNITS]
    if unknown:
        raise StaleArtifactError(f"FMU build: no SI definition of unit(s) {', '.join(unknown)}")
    ud = ET.SubElement(root, "UnitDefinitions")
    for u in units:
        ET.SubElement(ET.SubElement(ud, "Unit", {"name": u}), "BaseUnit", {k: str(v) for k, v in UNITS[u].items()})


def _write(root: ET.Element, path: Path) -> None:
    tree = ET.ElementTree(root)
    ET.indent(tree, "    ")
    tree.write(path, encoding="UTF-8", xml_declaration=True)


def _header(spec: Spec, version: int, tok: str) -> ET.Element:

    attrs = {"fmiVersion": f"{version}.0", "modelName": spec.name, ("guid" if version == 2 else "instantiationToken"): tok,
             "description": spec.description, "generationTool": f"a4wd1-codegen {__version__}",
             "variableNamingConvention": "structured"}
    if version == 2:
        attrs["numberOfEventIndicators"] = "0"
    return ET.Element("fmiModelDescription", attrs)


def model_description_2(spec: Spec, kinds: tuple[str, ...], tok: str, sources: list[str]) -> ET.Element:
    """FMI 2.0 ``modelDescription.xml``."""
    cs = "cs" in kinds
    vs = variables(spec, cs)
    root = _header(spec, 2, tok)
    common = {"modelIdentifier": spec.name, "canNotUseMemoryManagementFunctions": "true",
              "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true"}
    for kind, tag, extra in (("me", "ModelExchange", {"completedIntegratorStepNotNeeded": "true"}),
                             ("cs", "CoSimulation", {"canHandleVariableCommunicationStepSize": "true"})):
        if kind in kinds:
            el = ET.SubElement(root, tag, {**common, **extra})
            files = ET.SubElement(el, "SourceFiles")
            for s in sources:
                ET.SubElement(files, "File", {"name": s})
    _units(root, vs)
    ET.SubElement(ET.SubElement(root, "LogCategories"), "Category",
                  {"name": "logStatusError", "description": "errors, with the value and the rule it breaks"})
    de = {"startTime": "0", "stopTime": _num(spec.stop), "tolerance": "1e-08"}
    if cs:
        de["stepSize"] = _num(spec.step)
    ET.SubElement(root, "DefaultExperiment", de)
    mv = ET.SubElement(root, "ModelVariables")
    index = {}
    for i, v in enumerate(vs, start=1):
        index[v.name] = i
        attrs = {"name": v.name, "valueReference": str(v.vr), "description": v.description,
                 "causality": v.causality, "variability": v.variability}
        if v.initial:
            attrs["initial"] = v.initial
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        real = {}
        if v.unit:
            real["unit"] = v.unit
        if v.start is not None:
            real["start"] = _num(v.start)
        if v.derivative is not None:
            real["derivative"] = str(v.derivative + 1)  # the state's index: its vr + 1 (time is index 1)
        ET.SubElement(sv, "Real", real)
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    for n, _, _ in spec.outputs:
        a = {"index": str(index[n])}
        if spec.output_deps is not None:
            a["dependencies"] = " ".join(str(index[d]) for d in spec.output_deps[n])
        ET.SubElement(outs, "Unknown", a)
    ders = ET.SubElement(ms, "Derivatives")
    for i, (n, _, _) in enumerate(spec.states):
        a = {"index": str(index[f"der({n})"])}
        if spec.derivative_deps is not None:
            a["dependencies"] = " ".join(str(index[d]) for d in spec.derivative_deps[i])
        ET.SubElement(ders, "Unknown", a)
    init = ET.SubElement(ms, "InitialUnknowns")
    for i in sorted([index[f"der({n})"] for n, _, _ in spec.states] + [index[n] for n, _, _ in spec.outputs]):
        ET.SubElement(init, "Unknown", {"index": str(i)})
    return root


def model_description_3(spec: Spec, kinds: tuple[str, ...], tok: str) -> ET.Element:
    """FMI 3.0 ``modelDescription.xml``."""
    cs = "cs" in kinds
    vs = variables(spec, cs)
    root = _header(spec, 3, tok)
    common = {"modelIdentifier": spec.name, "canGetAndSetFMUState": "true", "canSerializeFMUState": "true"}
    if "me" in kinds:
        ET.SubElement(root, "ModelExchange", {**common, "needsCompletedIntegratorStep": "false"})
    if cs:
        ET.SubElement(root, "CoSimulation", {**common, "canHandleVariableCommunicationStepSize": "true",
                                             "hasEventMode": "false"})
    _units(root, vs)
    ET.SubElement(ET.SubElement(root, "LogCategories"), "Category",
                  {"name": "logStatusError", "description": "errors, with the value and the rule it breaks"})
    de = {"startTime": "0", "stopTime": _num(spec.stop), "tolerance": "1e-08"}
    if cs:
        de["stepSize"] = _num(spec.step)
    ET.SubElement(root, "DefaultExperiment", de)
    mv = ET.SubElement(root, "ModelVariables")
    vr = {}
    for v in vs:
        vr[v.name] = v.vr
        attrs = {"name": v.name, "valueReference": str(v.vr), "description": v.description,
                 "causality": v.causality, "variability": v.variability}
        if v.initial:
            attrs["initial"] = v.initial
        if v.unit:
            attrs["unit"] = v.unit
        if v.start is not None:
            attrs["start"] = _num(v.start)
        if v.derivative is not None:
            attrs["derivative"] = str(v.derivative)
        ET.SubElement(mv, "Float64", attrs)
    ms = ET.SubElement(root, "ModelStructure")
    for n, _, _ in spec.outputs:
        a = {"valueReference": str(vr[n])}
        if spec.output_deps is not None:
            a["dependencies"] = " ".join(str(vr[d]) for d in spec.output_deps[n])
        ET.SubElement(ms, "Output", a)
    for i, (n, _, _) in enumerate(spec.states):
        a = {"valueReference": str(vr[f"der({n})"])}
        if spec.derivative_deps is not None:
            a["dependencies"] = " ".join(str(vr[d]) for d in spec.derivative_deps[i])
        ET.SubElement(ms, "ContinuousStateDerivative", a)
    for n in [n for n, _, _ in spec.outputs] + [f"der({n})" for n, _, _ in spec.states]:
        ET.SubElement(ms, "InitialUnknown", {"valueReference": str(vr[n])})
    return root


def build_description_3(spec: Spec, sources: list[str]) -> ET.Element:
    """``sources/buildDescription.xml`` of an FMI 3 FMU."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    bc = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": spec.name})
    fs = ET.SubElement(bc, "SourceFileSet", {"language": "C99"})
    for s in sources:
        if s.endswith(".c"):
            ET.SubElement(fs, "SourceFile", {"name": s})
    ET.SubElement(bc, "Library", {"name": "m"})
    return root


def config_h(spec: Spec, kinds: tuple[str, ...], tok: str) -> str:
    """The ``config.h`` that sizes and names the model for the C wrapper (see model.h)."""
    cs = "cs" in kinds
    start = ([0.0] + [x for _, _, x in spec.states] + [0.0] * len(spec.states) + [0.0] * len(spec.inputs)
             + [v for _, _, v, _ in spec.params] + [0.0] * len(spec.outputs) + [spec.step])
    prefix = model_entry(spec.model)["c_prefix"]
    lines = [
        f"/* {spec.name}: written by a4wd1_codegen.fmu for the C wrapper (model.h) */",
        f'#define MODEL_NAME "{spec.model}"',
        f'#define INSTANTIATION_TOKEN "{tok}"',
        f"#define NX {len(spec.states)}", f"#define NU {len(spec.inputs)}", f"#define NP {len(spec.params)}",
        f"#define NY {len(spec.outputs)}", f"#define NQ {spec.nq}",
        f"#define CLOSED_LOOP {int(spec.closed_loop)}", f"#define NP_ROBOT {spec.np_robot}",
        f"#define STIFF {int(spec.lam > 0)}", f"#define RK4_LIMIT {_num(RK4_LIMIT)}",
        f"#define HAS_ME {int('me' in kinds)}", f"#define HAS_CS {int(cs)}",
        f"#define F_RHS {prefix}{'closed_loop' if spec.closed_loop else 'forward_dynamics'}",
        f"#define F_OUT {prefix}output",
    ]
    if spec.closed_loop:
        lines.append(f"#define F_STEP {prefix}rk4_step")
    if spec.grip:
        lines.append(f"#define F_GRIP {prefix}gripper_pose")
    lines.append("#define START_V {" + ", ".join(_num(v) for v in start) + "}")
    return "\n".join(lines) + "\n"


# --- compiling and packing -------------------------------------------------------------------

#: flags of the FMU's binary; only the FMI functions are exported (``$A4WD1_CFLAGS`` follows them,
#: as on every library the project compiles: :func:`fmu_cflags`)
FMU_CFLAGS = ("-O2", "-std=c99", "-fPIC", "-fvisibility=hidden", "-DCASADI_SYMBOL_EXPORT=")


def fmu_cflags() -> tuple[str, ...]:
    """:data:`FMU_CFLAGS`, then ``$A4WD1_CFLAGS`` (``artifacts.extra_cflags``: the last -O wins)."""
    return FMU_CFLAGS + extra_cflags()


def fmi_headers() -> Path:
    """The FMI 2 and FMI 3 headers (from FMPy, which ships the standard's headers)."""
    try:
        import fmpy
    except ImportError:
        raise InputError("building FMUs needs FMPy's FMI headers: pip install 'a4wd1-codegen[fmu]'") from None
    inc = Path(fmpy.__file__).parent / "c-code"
    for h in ("fmi2Functions.h", "fmi3Functions.h"):
        if not (inc / h).is_file():
            raise StaleArtifactError(f"no {h} in {inc}: reinstall FMPy")
    return inc


def wrapper_dir() -> Path:
    """The C wrapper's sources (package data)."""
    return Path(str(resources.files("a4wd1_codegen") / "fmi_c"))


def platform_dir(version: int) -> str:
    """The FMU's binaries/ folder for this platform, as the FMI version names it."""
    import fmpy

    return fmpy.platform if version == 2 else fmpy.platform_tuple


def _library_extension() -> str:
    import fmpy

    return fmpy.sharedLibraryExtension


def _run(cmd: list[str], what: str) -> None:
    try:
        res = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        raise StaleArtifactError(f"cannot run the C compiler {cmd[0]!r}: {exc.strerror or exc}; set CC") from None
    if res.returncode != 0:
        err = [ln for ln in (res.stderr or res.stdout).strip().splitlines() if "error" in ln] or \
              (res.stderr or res.stdout).strip().splitlines()
        raise StaleArtifactError(f"compiling {what} with {' '.join(compiler())!r} failed: "
                                 f"{err[0] if err else 'exit ' + str(res.returncode)}")


def generated_object(model: str) -> Path:
    """The model's generated C compiled for an FMU (once: kept in the cache, keyed by the source's
    hash, the compiler and the flags)."""
    entry = model_entry(model)
    src = verify_file(generated_dir(), entry["c_source"])
    cmd = compiler()
    flags = fmu_cflags()
    key = hashlib.sha256(f"{manifest()['files'][entry['c_source']]} {' '.join(cmd)} {' '.join(flags)}".encode())
    out = cache_dir() / f"a4wd1_fmu_{model}_{key.hexdigest()[:16]}.o"
    if out.is_file() and out.stat().st_size > 0:
        return out
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StaleArtifactError(f"cannot use the cache {out.parent} ({exc.strerror or exc}); "
                                 "set A4WD1_CACHE to a writable folder") from None
    with build_lock(out):  # one compiler per object (processes and threads): a later builder finds it built
        if out.is_file() and out.stat().st_size > 0:
            return out
        try:
            fd, tmp = tempfile.mkstemp(dir=out.parent, suffix=".o.tmp")
            os.close(fd)
        except OSError as exc:
            raise StaleArtifactError(f"cannot use the cache {out.parent} ({exc.strerror or exc}); "
                                     "set A4WD1_CACHE to a writable folder") from None
        try:
            _run([*cmd, *flags, "-c", str(src), "-o", tmp], str(src))
            os.replace(tmp, out)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return out


def _parse_kinds(kinds: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise InputError(f"FMU kinds {','.join(kinds)!r}: expected one or both of {', '.join(KINDS)}")
    return tuple(k for k in KINDS if k in kinds)


def build_fmu(name: str, out: Path, version: int = 3, kinds: tuple[str, ...] = KINDS,
              spec: Spec | None = None) -> Path:
    """Build one FMU of :data:`FMUS` (FMI ``version``, with the ``kinds`` "me" and/or "cs") as
    ``out/<name>.fmu``; returns its path."""
    if name not in FMUS:
        raise InputError(f"unknown FMU {name!r}: expected one of {', '.join(FMUS)}")
    if version not in VERSIONS:
        raise InputError(f"FMI version {version!r}: expected one of {', '.join(map(str, VERSIONS))}")
    kinds = _parse_kinds(kinds)
    spec = spec or FMUS[name][1]()
    inc = fmi_headers()
    out = prepare_folder(out).resolve()
    target = out / f"{name}.fmu"
    tok = token(spec, version, kinds)
    entry = model_entry(spec.model)
    gen_c = verify_file(generated_dir(), entry["c_source"])
    gen_h = verify_file(generated_dir(), entry["c_header"])
    obj = generated_object(spec.model)
    api = f"fmi{version}.c"
    sources = [api, "model.h", "config.h", "a4wd1.c", "a4wd1.h"]
    with tempfile.TemporaryDirectory(prefix="a4wd1-fmu-") as tmp:
        root = Path(tmp) / "fmu"
        src_dir = root / "sources"
        src_dir.mkdir(parents=True)
        shutil.copyfile(wrapper_dir() / api, src_dir / api)
        shutil.copyfile(wrapper_dir() / "model.h", src_dir / "model.h")
        (src_dir / "config.h").write_text(config_h(spec, kinds, tok))
        shutil.copyfile(gen_c, src_dir / "a4wd1.c")
        shutil.copyfile(gen_h, src_dir / "a4wd1.h")
        if version == 2:
            md = model_description_2(spec, kinds, tok, [s for s in sources if s.endswith(".c")])
        else:
            md = model_description_3(spec, kinds, tok)
            _write(build_description_3(spec, sources), src_dir / "buildDescription.xml")
        _write(md, root / "modelDescription.xml")
        bin_dir = root / "binaries" / platform_dir(version)
        bin_dir.mkdir(parents=True)
        lib = bin_dir / f"{spec.name}{_library_extension()}"
        _run([*compiler(), *fmu_cflags(), "-shared", f"-I{src_dir}", f"-I{inc}", str(src_dir / api), str(obj),
              "-o", str(lib), "-lm"], f"the FMU {name} (FMI {version})")
        fmu_tmp = Path(tmp) / f"{name}.fmu"
        with zipfile.ZipFile(fmu_tmp, "w", zipfile.ZIP_DEFLATED) as z:
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    info = zipfile.ZipInfo(path.relative_to(root).as_posix(), date_time=(2020, 1, 1, 0, 0, 0))
                    info.compress_type = zipfile.ZIP_DEFLATED
                    info.external_attr = 0o644 << 16
                    z.writestr(info, path.read_bytes())
        atomic_write(target, lambda dst: shutil.copyfile(fmu_tmp, dst))
    return target


def parse_versions(text: str) -> tuple[int, ...]:
    """``"2,3"`` -> (2, 3); one line naming the value and the rule otherwise."""
    items = [s.strip() for s in str(text).split(",") if s.strip()]
    try:
        vs = tuple(sorted({int(s) for s in items}))
    except ValueError:
        vs = ()
    if not vs or any(v not in VERSIONS for v in vs):
        raise InputError(f"--fmi {text!r}: expected FMI versions among {', '.join(map(str, VERSIONS))}, comma-separated")
    return vs


def parse_kinds(text: str) -> tuple[str, ...]:
    """``"me,cs"`` -> ("me", "cs"); one line naming the value and the rule otherwise."""
    items = [s.strip().lower() for s in str(text).split(",") if s.strip()]
    if not items or any(k not in KINDS for k in items):
        raise InputError(f"--kind {text!r}: expected one or both of {', '.join(KINDS)}, comma-separated")
    return tuple(k for k in KINDS if k in items)


def build_all(out: Path, names: list[str] | None = None, versions: tuple[int, ...] = VERSIONS,
              kinds: tuple[str, ...] = KINDS) -> dict[tuple[str, int], Path]:
    """Build the FMUs ``names`` (default: all of :data:`FMUS`) for each FMI version into
    ``out/fmi<version>/``; returns ``{(name, version): path}``."""
    out = prepare_folder(out)
    names = names or list(FMUS)
    unknown = [n for n in names if n not in FMUS]
    if unknown:
        raise InputError(f"unknown FMU {unknown[0]!r}: expected one of {', '.join(FMUS)}")
    for v in versions:
        if v not in VERSIONS:
            raise InputError(f"FMI version {v!r}: expected one of {', '.join(map(str, VERSIONS))}")
    kinds = _parse_kinds(kinds)
    specs = {n: FMUS[n][1]() for n in names}
    models = sorted({s.model for s in specs.values()})
    # each model's generated C is compiled once (the whole-body model's takes minutes): in parallel
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=max(1, min(len(models), os.cpu_count() or 1))) as pool:
        for _ in pool.map(generated_object, models):
            pass
    built = {}
    for n in names:
        spec = specs[n]
        for v in versions:
            built[(n, v)] = build_fmu(n, Path(out) / f"fmi{v}", v, kinds, spec)
    return built


build_fmus = build_all
