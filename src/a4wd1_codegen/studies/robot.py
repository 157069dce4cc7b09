"""The stack on a robot it does not know: seeded plants, the sensors read from them, the loop.

A run is what happens on a real A4WD1: the plant (MuJoCo's robot, or the project's own model)
is driven by voltages only; the stack (:func:`~a4wd1_codegen.stack.make_stack`) sees only the
sensors' readings (:class:`~a4wd1_codegen.sensors.SensorSpec`) every ``dt`` and knows only its own
nominal model. Each plant differs from that model by a seeded draw (:func:`draw_robot`): the floor's
friction, the masses and inertias, the motors' constants.

>>> run = run_stack("mujoco", draw_robot(seed=1, mu=0.6), sensors="encoders+gyro+pose30")
>>> run.metrics["max_e_after_3s"], run.metrics["final_e"]
>>> mc = robot_monte_carlo(runs=200, seed=0)      # the distribution over 200 such robots
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..artifacts import load
from ..checks import friction, positive
from ..drive import DriveParams
from ..errors import InputError
from ..estimator import STATE
from ..iohelpers import ReportFolder
from ..logs import RobotLog, Tracking, from_samples, write_mcap
from ..mujoco_plant import ModelRobot, MujocoRobot
from ..params import SkidSteerParams
from ..plan import start_pose
from ..plots import new_figure, save_figure
from ..scenarios import get_scenario
from ..sensors import SensorSpec
from ..stack import DT, make_stack
from .montecarlo import _process_context, _worker_start

#: the floors a robot is drawn on
MUS = (0.3, 0.6, 1.0)
#: the plant's masses and inertias differ from the stack's model by up to this fraction
MASS_SPREAD = 0.2
#: the motors' constants (R, k_t = k_e) differ from the stack's by up to this fraction
MOTOR_SPREAD = 0.1
#: the inertial parameters a draw scales
INERTIAL = ("m_c", "m_w", "m_m", "I_c", "I_w", "I_wz")
#: the statistic "max |e| after" starts here [s]
AFTER = 3.0
#: the plants a run can use
PLANTS = ("mujoco", "model")


@dataclass(frozen=True)
class Robot:
    """One drawn robot: its parameters, its motors, and the seed of its sensors' noise."""

    params: SkidSteerParams
    drive: DriveParams
    seed: int

    @property
    def mu(self) -> float:
        return self.params.mu


def draw_robot(seed: int, mu: float | None = None, nominal: SkidSteerParams | None = None,
               drive: DriveParams | None = None, mass_spread: float = MASS_SPREAD,
               motor_spread: float = MOTOR_SPREAD) -> Robot:
    """A robot from ``SeedSequence(seed)``: ``mu`` (default one of :data:`MUS`, drawn), every
    :data:`INERTIAL` parameter scaled by a factor uniform in ``1 +- mass_spread``, the motors'
    resistance and their torque constant (the back-EMF constant with it: one motor, one
    constant in SI) by factors uniform in ``1 +- motor_spread``; redrawn until the parameters are
    valid and each wheel a rigid body (its spin inertia at most twice its yaw inertia). The
    sensors' noise of the robot's run is seeded by ``seed`` as well."""
    nominal = SkidSteerParams.paper() if nominal is None else nominal
    drive = DriveParams.a4wd1() if drive is None else drive
    rng = np.random.default_rng(np.random.SeedSequence(int(seed)))
    floor = MUS[int(rng.integers(len(MUS)))] if mu is None else friction(mu, "mu")
    for _ in range(100):
        f = rng.uniform(1 - mass_spread, 1 + mass_spread, size=len(INERTIAL))
        m = rng.uniform(1 - motor_spread, 1 + motor_spread, size=2)
        try:
            p = nominal.replace(mu=floor, **{n: getattr(nominal, n) * k for n, k in zip(INERTIAL, f)})
            d = drive.replace(R=drive.R * m[0], k_t=drive.k_t * m[1], k_e=drive.k_e * m[1])
        except InputError:
            continue
        if p.I_w > 2 * p.I_wz:  # no rigid wheel has a spin inertia above the sum of its other two
            continue
        return Robot(p, d, int(seed))
    raise InputError(f"seed = {seed}: no valid robot in 100 draws")


