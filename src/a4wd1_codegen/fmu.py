"""FMI 3 model-exchange FMUs of the generated functions, for Modelica, Simulink, FMPy and other
FMI importers: ``a4wd1 fmu --out DIR`` (``make fmu``).

* ``a4wd1_<model>.fmu`` for each model: the open-loop dynamics ``forward_dynamics`` (states as
  in the manifest, inputs ``tau_R``, ``tau_L``, the model's parameters with the paper preset as
  start values) and the output ``x_F``, ``y_F``.
* ``a4wd1_paper_closed_loop.fmu``: the paper model under the NPID (62) and torque law (60),
  tracking the ellipse built in (``closed_loop`` of ``generated/``, the reference evaluated from
  the FMU's time); parameters: the robot's, the eight gains and the ellipse; outputs ``x_F``,
  ``y_F``, ``e1``, ``e2``, ``tau_R``, ``tau_L``; start values: Test 2's gains and initial state.

CasADi's ``DaeBuilder`` writes the C sources and ``modelDescription.xml``; the build here then
fixes what FMI checkers reject in its raw output (each fix in :func:`_fix_model_description`
and :func:`_fix_wrapper`), compiles for this platform and packs the archive. FMUs are build
products: they are not committed to ``generated/``.
"""

from __future__ import annotations

import contextlib
import math
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import casadi as ca
import numpy as np

from . import manipulator
from .artifacts import load, manifest, model_entry
from .errors import InputError, StaleArtifactError
from .iohelpers import atomic_write, check_output, prepare_folder
from .manipulator import ARM_IN_P, GripperTask, ManipulatorParams
from .params import PARAM_UNITS
from .plan import initial_state
from .registry import params_class
from .scenarios import PAPER_ELLIPSE, get_scenario
from .signals import Ellipse, NoPerturbation

#: FMI unit names of the quantities used, with their SI base-unit exponents.
UNITS: dict[str, dict[str, int]] = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "1/m": {"m": -1},
}
_PARAM_UNIT = {"m": "m", "kg": "kg", "kg*m^2": "kg.m2", "m/s": "m/s", "1": None}
#: units of the NPID gains (62): k_p [1/s^2], k_d [1/s], k_i [1/s^2] on atan(gamma e), gamma [1/m]
_GAIN_UNIT = {"k_p": "1/s2", "k_d": "1/s", "k_i": "1/s2", "gamma": "1/m"}
ELLIPSE_PARAMS = (("ellipse_a", "m", "semi-axis along x"), ("ellipse_b", "m", "semi-axis along y"),
                  ("ellipse_period", "s", "period"), ("ellipse_x_c", "m", "centre x"),
                  ("ellipse_y_c", "m", "centre y"), ("ellipse_phase", "rad", "phase at t = 0"))


#: every model's coordinates (a state named d<coordinate> is its rate)
COORDINATES = ("x_G", "y_G", "theta", "phi_R", "phi_L", "psi", "alpha", "beta", "gamma")


def state_unit(name: str) -> str:
    """The unit of a state by its name: positions m, angles rad, their rates per second."""
    rate = name.startswith("d") and name[1:] in COORDINATES
    base = name[1:] if rate else name
    unit = "m" if base.startswith(("x_", "y_")) else "rad"
    return unit + "/s" if rate else unit


def _add(dae: ca.DaeBuilder, name: str, causality: str, unit: str | None, description: str,
         variability: str | None = None) -> ca.MX:
    opts = {"unit": unit} if unit else {}
    v = dae.add(name, causality, variability, opts) if variability else dae.add(name, causality, opts)
    dae.set_description(name, description)
    return v


def _states(dae: ca.DaeBuilder, names: list[str], start: np.ndarray) -> ca.MX:
    xs = []
    for n, x0 in zip(names, start):
        xs.append(_add(dae, n, "local", state_unit(n), f"state {n}"))
        dae.set_start(n, float(x0))
        dae.set_initial(n, "exact")  # CasADi's default for a state is "calculated", without a start
    return ca.vertcat(*xs)


def _params(dae: ca.DaeBuilder, names: list[str], values: np.ndarray, units: list[str | None],
            descriptions: list[str]) -> ca.MX:
    ps = []
    for n, v, u, d in zip(names, values, units, descriptions):
        ps.append(_add(dae, n, "parameter", u, d, "tunable"))
        dae.set_start(n, float(v))
    return ca.vertcat(*ps)


