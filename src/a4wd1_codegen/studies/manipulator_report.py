"""``a4wd1 manipulator``: the mobile manipulator's runs, figures and report.

Runs (20 s, the platform on the paper's ellipse, the gripper drawing 4 cm circles in the vertical
plane ahead of F while sweeping 5 cm sideways):

* on the generated whole-body model (the generated closed loop): the arm still, the arm moving
  with and without the platform's compensation of it;
* with the controller sampled every millisecond (``make_controller("mobile_manipulator")``)
  against the generated model and against MuJoCo with the arm's links as MuJoCo bodies;
* the same with the arm's joints driven by their hobby servos (``ServoParams.al5a()``): the
  controller's joint reference sent to them as angles at 50 Hz, the servos' own position loops
  giving the torques, on both plants.

Figures: the gripper's path against the desired one, the platform's error, the joints against
their limits, and a strip of top-down frames of the robot.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..artifacts import load
from ..checks import friction
from ..contract import JOINTS, MU_ESTIMATE
from ..iohelpers import ReportFolder
from ..logs import Joints, RobotLog, Tracking, from_states, write_mcap
from ..manipulator import (
    GripperTask,
    ManipulatorControllerParams,
    ManipulatorParams,
    ManipulatorResult,
    run_sampled,
    study,
)
from ..plots import new_figure, save_figure
from ..servos import ServoParams

METRIC_NAMES = (("platform_rms_mm", "F: RMS ‖e‖ [mm]"), ("platform_max_mm", "F: max ‖e‖ [mm]"),
                ("gripper_rms_mm", "gripper: RMS ‖e‖ [mm]"), ("gripper_max_mm", "gripper: max ‖e‖ [mm]"),
                ("servo_peak_Nm", "peak servo torque [N m]"), ("limit_margin_deg", "closest to a joint limit [deg]"))


#: the report's main run (its joints' and strip figures; what ``a4wd1 manipulator --animate`` draws)
MAIN_RUN = "moving, compensated"
#: the servos' runs: the platform sampled every 1 ms, the servos commanded every ``ServoParams.period``
SERVO_RUNS = (("model", "servos 50 Hz, generated model"), ("mujoco", "servos 50 Hz, MuJoCo"))


def run_all(duration: float = 20.0, mujoco: bool = True, task: GripperTask | None = None, mu: float | None = None,
            servos: bool = True) -> dict[str, ManipulatorResult]:
    """The report's runs; ``mu``: the floor's friction (the controller keeps its preset's estimate,
    0.6); with ``mujoco``, the sampled runs, and with ``servos`` too the servo-driven ones
    (:data:`SERVO_RUNS`, the preset's servos)."""
    robot = ManipulatorParams.paper() if mu is None else ManipulatorParams.paper().replace(mu=friction(mu))
    ctrl = ManipulatorControllerParams.paper()
    runs = study(duration=duration, task=task, robot=robot, controller=ctrl)
    if mujoco:
        for plant, label in (("model", "sampled 1 ms, generated model"), ("mujoco", "sampled 1 ms, MuJoCo")):
            runs[f"sampled, {plant}"] = run_sampled(plant, task, duration=duration, robot=robot, controller=ctrl,
                                                    label=label)
        if servos:
            for plant, label in SERVO_RUNS:
                runs[f"servos, {plant}"] = run_sampled(plant, task, duration=duration, robot=robot, controller=ctrl,
                                                       label=label, servos=ServoParams.al5a())
    return runs


def table(runs: dict[str, ManipulatorResult], after: float = 5.0) -> str:
    lines = ["| run | " + " | ".join(h for _, h in METRIC_NAMES) + " |", "|---" * (len(METRIC_NAMES) + 1) + "|"]
    for name, r in runs.items():
        m = r.metrics(after)
        lines.append(f"| {r.label or name} | " + " | ".join(f"{m[k]:.2f}" for k, _ in METRIC_NAMES) + " |")
    return "\n".join(lines)


def plot_gripper(runs: dict[str, ManipulatorResult], path: Path) -> str:
    main = runs[MAIN_RUN]
    fig, axes = new_figure(1, 3, figsize=(16, 4.8))
    ax = axes[0]
    ax.plot(main.F_d[:, 0], main.F_d[:, 1], color="0.6", lw=3, label="F desired")
    ax.plot(main.F[:, 0], main.F[:, 1], "C0-", lw=1, label="F")
    ax.plot(main.gripper_d[:, 0], main.gripper_d[:, 1], "k--", lw=1, label="gripper desired")
    ax.plot(main.gripper[:, 0], main.gripper[:, 1], "C3-", lw=0.8, label="gripper")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("top view: F and the gripper (compensated)")
    ax.legend(fontsize=7)
    bx = axes[1]
    k = main.t <= 8.0
    bx.plot(main.t[k], main.gripper_d[k, 2], "k--", lw=1, label="desired")
    bx.plot(main.t[k], main.gripper[k, 2], "C3-", lw=1, label="gripper")
    bx.set_xlabel("t [s]")
    bx.set_ylabel("gripper height z [m]")
    bx.set_title("gripper height, first 8 s")
    bx.legend(fontsize=7)
    cx = axes[2]
    for name, r in runs.items():
        cx.semilogy(r.t, np.maximum(np.linalg.norm(r.e_gripper, axis=1), 1e-7), lw=0.8, label=r.label or name)
    cx.set_xlabel("t [s]")
    cx.set_ylabel("|gripper error| [m]")
    cx.set_title("gripper error")
    cx.legend(fontsize=6)
    return save_figure(fig, path)


def plot_platform(runs: dict[str, ManipulatorResult], path: Path) -> str:
    fig, axes = new_figure(1, 2, figsize=(13, 4.4))
    for name, r in runs.items():
        e = np.linalg.norm(r.e_platform, axis=1)
        axes[0].semilogy(r.t, np.maximum(e, 1e-7), lw=0.8, label=r.label or name)
        axes[1].plot(r.t, r.tau[:, 0] - r.tau[:, 1], lw=0.6, label=r.label or name)
    axes[0].set_ylabel("|F - F_d| [m]")
    axes[0].set_title("the platform's error: what the arm's motion does to it")
    axes[1].set_ylabel("tau_R - tau_L [N m]")
    axes[1].set_title("the platform's steering torque")
    for ax in axes:
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=6)
    return save_figure(fig, path)


