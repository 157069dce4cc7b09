"""The physics and the Python API's doors: every integrator step against the stiffness of the
model it integrates, every run checking its own physics, and the plants, the controllers and the
whole-body runs refusing what they cannot mean with one line (or giving the right result).

Each case is a hostile input: the command or call that reproduces it, turned into an assertion."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import a4wd1_codegen as a4
from a4wd1_codegen import InputError, SimulationError
from a4wd1_codegen.arm import ArmParams
from a4wd1_codegen.engine import fastest_rate
from a4wd1_codegen.manipulator import (
    GripperTask,
    ManipulatorControllerParams,
    ManipulatorParams,
    ManipulatorResult,
    check_run,
    check_task,
    run_manipulator,
    run_sampled,
    whole_body_step,
)
from a4wd1_codegen.mujoco_plant import MAX_TORQUE, TIMESTEP, ModelRobot, MujocoRobot
from a4wd1_codegen.params import SkidControllerParams
from a4wd1_codegen.scenarios import PAPER_ELLIPSE

SKID = a4.SkidSteerParams.paper()
ROBOT = ManipulatorParams.paper()
START = [0.88, 0.0, 1.5708] + [0.0] * 7  # the skid-steer state at Test 2's start
REF = [1, 0, 0, 0.3, 0, 0]


def cli(*args: str, tmp_path=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "a4wd1_codegen", *args], capture_output=True, text=True,
                          cwd=tmp_path)


def one_line(res: subprocess.CompletedProcess, code: int, *words: str) -> str:
    """The command failed with ``code`` and one line on stderr holding every word."""
    assert res.returncode == code, (res.returncode, res.stdout[-500:], res.stderr[-2000:])
    err = res.stderr.strip()
    assert "Traceback" not in err and "Warning" not in err and len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, (w, err)
    return err


# --- F2: the whole-body RK4 step against the friction's fastest mode -------------------------------

def test_whole_body_fastest_rate_is_the_platforms_friction_mode():
    """The whole body at rest has the skid-steer platform's friction mode (mu N / v_s on its
    heavier wheels), within the arm's share of the loads; it scales with mu."""
    lam = fastest_rate(ROBOT)
    assert lam == pytest.approx(fastest_rate(ROBOT.platform), rel=0.05)
    assert fastest_rate(ROBOT.replace(mu=10.0)) == pytest.approx(lam * 10.0 / 0.6, rel=1e-6)


def test_whole_body_step_is_stable_by_default_and_refused_beyond_the_limit():
    lam = fastest_rate(ROBOT)
    assert whole_body_step(ROBOT) == 2e-4 and whole_body_step(ROBOT) * lam <= 2.0
    at10 = ROBOT.replace(mu=10.0)
    assert whole_body_step(at10) == 1e-5 and whole_body_step(at10) * fastest_rate(at10) <= 2.0
    assert whole_body_step(ROBOT.replace(mu=0.1)) == 1e-3  # the nominal step where the friction allows it
    assert whole_body_step(ROBOT, 1e-4) == 1e-4
    with pytest.raises(InputError, match=r"dt = 0.001 s is too large for RK4 on the whole-body model at mu = 10.*"
                                         r"dt < 1.7\de-05 s.*smaller dt") as exc:
        run_manipulator(duration=6, dt=1e-3, robot=at10)
    assert "\n" not in str(exc.value)
    with pytest.raises(InputError, match="dt = 0.0003 s is too large"):
        run_manipulator(duration=6, dt=3e-4)  # just beyond 2.78 / lambda at mu = 0.6
    with pytest.raises(InputError, match=r"dt = 0.0: must be > 0"):
        whole_body_step(ROBOT, 0.0)


def test_cli_manipulator_dt_is_checked_before_any_work(tmp_path):
    one_line(cli("manipulator", "--no-mujoco", "--duration", "6", "--mu", "10", "--dt", "1e-3", "--out", "w",
                 tmp_path=tmp_path), 2, "dt = 0.001 s is too large for RK4", "--dt")
    assert not (tmp_path / "w").exists()
    one_line(cli("manipulator", "--no-mujoco", "--duration", "6", "--dt", "-1", "--out", "w", tmp_path=tmp_path), 2,
             "dt = -1")


