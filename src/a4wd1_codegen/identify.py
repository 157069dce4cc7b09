r"""Parameters from the robot's own log: the skid-steer model fitted to what its sensors read.

>>> est = identify(read_log("run.csv"), params=measured, measured_std={"r": 5e-4, "L": 3e-3})
>>> est.params, est.drive          # the fitted SkidSteerParams and DriveParams
>>> est.ci95["mu"], est.correlation, est.residual_rms, est.unidentifiable

**The fit.** Multiple shooting with a constrained Gauss-Newton (Levenberg-Marquardt) method on
the generated dynamics. The log is cut into shooting intervals of ``chunk`` seconds; each has its
own initial state, and continuity (each interval's end state equals the next one's start) is a
constraint of the step's linear system, so the fitted trajectory is one solution of the model
over each segment of the log. The unknowns are the intervals' initial states, the free parameters
and a gyro bias per segment. By default the free parameters are :data:`DEFAULT_FREE`: the floor's
mu and the slip speed ``v_s`` at which the regularized friction saturates (how far the model
creeps below breakaway, which the floor's contact sets: on MuJoCo multisine logs it came out at
0.2-0.5 mm/s, against the preset's 3 mm/s, and with it held at 3 mm/s mu and d came out 6 % and
1.2 cm off),
the yaw inertia, the mass centre's offset and the motors' constants. A free ``I_c`` is fitted
as the platform's own inertia about its mass centre plus ``m_c d^2``, so no value of d breaks the
parallel-axis bound. Each parameter stays within :data:`Z_MAX` steps of its start (a factor
e^5, or 5 cm for d); one that ends there is named in ``at_limit``.
The residuals are the sensors' (:class:`~a4wd1_codegen.sensors.SensorSpec`):

* each encoder count ``c`` against the model's wheel angle, ``(c + 1/2) 2 pi / cpr``;
* the gyro against the model's yaw rate plus the segment's bias;
* each pose fix against the model's pose **at the time it was taken** (``pose_time``).

The intervals' end-state defects are process noise of fixed standard deviations
(:data:`SIGMA_PROCESS`). Each channel is weighted by its residual RMS (never below the sensor's
own figure), re-estimated until it settles: the model never fits a real robot to the sensors' noise, and the weights then
state how well it does. ``loss="huber"`` down-weights residuals beyond three of their RMS
(iteratively reweighted), for logs with outliers (a bad fix, a slipping encoder).

**Why this method.** The skid-steer model is stiff: its friction law's slope gives modes near
10^4 1/s, which an explicit integrator must resolve with 0.1 ms steps (5000 per second of log).
The fit steps the model with :data:`SUBSTEPS` two-stage Radau IIA steps per sample (order 3,
L-stable: the stiff slip modes settle as they do on the robot), each solved by Newton's method
(CasADi's rootfinder) from a linearly implicit Euler pass; their sensitivities follow from the
implicit-function theorem at the solution. The step and its Jacobians are one CasADi function of
the committed ``forward_dynamics_volts`` (or ``forward_dynamics``, for a log of torques),
compiled to C on first use into the cache. Gauss-Newton on those sensitivities needs only first
derivatives, and its normal matrix is the Fisher information the confidence intervals come from.

**What comes out.** The estimates; 95 % intervals from the Fisher information (in each
parameter's log for a positive one, so the interval stays positive), with the residuals' own
RMS as the noise (the intervals widen when the model fits worse); the correlations; the residual
RMS per channel; and an identifiability report: the rank and condition of the free parameters'
Fisher information (each parameter scaled by its value), and every direction the log cannot
determine to :data:`UNIDENTIFIABLE_SPREAD` (one standard deviation of the relative change), named
by the parameters that make it up. A parameter the log cannot determine stays where it started
and is listed in ``unidentifiable``: it is never returned as if it had been measured.

**Measured parameters.** ``measured_std`` names given parameters with their measurements'
standard deviations (the radius to 0.5 mm, the track to 3 mm...). They are held at their values
("consider" parameters): the estimates are those of exact values, and each interval widens by
how far the measurements' spread moves the estimate, ``-H_ww^-1 H_wm`` at the optimum (the
Gauss-Newton matrix's blocks of the unknowns and the measured parameters). Fitting them as well,
each held by a prior of its spread, was tried: on MuJoCo logs the model's mismatch then pulled
them several spreads away (the masses by 7 %, f_G by 15 %) and the estimates grew worse.

**The model's own error.** The intervals above carry the sensors' noise, widened where the
residuals are not white, and the measured parameters' spread. A robot is not the model: where
its contact differs, the fit of even a perfect log lands off the truth by a bias that pulls the
same way through the whole log, and no statistic of the residuals widens the intervals for
that. ``model_std`` names reported figures (free parameters and the derived ``k_t/R`` and
``yaw_inertia``) with that error's standard deviation (relative, in log, for a positive figure,
a fraction of the value for the yaw inertia's symmetric interval; in its unit for an additive
parameter such as d): each interval widens by it in quadrature, and ``fit_ci95`` keeps the
intervals without it. How large it is must be measured against a robot whose truth is known:
``model_std="mujoco"`` gives :data:`MUJOCO_MODEL_STD`, measured on MuJoCo robots for the
default fit (docs/identification.md).
"""

from __future__ import annotations

import ctypes
import hashlib
import inspect
import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from threadpoolctl import threadpool_limits

from . import contract
from .artifacts import build_library, cache_dir, casadi_version, extra_cflags, load, manifest
from .bristle import BristleParams
from .checks import in_range, positive
from .drive import DriveParams
from .errors import InputError, SimulationError
from .estimator import Estimator, EstimatorNoise
from .logs import RobotLog
from .native import NativeFunction
from .params import YAW_INERTIA_NAMES, SkidSteerParams, yaw_inertia
from .sensors import SensorSpec

#: the free parameters by default: the floor's friction and the slip speed at which it saturates
#: (how far the regularized law creeps, which a floor's contact sets as much as its mu), the yaw
#: inertia, the mass centre's offset and the motors' torque constant and resistance (what a ruler
#: and a scale cannot give)
DEFAULT_FREE = ("mu", "v_s", "I_c", "d", "k_t", "R")
#: the models :func:`identify` fits
MODELS = ("skid_steer",)
#: the sizes of the model's parameter vector p and of the drive's pd
N_P, N_D = len(contract.SKID_PARAM_NAMES), len(contract.DRIVE_NAMES)
#: parameters that may take any sign or start at zero: they are fitted additively, in steps of
#: this size (the offsets in metres; the rolling resistance, 0 in the preset, in its own unit)
ADDITIVE = {"d": 0.01, "f_G": 0.01, "c_rr": 0.01}
#: how far the free parameters may go from their start, in their (log or additive) steps
Z_MAX = 5.0
#: a free I_c starts its own part, I_c - m_c d^2, at least at this fraction of I_c (a preset on the
#: parallel-axis bound has none to scale)
OWN_INERTIA_FLOOR = 1e-2
#: a direction of the free parameters whose relative standard deviation exceeds this is one the
#: log cannot determine
UNIDENTIFIABLE_SPREAD = 0.3
#: the free parameters' weak prior: one standard deviation of their (log or additive) change
PRIOR_SPREAD = 1.0
#: the sensors' channels, as the residuals name them
CHANNELS = ("encoder", "gyro", "pose_xy", "pose_theta")
#: the standard deviations of the process noise: the model's error over one shooting interval, as
#: a kick to each state at its end (x, y [m], theta, phi_R, phi_L [rad], their rates). They are
#: held, not estimated: estimated from the defects of a fit that has not yet converged, they grow
#: with its misfit and let the trajectory drift from the model (the fit then stalls away from the
#: truth); a fit of a log of the model itself ends with defects far below them
SIGMA_PROCESS = np.array([1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-2, 1e-2, 1e-2, 1e-1, 1e-1])
#: Radau IIA, two stages: the Butcher tableau's A (its second row is the step's weights)
RADAU_A = ((5.0 / 12.0, -1.0 / 12.0), (3.0 / 4.0, 1.0 / 4.0))
#: the Newton solve of a step has converged when the collocation residual is below this
STEP_TOLERANCE = 1e-9
#: Radau steps per sample of the log: the drive's current limit and its gear friction's sign change
#: bend the right-hand side sharply, and one 10 ms step then errs by millimetres over half a second
#: (2.5 ms steps: tens of micrometres; tests/runtime/test_identify.py)
SUBSTEPS = 4
#: a step whose Newton solve does not converge is taken as two halves, at most this many times over
MAX_HALVINGS = 6
#: threads that step the shooting intervals (the compiled step runs without the interpreter's lock)
THREADS = max(1, min(4, os.cpu_count() or 1))
#: substeps of the linearly implicit Euler pass that starts each step's Newton solve
PREDICTOR_STEPS = 6
#: the Gauss-Newton steps of a round whose noise figures are still being re-estimated end when a
#: step lowers the cost by less than this fraction of it; those of the last round, on the
#: settled figures, at FINAL_RTOL
ROUND_RTOL = 1e-3
FINAL_RTOL = 1e-6
#: the steps of the whole problem also end when PARAMETER_STEPS taken steps in a row have each
#: moved every free parameter by less than PARAMETER_STEP_TOL of its standard deviation (the
#: noise figures taken as white, at the start of the steps: smaller than the intervals'). What
#: the cost still loses then is mostly the intervals' states creeping: near the friction law's
#: sharp bend the damped steps take about half the decrease their linearization predicts, for
#: tens of steps at a few hundredths of a standard deviation. The parameters may still drift by a
#: part of their interval (docs/identification.md measures how much)
PARAMETER_STEP_TOL, PARAMETER_STEPS = 0.1, 3
#: the damping's growth on a refused step, and the least factor it shrinks by on a taken one
LM_UP, LM_DOWN = 10.0, 1.0 / 3.0
#: the intervals' robust (sandwich) covariance takes the log's parts in clusters of this many
#: shooting intervals (2 s of 0.5 s intervals), where it holds at least MIN_CLUSTERS of them
CLUSTER, MIN_CLUSTERS = 4, 10
#: the friction laws the fit steps: the regularized Coulomb law (the state of 10) or the bristle
#: law with stiction (``forward_dynamics*_bristle``: the state and each wheel's tread deflection, 18)
FRICTIONS = ("regularized", "bristle")
N_X = {"regularized": 10, "bristle": 18}
#: the process noise on each tread deflection over an interval [m] (a tenth of the sliding deflection)
SIGMA_BRISTLE = 1e-4
#: the compiler's flags for the step's C (about 1.1 MB with either law), by friction law: -O2,
#: where the step runs as fast as at -O3 and compiles in less time
STEP_CFLAGS = {law: ("-O2", "-std=c99", "-fPIC", "-shared") for law in ("regularized", "bristle")}
#: how the step's sensitivities solve their linear system, by friction law: expanded into the
#: generated C (the regularized law's 20 x 20 system), or a sparse QR at run time (the bristle
#: law's 36 x 36, whose expansion would be four fifths of the step's C, 5.9 MB in all, and run
#: slower: a sample of four steps takes 0.82 ms that way, 0.60 ms with the QR)
SENSITIVITY_SOLVE = {"regularized": "symbolic", "bristle": "qr"}
#: the generated forward dynamics the step integrates, by (the log's inputs, the friction law)
DYNAMICS = {("volts", "regularized"): "forward_dynamics_volts", ("torque", "regularized"): "forward_dynamics",
            ("volts", "bristle"): "forward_dynamics_volts_bristle", ("torque", "bristle"): "forward_dynamics_bristle"}