def plot_joints(r: ManipulatorResult, path: Path) -> str:
    fig, axes = new_figure(1, 4, figsize=(16, 3.6))
    for j, (ax, name) in enumerate(zip(axes, ("psi (base yaw)", "alpha (shoulder)", "beta (elbow)", "gamma (wrist)"))):
        lo, hi = np.degrees(r.limits[j])
        ax.axhspan(lo, hi, color="C2", alpha=0.12, label="limits")
        ax.axhline(lo, color="C2", lw=1)
        ax.axhline(hi, color="C2", lw=1)
        ax.plot(r.t, np.degrees(r.joints[:, j]), "k-", lw=1, label=name)
        ax.set_title(name)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("deg")
        ax.set_ylim(lo - 15, hi + 15)
    return save_figure(fig, path)


def robot_outline(x: np.ndarray, robot: ManipulatorParams, pose_fn) -> dict[str, np.ndarray]:
    """The robot seen from above at state ``x``: chassis corners, wheels, the arm's joints."""
    p = robot.platform
    th = x[2]
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    G = x[:2]
    a, l = p.a, p.L / 2
    box = np.array([[a + 0.03, l - 0.02], [a + 0.03, -l + 0.02], [-a - 0.03, -l + 0.02], [-a - 0.03, l - 0.02], [a + 0.03, l - 0.02]])
    wheels = [np.array([[sx * a + dx, sy * l] for dx in (-p.r, p.r)]) for sx in (1, -1) for sy in (1, -1)]
    arm = robot.arm
    psi, al, be, ga = x[5:9]
    pts = [np.zeros(2)]
    ang, rho = 0.0, 0.0
    for L_, q_ in ((arm.L_1, al), (arm.L_2, be), (arm.L_3, ga)):
        ang += q_
        rho += L_ * math.cos(ang)
        pts.append(np.array([rho * math.cos(psi), rho * math.sin(psi)]))
    F = np.array([p.f_G, 0.0])
    world = lambda P: G + np.asarray(P) @ R.T  # noqa: E731
    return {"box": world(box), "wheels": [world(w) for w in wheels], "arm": world(np.array(pts) + F),
            "tool": np.asarray(pose_fn(x[:9], robot.as_vector())).reshape(-1)[:2]}


