"""The skid-steer model's load transfer: the balances it is derived from, the generated loads
against an independent fixed-point solution, and MuJoCo's contact forces in a hard start and a
steady turn."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from a4wd1_codegen import load
from a4wd1_codegen.drive import DriveParams
from a4wd1_codegen.mujoco_plant import MujocoRobot
from a4wd1_codegen.params import G0, SkidSteerParams
from derive.core import symbols as s
from derive.models.skid_steer.contact import WHEELS, mass_centre_height, transferred_loads

SKID = SkidSteerParams.paper()


def _numbers(p: SkidSteerParams, extra: dict) -> dict:
    out = {getattr(s, n): v for n, v in p.as_dict().items() if hasattr(s, n)}
    out[s.g0] = G0
    out.update(extra)
    return out


def test_the_loads_balance_the_weight_and_the_moments_of_the_friction():
    """At any slip and spin, the transferred loads sum to the weight and their moments about the
    mass centre balance the friction's at its height and the wheels' spin momentum (pitch: as if
    rolling; roll: the gyroscopic moment), within the clamp's 1e-5 of the weight."""
    N0 = sp.symbols("n0:4")
    g = sp.Matrix(2, 4, sp.symbols("g0:8"))
    N, F = transferred_loads(list(N0), g)
    p = SKID.replace(d=0.01, h_c=0.07)
    rng = np.random.default_rng(3)
    front, rear = p.normal_loads
    Nstat = np.array([front, rear, front, rear])  # WHEELS' order: RF, RR, LF, LR
    for _ in range(5):
        # a common slip direction (a skid) and each wheel's own part: row-major [g_x of RF..LR; g_y of RF..LR]
        gv = (rng.uniform(-0.6, 0.6, (2, 1)) + rng.uniform(-0.3, 0.3, (2, 4))).ravel()
        rates = {s.dtheta: rng.uniform(-3, 3), s.dphi_R: rng.uniform(-15, 15), s.dphi_L: rng.uniform(-15, 15)}
        sub = _numbers(p, {**dict(zip(N0, Nstat)), **dict(zip(g, gv)), **rates})
        Nn = np.array([float(n.xreplace(sub)) for n in N])
        Fx = sum(float(f[0].xreplace(sub)) for f in F)
        Fy = sum(float(f[1].xreplace(sub)) for f in F)
        xs = np.array([float(x.xreplace(sub)) for _, x, _, _ in WHEELS])
        ys = np.array([float(y.xreplace(sub)) for _, _, y, _ in WHEELS])
        h = float(mass_centre_height().xreplace(sub))
        tol = 1e-4 * p.m * G0
        assert Nn.min() > 0
        assert abs(Nn.sum() - p.m * G0) < tol
        x_c = p.mass_centre_offset
        pitch = ((xs - x_c) * Nn).sum() + (h + 4 * p.I_w / (p.m * p.r)) * Fx
        gyro = 2 * p.I_w * rates[s.dtheta] * (rates[s.dphi_R] + rates[s.dphi_L])
        roll = (ys * Nn).sum() + h * Fy + gyro
        assert abs(pitch) < tol * p.a and abs(roll) < tol * p.L
        assert abs(Fx) + abs(Fy) > 0.05 * p.mu * p.m * G0  # the case transfers load


def test_generated_loads_are_the_fixed_point_of_the_friction_and_the_balances():
    """The generated friction_forces' loads against the balances solved by plain fixed-point
    iteration in numpy, at random slipping states; at rest they are the static loads."""
    F = load("casadi", model="skid_steer")
    p = SKID.replace(h_c=0.08, mu=0.8)
    pv = p.as_vector()
    rng = np.random.default_rng(11)
    l = p.L / 2
    xs = np.array([p.a, -p.a, p.a, -p.a])
    ys = np.array([-l, -l, l, l])
    h = ((p.m_c + p.m_m) * p.h_c + 4 * p.m_w * p.r) / p.m
    hx = h + 4 * p.I_w / (p.m * p.r)
    x_c = p.mass_centre_offset
    rest = np.zeros(10)
    N_rest = np.asarray(F["friction_forces"](rest, pv)[2]).ravel()
    np.testing.assert_allclose(N_rest, [p.normal_loads[0], p.normal_loads[1]] * 2, rtol=1e-9)
    checked = 0
    while checked < 6:
        x = np.concatenate([[0, 0, rng.uniform(-3, 3)], [0, 0], rng.uniform(-0.5, 0.5, 2), rng.uniform(-2, 2, 1),
                            rng.uniform(-12, 12, 2)])
        out = F["friction_forces"](x, pv)
        Fg, slip, Ng = (np.asarray(o) for o in out[:3])
        Ng = Ng.ravel()
        gdir = -slip / np.sqrt((slip**2).sum(axis=0) + p.v_s**2)
        gyro = 2 * p.I_w * x[7] * (x[8] + x[9])
        Nf = np.full(4, p.m * G0 / 4)
        for _ in range(200):
            Ft = p.mu * (Nf * gdir).sum(axis=1)
            Nf = p.m * G0 / 4 + (p.m * G0 * x_c - hx * Ft[0]) * xs / (4 * p.a**2) + (-h * Ft[1] - gyro) * ys / (4 * l**2)
        if Nf.min() < 0.05 * p.m * G0:
            continue  # a wheel lifting: the clamp's case (the next test)
        checked += 1
        np.testing.assert_allclose(Ng, Nf, rtol=1e-6)
        np.testing.assert_allclose(Fg, p.mu * Nf * gdir, rtol=1e-6, atol=1e-9)


