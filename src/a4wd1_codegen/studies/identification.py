"""Excitation and identification on robots the fit does not know.

>>> plan = design_plan(60.0)                                         # a voltage program (t, V_R, V_L)
>>> log = run_plan("mujoco", draw_robot(seed=1), plan)               # what the robot's sensors read
>>> est = identify(log, params=measured(robot), free=...)            # the fit

**Programs.** A plan is a voltage program at the board's rate: ``V_R, V_L`` held over each sample.

* :func:`naive_plan`: straight runs and spins, forward, back, left, right, each for
  ``block`` seconds at ``volts``, over and over: what one tries first.
* :func:`design_plan`: a D-optimal choice among programs of two families, multisines (five sines
  of random frequency and phase in the forward and in the turning voltage, at random levels) and
  block programs (pairs of a move, a straight run, a spin or an arc at 3-8 V, and its reverse:
  the naive program is one of them). Each candidate is run on the nominal model and scored by
  the log-determinant of the free parameters' Fisher information (relative units;
  :func:`~a4wd1_codegen.identify.identify` with ``at_truth=True``), among those whose path stays
  inside the floor area. The best is refined by a local random search and kept.

**The study** (:func:`identification_study`): robots drawn with seeded true parameters (the floor's
friction, the masses and inertias, the mass centre's offset before or behind G, the motors'
constants); each logs one run of a plan on MuJoCo with the "encoders+gyro+pose30" sensors; the
fit starts from the presets for the free parameters and is given what a user measures with a
scale and a ruler (the masses and the geometry), each off by a seeded draw of its
:data:`MEASUREMENT_STD` and given with that spread (``identify(measured_std=...)``). It reports each estimate's error, whether its
95 % interval holds the truth (with the model's own error measured on other MuJoCo robots,
``identify(model_std="mujoco")``, and without it), and the tracking on Test 2 with the
identified, the true and the preset parameters.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..bristle import BristleParams, BristleRobot
from ..checks import in_range, name_values, positive
from ..drake_plant import DrakeRobot
from ..drive import DriveParams
from ..errors import InputError
from ..identify import ADDITIVE, CHANNELS, DEFAULT_FREE, Identification, identify, mujoco_model_std_holds
from ..iohelpers import ReportFolder, atomic_write_text, show
from ..logs import RobotLog, from_samples, read_log
from ..mujoco_plant import ModelRobot, MujocoRobot
from ..params import SkidSteerParams, load_params
from ..plots import new_figure, save_figure
from ..sensors import SensorSpec
from .robot import Robot, run_stack

#: the board's sample period of a plan [s]
DT = 0.01
#: the floor area a plan must stay in by default [m] (a square, the start at its centre)
AREA = (2.0, 2.0)
#: how close to the area's edge the nominal path may come [m]
MARGIN = 0.15
#: the true parameters' spread in the study: masses and inertias, motors, mass centre [m], floors
MASS_SPREAD, MOTOR_SPREAD, D_RANGE, MU_RANGE = 0.3, 0.15, (-0.03, 0.03), (0.3, 1.0)
#: the inertial parameters a study robot scales (the yaw inertia about its own mass centre)
INERTIAL = ("m_c", "m_w", "m_m", "I_w", "I_wz")
#: free parameters the MuJoCo robot has no counterpart of, so no error of (the slip speed at
#: which the model's friction saturates: MuJoCo's soft contact sets its own creep)
NOT_IN_MUJOCO = ("v_s",)
#: a block program's voltage levels (the forward and the turning voltage's sum) [V]: above 8 V
#: the spins on a high-friction floor slip so hard that the fit from the presets ended in
#: another minimum on a MuJoCo robot (mu 0.95: mu -24 %, R +54 %, d at the edge of its range)
BLOCK_VOLTS = (3.0, 8.0)
#: the length of a block program's blocks [s]
BLOCK_LENGTH = (0.4, 2.0)
#: one standard deviation of each given parameter as a user measures it: the lengths with a
#: ruler and calipers (the track between the tyres' wide contact patches the least well), the
#: masses with a kitchen scale, the mass centre's height by balancing, the wheels' inertias from
#: their shape (relative) [m, kg, -]
MEASUREMENT_STD = {"r": 5e-4, "L": 3e-3, "a": 2e-3, "f_G": 2e-3, "m_c": 5e-3, "m_w": 3e-3, "m_m": 5e-3,
                   "I_w": 0.1, "I_wz": 0.1, "h_c": 5e-3}
#: what the fit is given, measured: everything but the free parameters, at the robot's values
SENSORS = "encoders+gyro+pose30"


@dataclass
class Plan:
    """A voltage program: ``V`` (N, 2) held from ``t[k]`` for ``dt``; ``name`` says how it was made."""

    t: np.ndarray
    V: np.ndarray
    name: str
    score: float = float("nan")
    meta: dict[str, Any] = field(default_factory=dict)

    def csv(self) -> str:
        """The plan as CSV: ``t, V_R, V_L`` (the log schema's command columns)."""
        rows = ["t,V_R,V_L"] + [f"{t!r},{a!r},{b!r}" for t, (a, b) in zip(self.t.tolist(), self.V.tolist())]
        return "\n".join(rows) + "\n"


def _grid(duration: float) -> np.ndarray:
    duration = positive(duration, "duration")
    return np.arange(int(round(duration / DT))) * DT


def naive_plan(duration: float = 60.0, volts: float = 6.0, block: float = 1.5) -> Plan:
    """Straight runs and spins: forward, back, spin left, spin right, each ``block`` s at ``volts``."""
    t = _grid(duration)
    volts = in_range(volts, "volts", 0.0, 24.0, unit="V")
    block = in_range(block, "block", DT, 60.0, unit="s")
    moves = np.array([[1, 1], [-1, -1], [1, -1], [-1, 1]], dtype=float) * volts
    V = moves[(t // block).astype(int) % 4]
    return Plan(t, V, "naive: straight runs and spins")


def multisine_plan(duration: float, seed: int, v_bat: float = 12.0) -> Plan:
    """One candidate: forward and turning voltages, each the sum of five sines (0.1 to 2 Hz, random
    phases), scaled to random peaks whose sum is at most ``v_bat``."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 1711]))
    share = rng.uniform(0.25, 0.75)
    peak = v_bat * rng.uniform(0.6, 1.0)
    w, ph = [], []
    for _ in range(2):
        w.append(2.0 * math.pi * rng.uniform(0.1, 2.0, 5))
        ph.append(rng.uniform(0.0, 2.0 * math.pi, 5))
    plan = _multisine(duration, share, peak, np.array(w), np.array(ph), v_bat)
    plan.name = f"multisine (seed {seed})"
    plan.meta["seed"] = int(seed)
    return plan


def _multisine(duration: float, share: float, peak: float, w: np.ndarray, ph: np.ndarray, v_bat: float) -> Plan:
    """The program of a multisine's components: the forward channel's share of the ``peak``
    voltage, and each channel's five angular frequencies ``w`` and phases ``ph`` (2 x 5)."""
    t = _grid(duration)
    out = []
    for amp, wc, pc in zip((share * peak, (1.0 - share) * peak), w, ph):
        sig = np.sin(np.outer(t, wc) + pc).sum(axis=1)
        out.append(amp * sig / np.abs(sig).max())
    fwd, turn = out
    V = np.clip(np.column_stack([fwd + turn, fwd - turn]), -v_bat, v_bat)
    return Plan(t, V, "multisine", meta={"share": share, "peak": peak, "w": w.copy(), "ph": ph.copy()})


def block_plan(duration: float, seed: int, v_bat: float = 12.0, speed_per_volt: float | None = None,
               travel: float = 0.5) -> Plan:
    """One candidate of the other family: pairs of blocks, each a straight run, a spin or an arc
    at a random voltage (:data:`BLOCK_VOLTS`, at most ``v_bat``) for a random time (:data:`BLOCK_LENGTH`), then the
    same move reversed for as long, so the path comes back near its start (the naive program's
    forward and back, left and right spins are such pairs). A block that drives goes at most
    about ``travel`` metres at ``speed_per_volt`` (m/s per volt of the forward voltage; default
    the presets' no-load speed, r / (k_e n)). The naive program is one of this family."""
    if speed_per_volt is None:
        dp = DriveParams.a4wd1()
        speed_per_volt = SkidSteerParams.paper().r / (dp.k_e * dp.n)
    speed_per_volt = positive(speed_per_volt, "speed_per_volt", unit="m/s/V")
    travel = positive(travel, "travel", unit="m")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 3137]))
    rows: list[tuple[float, float, float]] = []
    while sum(r[0] for r in rows) < duration:
        rows += _block_pair(rng, v_bat, speed_per_volt, travel)
    plan = _blocks(duration, np.array(rows), v_bat, speed_per_volt, travel)
    plan.name = f"blocks (seed {seed})"
    plan.meta["seed"] = int(seed)
    return plan