#: the figures :func:`identify` derives from the free parameters, by the parameters that bring each
DERIVED = {"k_t/R": ("k_t", "R"), "yaw_inertia": YAW_INERTIA_NAMES}
#: the model's own error on a MuJoCo robot, per reported figure (relative, in log; metres for d),
#: what ``model_std="mujoco"`` gives: the RMS error of the default free parameters' fit given
#: every other parameter exactly, over twenty robots that the identification study does not use
#: (seeds 101-120: ``python -m a4wd1_codegen.studies.identification --seeds $(seq -s, 101 120)
#: --exact-measurements --no-track --no-model-std``, its summary's "RMS" column and the line under
#: it; docs/identification.md). It holds for that fit only (:func:`mujoco_model_std_holds`)

MUJOCO_MODEL_STD = {"mu": 0.0117, "I_c": 1.46, "d": 0.0037, "k_t": 0.00236, "R": 0.0053, "k_t/R": 0.00544,
                    "yaw_inertia": 0.0225}


@dataclass
class Identification:
    """What :func:`identify` found.

    Attributes
    ----------
    params, drive : SkidSteerParams, DriveParams
        The given parameters with the free ones replaced by their estimates.
    free : tuple of str
        The fitted parameters' names (the contract's).
    estimate, start : dict
        The free parameters' estimates and the values the fit started from.
    ci95 : dict
        Each free parameter's 95 % interval ``(lo, hi)``.
    std : dict
        Each free parameter's standard deviation (at the estimate, linearized; with the model's
        own error where ``model_std`` names the parameter).
    correlation : np.ndarray
        The free parameters' correlation matrix, in ``free``'s order (of the sensors' noise and
        the measured parameters' spread: the model's own error is given per figure, without
        correlations).
    residual_rms : dict
        The residuals' RMS per channel (:data:`CHANNELS`; rad, rad/s, m, rad).
    unidentifiable : list of str
        The free parameters the log cannot determine (each alone, or in a combination that the
        report names).
    identifiability : dict
        ``rank``, ``condition``, and ``directions``: each direction of the scaled Fisher
        information with its relative standard deviation and its make-up by name.
    derived : dict
        Figures computed from the free ones, with 95 % intervals: ``k_t/R`` where the torque
        constant or the resistance is free (the motors' torque per volt at stall), and
        ``yaw_inertia`` where a parameter of it is free (the robot's yaw inertia about G,
        :attr:`SkidSteerParams.yaw_inertia`; with ``d`` free the log determines it, not ``I_c``
        alone, which is about 1 % of it).
    gyro_bias : list of float
        The gyro bias of each segment [rad/s].
    iterations, seconds : int, float
        Gauss-Newton iterations and the fit's wall time.
    t, states : np.ndarray
        The log's times and the fitted trajectory at them (skid-steer layout, 10).
    residuals : dict
        Each channel's residuals (``(times, values)``), for plots.
    """

    params: SkidSteerParams
    drive: DriveParams
    free: tuple[str, ...]
    estimate: dict[str, float]
    start: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    std: dict[str, float]
    correlation: np.ndarray
    residual_rms: dict[str, float]
    unidentifiable: list[str]
    identifiability: dict[str, Any]
    derived: dict[str, tuple[float, float, float]]
    gyro_bias: list[float]
    iterations: int
    seconds: float
    t: np.ndarray = field(repr=False)
    states: np.ndarray = field(repr=False)
    residuals: dict[str, tuple[np.ndarray, np.ndarray]] = field(repr=False, default_factory=dict)
    #: with several starts: each start's values and its fit's :meth:`misfit`, the kept one first
    starts: list[tuple[dict[str, float], float]] = field(default_factory=list)
    #: each channel's residual correlation time in samples (1: white), by which its noise
    #: figure's variance was widened for the intervals
    correlation_time: dict[str, float] = field(default_factory=dict)
    #: how the intervals were taken: "fisher" (the Fisher information, each channel's noise
    #: widened by its correlation time) or "fisher+sandwich" (in each direction the wider of that
    #: and the cluster-robust sandwich, where the log holds enough 2 s parts for it)
    interval_method: str = "fisher"
    #: the given parameters whose measurements' standard deviations are in the intervals: held at
    #: their given values ("consider" parameters), not fitted
    measured_std: dict[str, float] = field(default_factory=dict)
    #: the free parameters that ended at the edge of the range the fit searches (:data:`Z_MAX`
    #: steps from their start): the log may want them further; start them nearer
    at_limit: list[str] = field(default_factory=list)
    #: the model's own error per figure that is in the intervals (``model_std``; relative, or in
    #: metres for an offset)
    model_std: dict[str, float] = field(default_factory=dict)
    #: the free and the derived figures' 95 % intervals without the model's own error: the
    #: sensors' noise and the measured parameters' spread only (``ci95`` where no ``model_std``)
    fit_ci95: dict[str, tuple[float, float]] = field(default_factory=dict)

    def misfit(self) -> float:
        """The fit's negative log-likelihood with each channel's noise at its residuals' RMS, up to
        a constant: the sum over the channels of n log(RMS^2). What :func:`identify` keeps the
        lowest of among its starts."""
        return float(sum(v.size * math.log(max(float(np.mean(v * v)), 1e-300))
                         for _, v in self.residuals.values() if v.size))

    def table(self) -> list[tuple[str, float, float, float, float, str]]:
        """Rows ``(name, start, estimate, lo, hi, unit)`` of the free parameters."""
        units = {**contract.PARAM_UNITS, **contract.DRIVE_UNITS}
        return [(n, self.start[n], self.estimate[n], *self.ci95[n], units[n]) for n in self.free]

    def markdown(self) -> str:
        """The result as Markdown: the estimates, the residuals and the identifiability report."""
        lines = ["| parameter | start | estimate | 95 % interval | unit |", "|---|---|---|---|---|"]
        for n, s, e, lo, hi, unit in self.table():
            flag = " (not identifiable)" if n in self.unidentifiable else ""
            flag += " (at the edge of the fit's range: start it nearer)" if n in self.at_limit else ""
            lines.append(f"| {n} | {s:.5g} | {e:.5g}{flag} | [{lo:.5g}, {hi:.5g}] | {unit} |")
        for n, (v, lo, hi) in self.derived.items():
            lines.append(f"| {n} (derived) | | {v:.5g} | [{lo:.5g}, {hi:.5g}] | |")
        if self.measured_std:
            lines += ["", "Given as measured, held at their values, their spread in the intervals: "
                      + ", ".join(f"{n} ± {v:.3g}" for n, v in self.measured_std.items()) + "."]
        if self.model_std:
            def spread(n: str, v: float) -> str:
                if n in ADDITIVE:
                    return f"{n} ± {v:.3g} {_unit(n)}".rstrip()
                return f"{n} ± {100 * v:.3g} %" if v < 0.1 else f"{n} ×/÷ {math.exp(v):.3g}"

            lines += ["", "The model's own error in the intervals (one standard deviation; in log for a positive "
                          "figure): " + ", ".join(spread(n, v) for n, v in self.model_std.items()) + "."]
        lines += ["", "| channel | residual RMS | correlation time [samples] |", "|---|---|---|"]
        units = {"encoder": "rad", "gyro": "rad/s", "pose_xy": "m", "pose_theta": "rad"}
        lines += [f"| {c} | {v:.3g} {units[c]} | {self.correlation_time.get(c, float('nan')):.3g} |"
                  for c, v in self.residual_rms.items()]
        idf = self.identifiability
        lines += ["", f"Fisher information of the free parameters (each scaled by its value): rank "
                      f"{idf['rank']} of {len(self.free)}, condition {idf['condition']:.3g}.", ""]
        lines += ["| direction | relative std | made of |", "|---|---|---|"]
        for d in idf["directions"]:
            lines.append(f"| {d['index']} | {d['std']:.3g} | {d['combination']} |")
        if self.starts:
            lines += ["", f"Fitted from {len(self.starts)} starts; the first, the most likely, is kept:", "",
                      "| start | misfit (n log RMS^2, summed) |", "|---|---|"]
            lines += [f"| {', '.join(f'{n} = {v:.4g}' for n, v in st.items())} | {m:.1f} |" for st, m in self.starts]
        return "\n".join(lines) + "\n"


