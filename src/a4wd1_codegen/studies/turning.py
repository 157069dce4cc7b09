r"""The turning geometry: the effective track width against the turn, the model against measurements.

``python -m a4wd1_codegen.studies.turning [--plot FILE]`` prints the tables of
``docs/models/skid-steer.md`` and draws the figure.

Published measurements: Wang, Wu, Liang, Han, Chen and Zhao, *Analysis and Experimental
Kinematics of a Skid-Steering Wheeled Robot Based on a Laser Scanner Sensor*, Sensors 15(5),
9681-9702, 2015, on a Pioneer 3-AT on a hard floor. They report the ICR coefficient
``chi`` (the effective track width over the track) at eight path curvatures, from
``chi = 1.4662`` turning in place (``lambda = 0``) down to ``chi = 1.4115`` on the widest path
(``lambda = 7``), nearly independent of the speed between 0.1 and 0.5 m/s. The two ends of that
table are :data:`MEASURED`; the six values between them are not reproduced here.

The model's side of the comparison is :func:`a4wd1_codegen.turning.turning_geometry` on the
Pioneer's vendor geometry (:func:`a4wd1_codegen.turning.pioneer_3at`), at 0.3 m/s on the outer
side, with the regularized Coulomb law and with the tyre law (:class:`~a4wd1_codegen.tyre.TyreParams`).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..artifacts import load
from ..checks import positive, real_number
from ..control import make_controller
from ..errors import InputError
from ..mujoco_plant import ModelRobot, MujocoRobot
from ..params import SkidSteerParams, skid_steer_params
from ..plan import start_pose
from ..scenarios import get_scenario
from ..turning import TurningGeometry, pioneer_3at, turning_geometry
from ..tyre import TyreParams
from .experiments import CONTROL_DT, available, engine_robot

#: Wang et al. 2015, Table 3: the Pioneer 3-AT's ICR coefficient at the path-curvature variable
#: lambda = 0 (turning in place) and lambda = 7 (the widest of the eight paths)
MEASURED = {0.0: 1.4662, 7.0: 1.4115}
#: where the preset's lateral stiffness is fitted (:func:`fit_k_y`): the widest path
FITTED_AT = 7.0
#: the path-curvature variables of the comparison (the source's eight: 0 to 7)
LAMBDAS = tuple(float(k) for k in range(8))
#: the outer side's rim speed [m/s], within the source's 0.1-0.5 m/s
SPEED = 0.3
#: the longitudinal stiffnesses per unit load over which the lateral one is fitted to lambda = 7
K_X_RANGE = (5.0, 10.0, 20.0)
#: the plants a held turn runs on (the engines where installed): the regularized model and the engines
PLANTS = ("model", "MuJoCo", "Drake")
#: the wheel-speed loop that holds each side's rim speed on a plant: its bandwidth and integral
#: rate [1/s] on a side's inertia as it drives half the robot (2 I_w + m r^2 / 2), how long a held
#: turn runs and over how much of its end it is averaged [s]
HOLD_BANDWIDTH, HOLD_INTEGRAL = 20.0, 5.0
HOLD_DURATION, HOLD_AVERAGE = 3.0, 1.0
#: the side torque of :func:`lift_table` at mu = 0.6 [N m]: 1.5 times MuJoCo's breakaway there
LIFT_TORQUE = 0.26


#: a held turn whose wheels are off the floor (some wheel carrying no load) in more than this share
#: of its averaged samples bounces: its chi is not a turning geometry
BOUNCING = 0.05


@dataclass(frozen=True)
class HeldTurn:
    """A turn on a plant with each side's rim speed held by a PI loop at 1 kHz, averaged over the
    run's end: the rim speeds reached [m/s], the body-frame velocity [m/s], the yaw rate [rad/s],
    and the share of the averaged samples in which some wheel carried no load (``unloaded``: the
    engines' own contact forces; the model's quasi-static loads)."""

    plant: str
    v_R: float
    v_L: float
    u: float
    w: float
    omega: float
    L: float
    unloaded: float

    @property
    def lam(self) -> float:
        """The path-curvature variable of the rim speeds reached."""
        return (self.v_R + self.v_L) / (self.v_R - self.v_L)

    @property
    def chi(self) -> float:
        """The ICR coefficient: (v_R - v_L) / (omega L)."""
        return (self.v_R - self.v_L) / (self.omega * self.L)

    @property
    def bounces(self) -> bool:
        """Some wheel off the floor in more than :data:`BOUNCING` of the samples."""
        return self.unloaded > BOUNCING


def plants() -> tuple[str, ...]:
    """The plants of :data:`PLANTS` this machine runs (Drake only where it is installed)."""
    return tuple(p for p in PLANTS if p == "model" or available(p))


def held_turn(plant: str, params: SkidSteerParams, v_R: float, v_L: float, duration: float = HOLD_DURATION,
              average: float = HOLD_AVERAGE) -> HeldTurn:
    """The robot ``params`` on ``plant`` (one of :data:`PLANTS`) from rest, each side's rim speed
    driven to ``v_R``, ``v_L`` (they must differ) by a PI loop on its wheels' rate
    (:data:`HOLD_BANDWIDTH`, :data:`HOLD_INTEGRAL`) sampled every 1 ms, averaged over the last
    ``average`` s (at least one sample) of ``duration``."""
    if plant not in PLANTS:
        raise InputError(f"plant = {plant!r}: expected one of {', '.join(PLANTS)}")
    skid_steer_params(params, "a held turn")
    v_R = real_number(v_R, "v_R", unit="m/s", what="", magnitude=None)
    v_L = real_number(v_L, "v_L", unit="m/s", what="", magnitude=None)
    if v_R == v_L:
        raise InputError(f"v_R = v_L = {v_R:g} m/s: a turn needs the sides' speeds to differ")
    duration, average = positive(duration, "duration"), positive(average, "average")
    n, n_avg = int(round(duration / CONTROL_DT)), int(round(average / CONTROL_DT))
    if not 1 <= n_avg <= n:
        raise InputError(f"average = {average:g} s, duration = {duration:g} s: the average must span at least one "
                         f"{CONTROL_DT * 1e3:g} ms sample and no more than the run")
    if plant == "model":
        bot, model_loads = ModelRobot(params, backend="c"), _model_loads(params)
        loads = lambda: model_loads(bot.state())  # noqa: E731 - the model's loads at its state
    else:
        bot = engine_robot(plant, params)
        loads = bot.wheel_loads
    bot.reset()
    ref = np.array([v_R, v_L]) / params.r
    kp = HOLD_BANDWIDTH * (2 * params.I_w + params.m * params.r**2 / 2)
    ki = HOLD_INTEGRAL * kp
    acc = np.zeros(2)
    sums, unloaded = np.zeros(5), 0
    for k in range(n):
        x = bot.state()
        err = ref - x[8:10]
        acc += err * CONTROL_DT
        bot.step(kp * err + ki * acc, CONTROL_DT)
        if k >= n - n_avg:
            x = bot.state()
            c, s = math.cos(x[2]), math.sin(x[2])
            sums += [x[8] * params.r, x[9] * params.r, c * x[5] + s * x[6], -s * x[5] + c * x[6], x[7]]
            unloaded += int(np.min(loads()) <= 0.0)
    vr, vl, u, w, om = sums / n_avg
    return HeldTurn(plant, float(vr), float(vl), float(u), float(w), float(om), params.L, unloaded / n_avg)


def _model_loads(params: SkidSteerParams):
    """The regularized model's four wheel loads at a state, as a function of the state."""
    ff, p = load("casadi", model="skid_steer")["friction_forces"], params.as_vector()
    return lambda x: np.asarray(ff(x, p)[2]).ravel()