def _block_pair(rng: np.random.Generator, v_bat: float, speed_per_volt: float,
                travel: float) -> list[tuple[float, float, float]]:
    """A random move (a straight run, a spin or an arc) and its reverse, as rows of :func:`_blocks`."""
    kind = int(rng.integers(3))  # 0 straight, 1 spin, 2 arc
    level = rng.uniform(BLOCK_VOLTS[0], min(BLOCK_VOLTS[1], v_bat))
    share = (1.0, 0.0, rng.uniform(0.3, 0.8))[kind]
    fwd, turn = rng.choice((-1.0, 1.0)) * share * level, rng.choice((-1.0, 1.0)) * (1.0 - share) * level
    length = _within_travel(rng.uniform(*BLOCK_LENGTH), fwd, speed_per_volt, travel)
    return [(length, fwd, turn), (length, -fwd, -turn)]


def _within_travel(length: float, fwd: float, speed_per_volt: float, travel: float) -> float:
    """A block's length cut so that, driving at ``fwd`` volts, it goes about ``travel`` at most
    (and kept at least the shortest block's)."""
    if not fwd:
        return length
    return max(BLOCK_LENGTH[0], min(length, travel / (speed_per_volt * abs(fwd))))


def _blocks(duration: float, rows: np.ndarray, v_bat: float, speed_per_volt: float, travel: float) -> Plan:
    """The program of blocks ``rows`` (length [s], forward voltage, turning voltage); the family's
    constants kept for :func:`_perturbed`."""
    t = _grid(duration)
    ends = np.cumsum(rows[:, 0])
    k = np.minimum(np.searchsorted(ends, t, side="right"), len(rows) - 1)
    fwd, turn = rows[k, 1], rows[k, 2]
    V = np.clip(np.column_stack([fwd + turn, fwd - turn]), -v_bat, v_bat)
    return Plan(t, V, "blocks", meta={"family": "blocks", "rows": rows.copy(), "speed_per_volt": speed_per_volt,
                                      "travel": travel})