def plot_strip(r: ManipulatorResult, robot: ManipulatorParams, path: Path, frames: int = 6) -> str:
    """Top-down frames of the robot, evenly spaced over the first ``period`` of the gripper's circle
    and beyond: the chassis, the wheels, the arm's links projected on the floor, the gripper's
    target and the gripper."""
    pose = load("casadi", model="mobile_manipulator")["gripper_pose"]
    idx = np.linspace(0, min(len(r.t) - 1, int(np.searchsorted(r.t, 6.0))), frames).astype(int)
    fig, grid = new_figure(2, frames, figsize=(3.0 * frames, 5.6), squeeze=False)
    axes, sides = grid[0], grid[1]
    for side, k in zip(sides, idx):
        _side_view(side, r, robot, k)
    for ax, k in zip(axes, idx):
        o = robot_outline(r.x[k], robot, pose)
        ax.fill(o["box"][:, 0], o["box"][:, 1], color="C1", alpha=0.35)
        for w in o["wheels"]:
            ax.plot(w[:, 0], w[:, 1], "k-", lw=4)
        ax.plot(o["arm"][:, 0], o["arm"][:, 1], "C0o-", lw=2, ms=3)
        ax.plot(r.gripper_d[k, 0], r.gripper_d[k, 1], "kx", ms=8, label="target")
        ax.plot(r.gripper[k, 0], r.gripper[k, 1], "C3.", ms=6, label="gripper")
        lo = max(0, k - 600)
        ax.plot(r.gripper[lo:k + 1, 0], r.gripper[lo:k + 1, 1], "C3-", lw=0.6)
        c = o["box"].mean(axis=0)
        ax.set_xlim(c[0] - 0.3, c[0] + 0.3)
        ax.set_ylim(c[1] - 0.3, c[1] + 0.3)
        ax.set_aspect("equal")
        ax.set_title(f"t = {r.t[k]:.1f} s, z = {r.gripper[k, 2] * 100:.1f} cm", fontsize=9)
        ax.tick_params(labelsize=6)
    axes[0].legend(fontsize=6, loc="lower left")
    return save_figure(fig, path)


def _side_view(ax, r: ManipulatorResult, robot: ManipulatorParams, k: int) -> None:
    """The arm seen from the side in its own vertical plane (reach from the yaw axis, height):
    the links, the gripper and its target, the platform's deck."""
    arm = robot.arm
    _, al, be, ga = r.x[k, 5:9]
    pts = [(0.0, 0.0), (0.0, arm.h_0)]
    ang, rho, z = 0.0, 0.0, arm.h_0
    for L_, q_ in ((arm.L_1, al), (arm.L_2, be), (arm.L_3, ga)):
        ang += q_
        rho, z = rho + L_ * math.cos(ang), z + L_ * math.sin(ang)
        pts.append((rho, z))
    joints = np.array(pts)
    th = r.x[k, 2]
    F = r.F[k]
    psi = r.x[k, 5]
    u = np.array([math.cos(th + psi), math.sin(th + psi)])  # the arm's plane in the world
    target = (float((r.gripper_d[k, :2] - F) @ u), r.gripper_d[k, 2])
    ax.axhspan(-0.02, robot.platform.r * 2, xmin=0, xmax=1, color="C1", alpha=0.2)
    ax.plot(joints[:, 0], joints[:, 1], "C0o-", lw=2, ms=3)
    ax.plot(*target, "kx", ms=8)
    ax.set_xlim(-0.1, 0.3)
    ax.set_ylim(-0.02, 0.35)
    ax.set_aspect("equal")
    ax.set_xlabel("reach from the yaw axis [m]", fontsize=7)
    ax.set_ylabel("height [m]", fontsize=7)
    ax.tick_params(labelsize=6)


def _servo_line() -> str:
    sv = ServoParams.al5a()
    return "stall " + ", ".join(f"{t:.2f}" for t in sv.stall_torque) + " N m, no load " + \
        ", ".join(f"{w:.2f}" for w in sv.no_load_speed) + " rad/s for psi, alpha, beta, gamma"


def report_markdown(runs: dict[str, ManipulatorResult], figs: dict[str, str], duration: float,
                    task: GripperTask | None = None, mu: float = MU_ESTIMATE) -> str:
    task = GripperTask() if task is None else task
    return f"""# The mobile manipulator

The platform (skid-steer model, floor mu = {mu:g}, the controller's estimate {MU_ESTIMATE:g}) tracks the paper's
ellipse (1 m x 0.6 m, 20 s) under the skid-steer controller; the gripper follows a world path
carried along the platform's desired path: {task.describe()} (the base yaw follows the sweep).
The arm: closed-loop inverse kinematics on a joint reference and computed torque on the
whole-body model's arm rows. "Compensated": the platform's controller knows where the arm
is (mass centre, yaw inertia) and feeds its reaction forward. Errors after the first 5 s of {duration:g} s.

{table(runs)}

* "arm still" holds one pose relative to the path: what the platform does with the arm carried.
* The sampled runs step `make_controller("mobile_manipulator")` every 1 ms with the torques held;
  on MuJoCo the gripper's position is MuJoCo's own (the tool site), not the generated kinematics.
* "servos 50 Hz" (where run): the arm's joints are the AL5A's hobby servos (`ServoParams.al5a()`,
  {_servo_line()}): every 20 ms the controller's joint reference is sent to them as angles and
  held, and each servo's own position loop (deadband, proportional drive, the motor's
  torque-speed envelope) gives its torque; the platform keeps its torques every 1 ms. The
  peak servo torque is then the servos' law at the samples.

![gripper]({figs['gripper']})

![platform]({figs['platform']})

![joints]({figs['joints']})

![strip]({figs['strip']})
"""