# --- the step ------------------------------------------------------------------------------------
def _step_functions(inputs: str, friction: str = "regularized") -> tuple[ca.Function, ca.Function]:
    """One Radau IIA step of the model over ``h`` with the command held, and its Jacobians:
    ``(x, u, p, pd, pb, h) -> (x_next, dx_next/dx, dx_next/dp, dx_next/dpd, |collocation residual|)``
    (``pb`` the bristle law's constants; unused by the regularized law); and the same step with
    Newton's method started from a last input ``Y0``, the two stages' states, instead of the
    predictor. The two share their collocation equations, their Jacobian and the rootfinder, so
    the generated C holds each once."""
    F = load("casadi", model="skid_steer")[DYNAMICS[(inputs, friction)]]
    n = N_X[friction]
    x, Y, u = ca.SX.sym("x", n), ca.SX.sym("Y", 2 * n), ca.SX.sym("u", 2)
    p, pd, pb, h = ca.SX.sym("p", N_P), ca.SX.sym("pd", N_D), ca.SX.sym("pb", 2), ca.SX.sym("h")

    def f(y: ca.SX) -> ca.SX:
        if friction == "bristle":
            return F(y, u, p, pb, pd) if inputs == "volts" else F(y, u, p, pb)
        return F(y, u, p, pd) if inputs == "volts" else F(y, u, p)

    f1, f2 = f(Y[:n]), f(Y[n:])
    (a11, a12), (a21, a22) = RADAU_A
    G = ca.vertcat(Y[:n] - x - h * (a11 * f1 + a12 * f2), Y[n:] - x - h * (a21 * f1 + a22 * f2))
    par = ca.vertcat(x, u, p, pd, pb, h)
    Gf = ca.Function("G", [Y, par], [G])
    rf = ca.rootfinder("radau", "fast_newton", Gf, {"abstol": 1e-12, "max_iter": 30, "error_on_fail": False})
    # the sensitivities by the implicit-function theorem at the solution: dY/dq = -G_Y^-1 G_q for
    # q = (x, p, pd), of which only the end state's rows are wanted: those are -W^T G_q with
    # G_Y^T W = E (E the unit columns of the end state), a solve for n columns instead of
    # 2n + N_P + N_D; expanded symbolically (:data:`SENSITIVITY_SOLVE`) or by a sparse QR of the
    # evaluated G_Y
    E = ca.DM.zeros(2 * n, n)
    E[n:, :] = ca.DM.eye(n)
    G_Y, G_q = ca.jacobian(G, Y), ca.jacobian(G, ca.vertcat(x, p, pd))
    if SENSITIVITY_SOLVE[friction] == "symbolic":
        sens = ca.Function("sens", [Y, par], [-(ca.solve(G_Y.T, E).T @ G_q)])

        def sensitivities(sol: ca.MX, par_mx: ca.MX) -> ca.MX:
            return sens(sol, par_mx)
    else:
        G_jac = ca.Function("G_jac", [Y, par], [G_Y, G_q])

        def sensitivities(sol: ca.MX, par_mx: ca.MX) -> ca.MX:
            GY_at, Gq_at = G_jac(sol, par_mx)
            return -(ca.solve(GY_at.T, E, "qr").T @ Gq_at)
    # Newton's method starts from a linearly implicit Euler pass over the step (stable on the stiff
    # modes, so the guess is close wherever the friction law bends): PREDICTOR_STEPS substeps,
    # each x + (I - h J)^-1 h f(x) with J the model's Jacobian
    J = ca.jacobian(f(x), x)
    hs = h / PREDICTOR_STEPS
    lin = ca.Function("lin", [x, u, p, pd, pb, h], [x + ca.solve(ca.DM.eye(n) - hs * J, hs * f(x))])
    X, U, P, PD = ca.MX.sym("x", n), ca.MX.sym("u", 2), ca.MX.sym("p", N_P), ca.MX.sym("pd", N_D)
    PB, H = ca.MX.sym("pb", 2), ca.MX.sym("h")
    par_mx = ca.vertcat(X, U, P, PD, PB, H)
    Y0 = ca.MX.sym("Y0", 2 * n)
    stages = [X]
    for _ in range(PREDICTOR_STEPS):
        stages.append(lin(stages[-1], U, P, PD, PB, H))
    predicted = ca.vertcat(stages[PREDICTOR_STEPS // 3], stages[-1])  # a rootfinder's derivatives do not depend on its guess
    steps = []
    for guess in (False, True):
        sol = rf(Y0 if guess else predicted, par_mx)
        D = sensitivities(sol, par_mx)
        res = ca.norm_inf(Gf(sol, par_mx))
        steps.append(ca.Function("a4wd1_identify_step" + ("_from" if guess else ""),
                                 [X, U, P, PD, PB, H] + ([Y0] if guess else []),
                                 [sol[n:], ca.densify(D[:, 0:n]), ca.densify(D[:, n:n + N_P]),
                                  ca.densify(D[:, n + N_P:]), res],
                                 ["x", "u", "p", "pd", "pb", "h"] + (["Y0"] if guess else []),
                                 ["x_next", "A", "B_p", "B_pd", "residual"]))
    return steps[0], steps[1]


def _sample_function(step: ca.Function, n: int) -> ca.Function:
    """One sample of the log in :data:`SUBSTEPS` Radau steps of ``step``, carrying the chunk's
    sensitivities along: ``(x, u, p, pd, pb, h, Sx, Sq) -> (x_next, A Sx, A Sq + B, residual)``
    with A, B = [B_p, B_pd] the sample's Jacobians (``Sq`` those to the model's and the drive's
    parameter vectors, n x (N_P + N_D)); ``residual`` is the worst of its steps'. What the fit's
    loop calls once per sample, so the substeps' chaining runs in C."""
    X, U, P, PD = ca.MX.sym("x", n), ca.MX.sym("u", 2), ca.MX.sym("p", N_P), ca.MX.sym("pd", N_D)
    PB, H = ca.MX.sym("pb", 2), ca.MX.sym("h")
    Sx, Sq = ca.MX.sym("Sx", n, n), ca.MX.sym("Sq", n, N_P + N_D)
    x, res = X, ca.MX(0)
    A_all, B_all = ca.MX.eye(n), ca.MX.zeros(n, N_P + N_D)
    for _ in range(SUBSTEPS):
        x, A, Bp, Bd, r = step(x, U, P, PD, PB, H / SUBSTEPS)
        A_all, B_all = A @ A_all, A @ B_all + ca.horzcat(Bp, Bd)
        res = ca.fmax(res, r)
    return ca.Function("a4wd1_identify_sample", [X, U, P, PD, PB, H, Sx, Sq], [x, A_all @ Sx, A_all @ Sq + B_all, res],
                       ["x", "u", "p", "pd", "pb", "h", "Sx", "Sq"], ["x_next", "Sx_next", "Sq_next", "residual"])


def _step_key(inputs: str, friction: str = "regularized") -> str:
    """What shapes the step's C: the committed functions (the manifest), the two functions that
    build it and the constants they read."""
    h = hashlib.sha256(f"identify-step\0{inputs}\0{friction}\0{casadi_version()}\0".encode())
    h.update(json.dumps(manifest()["files"], sort_keys=True).encode())
    for f in (_step_functions, _sample_function):
        h.update(inspect.getsource(f).encode())
    h.update(repr((RADAU_A, PREDICTOR_STEPS, SUBSTEPS, N_P, N_D, N_X, DYNAMICS, SENSITIVITY_SOLVE)).encode())
    return h.hexdigest()


@cache
def _native_step(inputs: str, friction: str = "regularized") -> tuple[NativeFunction, NativeFunction, NativeFunction]:
    """The step, the step from a guess and the sample (:func:`_sample_function`) compiled to C
    (written and built on first use into the cache at :data:`STEP_CFLAGS`, 12-18 s)."""
    key = _step_key(inputs, friction)
    where = cache_dir() / f"a4wd1_identify_{inputs}_{friction}_{key[:16]}"
    src = where / "a4wd1_identify_step.c"
    if not src.is_file():
        where.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=where.parent, prefix=f".{where.name}."))
        try:
            gen = ca.CodeGenerator(src.stem, {"with_header": False})  # the file's name prefixes its symbols
            step, step_from = _step_functions(inputs, friction)
            gen.add(step)
            gen.add(step_from)
            gen.add(_sample_function(step, N_X[friction]))
            gen.generate(str(tmp) + "/")
            where.mkdir(exist_ok=True)
            os.replace(tmp / src.name, src)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    cflags = STEP_CFLAGS[friction] + extra_cflags()
    digest = hashlib.sha256(src.read_bytes() + " ".join(cflags).encode()).hexdigest()
    lib = ctypes.CDLL(str(build_library(src, where / f"a4wd1_identify_step_{digest[:16]}.so", cflags)))
    return (NativeFunction(lib, "a4wd1_identify_step"), NativeFunction(lib, "a4wd1_identify_step_from"),
            NativeFunction(lib, "a4wd1_identify_sample"))