def _perturbed(plan: Plan, rng: np.random.Generator, duration: float, v_bat: float) -> Plan:
    """A neighbour: of a multisine, its share and peak nudged and one sine of each channel
    redrawn; of a block program, one pair of blocks (a move and its reverse) redrawn (one time in
    three) or its length and voltage nudged (within their ranges)."""
    m = plan.meta
    if m.get("family") == "blocks":
        rows = m["rows"].copy()
        pair = 2 * int(rng.integers(len(rows) // 2))  # a block and its reverse, together
        if rng.random() < 1.0 / 3.0:
            rows[pair:pair + 2] = _block_pair(rng, v_bat, m["speed_per_volt"], m["travel"])
            return _blocks(duration, rows, v_bat, m["speed_per_volt"], m["travel"])
        length = float(np.clip(rows[pair, 0] * math.exp(rng.normal(0.0, 0.2)), *BLOCK_LENGTH))
        level = float(abs(rows[pair, 1]) + abs(rows[pair, 2]))
        scale = float(np.clip(level * math.exp(rng.normal(0.0, 0.15)), BLOCK_VOLTS[0],
                              min(BLOCK_VOLTS[1], v_bat))) / max(level, 1e-12)
        rows[pair:pair + 2, 1:] *= scale
        rows[pair:pair + 2, 0] = _within_travel(length, rows[pair, 1], m["speed_per_volt"], m["travel"])
        return _blocks(duration, rows, v_bat, m["speed_per_volt"], m["travel"])
    share = float(np.clip(m["share"] + rng.normal(0.0, 0.08), 0.2, 0.8))
    peak = float(np.clip(m["peak"] * math.exp(rng.normal(0.0, 0.08)), 0.6 * v_bat, v_bat))
    w, ph = m["w"].copy(), m["ph"].copy()
    for ch in range(2):
        i = int(rng.integers(5))
        w[ch, i] = 2.0 * math.pi * rng.uniform(0.1, 2.0)
        ph[ch, i] = rng.uniform(0.0, 2.0 * math.pi)
    return _multisine(duration, share, peak, w, ph, v_bat)


def run_plan(plant: str, robot: Robot, plan: Plan, sensors: str | SensorSpec = SENSORS,
             pose0: Sequence[float] = (0.0, 0.0, 0.0), bristle: BristleParams | None = None) -> RobotLog:
    """Run ``plan`` open loop on ``plant`` ("mujoco", "drake", "model", or "bristle": the model with
    stiction, its constants ``bristle``) built from ``robot``; the log of its sensors (seeded by
    the robot's seed), with the true states."""
    spec = sensors if isinstance(sensors, SensorSpec) else SensorSpec.preset(sensors)
    if plant == "mujoco":
        bot: Any = MujocoRobot(robot.params, drive=robot.drive)
    elif plant == "drake":
        bot = DrakeRobot(robot.params, drive=robot.drive)
    elif plant == "model":
        bot = ModelRobot(robot.params, drive=robot.drive, backend="c")
    elif plant == "bristle":
        bot = BristleRobot(robot.params, bristle, drive=robot.drive)
    else:
        raise InputError(f"plant = {plant!r}: expected 'mujoco', 'drake', 'model' or 'bristle'")
    bot.reset(tuple(pose0))
    sim = spec.simulator(robot.seed)
    meas, X = [], []
    for k, tk in enumerate(plan.t):
        x = bot.state()
        X.append(x)
        meas.append(sim.measure(float(tk), x))
        bot.step(plan.V[k], DT)
    return from_samples(plan.t, meas, plan.V, truth=np.array(X),
                        meta={"plant": plant, "plan": plan.name})


def score(log: RobotLog, free: Sequence[str], params: SkidSteerParams, drive: DriveParams,
          sensors: SensorSpec) -> tuple[float, Identification]:
    """The D-criterion of a simulated log: log det of the free parameters' Fisher information in
    relative units (the negative log det of their covariance), and the report behind it."""
    rep = identify(log, free=tuple(free), params=params, drive=drive, sensors=sensors, at_truth=True)
    cov = np.array([[rep.correlation[i, j] * _rel_std(rep, a) * _rel_std(rep, b) for j, b in enumerate(rep.free)]
                    for i, a in enumerate(rep.free)])
    sign, logdet = np.linalg.slogdet(cov)
    return (-logdet if sign > 0 else -math.inf), rep


def _rel_std(rep: Identification, name: str) -> float:
    """A free parameter's standard deviation relative to its value (per fitting step for an
    additive one, such as d: per cm)."""
    if name in ADDITIVE:
        return rep.std[name] / ADDITIVE[name]
    return rep.std[name] / abs(rep.estimate[name])


def compare_plans(plans: Sequence[Plan], free: Sequence[str] = DEFAULT_FREE, params: SkidSteerParams | None = None,
                  drive: DriveParams | None = None, sensors: str | SensorSpec = SENSORS) -> list[str]:
    """A table of what each of ``plans`` would give on the nominal robot: the D-criterion and
    each free parameter's 95 % interval at the truth (relative half-width; in cm for d), and
    the yaw inertia's and k_t/R's where they are derived."""
    params = SkidSteerParams.paper() if params is None else params
    drive = DriveParams.a4wd1() if drive is None else drive
    spec = sensors if isinstance(sensors, SensorSpec) else SensorSpec.preset(sensors)
    nominal = Robot(params, drive, 0)
    extra = ("yaw_inertia", "k_t/R")
    lines = ["| plan | log det F | " + " | ".join(f"{n} ±" for n in (*free, *extra)) + " |",
             "|---" * (len(free) + len(extra) + 2) + "|"]
    for plan in plans:
        d_score, rep = score(run_plan("model", nominal, plan, spec), free, params, drive, spec)
        cells = []
        for n in free:
            lo, hi = rep.ci95[n]
            cells.append(f"{50.0 * (hi - lo):.3g} cm" if n in ADDITIVE else f"{50.0 * (hi - lo) / rep.estimate[n]:.3g} %")
        for n in extra:
            if n in rep.derived:
                v, lo, hi = rep.derived[n]
                cells.append(f"{50.0 * (hi - lo) / v:.3g} %")
            else:
                cells.append("")
        lines.append(f"| {plan.name}, {plan.t[-1] + DT:.0f} s | {d_score:.2f} | " + " | ".join(cells) + " |")
    return lines


def inside(log: RobotLog, area: Sequence[float] = AREA, margin: float = MARGIN) -> bool:
    """Whether the log's true path stays ``margin`` inside the ``area`` (centred on the start)."""
    assert log.truth is not None
    half = np.asarray(area, dtype=float) / 2.0 - margin
    return bool(np.all(np.abs(log.truth[:, :2] - log.truth[0, :2]) <= half))


def design_plan(duration: float = 60.0, free: Sequence[str] = DEFAULT_FREE, params: SkidSteerParams | None = None,
                drive: DriveParams | None = None, sensors: str | SensorSpec = SENSORS,
                area: Sequence[float] = AREA, candidates: int = 8, seed: int = 0,
                progress: Any = None, refine: int = 16) -> Plan:
    """The D-optimal program among ``candidates`` programs, multisine (:func:`multisine_plan`) and
    block (:func:`block_plan`) alternately, that keep the nominal robot
    (``params``, ``drive``) inside ``area``, then improved by ``refine`` steps of a local random
    search (a neighbour, :func:`_perturbed`, is kept where it scores higher and stays inside);
    see the module's text."""
    params = SkidSteerParams.paper() if params is None else params
    drive = DriveParams.a4wd1() if drive is None else drive
    spec = sensors if isinstance(sensors, SensorSpec) else SensorSpec.preset(sensors)
    area = tuple(in_range(a, "area", 2 * MARGIN, 1e3, unit="m") for a in area)
    candidates = int(in_range(candidates, "candidates", 1, 1000, unit="", lo_open=False))
    nominal = Robot(params, drive, int(seed))
    best: Plan | None = None
    tried = 0
    for c in range(candidates * 4):  # candidates that leave the area do not count
        if tried >= candidates:
            break
        make = multisine_plan if c % 2 == 0 else block_plan  # the two families, alternately
        plan = make(duration, seed * 100003 + c, drive.V_bat)
        log = run_plan("model", nominal, plan, spec)
        if not inside(log, area):
            continue
        tried += 1
        plan.score, _ = score(log, free, params, drive, spec)
        if progress:
            progress(f"candidate {tried}/{candidates}: log det F = {plan.score:.2f}")
        if best is None or plan.score > best.score:
            best = plan
    if best is None:
        raise InputError(f"area = {area[0]:g} x {area[1]:g} m: no candidate program kept the robot inside it; "
                         "give a larger area")
    refine = int(in_range(refine, "refine", 0, 1000, unit="", lo_open=False))
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 2719]))
    kept = 0
    for k in range(refine):
        plan = _perturbed(best, rng, duration, drive.V_bat)
        log = run_plan("model", nominal, plan, spec)
        if not inside(log, area):
            continue
        plan.score, _ = score(log, free, params, drive, spec)
        if plan.score > best.score:
            best, kept = plan, kept + 1
        if progress:
            progress(f"refinement {k + 1}/{refine}: log det F = {plan.score:.2f} (best {best.score:.2f})")
    family = "block program" if best.meta.get("family") == "blocks" else "multisine"
    best.name = f"D-optimal {family} (best of {tried}, refined in {refine} steps)" if refine else \
        f"D-optimal {family} (best of {tried})"
    best.meta.update({"free": list(free), "area": list(area), "candidates": tried, "refined": kept})
    return best