@dataclass(eq=False)
class StackRun:
    """A run of the stack on a plant: the truth, the estimate, the commands and the motors' currents."""

    robot: Robot
    plant: str
    sensors: str
    t: np.ndarray  # (N,) sample times [s]
    x: np.ndarray  # (N, 10) the plant's true state, skid-steer layout
    x_hat: np.ndarray  # (N, 10) the stack's estimate at each sample
    volts: np.ndarray  # (N, 2) the voltages applied from each sample on [V]
    current: np.ndarray  # (N, 2) per-motor currents at each sample [A]
    y: np.ndarray  # (N, 2) F of the true state
    y_hat: np.ndarray  # (N, 2) F of the estimate
    y_d: np.ndarray  # (N, 2) the reference
    seconds: float = 0.0
    pose_rate: float = 0.0  # the sensors' pose fixes [Hz] (0: none)
    metrics: dict = field(default_factory=dict)
    log: RobotLog | None = None  # what the board saw and did (run_stack(record=True))

    @property
    def error_norm(self) -> np.ndarray:
        """|e| of the true F [m]."""
        return np.hypot(*(self.y - self.y_d).T)

    @property
    def estimate_error(self) -> np.ndarray:
        """|F_hat - F| [m]: how far the estimate's F is from the truth's."""
        return np.hypot(*(self.y_hat - self.y).T)


def _plant(kind: str, robot: Robot):
    if kind == "mujoco":
        return MujocoRobot(robot.params, drive=robot.drive)
    if kind == "model":
        return ModelRobot(robot.params, drive=robot.drive)
    raise InputError(f"plant = {kind!r}: expected one of {', '.join(PLANTS)}")


def run_stack(plant: str, robot: Robot, sensors: str | SensorSpec = "encoders+gyro+pose30", scenario: str = "test2",
              duration: float | None = None, dt: float = DT, delay: int = 1, backend: str = "c",
              stack_params: SkidSteerParams | None = None, log: list | None = None,
              stack_drive: DriveParams | None = None, record: bool = False) -> StackRun:
    """The stack (its nominal model ``stack_params``, default the skid-steer preset; the preset
    drive; ``sensors``) at ``dt`` with ``delay`` samples of computation delay on the ``plant``
    ("mujoco" or "model") built from ``robot``, along the scenario's path for ``duration`` s.

    ``log``: a list that receives ``(t, meas, ref)`` of each sample, what the stack was given
    (:func:`write_measurements` writes it as the embedded stack's input). ``record``: keep the
    run's :class:`~a4wd1_codegen.logs.RobotLog` (``run.log``: the sensors' readings, the voltages,
    the truth and the estimate; its meta the plant, sensors, floor, seed, encoder_cpr, dt)."""
    spec = sensors if isinstance(sensors, SensorSpec) else SensorSpec.preset(sensors)
    label = sensors if isinstance(sensors, str) else "custom sensors"
    scn = get_scenario(scenario)
    duration = scn.duration if duration is None else positive(duration, "duration")
    nominal = SkidSteerParams.paper() if stack_params is None else stack_params
    bot = _plant(plant, robot)
    pose0 = start_pose(scn, nominal)
    bot.reset(pose0)
    stack = make_stack("skid_steer", params=nominal, drive=stack_drive, sensors=spec, dt=dt, gains=scn.gains, delay=delay,
                       backend=backend)
    stack.reset(pose0)
    sim = spec.simulator(robot.seed)
    if log is None and record:
        log = []
    first = 0 if log is None else len(log)
    n = int(round(duration / dt))
    t = np.arange(n + 1) * dt
    ref = scn.trajectory.table(t)
    X, XH = np.empty((n + 1, 10)), np.empty((n + 1, 10))
    V, I = np.empty((n + 1, 2)), np.empty((n + 1, 2))
    t0 = time.perf_counter()
    for k in range(n + 1):
        X[k] = x = bot.state()
        meas = sim.measure(t[k], x)
        if log is not None:
            log.append((float(t[k]), meas, ref[k].copy()))
        V[k] = volts = stack.step(t[k], meas, ref[k])
        XH[k] = stack.estimate
        I[k] = bot.drive_state()["current"] if k else 0.0
        if k < n:
            bot.step(volts, dt)
    secs = time.perf_counter() - t0
    out = load("casadi", model="skid_steer")["output"].map(n + 1)
    y = np.asarray(out(X[:, :5].T, nominal.as_vector())).T
    yh = np.asarray(out(XH[:, :5].T, nominal.as_vector())).T
    run = StackRun(robot, plant, label, t, X, XH, V, I, y, yh, ref[:, :2], secs, spec.pose_rate)
    run.metrics = run_metrics(run)
    run.metrics["final_rho"] = float(stack.estimator.state[STATE.index("rho")])
    if record and log is not None:
        run.log = from_samples(t, [m for _, m, _ in log[first:]], V, "volts", truth=X, estimate=XH,
                               meta={"plant": plant, "sensors": label, "mu": robot.mu, "seed": robot.seed,
                                     "encoder_cpr": spec.encoder_cpr, "dt": dt, "delay": delay, "scenario": scenario})
    return run