def held_geometry(params: SkidSteerParams, lam=(0.0, 1.0, 3.0, 7.0), speed: float = SPEED) -> dict[str, list[HeldTurn]]:
    """:func:`held_turn` at each ``lam`` (outer side at ``speed``) on each of :func:`plants`."""
    return {plant: [held_turn(plant, params, speed, speed * (lm - 1) / (lm + 1)) for lm in lam] for plant in plants()}


def held_table(held: dict[str, list[HeldTurn]], params: SkidSteerParams) -> str:
    """The held turns' ICR coefficients by plant (with the share of samples in which some wheel
    was off the floor, where it is above :data:`BOUNCING`), beside the model's steady turns on
    both laws at the lambda the first plant's loop reached (the plants reach the same to 0.01)."""
    names = list(held)
    out = ["| λ | " + " | ".join(f"χ: {n}" for n in names) + " | steady turn: regularized | tyre law (preset) |",
           "|---|" + "---|" * (len(names) + 2)]

    def cell(h: HeldTurn) -> str:
        return f"{h.chi:.4f}" + (f" (a wheel off the floor in {h.unloaded:.0%} of the samples)" if h.bounces else "")

    reached = [ref.lam for ref in held[names[0]]]
    steady = geometries(params, lam=reached)
    for i, lam in enumerate(reached):
        out.append(f"| {lam:.2f} | " + " | ".join(cell(held[n][i]) for n in names) +
                   f" | {steady['regularized'].chi[i]:.4f} | {steady['tyre'].chi[i]:.4f} |")
    return "\n".join(out)