# --- the study -----------------------------------------------------------------------------------
def draw_truth(seed: int, nominal: SkidSteerParams | None = None, drive: DriveParams | None = None) -> Robot:
    """A robot for the study from ``SeedSequence([seed, 29])``: mu uniform in :data:`MU_RANGE`;
    each of :data:`INERTIAL` scaled by 1 +- :data:`MASS_SPREAD`; d uniform in :data:`D_RANGE`; the
    platform's yaw inertia about its own mass centre scaled by 1 +- MASS_SPREAD, then moved to G
    (``I_c = I_cm + m_c d^2``); R and k_t = k_e scaled by 1 +- :data:`MOTOR_SPREAD`."""
    nominal = SkidSteerParams.paper() if nominal is None else nominal
    drive = DriveParams.a4wd1() if drive is None else drive
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 29]))
    icm0 = nominal.I_c - nominal.m_c * nominal.d**2
    for _ in range(100):
        f = rng.uniform(1 - MASS_SPREAD, 1 + MASS_SPREAD, len(INERTIAL) + 1)
        m = rng.uniform(1 - MOTOR_SPREAD, 1 + MOTOR_SPREAD, 2)
        mu, d = rng.uniform(*MU_RANGE), rng.uniform(*D_RANGE)
        ch = {n: getattr(nominal, n) * k for n, k in zip(INERTIAL, f)}
        ch.update(mu=float(mu), d=float(d), I_c=float(icm0 * f[-1] + ch["m_c"] * d**2))
        try:
            p = nominal.replace(**ch)
            dr = drive.replace(R=drive.R * m[0], k_t=drive.k_t * m[1], k_e=drive.k_e * m[1])
        except InputError:
            continue
        if p.I_w > 2 * p.I_wz:
            continue
        return Robot(p, dr, int(seed))
    raise InputError(f"seed = {seed}: no valid robot in 100 draws")  # pragma: no cover