@pytest.mark.slow
def test_at_mu_10_the_default_step_gives_the_converged_run_and_its_physics_stops_it():
    """At mu = 10 the default step (1e-5 s) agrees with half of it (the old 1 ms is refused). On
    that floor the platform cannot turn (the controller believes mu = 0.6): it falls behind its path,
    the arm stretches after the gripper's target, and the run stops when the elbow reaches its stop."""
    at10 = ROBOT.replace(mu=10.0)
    a = run_manipulator(duration=0.4, robot=at10)
    b = run_manipulator(duration=0.4, robot=at10, dt=5e-6)
    np.testing.assert_allclose(a.F, b.F[::2], atol=1e-5)
    np.testing.assert_allclose(a.gripper, b.gripper[::2], atol=1e-5)
    with pytest.raises(SimulationError, match=r"at t = 0\.4\d+ s the beta joint is at .* beyond its limit beta_max"):
        run_manipulator(duration=1.0, robot=at10)


def test_model_robot_substep_follows_the_step_policy():
    assert ModelRobot(SKID).substep == 2e-4  # mu = 0.6: 2e-4 s is within h |lambda| <= 2
    assert ModelRobot(SKID.replace(mu=1.0)).substep == 1e-4
    assert ModelRobot(a4.Params.paper()).substep == 2e-4  # no friction: the nominal substep
    assert ModelRobot(a4.Params.paper(), substep=0.01).substep == 0.01
    with pytest.raises(InputError, match=r"substep = 0.0003 s is too large for RK4 on the skid_steer model"):
        ModelRobot(SKID, substep=3e-4)
    with pytest.raises(InputError, match="substep = 0.0: must be > 0"):  # R12
        ModelRobot(SKID, substep=0)
    with pytest.raises(InputError, match="substep"):
        ModelRobot(SKID, substep=float("nan"))
    bot = ModelRobot(a4.Params.paper(), substep=1e-9)
    with pytest.raises(InputError, match="substeps"):
        bot.step([0.1, 0.1], 1.0)


# --- R3, R4: MuJoCo's time step ------------------------------------------------------------------

@pytest.mark.parametrize("ts, words", [(0.0, "timestep = 0.0: must be > 0"), (1.0, "timestep = 1 s"),
                                       (-1e-3, "must be > 0"), (1e-9, "timestep = 1e-09 s"),
                                       (float("inf"), "must be finite"), ("0.001", "real number")])
def test_mujoco_time_step_is_bounded(ts, words):
    with pytest.raises(InputError, match=words):
        MujocoRobot(SKID, timestep=ts)


def test_mujoco_step_duration_is_checked_and_its_clock_follows_the_requests():
    bot = MujocoRobot(SKID)
    bot.reset()
    with pytest.raises(InputError, match=r"duration = -1.0: must be > 0"):  # R7
        bot.step([0.1, 0.1], -1.0)
    with pytest.raises(InputError, match="shorter than the MuJoCo robot's time step"):
        bot.step([0.1, 0.1], 1e-4)
    with pytest.raises(InputError, match="duration"):
        bot.step([0.1, 0.1], float("nan"))
    assert bot.time == 0.0
    for _ in range(10):
        bot.step([0.0, 0.0], 1.1e-3)  # not a whole number of time steps: the rounding does not accumulate
    assert abs(bot.time - 0.011) <= TIMESTEP / 2 + 1e-12


# --- F5, R5, R6, R13: the torques a plant takes ----------------------------------------------------

@pytest.mark.parametrize("tau, words", [([1e308, 1e308], "beyond the bound"), ([np.nan, 0.0], "not finite"),
                                        ([np.inf, 0.0], "not finite"), ([2 * MAX_TORQUE, 0.0], "beyond the bound")])
def test_mujoco_refuses_bad_torques_before_mujoco_sees_them(tau, words):
    bot = MujocoRobot(SKID)
    bot.reset((1, 2, 0.5))
    before = bot.state()
    with pytest.raises(SimulationError, match=rf"the MuJoCo robot at t = 0 s: torque tau\[0\] = .* {words}"):
        bot.step(tau, 1e-3)
    np.testing.assert_array_equal(bot.state(), before)
    bot.step([MAX_TORQUE / 1e4, 0.0], 1e-3)  # a finite torque within the bound still drives it