def geometries(params: SkidSteerParams, tyre: TyreParams | None = None, lam=LAMBDAS,
               speed: float = SPEED) -> dict[str, TurningGeometry]:
    """``params``' steady turns on the regularized law and on the tyre law, by the law's name."""
    return {"regularized": turning_geometry(params, lam, speed, "regularized"),
            "tyre": turning_geometry(params, lam, speed, "tyre", tyre)}


def fit_k_y(k_x: float, target: float = MEASURED[FITTED_AT], lam: float = FITTED_AT, params: SkidSteerParams | None = None,
            speed: float = SPEED) -> float:
    """The lateral stiffness per unit load that gives the Pioneer the ICR coefficient ``target`` at
    ``lam``, with the longitudinal one ``k_x`` (bisection over [0.2 k_x, k_x]: chi falls as k_y
    does)."""
    p = pioneer_3at() if params is None else params
    lo, hi = 0.2 * k_x, k_x

    def chi(k_y: float) -> float:
        return float(turning_geometry(p, [lam], speed, "tyre", TyreParams(k_x=k_x, k_y=k_y)).chi[0])

    if not chi(lo) < target < chi(hi):
        raise InputError(f"target = {target:g}: chi at lambda = {lam:g} reaches only {chi(lo):.4f} to {chi(hi):.4f} "
                         f"with k_x = {k_x:g} and k_y in [{lo:g}, {hi:g}]")
    for _ in range(40):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if chi(mid) > target else (mid, hi)
    return (lo + hi) / 2


def pioneer_table(geo: dict[str, TurningGeometry]) -> str:
    """The Pioneer's ICR coefficient against lambda: the measurements' ends and the two laws."""
    out = ["| λ | measured χ | regularized law | tyre law (preset) | G's radius (tyre law) |", "|---|---|---|---|---|"]
    reg, tyre = geo["regularized"], geo["tyre"]

    def cell(chi: float, meas: float | None) -> str:
        return f"{chi:.4f}" + ("" if meas is None else f" ({(chi / meas - 1) * 100 + 0.0:+.2f} %)")

    for i, lam in enumerate(reg.lam):
        meas = MEASURED.get(float(lam))
        fitted = " (k_y fitted to it)" if float(lam) == FITTED_AT else ""
        out.append(f"| {lam:g} | {'—' if meas is None else f'{meas:.4f}'} | {cell(reg.chi[i], meas)} | "
                   f"{cell(tyre.chi[i], meas)}{fitted} | "
                   f"{tyre.radius[i]:.2f} m |")
    return "\n".join(out)


def a4wd1_table(geo: dict[str, TurningGeometry]) -> str:
    """The A4WD1's effective track width and side ICRs against lambda, on both laws."""
    out = ["| λ | χ: regularized / tyre | effective track: regularized / tyre | right side's ICR y_R | left side's ICR y_L "
           "| G's radius | slowest eigenvalue, rim speeds held |", "|---|---|---|---|---|---|---|"]
    reg, tyre = geo["regularized"], geo["tyre"]
    for i, lam in enumerate(reg.lam):
        out.append(f"| {lam:g} | {reg.chi[i]:.3f} / {tyre.chi[i]:.3f} | {reg.track_width[i] * 100:.1f} / "
                   f"{tyre.track_width[i] * 100:.1f} cm | {reg.icr_right[i] * 100:.1f} / {tyre.icr_right[i] * 100:.1f} cm | "
                   f"{reg.icr_left[i] * 100:.1f} / {tyre.icr_left[i] * 100:.1f} cm | "
                   f"{reg.radius[i]:.2f} / {tyre.radius[i]:.2f} m | {reg.turns[i].slowest:.0f} / {tyre.turns[i].slowest:.0f} 1/s |")
    return "\n".join(out)