def measurement_std(params: SkidSteerParams) -> dict[str, float]:
    """How well a user measures the given parameters (:data:`MEASUREMENT_STD`), in SI: the
    wheels' inertias relative to their values."""
    return {n: sd * getattr(params, n) if n in ("I_w", "I_wz") else sd for n, sd in MEASUREMENT_STD.items()}


def measured(robot: Robot, free: Sequence[str], error: bool = False) -> tuple[SkidSteerParams, DriveParams]:
    """What the fit is given: the robot's own values (weighed and measured) except the free
    parameters, which start at the presets. ``error``: each measured value off by a normal
    draw of :func:`measurement_std` (seeded by the robot's seed), as a user's scale and ruler give it."""
    pre, dpre = SkidSteerParams.paper(), DriveParams.a4wd1()
    p = robot.params.replace(**{n: getattr(pre, n) for n in free if n in pre.NAMES})
    if error:
        rng = np.random.default_rng(np.random.SeedSequence([robot.seed, 31]))
        p = p.replace(**{n: getattr(p, n) + rng.normal(0.0, sd) for n, sd in measurement_std(robot.params).items()
                         if n not in free})
    dch = {n: getattr(dpre, n) for n in free if n in dpre.NAMES}
    if "k_t" in free and "k_e" not in free:
        dch["k_e"] = dpre.k_e
    return p, robot.drive.replace(**dch)


@dataclass
class StudyRow:
    """One robot of the study: the truth, the fit, and Test 2 tracked three ways."""

    seed: int
    truth: dict[str, float]
    estimate: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    errors: dict[str, float]
    covered: dict[str, bool]
    seconds: float
    tracking: dict[str, float]
    unidentifiable: list[str]
    #: whether each figure's interval without the model's own error holds the truth
    fit_covered: dict[str, bool] = field(default_factory=dict)
    #: each figure's 95 % interval without the model's own error (``Identification.fit_ci95``)
    fit_ci95: dict[str, tuple[float, float]] = field(default_factory=dict)


