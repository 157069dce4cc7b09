"""One resolved run: everything a closed-loop simulation needs, worked out once.

:func:`plan_run` turns what a user gives (a scenario, model overrides, parameter objects or
TOML files, a floor's ``mu``, the backend, the method, the duration and step) into a
:class:`RunPlan`: the scenario as it will run, the plant's and the controller's parameters, the
generated functions, the initial state and the time grid, with every check made on the way
(each range in :mod:`a4wd1_codegen.checks`, each step against the plant's stability limit, the
memory the run needs). :func:`a4wd1_codegen.simulate` runs a plan; the command line, the Monte
Carlo and the studies build theirs here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .artifacts import Functions, load
from .checks import friction, positive
from .engine import (
    XI_BYTES_PER_STEP,
    check_budget,
    check_rk4_step,
    default_step,
    fastest_rate,
    time_grid,
)
from .errors import InputError
from .native import evaluate
from .params import Params, load_params
from .registry import controller_params_class, params_class
from .scenarios import Scenario, get_scenario

METHODS = ("rk4", "cvodes")


#: |det Phi| below this (m^2/rad^2) is treated as singular
DET_PHI_MIN = 1e-9


#: default bound on |tau| (N m) beyond which a run is declared a runaway
TAU_LIMIT = 1e3


def runs_own_controller(scn: Scenario) -> bool:
    """The plant runs its own model's controller (the skid-steer one, whose state starts from
    ``control_init``), not the NPID and torque law of a no-slip model."""
    return (scn.plant_model == scn.controller_model
            and controller_params_class(scn.controller_model) is not params_class(scn.controller_model))


def start_pose(scn: Scenario | str, plant: Params) -> tuple[float, float, float]:
    """``(x_G, y_G, theta)`` where the scenario starts the robot: F on the path's start (plus the
    scenario's offset), heading along the path. What a plant the project does not own (MuJoCo, a
    real robot) is reset to, so that its run is the scenario's."""
    scn = get_scenario(scn)
    y, yd, _ = scn.trajectory(np.array([0.0]))
    th = math.atan2(yd[0, 1], yd[0, 0]) + scn.heading_offset if np.any(yd[0]) else scn.heading_offset
    F = y[0] + np.asarray(scn.start_offset, dtype=float)
    return float(F[0] - plant.f_G * math.cos(th)), float(F[1] - plant.f_G * math.sin(th)), float(th)


def initial_state(scn: Scenario, plant: Params) -> np.ndarray:
    """xi0 = [x_G, y_G, phi_R, phi_L, 0, 0, 0, 0]: F at y_d(0) + offset, heading along the path, at rest.

    On the skid-steer plant, xi0 = [x_G, y_G, theta, 0, 0, 0 (5 rates), 0, 0]."""
    x_G, y_G, th = start_pose(scn, plant)
    G = (x_G, y_G)
    if not plant.CONSTRAINED:
        return np.concatenate([[G[0], G[1], th], np.zeros(9)])
    half = th / (2 * plant.c)  # theta = c (phi_R - phi_L)
    return np.array([G[0], G[1], half, -half, 0.0, 0.0, 0.0, 0.0])


def closed_loop_start(F: Functions, scn: Scenario, plant: Params, pc: np.ndarray, x0: np.ndarray | None = None,
                      own_controller: bool = False) -> np.ndarray:
    """xi0: the plant's state (given, else :func:`initial_state`) and the controller's. A plant's
    own skid-steer controller starts from ``control_init`` at that state; the NPID integral of
    the no-slip controllers at zero."""
    xi = initial_state(scn, plant) if x0 is None else x0
    if not own_controller:
        return xi
    x = xi[:plant.n_state]
    s0 = np.asarray(load("casadi", model=plant.MODEL)["control_init"](x, pc)).reshape(-1)
    return np.concatenate([x, s0])