def write_run_mcap(run: StackRun, path: str | Path) -> Path:
    """Write a recorded run (``run_stack(record=True)``) as MCAP: its log and its F's tracking."""
    if run.log is None:
        raise InputError("this run kept no log: run it with run_stack(record=True)")
    return write_mcap(run.log, path, Tracking(run.y, run.y_d))


def mcap_name(mu: float, sensors: str, prefix: str = "stack") -> str:
    """The MCAP file name of the stack's run on the floor ``mu`` with ``sensors``."""
    return f"{prefix}_mu{mu:g}_{sensors}.mcap"


#: the columns of :func:`write_measurements` (the input of examples/embedded/robot_stack.c)
MEASUREMENT_COLUMNS = ("t", "enc_R", "enc_L", "gyro", "has_fix", "fix_x", "fix_y", "fix_theta", "fix_time",
                       "ref_x", "ref_y", "ref_dx", "ref_dy", "ref_ddx", "ref_ddy")


def write_measurements(log: list, path: str | Path) -> Path:
    """Write a :func:`run_stack` ``log`` as CSV, one row per sample (:data:`MEASUREMENT_COLUMNS`):
    the time, the encoder counts, the gyro, the pose fix (flag, pose, the time it was taken; zeros
    without) and the reference. Every real is written exactly (its shortest repr), so a program
    reading it gets the numbers the Python stack was given."""
    lines = [",".join(MEASUREMENT_COLUMNS)]
    for t, meas, ref in log:
        fix = meas.get("pose")
        enc = [int(c) for c in meas["encoder"]]
        pose = [0.0, 0.0, 0.0, 0.0] if fix is None else [*(float(v) for v in fix), float(meas["pose_time"])]
        row = [repr(float(t)), str(enc[0]), str(enc[1]), repr(float(meas["gyro"])), "0" if fix is None else "1",
               *map(repr, pose), *(repr(float(v)) for v in ref)]
        lines.append(",".join(row))
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


def run_metrics(run: StackRun) -> dict[str, float]:
    """The figures of a run: |e| (max after :data:`AFTER` s, final, RMS after), the estimate's
    error of F and of the heading (max, final), the peak voltage and current; the figures after
    :data:`AFTER` s are NaN for a run that ends before it."""
    en, after = run.error_norm, run.t >= AFTER
    late = en[after] if after.any() else np.array([np.nan])
    dth = np.angle(np.exp(1j * (run.x_hat[:, 2] - run.x[:, 2])))
    return {
        "max_e_after_3s": float(np.max(late)),
        "final_e": float(en[-1]),
        "rms_e_after_3s": float(np.sqrt(np.mean(late ** 2))),
        "max_estimate_error": float(np.max(run.estimate_error)),
        "final_estimate_error": float(run.estimate_error[-1]),
        "final_heading_error": float(abs(dth[-1])),
        "final_position_drift": float(np.hypot(*(run.x_hat[-1, :2] - run.x[-1, :2]))),
        "peak_volts": float(np.max(np.abs(run.volts))),
        "peak_current": float(np.max(np.abs(run.current))),
        "V_bat": run.robot.drive.V_bat,
        "I_max": run.robot.drive.I_max,
    }