def fits(k_xs=K_X_RANGE) -> dict[float, tuple[float, np.ndarray]]:
    """For each ``k_x``, the ``k_y`` fitted to lambda = 7 and the Pioneer's chi at every lambda."""
    p = pioneer_3at()
    out = {}
    for k_x in k_xs:
        k_y = fit_k_y(k_x)
        out[k_x] = (k_y, turning_geometry(p, LAMBDAS, SPEED, "tyre", TyreParams(k_x=k_x, k_y=k_y)).chi)
    return out


def fits_table(fitted: dict[float, tuple[float, np.ndarray]]) -> str:
    """How much the tyre law's interior depends on the stiffness the two ends do not fix: the
    fits of :func:`fits`, and at each lambda their spread (largest over smallest, less one)."""
    out = ["| k_x | fitted k_y | " + " | ".join(f"χ at λ = {lam:g}" for lam in LAMBDAS) + " |",
           "|---|---|" + "---|" * len(LAMBDAS)]
    for k_x, (k_y, chi) in fitted.items():
        out.append(f"| {k_x:g} | {k_y:.2f} 1/rad | " + " | ".join(f"{c:.4f}" for c in chi) + " |")
    chis = np.array([chi for _, chi in fitted.values()])
    spread = chis.max(axis=0) / chis.min(axis=0) - 1
    out.append("| spread | | " + " | ".join(f"{s * 100:.1f} %" for s in spread) + " |")
    return "\n".join(out)


def at_radius(half_tracks: float, params: SkidSteerParams | None = None, tyre: TyreParams | None = None,
              speed: float = SPEED) -> tuple[float, float]:
    """The model's lambda at which G's circle has the radius ``half_tracks`` times L/2, and chi
    there (the tyre law): the source's lambda read as the measured radius rather than the wheels'
    speed ratio. Interpolated on a grid of lambda 0.1 apart."""
    p = pioneer_3at() if params is None else params
    lam = np.arange(0.0, half_tracks + 0.05, 0.1)
    geo = turning_geometry(p, lam, speed, "tyre", tyre)
    rad = geo.radius / (p.L / 2)
    at = float(np.interp(half_tracks, rad, lam))
    return at, float(np.interp(at, lam, geo.chi))


def speed_table(speeds=(0.03, 0.1, 0.3, 0.5, 1.0)) -> str:
    """The tyre law's ICR coefficient against the outer side's speed: the Pioneer at lambda = 3 and
    the A4WD1 at lambda = 1 (the law is the same at every slip ratio well above v_s; the load
    transfer and the centripetal force, and below about 0.1 m/s the slip-speed scale v_s, are not)."""
    out = ["| outer side's speed | Pioneer 3-AT, λ = 3 | A4WD1, λ = 1 |", "|---|---|---|"]
    for v in speeds:
        p3 = turning_geometry(pioneer_3at(), [3.0], v, "tyre").chi[0]
        a4 = turning_geometry(SkidSteerParams.paper(), [1.0], v, "tyre").chi[0]
        out.append(f"| {v:g} m/s | {p3:.4f} | {a4:.4f} |")
    return "\n".join(out)


def mass_centre_table(offsets=(-0.02, -0.01, 0.0, 0.01, 0.02)) -> str:
    """The Pioneer's ICR coefficient turning in place (both laws slide: the same) against its
    mass centre's place ahead of midway between the axles, which its description does not give."""
    out = ["| mass centre ahead of midway | χ turning in place |", "|---|---|"]
    for d in offsets:
        chi = turning_geometry(pioneer_3at().replace(d=d), [0.0], SPEED).chi[0]
        out.append(f"| {d * 100:+g} cm | {chi:.4f} |")
    return "\n".join(out)