def _check_state(xi0: Any, n: int = 6) -> np.ndarray:
    try:
        arr = np.asarray(xi0, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"initial state {xi0!r}: must be an array of {n} or {n + 2} real numbers") from None
    if arr.shape not in ((n + 2,), (n,)):
        raise InputError(f"initial state has shape {arr.shape}: expected ({n},) [x] or ({n + 2},) [x; z]")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"initial state {arr.tolist()} is not finite")
    return np.concatenate([arr, np.zeros(2)]) if arr.size == n else arr


def with_mu(plant: Params, mu: Any) -> Params:
    """``plant`` on a floor of friction coefficient ``mu`` (a plant with friction only)."""
    mu = friction(mu)
    if "mu" not in plant.NAMES:
        raise InputError(f"mu = {mu:g}: the {plant.MODEL} plant has no friction; use the skid_steer plant")
    return plant.replace(mu=mu)


def override_models(scn: Scenario, plant_model: str | None = None, controller_model: str | None = None) -> Scenario:
    """The scenario with the plant's and the controller's model replaced where named, and
    nothing else changed. A scenario's own parameters for a model that an override replaces
    cannot be kept: that combination is refused rather than silently dropped."""
    for label, new, old, own in (("plant_model", plant_model, scn.plant_model, scn.plant),
                                 ("controller_model", controller_model, scn.controller_model, scn.controller)):
        if new is None or new == old:
            continue
        params_class(new)  # an unknown model is refused here
        if own is not None:
            raise InputError(f"{label} = {new}: scenario {scn.name!r} has its own {old} parameters, which the "
                             f"{new} model cannot take; give parameters for the {new} model "
                             "with a scenario without its own parameters")
    return scn.with_(plant_model=plant_model or scn.plant_model,
                     controller_model=controller_model or scn.controller_model)


@dataclass(frozen=True)
class RunPlan:
    """A closed-loop run, resolved and checked (:func:`plan_run`); :func:`a4wd1_codegen.simulate`
    runs it.

    Attributes
    ----------
    scenario : Scenario
        The scenario as it runs (model overrides applied).
    plant, controller : Params
        The plant's parameters and the controller's (its model of the plant, and for the
        skid-steer controller its limits).
    method, backend : str
    duration, dt : float
        The simulated time and the step [s]: ``n_steps`` steps of exactly ``dt`` end at ``duration``.
    n_steps : int
    functions : Functions
        The plant model's generated functions on ``backend``.
    suffix : str
        ``""``, or ``"_ctrl_<model>"`` when the controller was designed on another model.
    own_controller : bool
        The plant runs its own model's controller (the skid-steer one), not the NPID.
    xi0 : numpy.ndarray
        The closed loop's initial state: the plant's and the controller's.
    tau_limit : float
        A run whose |tau| exceeds this [N m] stops as a runaway.
    """

    scenario: Scenario
    plant: Params
    controller: Any
    method: str
    backend: str
    duration: float
    dt: float
    n_steps: int
    functions: Functions
    suffix: str
    own_controller: bool
    xi0: np.ndarray
    tau_limit: float

    @property
    def t(self) -> np.ndarray:
        """The sample times [s], ``n_steps + 1`` of them."""
        return np.arange(self.n_steps + 1) * self.dt

    def describe(self) -> str:
        """One line: what runs, on what, for how long."""
        ctrl = self.scenario.controller_model + ("" if self.own_controller else " NPID")
        return (f"{self.scenario.name}: the {self.plant.MODEL} plant under the {ctrl} controller, "
                f"{self.duration:g} s in {self.n_steps} steps of {self.dt:g} s ({self.method}, {self.backend})")