@dataclass(frozen=True)
class RobotMonteCarlo:
    """One row per drawn robot."""

    seeds: np.ndarray
    mu: np.ndarray
    max_e_after: np.ndarray
    final_e: np.ndarray
    peak_volts: np.ndarray
    peak_current: np.ndarray
    sensors: str
    plant: str
    duration: float
    seconds: float

    def percentile(self, q: float) -> float:
        """The ``q``-th percentile of max |e| after :data:`AFTER` s [m]."""
        return float(np.percentile(self.max_e_after, q))


def _one(args: tuple) -> tuple[float, float, float, float, float]:
    plant, seed, sensors, duration, dt = args
    robot = draw_robot(seed)
    m = run_stack(plant, robot, sensors, duration=duration, dt=dt).metrics
    return robot.mu, m["max_e_after_3s"], m["final_e"], m["peak_volts"], m["peak_current"]


def robot_monte_carlo(runs: int = 200, seed: int = 0, sensors: str = "encoders+gyro+pose30", plant: str = "mujoco",
                      duration: float | None = None, dt: float = DT, workers: int = 2) -> RobotMonteCarlo:
    """``runs`` robots (:func:`draw_robot` with the seeds ``seed, seed + 1, ...``) under the stack
    along Test 2's ellipse, on worker processes."""
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise InputError(f"runs = {runs!r}: expected a positive integer")
    seeds = np.arange(seed, seed + runs)
    duration = get_scenario("test2").duration if duration is None else duration
    jobs = [(plant, int(s), sensors, duration, dt) for s in seeds]
    t0 = time.perf_counter()
    if workers <= 1:
        rows = [_one(j) for j in jobs]
    else:
        with ProcessPoolExecutor(workers, mp_context=_process_context(), initializer=_worker_start,
                                 initargs=(os.getpid(),)) as pool:
            rows = list(pool.map(_one, jobs))
    arr = np.array(rows)
    return RobotMonteCarlo(seeds, arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], arr[:, 4], sensors, plant, duration,
                           time.perf_counter() - t0)


#: the sensor presets the validation runs the stack with
PRESETS = ("encoders+gyro+pose30", "encoders+gyro")
#: the done criteria of a run with pose fixes: max |e| after 3 s, final |e| [m]
MAX_E, FINAL_E = 0.02, 0.01


def stack_runs(mus=MUS, presets=PRESETS, duration: float | None = None, plant: str = "mujoco",
               seed: int = 1, record: bool = False) -> list[StackRun]:
    """One run per floor and sensor preset, each on the robot :func:`draw_robot` draws from ``seed``
    on that floor (the same masses and motors on every floor and preset); ``record``: each keeps its log."""
    return [run_stack(plant, draw_robot(seed, mu=mu), preset, duration=duration, record=record)
            for mu in mus for preset in presets]


def criteria(run: StackRun) -> tuple[bool, str]:
    """Whether a run meets the done criteria (with pose fixes: max |e| after 3 s and final |e|;
    always: voltages within +-V_bat, currents within the channel's limit), and why."""
    m = run.metrics
    volts_ok = m["peak_volts"] <= m["V_bat"] * (1 + 1e-9)
    amps_ok = 2 * m["peak_current"] <= m["I_max"] * (1 + 1e-6)
    track_ok = m["max_e_after_3s"] <= MAX_E and m["final_e"] <= FINAL_E if run.pose_rate > 0 else True
    return volts_ok and amps_ok and track_ok, (f"volts {'ok' if volts_ok else 'over'}, currents "
                                               f"{'ok' if amps_ok else 'over'}, tracking {'ok' if track_ok else 'not met'}")