@pytest.mark.parametrize("tau, words", [([0.1], r"tau has shape \(1,\), expected \(2,\)"),
                                        ([0.1, 0.1, 0.1], r"shape \(3,\)"), ("ab", "shape"),
                                        ([0.1, 1j], "real numbers"), (["0.1", "0.1"], "real numbers"),
                                        ([True, False], "real numbers"), ([[0.1, 0.1], [0.1, 0.1]], "shape")])
def test_plants_refuse_torques_of_the_wrong_shape_or_kind(tau, words):
    bot = MujocoRobot(SKID)
    bot.reset()
    with pytest.raises(InputError, match=words):  # R6
        bot.step(tau, 1e-3)
    model = ModelRobot(SKID)
    model.reset()
    with pytest.raises(InputError, match=words):  # R13
        model.step(tau, 0.1)
    np.testing.assert_array_equal(model.state(), np.r_[0.0, 0.0, 0.0, np.zeros(7)])


def test_model_robot_refuses_bad_torques_and_reports_divergence():
    bot = ModelRobot(SKID)
    bot.reset()
    with pytest.raises(SimulationError, match=r"the skid_steer model at t = 0 s: torque tau\[1\] = nan"):
        bot.step([0.1, np.nan], 1e-3)
    wb = ModelRobot(ROBOT)
    with pytest.raises(InputError, match=r"shape \(2,\), expected \(6,\)"):
        wb.step([0.1, 0.1], 1e-3)
    with pytest.raises(InputError, match="set_state"):
        wb.set_state(np.full(18, 1e300))


def test_an_arm_robot_takes_six_torques():
    bot = MujocoRobot(SKID, arm=ArmParams.preset())
    bot.reset()
    with pytest.raises(InputError, match=r"shape \(2,\), expected \(6,\)"):
        bot.step([0.1, 0.1], 1e-3)
    bot.step(np.zeros(6), 1e-3)


def test_validate_yaw_step_with_a_nan_torque_stops_instead_of_reporting_zero():
    """V4: at mu = 10 no breakaway is found (nan), and the yaw step at 1.5 x nan reached MuJoCo as
    zero torque: "0.00 rad/s". The plant now refuses it, naming the time."""
    from a4wd1_codegen.studies.validate import robot, yaw_step

    with pytest.raises(SimulationError, match="torque tau.* = nan N m is not finite"):
        yaw_step(robot("MuJoCo", 10.0), float("nan"))


# --- R8, R9, R10, R1: the robot and its pose -------------------------------------------------------

def test_reset_pose_is_checked():
    for bot in (MujocoRobot(SKID), ModelRobot(SKID)):
        with pytest.raises(InputError, match="pose has entries that are not finite: x_G = nan"):  # R8
            bot.reset((float("nan"), 0, 0))
        with pytest.raises(InputError, match=r"pose has shape \(2,\)"):
            bot.reset((0, 0))
        with pytest.raises(InputError, match="within"):
            bot.reset((1e300, 0, 0))
        with pytest.raises(InputError, match="real numbers"):
            bot.reset(("a", 0, 0))
    with pytest.raises(InputError, match="no arm"):
        MujocoRobot(SKID).reset((0, 0, 0), [0, 1, -1, 0])


def test_mujoco_arm_must_be_arm_params_consistent_with_the_platform():
    with pytest.raises(InputError, match="the arm's masses add up to 10.46.* must be equal"):  # R9
        MujocoRobot(SKID, arm=ArmParams.preset().replace(m_1=10.0))
    with pytest.raises(InputError, match="arm = dict object: expected ArmParams"):  # R10
        MujocoRobot(SKID, arm={"L_1": 1})
    with pytest.raises(InputError, match="SkidSteerParams"):
        MujocoRobot(a4.Params.paper())
    with pytest.raises(InputError, match="expected a Params object"):
        ModelRobot({"r": 0.06})


def test_a_robot_mujoco_cannot_integrate_is_one_error():
    """R1: a 1e6 m wheel radius is inside the parameters' range but not something MuJoCo
    integrates: its instability is a SimulationError, not a warning and a robot reset to the origin."""
    with pytest.raises(SimulationError, match=r"the MuJoCo robot became unstable .*by t = .* s \(MuJoCo: ") as exc:
        bot = MujocoRobot(SKID.replace(r=1e6))
        bot.reset()
        for _ in range(100):
            bot.step([0.1, 0.1], 1e-3)
    assert "\n" not in str(exc.value)


