"""The mobile manipulator: the skid-steer platform tracks its path while the AL5A's gripper follows
a path in the world, on the generated whole-body model (``mobile_manipulator``) or on MuJoCo.

>>> res = run_manipulator()                      # the platform on the paper's ellipse, the gripper drawing circles
>>> res.metrics()["gripper_rms_mm"]

The model (``derive/models/mobile_manipulator/``): the platform's five coordinates and
the arm's four joints ``[psi, alpha, beta, gamma]``, the links rigid bodies, the joints driven by
the servos' torques; the friction's normal loads follow the mass centre as the arm moves. The
controller: the skid-steer controller on the platform, closed-loop inverse kinematics and
computed torque on the arm, and (``compensate=True``) the arm's reaction fed forward to the
platform.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from . import contract
from .artifacts import load
from .checks import real_number
from .contract import ARM_CONTROL, ARM_IN_P, JOINTS  # noqa: F401 - re-exported
from .control import make_controller
from .engine import half_step_times, pad_rows, run_chunks, stage_rows, steps_for
from .errors import InputError
from .gains import Gains
from .mujoco_plant import ModelRobot, MujocoRobot
from .paramset import ParamSet, parameters
from .scenarios import PAPER_ELLIPSE, SKID_GAINS
from .signals import Trajectory
from .whole_body import MODEL, ManipulatorControllerParams, ManipulatorParams  # noqa: F401 - re-exported

STATE = ("x_G", "y_G", "theta", "phi_R", "phi_L", *JOINTS,
         "dx_G", "dy_G", "dtheta", "dphi_R", "dphi_L", *(f"d{j}" for j in JOINTS))
#: the platform's NPID gains: the skid-steer controller's (the paper's Test 2)
DEFAULT_GAINS = SKID_GAINS
REF_SIZE = 13


#: the gripper task's fields: units and rules
GRIPPER_TASK: tuple[contract.Quantity, ...] = (
    contract.Quantity("reach", "m", "", "mean horizontal distance of the target ahead of F"),
    contract.Quantity("height", "m", "", "mean height of the target above the floor"),
    contract.Quantity("radius", "m", "", "radius of the circle in the vertical plane"),
    contract.Quantity("sweep", "m", "", "amplitude of the sideways sweep"),
    contract.Quantity("period", "s", "> 0", "period of the circle"),
    contract.Quantity("pitch", "rad", "", "the tool's pitch"),
)


@parameters
class GripperTask(ParamSet):
    """The gripper's path in the world, carried along the platform's desired path.

    At time t the target is ``F_d(t) + R(theta_d) [rho, lam]`` at height ``z``, with ``theta_d``
    the desired path's heading, ``rho = reach + radius sin(w t)``, ``z = height + radius cos(w t)``
    (a circle in the vertical plane ahead of F), ``lam = sweep sin(w t / 2)`` (a sideways sweep,
    which the base yaw psi follows), w = 2 pi / period; the tool's pitch is ``pitch``. With
    ``radius = sweep = 0`` the arm holds one pose relative to the path (the arm "still").
    """

    reach: float = 0.17
    height: float = 0.20
    radius: float = 0.04
    sweep: float = 0.05
    period: float = 4.0
    pitch: float = 0.0
    QUANTITIES: ClassVar[tuple[contract.Quantity, ...]] = GRIPPER_TASK
    NAMES: ClassVar[tuple[str, ...]] = contract.names(GRIPPER_TASK)
    WHAT: ClassVar[str] = "gripper task"

    def still(self) -> GripperTask:
        """The same task with the arm held in one pose relative to the path."""
        return replace(self, radius=0.0, sweep=0.0)

    def describe(self) -> str:
        return (f"a {100 * self.radius:g} cm circle in the vertical plane {100 * self.reach:g} cm ahead of F at "
                f"{100 * self.height:g} cm, period {self.period:g} s, sweeping {100 * self.sweep:g} cm sideways, "
                f"tool pitch {math.degrees(self.pitch):g} deg")

    def reference(self, trajectory: Trajectory, t: np.ndarray) -> np.ndarray:
        """The controller's reference at the times ``t``: (N, 13) rows ``[y_d, dy_d, ddy_d (F, 6);
        p_d (3); dp_d (3); phi_d]``."""
        t = np.asarray(t, dtype=float).reshape(-1)
        plat = trajectory.table(t)
        Fd, dF, ddF = plat[:, 0:2], plat[:, 2:4], plat[:, 4:6]
        th = np.arctan2(dF[:, 1], dF[:, 0])
        sp2 = np.maximum((dF**2).sum(axis=1), 1e-12)
        dth = (dF[:, 0] * ddF[:, 1] - dF[:, 1] * ddF[:, 0]) / sp2
        w = 2 * math.pi / self.period
        rho, drho = self.reach + self.radius * np.sin(w * t), self.radius * w * np.cos(w * t)
        lam, dlam = self.sweep * np.sin(w * t / 2), self.sweep * w / 2 * np.cos(w * t / 2)
        z, dz = self.height + self.radius * np.cos(w * t), -self.radius * w * np.sin(w * t)
        c, s = np.cos(th), np.sin(th)
        px = Fd[:, 0] + c * rho - s * lam
        py = Fd[:, 1] + s * rho + c * lam
        dpx = dF[:, 0] + c * drho - s * dlam - dth * (s * rho + c * lam)
        dpy = dF[:, 1] + s * drho + c * dlam + dth * (c * rho - s * lam)
        return np.column_stack([plat, px, py, z, dpx, dpy, dz, np.full_like(t, self.pitch)])


@dataclass
class ManipulatorResult:
    """One run, a row per sample: ``t``; the state ``x`` (N, 18, :data:`STATE`); the torques
    ``tau`` (N, 6: sides, then servos); F and its reference; the gripper's pose ``[x, y, z,
    pitch]`` and its reference; the joints' limits (4, 2)."""

    t: np.ndarray
    x: np.ndarray
    tau: np.ndarray
    F: np.ndarray
    F_d: np.ndarray
    gripper: np.ndarray
    gripper_d: np.ndarray
    limits: np.ndarray
    label: str = ""

    @property
    def joints(self) -> np.ndarray:
        return self.x[:, 5:9]

    @property
    def e_platform(self) -> np.ndarray:
        return self.F - self.F_d

    @property
    def e_gripper(self) -> np.ndarray:
        return self.gripper[:, :3] - self.gripper_d[:, :3]

    def metrics(self, after: float = 5.0) -> dict[str, float]:
        """Errors after the first ``after`` seconds (the start-up transient): RMS and max of |e| in
        mm for F and the gripper, the peak servo torque, and the joints' closest approach to a limit."""
        k = self.t >= after
        eF = np.linalg.norm(self.e_platform[k], axis=1)
        eg = np.linalg.norm(self.e_gripper[k], axis=1)
        q = self.joints[k]
        margin = np.minimum(q - self.limits[:, 0], self.limits[:, 1] - q).min()
        return {"platform_rms_mm": 1e3 * float(np.sqrt(np.mean(eF**2))), "platform_max_mm": 1e3 * float(eF.max()),
                "gripper_rms_mm": 1e3 * float(np.sqrt(np.mean(eg**2))), "gripper_max_mm": 1e3 * float(eg.max()),
                "servo_peak_Nm": float(np.abs(self.tau[:, 2:]).max()),
                "limit_margin_deg": math.degrees(float(margin))}


