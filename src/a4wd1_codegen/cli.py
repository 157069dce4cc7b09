"""Command-line interface: ``python -m a4wd1_codegen`` or ``a4wd1``.

Exit status: 0 on success, 2 on bad input (one line on stderr, no traceback), 1 when a run
fails (non-finite state, runaway torque) or the generated files are stale, 130 on Ctrl-C
(SIGINT), 143 on SIGTERM, 141 when the reader of the output goes away (a closed pipe, as in
``a4wd1 list | head -1``; nothing more is written).

Text goes out in whatever encoding the streams have: a character they cannot encode is written
as an escape, never an error after the work is done.
"""

from __future__ import annotations

import argparse
import ipaddress
import math
import os
import re
import sys
from pathlib import Path

from .animate import animate, check_animation_output
from .checks import friction, frictions, in_range, name_values
from .contract import MU_ESTIMATE
from .engine import PROGRESS_OPEN
from .errors import InputError, SimulationError, StaleArtifactError
from .fmu import FMUS, build_all, parse_kinds, parse_versions
from .gains import analyse
from .identify import DEFAULT_FREE
from .iohelpers import (
    FIGURE_FORMATS,
    OVERWRITE,
    ReportFolder,
    atomic_write_text,
    check_output,
    show,
)
from .manipulator import STEP, GripperTask, ManipulatorParams, whole_body_step
from .mcap_logs import require as require_mcap
from .plan import plan_run
from .plots import plot_run
from .scenarios import SCENARIOS
from .simulate import simulate
from .studies.identification import design_plan, naive_plan
from .studies.identification import write_identification as write_identification_report
from .studies.manipulator_report import MAIN_RUN, METRIC_NAMES, write_report
from .studies.montecarlo import monte_carlo
from .studies.report import run_report, table_markdown
from .studies.robot import PLANTS, criteria, write_stack_report
from .studies.tuning import report_markdown, tune
from .studies.validate import BREAKAWAY_TOL, STRAIGHT_TOL, write_validation

#: the run of ``a4wd1 manipulator`` that ``--animate`` draws (the report's main run)
ANIMATED = MAIN_RUN
#: the report ``a4wd1 tune`` writes into its folder
TUNE_REPORT = "tune.md"
#: the most floors one ``a4wd1 validate`` takes
MAX_VALIDATE_MUS = 8
#: what argparse takes for a negative number rather than an option
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)(e[+-]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


def _path(kind: str):
    """An argparse type for a path option: an empty or blank name is refused before any work."""
    def parse(text: str) -> str:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"expected {kind}, got {text!r}")
        return text
    parse.__name__ = kind
    return parse


FILE = _path("a file name")
FOLDER = _path("a folder name")


def _cmd_list(args: argparse.Namespace) -> int:
    width = max(len(n) for n in SCENARIOS)
    for name, scn in SCENARIOS.items():
        print(f"{name:<{width}}  {scn.description}")
    return 0