def test_a_robot_mujoco_cannot_integrate_prints_and_writes_nothing(tmp_path):
    code = ("import a4wd1_codegen as a4; from a4wd1_codegen.mujoco_plant import MujocoRobot as M\n"
            "try:\n b = M(a4.SkidSteerParams.paper().replace(r=1e6)); b.reset()\n"
            "except a4.SimulationError as e: print('refused')")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert res.stdout.strip() == "refused" and res.stderr == "", res.stderr
    assert list(tmp_path.iterdir()) == []  # and no MUJOCO_LOG.TXT left in the working folder


# --- W3: Controller.step and make_controller --------------------------------------------------------

def test_controller_step_doors():
    ctrl = a4.make_controller("paper")
    with pytest.raises(InputError, match=r"x\[0\] = 1e\+150: outside the range"):  # P4
        ctrl.step(0, [1e150] * 10, REF)
    with pytest.raises(InputError, match=r"ref\[3\] = 1e\+150"):
        ctrl.step(0, START, [1, 0, 0, 1e150, 0, 0])
    sk = a4.make_controller("skid_steer")
    with pytest.raises(InputError, match="t = 'abc': must be a real number"):  # P5
        sk.step("abc", START, REF)
    for bad in (float("nan"), None, 1j, True):
        with pytest.raises(InputError, match="t = "):
            sk.step(bad, START, REF)
    x = np.array(START)
    with pytest.raises(InputError, match="complex128"):  # P6
        sk.step(0, x + 1j, REF)
    with pytest.raises(InputError, match="real numbers"):  # P7
        sk.step(0, ["0.5"] * 10, REF)
    with pytest.raises(InputError, match="real numbers"):
        sk.step(0, [True] * 10, REF)
    with pytest.raises(InputError, match="ref"):
        sk.step(0, START, REF[:5])
    # NumPy scalars and integer arrays are real numbers
    tau = sk.step(np.float32(0.0), np.array(START, dtype=np.float32), np.array([1, 0, 0, 0, 0, 0], dtype=np.int64))
    assert tau.shape == (2,) and np.all(np.isfinite(tau))


def test_make_controller_takes_a_numpy_step():
    ctrl = a4.make_controller("skid_steer", dt=np.float32(1e-3))  # P8
    assert isinstance(ctrl.dt, float) and ctrl.dt == pytest.approx(1e-3, rel=1e-7)
    assert a4.make_controller("paper", dt=np.int64(1)).dt == 1.0
    for bad in (0.0, -1e-3, float("inf"), "1e-3", True, 1j):
        with pytest.raises(InputError, match="dt = "):
            a4.make_controller("paper", dt=bad)


# --- W1, F1: the gripper task and the run's physics ------------------------------------------------

@pytest.mark.parametrize("task, words", [
    (GripperTask(height=0.1, radius=0.12, pitch=-0.6), "below the floor"),  # MA4
    (GripperTask(height=0.05, radius=0.08), "below the floor"),  # MA3 (and F1's third)
    (GripperTask(height=0.15, radius=0.12, sweep=0.2), "out of the arm's reach"),  # MA1
    (GripperTask(sweep=1.0), "out of the arm's reach"),  # MA9
    (GripperTask(period=1e-6), "gripper task period = 1e-06 s"),  # MA7
    (GripperTask(reach=0.05, height=0.02, radius=0.0, sweep=0.0), "outside the arm's limits"),
])
def test_infeasible_tasks_are_refused_before_the_run(task, words):
    with pytest.raises(InputError, match=words) as exc:
        run_manipulator(task, duration=8)
    assert "\n" not in str(exc.value)
    with pytest.raises(InputError, match=words):
        run_sampled("model", task, duration=8)


def test_the_task_is_checked_over_the_whole_run_not_only_at_its_start():
    """A target that is fine at t = 0 but out of reach later (the sweep at its widest, t = T) is refused."""
    task = GripperTask(sweep=0.25)
    check_task(task, PAPER_ELLIPSE, ROBOT, duration=0.5, dt=2e-4)  # the run ends before the sweep gets wide
    with pytest.raises(InputError, match=r"at t = [1-5]\.\d+ s is out of the arm's reach"):
        check_task(task, PAPER_ELLIPSE, ROBOT, duration=8, dt=2e-4)