def study_robot(seed: int, plan: Plan, free: Sequence[str] = DEFAULT_FREE, track: bool = True,
                plant: str = "mujoco", start: str = "presets", friction: str = "regularized",
                bristle: BristleParams | None = None, starts: Sequence[dict[str, float]] | None = None,
                measurement_error: bool = True, model_std: dict[str, float] | str = "mujoco") -> StudyRow:
    """One robot of the study: log ``plan`` on it, identify, and track Test 2 with the identified,
    true and preset parameters (max |e| after 3 s, mm). ``start``: the free parameters start at
    the presets (what a user has) or at the truth (does the truth stay where the fit's cost is
    least?); ``friction``, ``bristle`` and ``starts``: as :func:`identify` takes them.
    ``measurement_error``: the given parameters are measured with :func:`measurement_std`'s
    errors, and the fit is told their spread (``identify(measured_std=...)``); else exact.
    ``model_std``: the model's own error the fit is given: by default ``"mujoco"``
    (:data:`~a4wd1_codegen.identify.MUJOCO_MODEL_STD`) where it was measured for this fit (the
    default free parameters and friction law, a robot of an engine's contact), else none."""
    if start not in ("presets", "truth"):
        raise InputError(f"start = {start!r}: expected 'presets' or 'truth'")
    robot = draw_truth(seed)
    log = run_plan(plant, robot, plan)
    p0, d0 = measured(robot, free, measurement_error) if start == "presets" else (robot.params, robot.drive)
    spread = {n: v for n, v in measurement_std(robot.params).items() if n not in free} \
        if measurement_error and start == "presets" else None
    if model_std == "mujoco" and (not mujoco_model_std_holds(free, friction) or plant == "model"):
        model_std = {}
    est = identify(log, free=tuple(free), params=p0, drive=d0, friction=friction, bristle=bristle, starts=starts,
                   measured_std=spread, model_std=model_std or None)
    truth_all = {**robot.params.as_dict(), **robot.drive.as_dict()}
    truth = {n: float(truth_all[n]) for n in free}
    errors, covered, fit_covered = {}, {}, {}
    for n in free:
        if n in NOT_IN_MUJOCO and plant in ("mujoco", "drake"):
            continue  # the regularized law's constant: the engines' contacts have no such parameter
        t, e = truth[n], est.estimate[n]
        errors[n] = (e - t) if n in ADDITIVE else (e - t) / abs(t)
        covered[n] = bool(est.ci95[n][0] <= t <= est.ci95[n][1])
        fit_covered[n] = bool(est.fit_ci95[n][0] <= t <= est.fit_ci95[n][1])
    errors["yaw_inertia"] = (est.params.yaw_inertia - robot.params.yaw_inertia) / robot.params.yaw_inertia
    for n, t in (("yaw_inertia", robot.params.yaw_inertia), ("k_t/R", robot.drive.k_t / robot.drive.R)):
        if n in est.derived:
            v, lo, hi = est.derived[n]
            truth[n] = t
            errors.setdefault(n, (v - t) / t)  # the yaw inertia's: of the fitted parameters, above
            covered[n] = bool(lo <= t <= hi)
            fit_covered[n] = bool(est.fit_ci95[n][0] <= t <= est.fit_ci95[n][1])
    tracking: dict[str, float] = {}
    if track:
        for label, sp, sd in (("identified", est.params, est.drive), ("true", robot.params, robot.drive),
                              ("preset", None, None)):
            run = run_stack(plant, robot, SENSORS, stack_params=sp, stack_drive=sd)
            tracking[label] = 1e3 * run.metrics["max_e_after_3s"]
            tracking[f"{label}_rms"] = 1e3 * run.metrics["rms_e_after_3s"]
    return StudyRow(seed, truth, est.estimate, est.ci95, errors, covered, est.seconds, tracking, est.unidentifiable,
                    fit_covered, est.fit_ci95)


def study_markdown(rows: list[StudyRow], free: Sequence[str], plan: Plan, naive: dict | None = None) -> str:
    """The study's tables: per robot, and the summary against the acceptance figures."""
    lines = [f"Plan: {plan.name}, {plan.t[-1] + DT:.0f} s. Sensors: {SENSORS}.", "",
             "| seed | " + " | ".join(f"{n} error" for n in (*free, "k_t/R", "yaw_inertia")) +
             " | fit [s] | Test 2 max e after 3 s, identified / true / preset [mm] | RMS e after 3 s [mm] |",
             "|---" * (len(free) + 6) + "|"]
    for r in rows:
        errs = []
        for n in (*free, "k_t/R", "yaw_inertia"):
            if n not in r.errors:
                errs.append("—")
                continue
            e = r.errors[n]
            mark = "" if n not in r.covered or r.covered[n] else " (out)"
            errs.append(f"{1e2 * e:+.2f} cm{mark}" if n in ADDITIVE else f"{1e2 * e:+.1f} %{mark}")
        tr = r.tracking
        trk = " / ".join(f"{tr[k]:.2f}" for k in ("identified", "true", "preset")) if tr else ""
        rms = " / ".join(f"{tr[k]:.2f}" for k in ("identified_rms", "true_rms", "preset_rms")) \
            if "identified_rms" in tr else ""
        lines.append(f"| {r.seed} | " + " | ".join(errs) + f" | {r.seconds:.0f} | {trk} | {rms} |")
    if len(rows) > 1:
        lines += ["", *acceptance_markdown(rows)]
    return "\n".join(lines) + "\n"


#: the acceptance figures: each estimate's bound (relative, or in metres for d)
ACCEPTANCE = {"mu": 0.10, "d": 0.01, "yaw_inertia": 0.20, "k_t/R": 0.10}