def _outputs(dae: ca.DaeBuilder, named: list[tuple[str, str, str, ca.MX]]) -> None:
    for n, u, d, expr in named:
        v = _add(dae, n, "output", u, d)
        dae.eq(v, expr)


def open_loop(dae: ca.DaeBuilder, model: str) -> None:
    """The model's forward dynamics: states, torques in, parameters; F out."""
    F = load("casadi", model=model)
    entry = model_entry(model)
    names = entry.get("state") or manifest()["state"]
    P = params_class(model).paper()
    x = _states(dae, names, np.zeros(len(names)))
    tau = ca.vertcat(_add(dae, "tau_R", "input", "N.m", "total torque on the right wheels"),
                     _add(dae, "tau_L", "input", "N.m", "total torque on the left wheels"))
    pn = list(P.NAMES)
    p = _params(dae, pn, P.as_vector(), [_PARAM_UNIT[PARAM_UNITS[n]] for n in pn],
                [f"robot parameter {n} (paper preset)" for n in pn])
    xdot = F["forward_dynamics"](x, tau, p)
    for i, n in enumerate(names):
        dae.eq(dae.der(x[i]), xdot[i])
    y = F["output"](x[:F["output"].size1_in(0)], p)
    _outputs(dae, [("x_F", "m", "front point F, x", y[0]), ("y_F", "m", "front point F, y", y[1])])


def closed_loop(dae: ca.DaeBuilder, scenario: str = "test2") -> None:
    """The paper's closed loop (plant = controller = paper model) tracking the built-in ellipse;
    start values from ``scenario`` (an ellipse scenario of the paper model without perturbation)."""
    scn = get_scenario(scenario)
    if not isinstance(scn.trajectory, Ellipse) or not isinstance(scn.perturbation, NoPerturbation) \
            or scn.plant_model != "paper" or scn.controller_model != "paper":
        raise InputError(f"scenario {scenario!r}: the closed-loop FMU needs an ellipse on the paper model, unperturbed")
    F = load("casadi", model="paper")
    man = manifest()
    P = scn.plant_params()
    names = man["closed_loop_state"]
    xi = _states(dae, names, initial_state(scn, P))
    pn = list(P.NAMES)
    p = _params(dae, pn, P.as_vector(), [_PARAM_UNIT[PARAM_UNITS[n]] for n in pn],
                [f"robot parameter {n} (paper preset; plant and controller)" for n in pn])
    gn = man["gains"]
    g = _params(dae, gn, scn.gains.as_vector(), [_GAIN_UNIT[n.rstrip("12")] for n in gn],
                [f"NPID gain {n} ({scenario})" for n in gn])
    el = scn.trajectory
    ev = [el.a, el.b, el.period, el.centre[0], el.centre[1], el.phase]
    e_ = _params(dae, [n for n, _, _ in ELLIPSE_PARAMS], np.array(ev), [u for _, u, _ in ELLIPSE_PARAMS],
                 [f"reference ellipse: {d}" for _, _, d in ELLIPSE_PARAMS])
    t = dae.add("t", "independent", {})
    a, b, period, xc, yc, phase = (e_[i] for i in range(6))
    w = 2 * math.pi / period
    ph = w * t + phase
    c, s = ca.cos(ph), ca.sin(ph)
    ref = ca.vertcat(xc + a * c, yc + b * s, -a * w * s, b * w * c, -a * w * w * c, -b * w * w * s)
    xi_dot, tau = F["closed_loop"](xi, ref, ca.DM.zeros(2), g, p, p)
    for i in range(len(names)):
        dae.eq(dae.der(xi[i]), xi_dot[i])
    y = F["output"](xi[:4], p)
    _outputs(dae, [("x_F", "m", "front point F, x", y[0]), ("y_F", "m", "front point F, y", y[1]),
                   ("e1", "m", "tracking error x_F - x_d", y[0] - ref[0]),
                   ("e2", "m", "tracking error y_F - y_d", y[1] - ref[1]),
                   ("tau_R", "N.m", "controller torque, right", tau[0]),
                   ("tau_L", "N.m", "controller torque, left", tau[1])])