def lift_table(mus=(0.1, 0.3, 0.6, 1.0), duration: float = 2.0) -> str:
    """MuJoCo's A4WD1 spinning in place at 1.5 times its breakaway torque at mu = 0.6, scaled with
    mu, from rest for ``duration`` s: how far G rides above its height at rest (the wheels'
    radius) and how many of the four wheels touch, over the last second, against the spin."""
    out = ["| μ | G above its rest height | wheels touching (of 4) | yaw rate | rim speed |", "|---|---|---|---|---|"]
    n = int(round(duration / CONTROL_DT))
    for mu in mus:
        params = SkidSteerParams.paper().replace(mu=mu)
        bot = MujocoRobot(params)
        bot.reset()
        rest = float(bot.data.qpos[2])  # the chassis frame's height, settled on the floor
        tau = LIFT_TORQUE * mu / 0.6
        z, touching = [], []
        for k in range(n):
            bot.step([tau, -tau], CONTROL_DT)
            if k >= n - int(round(1.0 / CONTROL_DT)):
                z.append(float(bot.data.qpos[2]))
                touching.append(int(np.sum(bot.wheel_loads() > 0)))
        x = bot.state()
        out.append(f"| {mu:g} | {(np.mean(z) - rest) * 1e6:.0f} µm | {np.mean(touching):.2f} | {x[7]:.1f} rad/s | "
                   f"{x[8] * params.r:.2f} m/s |")
    return "\n".join(out)


def tracking_contact_table(mus=(0.3, 0.6, 1.0), duration: float = 10.0) -> str:
    """MuJoCo's A4WD1 under the skid-steer controller on Test 2's ellipse (sampled at 1 ms, its
    friction estimate 0.6): the share of the samples (every 5 ms) in which some wheel carries no
    contact force, over the first ``duration`` s."""
    scn = get_scenario("test2")
    out = ["| μ | some wheel off the floor |", "|---|---|"]
    for mu in mus:
        plant = SkidSteerParams.paper().replace(mu=mu)
        ctrl = make_controller("skid_steer", dt=CONTROL_DT)
        bot = MujocoRobot(plant)
        bot.reset(start_pose(scn, plant))
        ctrl.reset()
        off = []
        for k in range(int(round(duration / CONTROL_DT))):
            t = k * CONTROL_DT
            y, yd, ydd = scn.trajectory(np.array([t]))
            bot.step(ctrl.step(t, bot.state(), [*y[0], *yd[0], *ydd[0]]), CONTROL_DT)
            if k % 5 == 0:
                off.append(bot.wheel_loads().min() <= 0.0)
        out.append(f"| {mu:g} | {np.mean(off):.0%} of the samples |")
    return "\n".join(out)


def creep_table(params: SkidSteerParams, v_ss=(3e-3, 1e-3, 3e-4, 1e-4), lam=(0.0, 1.0, 3.0, 7.0)) -> str:
    """The regularized law's ICR coefficient against its slip-speed scale ``v_s``: how much of a
    turn's geometry is the law's creep."""
    out = ["| v_s | " + " | ".join(f"χ at λ = {lm:g}" for lm in lam) + " |", "|---|" + "---|" * len(lam)]
    for v_s in v_ss:
        chi = turning_geometry(params.replace(v_s=v_s), lam, SPEED, "regularized").chi
        out.append(f"| {v_s * 1e3:g} mm/s | " + " | ".join(f"{c:.4f}" for c in chi) + " |")
    return "\n".join(out)