class _Stepper:
    """The step on the compiled C (``backend="c"``) or the CasADi VM, on numpy arrays; ``pb``
    the bristle law's constants (the regularized law's step takes and ignores them)."""

    def __init__(self, inputs: str, backend: str, friction: str = "regularized", pb: np.ndarray | None = None):
        self.backend, self.n = backend, N_X[friction]
        self.pb = np.zeros(2) if pb is None else np.asarray(pb, dtype=float)
        if backend == "c":
            self._nf, self._nf_from, self.sample = _native_step(inputs, friction)
            self._out = [np.empty(n) for n in self._nf.nnz_out]
        elif backend == "casadi":
            self._f, self._f_from = _step_functions(inputs, friction)
        else:
            raise InputError(f"backend = {backend!r}: expected 'c' or 'casadi'")

    def _once(self, x: np.ndarray, u: np.ndarray, p: np.ndarray, pd: np.ndarray, h: float,
              guess: np.ndarray | None = None):
        n = self.n
        if self.backend == "c":
            args = [x, u, p, pd, self.pb, np.array([h])]
            if guess is None:
                self._nf(args, self._out)
            else:
                self._nf_from(args + [guess], self._out)
            o = self._out
            return (o[0].copy(), o[1].reshape(n, n).T.copy(), o[2].reshape(N_P, n).T.copy(),
                    o[3].reshape(N_D, n).T.copy(), float(o[4][0]))  # CasADi's column-major layout
        out = self._f(x, u, p, pd, self.pb, h) if guess is None else self._f_from(x, u, p, pd, self.pb, h, guess)
        return (np.asarray(out[0]).ravel(), np.asarray(out[1]), np.asarray(out[2]), np.asarray(out[3]),
                float(out[4]))

    def __call__(self, x: np.ndarray, u: np.ndarray, p: np.ndarray, pd: np.ndarray, h: float, depth: int = 0):
        """The step over ``h`` in :data:`SUBSTEPS` Radau steps, their Jacobians chained."""
        if depth == 0 and SUBSTEPS > 1:
            out = self._solve(x, u, p, pd, h / SUBSTEPS)
            for _ in range(SUBSTEPS - 1):
                x2, A2, Bp2, Bd2, r2 = self._solve(out[0], u, p, pd, h / SUBSTEPS)
                out = (x2, A2 @ out[1], A2 @ out[2] + Bp2, A2 @ out[3] + Bd2, max(out[4], r2))
            return out
        return self._solve(x, u, p, pd, h, depth)

    def run(self, x0: np.ndarray, U: np.ndarray, hs: np.ndarray, p: np.ndarray, pd: np.ndarray):
        """The model from ``x0`` over the samples' commands ``U`` and periods ``hs``: the states
        ``X`` (len(hs) + 1, n), their sensitivities to ``x0`` (``Sx``: n x n each) and to the
        parameter vectors [p; pd] (``Sq``: n x (N_P + N_D) each), and the worst collocation
        residual. On the C backend each sample is one call of the compiled sample function,
        writing straight into the arrays (CasADi's column-major layout: the transposes); a
        sample whose Newton solves do not all converge is taken again by :meth:`__call__`,
        which halves its steps."""
        n, m, N = self.n, N_P + N_D, len(hs)
        X, SxT, SqT = np.empty((N + 1, n)), np.empty((N + 1, n, n)), np.empty((N + 1, m, n))
        X[0], SxT[0], SqT[0] = x0, np.eye(n), 0.0
        worst = 0.0

        def by_steps(i: int) -> float:
            """Sample ``i`` by :meth:`__call__`, its Jacobians chained onto the arrays'."""
            x, A, Bp, Bd, r = self(X[i], U[i], p, pd, float(hs[i]))
            X[i + 1], SxT[i + 1] = x, (A @ SxT[i].T).T
            SqT[i + 1] = (A @ SqT[i].T + np.hstack([Bp, Bd])).T
            return r

        if self.backend != "c":
            for i in range(N):
                worst = max(worst, by_steps(i))
            return X, SxT.transpose(0, 2, 1), SqT.transpose(0, 2, 1), worst
        U, hs = np.ascontiguousarray(U, dtype=float), np.ascontiguousarray(hs, dtype=float)
        res = np.empty(1)
        f = self.sample
        (ax, au, ap, apd, apb, ah, asx, asq), (bx, bsx, bsq, bres) = f.addresses(
            [X[0], U[0], p, pd, self.pb, hs[:1], SxT[0], SqT[0]], [X[1], SxT[1], SqT[1], res])
        dx, du, dh, dsx, dsq = X.strides[0], U.strides[0], hs.strides[0], SxT.strides[0], SqT.strides[0]
        for i in range(N):
            f.call_at([ax + dx * i, au + du * i, ap, apd, apb, ah + dh * i, asx + dsx * i, asq + dsq * i],
                      [bx + dx * i, bsx + dsx * i, bsq + dsq * i, bres])
            worst = max(worst, float(res[0]) if res[0] <= STEP_TOLERANCE else by_steps(i))
        return X, SxT.transpose(0, 2, 1), SqT.transpose(0, 2, 1), worst

    def _solve(self, x: np.ndarray, u: np.ndarray, p: np.ndarray, pd: np.ndarray, h: float, depth: int = 0):
        """One Radau step over ``h``. Where Newton's method does not converge from the
        predictor, two halves (recursively, down to h / 2^MAX_HALVINGS) give it a closer start,
        the stages' states interpolated on their path, and the step over ``h`` is solved again
        from there: the result is the same discretization wherever the predictor's start
        suffices, so the fit's cost does not jump where it stops sufficing. Only where that too
        fails, the halves are the step, their Jacobians chained."""
        out = self._once(x, u, p, pd, h)
        if out[4] <= STEP_TOLERANCE or depth >= MAX_HALVINGS:
            return out
        x1, A1, Bp1, Bd1, r1 = self._solve(x, u, p, pd, 0.5 * h, depth + 1)
        x2, A2, Bp2, Bd2, r2 = self._solve(x1, u, p, pd, 0.5 * h, depth + 1)
        # the quadratic through x(0), x(h/2), x(h) at the first stage's time, h/3
        again = self._once(x, u, p, pd, h, np.r_[(2.0 * x + 8.0 * x1 - x2) / 9.0, x2])
        if again[4] <= STEP_TOLERANCE:
            return again
        return x2, A2 @ A1, A2 @ Bp1 + Bp2, A2 @ Bd1 + Bd2, max(r1, r2)


# --- the problem ---------------------------------------------------------------------------------
@dataclass
class _Chunk:
    seg: int
    a: int  # first sample
    b: int  # the sample of the end state (the next chunk's first), or the segment's last sample
    last: bool  # the segment's last chunk (no continuity after it)


def _chunks(log: RobotLog, length: int) -> list[_Chunk]:
    out: list[_Chunk] = []
    for s, rows in enumerate(log.segments):
        a, end = rows.start, rows.stop - 1
        if end - a < 2:
            raise InputError(f"log segment {s} has {end - a + 1} sample(s): each segment needs at least 3")
        while a < end:
            b = min(a + length, end)
            if end - b < length // 2:  # no short tail: the last interval takes it
                b = end
            out.append(_Chunk(s, a, b, b == end))
            a = b
    return out


def _check_measured(measured_std: Any, free: tuple[str, ...], base: np.ndarray, at_truth: bool) -> dict[str, float]:
    """``measured_std`` checked: given parameters (not free) by name, each standard deviation a
    positive number in the parameter's unit (and below the value of a positive parameter)."""
    if measured_std is None:
        return {}
    if not isinstance(measured_std, Mapping):
        raise InputError(f"measured_std = {measured_std!r}: expected a mapping of parameter names to standard "
                         "deviations")
    allowed = contract.SKID_PARAM_NAMES + contract.DRIVE_NAMES
    out: dict[str, float] = {}
    for n, sd in measured_std.items():
        if n not in allowed:
            raise InputError(f"measured_std: unknown parameter name {n!r}; expected any of {', '.join(allowed)}")
        if n in free:
            raise InputError(f"measured_std: {n} is free; a measured parameter is one the fit is given")
        sd = positive(sd, f"measured_std[{n!r}]", unit="")
        value = float(base[allowed.index(n)])
        if n not in ADDITIVE and not sd < abs(value):
            raise InputError(f"measured_std[{n!r}] = {sd:g}: must be below the parameter's value {value:g} "
                             "(a measurement that does not know the sign of what it measured)")
        out[n] = sd
    if out and at_truth:
        raise InputError("measured_std and at_truth=True: the truth's parameters are known exactly there")
    return out


def mujoco_model_std_holds(free: Sequence[str], friction: str) -> bool:
    """Whether :data:`MUJOCO_MODEL_STD` was measured for a fit of ``free`` with ``friction``:
    the default free parameters (in any order) and the regularized law."""
    return set(free) == set(DEFAULT_FREE) and friction == "regularized"


def _check_model_std(model_std: Any, free: tuple[str, ...], friction: str, at_truth: bool) -> dict[str, float]:
    """``model_std`` checked: reported figures by name (free parameters, or a derived figure one
    of them brings), each a positive standard deviation (relative, in log, for a positive figure,
    at most Z_MAX; in its unit for an additive one, at most Z_MAX of its steps); ``"mujoco"``:
    :data:`MUJOCO_MODEL_STD`, for the fit it was measured with only (the default free
    parameters, the regularized law)."""
    if model_std is None:
        return {}
    reported = (*free, *(k for k, by in DERIVED.items() if any(f in free for f in by)))
    if isinstance(model_std, str):
        if model_std != "mujoco":
            raise InputError(f"model_std = {model_std!r}: expected 'mujoco' or a mapping of figure names to "
                             "standard deviations")
        if not mujoco_model_std_holds(free, friction):
            raise InputError(f"model_std = 'mujoco': measured for the fit of the default free parameters "
                             f"({', '.join(DEFAULT_FREE)}) with the regularized friction law, not of "
                             f"{', '.join(free)} with the {friction} law: give the model's error as figures")
        model_std = dict(MUJOCO_MODEL_STD)
    if not isinstance(model_std, Mapping):
        raise InputError(f"model_std = {model_std!r}: expected a mapping of figure names to standard deviations")
    out: dict[str, float] = {}
    for n, sd in model_std.items():
        if n not in reported:
            raise InputError(f"model_std: {n!r} is not a figure this fit reports; expected any of {', '.join(reported)}")
        top = Z_MAX * ADDITIVE[n] if n in ADDITIVE else Z_MAX
        out[n] = in_range(sd, f"model_std[{n!r}]", 0.0, top, unit=_unit(n) if n in ADDITIVE else "")
    if out and at_truth:
        raise InputError("model_std and at_truth=True: the intervals at the truth are the log's alone")
    return out


def _unit(name: str) -> str:
    """A parameter's unit as a report prints it ("" for a pure number)."""
    unit = {**contract.PARAM_UNITS, **contract.DRIVE_UNITS}.get(name, "")
    return "" if unit == "1" else unit


