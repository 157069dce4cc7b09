"""Command-line interface: ``python -m a4wd1_codegen`` or ``a4wd1``.

Exit status: 0 on success, 2 on bad input (one line on stderr, no traceback), 1 when a run
fails (non-finite state, runaway torque) or the generated files are stale.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .checks import friction, frictions, in_range
from .contract import MU_ESTIMATE
from .engine import PROGRESS_OPEN
from .errors import InputError, SimulationError, StaleArtifactError
from .fmu import FMUS, build_all
from .gains import analyse
from .iohelpers import (
    FIGURE_FORMATS,
    OVERWRITE,
    atomic_write_text,
    check_output,
    prepare_folder,
)
from .manipulator import STEP, GripperTask, ManipulatorParams, whole_body_step
from .plan import plan_run
from .plots import plot_run
from .scenarios import SCENARIOS
from .simulate import simulate
from .studies.manipulator_report import METRIC_NAMES, write_report
from .studies.montecarlo import monte_carlo
from .studies.report import run_report, table_markdown
from .studies.tuning import report_markdown, tune
from .studies.validate import BREAKAWAY_TOL, STRAIGHT_TOL, write_validation


def _cmd_list(args: argparse.Namespace) -> int:
    width = max(len(n) for n in SCENARIOS)
    for name, scn in SCENARIOS.items():
        print(f"{name:<{width}}  {scn.description}")
    return 0


def when(t: float) -> str:
    """``at 2.31 s``, or ``never`` for a run that does not settle."""
    return "never" if math.isinf(t) else f"at {t:.2f} s"


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse unwritable output paths before any work (CSV: any name; figures: .png, .pdf, .svg)."""
    if getattr(args, "csv", None):
        check_output(args.csv)
    if getattr(args, "plot", None):
        check_output(args.plot, suffixes=tuple(FIGURE_FORMATS))


