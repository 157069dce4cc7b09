"""Gain tuning of the skid-steer controller on the generated dynamics (``a4wd1 tune``).

The tuned variables are the outer NPID gains (the same on both axes: k_p, k_d, k_i, gamma) and
the inner body-velocity loop's (k_u, k_omega, ki_u, ki_omega), searched in log space by
Nelder-Mead (scipy) on closed-loop runs of the skid-steer model (the generated C, RK4) along
the Test 2 ellipse, with the controller's friction estimate fixed at mu = 0.6 while the floor's
mu takes each value of ``mus``. The objective, robustness over mu first:

    J = mean over mu of (max |e| after 3 s / 1 cm)^2  +  0.01 * mean over mu of (energy / 10 J)
        + 100 for any run that diverges, saturates its torque bound, or whose linearized NPID is
          not Hurwitz (Routh-Hurwitz, see gains.py)

where the energy is the integral of |tau_R dphi_R| + |tau_L dphi_L|. Tracking dominates; the
energy term breaks ties toward gentler gains.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..contract import MU_ESTIMATE
from ..errors import InputError, SimulationError
from ..gains import Gains, analyse
from ..params import SkidControllerParams, SkidSteerParams
from ..scenarios import get_scenario
from ..simulate import simulate
from .validate import energy as run_energy

MUS = (0.3, MU_ESTIMATE, 1.0)
#: the variables, in the order of the search vector
NAMES = ("k_p", "k_d", "k_i", "gamma", "k_u", "k_omega", "ki_u", "ki_omega")
PENALTY = 100.0


@dataclass(frozen=True)
class Evaluation:
    x: tuple[float, ...]  # the variables, NAMES order
    cost: float
    max_e_after_3s: tuple[float, ...]  # per mu [m]
    energy: tuple[float, ...]  # per mu [J]
    peak_tau: tuple[float, ...]  # per mu [N m]
    feasible: bool

    def gains(self) -> tuple[Gains, SkidControllerParams]:
        return split(np.asarray(self.x))


def split(x: np.ndarray) -> tuple[Gains, SkidControllerParams]:
    k_p, k_d, k_i, gamma, k_u, k_w, ki_u, ki_w = (float(v) for v in x)
    return (Gains(k_p=k_p, k_d=k_d, k_i=k_i, gamma=gamma),
            SkidControllerParams.paper().replace(k_u=k_u, k_omega=k_w, ki_u=ki_u, ki_omega=ki_w))


def hand_picked() -> np.ndarray:
    """The shipped defaults: the paper's Test 2 NPID gains and the inner loop's defaults."""
    g = get_scenario("test2-skid-ctrl").gains
    c = SkidControllerParams.paper()
    return np.array([g.k_p[0], g.k_d[0], g.k_i[0], g.gamma[0], c.k_u, c.k_omega, c.ki_u, c.ki_omega])


def evaluate(x: np.ndarray, mus=MUS, duration: float = 10.0) -> Evaluation:
    """The objective J at the variables ``x`` (see the module doc)."""
    gains, ctrl = split(x)
    feasible = analyse(gains.k_p[0], gains.k_d[0], gains.k_i[0], gains.gamma[0]).stable
    scn = get_scenario("test2-skid-ctrl").with_(gains=gains, controller=ctrl)
    errs, energy, peak = [], [], []
    for mu in mus:
        try:
            r = simulate(scn, duration=duration, params=SkidSteerParams.paper().replace(mu=mu))
        except SimulationError:
            errs.append(math.inf)
            energy.append(math.inf)
            peak.append(math.inf)
            feasible = False
            continue
        after = r.t >= 3.0
        errs.append(float(r.error_norm[after].max()))
        energy.append(run_energy(r.t, r.tau, r.x))
        peak.append(float(np.abs(r.tau).max()))
        if peak[-1] >= ctrl.tau_max - 1e-9:
            feasible = False
    if all(math.isfinite(e) for e in errs):
        cost = float(np.mean((np.array(errs) / 0.01) ** 2) + 0.01 * np.mean(np.array(energy) / 10.0))
    else:
        cost = math.inf
    if not feasible:
        cost = (cost if math.isfinite(cost) else 0.0) + PENALTY
    return Evaluation(tuple(float(v) for v in x), cost, tuple(errs), tuple(energy), tuple(peak), feasible)


@dataclass(frozen=True)
class TuneResult:
    start: Evaluation
    best: Evaluation
    evaluations: int
    seconds: float
    check_start: Evaluation  # on 20 s runs
    check_best: Evaluation


def tune(evals: int = 200, mus=MUS, duration: float = 10.0) -> TuneResult:
    """Nelder-Mead from the hand-picked gains, ``evals`` objective evaluations at most."""
    try:
        from scipy.optimize import minimize
    except ImportError:  # pragma: no cover - the dev extra installs it
        raise InputError("gain tuning needs scipy: pip install 'a4wd1-codegen[tune]'") from None
    if isinstance(evals, bool) or not isinstance(evals, int) or not 1 <= evals <= 100_000:
        raise InputError(f"evals = {evals!r}: must be an integer from 1 to 100000")
    t0 = time.perf_counter()
    x0 = hand_picked()
    seen: dict[tuple, Evaluation] = {}

    def f(logx: np.ndarray) -> float:
        key = tuple(np.round(logx, 12))
        if key not in seen:
            seen[key] = evaluate(np.exp(logx), mus, duration)
        return seen[key].cost

    res = minimize(f, np.log(x0), method="Nelder-Mead",
                   options={"maxfev": evals, "xatol": 1e-3, "fatol": 1e-4, "initial_simplex": None})
    best = min(seen.values(), key=lambda e: e.cost)
    start = evaluate(x0, mus, duration)
    del res
    return TuneResult(start, best, len(seen), time.perf_counter() - t0,
                      evaluate(x0, mus, 20.0), evaluate(np.asarray(best.x), mus, 20.0))


def report_markdown(r: TuneResult, mus=MUS) -> str:
    def row(label: str, e: Evaluation) -> str:
        return (f"| {label} | " + ", ".join(f"{v:.3g}" for v in e.x) + f" | {e.cost:.3f} | "
                + ", ".join(f"{100 * v:.2f}" for v in e.max_e_after_3s) + " | "
                + ", ".join(f"{v:.1f}" for v in e.energy) + " | " + ", ".join(f"{v:.3f}" for v in e.peak_tau) + " |")

    L = ["# Gain tuning of the skid-steer controller", "",
         "Written by `a4wd1 tune`. Objective and method: `a4wd1_codegen/tuning.py` (robust over mu = "
         + ", ".join(f"{m:g}" for m in mus) + f", the controller's estimate fixed at {MU_ESTIMATE:g}).", "",
         f"{r.evaluations} evaluations in {r.seconds:.1f} s.", "",
         "| gains | " + ", ".join(NAMES) + " | J | max \\|e\\| after 3 s [cm] per mu | energy [J] per mu | peak \\|tau\\| [N m] per mu |",
         "|---|---|---|---|---|---|",
         row("hand-picked, 10 s (searched)", r.start), row("tuned, 10 s (searched)", r.best),
         row("hand-picked, 20 s (check)", r.check_start), row("tuned, 20 s (check)", r.check_best), ""]
    return "\n".join(L)