def _check_free(free: Any) -> tuple[str, ...]:
    allowed = contract.SKID_PARAM_NAMES + contract.DRIVE_NAMES
    if isinstance(free, str):
        free = tuple(f.strip() for f in free.split(",") if f.strip())
    free = tuple(free)
    if not free:
        raise InputError("free = (): name at least one parameter to fit")
    unknown = [f for f in free if f not in allowed]
    if unknown:
        raise InputError(f"free: unknown parameter name(s) {', '.join(map(str, unknown))}; expected any of "
                         f"{', '.join(allowed)}")
    dup = sorted({f for f in free if free.count(f) > 1})
    if dup:
        raise InputError(f"free: {', '.join(dup)} named twice")
    return free


def _measurements(log: RobotLog, sensors: SensorSpec, dt: float):
    """The encoders' angles at each sample, and each fix as (the sample it was taken at, its row)."""
    q = 2.0 * math.pi / sensors.encoder_cpr
    enc = (log.encoder + 0.5) * q
    segment = np.asarray(log.segment)
    fixes = []  # (sample index taken, arrival row)
    has = np.flatnonzero(np.isfinite(log.pose_time))
    for row in has:
        tf = log.pose_time[row]
        seg = segment[row]
        k = int(np.searchsorted(log.t, tf - 1e-9))
        k = min(max(k, 0), log.n - 1)
        if k > 0 and abs(log.t[k - 1] - tf) < abs(log.t[k] - tf):
            k -= 1
        if segment[k] == seg and abs(log.t[k] - tf) <= 0.5 * dt:
            fixes.append((k, int(row)))
    return enc, fixes


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def identify(log: RobotLog, model: str = "skid_steer", free: Sequence[str] | str = DEFAULT_FREE,
             params: SkidSteerParams | None = None, drive: DriveParams | None = None,
             sensors: SensorSpec | None = None, chunk: float = 0.5, loss: str = "l2", max_iter: int = 40,
             backend: str = "c", at_truth: bool = False, friction: str = "regularized",
             bristle: BristleParams | None = None,
             starts: Sequence[dict[str, float]] | None = None,
             measured_std: Mapping[str, float] | None = None,
             model_std: Mapping[str, float] | str | None = None) -> Identification:
    """Fit the ``free`` parameters of ``model`` to ``log``, the others fixed at ``params`` and
    ``drive`` (default: the presets); see the module's text for the method and the outputs.

    ``sensors``: the sensors the log was read with (their encoder resolution and noise figures;
    default the "encoders+gyro+pose30" preset). ``chunk``: the shooting intervals' length [s].
    ``loss``: ``"l2"`` or ``"huber"``. Freeing ``k_t`` alone fits the motors' one constant: the
    back-EMF constant keeps its ratio to it (in SI they are the same constant).

    ``friction``: the friction law the model is stepped with, ``"regularized"`` (the skid-steer
    model's) or ``"bristle"`` (its law with stiction, the constants ``bristle``, by default
    :meth:`BristleParams.preset <a4wd1_codegen.bristle.BristleParams.preset>`; each interval's
    start then holds the wheels' tread deflections too, fitted with the rest).

    ``starts``: several starting points, each a mapping of free parameters to the values they
    start from (the others from ``params`` and ``drive``): the fit runs from each, and the one
    whose residuals are the most likely (:meth:`Identification.misfit`) is returned, every
    start's misfit in its ``starts``. The friction's fit has several minima (a wrong μ and d can
    make up for each other on a short log), which one start cannot tell apart.

    ``measured_std`` and ``model_std``: the given parameters' measurements' spread and the
    model's own error, each widening the intervals (see the module's text).

    ``at_truth=True`` (a simulated log, whose ``truth`` holds the states, made with ``params``
    and ``drive``): no fit; the intervals and the identifiability report are those the log would
    give at the truth, with the sensors' own noise figures (what an excitation design scores)."""
    if starts is not None:
        return _multi_start(log, starts, dict(model=model, free=free, params=params, drive=drive, sensors=sensors,
                                              chunk=chunk, loss=loss, max_iter=max_iter, backend=backend,
                                              at_truth=at_truth, friction=friction, bristle=bristle,
                                              measured_std=measured_std, model_std=model_std))
    # the fit's matrices are small, and BLAS threads left spinning after one of them take the
    # cores from the threads that step the model: BLAS runs on one thread here
    with threadpool_limits(limits=1, user_api="blas"):
        return _identify(log, model, free, params, drive, sensors, chunk, loss, max_iter, backend, at_truth, friction,
                         bristle, measured_std, model_std)