def figure_names() -> dict[str, str]:
    """The figures of the stack's section by key."""
    return {"paths": "robot_paths.png", "signals": "robot_signals.png"}


def plot_stack_runs(runs: list[StackRun], out: Path | Callable[[str], Path]) -> dict[str, str]:
    """True vs estimated paths (one panel per floor and preset), and |e|, voltages and currents over time."""
    where = out if callable(out) else (lambda name: Path(out) / name)
    names = figure_names()
    mus = list(dict.fromkeys(r.robot.mu for r in runs))
    presets = list(dict.fromkeys(r.sensors for r in runs))
    fig, axes = new_figure(len(presets), len(mus), figsize=(4.2 * len(mus), 3.6 * len(presets)), squeeze=False)
    for i, pre in enumerate(presets):
        for j, mu in enumerate(mus):
            ax = axes[i][j]
            for r in (r for r in runs if r.sensors == pre and r.robot.mu == mu):
                ax.plot(r.y_d[:, 0], r.y_d[:, 1], color="0.6", lw=3, label="desired")
                ax.plot(r.y[:, 0], r.y[:, 1], "k-", lw=1, label="F, true")
                ax.plot(r.y_hat[:, 0], r.y_hat[:, 1], "C1--", lw=1, label="F, estimated")
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(f"{pre}, mu = {mu:g}", fontsize=9)
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
            ax.legend(fontsize=7)
    figs = {"paths": save_figure(fig, where(names["paths"]))}
    fig, axes = new_figure(4, len(presets), figsize=(5.0 * len(presets), 9.0), squeeze=False)
    for j, pre in enumerate(presets):
        for r in (r for r in runs if r.sensors == pre):
            lab = f"mu = {r.robot.mu:g}"
            axes[0][j].semilogy(r.t, np.maximum(r.error_norm, 1e-5), lw=1, label=lab)
            axes[1][j].semilogy(r.t, np.maximum(r.estimate_error, 1e-5), lw=1, label=lab)
            axes[2][j].plot(r.t, r.volts[:, 0], lw=0.8, label=f"V_R, {lab}")
            axes[3][j].plot(r.t, r.current[:, 0], lw=0.8, label=f"I_R, {lab}")
        if runs:
            V, Imax = runs[0].robot.drive.V_bat, runs[0].robot.drive.I_max / 2
            for k, lim in ((2, V), (3, Imax)):
                axes[k][j].axhline(lim, color="0.5", ls=":")
                axes[k][j].axhline(-lim, color="0.5", ls=":")
        for k, (title, unit) in enumerate((("|e| of the true F", "m"), ("|F_hat - F|", "m"), ("right voltage", "V"),
                                            ("right motors' current (each)", "A"))):
            axes[k][j].set_title(f"{pre}: {title}", fontsize=9)
            axes[k][j].set_ylabel(unit)
            axes[k][j].legend(fontsize=6)
        axes[3][j].set_xlabel("t [s]")
    figs["signals"] = save_figure(fig, where(names["signals"]))
    return {k: Path(p).name for k, p in figs.items()}