def model_error(rows: list[StudyRow]) -> dict[str, float]:
    """Each figure's RMS error over the robots, as :func:`~a4wd1_codegen.identify.identify`'s
    ``model_std`` takes it: in log for a positive figure, in metres for an offset. Of a study
    given exact values, the model's own error (:data:`~a4wd1_codegen.identify.MUJOCO_MODEL_STD`)."""
    names = sorted({n for r in rows for n in r.errors})
    return {n: math.sqrt(float(np.mean([(r.errors[n] if n in ADDITIVE else math.log1p(r.errors[n])) ** 2
                                        for r in rows if n in r.errors]))) for n in names}


def acceptance_markdown(rows: list[StudyRow]) -> list[str]:
    """The summary over the robots: how many land within each acceptance bound, the RMS error
    (in log for a positive figure, :func:`model_error`), how often the 95 % intervals of those
    figures hold the truth (with and without the model's own error), the slowest fit, and the
    tracking."""
    out = ["| figure | bound | within | worst | RMS | interval holds the truth | without the model's error |",
           "|---|---|---|---|---|---|---|"]
    pairs = held = fit_held = 0
    rms = model_error(rows)
    for n, bound in ACCEPTANCE.items():
        errs = [r.errors[n] for r in rows if n in r.errors]
        cov = [r.covered[n] for r in rows if n in r.covered]
        fit_cov = [r.fit_covered[n] for r in rows if n in r.covered]
        if not errs:
            continue
        pairs, held, fit_held = pairs + len(cov), held + sum(cov), fit_held + sum(fit_cov)
        unit = "cm" if n in ADDITIVE else "%"
        scale = 1e2
        worst = max(errs, key=abs)
        out.append(f"| {n} | {scale * bound:g} {unit} | {sum(abs(e) <= bound for e in errs)} of {len(errs)} | "
                   f"{scale * worst:+.2f} {unit} | {scale * rms[n]:.3g} {unit} | {sum(cov)} of {len(cov)} | "
                   f"{sum(fit_cov)} of {len(cov)} |")
    if pairs:
        out += ["", f"The 95 % intervals of these figures hold the truth in {held} of {pairs} (robot, figure) "
                    f"pairs ({100.0 * held / pairs:.0f} %); without the model's own error in them, in {fit_held} "
                    f"({100.0 * fit_held / pairs:.0f} %). The slowest fit took {max(r.seconds for r in rows):.0f} s."]
        others = [n for n in rms if n not in ACCEPTANCE]
        if others:
            out += ["", "RMS error of the other figures (in log; cm for an offset): "
                        + ", ".join(f"{n} {1e2 * rms[n]:.3g} {'cm' if n in ADDITIVE else '%'}" for n in others) + "."]
    tracked = [r.tracking for r in rows if r.tracking]
    for key, what in (("", "max |e|"), ("_rms", "RMS |e|")):
        have = [t for t in tracked if f"identified{key}" in t]
        if not have:
            continue
        near = sum(t[f"identified{key}"] <= 1.2 * t[f"true{key}"] for t in have)
        better = sum(t[f"identified{key}"] < t[f"preset{key}"] for t in have)
        out += ["", f"Test 2 on the identified parameters: within 20 % of the true ones' {what} after 3 s on {near} "
                    f"of {len(have)} robots, better than the presets' on {better} of {len(have)}."]
    return out


#: the files of an identification report
IDENTIFY_FILES = ("identification.md", "identification.json", "params.toml", "residuals.png")


def plot_residuals(est: Identification, path: Any) -> None:
    """Each channel's residuals against time."""
    fig, axes = new_figure(len(CHANNELS), 1, figsize=(8.0, 1.9 * len(CHANNELS)))
    units = {"encoder": "rad", "gyro": "rad/s", "pose_xy": "m", "pose_theta": "rad"}
    for ax, c in zip(axes, CHANNELS):
        t, r = est.residuals[c]
        ax.plot(t, r, ".", ms=1.5)
        ax.set_ylabel(f"{c} [{units[c]}]")
        ax.set_title(f"{c}: RMS {est.residual_rms[c]:.3g} {units[c]}", fontsize=9)
    axes[-1].set_xlabel("t [s]")
    save_figure(fig, path)