def plan_run(
    scenario: str | Scenario = "test3",
    *,
    duration: Any = None,
    dt: Any = None,
    method: str = "rk4",
    backend: str = "c",
    params: Params | None = None,
    controller_params: Any = None,
    params_file: str | Path | None = None,
    controller_params_file: str | Path | None = None,
    plant_model: str | None = None,
    controller_model: str | None = None,
    mu: Any = None,
    x0: Any = None,
    tau_limit: Any = TAU_LIMIT,
    functions: Functions | None = None,
) -> RunPlan:
    """Resolve and check a closed-loop run (see :func:`a4wd1_codegen.simulate` for the arguments).

    ``params_file`` / ``controller_params_file``: TOML files whose ``[robot]`` table overrides the
    scenario's parameters (or ``params`` / ``controller_params`` when given); ``mu``: the floor's
    friction coefficient, set on the plant after them; ``plant_model`` / ``controller_model``:
    the scenario with those models instead."""
    scn = override_models(get_scenario(scenario), plant_model, controller_model)
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}: expected one of {', '.join(METHODS)}")
    T = positive(scn.duration if duration is None else duration, "duration")
    tau_limit = positive(tau_limit, "tau_limit", unit="N m")
    if params is not None and not isinstance(params, Params):
        raise InputError(f"params = {params!r}: expected a Params object (e.g. params_class('{scn.plant_model}').paper())")
    plant = params
    if params_file is not None:
        plant = load_params(params_file, plant if plant is not None else scn.plant_params())
    if mu is not None:
        plant = with_mu(plant if plant is not None else scn.plant_params(), mu)
    given_plant = plant is not None
    plant = plant if plant is not None else scn.plant_params()
    h = default_step(scn, plant) if dt is None else positive(dt, "dt")
    if h > T:
        raise InputError(f"dt = {h:g} s is longer than the duration {T:g} s")
    if method == "rk4":
        check_rk4_step(h, fastest_rate(plant), f"the {plant.MODEL} plant", default_step(scn, plant))
    same = scn.plant_model == scn.controller_model
    own = runs_own_controller(scn)
    ctrl = controller_params
    if ctrl is None:
        ctrl = plant if given_plant and scn.controller is None and same and not own else scn.controller_params()
    if controller_params_file is not None:  # over the given controller, else the scenario's
        ctrl = load_params(controller_params_file,
                           controller_params if controller_params is not None else scn.controller_params())
    if not params_class(scn.controller_model).CONSTRAINED and not same:
        raise InputError(f"controller model {scn.controller_model!r} runs on its own plant model only "
                         f"(the plant here is {scn.plant_model!r})")
    for label, p_, want, model in (("params", plant, params_class(scn.plant_model), scn.plant_model),
                                   ("controller_params", ctrl, controller_params_class(scn.controller_model),
                                    scn.controller_model)):
        if type(p_) is not want:
            raise InputError(f"{label} = {p_!r}: expected a {want.__name__} (the {model} model)")
    F = functions or load(backend, model=scn.plant_model)
    suffix = "" if same else f"_ctrl_{scn.controller_model}"
    pc = ctrl.as_vector()
    xi0 = closed_loop_start(F, scn, plant, pc, None if x0 is None else _check_state(x0, plant.n_state),
                            own_controller=own)
    if not own:
        Fc = F if same else load(F.backend, model=scn.controller_model)
        # det Phi = -r^2 f_G / L does not depend on the state
        det = float(np.linalg.det(evaluate(Fc, "decoupling_matrix", np.zeros(4), pc)[0].reshape(2, 2)))
        if abs(det) < DET_PHI_MIN:
            raise InputError(f"decoupling matrix nearly singular: |det Phi| = {abs(det):.3g} < {DET_PHI_MIN} "
                             f"(f_G = {ctrl.f_G} m)")
    n_steps, h = time_grid(T, h)
    check_budget(n_steps, XI_BYTES_PER_STEP, f"duration / dt = {T:g} / {h:g} s")
    return RunPlan(scenario=scn, plant=plant, controller=ctrl, method=method, backend=F.backend,
                   duration=T, dt=h, n_steps=n_steps,
                   functions=F, suffix=suffix, own_controller=own, xi0=xi0, tau_limit=tau_limit)