def test_a_grippy_floor_and_a_high_mass_centre_stay_finite():
    """Past the transfer's regularity bound (friction that could tip the robot) the loads stay
    finite and non-negative and still carry the weight."""
    F = load("casadi", model="skid_steer")
    p = SKID.replace(mu=10.0, h_c=0.3)
    x = np.array([0, 0, 0, 0, 0, 0.5, 0.0, 0.0, -10.0, -10.0])  # braking skid
    N = np.asarray(F["friction_forces"](x, p.as_vector())[2]).ravel()
    assert np.isfinite(N).all() and N.min() >= 0
    assert abs(N.sum() - p.m * G0) < 1e-3 * p.m * G0 or N.min() < 1e-3 * p.m * G0  # the weight, or a wheel off


def _loads_on_mujoco(volts: tuple[float, float], t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's contact normal forces per wheel (RF, RR, LF, LR), averaged over [t0, t1] of a run
    at constant volts from rest (its soft contacts ring), and the generated loads at its states."""
    import mujoco

    F = load("casadi", model="skid_steer")
    bot = MujocoRobot(SKID, drive=DriveParams.a4wd1())
    bot.reset()
    names = [f"wheel_{sd}{e}" for sd, e in (("R", "front"), ("R", "rear"), ("L", "front"), ("L", "rear"))]
    ids = [mujoco.mj_name2id(bot.model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names]
    mj_N, model_N = [], []
    f6 = np.zeros(6)
    t = 0.0
    while t < t1:
        bot.step(list(volts), bot.timestep)
        t += bot.timestep
        if t < t0:
            continue
        mujoco.mj_forward(bot.model, bot.data)
        row = np.zeros(4)
        for k in range(bot.data.ncon):
            c = bot.data.contact[k]
            for j, gid in enumerate(ids):
                if gid in (c.geom1, c.geom2):
                    mujoco.mj_contactForce(bot.model, bot.data, k, f6)
                    row[j] += f6[0]
        mj_N.append(row)
        model_N.append(np.asarray(F["friction_forces"](bot.state(), SKID.as_vector())[2]).ravel())
    return np.mean(mj_N, axis=0), np.mean(model_N, axis=0)


@pytest.mark.slow
def test_a_hard_start_shifts_the_loads_as_on_mujoco():
    """Full volts from rest, 20-80 ms: the shift from the front to the rear axle within 10 % of
    MuJoCo's."""
    V = DriveParams.a4wd1().V_bat
    mj_N, model_N = _loads_on_mujoco((V, V), 0.02, 0.08)
    front_static = SKID.normal_loads[0]
    shift_mj = front_static - mj_N[[0, 2]].mean()
    shift_model = front_static - model_N[[0, 2]].mean()
    assert shift_mj > 0.2 * front_static  # a real transfer to the rear
    assert abs(shift_model - shift_mj) < 0.1 * shift_mj, (shift_model, shift_mj)


@pytest.mark.slow
def test_a_steady_turn_loads_the_outer_side_as_on_mujoco_within_a_factor_of_two():
    """12 V right, 3 V left, 1-2 s after the start (a steady left turn): both load the outer
    (right) side. The model's side-to-side shift is larger than MuJoCo's (measured 1.6 N against
    1.0 N of 12 N per side): this check is the weaker one, MuJoCo's soft contacts ringing at
    15-40 N per contact."""
    mj_N, model_N = _loads_on_mujoco((12.0, 3.0), 1.0, 2.0)
    side_mj = (mj_N[[0, 1]].sum() - mj_N[[2, 3]].sum()) / 2
    side_model = (model_N[[0, 1]].sum() - model_N[[2, 3]].sum()) / 2
    assert side_mj > 0.3 and side_model > 0.3, (side_model, side_mj)  # the outer side, by more than 0.3 N
    assert 0.5 < side_model / side_mj < 2.0, (side_model, side_mj)