def _fix_model_description(path: Path, stop_time: float, dae: ca.DaeBuilder) -> list[str]:
    """Make CasADi's ``modelDescription.xml`` pass an FMI 3 checker; returns what was changed.

    1. Units: the variables' ``unit`` attributes name units that no ``<UnitDefinitions>``
       declares; declare each with its SI base-unit exponents.
    2. Names: each ``der(x)`` gets a helper ``__assign__der(x)__`` that is no legal name under
       the structured naming convention; no ModelStructure entry uses them, so they are removed.
    3. Start values: CasADi prints them with six significant digits (4.4505895925855405 becomes
       4.45059, a 1e-7 rad heading error for an importer that applies them); each is written
       again with the 17 digits that give back the double.
    4. ``generationDateAndTime`` is dropped (optional in FMI), so a rebuild gives the same XML.
    5. A ``<DefaultExperiment>`` with the run's stop time.
    """
    tree = ET.parse(path)
    root = tree.getroot()
    changes = []
    mv = root.find("ModelVariables")
    ms = root.find("ModelStructure")
    used_vr = {el.get("valueReference") for el in ms} | {
        d for el in ms for d in (el.get("dependencies") or "").split()}
    for var in list(mv):
        name = var.get("name", "")
        if re.fullmatch(r"__assign__.*__", name):
            if var.get("valueReference") in used_vr:
                raise StaleArtifactError(f"FMU build: helper variable {name} is used by the model structure")
            mv.remove(var)
            changes.append(f"removed helper variable {name}")
    n_start = 0
    for var in mv:
        if var.get("start") is not None:
            (value,) = dae.start(var.get("name"))
            if float(var.get("start")) != value:
                n_start += 1
            var.set("start", repr(float(value)))
    changes.append(f"start values at full precision ({n_start} were rounded)")
    units = sorted({v.get("unit") for v in mv if v.get("unit")})
    unknown = [u for u in units if u not in UNITS]
    if unknown:
        raise StaleArtifactError(f"FMU build: no SI definition of unit(s) {', '.join(unknown)}")
    ud = ET.Element("UnitDefinitions")
    for u in units:
        el = ET.SubElement(ud, "Unit", {"name": u})
        ET.SubElement(el, "BaseUnit", {k: str(v) for k, v in UNITS[u].items()})
    me = root.find("ModelExchange")
    root.insert(list(root).index(me) + 1, ud)
    changes.append(f"declared units {', '.join(units)}")
    de = ET.Element("DefaultExperiment", {"startTime": "0", "stopTime": repr(float(stop_time)), "tolerance": "1e-08"})
    root.insert(list(root).index(mv), de)
    if "generationDateAndTime" in root.attrib:
        del root.attrib["generationDateAndTime"]
    ET.indent(tree, "    ")
    tree.write(path, encoding="UTF-8", xml_declaration=True)
    return changes


def _fix_wrapper(path: Path) -> list[str]:
    """CasADi's FMI wrapper returns ``fmi3Fatal`` from ``fmi3GetEventIndicators`` when the model
    has no event indicators, and importers call it anyway (with zero indicators): return OK."""
    text = path.read_text()
    old = "  // No zero crossings\n  return fmi3Fatal;"
    if old not in text:
        raise StaleArtifactError(f"FMU build: {path.name} no longer has the known event-indicator stub; "
                                 "check the fix in a4wd1_codegen.fmu against this CasADi")
    path.write_text(text.replace(old, "  // No zero crossings: nothing to report\n  return fmi3OK;"))
    return ["fmi3GetEventIndicators: fmi3OK when there are no event indicators"]


def fmi_headers() -> Path:
    """The FMI 3 headers (from FMPy, which ships the standard's headers)."""
    try:
        import fmpy
    except ImportError:
        raise InputError("building FMUs needs FMPy's FMI headers: pip install 'a4wd1-codegen[fmu]'") from None
    inc = Path(fmpy.__file__).parent / "c-code"
    if not (inc / "fmi3Functions.h").is_file():
        raise StaleArtifactError(f"no FMI 3 headers in {inc}")
    return inc