def _cmd_simulate(args: argparse.Namespace) -> int:
    _check_outputs(args)

    plan = plan_run(args.scenario, duration=args.duration, dt=args.dt, method=args.method, backend=args.backend,
                    params_file=args.params, controller_params_file=args.controller_params, plant_model=args.plant,
                    controller_model=args.controller_model, mu=args.mu)
    res = simulate(plan, progress=args.progress or plan.duration > 60)
    if args.csv:
        res.to_csv(args.csv)
    if args.plot:
        plot_run(res, args.plot)
    en = res.error_norm
    print(f"{res.scenario.name}: {res.t[-1]:.3f} s simulated ({res.method}, {res.backend}), "
          f"max |e| = {en.max() * 1e3:.2f} mm, final |e| = {en[-1] * 1e3:.3f} mm, "
          f"settles to 1 cm {when(res.settling_time(0.01))}")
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
    duration = None if args.duration is None else in_range(args.duration, "--duration", 3.0, 600.0, unit="s")
    v = write_validation(args.out, mus, duration, progress=not args.quiet)  # checks the folder before any run
    for mu, ex, eb in v.model_errors():
        print(f"mu = {mu:g}: skid_steer vs MuJoCo: x_G(2 s) {100 * ex:.2f} % (limit {STRAIGHT_TOL:.0%}), "
              f"breakaway {100 * eb:.1f} % (limit {BREAKAWAY_TOL:.0%})")
    crit = v.controller_criteria()
    for rob, mu, m, ok in crit:
        print(f"mu = {mu:g}: skid-steer controller on {rob}: max |e| after 3 s {m['max_e_after_3s'] * 100:.2f} cm, "
              f"final {m['final_e'] * 100:.3f} cm, peak |tau| {m['peak_tau']:.3f} N m: {'met' if ok else 'NOT met'}")
    for mu, rob, m in v.manipulator:
        print(f"mu = {mu:g}: mobile manipulator on {rob}: gripper RMS |e| {m['gripper_rms_mm']:.2f} mm, "
              f"F RMS |e| {m['platform_rms_mm']:.2f} mm")
    good = v.passed() and all(ok for *_, ok in crit)
    print(f"validation written to {Path(args.out) / 'validate.md'} ({'criteria met' if good else 'criteria NOT met'})")
    if not good:
        raise SimulationError("the validation criteria are not met (see validate.md)")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2), like every other bad input."""

    def error(self, message: str):
        self.exit(2, f"a4wd1: error: {_one_line(message)} (see {self.prog} --help)\n")


def _cmd_tune(args: argparse.Namespace) -> int:
    out = prepare_folder(args.out)
    r = tune(args.evals)
    md = report_markdown(r)
    atomic_write_text(out / "tune.md", md)
    print(md)
    return 0


def _cmd_manipulator(args: argparse.Namespace) -> int:
    duration = in_range(args.duration, "--duration", 6.0, 600.0, unit="s", lo_open=False)

    task = GripperTask(**{k: getattr(args, k) for k in ("reach", "height", "radius", "sweep", "period", "pitch")})
    mu = None if args.mu is None else friction(args.mu, "--mu")
    robot = ManipulatorParams.paper() if mu is None else ManipulatorParams.paper().replace(mu=mu)
    dt = whole_body_step(robot, args.dt)  # a step beyond RK4's limit on this floor: refused before any work
    print(f"whole-body model: RK4 step {dt:g} s" + ("" if args.dt is not None else
          f" (the default on a floor of mu = {robot.platform.mu:g}: h |lambda| <= 2 on the friction's fastest mode)"))
    token = STEP.set(dt)
    try:
        runs = write_report(args.out, duration, mujoco=not args.no_mujoco, task=task, mu=mu)
    finally:
        STEP.reset(token)
    for name, r in runs.items():
        m = r.metrics()
        print(f"{r.label or name}: " + ", ".join(f"{h} {m[k]:.2f}" for k, h in METRIC_NAMES[:4]))
    print(f"report written to {Path(args.out) / 'manipulator.md'}")
    return 0


def _cmd_fmu(args: argparse.Namespace) -> int:
    names = None
    if args.only:
        names = [n.strip() for n in args.only.split(",") if n.strip()]
        unknown = [n for n in names if n not in FMUS]
        if unknown or not names:
            raise InputError(f"--only {args.only!r}: expected FMU names among {', '.join(FMUS)}")
    for name, path in build_all(args.out, names).items():
        print(f"{name}: {path}")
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
    s.add_argument("--params", help="TOML file whose [robot] table overrides the paper preset (SI)")
    s.add_argument("--controller-params", help="TOML file for the controller's model (default: the plant's)")
    s.add_argument("--plant", help="plant model: paper (lumped K of eq. 39), rigid_body or skid_steer (default: the scenario's)")
    s.add_argument("--controller-model", help="the model the controller's torque law uses: paper or rigid_body "
                   "(default: the scenario's)")
    s.add_argument("--mu", type=float, help=f"floor friction coefficient of a skid_steer plant (default {MU_ESTIMATE:g})")
    s.add_argument("--csv", help="write the samples to this CSV file")
    s.add_argument("--plot", help="write the figure to this PNG file")
    s.add_argument("--progress", action="store_true", help="show a progress bar")
    s.add_argument("--force", action="store_true", help="replace read-only output files")
    s.set_defaults(func=_cmd_simulate)

    r = sub.add_parser("report", help="every paper test: figures and the claimed-vs-measured table")
    r.add_argument("--out", default="out/report")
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
    m.add_argument("--csv")
    m.add_argument("--plot")
    m.add_argument("--quiet", action="store_true")
    m.add_argument("--force", action="store_true", help="replace read-only output files")
    m.set_defaults(func=_cmd_montecarlo)
    v = sub.add_parser("validate", help="every model and controller against the same robot in MuJoCo: report + figures")
    v.add_argument("--out", default="out/validate")
    v.add_argument("--mu", default="0.3,0.6,1.0", help="floor friction coefficients, comma-separated")
    v.add_argument("--duration", default=None, type=float, help="closed-loop runs [s] (default: each path's own: 20 s, 30 s)")
    v.add_argument("--quiet", action="store_true")
    v.add_argument("--force", action="store_true", help="replace read-only output files")
    v.set_defaults(func=_cmd_validate)

    f = sub.add_parser("fmu", help="build FMI 3 model-exchange FMUs of every model and of the paper's closed loop")
    f.add_argument("--out", default="out/fmu")
    f.add_argument("--only", help="comma-separated FMU names (default: all)")
    f.add_argument("--force", action="store_true", help="replace read-only output files")
    f.set_defaults(func=_cmd_fmu)

    mm = sub.add_parser("manipulator", help="the mobile manipulator: the gripper on a world path while the platform "
                        "tracks the ellipse, on the generated model and on MuJoCo: report + figures")
    mm.add_argument("--out", default="out/manipulator")
    mm.add_argument("--duration", default=20.0, type=float, help="each run [s]")
    mm.add_argument("--no-mujoco", action="store_true", help="only the generated model's runs")
    mm.add_argument("--mu", type=float, help=f"the floor's friction coefficient (default {MU_ESTIMATE:g}; the controller's estimate stays {MU_ESTIMATE:g})")
    mm.add_argument("--dt", type=float, help="RK4 step of the whole-body model's runs [s] (default 0.001, or smaller "
                    "where the floor's friction needs it; a step beyond RK4's stability limit is refused)")

    g0 = GripperTask()  # the flags' defaults are the task's
    mm.add_argument("--reach", type=float, default=g0.reach, help="the circle's centre ahead of F [m]")
    mm.add_argument("--height", type=float, default=g0.height, help="the circle's centre above the floor [m]")
    mm.add_argument("--radius", type=float, default=g0.radius, help="the circle's radius [m] (0: the arm still)")
    mm.add_argument("--sweep", type=float, default=g0.sweep, help="the sideways sweep's amplitude [m]")
    mm.add_argument("--period", type=float, default=g0.period, help="the circle's period [s]")
    mm.add_argument("--pitch", type=float, default=g0.pitch, help="the tool's pitch [rad]")
    mm.add_argument("--force", action="store_true", help="replace read-only output files")
    mm.set_defaults(func=_cmd_manipulator)

    t = sub.add_parser("tune", help="tune the skid-steer controller's gains on the generated dynamics, robust over mu")
    t.add_argument("--evals", type=int, default=200, help="objective evaluations (3 closed-loop runs each)")
    t.add_argument("--out", default="out/tune")
    t.add_argument("--force", action="store_true", help="replace read-only output files")
    t.set_defaults(func=_cmd_tune)
    return ap


def _one_line(text: str) -> str:
    return " ".join(str(text).split()) or "(no message)"


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised so that the stack unwinds (and temporary files are removed) as on Ctrl-C."""


def _terminate(signum, frame):
    raise Terminated


def main(argv: list[str] | None = None) -> int:
    import signal


    args = build_parser().parse_args(argv)
    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread (an embedding program): leave signals alone
        pass
    token = OVERWRITE.set(bool(getattr(args, "force", False)))
    try:
        try:
            return int(args.func(args))
        finally:
            if PROGRESS_OPEN[0]:  # end the progress bar's line before any message
                sys.stderr.write("\n")
                PROGRESS_OPEN[0] = False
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