def write_identification(log_path: str, out: str, free: str | Sequence[str] = DEFAULT_FREE,
                         params_file: str | None = None, loss: str = "l2", chunk: float = 0.5,
                         friction: str = "regularized",
                         measured_std: dict[str, float] | None = None,
                         model_std: dict[str, float] | str | None = None) -> Identification:
    """``a4wd1 identify``: read the log, fit, write the report (Markdown, JSON, the fitted
    parameters as TOML, the residuals' figure) into ``out``."""
    with ReportFolder(out, IDENTIFY_FILES) as rep:
        log = read_log(log_path)
        params = SkidSteerParams.paper() if params_file is None else load_params(params_file,
                                                                                 SkidSteerParams.paper())
        est = identify(log, free=free, params=params, loss=loss, chunk=chunk, friction=friction,
                       measured_std=measured_std, model_std=model_std)
        rep.write_text("identification.md", "# Identification\n\n" + f"Log: {show(log_path)}, {log.n} samples.\n\n"
                       + est.markdown())
        doc = {"free": list(est.free), "estimate": est.estimate, "start": est.start,
               "ci95": {k: list(v) for k, v in est.ci95.items()}, "std": est.std,
               "correlation": est.correlation.tolist(), "residual_rms": est.residual_rms,
               "unidentifiable": est.unidentifiable, "at_limit": est.at_limit, "measured_std": est.measured_std,
               "model_std": est.model_std, "fit_ci95": {k: list(v) for k, v in est.fit_ci95.items()},
               "derived": {k: list(v) for k, v in est.derived.items()},
               "gyro_bias": est.gyro_bias, "iterations": est.iterations, "seconds": est.seconds,
               "identifiability": {k: v for k, v in est.identifiability.items() if k != "directions"}
               | {"directions": [{k: v for k, v in d.items() if k != "vector"} for d in est.identifiability["directions"]]}}
        rep.write_text("identification.json", json.dumps(doc, indent=1, sort_keys=True) + "\n")
        rows = "\n".join(f"{n} = {v!r}" for n, v in est.params.as_dict().items())
        rep.write_text("params.toml", "# the fitted robot (SI); a4wd1 ... --params params.toml\n[robot]\n" + rows + "\n")
        plot_residuals(est, rep.path("residuals.png"))
        rep.commit()
    return est


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m a4wd1_codegen.studies.identification``: the study on MuJoCo robots (a table)."""
    ap = argparse.ArgumentParser(prog="python -m a4wd1_codegen.studies.identification")
    ap.add_argument("--robots", type=int, default=20, help="robots (seeds 1, 2, ...)")
    ap.add_argument("--duration", type=float, default=60.0, help="length of each excitation log [s]")
    ap.add_argument("--plan", choices=("designed", "naive"), default="designed")
    ap.add_argument("--plant", choices=("mujoco", "drake", "model"), default="mujoco",
                    help="the robot the logs come from (drake: no tracking runs, use --no-track)")
    ap.add_argument("--no-track", action="store_true", help="skip the Test 2 tracking runs")
    ap.add_argument("--seeds", default=None, help="these robots only, comma-separated (instead of --robots)")
    ap.add_argument("--start", choices=("presets", "truth"), default="presets",
                    help="where the free parameters start (truth: does the fit stay there?)")
    ap.add_argument("--friction", choices=("regularized", "bristle"), default="regularized",
                    help="the friction law the fit steps")
    ap.add_argument("--sigma0", type=float, default=None, help="with --friction bristle: the treads' stiffness [1/m]")
    ap.add_argument("--starts", default=None,
                    help="several starts of the fit, ';'-separated, each name=value[,name=value] (e.g. 'mu=0.4;mu=1.0')")
    ap.add_argument("--out", default=None, help="write the table (Markdown) here too")
    ap.add_argument("--json", default=None, help="write each robot's truth, estimates and intervals (JSON) here")
    ap.add_argument("--no-model-std", action="store_true",
                    help="leave the model's own error (identify.MUJOCO_MODEL_STD) out of the intervals: the sensors' noise and the "
                         "measurements' spread only")
    ap.add_argument("--exact-measurements", action="store_true",
                    help="give the fit the robot's other parameters exactly (default: measured with MEASUREMENT_STD's errors)")
    ap.add_argument("--refine", type=int, default=16, help="steps of the local search that improves the designed program")
    ap.add_argument("--compare-plans", action="store_true",
                    help="only compare the designed and the naive program of --duration on the nominal robot")
    args = ap.parse_args(argv)
    if args.compare_plans:
        md = "\n".join(compare_plans([design_plan(args.duration, progress=print, refine=args.refine),
                                       naive_plan(args.duration)])) + "\n"
        print(md)
        if args.out:
            atomic_write_text(args.out, md)
        return 0
    starts = None
    if args.starts:
        starts = [name_values(st, "--starts", "name=value[,name=value] per start, ';' between starts")
                  for st in args.starts.split(";")]
    seeds = range(1, args.robots + 1) if args.seeds is None else [int(v) for v in args.seeds.split(",")]
    bristle = None
    if args.sigma0 is not None:
        if args.friction != "bristle":
            raise InputError("--sigma0 is the bristle law's: give --friction bristle with it")
        bristle = BristleParams(sigma_0=args.sigma0, sigma_1=BristleParams.preset().sigma_1)
    plan = design_plan(args.duration, progress=print, refine=args.refine) if args.plan == "designed" \
        else naive_plan(args.duration)
    rows = []
    for seed in seeds:
        rows.append(study_robot(seed, plan, track=not args.no_track, plant=args.plant, start=args.start,
                                friction=args.friction, bristle=bristle, starts=starts,
                                measurement_error=not args.exact_measurements,
                                model_std={} if args.no_model_std else "mujoco"))
        print(study_markdown(rows[-1:], DEFAULT_FREE, plan).splitlines()[-1], flush=True)
    md = study_markdown(rows, DEFAULT_FREE, plan)
    print(md)
    if args.out:
        atomic_write_text(args.out, md)
    if args.json:
        atomic_write_text(args.json, json.dumps([dataclasses.asdict(r) for r in rows], indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
