"""Closed-loop simulation with the generated functions.

``rk4``: the generated ``rk4_chunk`` runs a block of fixed RK4 steps per call, a loop inside
the generated code (one Python call per 500 steps, not per step). ``cvodes``: CasADi's CVODES
integrator on the generated ``closed_loop`` (CasADi VM, whose derivatives CVODES uses).
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import signal
import sys
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from .artifacts import Functions, load
from .engine import (
    Progress,
    pad_rows,
    rk4_run,
    rk4_run_signals,
    signal_chunk,
    step_inputs,
)
from .errors import InputError, SimulationError
from .iohelpers import atomic_write_text
from .logs import RobotLog, Tracking, from_states, write_mcap
from .native import evaluate, native_function
from .params import Params
from .plan import (  # noqa: F401 - re-exported
    DET_PHI_MIN,
    METHODS,
    TAU_LIMIT,
    RunPlan,
    closed_loop_start,
    initial_state,
    plan_run,
    runs_own_controller,
)
from .scenarios import Scenario

CSV_COLUMNS = ("t", "x_G", "y_G", "theta", "phi_R", "phi_L", "dphi_R", "dphi_L",
               "x_F", "y_F", "x_d", "y_d", "e1", "e2", "tau_R", "tau_L")
#: the CSV of a skid-steer plant: its state (theta and its rate included) and each wheel's slip speed
SKID_CSV_COLUMNS = ("t", "x_G", "y_G", "theta", "phi_R", "phi_L", "dx_G", "dy_G", "dtheta", "dphi_R", "dphi_L",
                    "x_F", "y_F", "x_d", "y_d", "e1", "e2", "tau_R", "tau_L",
                    "slip_RF", "slip_RR", "slip_LF", "slip_LR")


@dataclass(frozen=True)
class SimResult:
    """A simulated run, one row per sample.

    Attributes
    ----------
    t : (N,) s
    x : (N, 6) state [x_G, y_G, phi_R, phi_L, dphi_R, dphi_L]; on the skid-steer plant (N, 10)
        [x_G, y_G, theta, phi_R, phi_L, dx_G, dy_G, dtheta, dphi_R, dphi_L]
    z : (N, 2) NPID integral state
    y : (N, 2) front point F of the plant [m]
    y_d : (N, 2) desired output [m]
    e : (N, 2) tracking error y - y_d [m]
    tau : (N, 2) controller torques [N m]
    slip : (N, 4) or None
        Skid-steer plant only: each wheel's slip speed |s| (RF, RR, LF, LR) [m/s].
    """

    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    y: np.ndarray
    y_d: np.ndarray
    e: np.ndarray
    tau: np.ndarray
    scenario: Scenario
    method: str
    backend: str
    plant: Params
    controller: Params

    @cached_property
    def slip(self) -> np.ndarray | None:
        """Skid-steer plant: each wheel's slip speed |s| (RF, RR, LF, LR) [m/s], (N, 4); else None."""
        if self.plant.CONSTRAINED:
            return None
        return slip_speeds(self.x, self.plant, self.backend)

    @property
    def theta(self) -> np.ndarray:
        """Heading [rad]: theta = c (phi_R - phi_L) on the constraints, a coordinate without them."""
        if not self.plant.CONSTRAINED:
            return self.x[:, 2]
        return self.plant.c * (self.x[:, 2] - self.x[:, 3])

    @property
    def columns(self) -> tuple[str, ...]:
        return CSV_COLUMNS if self.plant.CONSTRAINED else SKID_CSV_COLUMNS

    @property
    def error_norm(self) -> np.ndarray:
        return np.hypot(self.e[:, 0], self.e[:, 1])

    def settling_time(self, tol: float) -> float:
        """First time after which ``|e(t)|`` stays below ``tol`` [m]; ``inf`` if it never does."""
        above = np.nonzero(self.error_norm >= tol)[0]
        if above.size == 0:
            return float(self.t[0])
        last = above[-1]
        return math.inf if last == self.t.size - 1 else float(self.t[last + 1])

    def table(self) -> np.ndarray:
        """The CSV's columns (:attr:`columns`) as one (N, 16) array, (N, 23) on the skid-steer plant."""
        if not self.plant.CONSTRAINED and self.slip is not None:
            return np.column_stack([self.t, self.x, self.y, self.y_d, self.e, self.tau, self.slip])
        return np.column_stack([self.t, self.x[:, :2], self.theta, self.x[:, 2:], self.y, self.y_d, self.e, self.tau])

    def skid_states(self) -> np.ndarray:
        """The state in the skid-steer layout (N, 10): on a no-slip plant theta = c (phi_R - phi_L),
        dtheta = c (dphi_R - dphi_L) and G moves along the heading at r (dphi_R + dphi_L) / 2."""
        if not self.plant.CONSTRAINED:
            return np.array(self.x, dtype=float)
        x = self.x
        th = self.theta
        v = self.plant.r * (x[:, 4] + x[:, 5]) / 2
        return np.column_stack([x[:, 0], x[:, 1], th, x[:, 2], x[:, 3], v * np.cos(th), v * np.sin(th),
                                self.plant.c * (x[:, 4] - x[:, 5]), x[:, 4], x[:, 5]])

    def robot_log(self) -> RobotLog:
        """The run as a :class:`~a4wd1_codegen.logs.RobotLog`: the torques, ideal sensors on the true
        states (:func:`~a4wd1_codegen.logs.from_states`) and the truth; the rows up to the first
        non-finite state (a run that diverged)."""
        x = self.skid_states()
        ok = np.isfinite(x).all(axis=1) & np.isfinite(self.tau).all(axis=1)
        n = int(np.argmin(ok)) if not ok.all() else ok.size
        return from_states(self.t[:n], x[:n], self.tau[:n], "torque",
                           meta={"command": "simulate", "scenario": self.scenario.name, "plant": self.plant.MODEL,
                                 "controller": self.controller.MODEL, "method": self.method, "backend": self.backend})

    def to_mcap(self, path: str) -> None:
        """Write the run as MCAP (:meth:`robot_log`, F and its reference)."""
        log = self.robot_log()
        write_mcap(log, path, Tracking(self.y[:log.n], self.y_d[:log.n]))

    def to_csv(self, path: str) -> None:
        """Write the CSV (columns :data:`CSV_COLUMNS`) atomically."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.columns)
        for row in self.table():
            w.writerow([f"{v:.10g}" for v in row])
        atomic_write_text(path, buf.getvalue())


def slip_speeds(X: np.ndarray, plant: Params, backend: str = "c") -> np.ndarray:
    """|s| of each wheel (N, 4) at the skid-steer states ``X`` (N, 10), by the generated
    ``slip_speeds_chunk`` (called on whole chunks; the last one padded)."""
    F = load(backend, model=plant.MODEL)
    f = F["slip_speeds_chunk"]
    chunk = f.size2_in(0)
    n = X.shape[0]
    n_pad = -(-n // chunk) * chunk
    Xp = np.zeros((n_pad, X.shape[1]))
    Xp[:n] = X
    out = np.empty((n_pad, 4))
    p = plant.as_vector()
    if backend == "c":
        fn = native_function("slip_speeds_chunk", plant.MODEL)
        for k in range(0, n_pad, chunk):
            fn([Xp[k:k + chunk], p], [out[k:k + chunk]])
    else:
        for k in range(0, n_pad, chunk):
            out[k:k + chunk] = np.asarray(f(Xp[k:k + chunk].T, p)).T
    return out[:n]


def _positive_finite(name: str, value: Any) -> float:
    if isinstance(value, (bool, str, bytes, complex)):
        raise InputError(f"{name} = {value!r}: must be a number")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} = {value!r}: must be a number") from None
    if not math.isfinite(v) or v <= 0:
        raise InputError(f"{name} = {value!r}: must be finite and > 0")
    return v


def simulate(
    scenario: str | Scenario | RunPlan = "test3",
    *,
    duration: float | None = None,
    dt: float | None = None,
    method: str = "rk4",
    backend: str = "c",
    params: Params | None = None,
    controller_params: Params | None = None,
    x0: Any = None,
    tau_limit: float = TAU_LIMIT,
    progress: bool = False,
    functions: Functions | None = None,
) -> SimResult:
    """Simulate a scenario in closed loop.

    Parameters
    ----------
    scenario : str, Scenario or RunPlan
        A name from :data:`a4wd1_codegen.scenarios.SCENARIOS`, a :class:`Scenario`, or a run
        resolved by :func:`a4wd1_codegen.plan.plan_run` (then the other arguments but
        ``progress`` are the plan's).
    duration, dt : float, optional
        Simulated time and step [s] (defaults: the scenario's). ``rk4`` takes
        ``ceil(duration/dt)`` steps of exactly ``dt``; ``cvodes`` samples every ``dt``.
    method : {"rk4", "cvodes"}
    backend : {"c", "casadi"}
        The compiled generated C (its RK4 loop called through ctypes without copies, other
        calls through ``casadi.external``), or the CasADi VM.
    params, controller_params : Params, optional
        The plant's and the controller's model parameters (defaults: the scenario's; the
        controller defaults to the plant when both use the same model). Their classes must
        match the scenario's ``plant_model`` and ``controller_model``.
    x0 : array, optional
        Initial ``x`` (6) or ``[x; z]`` (8); default: F on the path (plus the scenario's offset), at rest.
    tau_limit : float
        A run whose ``|tau|`` exceeds this [N m] stops with :class:`SimulationError`, as does
        a non-finite state; both name the time. ``det Phi = -r^2 f_G / L`` does not depend on
        the state, so a nearly singular Phi (below :data:`DET_PHI_MIN`) is refused before the run.

    Returns
    -------
    SimResult
        ``t, x, z, y, y_d, e, tau`` arrays, one row per sample.
    """
    if isinstance(scenario, RunPlan):
        plan = scenario
    else:
        plan = plan_run(scenario, duration=duration, dt=dt, method=method, backend=backend, params=params,
                        controller_params=controller_params, x0=x0, tau_limit=tau_limit, functions=functions)
    return run(plan, progress=progress)


def run(plan: RunPlan, progress: bool = False) -> SimResult:
    """Run a resolved plan (:func:`a4wd1_codegen.plan.plan_run`)."""
    scn, plant, ctrl, F, method = plan.scenario, plan.plant, plan.controller, plan.functions, plan.method
    p, pc, g = plant.as_vector(), ctrl.as_vector(), scn.gains.as_vector()
    xi0, h, n_steps, suffix, tau_limit = plan.xi0, plan.dt, plan.n_steps, plan.suffix, plan.tau_limit
    t = np.arange(n_steps + 1) * h
    bar = Progress(progress, n_steps * h, f"{scn.name} {method}")
    if method == "rk4":
        XI, tau, y, y_d = _run_rk4(F, scn, xi0, g, p, pc, h, n_steps, bar, suffix)
    else:
        XI = _run_cvodes(scn, xi0, g, p, pc, t, bar, suffix)
        ref = scn.trajectory.table(t)
        y_d = ref[:, :2]
        eta = scn.perturbation(t).T
        # the samples' torques and outputs: CasADi evaluations as long as the run, as interruptible
        tau = interruptible(lambda: np.asarray(F["closed_loop" + suffix].map(t.size)(XI.T, ref.T, eta, g, p, pc)[1])).T
        y = interruptible(lambda: np.asarray(F["output"].map(t.size)(XI[:, :plant.N_Q].T, p))).T
    _check_run(scn.name, t, XI, tau, tau_limit)
    nx = plant.n_state
    return SimResult(t=t, x=XI[:, :nx], z=XI[:, nx:], y=y, y_d=y_d, e=y - y_d, tau=tau, scenario=scn,
                     method=method, backend=F.backend, plant=plant, controller=ctrl)


def _check_run(name: str, t: np.ndarray, XI: np.ndarray, tau: np.ndarray, tau_limit: float) -> None:
    """Raise on the earliest failure of a run: a non-finite state or torque, or a torque beyond the
    limit. A NaN torque fails whatever the limit (it never compares greater than it)."""
    # the fast check: a non-finite state stays non-finite (the state is integrated, and the loops
    # fill the rest of a run that diverged with NaN), so the last row tells; the torques are
    # checked in one pass each (a sum is finite iff every entry is, or it overflowed)
    with np.errstate(all="ignore"):
        if math.isfinite(float(XI[-1].sum())) and math.isfinite(float(tau.sum())) and \
                max(float(tau.max()), -float(tau.min())) <= tau_limit:
            return
    finite = np.isfinite(XI).all(axis=1) & np.isfinite(tau).all(axis=1)
    with np.errstate(invalid="ignore"):
        over = np.abs(tau).max(axis=1) > tau_limit
    if finite.all() and not over.any():
        return
    k_bad = int(np.argmin(finite)) if not finite.all() else None
    k_over = int(np.argmax(over)) if over.any() else None
    if k_over is not None and (k_bad is None or k_over <= k_bad):
        raise SimulationError(f"{name}: runaway torque |tau| = {np.abs(tau[k_over]).max():.4g} N m > "
                              f"{tau_limit:g} N m at t = {t[k_over]:.4g} s")
    what = "state" if not np.isfinite(XI[k_bad]).all() else "torque"
    raise SimulationError(f"{name}: the {what} became non-finite at t = {t[k_bad]:.4g} s; if the step is too "
                          "large for the dynamics, use a smaller dt or method='cvodes'")


def _run_rk4(F: Functions, scn: Scenario, xi0: np.ndarray, g: np.ndarray, p: np.ndarray, pc: np.ndarray,
             h: float, n_steps: int, bar: Callable[[float], None], suffix: str
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """States, torques, outputs and desired outputs at every sample."""
    name = signal_chunk(F, scn, p, pc, suffix)
    refc, etac = scn.trajectory.signal(), scn.perturbation.signal()
    if name is not None and refc is not None and etac is not None:  # signal_chunk checked they exist
        XI, TAU, Y, YD = rk4_run_signals(F, name, refc, etac, xi0, g, p, pc, h, n_steps, bar)
        XI, TAU, Y, YD = XI[: n_steps + 1], TAU[: n_steps + 1], Y[: n_steps + 1], YD[: n_steps + 1]
        if np.isnan(TAU[-1, 0]) and np.all(np.isfinite(XI[-1])):  # the run ends with its last chunk
            _end_sample(F, scn, XI[-1], g, p, pc, suffix, n_steps * h, TAU, Y, YD)
        return XI, TAU, Y, YD
    chunk = F["rk4_chunk" + suffix].size2_in(1)
    # the inputs only at the times the user asked for; the last chunk is padded with its last row
    REF, ETA = (pad_rows(A, -(-n_steps // chunk) * chunk) for A in step_inputs(scn, 0.0, h, n_steps))
    XI, TAU, Y = rk4_run(F, REF, ETA, xi0, g, p, pc, h, n_steps, bar, suffix)
    XI, TAU, Y = XI[: n_steps + 1], TAU[: n_steps + 1], Y[: n_steps + 1]
    # the padded step after the run saw the last stage's inputs again, not those at the end
    TAU[-1] = Y[-1] = np.nan
    y_d = np.vstack([REF[:n_steps, 0:2], REF[n_steps - 1, 12:14]])  # y_d at t_k, and at the end of the last step
    if np.all(np.isfinite(XI[-1])):  # the last sample's torque and output
        _end_sample(F, scn, XI[-1], g, p, pc, suffix, n_steps * h, TAU, Y, None)
    return XI, TAU, Y, y_d


def _end_sample(F: Functions, scn: Scenario, xi: np.ndarray, g: np.ndarray, p: np.ndarray, pc: np.ndarray,
                suffix: str, t_end: float, TAU: np.ndarray, Y: np.ndarray, YD: np.ndarray | None) -> None:
    """The torque, output (and desired output) of the run's last sample, into the last rows."""
    ref_end = scn.trajectory.table(np.array([t_end])).reshape(-1)
    eta_end = scn.perturbation(np.array([t_end])).reshape(-1)
    TAU[-1] = evaluate(F, "closed_loop" + suffix, xi, ref_end, eta_end, g, p, pc)[1]
    Y[-1] = evaluate(F, "output", xi[:F["output"].size1_in(0)], p)[0]
    if YD is not None:
        YD[-1] = ref_end[:2]


def _run_cvodes(scn: Scenario, xi0: np.ndarray, g: np.ndarray, p: np.ndarray, pc: np.ndarray,
                t: np.ndarray, bar: Callable[[float], None], suffix: str = "",
                rtol: float = 1e-10, atol: float = 1e-10) -> np.ndarray:
    vm = load("casadi", model=scn.plant_model)
    ts = ca.MX.sym("t")
    xi = ca.MX.sym("xi", xi0.size)
    ode = vm["closed_loop" + suffix](xi, scn.trajectory.symbolic(ts), scn.perturbation.symbolic(ts), g, p, pc)[0]
    integ = ca.integrator("closed_loop_cvodes", "cvodes", {"x": xi, "t": ts, "ode": ode}, 0.0, t[1:].tolist(),
                          {"abstol": atol, "reltol": rtol, "max_num_steps": 1_000_000})
    X = interruptible(lambda: np.asarray(integ(x0=xi0)["xf"])).T  # the conversion of 10^6 columns too
    bar(float(t[-1]))
    return np.vstack([xi0, X])


def interruptible(call: Callable[[], Any]) -> Any:
    """``call()``, a long CasADi evaluation, interrupted by Ctrl-C or SIGTERM as the RK4 runs are
    between their chunks: the signal's own exception (KeyboardInterrupt, or the CLI's exit on
    SIGTERM) comes out, not a failed call.

    CasADi runs Python's signal handlers during its evaluations and turns what they raise into a
    failed call, with a line on stderr. Here the signal is noted, CasADi's line held back, and the
    handler that was in place run again once CasADi has returned."""
    caught: list[int] = []
    previous: dict[int, Any] = {}

    def note(signum, frame):
        caught.append(signum)
        raise KeyboardInterrupt  # ends CasADi's evaluation

    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            handler = signal.getsignal(sig)
            if callable(handler):  # a signal that kills the process needs no help
                signal.signal(sig, note)
                previous[sig] = handler
        except ValueError:  # not the main thread: signals are the main thread's
            pass
    held = io.StringIO()
    out = None
    try:
        with contextlib.redirect_stderr(held):
            try:
                out = call()
            except (RuntimeError, SystemError):  # CasADi's failed call, or its conversion cut short
                if not caught:
                    raise
    except KeyboardInterrupt:  # the note raised in Python, around or after CasADi's call
        if not caught:
            raise
    finally:
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, previous) if previous else None
        for number, handler in previous.items():  # a signal from here on waits for its own handler
            signal.signal(number, handler)
        if mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        if not caught:
            sys.stderr.write(held.getvalue())
    if caught:
        previous[caught[0]](caught[0], None)  # raises the exception the signal means here
        raise KeyboardInterrupt
    return out