def test_period_limits_and_the_still_task():
    with pytest.raises(InputError, match="outside the physical range"):  # MA13
        GripperTask(period=1e-320)
    with pytest.raises(InputError, match="period = 0.003 s: a step of 0.0002 s"):
        run_manipulator(GripperTask(period=0.003), duration=1)
    # a task held still does not depend on its period
    check_task(GripperTask(period=1e-6).still(), PAPER_ELLIPSE, ROBOT, 8.0, 2e-4)


def test_pitch_is_wrapped():
    """MA6: a pitch of 2 pi is the tool at 0 (the wrist would otherwise be asked for 384 deg)."""
    assert GripperTask(pitch=2 * math.pi) == GripperTask()
    assert GripperTask(pitch=-0.6).pitch == -0.6 and GripperTask(pitch=3 * math.pi / 2).pitch == pytest.approx(-math.pi / 2)
    t = np.linspace(0, 8, 50)
    np.testing.assert_array_equal(GripperTask(pitch=4 * math.pi).reference(PAPER_ELLIPSE, t),
                                  GripperTask().reference(PAPER_ELLIPSE, t))


def _result(z: np.ndarray, q: np.ndarray) -> ManipulatorResult:
    n = z.size
    x = np.zeros((n, 18))
    x[:, 5:9] = q
    g = np.zeros((n, 4))
    g[:, 2] = z
    return ManipulatorResult(np.arange(n) * 0.1, x, np.zeros((n, 6)), np.zeros((n, 2)), np.zeros((n, 2)), g, g,
                             ROBOT.arm.limits(), "probe")


def test_check_run_names_the_first_violation_and_its_time():
    ok_q = np.tile([0.0, 1.0, -1.0, 0.0], (10, 1))
    check_run(_result(np.full(10, 0.1), ok_q))
    z = np.full(10, 0.1)
    z[6] = -0.01
    with pytest.raises(SimulationError, match=r"probe: at t = 0.6 s the gripper is at z = -0.01 m, below the floor"):
        check_run(_result(z, ok_q))
    q = ok_q.copy()
    q[4, 3] = 1.7  # gamma beyond +90 deg
    with pytest.raises(SimulationError, match=r"at t = 0.4 s the gamma joint is at 97.4\d\d deg, beyond its limit gamma_max"):
        check_run(_result(z, q))  # the joint first: earlier than the floor
    q[2, 1] = np.nan
    with pytest.raises(SimulationError, match="at t = 0.2 s the whole-body state is no longer finite"):
        check_run(_result(z, q))


def test_a_controller_with_a_wildly_wrong_arm_model_runs_until_the_arm_hits_a_stop():
    """Q15: a controller believing the upper arm twice its length is a legal model error; its run
    drives the real arm into a servo's stop, and stops there with the time and the joint. A mild
    model error (5 %) runs and tracks within centimetres."""
    wrong = ManipulatorControllerParams(SkidControllerParams(ROBOT.platform), ROBOT.arm.replace(L_1=2 * ROBOT.arm.L_1))
    with pytest.raises(SimulationError, match=r"at t = 1\.\d+ s the gamma joint .* beyond its limit") as exc:
        run_manipulator(duration=6, controller=wrong)
    assert "\n" not in str(exc.value)
    with pytest.raises(SimulationError, match=r"model: at t = 1\.\d+ s the \w+ joint .* beyond its limit"):
        run_sampled("model", duration=3, controller=wrong)
    mild = ManipulatorControllerParams(SkidControllerParams(ROBOT.platform), ROBOT.arm.replace(L_1=1.05 * ROBOT.arm.L_1))
    m = run_manipulator(duration=6, controller=mild).metrics()
    assert m["gripper_rms_mm"] < 20.0 and m["limit_margin_deg"] > 5.0


def test_a_task_too_fast_for_the_servos_stops_at_the_stop_on_the_cli(tmp_path):
    """A 0.2 s circle is within reach and resolved by the step, but the servos cannot follow it:
    the wrist overshoots its stop, and the command fails (exit 1) naming the time and the joint."""
    one_line(cli("manipulator", "--no-mujoco", "--duration", "6", "--period", "0.2", "--out", "w", tmp_path=tmp_path),
             1, "a4wd1: failed: arm moving, not compensated: at t = 0.1", "joint", "beyond its limit")