def figure(path: Path, pioneer: dict[str, TurningGeometry], a4wd1: dict[str, TurningGeometry]) -> Path:
    """The ICR coefficient against lambda for the Pioneer (with the measurements) and the A4WD1,
    and the A4WD1's side ICRs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(13, 3.8))
    styles = {"regularized": dict(color="#2471a3", ls="--", marker="s"), "tyre": dict(color="#c0392b", ls="-", marker="o")}
    labels = {"regularized": "regularized Coulomb law", "tyre": "tyre law (preset)"}
    for law, g in pioneer.items():
        ax1.plot(g.lam, g.chi, label=labels[law], ms=4, **styles[law])
    lam_m, chi_m = zip(*sorted(MEASURED.items()))
    ax1.plot(lam_m, chi_m, "k*", ms=11, label="measured (Wang et al. 2015)")
    ax1.set_title("Pioneer 3-AT, vendor geometry")
    for law, g in a4wd1.items():
        ax2.plot(g.lam, g.chi, label=labels[law], ms=4, **styles[law])
        ax3.plot(g.lam, g.icr_left * 100, ms=4, **styles[law])
        ax3.plot(g.lam, g.icr_right * 100, ms=4, **styles[law])
    ax2.set_title("A4WD1 (the preset)")
    for ax in (ax1, ax2):
        ax.set_xlabel("λ = (v_R + v_L) / (v_R − v_L)")
        ax.set_ylabel("χ = effective track / track")
        ax.grid(alpha=0.3)
        ax.legend(frameon=False, fontsize=8)
    half = a4wd1["regularized"].turns[0].L / 2 * 100
    ax3.axhline(half, color="0.5", lw=0.8)
    ax3.axhline(-half, color="0.5", lw=0.8)
    ax3.set_xlabel("λ")
    ax3.set_ylabel("side ICRs y_L (top), y_R (bottom) [cm]")
    ax3.set_title("A4WD1: the side ICRs (grey: the wheels)")
    ax3.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["BOUNCING", "FITTED_AT", "HOLD_AVERAGE", "HOLD_BANDWIDTH", "HOLD_DURATION", "HOLD_INTEGRAL", "K_X_RANGE",
           "LAMBDAS", "LIFT_TORQUE", "MEASURED", "PLANTS", "SPEED", "a4wd1_table", "at_radius", "creep_table",
           "figure", "fit_k_y", "fits", "fits_table", "geometries", "held_geometry", "held_table", "held_turn",
           "HeldTurn", "lift_table", "mass_centre_table", "pioneer_table", "plants", "speed_table",
           "tracking_contact_table"]


def main(argv: list[str] | None = None) -> None:  # pragma: no cover - prints the docs' numbers
    parser = argparse.ArgumentParser(description="The turning geometry of the skid-steer model against measurements.")
    parser.add_argument("--plot", type=Path, help="draw the figure into this PNG file")
    args = parser.parse_args(argv)
    pioneer = geometries(pioneer_3at())
    a4wd1 = geometries(SkidSteerParams.paper())
    print(f"Pioneer 3-AT, vendor geometry, {SPEED:g} m/s on the outer side (in brackets: against the measurement):\n")
    print(pioneer_table(pioneer))
    print("\nThe tyre law's lateral stiffness fitted to lambda = 7 for other longitudinal ones:\n")
    print(fits_table(fits()))
    print("\nThe Pioneer turning in place against its mass centre's place (regularized law):\n")
    print(mass_centre_table())
    print("\nThe tyre law against the speed:\n")
    print(speed_table())
    lam7, chi7 = at_radius(7.0)
    print(f"\nG's radius at 7 half-tracks (the source's lambda read as the radius): the model's lambda = {lam7:.2f}, "
          f"chi = {chi7:.4f} ({(chi7 / MEASURED[7.0] - 1) * 100:+.2f} % against the measurement)")
    print(f"\nA4WD1 (the preset), {SPEED:g} m/s on the outer side, regularized / tyre law:\n")
    print(a4wd1_table(a4wd1))
    print("\nA4WD1: the regularized law's ICR coefficient against its slip-speed scale v_s:\n")
    print(creep_table(SkidSteerParams.paper()))
    for name, params in (("Pioneer 3-AT", pioneer_3at()), ("A4WD1", SkidSteerParams.paper())):
        print(f"\n{name}: each side's rim speed held by a PI loop at 1 kHz, {HOLD_DURATION:g} s from rest, "
              f"the last {HOLD_AVERAGE:g} s averaged:\n")
        print(held_table(held_geometry(params), params))

    if available("MuJoCo"):
        print("\nMuJoCo's A4WD1 spinning in place at 1.5 times its breakaway torque:\n")
        print(lift_table())
        print("\nMuJoCo's A4WD1 under the skid-steer controller on Test 2's ellipse, its first 10 s:\n")
        print(tracking_contact_table())
    if args.plot is not None:
        print(f"\nwrote {figure(args.plot, pioneer, a4wd1)}")


if __name__ == "__main__":  # pragma: no cover
    main()