def _identify(log: RobotLog, model: str, free: Sequence[str] | str, params: SkidSteerParams | None,
              drive: DriveParams | None, sensors: SensorSpec | None, chunk: float, loss: str, max_iter: int,
              backend: str, at_truth: bool, friction: str, bristle: BristleParams | None,
              measured_std: Mapping[str, float] | None = None,
              model_std: Mapping[str, float] | str | None = None) -> Identification:
    """:func:`identify` from one start."""
    t_start = time.perf_counter()
    if model not in MODELS:
        raise InputError(f"model = {model!r}: identify fits {', '.join(MODELS)}")
    if not isinstance(log, RobotLog):
        raise InputError(f"log = {type(log).__name__} object: expected a RobotLog (logs.read_log reads one)")
    free = _check_free(free)
    params = SkidSteerParams.paper() if params is None else params
    if type(params) is not SkidSteerParams:
        raise InputError(f"params = {type(params).__name__} object: expected SkidSteerParams")
    drive = DriveParams.a4wd1() if drive is None else drive
    if not isinstance(drive, DriveParams):
        raise InputError(f"drive = {type(drive).__name__} object: expected DriveParams")
    sensors = SensorSpec.preset("encoders+gyro+pose30") if sensors is None else sensors
    if not isinstance(sensors, SensorSpec):
        raise InputError(f"sensors = {type(sensors).__name__} object: expected a SensorSpec")
    if loss not in ("l2", "huber"):
        raise InputError(f"loss = {loss!r}: expected 'l2' or 'huber'")
    if friction not in FRICTIONS:
        raise InputError(f"friction = {friction!r}: expected one of {', '.join(FRICTIONS)}")
    if bristle is not None and not isinstance(bristle, BristleParams):
        raise InputError(f"bristle = {type(bristle).__name__} object: expected BristleParams")
    if bristle is not None and friction != "bristle":
        raise InputError("bristle given, but friction = 'regularized': pass friction='bristle' to fit with stiction")
    pb = (BristleParams.preset() if bristle is None else bristle).as_vector() if friction == "bristle" else np.zeros(2)
    nxs = N_X[friction]
    if log.inputs == "torque" and any(f in contract.DRIVE_NAMES for f in free):
        raise InputError(f"free: {', '.join(f for f in free if f in contract.DRIVE_NAMES)} are the drive's, and this "
                         "log holds torques, not volts: the drive does not act in it")
    chunk = in_range(chunk, "chunk", 0.02, 10.0, unit="s")
    max_iter = int(in_range(max_iter, "max_iter", 1, 1000, unit=""))
    dt = float(np.median(np.diff(log.t)))
    positive(dt, "the log's sample period")
    length = max(2, int(round(chunk / dt)))
    chunks = _chunks(log, length)
    steppers = [_Stepper(log.inputs, backend, friction, pb) for _ in range(THREADS if backend == "c" else 1)]

    names = contract.SKID_PARAM_NAMES + contract.DRIVE_NAMES
    base = np.concatenate([params.as_vector(), drive.as_vector()])
    measured = _check_measured(measured_std, free, base, at_truth)
    model_err = _check_model_std(model_std, free, friction, at_truth)
    n_free = len(free)
    zn = free + tuple(measured)  # z's names: the measured ones ride along, held at 0, for their sensitivities
    idx = [names.index(f) for f in zn]
    nz = len(zn)
    # each parameter's prior standard deviation in its fitting unit (log, or ADDITIVE steps): the
    # free ones' weak prior, the measured ones' measurements' spread
    prior_z = np.array([PRIOR_SPREAD] * n_free + [sd / ADDITIVE[n] if n in ADDITIVE else sd / abs(base[names.index(n)])
                                                  for n, sd in measured.items()])
    tie_ke = "k_t" in zn and "k_e" not in zn

    # a free I_c is fitted as the platform's own yaw inertia about its mass centre, I_c - m_c d^2
    # (in log): no step of d or m_c can then break the parallel-axis bound I_c >= m_c d^2
    j_ic, j_mc, j_d = (names.index(n) for n in ("I_c", "m_c", "d"))
    own0 = max(base[j_ic] - base[j_mc] * base[j_d] ** 2, OWN_INERTIA_FLOOR * base[j_ic])
    if "I_c" in measured:  # its prior on the own part, which is what is fitted
        prior_z[zn.index("I_c")] = measured["I_c"] / own0

    def full(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p, pd, d[p; pd]/dz) at z."""
        v = base.copy()
        D = np.zeros((len(base), nz))
        for i, (n, j) in enumerate(zip(zn, idx)):
            if n == "I_c":
                continue
            if n in ADDITIVE:
                v[j] = base[j] + ADDITIVE[n] * z[i]
                D[j, i] = ADDITIVE[n]
            else:
                v[j] = base[j] * math.exp(z[i])
                D[j, i] = v[j]
            if n == "k_t" and tie_ke:
                je = names.index("k_e")
                v[je] = base[je] * math.exp(z[i])
                D[je, i] = v[je]
        if "I_c" in zn:
            i = zn.index("I_c")
            own = own0 * math.exp(z[i])
            v[j_ic] = own + v[j_mc] * v[j_d] ** 2
            D[j_ic] = v[j_d] ** 2 * D[j_mc] + 2.0 * v[j_mc] * v[j_d] * D[j_d]
            D[j_ic, i] = own
        return v[:N_P], v[N_P:], D

    enc, fixes = _measurements(log, sensors, dt)
    fix_at: dict[int, list[int]] = {}
    for k, row in fixes:
        fix_at.setdefault(k, []).append(row)
    n_seg = len(log.segments)
    sigma0 = {"encoder": 2.0 * math.pi / sensors.encoder_cpr / math.sqrt(12.0),
              "gyro": sensors.gyro_sigma / math.sqrt(dt), "pose_xy": sensors.pose_sigma,
              "pose_theta": sensors.pose_sigma_theta}

    # the start: the estimator's trajectory on the given parameters
    xs0 = _estimator_states(log, params, sensors, dt)
    S = np.array([np.r_[xs0[c.a], np.zeros(nxs - 10)] for c in chunks])  # the treads start undeflected
    z = np.zeros(nz)
    bias = np.zeros(n_seg)
    nx = nxs * len(chunks)
    nw = nx + nz + n_seg
    iz, ib = nx, nx + nz

    U_log, h_log = np.ascontiguousarray(log.u, dtype=float), np.diff(log.t)

    def run_chunk(stepper: _Stepper, j: int, x0: np.ndarray, p: np.ndarray, pd: np.ndarray,
                  D: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        c = chunks[j]
        X, Sx, Sq, worst = stepper.run(x0, U_log[c.a:c.b], h_log[c.a:c.b], p, pd)
        bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
        if bad.size:
            raise SimulationError(f"identify: the model's state is not finite at t = {log.t[c.a + bad[0]]:.4g} s "
                                  "(parameters far from the robot's?)")
        return X, Sx, Sq @ D, worst

    def simulate(S: np.ndarray, z: np.ndarray, sens: bool = True):
        """Each chunk's states at its samples and their sensitivities to [s_j, z], on
        :data:`THREADS` threads (the compiled step releases the interpreter's lock)."""
        p, pd, D = full(z)
        parts = [range(w, len(chunks), len(steppers)) for w in range(len(steppers))]

        def work(w: int) -> list[tuple[int, tuple]]:
            return [(j, run_chunk(steppers[w], j, np.ascontiguousarray(S[j]), p, pd, D)) for j in parts[w]]

        if len(steppers) > 1:
            with ThreadPoolExecutor(len(steppers)) as pool:
                done = [r for part in pool.map(work, range(len(steppers))) for r in part]
        else:
            done = work(0)
        done.sort(key=lambda r: r[0])
        out = [(X, Sx, Sz) for _, (X, Sx, Sz, _) in done]
        return out, max(r[1][3] for r in done)

    fix_k = np.array([k for k, _ in fixes], dtype=int)  # the fixes in the order of their samples
    fix_row = np.array([row for _, row in fixes], dtype=int)
    order = np.argsort(fix_k, kind="stable")
    fix_k, fix_row = fix_k[order], fix_row[order]

    def residuals(sim, bias, sigma, weights=None, jac=False, scores=None):
        """The sensors' residuals: their weighted sum of squares, its Gauss-Newton matrix and
        gradient (when ``jac``), each channel's raw residuals ``(times, values)`` and each
        chunk's residuals scaled by their channels' figures (before the weights). ``scores``,
        a list: each chunk's part of the gradient is appended to it, as ``(chunk, columns,
        values)``."""
        cost = 0.0
        H = np.zeros((nw, nw)) if jac else None
        g = np.zeros(nw) if jac else None
        parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {c: [] for c in CHANNELS}
        scaled = []
        s_pose = np.array([sigma["pose_xy"], sigma["pose_xy"], sigma["pose_theta"]])
        for j, (c, (X, Sx, Sz)) in enumerate(zip(chunks, sim)):
            ks = np.arange(c.a, c.b + 1 if c.last else c.b)
            i = ks - c.a
            e = X[i, 3:5] - enc[ks]  # the encoders
            gy = X[i, 7] + bias[c.seg] - log.gyro[ks]  # the gyro
            f0, f1 = np.searchsorted(fix_k, [ks[0], ks[-1] + 1])
            fi, frow = fix_k[f0:f1] - c.a, fix_row[f0:f1]  # the fixes taken in the chunk
            d = X[fi, 0:3] - log.pose[frow]
            d[:, 2] = _wrap(d[:, 2])
            tk, tf = log.t[ks], log.t[fi + c.a]
            parts["encoder"].append((np.repeat(tk, 2), e.ravel()))
            parts["gyro"].append((tk, gy))
            parts["pose_xy"].append((np.repeat(tf, 2), d[:, :2].ravel()))
            parts["pose_theta"].append((tf, d[:, 2]))
            r = np.concatenate([e.ravel() / sigma["encoder"], gy / sigma["gyro"], (d / s_pose).ravel()])
            scaled.append(r)
            wv = np.ones_like(r) if weights is None else weights[j]
            cost += float(np.sum(wv * r * r))
            if jac:
                n_e, n_g, n_f = 2 * len(i), len(i), 3 * len(fi)
                Jl = np.zeros((n_e + n_g + n_f, nxs + nz + 1))
                Jl[:n_e, :nxs] = Sx[i][:, 3:5, :].reshape(n_e, nxs) / sigma["encoder"]
                Jl[:n_e, nxs:nxs + nz] = Sz[i][:, 3:5, :].reshape(n_e, nz) / sigma["encoder"]
                Jl[n_e:n_e + n_g, :nxs] = Sx[i, 7, :] / sigma["gyro"]
                Jl[n_e:n_e + n_g, nxs:nxs + nz] = Sz[i, 7, :] / sigma["gyro"]
                Jl[n_e:n_e + n_g, -1] = 1.0 / sigma["gyro"]
                sp = np.tile(s_pose, len(fi))[:, None]
                Jl[n_e + n_g:, :nxs] = Sx[fi][:, 0:3, :].reshape(n_f, nxs) / sp
                Jl[n_e + n_g:, nxs:nxs + nz] = Sz[fi][:, 0:3, :].reshape(n_f, nz) / sp
                sw = np.sqrt(wv)
                Jl *= sw[:, None]
                rl = r * sw
                cols = np.r_[np.arange(nxs * j, nxs * j + nxs), iz + np.arange(nz), ib + c.seg]
                H[np.ix_(cols, cols)] += Jl.T @ Jl
                gj = Jl.T @ rl
                g[cols] += gj
                if scores is not None:
                    scores.append((j, cols, gj))
        raw = {c: (np.concatenate([t for t, _ in parts[c]]), np.concatenate([v for _, v in parts[c]]))
               for c in CHANNELS}
        return cost, H, g, raw, scaled

    def continuity(sim, S, sigma_c, H=None, g=None, scores=None) -> float:
        """The intervals' end-state defects (each end state against the next interval's start)
        as process noise of the figures ``sigma_c``: their sum of squares, and their part of the
        Gauss-Newton matrix and gradient added into ``H`` and ``g`` where given, block by block
        (each defect depends on its two intervals' starts and the parameters only)."""
        total = 0.0
        eye = np.eye(nxs)
        for j, c in enumerate(chunks):
            if c.last:
                continue
            X, Sx, Sz = sim[j]
            r = (X[-1] - S[j + 1]) / sigma_c
            total += float(r @ r)
            if H is not None:
                B = np.hstack([Sx[-1], -eye, Sz[-1]]) / sigma_c[:, None]
                cols = np.r_[np.arange(nxs * j, nxs * (j + 2)), iz + np.arange(nz)]
                H[np.ix_(cols, cols)] += B.T @ B
                gj = B.T @ r
                g[cols] += gj
                if scores is not None:
                    scores.append((j, cols, gj))
        return total

    def huber_weights(sim, bias, sigma):
        """Each chunk's Huber weights: 1 within three of its channel's figure, falling as 3 / |r| beyond."""
        if loss != "huber":
            return None
        return [np.where(np.abs(r) <= 3.0, 1.0, 3.0 / np.maximum(np.abs(r), 1e-300))
                for r in residuals(sim, bias, sigma)[4]]

    sigma = {c: max(sigma0[c], floor) for c, floor in
             zip(CHANNELS, (1e-3, 1e-2, 3e-3, 5e-3))}  # a first guess of how well the model fits
    sim, worst = simulate(S, z, True)
    weights = huber_weights(sim, bias, sigma)
    state = {"S": S, "z": z, "bias": bias, "sim": sim, "worst": worst, "lam": 1e-3}

    def objective(sim: list, S: np.ndarray, z: np.ndarray, bias: np.ndarray, sigma: dict[str, float],
                  sigma_c: np.ndarray, weights: Any, coupled: bool, jac: bool, scores: list | None = None):
        """The weighted sum of squares (the sensors' residuals and, ``coupled``, the intervals'
        end-state defects as process noise), with its Gauss-Newton matrix and gradient (and
        each chunk's parts of that in ``scores``, as :func:`residuals` gives them)."""
        cost, H, g, raw, _ = residuals(sim, bias, sigma, weights, jac=jac, scores=scores)
        if coupled:
            cost += continuity(sim, S, sigma_c, H, g, scores)
        elif jac:
            H[iz:iz + nz, iz:iz + nz] += 1e12 * np.eye(nz)  # the parameters held
        # a weak prior on the free parameters (one standard deviation: a factor e, or PRIOR_SPREAD
        # steps of an additive one) keeps a direction the log cannot see where it started
        # (a measured parameter's: its measurement's standard deviation)
        cost += float(np.sum(np.square(z / prior_z)))
        if jac:
            H[iz:iz + nz, iz:iz + nz] += np.diag(1.0 / prior_z**2)
            g[iz:iz + nz] += z / prior_z**2
        return cost, H, g, raw

    def gauss_newton(coupled: bool, weights: Any, sigma: dict[str, float], sigma_c: np.ndarray, limit: int,
                     rtol: float) -> int:
        """Levenberg-Marquardt steps: ``coupled``, the whole problem; else each interval on its
        own with the parameters held (the start: the estimator's states made consistent with
        the model and the data, interval by interval). A taken step relaxes the damping by the
        ratio of the actual to the predicted decrease (Nielsen's rule, by :data:`LM_DOWN` at
        most), a refused one multiplies it by :data:`LM_UP`; the steps end when one lowers the
        cost by less than ``rtol`` of it, or (``coupled``) when the parameters have stopped
        moving (:data:`PARAMETER_STEP_TOL`)."""
        done = small = 0
        for _ in range(limit):
            done += 1
            S, z, bias, sim = state["S"], state["z"], state["bias"], state["sim"]
            cost, H, g, _ = objective(sim, S, z, bias, sigma, sigma_c, weights, coupled, True)
            if coupled and done == 1:
                sd = _free_sd(H[np.ix_(moved, moved)], zf)
            accepted, cost_new = False, cost
            for _try in range(12):
                lam = state["lam"]
                # the step moves the unknowns but the measured parameters, which stay at their values
                Hd = (H + lam * np.diag(np.diag(H) + 1e-9))[np.ix_(moved, moved)]
                dw = np.zeros(nw)
                try:
                    dw[moved] = np.linalg.solve(Hd, -g[moved])
                except np.linalg.LinAlgError:
                    dw[moved] = np.linalg.lstsq(Hd, -g[moved], rcond=None)[0]
                if not coupled:
                    dw[iz:iz + nz] = 0.0
                # the parameters stay within Z_MAX of their start (a factor e^5, or five additive
                # steps): a step beyond is cut back to that box, not refused (refused, the fit
                # would end wherever it first met the box's wall)
                dw[iz:iz + nz] = np.clip(z + dw[iz:iz + nz], -Z_MAX, Z_MAX) - z
                S_new = S + dw[:nx].reshape(-1, nxs)
                z_new = z + dw[iz:iz + nz]
                b_new = bias + dw[ib:]
                # the decrease the linearized residuals predict (the cost is their sum of squares)
                predicted = -(2.0 * float(g @ dw) + float(dw @ H @ dw))
                try:
                    sim_new, worst_new = simulate(S_new, z_new, True)
                except SimulationError:
                    state["lam"] = lam * LM_UP
                    continue
                cost_new = objective(sim_new, S_new, z_new, b_new, sigma, sigma_c, weights, coupled, False)[0]
                if cost_new <= cost and worst_new <= STEP_TOLERANCE:
                    accepted = True
                    rho = (cost - cost_new) / predicted if predicted > 0 else 0.0
                    state.update(S=S_new, z=z_new, bias=b_new, sim=sim_new, worst=worst_new,
                                 lam=max(lam * max(LM_DOWN, 1.0 - (2.0 * rho - 1.0) ** 3), 1e-9))
                    break
                state["lam"] = lam * LM_UP
            if not accepted or (cost - cost_new) <= rtol * max(cost, 1.0):
                break
            if coupled:
                small = small + 1 if np.all(np.abs(state["z"][:n_free] - z[:n_free]) < PARAMETER_STEP_TOL * sd) else 0
                if small >= PARAMETER_STEPS:
                    break
        return done

    sigma_c = np.r_[SIGMA_PROCESS, np.full(nxs - 10, SIGMA_BRISTLE)]
    # the unknowns the steps move: the intervals' states, the free parameters and the biases (not
    # the measured parameters)
    moved = np.r_[np.arange(iz + n_free), np.arange(iz + nz, nw)]
    zf = slice(iz, iz + n_free)  # the free parameters' places among the moved unknowns
    if at_truth:
        if log.truth is None:
            raise InputError("at_truth=True needs a log with the true states (a simulated log)")
        S = np.array([np.r_[log.truth[c.a][:10], np.zeros(nxs - 10)] for c in chunks])
        sim, worst = simulate(S, z)
        state.update(S=S, sim=sim, worst=worst)
        sigma = dict(sigma0)
    iterations = 0 if at_truth else gauss_newton(False, weights, sigma, sigma_c, 4, ROUND_RTOL)
    for _round in range(0 if at_truth else 4):  # the noise figures re-estimated from the residuals until they settle
        iterations += gauss_newton(True, weights, sigma, sigma_c, max_iter, ROUND_RTOL)
        S, z, bias, sim, worst = state["S"], state["z"], state["bias"], state["sim"], state["worst"]
        raw = residuals(sim, bias, sigma, weights)[3]
        new_sigma = {c: max(sigma0[c], float(np.sqrt(np.mean(np.square(raw[c][1])))))
                     if raw[c][1].size else sigma[c] for c in CHANNELS}
        settled = all(abs(new_sigma[c] / sigma[c] - 1.0) < 0.2 for c in CHANNELS)
        sigma = new_sigma
        weights = huber_weights(sim, bias, sigma)
        if settled:
            break
    if not at_truth:  # the last round on the settled figures, to the final tolerance
        iterations += gauss_newton(True, weights, sigma, sigma_c, max_iter, FINAL_RTOL)
        S, z, bias, sim, worst = state["S"], state["z"], state["bias"], state["sim"], state["worst"]
    if worst > STEP_TOLERANCE:
        raise SimulationError(f"identify: a model step did not converge (collocation residual {worst:.3g}); "
                              "the log's sample period may be too long for the model")

    # the covariance at the estimate: the inverse of the Gauss-Newton matrix (the Fisher
    # information), its block of the free parameters. A model that does not fit the robot
    # exactly leaves residuals that are not white: each channel's noise figure is widened by the
    # square root of its residuals' correlation time (in samples), so its information counts
    # the independent samples it holds, not all of them (at the truth the noise is the
    # sensors' own, white)
    # Where the log holds enough of them, also the spread of its parts' pulls on the parameters
    # (the cluster-robust "sandwich", clusters of CLUSTER chunks, on the channels' own figures):
    # a mismatch that pulls one part of the log one way and another part another way widens the
    # intervals, which no noise figure describes.
    # The measured parameters are "consider" parameters: held at their values in the fit, their
    # measurements' spread moves the estimate by d(estimate)/d(measured) = -H_ww^-1 H_wm, and
    # that adds to the free parameters' covariance (the problem's unknowns w: the intervals'
    # states, the free parameters and the biases; m: the measured ones)
    meas = np.arange(iz + n_free, iz + nz)
    n_clusters = -(-len(chunks) // CLUSTER)
    robust = not at_truth and n_clusters >= MIN_CLUSTERS
    cov_robust = None
    if robust:
        scores: list = []
        _, H0, _, raw = objective(sim, S, z, bias, sigma, sigma_c, weights, True, True, scores)
        G = np.zeros((nw, n_clusters))
        for j, cols, part in scores:
            G[cols, j // CLUSTER] += part
        Gz = (np.linalg.pinv(H0[np.ix_(moved, moved)], rcond=1e-14, hermitian=True) @ G[moved])[zf]
        cov_robust = n_clusters / (n_clusters - 1) * (Gz @ Gz.T)
    else:
        raw = residuals(sim, bias, sigma, weights)[3]
    corr_time = {c: 1.0 if at_truth else _correlation_time(raw[c][1], 2 if c in ("encoder", "pose_xy") else 1)
                 for c in CHANNELS}
    sigma_eff = {c: sigma[c] * math.sqrt(corr_time[c]) for c in CHANNELS}
    cost, H, g, raw = objective(sim, S, z, bias, sigma_eff, sigma_c, weights, True, True)
    A_inv = np.linalg.pinv(H[np.ix_(moved, moved)], rcond=1e-14, hermitian=True)
    cov_f = A_inv[zf, zf]
    if cov_robust is not None:
        cov_f = _wider(0.5 * (cov_f + cov_f.T), 0.5 * (cov_robust + cov_robust.T))
    # the covariance of all of z, free and measured
    cov_all = np.zeros((nz, nz))
    cov_all[n_free:, n_free:] = np.diag(prior_z[n_free:] ** 2)
    if meas.size:
        J = -(A_inv @ H[np.ix_(moved, meas)])[zf]  # d z_free / d z_measured
        cov_f = cov_f + J @ cov_all[n_free:, n_free:] @ J.T
        cov_all[:n_free, n_free:] = J @ cov_all[n_free:, n_free:]
        cov_all[n_free:, :n_free] = cov_all[:n_free, n_free:].T
    cov_all[:n_free, :n_free] = 0.5 * (cov_f + cov_f.T)
    cov_z = cov_all[:n_free, :n_free]
    p_fit, pd_fit, D = full(z)
    # scaled to relative changes (additive parameters: per step of ADDITIVE)
    report = _identifiability(cov_z, free)
    std_z = np.sqrt(np.clip(np.diag(cov_z), 0.0, None))
    sd = np.where(std_z > 0, std_z, 1.0)
    corr = cov_z / np.outer(sd, sd)
    estimate, start, ci95, std = {}, {}, {}, {}
    fit_ci95: dict[str, tuple[float, float]] = {}
    fit_all = np.concatenate([p_fit, pd_fit])
    for i, (n, j) in enumerate(zip(free, idx)):
        estimate[n], start[n] = float(fit_all[j]), float(base[j])
        if n in ADDITIVE:
            s_fit = float(std_z[i] * ADDITIVE[n])
        else:  # in log, by the delta method (I_c moves with d and m_c as well as its own z)
            grad = D[j] / fit_all[j]
            s_fit = math.sqrt(max(float(grad @ cov_all @ grad), 0.0))
        ci95[n], fit_ci95[n], std[n] = _intervals(estimate[n], s_fit, model_err.get(n, 0.0), n not in ADDITIVE)
    unident = sorted({n for d in report["directions"] if d["std"] > UNIDENTIFIABLE_SPREAD for n in d["names"]},
                     key=free.index)
    derived: dict[str, tuple[float, float, float]] = {}
    if any(n in free for n in DERIVED["k_t/R"]):
        grad = np.zeros(nz)  # d log(k_t/R) / dz
        if "k_t" in zn:
            grad[zn.index("k_t")] = 1.0
        if "R" in zn:
            grad[zn.index("R")] = -1.0
        v = float(fit_all[names.index("k_t")] / fit_all[names.index("R")])
        s = math.sqrt(max(float(grad @ cov_all @ grad), 0.0))
        ci, fit_ci95["k_t/R"], _ = _intervals(v, s, model_err.get("k_t/R", 0.0), True)
        derived["k_t/R"] = (v, *ci)
    if any(n in free for n in DERIVED["yaw_inertia"]):
        # the robot's yaw inertia about G (what turning the robot sees, SkidSteerParams.yaw_inertia):
        # with d free the log fixes it and not I_c alone, which is about 1 % of it
        def yaw(v: np.ndarray) -> float:
            return yaw_inertia(**{n: float(v[names.index(n)]) for n in YAW_INERTIA_NAMES})

        v_yaw = yaw(fit_all)
        grad = np.array([(yaw(fit_all + 1e-6 * Dz) - yaw(fit_all - 1e-6 * Dz)) / 2e-6 for Dz in D.T])
        s = math.sqrt(max(float(grad @ cov_all @ grad), 0.0))
        # its interval is symmetric (as the fit's): the model's error as a fraction of its value
        ci, fit_ci95["yaw_inertia"], _ = _intervals(v_yaw, s, model_err.get("yaw_inertia", 0.0) * v_yaw, False)
        derived["yaw_inertia"] = (v_yaw, *ci)
    # the fitted parameter objects (the tie of k_e to k_t is in fit_all already)
    try:
        new_params = SkidSteerParams.from_vector(p_fit)
        new_drive = DriveParams.from_vector(pd_fit)
    except InputError as exc:
        raise SimulationError(f"identify: the fitted parameters are not a valid robot ({exc}); fix more "
                              "parameters or log a richer run") from None
    states = np.full((log.n, 10), np.nan)
    for c, (X, _, _) in zip(chunks, sim):
        states[c.a:c.b + 1] = X[:, :10]
    rms = {c: float(np.sqrt(np.mean(np.square(raw[c][1])))) if raw[c][1].size else float("nan") for c in CHANNELS}
    res_arrays = raw
    return Identification(new_params, new_drive, free, estimate, start, ci95, std, corr, rms, unident, report,
                          derived, bias.tolist(), iterations, time.perf_counter() - t_start, log.t.copy(), states,
                          res_arrays, correlation_time=corr_time,
                          interval_method="fisher+sandwich" if robust else "fisher",
                          at_limit=[n for n, v in zip(free, z) if abs(v) >= Z_MAX * (1 - 1e-9)],
                          measured_std=measured, model_std=model_err, fit_ci95=fit_ci95)


def _intervals(v: float, s_fit: float, s_model: float, log: bool) -> tuple[tuple[float, float], tuple[float, float],
                                                                          float]:
    """A figure's 95 % interval with the model's own error, without it, and its standard deviation
    with it: ``v`` with the fit's standard deviation ``s_fit`` and the model's ``s_model``, in
    quadrature, on the figure's log scale (``log``: both relative) or in its own unit."""
    s = math.hypot(s_fit, s_model)
    if log:
        return (v * math.exp(-1.96 * s), v * math.exp(1.96 * s)), \
            (v * math.exp(-1.96 * s_fit), v * math.exp(1.96 * s_fit)), v * s
    return (v - 1.96 * s, v + 1.96 * s), (v - 1.96 * s_fit, v + 1.96 * s_fit), s


def _multi_start(log: RobotLog, starts: Any, kw: dict[str, Any]) -> Identification:
    """:func:`identify` from each of ``starts``, the most likely kept (see ``starts`` there)."""
    t0 = time.perf_counter()
    free = _check_free(kw["free"])
    if isinstance(starts, (str, bytes, dict)) or not isinstance(starts, Sequence) or not starts:
        raise InputError(f"starts = {starts!r}: expected a list of starting points, each a dict of free parameters "
                         "to their starting values")
    if kw["at_truth"]:
        raise InputError("starts and at_truth=True: the truth is the one start there")
    params = SkidSteerParams.paper() if kw["params"] is None else kw["params"]
    drive = DriveParams.a4wd1() if kw["drive"] is None else kw["drive"]
    if type(params) is not SkidSteerParams or not isinstance(drive, DriveParams):
        return identify(log, **kw)  # the one-start fit names what is wrong
    fits: list[tuple[dict[str, float], Identification]] = []
    failed = []
    for k, st in enumerate(starts):
        if not isinstance(st, dict) or not st:
            raise InputError(f"starts[{k}] = {st!r}: expected a dict of free parameters to starting values")
        unknown = [n for n in st if n not in free]
        if unknown:
            raise InputError(f"starts[{k}]: {', '.join(map(str, unknown))} not among the free parameters "
                             f"({', '.join(free)})")
        values = {n: float(v) for n, v in st.items()}
        p = params.replace(**{n: v for n, v in values.items() if n in contract.SKID_PARAM_NAMES})
        d = drive.replace(**{n: v for n, v in values.items() if n in contract.DRIVE_NAMES})
        try:
            fits.append((values, identify(log, **{**kw, "params": p, "drive": d})))
        except SimulationError as exc:
            failed.append(f"starts[{k}]: {exc}")
    if not fits:
        raise SimulationError("identify: the fit failed from every start (" + "; ".join(failed) + ")")
    fits.sort(key=lambda f: f[1].misfit())
    best = fits[0][1]
    best.starts = [(values, est.misfit()) for values, est in fits]
    best.seconds = time.perf_counter() - t0
    return best


def _free_sd(H: np.ndarray, free: slice) -> np.ndarray:
    """The standard deviations of the ``free`` unknowns by ``H^-1``'s diagonal (the fit's noise
    figures taken as white), from one factorization; zero where ``H`` is singular (no step is
    then small against them)."""
    n = free.stop - free.start
    rhs = np.zeros((H.shape[0], n))
    rhs[free.start + np.arange(n), np.arange(n)] = 1.0
    try:
        var = np.diag(np.linalg.solve(H, rhs)[free])
    except np.linalg.LinAlgError:
        return np.zeros(n)
    return np.where(np.isfinite(var) & (var > 0.0), np.sqrt(np.abs(var)), 0.0)


def _wider(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The covariance that is, in every direction, the wider of ``a`` and ``b`` (both symmetric
    positive semi-definite): ``b`` whitened by ``a``, its eigenvalues raised to 1 at least, and
    coloured back. Where ``a`` is singular, ``b`` is taken."""
    w, U = np.linalg.eigh(a)
    if w.min() <= 1e-300 * max(w.max(), 1e-300):
        return b
    L = U * np.sqrt(w)
    Li = (U / np.sqrt(w)).T
    lam, V = np.linalg.eigh(Li @ b @ Li.T)
    M = L @ V
    return (M * np.maximum(lam, 1.0)) @ M.T


def _correlation_time(v: np.ndarray, interleaved: int = 1) -> float:
    """The integrated correlation time of a residual series, in samples: 1 + 2 sum of its
    autocorrelations, summed in pairs while the pairs stay positive (Geyer's initial positive
    sequence, which stops before the estimates' noise). ``interleaved`` series (the two wheels,
    a fix's x and y) are taken apart and their times averaged. At least 1."""
    taus = []
    for k in range(interleaved):
        x = np.asarray(v[k::interleaved], dtype=float)
        n = x.size
        if n < 16:
            continue
        x = x - x.mean()
        f = np.fft.rfft(x, 2 * n)
        acf = np.fft.irfft(f * np.conj(f))[:n]
        if acf[0] <= 0:
            continue
        rho = acf / acf[0]
        tau = -1.0
        for m in range(0, n // 2 - 1):
            pair = rho[2 * m] + rho[2 * m + 1]
            if pair <= 0:
                break
            tau += 2.0 * pair
        taus.append(min(max(tau, 1.0), n / 4.0))
    return float(np.mean(taus)) if taus else 1.0


def _identifiability(cov_z: np.ndarray, free: tuple[str, ...]) -> dict[str, Any]:
    """Rank, condition and the weak directions of the Fisher information (the covariance's
    inverse) in relative units: each parameter's change as a fraction of its value (per cm for
    the additive ones)."""
    w, V = np.linalg.eigh(cov_z)
    w = np.clip(w, 0.0, None)
    order = np.argsort(w)[::-1]
    dirs = []
    for m, i in enumerate(order):
        vec = V[:, i]
        vec = vec * np.sign(vec[np.argmax(np.abs(vec))])
        parts = [(abs(c), free[j], c) for j, c in enumerate(vec) if abs(c) >= 0.2]
        parts.sort(reverse=True)
        text = " ".join(f"{'+' if c >= 0 else '-'} {abs(c):.2f} {n}" for _, n, c in parts).lstrip("+ ")
        dirs.append({"index": m + 1, "std": float(math.sqrt(w[i])), "combination": text,
                     "names": [n for _, n, _ in parts], "vector": vec.tolist()})
    fisher_eig = 1.0 / np.maximum(w, 1e-300)
    rank = int(np.sum(np.sqrt(w) <= UNIDENTIFIABLE_SPREAD))
    cond = float(fisher_eig.max() / max(fisher_eig.min(), 1e-300))
    return {"rank": rank, "condition": cond, "directions": dirs}


def _estimator_states(log: RobotLog, params: SkidSteerParams, sensors: SensorSpec, dt: float) -> np.ndarray:
    """The estimator's trajectory over the log (the fit's starting guess), segment by segment, on
    the fit's own model: the wheels rolling on the radius given (the rolling-radius scale held at 1)."""
    out = np.empty((log.n, 10))
    est = Estimator(params, sensors, dt=dt, noise=EstimatorNoise.for_sensors(sensors, dt, q_rho=0.0))
    for rows in log.segments:
        first = np.flatnonzero(np.isfinite(log.pose_time[rows]))
        pose0 = tuple(log.pose[rows][first[0]]) if first.size else (0.0, 0.0, 0.0)
        if log.truth is not None and not first.size:
            pose0 = tuple(log.truth[rows.start, :3])
        est.reset(pose0=pose0, sigma_rho=0.0)
        for k in range(rows.start, rows.stop):
            fix = np.isfinite(log.pose_time[k])
            est.update(float(log.t[k] - log.t[rows.start]),
                       {"encoder": log.encoder[k] - log.encoder[rows.start], "gyro": float(log.gyro[k]),
                        "pose": log.pose[k] if fix else None,
                        "pose_time": float(log.pose_time[k] - log.t[rows.start]) if fix else None})
            out[k] = est.skid_state()
        # the wheels from their encoders: angles at the counts' middles, rates by central differences
        phi = (log.encoder[rows] + 0.5) * 2.0 * math.pi / sensors.encoder_cpr
        out[rows, 3:5] = phi
        out[rows, 8:10] = np.gradient(phi, log.t[rows], axis=0)
    return out