def stack_markdown(runs: list[StackRun], figures: dict[str, str], mc: RobotMonteCarlo | None = None,
                   level: str = "##") -> str:
    """The section of the report: the table of runs, the criteria, the Monte Carlo, the figures."""
    L = [f"{level} The stack on the robot's own terms", "",
         "`make_stack(\"skid_steer\")` at 100 Hz with one sample of computation delay drives the robot by voltages; it "
         "reads only the sensors of each preset and knows only its nominal model. The plant is drawn by "
         f"`draw_robot(seed)`: masses and inertias +-{MASS_SPREAD:.0%}, motor constants +-{MOTOR_SPREAD:.0%}, the floor's mu "
         "as given. Test 2's ellipse.", "",
         "| sensors | mu | plant | max \\|e\\| after 3 s [mm] | final \\|e\\| [mm] | max \\|F_hat - F\\| [mm] | "
         "pose drift at the end: \\|G_hat - G\\| [mm], heading [deg] | peak \\|V\\| [V] | peak \\|I\\| per motor [A] | criteria |",
         "|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        m = r.metrics
        ok, why = criteria(r)
        L.append(f"| {r.sensors} | {r.robot.mu:g} | {r.plant} | {1e3 * m['max_e_after_3s']:.1f} | {1e3 * m['final_e']:.1f} | "
                 f"{1e3 * m['max_estimate_error']:.1f} | {1e3 * m['final_position_drift']:.1f}, "
                 f"{math.degrees(m['final_heading_error']):.2f} | "
                 f"{m['peak_volts']:.2f} | {m['peak_current']:.2f} | {'met' if ok else why} |")
    L += ["", f"Criteria with pose fixes: max |e| after 3 s <= {MAX_E * 1e3:g} mm and final |e| <= {FINAL_E * 1e3:g} mm; "
          "always |V| <= V_bat and each channel's current (two motors) <= I_max.", ""]
    if mc is not None:
        L += [f"Monte Carlo: {mc.seeds.size} drawn robots ({mc.plant}, {mc.sensors}, mu drawn from {MUS}): max |e| after 3 s "
              f"median {1e3 * mc.percentile(50):.1f} mm, 95th percentile {1e3 * mc.percentile(95):.1f} mm, worst "
              f"{1e3 * float(np.max(mc.max_e_after)):.1f} mm ({mc.seconds:.0f} s).", ""]
    L += [f"![stack paths]({figures['paths']})", "", f"![stack signals]({figures['signals']})", ""]
    return "\n".join(L)


#: the board's loop rates the report compares [Hz]
RATES = (25.0, 50.0, 100.0, 200.0)


def rate_sweep(rates=RATES, presets=PRESETS, mu: float = 0.6, duration: float | None = None, plant: str = "mujoco",
               seed: int = 1) -> list[tuple[float, str, dict]]:
    """What the loop rate buys: the stack at each rate (one sample of computation delay at each)
    and sensor preset on the same drawn robot, ``(rate, preset, metrics)``."""
    return [(rate, pre, run_stack(plant, draw_robot(seed, mu=mu), pre, duration=duration, dt=1.0 / rate).metrics)
            for rate in rates for pre in presets]


#: the wheel radius's errors the report gives the stack [m]: a radius measured that far off
RADIUS_ERRORS = (-2e-3, -1e-3, 0.0, 1e-3, 2e-3)


def radius_sweep(errors=RADIUS_ERRORS, presets=PRESETS, mu: float = 0.6, duration: float | None = None,
                 plant: str = "mujoco", seed: int = 1) -> list[tuple[float, str, dict]]:
    """What a wheel radius measured wrong costs: the stack given the drawn robot's radius off by
    each of ``errors`` (and everything else nominal), at each sensor preset, ``(error, preset,
    metrics)``; the metrics' ``final_rho`` is the estimator's rolling-radius scale at the end,
    ``r_true`` the robot's radius."""
    robot = draw_robot(seed, mu=mu)
    nominal = SkidSteerParams.paper()
    rows = []
    for err in errors:
        for pre in presets:
            m = run_stack(plant, robot, pre, duration=duration, stack_params=nominal.replace(r=robot.params.r + err)).metrics
            rows.append((err, pre, {**m, "r_true": robot.params.r}))
    return rows


def radius_markdown(rows: list[tuple[float, str, dict]]) -> str:
    """The wheel-radius table."""
    L = ["| radius given [mm] | sensors | max \\|e\\| after 3 s [mm] | final \\|e\\| [mm] | max \\|F_hat - F\\| [mm] | "
         "rho at the end (true r / given r) |",
         "|---|---|---|---|---|---|"]
    for err, pre, m in rows:
        r_true = m["r_true"]
        L.append(f"| {1e3 * (r_true + err):.1f} ({1e3 * err:+.0f}) | {pre} | {1e3 * m['max_e_after_3s']:.1f} | "
                 f"{1e3 * m['final_e']:.1f} | {1e3 * m['max_estimate_error']:.1f} | "
                 f"{m['final_rho']:.4f} ({r_true / (r_true + err):.4f}) |")
    return "\n".join(L)


def rate_markdown(rows: list[tuple[float, str, dict]]) -> str:
    """The loop-rate table."""
    L = ["| loop rate [Hz] | sensors | max \\|e\\| after 3 s [mm] | final \\|e\\| [mm] | max \\|F_hat - F\\| [mm] |",
         "|---|---|---|---|---|"]
    for rate, pre, m in rows:
        L.append(f"| {rate:g} | {pre} | {1e3 * m['max_e_after_3s']:.1f} | {1e3 * m['final_e']:.1f} | "
                 f"{1e3 * m['max_estimate_error']:.1f} |")
    return "\n".join(L)


#: the report of ``a4wd1 stack``
REPORT = "stack.md"


def write_stack_report(out: str | Path, mus=MUS, presets=PRESETS, runs: int = 0, duration: float | None = None,
                       plant: str = "mujoco", workers: int = 2, seed: int = 0, rates=RATES,
                       progress: bool = False, mcap: bool = False,
                       radius_errors=RADIUS_ERRORS) -> tuple[list[StackRun], RobotMonteCarlo | None]:
    """The stack at each floor and sensor preset, at each loop rate of ``rates`` (on mu = 0.6),
    given the wheel radius off by each of ``radius_errors`` (on mu = 0.6), and
    with ``runs`` a Monte Carlo of that many drawn robots with pose fixes: ``stack.md`` and its
    figures in ``out``, written as one set; with ``mcap``, each floor's and preset's run as MCAP
    too (:func:`mcap_name`)."""
    logs = [mcap_name(mu, pre) for mu in mus for pre in presets] if mcap else []
    with ReportFolder(out, (*figure_names().values(), REPORT, *logs)) as rep:
        t0 = time.perf_counter()
        rs = stack_runs(mus, presets, duration, plant, record=mcap)
        if progress:
            print(f"stack: {len(rs)} runs done ({time.perf_counter() - t0:.1f} s)", flush=True)
        sweep = rate_sweep(rates, presets, duration=duration, plant=plant) if rates else []
        if progress and sweep:
            print(f"stack: loop rates done ({time.perf_counter() - t0:.1f} s)", flush=True)
        radii = radius_sweep(radius_errors, presets, duration=duration, plant=plant) if radius_errors else []
        if progress and radii:
            print(f"stack: wheel radii done ({time.perf_counter() - t0:.1f} s)", flush=True)
        mc = robot_monte_carlo(runs, seed, PRESETS[0], plant, duration, workers=workers) if runs else None
        figs = plot_stack_runs(rs, rep.path)
        text = "# The stack on the robot\n\nWritten by `a4wd1 stack`.\n\n" + stack_markdown(rs, figs, mc, level="##")
        if sweep:
            text += ("\n## The loop rate\n\nThe same robot on mu = 0.6, one sample of computation delay at every "
                     "rate:\n\n" + rate_markdown(sweep) + "\n")
        if radii:
            text += ("\n## A wheel radius measured wrong\n\nThe same robot on mu = 0.6, the stack given its wheel "
                     "radius off by a millimetre or two (the rest of its model nominal):\n\n"
                     + radius_markdown(radii) + "\n")
        rep.write_text(REPORT, text)
        for name, r in zip(logs, rs):
            write_run_mcap(r, rep.path(name))
        rep.commit()
    return rs, mc


__all__ = ["AFTER", "MEASUREMENT_COLUMNS", "MUS", "PLANTS", "PRESETS", "RATES", "Robot", "RobotMonteCarlo", "StackRun",
           "criteria", "draw_robot", "mcap_name", "plot_stack_runs", "radius_markdown", "radius_sweep", "rate_markdown",
           "rate_sweep", "robot_monte_carlo",
           "run_metrics", "run_stack", "stack_markdown", "stack_runs", "write_measurements", "write_run_mcap",
           "write_stack_report"]