def initial_state(task: GripperTask, trajectory: Trajectory, robot: ManipulatorParams, backend: str = "casadi") -> np.ndarray:
    """The robot at rest with F on the path's start, heading along it, and the arm on the inverse
    kinematics of the gripper's first target (elbow up). Unreachable or out of limits: an error."""
    ref = task.reference(trajectory, np.zeros(1))[0]
    th = math.atan2(ref[3], ref[2]) if np.any(ref[2:4]) else 0.0
    F0 = ref[0:2]
    G = F0 - robot.f_G * np.array([math.cos(th), math.sin(th)])
    A = load(backend, model="al5a")
    qa, reach, ok = (np.asarray(v).reshape(-1) for v in
                     A["gripper_inverse_kinematics"](np.r_[F0, th], np.r_[ref[6:9], ref[12]], 1.0, robot.arm.as_vector()))
    if not reach[0]:
        raise InputError(f"gripper target {ref[6:9].tolist()} m at t = 0 is out of the arm's reach "
                         f"({robot.arm.reach:.3f} m from the shoulder, wrist point)")
    if not ok[0]:
        raise InputError(f"gripper target {ref[6:9].tolist()} m at t = 0 needs joints {np.degrees(qa).round(1).tolist()} deg, "
                         "outside the arm's limits")
    return np.concatenate([[G[0], G[1], th, 0.0, 0.0], qa, np.zeros(9)])