def test_zero_masses_are_refused_by_the_parameter_class():
    """Q3: a massless arm on a massless m_m was refused as "try a smaller dt"."""
    with pytest.raises(InputError, match="arm parameter m_1 = 0.0: each link of the whole-body model needs a mass"):
        ManipulatorParams(ROBOT.platform.replace(m_m=0.0), ROBOT.arm.replace(m_0=0.0, m_1=0.0, m_2=0.0, m_3=0.0))
    with pytest.raises(InputError, match="m_3"):
        ManipulatorParams(ROBOT.platform, ROBOT.arm.replace(m_0=ROBOT.arm.m_0 + ROBOT.arm.m_3, m_3=0.0))
    ManipulatorParams(ROBOT.platform, ROBOT.arm.replace(m_0=0.0, m_1=ROBOT.arm.m_1 + ROBOT.arm.m_0))  # the turntable may be 0


@pytest.mark.parametrize("args", [("--height", "0.1", "--radius", "0.12", "--pitch", "-0.6"),
                                  ("--height", "0.15", "--radius", "0.12", "--sweep", "0.2"),
                                  ("--period", "1e-6"), ("--sweep", "1"), ("--period", "1e-320")])
def test_cli_refuses_infeasible_tasks_in_one_line(args, tmp_path):
    one_line(cli("manipulator", "--no-mujoco", "--duration", "8", "--out", "w", *args, tmp_path=tmp_path), 2,
             "a4wd1: error: gripper")


def test_cli_names_the_default_step(tmp_path):
    res = cli("manipulator", "--no-mujoco", "--duration", "6", "--out", "w", "--pitch", "6.283185307179586",
              tmp_path=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "whole-body model: RK4 step 0.0002 s (the default on a floor of mu = 0.6" in res.stdout
    assert res.stderr == ""


# --- W2: the run's own arguments --------------------------------------------------------------------

def test_run_arguments():
    r = run_manipulator(duration=4)  # Q7: shorter than the default transient: the metrics after half the run
    m = r.metrics()
    assert all(math.isfinite(v) for v in m.values())
    assert m == r.metrics(after=2.0)
    with pytest.raises(InputError, match="after = 5 s: the run ends at 4 s"):
        r.metrics(after=5.0)
    with pytest.raises(InputError, match="dt = 0.5 s is longer than the duration 0.1 s"):  # Q8
        run_manipulator(duration=0.1, dt=0.5)
    with pytest.raises(InputError, match="compensate = 'no': must be True or False"):  # Q9
        run_manipulator(duration=6, compensate="no")
    with pytest.raises(InputError, match="trajectory 'ellipse'"):  # Q10
        run_manipulator(trajectory="ellipse")
    with pytest.raises(InputError, match="duration = nan: must be finite"):  # Q12
        run_sampled("model", duration=float("nan"))
    with pytest.raises(InputError, match="duration = nan"):
        run_manipulator(duration=float("nan"))
    with pytest.raises(InputError, match="task = str object"):
        run_manipulator("circle")
    with pytest.raises(InputError, match="robot = SkidSteerParams object"):
        run_manipulator(robot=SKID)
    with pytest.raises(InputError, match="controller = SkidControllerParams object"):
        run_manipulator(controller=SkidControllerParams.paper())
    with pytest.raises(InputError, match="unknown plant"):
        run_sampled("gazebo", duration=1)
    with pytest.raises(InputError, match="asks for"):
        run_manipulator(duration=1e9)


def test_a_run_ends_at_its_duration():
    r = run_manipulator(duration=0.25, dt=1.5e-4)  # not a whole number of steps: the step is shortened
    assert r.t[-1] == pytest.approx(0.25, abs=1e-12) and np.all(np.diff(r.t) <= 1.5e-4 + 1e-15)


def test_gripper_task_takes_numpy_numbers():
    """Q4: a float32 is taken as the number it is (0.17 in float32 is 0.1700000018 as a float)."""
    g = GripperTask(reach=np.float32(0.17))
    assert type(g.reach) is float and g.reach == float(np.float32(0.17))
    with pytest.raises(InputError, match="gripper task reach"):
        GripperTask(reach="0.17")