def when(t: float) -> str:
    """``at 2.31 s``, or ``never`` for a run that does not settle."""
    return "never" if math.isinf(t) else f"at {t:.2f} s"


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse unwritable output paths before any work (CSV: any name; figures: .png, .pdf, .svg;
    MCAP: .mcap, with its packages installed), and two outputs that name the same file."""
    targets = {}
    if getattr(args, "csv", None) is not None:
        targets["--csv"] = (args.csv, check_output(args.csv))
    if getattr(args, "plot", None) is not None:
        targets["--plot"] = (args.plot, check_output(args.plot, suffixes=tuple(FIGURE_FORMATS)))
    if getattr(args, "mcap", None) is not None:
        targets["--mcap"] = (args.mcap, check_output(args.mcap, suffixes=(".mcap",)))
        require_mcap()
    names = list(targets)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if _same_file(targets[a][1], targets[b][1]):
                raise InputError(f"{a} {show(targets[a][0])} and {b} {show(targets[b][0])} name the same file; "
                                 "give each output its own")


def _same_file(a: Path, b: Path) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)  # two names of one file (a hard link)
    except OSError:
        return False


def _dask_address(text: str) -> str:
    """A Dask scheduler's address, checked before any connection: ``local``, or
    ``[tcp://|tls://]host:port`` with a host name, an IPv4 address or a bracketed IPv6 one and a
    port in 1..65535."""
    if text == "local":
        return text
    hint = "expected 'local' or a scheduler address such as tcp://host:8786 or tcp://[::1]:8786"
    m = re.fullmatch(r"(?:(?:tcp|tls)://)?(\[[^\]]*\]|[^:/\[\]]+):(\d{1,6})", text)
    if not m:
        raise InputError(f"--dask {show(text)}: {hint}")
    host, port = m.group(1), int(m.group(2))
    if host.startswith("["):
        try:
            ipaddress.IPv6Address(host[1:-1])
        except ValueError:
            raise InputError(f"--dask {show(text)}: {host} is not an IPv6 address; {hint}") from None
    elif len(host) > 253 or not re.fullmatch(r"(?!-)[A-Za-z0-9-]{1,63}(?<!-)(\.(?!-)[A-Za-z0-9-]{1,63}(?<!-))*\.?", host):
        raise InputError(f"--dask {show(text)}: {show(host)} is not a host name; {hint}")
    if not 1 <= port <= 65535:
        raise InputError(f"--dask {show(text)}: port {port} must be in 1..65535")
    return text


def _cmd_simulate(args: argparse.Namespace) -> int:
    _check_outputs(args)
    if args.mu is not None:
        friction(args.mu, "--mu")
    if args.animate:
        check_animation_output(args.animate)

    plan = plan_run(args.scenario, duration=args.duration, dt=args.dt, method=args.method, backend=args.backend,
                    params_file=args.params, controller_params_file=args.controller_params, plant_model=args.plant,
                    controller_model=args.controller_model, mu=args.mu)
    res = simulate(plan, progress=args.progress or plan.duration > 60)
    if args.csv:
        res.to_csv(args.csv)
    if args.mcap:
        res.to_mcap(args.mcap)
    if args.plot:
        plot_run(res, args.plot)
    if args.animate:
        animate(res, args.animate)
    en = res.error_norm
    print(f"{res.scenario.name}: {res.t[-1]:.3f} s simulated ({res.method}, {res.backend}), "
          f"max |e| = {en.max() * 1e3:.2f} mm, final |e| = {en[-1] * 1e3:.3f} mm, "
          f"settles to 1 cm {when(res.settling_time(0.01))}")
    return 0


def _cmd_animate(args: argparse.Namespace) -> int:
    a = animate(args.run, args.out, fps=args.fps, speed=args.speed, width=args.width)
    print(f"{a.path}: {a.frames} frames of {a.width} x {a.height} px at {a.fps:g} fps ({args.speed:g} s of the run a second)")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    rows = run_report(args.out, backend=args.backend, progress=args.progress)
    print(table_markdown(rows))
    print(f"report written to {Path(args.out) / 'report.md'}")
    return 0


def _cmd_gains(args: argparse.Namespace) -> int:
    a = analyse(args.kp, args.kd, args.ki, args.gamma)
    print(f"s^3 + {a.coefficients[1]:g} s^2 + {a.coefficients[2]:g} s + {a.coefficients[3]:g}")
    print("poles: " + ", ".join(f"{z.real:.4f}{z.imag:+.4f}j" for z in a.poles))
    print(f"{a.verdict()}; slowest decay rate {a.decay_rate:.4f} 1/s, 2 % settling of the linearised error "
          f"{a.settling_time_2pct:.4g} s")
    if math.isfinite(a.peak_gain):
        print(f"eta -> e: peak gain {a.peak_gain:.4g} s^2 at {a.peak_frequency:.4g} rad/s (worst steady sinusoid); "
              f"L1 norm {a.l1_norm:.4g} s^2 (|e| <= L1 * sup|eta| for every perturbation)")
    if args.eta is not None:
        sine, l1 = a.worst_case_error(args.eta)
        print(f"with |eta| <= {args.eta:g} m/s^2: steady sinusoid {sine:.4g} m at worst, any signal {l1:.4g} m at most")
    return 0


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    _check_outputs(args)

    mu_range = None
    if args.mu_range:
        vals = frictions(args.mu_range, "--mu-range")
        if len(vals) != 2:
            raise InputError(f"--mu-range {args.mu_range!r}: expected two numbers lo,hi")
        mu_range = vals
    if args.dask is not None:
        _dask_address(args.dask)
    res = monte_carlo(args.scenario, runs=args.runs, duration=args.duration, dt=args.dt,
                      uncertainty=args.uncertainty, eta=args.eta, workers=args.workers, seed=args.seed,
                      mu_range=mu_range, progress=not args.quiet, engine=args.engine, dask=args.dask)
    if args.csv:
        res.to_csv(args.csv)
    if args.plot and not res.all_diverged:
        res.plot(args.plot)
    print(res.summary())
    if res.all_diverged:
        raise SimulationError(f"all {res.runs} runs diverged (non-finite state or torque): no statistics")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    mus = frictions(args.mu)
    twice = sorted({m for m in mus if mus.count(m) > 1})
    if twice:
        raise InputError(f"--mu {show(args.mu)}: {', '.join(f'{m:g}' for m in twice)} given more than once; "
                         "each floor is validated once")
    if len(mus) > MAX_VALIDATE_MUS:
        raise InputError(f"--mu: {len(mus)} floors; at most {MAX_VALIDATE_MUS} (each takes minutes of MuJoCo runs)")
    duration = None if args.duration is None else in_range(args.duration, "--duration", 3.0, 600.0, unit="s")
    if args.mcap:
        require_mcap()
    if args.animate:
        check_animation_output(args.animate)
    v = write_validation(args.out, mus, duration, progress=not args.quiet, mcap=args.mcap)  # checks the folder before any run
    if args.animate:
        a = animate(v.animation_track(), args.animate)
        print(f"{a.path}: the skid-steer controller on MuJoCo at mu = {v.representative().mu:g}, {a.frames} frames")
    for engine in v.engines:
        for mu, ex, eb in v.model_errors(engine):
            print(f"mu = {mu:g}: skid_steer vs {engine}: x_G(2 s) {100 * ex:.2f} % (limit {STRAIGHT_TOL:.0%}), "
                  f"breakaway {100 * eb:.1f} % (limit {BREAKAWAY_TOL:.0%})")
    crit = v.controller_criteria()
    for rob, mu, m, ok in crit:
        print(f"mu = {mu:g}: skid-steer controller on {rob}: max |e| after 3 s {m['max_e_after_3s'] * 100:.2f} cm, "
              f"final {m['final_e'] * 100:.3f} cm, peak |tau| {m['peak_tau']:.3f} N m: {'met' if ok else 'NOT met'}")
    for mu, rob, m in v.manipulator:
        print(f"mu = {mu:g}: mobile manipulator on {rob}: gripper RMS |e| {m['gripper_rms_mm']:.2f} mm, "
              f"F RMS |e| {m['platform_rms_mm']:.2f} mm")
    stack_ok = _print_stack_runs(v.stack)
    good = v.passed() and all(ok for *_, ok in crit) and stack_ok
    print(f"validation written to {Path(args.out) / 'validate.md'} ({'criteria met' if good else 'criteria NOT met'})")
    if not good:
        raise SimulationError("the validation criteria are not met (see validate.md)")
    return 0


def _print_stack_runs(runs: list) -> bool:
    """A line per run of the stack (its figures and the criteria); whether every run met them."""
    good = True
    for r in runs:
        ok, why = criteria(r)
        good = good and ok
        m = r.metrics
        print(f"mu = {r.robot.mu:g}, the stack with {r.sensors} on {r.plant}: max |e| after 3 s "
              f"{1e3 * m['max_e_after_3s']:.1f} mm, final {1e3 * m['final_e']:.1f} mm, peak |V| {m['peak_volts']:.2f} V, "
              f"peak |I| {m['peak_current']:.2f} A: {why}")
    return good


def _cmd_stack(args: argparse.Namespace) -> int:
    mus = frictions(args.mu)
    duration = None if args.duration is None else in_range(args.duration, "--duration", 3.0, 600.0, unit="s")
    runs = int(in_range(args.runs, "--runs", 0, 100_000, lo_open=False))
    workers = int(in_range(args.workers, "--workers", 1, 256))
    if args.plant not in PLANTS:
        raise InputError(f"--plant {args.plant!r}: expected one of {', '.join(PLANTS)}")
    if args.mcap:
        require_mcap()
    rs, mc = write_stack_report(args.out, mus, runs=runs, duration=duration, plant=args.plant, workers=workers,
                                seed=args.seed, progress=not args.quiet, mcap=args.mcap)
    good = _print_stack_runs(rs)
    if mc is not None:
        print(f"Monte Carlo of {mc.seeds.size} robots: max |e| after 3 s, 95th percentile {1e3 * mc.percentile(95):.1f} mm")
    print(f"report written to {Path(args.out) / 'stack.md'} ({'criteria met' if good else 'criteria NOT met'})")
    if not good:
        raise SimulationError("the stack's criteria are not met (see stack.md)")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2), like every other bad input; a value such as
    ``-inf``, ``-1e3`` or ``-nan`` is a (negative) number, not an option."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str):
        self.exit(2, f"a4wd1: error: {_one_line(message)} (see {self.prog} --help)\n")


def _measured_std(text: str | None) -> dict[str, float] | None:
    """``--measured-std r=0.0005,L=0.003``: names to standard deviations (SI)."""
    return name_values(text, "--measured-std", "name=value[,name=value] (SI units)") if text else None


def _model_std(text: str | None) -> dict[str, float] | str | None:
    """``--model-std mujoco`` (the figures measured on MuJoCo robots) or ``mu=0.015,d=0.004``."""
    if not text or text == "mujoco":
        return text or None
    if "mujoco" in (piece.strip() for piece in text.split(",")):
        raise InputError(f"--model-std {text!r}: either 'mujoco' or figures name=value[,name=value], not both")
    return name_values(text, "--model-std", "'mujoco' or name=value[,name=value] (relative; m for d)")


def _cmd_identify(args: argparse.Namespace) -> int:
    est = write_identification_report(args.log, args.out, free=args.free, params_file=args.params,
                                      loss=args.loss, chunk=args.chunk, friction=args.friction,
                                      measured_std=_measured_std(args.measured_std),
                                      model_std=_model_std(args.model_std))
    print(est.markdown())
    print(f"report written to {Path(args.out) / 'identification.md'} ({est.seconds:.1f} s, {est.iterations} iterations)")
    return 0


def _cmd_excite(args: argparse.Namespace) -> int:
    out = check_output(args.out, suffixes=(".csv",))
    duration = in_range(args.duration, "--duration", 1.0, 3600.0, unit="s")
    area = tuple(float(a) for a in args.area.split(",")) if args.area else (2.0, 2.0)
    if len(area) != 2:
        raise InputError(f"--area {args.area!r}: expected two lengths in metres, e.g. 2,2")
    if args.naive:
        plan = naive_plan(duration)
    else:
        plan = design_plan(duration, free=tuple(f.strip() for f in args.free.split(",") if f.strip()),
                           area=area, candidates=args.candidates, seed=args.seed, refine=args.refine,
                           progress=None if args.quiet else print)
    atomic_write_text(out, plan.csv())
    print(f"{plan.name}: {len(plan.t)} samples, written to {out}")
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    with ReportFolder(args.out, (TUNE_REPORT,)) as rep:  # checked before the search
        md = report_markdown(tune(args.evals))
        rep.write_text(TUNE_REPORT, md)
        rep.commit()
    print(md)
    return 0


def _cmd_manipulator(args: argparse.Namespace) -> int:
    duration = in_range(args.duration, "--duration", 6.0, 600.0, unit="s", lo_open=False)

    task = GripperTask(**{k: getattr(args, k) for k in ("reach", "height", "radius", "sweep", "period", "pitch")})
    mu = None if args.mu is None else friction(args.mu, "--mu")
    robot = ManipulatorParams.paper() if mu is None else ManipulatorParams.paper().replace(mu=mu)
    dt = whole_body_step(robot, args.dt)  # a step beyond RK4's limit on this floor: refused before any work
    if args.animate:
        check_animation_output(args.animate)
    print(f"whole-body model: RK4 step {dt:g} s" + ("" if args.dt is not None else
          f" (the default on a floor of mu = {robot.platform.mu:g}: h |lambda| <= 2 on the friction's fastest mode)"))
    if args.mcap:
        require_mcap()
    token = STEP.set(dt)
    try:
        runs = write_report(args.out, duration, mujoco=not args.no_mujoco, task=task, mu=mu, servos=not args.no_servos,
                            mcap=args.mcap)
    finally:
        STEP.reset(token)
    for name, r in runs.items():
        m = r.metrics()
        print(f"{r.label or name}: " + ", ".join(f"{h} {m[k]:.2f}" for k, h in METRIC_NAMES[:4]))
    if args.animate:
        a = animate(runs[ANIMATED], args.animate, robot=robot)
        print(f"{a.path}: the run {ANIMATED!r}, {a.frames} frames")
    print(f"report written to {Path(args.out) / 'manipulator.md'}")
    return 0


def _cmd_fmu(args: argparse.Namespace) -> int:
    names = None
    if args.only:
        names = [n.strip() for n in args.only.split(",") if n.strip()]
        unknown = [n for n in names if n not in FMUS]
        if unknown or not names:
            raise InputError(f"--only {args.only!r}: expected FMU names among {', '.join(FMUS)}")
    versions, kinds = parse_versions(args.fmi), parse_kinds(args.kind)
    for (name, version), path in build_all(args.out, names, versions, kinds).items():
        print(f"{name} (FMI {version}): {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="a4wd1", description="A4WD1 mobile manipulator: simulate the paper's tests with the generated code.")
    sub = ap.add_subparsers(dest="command", required=True)

    sub.add_parser("list", help="list the scenarios").set_defaults(func=_cmd_list)

    s = sub.add_parser("simulate", help="simulate one scenario")
    s.add_argument("--scenario", default="test3")
    s.add_argument("--duration", type=float, help="simulated time [s] (default: the scenario's)")
    s.add_argument("--dt", type=float, help="step / sample time [s] (default 0.001)")
    s.add_argument("--method", default="rk4", help="rk4 (generated fixed-step loop) or cvodes (adaptive)")
    s.add_argument("--backend", default="c", help="c (compiled generated C) or casadi (CasADi VM)")
    s.add_argument("--params", type=FILE, help="TOML file whose [robot] table overrides the paper preset (SI)")
    s.add_argument("--controller-params", type=FILE, help="TOML file for the controller's model (default: the plant's)")
    s.add_argument("--plant", help="plant model: paper (lumped K of eq. 39), rigid_body or skid_steer (default: the scenario's)")
    s.add_argument("--controller-model", help="the model the controller's torque law uses: paper or rigid_body "
                   "(default: the scenario's)")
    s.add_argument("--mu", type=float, help=f"floor friction coefficient of a skid_steer plant (default {MU_ESTIMATE:g})")
    s.add_argument("--csv", type=FILE, help="write the samples to this CSV file")
    s.add_argument("--plot", type=FILE, help="write the figure to this PNG file")
    s.add_argument("--mcap", type=FILE, metavar="FILE", help="write the run as MCAP with ROS 2 messages to this .mcap "
                   "file (torques, ideal encoders and gyro, the truth, F; docs/logs.md)")
    s.add_argument("--animate", type=FILE, metavar="FILE",
                   help="write the run's animation to this .gif (or .mp4 where ffmpeg is installed)")
    s.add_argument("--progress", action="store_true", help="show a progress bar")
    s.add_argument("--force", action="store_true", help="replace read-only output files")
    s.set_defaults(func=_cmd_simulate)

    an = sub.add_parser("animate", help="a run you can watch: the robot from above (and the arm's side view) as a GIF or MP4")
    an.add_argument("run", help="the run's CSV (a4wd1 simulate --csv; the arm's joints psi, alpha, beta, gamma if present) "
                    "or MCAP (a run written by --mcap; docs/logs.md)")
    an.add_argument("--out", required=True, help="the animation: .gif, or .mp4 where ffmpeg is installed")
    an.add_argument("--fps", type=int, default=15, help="frames per second of playback (default 15)")
    an.add_argument("--speed", type=float, default=1.0, help="seconds of the run per second of playback (default 1)")
    an.add_argument("--width", type=int, default=480, help="the frames' width [px] (default 480)")
    an.add_argument("--force", action="store_true", help="replace read-only output files")
    an.set_defaults(func=_cmd_animate)

    r = sub.add_parser("report", help="every paper test: figures and the claimed-vs-measured table")
    r.add_argument("--out", default="out/report", type=FOLDER)
    r.add_argument("--backend", default="c")
    r.add_argument("--progress", action="store_true")
    r.add_argument("--force", action="store_true", help="replace read-only output files")
    r.set_defaults(func=_cmd_report)

    g = sub.add_parser("gains", help="linearised poles and Routh-Hurwitz verdict of an NPID gain set")
    for name in ("kp", "kd", "ki", "gamma"):
        g.add_argument(f"--{name}", type=float, required=True)
    g.add_argument("--eta", type=float, help="a perturbation bound [m/s^2]: print the worst-case errors it allows")
    g.set_defaults(func=_cmd_gains)

    m = sub.add_parser("montecarlo", help="robustness study over sampled plants and perturbations, on all cores")
    m.add_argument("--scenario", default="test4")
    m.add_argument("--runs", type=int, default=1000)
    m.add_argument("--duration", type=float, default=20.0)
    m.add_argument("--dt", type=float, default=None, help="RK4 step [s] (default: the scenario's; smaller on a skid_steer plant)")
    m.add_argument("--mu-range", help="sample a skid_steer plant's mu uniformly in lo,hi (e.g. 0.3,1.0)")
    m.add_argument("--uncertainty", type=float, default=0.2, help="relative spread of the plant parameters (uniform +/-)")
    m.add_argument("--eta", type=float, default=None, help="bound of the random perturbation [m/s^2] (default: the scenario's)")
    m.add_argument("--workers", type=int, default=None,
                   help="worker processes or threads (default: all cores; with --dask local, its processes)")
    m.add_argument("--engine", default="auto", help="processes, threads or dask (default: processes on more "
                   "than one worker, threads for one or for a scenario with Python functions)")
    m.add_argument("--dask", help="run on a Dask cluster: its scheduler's address (tcp://host:8786) or 'local'")
    m.add_argument("--seed", type=int, default=0)
    m.add_argument("--csv", type=FILE)
    m.add_argument("--plot", type=FILE)
    m.add_argument("--quiet", action="store_true")
    m.add_argument("--force", action="store_true", help="replace read-only output files")
    m.set_defaults(func=_cmd_montecarlo)
    v = sub.add_parser("validate", help="every model and controller against the same robot in MuJoCo and Drake: report + figures")
    v.add_argument("--out", default="out/validate", type=FOLDER)
    v.add_argument("--mu", default="0.3,0.6,1.0", help="floor friction coefficients, comma-separated")
    v.add_argument("--duration", default=None, type=float, help="closed-loop runs [s] (default: each path's own: 20 s, 30 s)")
    v.add_argument("--mcap", action="store_true", help="write each run as MCAP with ROS 2 messages into --out too "
                   "(track_*.mcap, stack_*.mcap; docs/logs.md)")
    v.add_argument("--animate", type=FILE, metavar="FILE",
                   help="also write an animation (.gif, or .mp4 where ffmpeg is installed) of one run: the skid-steer "
                   "controller on the MuJoCo robot along Test 2's ellipse, on the first --mu")
    v.add_argument("--quiet", action="store_true")
    v.add_argument("--force", action="store_true", help="replace read-only output files")
    v.set_defaults(func=_cmd_validate)

    st = sub.add_parser("stack", help="the robot's own stack (voltages, sensors, estimator, 100 Hz) on drawn robots "
                        "in MuJoCo: each floor and sensor preset, and a Monte Carlo")
    st.add_argument("--out", default="out/stack", type=FOLDER)
    st.add_argument("--mu", default="0.3,0.6,1.0", help="floor friction coefficients, comma-separated")
    st.add_argument("--runs", default=0, type=int, help="robots of the Monte Carlo (default 0: none; 200 for the README's)")
    st.add_argument("--plant", default="mujoco", help="mujoco (default) or model (the generated skid-steer model in volts)")
    st.add_argument("--duration", default=None, type=float, help="each run [s] (default Test 2's 20 s)")
    st.add_argument("--workers", default=2, type=int, help="worker processes of the Monte Carlo")
    st.add_argument("--seed", default=0, type=int, help="the first robot's seed of the Monte Carlo")
    st.add_argument("--mcap", action="store_true", help="write each run as MCAP with ROS 2 messages into --out too "
                   "(stack_mu<mu>_<sensors>.mcap; docs/logs.md)")
    st.add_argument("--quiet", action="store_true")
    st.add_argument("--force", action="store_true", help="replace read-only output files")
    st.set_defaults(func=_cmd_stack)

    f = sub.add_parser("fmu", help="build FMI 2 and FMI 3 FMUs (model exchange and co-simulation) of every model "
                       "and of the paper's closed loop")
    f.add_argument("--out", default="out/fmu", help="folder; the FMUs go into its fmi2/ and fmi3/")
    f.add_argument("--only", help="comma-separated FMU names (default: all)")
    f.add_argument("--fmi", default="2,3", help="comma-separated FMI versions: 2, 3 (default: both)")
    f.add_argument("--kind", default="me,cs", help="comma-separated: me (model exchange), cs (co-simulation, "
                   "fixed-step RK4); default both, in one FMU")
    f.add_argument("--force", action="store_true", help="replace read-only output files")
    f.set_defaults(func=_cmd_fmu)

    mm = sub.add_parser("manipulator", help="the mobile manipulator: the gripper on a world path while the platform "
                        "tracks the ellipse, on the generated model and on MuJoCo: report + figures")
    mm.add_argument("--out", default="out/manipulator", type=FOLDER)
    mm.add_argument("--duration", default=20.0, type=float, help="each run [s]")
    mm.add_argument("--no-mujoco", action="store_true", help="only the generated model's runs")
    mm.add_argument("--no-servos", action="store_true", help="without the runs whose arm is driven by its servos "
                    "at 50 Hz (run with the sampled runs, not with --no-mujoco)")
    mm.add_argument("--mu", type=float, help=f"the floor's friction coefficient (default {MU_ESTIMATE:g}; "
                    f"the controller's estimate stays {MU_ESTIMATE:g})")
    mm.add_argument("--dt", type=float, help="RK4 step of the whole-body model's runs [s] (default: a round step within "
                    "RK4's stability limit for the floor's friction; a step beyond it is refused)")

    g0 = GripperTask()  # the flags' defaults are the task's
    mm.add_argument("--reach", type=float, default=g0.reach, help="the circle's centre ahead of F [m]")
    mm.add_argument("--height", type=float, default=g0.height, help="the circle's centre above the floor [m]")
    mm.add_argument("--radius", type=float, default=g0.radius, help="the circle's radius [m] (0: the arm still)")
    mm.add_argument("--sweep", type=float, default=g0.sweep, help="the sideways sweep's amplitude [m]")
    mm.add_argument("--period", type=float, default=g0.period, help="the circle's period [s]")
    mm.add_argument("--pitch", type=float, default=g0.pitch, help="the tool's pitch [rad]")
    mm.add_argument("--mcap", action="store_true", help="write each run as MCAP with ROS 2 messages into --out too "
                   "(manipulator_<run>.mcap; docs/logs.md)")
    mm.add_argument("--animate", type=FILE, metavar="FILE",
                    help=f"also write an animation (.gif, or .mp4 where ffmpeg is installed) of one run: {ANIMATED!r} "
                    "(the whole-body model, the arm's reaction compensated)")
    mm.add_argument("--force", action="store_true", help="replace read-only output files")
    mm.set_defaults(func=_cmd_manipulator)

    ide = sub.add_parser("identify", help="fit the skid-steer model's free parameters to a robot's log (CSV or MCAP)")
    ide.add_argument("--log", required=True, help="the log: .csv (docs/logs.md's columns) or .mcap")
    ide.add_argument("--free", default=",".join(DEFAULT_FREE), help="the parameters to fit, comma-separated (contract names)")
    ide.add_argument("--params", help="TOML file whose [robot] table gives the measured parameters (SI)")
    ide.add_argument("--measured-std", default=None,
                     help="the measured parameters' standard deviations, e.g. r=0.0005,L=0.003 (SI): held at "
                          "their values, their spread widens the intervals")
    ide.add_argument("--model-std", default=None,
                     help="the model's own error in the intervals: 'mujoco' (measured on MuJoCo robots, "
                          "docs/identification.md) or figures, e.g. mu=0.015,yaw_inertia=0.03,d=0.004 (relative; m "
                          "for an offset)")
    ide.add_argument("--loss", default="l2", choices=("l2", "huber"), help="huber: robust to outliers")
    ide.add_argument("--chunk", type=float, default=0.5, help="shooting interval [s]")
    ide.add_argument("--friction", default="regularized", choices=("regularized", "bristle"),
                     help="the friction law the model is stepped with (bristle: with stiction, the preset's constants)")
    ide.add_argument("--out", default="out/identify", help="report folder")
    ide.set_defaults(func=_cmd_identify)
    ex = sub.add_parser("excite", help="a voltage program that makes the free parameters identifiable (D-optimal)")
    ex.add_argument("--duration", type=float, default=60.0, help="length of the program [s]")
    ex.add_argument("--free", default=",".join(DEFAULT_FREE), help="the parameters to make identifiable")
    ex.add_argument("--area", default="2,2", help="the floor area the robot must stay in, 'X,Y' in metres")
    ex.add_argument("--candidates", type=int, default=8, help="multisine programs scored")
    ex.add_argument("--seed", type=int, default=0, help="seed of the candidates")
    ex.add_argument("--refine", type=int, default=16, help="steps of the local search that improves the best candidate")
    ex.add_argument("--naive", action="store_true", help="write the naive program (straight runs and spins)")
    ex.add_argument("--quiet", action="store_true", help="no progress lines")
    ex.add_argument("--out", default="plan.csv", help="the program as CSV (t, V_R, V_L)")
    ex.set_defaults(func=_cmd_excite)
    t = sub.add_parser("tune", help="tune the skid-steer controller's gains on the generated dynamics, robust over mu")
    t.add_argument("--evals", type=int, default=200, help="objective evaluations (3 closed-loop runs each)")
    t.add_argument("--out", default="out/tune", type=FOLDER)
    t.add_argument("--force", action="store_true", help="replace read-only output files")
    t.set_defaults(func=_cmd_tune)
    return ap


def _one_line(text: object) -> str:
    return " ".join(str(text).split()) or "(no message)"


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised so that the stack unwinds (and temporary files are removed) as on Ctrl-C."""


def _terminate(signum, frame):
    raise Terminated


def _safe_text_streams() -> None:
    """Make stdout and stderr write any character: one their encoding lacks becomes an escape."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.reconfigure(errors="backslashreplace")  # type: ignore[union-attr]
        except (AttributeError, ValueError, OSError):  # not a text file of the io module (a test's buffer)
            pass


def _drop_stdout() -> None:
    """The reader of stdout is gone: send what is still buffered to /dev/null, so that nothing
    fails again when the interpreter flushes it at exit."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (AttributeError, ValueError, OSError):
        pass


#: the exit status when the output's reader went away (128 + SIGPIPE, as a shell reports it)
BROKEN_PIPE = 141


def main(argv: list[str] | None = None) -> int:
    import signal

    _safe_text_streams()
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit:  # --help, or a usage error: what went to stdout must reach its reader now
            sys.stdout.flush()
            raise
    except BrokenPipeError:  # --help into a closed pipe
        _drop_stdout()
        return BROKEN_PIPE
    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread (an embedding program): leave signals alone
        pass
    token = OVERWRITE.set(bool(getattr(args, "force", False)))
    try:
        try:
            code = int(args.func(args))
            sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
            return code
        finally:
            if PROGRESS_OPEN[0]:  # end the progress bar's line before any message
                sys.stderr.write("\n")
                PROGRESS_OPEN[0] = False
    except BrokenPipeError:
        _drop_stdout()
        return BROKEN_PIPE
    except InputError as exc:
        print(f"a4wd1: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except (SimulationError, StaleArtifactError) as exc:
        print(f"a4wd1: failed: {_one_line(exc)}", file=sys.stderr)
        return 1
    except Terminated:
        print("a4wd1: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("a4wd1: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print("a4wd1: failed: out of memory; shorten the run (duration, runs) or raise dt", file=sys.stderr)
        return 1
    finally:
        OVERWRITE.reset(token)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