def run_manipulator(task: GripperTask | None = None, trajectory: Trajectory | None = None, duration: float = 20.0,
                    dt: float = 1e-3, compensate: bool = True, robot: ManipulatorParams | None = None,
                    controller: ManipulatorControllerParams | None = None, gains: Gains | None = None,
                    backend: str = "c", label: str = "") -> ManipulatorResult:
    """The whole-body closed loop on the generated model: RK4 at ``dt`` in the generated loop
    (``rk4_chunk``), the references tabulated at each step's t, t + h/2, t + h."""

    task = GripperTask() if task is None else task
    trajectory = PAPER_ELLIPSE if trajectory is None else trajectory
    robot = ManipulatorParams.paper() if robot is None else robot
    controller = ManipulatorControllerParams.paper(robot) if controller is None else controller
    controller = controller.replace(compensate=bool(compensate))
    gains = DEFAULT_GAINS if gains is None else gains
    duration = real_number(duration, "duration", unit="s", rule="> 0", what="", magnitude=None)
    dt = real_number(dt, "dt", unit="s", rule="> 0", what="", magnitude=None)
    F = load(backend, model=MODEL)
    n = steps_for(duration, dt)
    chunk = F["rk4_chunk"].size2_out(0)
    n_pad = -(-n // chunk) * chunk
    th = half_step_times(0.0, dt, n)
    REF = pad_rows(stage_rows(task.reference(trajectory, th)), n_pad)
    ETA = np.zeros((n_pad, 6))
    p, pc, g = robot.as_vector(), controller.as_vector(), gains.as_vector()
    x0 = initial_state(task, trajectory, robot)
    s0 = np.asarray(load("casadi", model=MODEL)["control_init"](x0, pc)).reshape(-1)
    XI, (TAU, Y) = run_chunks(F, "rk4_chunk", np.concatenate([x0, s0]), n, dt, [REF, ETA],
                              [g, p, pc, np.array([dt])], 2, widths=(6, 2))
    X = XI[:n + 1, :18]
    if not np.all(np.isfinite(X)):
        bad = int(np.argmax(~np.isfinite(X).all(axis=1)))
        raise InputError(f"the whole-body run diverged at t = {bad * dt:.3f} s (try a smaller dt)")
    t = np.arange(n + 1) * dt
    ref = task.reference(trajectory, t)
    TAU = TAU[:n + 1].copy()  # the loop gives the torques at each step's start: the last sample's here
    TAU[-1] = np.asarray(F["control"](X[-1], XI[n, 18:], ref[-1], g, pc)[0]).reshape(-1)
    return _result(t, X, TAU, ref, robot, label, backend)


def _result(t: np.ndarray, X: np.ndarray, TAU: np.ndarray, ref: np.ndarray, robot: ManipulatorParams, label: str,
            backend: str) -> ManipulatorResult:
    F = load(backend, model=MODEL)
    p = robot.as_vector()
    pose = np.asarray(F["gripper_pose"].map(X.shape[0])(X[:, :9].T, p)).T
    Fy = np.asarray(F["output"].map(X.shape[0])(X[:, :9].T, p)).T
    gd = np.column_stack([ref[:, 6:9], ref[:, 12]])
    return ManipulatorResult(t, X, TAU, Fy, ref[:, 0:2], pose, gd, robot.arm.limits(), label)


def run_sampled(plant: str = "mujoco", task: GripperTask | None = None, trajectory: Trajectory | None = None,
                duration: float = 20.0, dt: float = 1e-3, compensate: bool = True,
                robot: ManipulatorParams | None = None, label: str = "",
                controller: ManipulatorControllerParams | None = None) -> ManipulatorResult:
    """The controller sampled every ``dt`` (torques held) against a plant: ``"mujoco"`` (the arm's
    links as MuJoCo bodies, MuJoCo's contacts) or ``"model"`` (the generated whole-body model).
    ``controller`` defaults to one whose model is ``robot``."""
    task = GripperTask() if task is None else task
    trajectory = PAPER_ELLIPSE if trajectory is None else trajectory
    robot = ManipulatorParams.paper() if robot is None else robot
    controller = ManipulatorControllerParams.paper(robot) if controller is None else controller

    ctrl = make_controller(MODEL, controller.replace(compensate=bool(compensate)), dt=dt)
    x0 = initial_state(task, trajectory, robot)
    if plant == "mujoco":
        bot: Any = MujocoRobot(robot.platform, arm=robot.arm)
        bot.reset(x0[[0, 1, 2]], x0[5:9])
    elif plant == "model":
        bot = ModelRobot(robot, backend="c")
        bot.set_state(x0)
    else:
        raise InputError(f"unknown plant {plant!r}: expected 'mujoco' or 'model'")
    n = int(round(duration / dt))
    t = np.arange(n + 1) * dt
    ref = task.reference(trajectory, t)
    X, TAU = np.empty((n + 1, 18)), np.empty((n + 1, 6))
    tool = np.empty((n + 1, 3)) if plant == "mujoco" else None
    for k in range(n + 1):
        X[k] = bot.state()
        if tool is not None:
            tool[k] = bot.tool_position()
        TAU[k] = ctrl.step(t[k], X[k], ref[k])
        if k < n:
            bot.step(TAU[k], dt)
    res = _result(t, X, TAU, ref, robot, label or plant, "c")
    if tool is not None:  # MuJoCo's own tool point, not the generated kinematics on its state
        res.gripper[:, :3] = tool
    return res


def study(duration: float = 20.0, dt: float = 1e-3, task: GripperTask | None = None,
          robot: ManipulatorParams | None = None, controller: ManipulatorControllerParams | None = None
          ) -> dict[str, ManipulatorResult]:
    """The report's runs on the generated model: the arm still, the arm moving without and with
    compensation."""
    task = GripperTask() if task is None else task
    kw = {"duration": duration, "dt": dt, "robot": robot, "controller": controller}
    return {"arm still": run_manipulator(task.still(), compensate=False, label="arm still", **kw),
            "moving, not compensated": run_manipulator(task, compensate=False, label="arm moving, not compensated", **kw),
            "moving, compensated": run_manipulator(task, compensate=True, label="arm moving, compensated", **kw)}


__all__ = ["ManipulatorParams", "ManipulatorControllerParams", "GripperTask", "ManipulatorResult", "run_manipulator",
           "run_sampled", "study", "initial_state"]