#: the files ``a4wd1 manipulator`` writes into its folder: the figures by key, then the report
FIGURES = {"gripper": "manipulator_gripper.png", "platform": "manipulator_platform.png",
           "joints": "manipulator_joints.png", "strip": "manipulator_strip.png"}
REPORT = "manipulator.md"
FILES = (*FIGURES.values(), REPORT)


#: the report's runs on the generated model, and those of ``mujoco`` and of ``servos`` (:func:`run_all`'s keys)
MODEL_RUNS = ("arm still", "moving, not compensated", "moving, compensated")
SAMPLED_RUNS = ("sampled, model", "sampled, mujoco")


def run_names(mujoco: bool = True, servos: bool = True) -> tuple[str, ...]:
    """The keys of :func:`run_all`'s runs."""
    return (*MODEL_RUNS, *(SAMPLED_RUNS if mujoco else ()),
            *(f"servos, {plant}" for plant, _ in SERVO_RUNS if mujoco and servos))


def mcap_name(run: str) -> str:
    """The MCAP file name of the report's run ``run`` (a key of :func:`run_all`)."""
    return "manipulator_" + "_".join(run.replace(",", " ").split()) + ".mcap"


def robot_log(res: ManipulatorResult, name: str = "") -> tuple[RobotLog, Joints]:
    """A run as a log (the side torques, ideal sensors on the platform's true states, the truth;
    :func:`~a4wd1_codegen.logs.from_states`) and the arm's joints, true (:data:`~a4wd1_codegen.contract.JOINTS`)."""
    x = res.x
    ok = np.isfinite(x).all(axis=1) & np.isfinite(res.tau).all(axis=1)
    n = ok.size if ok.all() else int(np.argmin(ok))
    plat = x[:n][:, [0, 1, 2, 3, 4, 9, 10, 11, 12, 13]]
    log = from_states(res.t[:n], plat, res.tau[:n, :2], "torque",
                      meta={"command": "manipulator", "run": name or res.label, "label": res.label})
    return log, Joints(JOINTS, x[:n, 5:9], x[:n, 14:18])


def write_run_mcap(res: ManipulatorResult, path: str | Path, name: str = "") -> Path:
    """Write a run as MCAP: the platform's log, the arm's joints, F and its reference."""
    log, joints = robot_log(res, name)
    return write_mcap(log, path, Tracking(res.F[:log.n], res.F_d[:log.n]), joints)


def write_report(out: str | Path, duration: float = 20.0, mujoco: bool = True, task: GripperTask | None = None,
                 mu: float | None = None, servos: bool = True, mcap: bool = False) -> dict[str, ManipulatorResult]:
    """Run the report's runs and write :data:`FILES` into ``out`` as one set; the folder and
    every name in it are checked before the first run (:class:`~a4wd1_codegen.iohelpers.ReportFolder`).
    With ``mcap``, each run as MCAP too (:func:`mcap_name`)."""
    logs = [mcap_name(r) for r in run_names(mujoco, servos)] if mcap else []
    with ReportFolder(out, (*FILES, *logs)) as rep:
        runs = run_all(duration, mujoco, task, mu, servos)
        main = runs[MAIN_RUN]
        plot_gripper(runs, rep.path(FIGURES["gripper"]))
        plot_platform(runs, rep.path(FIGURES["platform"]))
        plot_joints(main, rep.path(FIGURES["joints"]))
        plot_strip(main, ManipulatorParams.paper(), rep.path(FIGURES["strip"]))  # the arm is the preset's
        rep.write_text(REPORT, report_markdown(runs, FIGURES, duration, task, MU_ESTIMATE if mu is None else mu))
        if mcap:
            for key, res in runs.items():
                write_run_mcap(res, rep.path(mcap_name(key)), key)
        rep.commit()
    return runs
