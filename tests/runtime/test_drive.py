"""The drive train: the A4WD1 preset's figures, the generated law against its numpy twin and its
own claims (envelope, inverse, power balance), the plants in volts, and the refusals.

* the preset's stall torque and no-load speed are the figures it cites;
* the generated ``drive`` at +-V_bat over a speed sweep is the motor's line, flat where the
  driver's current limit binds; ``drive_inverse`` inverts ``drive`` inside that envelope;
* electrical power = mechanical + I^2 R + gear losses at every state of a ``ModelRobot`` run in
  volts, and the energy drawn is the kinetic energy gained (rotors included) plus the losses;
* the CasADi VM and the compiled C agree; the numpy methods are the generated law;
* MuJoCo's DC actuators: the stall torque with the wheels held, the no-load speed of lifted
  wheels and the straight-line terminal speed, and what MuJoCo's gear friction leaves out
  (braking);
* inductance: the quasi-static current against an RL armature averaged over a 10 ms sample;
* bad input: a one-line ``InputError``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import a4wd1_codegen as a4
from a4wd1_codegen.contract import GEAR_SIGN_SPEED
from a4wd1_codegen.drive import A4WD1_FIGURES, DriveParams
from a4wd1_codegen.errors import InputError
from a4wd1_codegen.mujoco_plant import ModelRobot, MujocoRobot, mjcf
from a4wd1_codegen.whole_body import ManipulatorParams

DRIVE = DriveParams.a4wd1()
PD = DRIVE.as_vector()
SKID = a4.SkidSteerParams.paper()
FIG = {k: v for k, (v, _) in A4WD1_FIGURES.items()}


@pytest.fixture(scope="module")
def vm():
    return a4.load("casadi", model="skid_steer")


@pytest.fixture(scope="module")
def c_fns():
    return a4.load("c", model="skid_steer")


def out(f, *args) -> list[np.ndarray]:
    res = f(*args)
    return [np.asarray(r).reshape(-1) for r in (res if isinstance(res, (tuple, list)) else [res])]


# --- the preset ---------------------------------------------------------------------------------
def test_the_preset_is_its_figures():
    d = DRIVE
    assert math.isclose(d.stall_torque, 2 * FIG["stall_torque"], rel_tol=1e-12)  # two motors per side
    assert math.isclose(d.no_load_speed, 200 * 2 * math.pi / 60, rel_tol=1e-12)
    assert math.isclose(d.k_t, d.k_e, rel_tol=1e-12)  # the ideal motor: one constant in SI
    assert math.isclose(d.R, FIG["V_rated"] / d.stall_current, rel_tol=1e-12)
    assert math.isclose(d.k_t, FIG["stall_torque"] / (d.n * d.stall_current * d.eta), rel_tol=1e-12)
    assert (d.n, d.eta, d.J_m, d.V_bat, d.I_max) == (FIG["n"], FIG["eta"], FIG["J_m"], FIG["V_bat"], FIG["I_max"])
    assert math.isclose(d.reflected_inertia, 2 * 30**2 * 1e-6, rel_tol=1e-12)
    # the figures the docstring states
    assert abs(d.stall_current - 1.907) < 1e-3 and abs(d.R - 6.292) < 1e-3 and abs(d.k_e - 0.01910) < 1e-5
    assert a4.DriveParams is DriveParams


# --- the generated law -------------------------------------------------------------------------
def test_the_envelope_is_the_motors_line_and_the_current_limits_flat_part(vm):
    w0 = DRIVE.no_load_speed
    for d in (DRIVE, DRIVE.replace(I_max=2.0)):  # the preset's driver never limits; a 2 A channel does
        pd = d.as_vector()
        for w in np.linspace(-1.5 * w0, 1.5 * w0, 61):
            if abs(w) < 40 * GEAR_SIGN_SPEED:
                continue  # tanh(w / omega_g) = 1 to 1e-30 beyond
            lo, hi = out(vm["drive_limits"], [w, -w], pd)
            tau_hi = out(vm["drive"], [d.V_bat, d.V_bat], [w, -w], pd)[0]
            tau_lo = out(vm["drive"], [-d.V_bat, -d.V_bat], [w, -w], pd)[0]
            np.testing.assert_allclose(hi, tau_hi, rtol=0, atol=1e-14)
            np.testing.assert_allclose(lo, tau_lo, rtol=0, atol=1e-14)
            for side, ww in ((0, w), (1, -w)):
                # the line: I = (V - k_e n w) / R within +-I_max/2; tau = 2 n k_t I (eta when I moves
                # the wheel its way, 2 - eta when it brakes it)
                for V, got in ((d.V_bat, hi[side]), (-d.V_bat, lo[side])):
                    i = float(np.clip((V - d.k_e * d.n * ww) / d.R, -d.I_max / 2, d.I_max / 2))
                    factor = d.eta if i * ww > 0 else 2 - d.eta
                    assert abs(got - 2 * factor * d.n * d.k_t * i) < 1e-12
        # at +V_bat moving forward: the line through the stall torque and the no-load speed,
        # flat at the channel's limit where it would exceed it
        ws = np.linspace(40 * GEAR_SIGN_SPEED, w0, 50)
        hi = np.array([out(vm["drive_limits"], [w, w], pd)[1][0] for w in ws])
        line = d.eta * 2 * d.n * d.k_t * (d.V_bat - d.k_e * d.n * ws) / d.R
        flat = 2 * d.eta * d.n * d.k_t * d.I_max / 2
        np.testing.assert_allclose(hi, np.minimum(line, flat), rtol=1e-12, atol=1e-14)
        if d.I_max < 2 * d.V_bat / d.R:
            assert np.isclose(hi, flat, rtol=1e-12).sum() >= 10 and math.isclose(d.stall_torque, flat, rel_tol=1e-12)
        else:
            fit = np.polyfit(ws, hi, 1)  # the datasheet's line: stall torque at 0, no-load speed at 0 torque
            assert math.isclose(np.polyval(fit, 0.0), d.stall_torque, rel_tol=1e-10)
            assert math.isclose(-fit[1] / fit[0], d.no_load_speed, rel_tol=1e-10)
    # exactly at the no-load speed: no current, no torque
    np.testing.assert_allclose(out(vm["drive"], [12.0, 12.0], [w0, w0], PD)[:2], 0.0, rtol=0, atol=1e-14)


def test_drive_inverse_inverts_drive_inside_the_envelope_and_saturates_outside(vm):
    rng = np.random.default_rng(7)
    N = 400
    drive, limits, inverse = (vm[f].map(N) for f in ("drive", "drive_limits", "drive_inverse"))
    for d in (DRIVE, DRIVE.replace(I_max=2.0, eta=0.55)):
        pd = d.as_vector()
        w = rng.uniform(-1.3, 1.3, (2, N)) * d.no_load_speed
        w[:, :80] = rng.uniform(-3, 3, (2, 80)) * GEAR_SIGN_SPEED  # where the gear friction's sign is smoothed
        lo, hi = (np.asarray(a) for a in limits(w, pd))
        t = lo + rng.uniform(0.001, 0.999, (2, N)) * (hi - lo)
        V = np.asarray(inverse(t, w, pd))
        assert np.all(np.abs(V) <= d.V_bat)
        np.testing.assert_allclose(np.asarray(drive(V, w, pd)[0]), t, rtol=1e-11, atol=1e-13)
        beyond = np.where(rng.random((2, N)) < 0.5, hi + rng.uniform(0.01, 2, (2, N)), lo - rng.uniform(0.01, 2, (2, N)))
        got = np.asarray(drive(np.asarray(inverse(beyond, w, pd)), w, pd)[0])
        np.testing.assert_allclose(got, np.clip(beyond, lo, hi), rtol=1e-11, atol=1e-13)


def test_the_numpy_methods_are_the_generated_law(vm):
    rng = np.random.default_rng(3)
    N = 200
    V = rng.uniform(-15, 15, (N, 2))
    w = rng.uniform(-30, 30, (N, 2))
    w[:40] *= 0.01  # near rest too
    drive, limits, inverse = (vm[f].map(N) for f in ("drive", "drive_limits", "drive_inverse"))
    for d in (DRIVE, DRIVE.replace(I_max=1.5, k_e=1.1 * DRIVE.k_e)):
        pd = d.as_vector()
        P = d.power(V, w)
        g = [np.asarray(a).T for a in drive(V.T, w.T, pd)]
        for j, name in enumerate(("tau", "current", "P_elec", "P_mech", "P_copper", "P_gear")):
            np.testing.assert_allclose(P[name], g[j], rtol=1e-13, atol=1e-13, err_msg=name)
        np.testing.assert_allclose(d.torque(V, w), g[0], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(d.current(V, w), g[1], rtol=1e-13, atol=1e-13)
        for mine, theirs in zip(d.limits(w), limits(w.T, pd)):
            np.testing.assert_allclose(mine, np.asarray(theirs).T, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(d.volts(g[0], w), np.asarray(inverse(g[0].T, w.T, pd)).T, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(d.torque(V[0], w), d.torque(np.tile(V[0], (N, 1)), w))  # broadcast over samples


def test_casadi_vm_and_c_agree(vm, c_fns):
    rng = np.random.default_rng(11)
    mm_vm, mm_c = a4.load("casadi", model="mobile_manipulator"), a4.load("c", model="mobile_manipulator")
    p_mm = ManipulatorParams.paper().as_vector()
    for _ in range(20):
        pd = DRIVE.replace(R=DRIVE.R * rng.uniform(0.8, 1.2), eta=rng.uniform(0.4, 1.0), I_max=rng.uniform(1, 12)).as_vector()
        V, w, t = rng.uniform(-14, 14, 2), rng.uniform(-25, 25, 2), rng.uniform(-2, 2, 2)
        x = np.concatenate([rng.uniform(-1, 1, 5), rng.uniform(-2, 2, 3), rng.uniform(-20, 20, 2)])
        cases = [("drive", (V, w, pd)), ("drive_limits", (w, pd)), ("drive_inverse", (t, w, pd)),
                 ("forward_dynamics_volts", (x, V, SKID.as_vector(), pd)),
                 ("rk4_step_volts", (x, V, SKID.as_vector(), pd, 1e-4))]
        for name, args in cases:
            for a, b in zip(out(vm[name], *args), out(c_fns[name], *args)):
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=name)
        xm = np.concatenate([rng.uniform(-1, 1, 9), rng.uniform(-1, 1, 9)])
        u = np.concatenate([V, rng.uniform(-0.3, 0.3, 4)])
        for name, args in [("drive", (V, w, pd)), ("forward_dynamics_volts", (xm, u, p_mm, pd))]:
            for a, b in zip(out(mm_vm[name], *args), out(mm_c[name], *args)):
                np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10, err_msg=f"mobile_manipulator {name}")


def test_forward_dynamics_volts_is_the_torque_model_with_the_rotors_on_the_wheels(vm):
    """fd_volts = fd(x, drive(V)) with the wheels' accelerations scaled by 2 I_w / (2 I_w + 2 n^2 J_m)
    (the side coordinates are decoupled in M), on both models."""
    rng = np.random.default_rng(5)
    mm = a4.load("casadi", model="mobile_manipulator")
    for F, p, nq, n_arm in ((vm, SKID, 5, 0), (mm, ManipulatorParams.paper(), 9, 4)):
        pv = p.as_vector()
        I_w = SKID.I_w
        scale = 2 * I_w / (2 * I_w + DRIVE.reflected_inertia)
        for _ in range(10):
            x = rng.uniform(-1, 1, 2 * nq)
            u = np.concatenate([rng.uniform(-12, 12, 2), rng.uniform(-0.2, 0.2, n_arm)])
            tau = np.concatenate([DRIVE.torque(u[:2], x[nq + 3:nq + 5]), u[2:]])
            a = out(F["forward_dynamics"], x, tau, pv)[0]
            b = out(F["forward_dynamics_volts"], x, u, pv, PD)[0]
            want = a.copy()
            want[nq + 3:nq + 5] *= scale
            np.testing.assert_allclose(b, want, rtol=1e-10, atol=1e-10)
        assert scale < 0.5  # the rotors dominate the wheels' spin inertia (9e-4 against 6.6e-4 kg m^2)


# --- the plants in volts -----------------------------------------------------------------------
def run_volts(plant, volts, dt: float, n: int) -> tuple[np.ndarray, list[np.ndarray]]:
    xs, vs = [plant.state()], []
    for k in range(n):
        v = np.asarray(volts(k * dt), dtype=float)
        plant.step(v, dt)
        xs.append(plant.state())
        vs.append(v)
    return np.array(xs), vs


def test_power_balance_along_a_model_robot_run_in_volts(vm):
    """At every state: P_elec = P_mech + P_copper + P_gear (the generated drive's outputs). Over the
    run: the energy drawn is the kinetic energy gained, the rotors' included, plus the copper, gear
    and floor-friction losses."""
    dt, n = 2e-4, 5000  # 1 s, one RK4 substep a step
    bot = ModelRobot(SKID, substep=dt, drive=DRIVE)
    bot.reset((0.0, 0.0, 0.3))

    def volts(t):  # motoring, braking, reversing and turning
        return [12.0 * math.sin(2 * math.pi * t / 0.8) + 2.0, 9.0 * math.cos(2 * math.pi * t / 0.6) + 3.0]

    xs, vs = run_volts(bot, volts, dt, n)
    V = np.array(vs)
    drive = vm["drive"].map(n)
    fric = vm["friction_forces"].map(n)
    ke = vm["kinetic_energy"].map(n + 1)
    J_r = DRIVE.reflected_inertia

    def powers(X):
        r = drive(V.T, X[:, 8:10].T, PD)
        return [np.asarray(a) for a in r]  # each 2 x n

    def friction_power(X):
        F, s_, _, _ = fric(X.T, SKID.as_vector())
        F, s_ = np.asarray(F).reshape(2, n, 4, order="F"), np.asarray(s_).reshape(2, n, 4, order="F")
        return (F * s_).sum(axis=(0, 2))

    start, end = powers(xs[:-1]), powers(xs[1:])
    for P in (start, end):
        tau, cur, pe, pm, pc, pg = P
        scale = np.abs(pe).max()
        assert np.abs(pe - pm - pc - pg).max() < 1e-12 * scale
        assert pg.min() >= 0.0 and pc.min() >= 0.0
    assert np.abs(start[1]).max() > 1.0 and (start[3] < -0.1).any()  # real currents, and braking in the run
    K = np.asarray(ke(xs[:, :5].T, xs[:, 5:].T, SKID.as_vector())).reshape(-1)
    E = K + 0.5 * J_r * (xs[:, 8] ** 2 + xs[:, 9] ** 2)
    trap = lambda a, b: float(np.sum(a + b) * dt / 2)  # noqa: E731
    mech = trap(start[3].sum(axis=0) + friction_power(xs[:-1]), end[3].sum(axis=0) + friction_power(xs[1:]))
    gained = E[-1] - E[0]
    drawn = trap(start[2].sum(axis=0), end[2].sum(axis=0))
    lost = trap((start[4] + start[5]).sum(axis=0) - friction_power(xs[:-1]), (end[4] + end[5]).sum(axis=0)
                - friction_power(xs[1:]))
    assert abs(mech - gained) < 1e-4 * abs(drawn)  # 2e-6 measured (the trapezoid's error)
    assert abs(drawn - (gained + lost)) < 1e-4 * abs(drawn)
    assert drawn > 1.0
    # the plant's own report is the same law at its last state
    st = bot.drive_state()
    np.testing.assert_allclose(st["current"], end[1][:, -1], rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(bot.currents(), st["current"])
    np.testing.assert_allclose(st["P_elec"], end[2][:, -1], rtol=1e-12, atol=1e-14)


def test_the_whole_body_robot_runs_in_volts_as_its_mujoco_twin():
    robot = ManipulatorParams.paper()
    bot, mj = ModelRobot(robot, drive=DRIVE), MujocoRobot(robot.platform, arm=robot.arm, drive=DRIVE)
    bot.set_state(np.zeros(18))
    mj.reset()
    u = [6.0, 6.0, 0.0, 0.0, 0.0, 0.0]  # the servos limp: the arm folds under gravity in both
    for _ in range(50):
        bot.step(u, 0.01)
        mj.step(u, 0.01)
    x, y = bot.state(), mj.state()
    assert x[12] > 9.0 and abs(x[12] - x[13]) < 1e-9  # the wheels spin up together
    np.testing.assert_allclose(y[12:14], x[12:14], rtol=1e-3)
    assert abs(y[0] - x[0]) < 2e-3 * x[0]
    np.testing.assert_allclose(mj.drive_state()["current"], bot.drive_state()["current"], rtol=2e-2)


def test_mujoco_motors_follow_the_drive_law_at_each_wheels_own_rate():
    """Before every MuJoCo time step each wheel's motor gets half its side's torque of the drive's
    law at that wheel's rate: from rest, the law's torque at zero speed; after a run, at the rates
    MuJoCo's wheels had when the last time step began. Each wheel carries its rotor's inertia."""
    import mujoco

    bot = MujocoRobot(SKID, drive=DRIVE)
    bot.reset()
    V = np.array([DRIVE.V_bat, -DRIVE.V_bat])
    bot.step(V, bot.timestep)  # one time step: the law at the wheels' rest
    half = DRIVE.torque(V, [0.0, 0.0]) / 2
    np.testing.assert_allclose(bot.data.ctrl[:4], [half[0], half[0], half[1], half[1]], rtol=1e-12)
    np.testing.assert_allclose(bot.drive_state()["tau"], DRIVE.torque(V, [0.0, 0.0]), rtol=1e-12)
    V = np.array([7.0, -2.0])
    for _ in range(30):
        bot.step(V, 0.01)
    qv_before = bot.data.qvel.copy()
    bot.step(V, bot.timestep)

    def rate(name: str) -> float:  # a wheel's rate when the last time step began, found by its joint's name
        return float(qv_before[bot.model.jnt_dofadr[mujoco.mj_name2id(bot.model, mujoco.mjtObj.mjOBJ_JOINT, name)]])

    front = np.array([rate("wheel_Rfront"), rate("wheel_Lfront")])
    rear = np.array([rate("wheel_Rrear"), rate("wheel_Lrear")])
    assert np.abs(front).min() > 1.0 and not np.allclose(front, rear, rtol=0, atol=1e-12)  # the wheels turn, each its own
    law_f, law_r = DRIVE.torque(V, front) / 2, DRIVE.torque(V, rear) / 2
    np.testing.assert_allclose(bot.data.ctrl[:4], [law_f[0], law_r[0], law_f[1], law_r[1]], rtol=1e-12)
    st = bot.drive_state()
    np.testing.assert_allclose(st["current"], (DRIVE.current(V, front) + DRIVE.current(V, rear)) / 2, rtol=1e-12)
    np.testing.assert_allclose(st["tau"], law_f + law_r, rtol=1e-12)
    j = mujoco.mj_name2id(bot.model, mujoco.mjtObj.mjOBJ_JOINT, "wheel_Rfront")
    assert math.isclose(bot.model.dof_armature[bot.model.jnt_dofadr[j]], DRIVE.n**2 * DRIVE.J_m, rel_tol=1e-12)


def test_mujoco_no_load_speed_lifted_and_on_the_floor():
    """Lifted (no gravity, 0.5 m above the floor) the wheels spin up to V_bat / (k_e n); on the floor
    the robot's straight-line terminal speed is r times it (no rolling resistance in either model)."""
    lifted = MujocoRobot(SKID, drive=DRIVE)
    lifted.reset()
    lifted.model.opt.gravity[:] = 0.0
    lifted.data.qpos[2] += 0.5
    for _ in range(50):
        lifted.step([DRIVE.V_bat, -DRIVE.V_bat], 0.01)
    x = lifted.state()
    np.testing.assert_allclose(x[8:10], [DRIVE.no_load_speed, -DRIVE.no_load_speed], rtol=1e-4)
    assert np.abs(lifted.currents()).max() < 1e-3 * DRIVE.stall_current
    floor, model = MujocoRobot(SKID, drive=DRIVE), ModelRobot(SKID, drive=DRIVE)
    for bot in (floor, model):
        bot.reset()
        for _ in range(150):
            bot.step([DRIVE.V_bat, DRIVE.V_bat], 0.01)
        speed = math.hypot(*bot.state()[5:7])
        assert abs(speed - SKID.r * DRIVE.no_load_speed) < 2e-3 * SKID.r * DRIVE.no_load_speed, type(bot).__name__


def test_mujoco_brakes_as_the_model_with_the_back_driven_gearbox():
    """Braking from 6 V's speed at 0 V (the motors short-circuited through the driver) on a floor
    that holds the wheels (mu = 2: no skid): the law's gear friction adds to the motors' braking
    torque ((2 - eta) n k_t I) in MuJoCo as in the generated model, so both coast the same
    distance; an efficiency on every quadrant (eta n k_t I) would coast (2 - eta) / eta = 1.86
    times as far."""
    floor = SKID.replace(mu=2.0)
    dist, speed = {}, {}
    for name, bot in (("model", ModelRobot(floor, drive=DRIVE)), ("mujoco", MujocoRobot(floor, drive=DRIVE))):
        bot.reset()
        for _ in range(100):
            bot.step([6.0, 6.0], 0.01)
        speed[name] = math.hypot(*bot.state()[5:7])
        x0 = bot.state()[0]
        for _ in range(80):
            bot.step([0.0, 0.0], 0.01)
        assert math.hypot(*bot.state()[5:7]) < 2e-3
        dist[name] = bot.state()[0] - x0
    assert abs(speed["mujoco"] - speed["model"]) < 1e-3 * speed["model"]
    assert abs(speed["model"] - SKID.r * DRIVE.no_load_speed / 2) < 2e-3 * speed["model"]
    ratio = dist["mujoco"] / dist["model"]
    assert abs(ratio - 1.0) < 0.02, dist


def test_inductance_is_negligible_at_a_100_hz_loop():
    """With an assumed armature inductance L = 2 mH (L / R = 0.32 ms), the RL current averaged over a
    10 ms sample is within (L / R) / T = 3.2 % of the quasi-static current's step, for a full step
    from rest and for volts that jump every sample (the back-EMF from a ModelRobot run in volts)."""
    L, T, n_sub = 2e-3, 0.01, 50
    tau_e, h = L / DRIVE.R, T / n_sub
    bound = tau_e / T
    assert bound < 0.033
    rng = np.random.default_rng(2)
    bot = ModelRobot(SKID, drive=DRIVE)
    bot.reset()
    i_rl, prev_qs, worst = 0.0, 0.0, 0.0
    decay = math.exp(-h / tau_e)
    for k in range(12):
        V = DRIVE.V_bat if k == 0 else float(rng.choice([-1, 1]) * DRIVE.V_bat * rng.uniform(0.2, 1.0))
        mean_qs = mean_rl = 0.0
        for _ in range(n_sub):  # the wheels' rate barely moves within a substep (mechanical time constant 0.1 s)
            w = bot.state()[8]
            i_qs = (V - DRIVE.k_e * DRIVE.n * w) / DRIVE.R
            mean_qs += i_qs / n_sub
            mean_rl += (i_qs + (i_rl - i_qs) * tau_e / h * (1 - decay)) / n_sub  # the RL current's exact mean
            i_rl = i_qs + (i_rl - i_qs) * decay
            bot.step([V, V], h)
        first = (V - DRIVE.k_e * DRIVE.n * bot.state()[8]) / DRIVE.R if k == 0 else i_qs
        jump = abs(first - prev_qs)
        worst = max(worst, abs(mean_rl - mean_qs) / jump)
        prev_qs = i_qs
    assert 0.02 < worst < 1.05 * bound


# --- refusals -----------------------------------------------------------------------------------
@pytest.mark.parametrize("change, words", [
    ({"R": -1.0}, "drive parameter R = -1.0: must be > 0 [ohm]"),
    ({"eta": 1.2}, "drive parameter eta = 1.2: must be <= 1"),
    ({"k_e": 104.7 * DRIVE.k_e}, "k_t / k_e = "),
    ({"I_max": float("nan")}, "drive parameter I_max = nan: must be finite [A]"),
])
def test_bad_parameters_are_one_line(change, words):
    with pytest.raises(InputError) as exc:
        DRIVE.replace(**change)
    assert words in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("call", [
    lambda: DRIVE.torque([float("nan"), 1.0], [0.0, 0.0]),
    lambda: DRIVE.current([1.0, 2.0, 3.0], [0.0, 0.0]),
    lambda: DRIVE.volts([1.0, 2.0], 5.0),
    lambda: DRIVE.limits([["a", "b"]]),
    lambda: ModelRobot(SKID, drive=DRIVE).step([math.nan, 0.0], 0.01),
    lambda: ModelRobot(SKID, drive=DRIVE).step([1.0, 2.0, 3.0], 0.01),
    lambda: MujocoRobot(SKID, drive=DRIVE).step([0.0, math.inf], 0.01),
    lambda: ModelRobot(a4.Params.paper(), drive=DRIVE),
    lambda: ModelRobot(SKID, drive={"R": 1.0}),
    lambda: MujocoRobot(SKID, drive=object()),
    lambda: ModelRobot(SKID).drive_state(),
], ids=["nan-volts", "three-sides", "scalar-rate", "strings", "plant-nan", "plant-shape", "mujoco-inf", "no-drive-model",
        "dict-drive", "object-drive", "torque-robot-state"])
def test_bad_input_is_a_one_line_input_error(call):
    with pytest.raises(InputError) as exc:
        call()
    assert "\n" not in str(exc.value)


def test_without_a_drive_the_robots_are_as_before():
    text = mjcf(SKID)
    assert text.count('<motor name="') == 4 and "<general" not in text and text.count('armature="0"') == 4
    assert text == mjcf(SKID, drive=None)
    model, bot = ModelRobot(SKID), ModelRobot(SKID, drive=DRIVE)
    assert model.drive is None and bot.substep == model.substep
    tau = DRIVE.torque([12.0, 12.0], [0.0, 0.0])
    model.reset()
    model.step(tau, 0.001)  # torques in, as ever
    assert model.state()[8] > 0