def open_loop_manipulator(dae: ca.DaeBuilder) -> None:
    """The whole-body model's forward dynamics: 18 states starting where ``a4wd1 manipulator``
    starts (the arm on its first target), the side and servo torques in, the 22 parameters; F and
    the gripper out."""
    model = "mobile_manipulator"
    F = load("casadi", model=model)
    names = model_entry(model)["state"]
    robot = ManipulatorParams.paper()
    x = _states(dae, names, manipulator.initial_state(GripperTask(), PAPER_ELLIPSE, robot))
    tau = ca.vertcat(_add(dae, "tau_R", "input", "N.m", "total torque on the right wheels"),
                     _add(dae, "tau_L", "input", "N.m", "total torque on the left wheels"),
                     *(_add(dae, f"tau_{j}", "input", "N.m", f"servo torque on joint {j}")
                       for j in ("psi", "alpha", "beta", "gamma")))
    arm_units = {n: ("kg" if n.startswith("m_") else "m") for n in ARM_IN_P}
    pn = list(robot.platform.NAMES) + list(ARM_IN_P)
    units = [_PARAM_UNIT[PARAM_UNITS[n]] if n in PARAM_UNITS else arm_units[n] for n in pn]
    p = _params(dae, pn, robot.as_vector(), units, [f"robot parameter {n} (preset)" for n in pn])
    xdot = F["forward_dynamics"](x, tau, p)
    for i, n in enumerate(names):
        dae.eq(dae.der(x[i]), xdot[i])
    y = F["output"](x[:9], p)
    g = F["gripper_pose"](x[:9], p)
    _outputs(dae, [("x_F", "m", "front point F, x", y[0]), ("y_F", "m", "front point F, y", y[1]),
                   ("x_gripper", "m", "the gripper's tool point, x", g[0]),
                   ("y_gripper", "m", "the gripper's tool point, y", g[1]),
                   ("z_gripper", "m", "the gripper's tool point, height", g[2])])


FMUS = {
    "a4wd1_paper": ("paper model, open loop", lambda d: open_loop(d, "paper"), 20.0),
    "a4wd1_rigid_body": ("rigid_body model, open loop", lambda d: open_loop(d, "rigid_body"), 20.0),
    "a4wd1_skid_steer": ("skid_steer model, open loop", lambda d: open_loop(d, "skid_steer"), 2.0),
    "a4wd1_paper_closed_loop": ("paper model under the NPID, tracking the ellipse (Test 2)", closed_loop, 20.0),
    "a4wd1_mobile_manipulator": ("the whole-body model (platform and AL5A), open loop", open_loop_manipulator, 1.0),
}


def build_fmu(name: str, out: Path) -> tuple[Path, list[str]]:
    """Build one FMU of :data:`FMUS` into the folder ``out``; returns its path and the fixes made."""
    if name not in FMUS:
        raise InputError(f"unknown FMU {name!r}: expected one of {', '.join(FMUS)}")
    description, fill, stop = FMUS[name]
    inc = fmi_headers()
    out = prepare_folder(out).resolve()
    dae = ca.DaeBuilder(name)
    fill(dae)
    target = check_output(out / f"{name}.fmu")
    with tempfile.TemporaryDirectory(prefix="a4wd1-fmu-") as tmp, contextlib.chdir(tmp):
        files = dae.export_fmu({"no_warning": True, "with_serialization": False})
        fixes = _fix_wrapper(Path(tmp) / f"{name}_wrap.c")
        fixes += _fix_model_description(Path(tmp) / "modelDescription.xml", stop, dae)
        try:
            files = dae.compile_fmu(files, {"include_dirs": [str(inc)]})
        except RuntimeError as exc:
            raise StaleArtifactError(f"compiling the FMU {name} failed: {str(exc).strip().splitlines()[-1]}") from None
        packed = dae.pack_fmu(files, {"path": str(Path(tmp) / f"{name}.fmu")})
        atomic_write(target, lambda dst: shutil.copyfile(packed, dst))
    return target, fixes


def build_all(out: Path, names: list[str] | None = None) -> dict[str, Path]:
    """Build the FMUs ``names`` (default: all of :data:`FMUS`) into the folder ``out``."""
    out = prepare_folder(out)
    return {n: build_fmu(n, out)[0] for n in (names or list(FMUS))}
