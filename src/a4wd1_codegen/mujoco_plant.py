"""The same robot in MuJoCo: an MJCF written from the project's parameter objects, stepped with torques.

This is independent physics for the validation (``a4wd1 validate``): MuJoCo's own contact
solver (soft constraints with a friction cone), rigid bodies in 3-D, and nothing of the
project's derivation. What is shared is only the robot's description: the parameters.

The robot:

* ``chassis``: a free body whose frame sits at G at axle height; the platform's mass m_c at
  (d, 0, h_c - r), h_c above the floor, with yaw inertia I_c - m_c d^2 about its own centre
  (pitch and roll inertias set equal to it: the platform does pitch and roll a little on its
  soft contacts, which the planar model leaves out);
* four ``wheel_<side><end>`` bodies at (+-a, +-L/2, 0), each on a hinge about the body's y axis
  (positive = forward), mass m_w, spin inertia I_w, yaw and roll inertia I_wz, colliding with the
  floor as a sphere of radius r: one contact point below the axle, like the model's;
* the two wheels of a side tied by a joint equality (they turn together, as through the
  A4WD1's gearing and chain of one side), each driven by half of the side's torque;
* the arm: a point mass m_m at F, h_c above the floor (f_G, 0, h_c - r), welded to the chassis;
* a ground plane, and gravity tilted against ``slope_dir`` by ``slope`` when the floor is
  inclined (the plane stays z = 0, the world frame in it, as the model's);
* wheel-floor friction mu (condim 3: sliding friction, no torsional friction, as in the model)
  and, when ``c_rr > 0``, MuJoCo's rolling friction with the coefficient c_rr r (condim 6: its
  bound on the moment against rolling, a length, is the model's moment per unit load).

Solver settings (the reasons are in the documentation's validation page): elliptic friction cone,
``impratio`` 10 (stiffer friction, less creep below breakaway), Newton solver, the
``implicitfast`` integrator, contact ``solref`` (0.004 s, damping ratio 1), time step 0.25 ms.

With a drive train (``drive=DriveParams``), both robots take volts ``[V_R, V_L]`` (then the arm's
torques) instead of side torques: ``ModelRobot`` integrates the generated ``forward_dynamics_volts``
(the motors' law of ``a4wd1_codegen.drive``, the rotors' inertia on the wheels); ``MujocoRobot``
sets each wheel's torque before every MuJoCo time step from the same law (the generated ``drive``,
compiled C) at that wheel's own rate, the rotors as joint armature. The motors are the robot's,
not what MuJoCo checks: what stays independent is the contact and the rigid bodies. Each gives
the motors' last currents and powers (``drive_state()``).

Both robots check what they are given, the same way (:func:`plant_torques`, :func:`plant_pose`):
the torques a real vector of the plant's size, finite and within :data:`MAX_TORQUE` (otherwise a
:class:`SimulationError` at the robot's time, before the physics sees them: MuJoCo would replace
a bad torque by zero); a step's duration a finite number > 0; a pose finite and within the
models' range; the integrator's step within what the physics integrates (MuJoCo's time step in
[:data:`MIN_TIMESTEP`, :data:`MAX_TIMESTEP`], the models' RK4 substep within RK4's stability
limit on the friction's fastest mode). A run that MuJoCo finds unstable, or whose model state
leaves the finite numbers, stops with a :class:`SimulationError` naming the time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from .arm import JOINTS as ARM_JOINTS
from .arm import ArmParams
from .artifacts import load
from .checks import positive, real_vector
from .contract import MAX_MAGNITUDE
from .drive import DriveParams
from .engine import check_rk4_step, fastest_rate, stable_step
from .errors import InputError, SimulationError
from .native import native_function
from .params import G0, Params, SkidSteerParams, skid_steer_params
from .servos import ServoParams
from .whole_body import ManipulatorParams

#: how long a plant's ``reset`` lets the wheels settle on the floor before it starts the clock [s]
SETTLE = 0.2
#: MuJoCo time step [s] (the validation also runs at half of it)
TIMESTEP = 2.5e-4
#: contact time constant [s] and damping ratio
SOLREF = (0.004, 1.0)
#: MuJoCo's time steps [s]: above SOLREF[0] / 2 MuJoCo softens the contacts to two steps per time
#: constant (another contact model); below 1 us the 0.2 s settling of ``reset`` alone takes 2e5 steps
MIN_TIMESTEP, MAX_TIMESTEP = 1e-6, SOLREF[0] / 2
#: the models' RK4 substep [s] by default, or a smaller round one where the friction needs it
SUBSTEP = 2e-4
#: the most substeps one ``step`` takes (RK4 substeps of ``ModelRobot``, MuJoCo's time steps)
MAX_SUBSTEPS = 10**6
#: bound on any torque a plant takes [N m]: no motor of a robot in the models' range comes near it,
#: so a larger one is a controller's fault (the validation stops a run there too)
MAX_TORQUE = 1e3
#: bound on a servo's commanded angle [rad]: a joint turns within +-2 pi, so a larger command is
#: a controller's fault (as a torque beyond :data:`MAX_TORQUE`)
MAX_ANGLE = 2 * math.pi
WHEELS = (("R", "front"), ("R", "rear"), ("L", "front"), ("L", "rear"))
#: what a plant's input holds, by its size and whether the arm's servos take angles
_INPUTS = {2: "[tau_R, tau_L]", 6: "[tau_R, tau_L, tau_psi, tau_alpha, tau_beta, tau_gamma]"}
_SERVO_INPUTS = "[tau_R, tau_L, q_psi, q_alpha, q_beta, q_gamma] (servo angles after the side torques)"


def plant_torques(tau, size: int, t: float, who: str, angles: int = 0) -> np.ndarray:
    """``tau`` as ``size`` floats for a plant at time ``t``: not ``size`` real numbers, an
    :class:`InputError`; not finite or beyond :data:`MAX_TORQUE`, a :class:`SimulationError`
    naming the time (the plant never sees it). ``angles``: the last ``angles`` entries are servo
    commands [rad] instead, each within +-:data:`MAX_ANGLE`."""
    if type(tau) is np.ndarray and tau.dtype == np.float64 and tau.shape == (size,):
        arr = tau  # the sampled loops' case
    else:
        try:
            raw = np.asarray(tau)
        except (ValueError, TypeError) as exc:
            raise InputError(f"{who}: tau is not an array of numbers ({exc})") from None
        if raw.size != size or sum(n != 1 for n in raw.shape) > 1:
            raise InputError(f"{who}: tau has shape {raw.shape}, expected ({size},): "
                             + (_SERVO_INPUTS if angles else _INPUTS.get(size, "the model's torques")))
        if raw.dtype.kind not in "iuf":
            raise InputError(f"{who}: tau = {raw.reshape(-1).tolist()!r:.60}: must be real numbers, not {raw.dtype} "
                             "entries")
        arr = raw.astype(float).reshape(-1)
    n_tau = size - angles
    torques = arr[:n_tau]
    # (no torques at all: the servos' angles after the volts, checked by plant_volts)
    if n_tau and not (-MAX_TORQUE <= torques.min() and torques.max() <= MAX_TORQUE):  # NaN fails both
        k = int(np.argmax(~np.isfinite(torques) | (np.abs(torques) > MAX_TORQUE)))
        raise SimulationError(f"{who} at t = {t:.6g} s: torque tau[{k}] = {arr[k]:g} N m is "
                              f"{'not finite' if not np.isfinite(arr[k]) else 'beyond the bound'}: a plant takes "
                              f"finite torques within +-{MAX_TORQUE:g} N m")
    if angles:
        q = arr[n_tau:]
        if not (-MAX_ANGLE <= q.min() and q.max() <= MAX_ANGLE):
            k = int(np.argmax(~np.isfinite(q) | (np.abs(q) > MAX_ANGLE)))
            raise SimulationError(f"{who} at t = {t:.6g} s: servo command {ARM_JOINTS[k]} = {q[k]:g} rad is "
                                  f"{'not finite' if not np.isfinite(q[k]) else 'beyond the bound'}: a servo takes "
                                  f"finite angles within +-2 pi rad")
    return arr


def plant_servos(servos, arm_present: bool, who: str) -> ServoParams | None:
    """The servos of a plant: ``None`` (the arm's joints torque-driven) or a :class:`ServoParams`
    on a plant with an arm."""
    if servos is None:
        return None
    if not isinstance(servos, ServoParams):
        raise InputError(f"{who}: servos = {type(servos).__name__} object: expected ServoParams or None")
    if not arm_present:
        raise InputError(f"{who}: servos given, but this plant has no arm (the mobile manipulator's servos drive "
                         "its arm's joints)")
    return servos


def plant_volts(u, size: int, t: float, who: str, angles: int = 0) -> np.ndarray:
    """``u = [V_R, V_L, (arm torques)]`` as ``size`` floats for a plant with a drive train at time
    ``t``: not ``size`` real finite numbers, an :class:`InputError` (one line naming the entry).
    The volts are clamped to +-V_bat by the drive's law (the driver's duty saturates); the arm's
    torques pass :func:`plant_torques`, or with ``angles`` (the servos) the last ``angles``
    entries are the servos' commanded angles [rad] and pass its angle bound instead."""
    if type(u) is np.ndarray and u.dtype == np.float64 and u.shape == (size,) and np.isfinite(u).all():
        arr = u  # the sampled loops' case
    else:
        names = ("V_R", "V_L") + tuple(f"{'q' if angles else 'tau'}_{j}" for j in ARM_JOINTS)[:size - 2]
        arr = real_vector(u, f"{who} at t = {t:.6g} s: volts", size, names)
    if size > 2:
        plant_torques(arr[2:], size - 2, t, who, angles=angles)
    return arr


def plant_drive(drive, who: str) -> DriveParams | None:
    """``drive``: ``None`` (torques in) or a :class:`DriveParams` (volts in)."""
    if drive is not None and not isinstance(drive, DriveParams):
        raise InputError(f"{who}: drive = {type(drive).__name__} object: expected DriveParams or None")
    return drive


def drive_record(drive: DriveParams, volts: np.ndarray, rates: np.ndarray) -> dict[str, np.ndarray]:
    """What a robot with a drive train reports (``drive_state``): the volts commanded, and at the
    wheels' rates ``rates`` each motor's ``current`` [A, R then L] and each side's ``tau`` [N m],
    ``P_elec``, ``P_mech``, ``P_copper``, ``P_gear`` [W] (:meth:`DriveParams.power`)."""
    out = drive.power(volts, rates)
    return {"V": np.clip(volts, -drive.V_bat, drive.V_bat), **out}


def plant_pose(pose, who: str) -> tuple[float, float, float]:
    """``(x_G, y_G, theta)``: three real finite numbers within the models' range (+-1e6, SI)."""
    v = real_vector(pose, f"{who}: pose", 3, ("x_G", "y_G", "theta"))
    if np.abs(v).max() > MAX_MAGNITUDE:
        raise InputError(f"{who}: pose = {v.tolist()}: each entry must be within +-{MAX_MAGNITUDE:g} (m, rad)")
    return float(v[0]), float(v[1]), float(v[2])


def plant_state(x, size: int, who: str) -> np.ndarray:
    """A whole state to start a plant from: ``size`` real finite numbers, each within the models'
    range (+-1e6, SI); a copy."""
    try:
        v = real_vector(x, "x", size)
    except InputError as exc:
        raise InputError(f"{who}: {exc}") from None
    if np.abs(v).max() > MAX_MAGNITUDE:
        raise InputError(f"{who}: x has an entry of magnitude {np.abs(v).max():g}: each must be within "
                         f"+-{MAX_MAGNITUDE:g} (SI)")
    return v.copy()


class WheelMotors:
    """Each wheel's motor on an engine: the drive's law (the generated ``drive``, compiled C) at
    that wheel's own rate, the volts of its side held. ``wheels``: where the rates of the wheels
    [RF, RR, LF, LR] are in the engine's velocity vector. Before every time step the engine calls
    :meth:`run` on that vector; the wheels' torques are then :meth:`torques` ([RF, RR, LF, LR]:
    each gets half its side's)."""

    #: the law's outputs, in its order
    OUTPUTS = ("tau", "current", "P_elec", "P_mech", "P_copper", "P_gear")

    def __init__(self, drive: DriveParams, wheels):
        self.drive = drive
        rf, rr, lf, lr = (int(i) for i in wheels)
        self._order = np.array([rf, lf, rr, lr])  # the rows of ``rates``, each [R, L]
        self._law = native_function("drive", "skid_steer")
        self.volts, self._pd = np.zeros(2), drive.as_vector()
        self.rates = np.zeros((2, 2))  # [front; rear] x [R, L]
        self.motor = np.zeros((2, 6, 2))  # [front; rear] x the law's six outputs x [R, L]
        self._rates_flat = self.rates.reshape(-1)
        self._at = [self._law.addresses([self.volts, self.rates[k], self._pd], list(self.motor[k])) for k in range(2)]
        self.call = self._law.call_at

    def run(self, velocities: np.ndarray) -> None:
        """The law at the front wheels' rates, then at the rear wheels', read from the engine's
        velocity vector ``velocities``."""
        np.take(velocities, self._order, out=self._rates_flat)
        self.call(*self._at[0])
        self.call(*self._at[1])

    def torques(self) -> tuple[float, float, float, float]:
        """Each wheel's torque [N m] from the last :meth:`run`: [RF, RR, LF, LR]."""
        m = self.motor
        return 0.5 * m[0, 0, 0], 0.5 * m[1, 0, 0], 0.5 * m[0, 0, 1], 0.5 * m[1, 0, 1]

    def state(self) -> dict[str, np.ndarray]:
        """The motors of the last :meth:`run`, [R, L]: ``V`` (the volts held, clamped to +-V_bat),
        ``current`` (each side's motors' mean current [A]), ``tau`` (each side's torque at its
        wheels [N m]) and ``P_elec``, ``P_mech``, ``P_copper``, ``P_gear`` (each side's powers [W]),
        the law's figures at each wheel's own rate, the side's two motors together."""
        law = self.motor.mean(axis=0)  # each side's two motors, each at its wheel's rate
        return {"V": np.clip(self.volts, -self.drive.V_bat, self.drive.V_bat), **dict(zip(self.OUTPUTS, law.copy()))}


def wheel_position(p: SkidSteerParams, side: str, end: str) -> tuple[float, float]:
    """Where the axle of the wheel ``side`` ("R", "L"), ``end`` ("front", "rear") sits in the
    chassis frame (at G, axle height) [m]: (+-a, -+L/2)."""
    return (p.a if end == "front" else -p.a), (-p.L / 2 if side == "R" else p.L / 2)


def floor_gravity(p: SkidSteerParams) -> np.ndarray:
    """The gravity vector [m/s^2] on the floor of ``p`` in the world frame (the floor stays the
    plane z = 0): downhill against ``slope_dir`` by ``slope``, g cos(slope) into the floor."""
    down = G0 * math.sin(p.slope)
    return np.array([-down * math.cos(p.slope_dir), -down * math.sin(p.slope_dir), -G0 * math.cos(p.slope)])


def plant_step(duration, who: str) -> float:
    """A step's duration [s]: a finite number > 0."""
    return positive(duration, f"{who}: duration")


def engine_step(duration, timestep: float, who: str, engine: str) -> float:
    """A physics engine's step duration [s] (:func:`plant_step`): at least one of its time steps
    ``timestep`` and at most :data:`MAX_SUBSTEPS` of them; ``engine`` names it in the errors."""
    duration = plant_step(duration, who)
    if duration < timestep * (1 - 1e-9):
        raise InputError(f"{who}: duration = {duration:g} s is shorter than the {engine} robot's time step {timestep:g} s")
    if duration / timestep > MAX_SUBSTEPS:
        raise InputError(f"{who}: duration = {duration:g} s needs {duration / timestep:.3g} {engine} steps of "
                         f"{timestep:g} s, more than {MAX_SUBSTEPS:.0e} in one step: shorten the step")
    return duration


def rk4_function(name: str, rhs: Callable[[ca.MX, ca.MX], ca.MX], n_x: int, n_u: int) -> ca.Function:
    """One classical RK4 step ``name(x, u, h)`` of ``dx/dt = rhs(x, u)`` with ``u`` held, for
    :func:`hold_rk4`."""
    x, u, h = ca.MX.sym("x", n_x), ca.MX.sym("u", n_u), ca.MX.sym("h")
    k1 = rhs(x, u)
    k2 = rhs(x + h / 2 * k1, u)
    k3 = rhs(x + h / 2 * k2, u)
    k4 = rhs(x + h * k3, u)
    return ca.Function(name, [x, u, h], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])


def hold_rk4(rk4: ca.Function, folds: dict[int, ca.Function], x: np.ndarray, u: np.ndarray, t: float,
             duration: float, substep: float, who: str, what: str) -> np.ndarray:
    """The state after ``duration`` [s] from ``x`` at time ``t`` with ``u`` held, in RK4 substeps of
    at most ``substep`` (``rk4(x, u, h)``, folded once for each number of substeps and kept in
    ``folds``): more than :data:`MAX_SUBSTEPS` of them an :class:`InputError` naming ``who``; a
    state no longer finite a :class:`SimulationError` naming ``what`` and the times."""
    ratio = duration / substep
    if ratio > MAX_SUBSTEPS:
        raise InputError(f"{who}: duration = {duration:g} s needs {ratio:.3g} substeps of {substep:g} s, "
                         f"more than {MAX_SUBSTEPS:.0e} in one step: shorten the step")
    n = max(1, int(math.ceil(ratio - 1e-9)))
    f = folds.get(n)
    if f is None:
        f = folds[n] = rk4.fold(n)
    out = np.asarray(f(x, u, duration / n)).reshape(-1)
    if not np.all(np.isfinite(out)):
        raise SimulationError(f"{what} diverged between t = {t:.6g} and {t + duration:.6g} s (its state is no longer "
                              "finite)")
    return out


class HeldRK4Plant:
    """The plants' interface (``reset``, ``state``, ``step``, ``time``, ``timestep``) over a
    generated model whose state starts with the skid-steer state ``[q; qdot]`` (10) and may carry
    more (a friction law's own states, zero at rest): its input held over each step, in RK4
    substeps of at most ``substep`` (:func:`hold_rk4`). A subclass calls :meth:`_start` with its
    RK4 step and names itself in ``NAME``; its ``step`` checks the input and calls :meth:`_hold`."""

    NAME = "the plant"

    def _start(self, rk4: ca.Function, n_state: int, substep: float) -> None:
        self._rk4, self._n_state, self.substep = rk4, n_state, substep
        self._folds: dict[int, ca.Function] = {}
        self.x = np.zeros(n_state)
        self._t = 0.0

    @property
    def time(self) -> float:
        return self._t

    @property
    def timestep(self) -> float:
        return self.substep

    def reset(self, pose=(0.0, 0.0, 0.0)) -> None:
        """At rest at ``pose`` = (x_G, y_G, theta), every other state zero, at t = 0."""
        x, y, th = plant_pose(pose, f"{type(self).__name__}.reset")
        self.x = np.zeros(self._n_state)
        self.x[0:3] = [x, y, th]
        self._t = 0.0

    def set_state(self, x) -> None:
        """Start from the state ``x`` (the model's whole state), at t = 0."""
        self.x, self._t = plant_state(x, self._n_state, f"{type(self).__name__}.set_state"), 0.0

    def state(self) -> np.ndarray:
        """The skid-steer state [x_G, y_G, theta, phi_R, phi_L, dx_G, dy_G, dtheta, dphi_R, dphi_L]."""
        return self.x[:10].copy()

    def _hold(self, u: np.ndarray, duration: float) -> None:
        self.x = hold_rk4(self._rk4, self._folds, self.x, u, self._t, duration, self.substep,
                          f"{type(self).__name__}.step", self.NAME)
        self._t += duration


def _mujoco():
    try:
        import mujoco
    except ImportError:  # pragma: no cover - the dev extra installs it
        raise InputError("MuJoCo is not installed: pip install 'a4wd1-codegen[mujoco]'") from None
    return mujoco


def arm_mjcf(arm, f_G: float, r: float) -> tuple[str, str]:
    """The AL5A's turntable and links as MuJoCo bodies on the chassis (whose frame is at axle height
    ``r``), and their four motors: the same geometry, masses and inertias as the whole-body model
    (``ArmParams``: uniform bars of section w_link, the turntable a disc). Each joint's axis: z for
    the yaw, -y of the yawed frame for the pitches (up positive)."""
    def bar(m: float, L: float) -> str:
        w2 = arm.w_link ** 2
        ix, iy = m * w2 / 6, m * (L * L + w2) / 12
        return f'<inertial pos="{L / 2!r} 0 0" mass="{m!r}" diaginertia="{ix!r} {iy!r} {iy!r}"/>'

    tiny = 1e-9
    r2 = arm.r_base ** 2
    side, axial = arm.m_0 * r2 / 4 + tiny, arm.m_0 * r2 / 2 + tiny  # a disc about its diameter and its axis
    body = f"""
      <body name="turntable" pos="{f_G!r} 0 {-r!r}">
        <joint name="psi" type="hinge" axis="0 0 1" damping="0" armature="0"/>
        <inertial pos="0 0 0" mass="{max(arm.m_0, tiny)!r}" diaginertia="{side!r} {side!r} {axial!r}"/>
        <body name="upper_arm" pos="0 0 {arm.h_0!r}">
          <joint name="alpha" type="hinge" axis="0 -1 0" damping="0" armature="0"/>
          {bar(arm.m_1, arm.L_1)}
          <geom type="capsule" fromto="0 0 0 {arm.L_1!r} 0 0" size="0.008" contype="0" conaffinity="0" mass="0" rgba="0.2 0.2 0.8 1"/>
          <body name="forearm" pos="{arm.L_1!r} 0 0">
            <joint name="beta" type="hinge" axis="0 -1 0" damping="0" armature="0"/>
            {bar(arm.m_2, arm.L_2)}
            <geom type="capsule" fromto="0 0 0 {arm.L_2!r} 0 0" size="0.007" contype="0" conaffinity="0" mass="0" rgba="0.2 0.6 0.8 1"/>
            <body name="wrist" pos="{arm.L_2!r} 0 0">
              <joint name="gamma" type="hinge" axis="0 -1 0" damping="0" armature="0"/>
              {bar(arm.m_3, arm.L_3)}
              <geom type="capsule" fromto="0 0 0 {arm.L_3!r} 0 0" size="0.006" contype="0" conaffinity="0" mass="0" rgba="0.8 0.8 0.2 1"/>
              <site name="tool" pos="{arm.L_3!r} 0 0"/>
            </body>
          </body>
        </body>
      </body>"""
    acts = "\n".join(f'    <motor name="{j}" joint="{j}" gear="1"/>' for j in ARM_JOINTS)
    return body, acts


def wheel_motors() -> str:
    """The four wheels' actuators: a torque motor on each wheel's hinge (``gear`` 1). With a drive
    train, :class:`MujocoRobot` sets each one's torque before every MuJoCo time step from the drive's
    law at that wheel's rate (:meth:`MujocoRobot.step`)."""
    return "\n".join(f'    <motor name="{s}{e}" joint="wheel_{s}{e}" gear="1"/>' for s, e in WHEELS)


def mjcf(p: SkidSteerParams, timestep: float = TIMESTEP, solref: tuple[float, float] = SOLREF, arm=None,
         drive: DriveParams | None = None) -> str:
    """The MJCF text of the robot with parameters ``p`` (SI) on a floor of friction ``p.mu``;
    with ``arm`` (``ArmParams``), the arm's links as bodies in place of the point mass at F; with
    ``drive`` (``DriveParams``), each wheel joint carries its rotor's inertia n^2 J_m (the motors'
    torques are set by :class:`MujocoRobot`)."""
    if not isinstance(p, SkidSteerParams):
        raise InputError(f"params = {p!r}: the MuJoCo robot needs SkidSteerParams")
    l = p.L / 2
    izz_c = p.I_c - p.m_c * p.d**2
    z_c = p.h_c - p.r  # the platform's mass and the arm's at h_c above the floor (the frame is at the axles)
    tiny = 1e-7
    armature = "0" if drive is None else repr(drive.n**2 * drive.J_m)
    # MuJoCo's rolling friction bounds the moment against rolling by (its coefficient) x N: the
    # model's c_rr r N (condim 6 adds the torsional and rolling rows; the torsional stays 0)
    condim, friction = ("6", f"{p.mu!r} 0 {p.c_rr * p.r!r}") if p.c_rr > 0 else ("3", f"{p.mu!r} 0 0")
    # an inclined floor: the floor stays the plane z = 0 and gravity tilts, downhill against slope_dir
    gravity = " ".join(repr(float(v) + 0.0) for v in floor_gravity(p))
    wheels = []
    for side, end in WHEELS:
        x, y = wheel_position(p, side, end)
        name = f"wheel_{side}{end}"
        wheels.append(f"""
      <body name="{name}" pos="{x!r} {y!r} 0">
        <joint name="{name}" type="hinge" axis="0 1 0" damping="0" armature="{armature}"/>
        <inertial pos="0 0 0" mass="{p.m_w!r}" diaginertia="{p.I_wz!r} {p.I_w!r} {p.I_wz!r}"/>
        <geom name="{name}" type="sphere" size="{p.r!r}" contype="2" conaffinity="1" condim="{condim}"
              friction="{friction}" rgba="0.1 0.1 0.1 1"/>
      </body>""")
    acts = wheel_motors()
    arm_body = f"""
      <body name="arm" pos="{p.f_G!r} 0 {z_c!r}">
        <inertial pos="0 0 0" mass="{p.m_m!r}" diaginertia="{tiny!r} {tiny!r} {tiny!r}"/>
      </body>"""
    if arm is not None:
        arm_body, arm_acts = arm_mjcf(arm, p.f_G, p.r)
        acts = acts + "\n" + arm_acts
    return f"""<mujoco model="a4wd1_skid_steer">
  <option timestep="{timestep!r}" integrator="implicitfast" cone="elliptic" impratio="10" solver="Newton"
          iterations="50" tolerance="1e-10" gravity="{gravity}"/>
  <default><geom solref="{solref[0]!r} {solref[1]!r}"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="20 20 0.1" contype="1" conaffinity="2" condim="{condim}" friction="{friction}"/>
    <body name="chassis" pos="0 0 {p.r!r}">
      <freejoint name="chassis"/>
      <inertial pos="{p.d!r} 0 {z_c!r}" mass="{p.m_c!r}" diaginertia="{izz_c!r} {izz_c!r} {izz_c!r}"/>
      <geom name="chassis" type="box" size="{p.a!r} {0.6 * l!r} 0.02" contype="0" conaffinity="0" mass="0"
            rgba="0.8 0.3 0.1 0.6"/>
{arm_body}{''.join(wheels)}
    </body>
  </worldbody>
  <equality>
    <joint joint1="wheel_Rfront" joint2="wheel_Rrear" polycoef="0 1 0 0 0"/>
    <joint joint1="wheel_Lfront" joint2="wheel_Lrear" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>
{acts}
  </actuator>
</mujoco>
"""


@dataclass
class MujocoRobot:
    """The MuJoCo robot, stepped with side torques; its state in the skid-steer layout.

    >>> bot = MujocoRobot(SkidSteerParams.paper())
    >>> bot.reset([0, 0, 0.3])            # x_G, y_G, theta (at rest)
    >>> bot.step([0.1, 0.1], 0.001)       # hold the torques for 1 ms
    >>> bot.state()                       # [x_G, y_G, theta, phi_R, phi_L, dx_G, dy_G, dtheta, dphi_R, dphi_L]

    With ``arm`` (``ArmParams``), the mobile manipulator: the AL5A's links as bodies on four
    motor-driven hinges in place of the point mass at F (:func:`arm_mjcf`); its state in the
    whole-body layout (18: the joints after the platform's coordinates, their rates after the
    platform's rates), torques ``[tau_R, tau_L, tau_psi, tau_alpha, tau_beta, tau_gamma]``.

    With ``drive`` (``DriveParams``), the wheels are driven by DC gear motors: ``step`` takes volts
    ``[V_R, V_L]`` (then the arm's torques), and before every MuJoCo time step each wheel's motor
    gets half its side's torque from the generated ``drive`` law (compiled C) at that wheel's rate:
    the current limit, the back-EMF and the gear friction that opposes the motion (and so adds to
    the torque when the wheel drives the motor) act as in the model. :meth:`drive_state` gives the
    motors' currents and powers of the last time step.

    With ``servos`` (``ServoParams``) as well, the arm's joints are the servos': ``step`` takes
    ``[tau_R, tau_L, q_psi, q_alpha, q_beta, q_gamma]``, the side torques and the servos'
    commanded angles, and before every MuJoCo time step each hinge's motor gets the generated
    ``servo_torque`` (compiled C) at the joints' angles and rates then, so that the deadband and
    the torque-speed envelope act as in the model (MuJoCo's own position actuator is affine in
    the command, the angle and the rate, and bounds its force by a constant: it has neither).
    ``servo_torque()`` returns the torques of the last time step.

    With both, ``step`` takes ``[V_R, V_L, q_psi, q_alpha, q_beta, q_gamma]``: the sides' volts and
    the servos' commanded angles.
    """

    params: SkidSteerParams
    timestep: float = TIMESTEP
    arm: Any = None
    servos: Any = None
    drive: Any = None

    def __post_init__(self) -> None:
        skid_steer_params(self.params, "the MuJoCo robot")
        if self.arm is not None:
            if not isinstance(self.arm, ArmParams):
                raise InputError(f"arm = {type(self.arm).__name__} object: expected ArmParams or None")
            ManipulatorParams(self.params, self.arm)  # the whole robot's rules: the arm's masses are m_m
        ts = positive(self.timestep, "timestep")
        if not MIN_TIMESTEP <= ts <= MAX_TIMESTEP:
            raise InputError(f"timestep = {ts:g} s: MuJoCo's step must be in [{MIN_TIMESTEP:g}, {MAX_TIMESTEP:g}] s "
                             f"(at most half the contacts' time constant {SOLREF[0]:g} s; default {TIMESTEP:g} s)")
        self.timestep = ts
        self.drive = plant_drive(self.drive, "MujocoRobot")
        mj = _mujoco()
        self._mj = mj
        self.model = mj.MjModel.from_xml_string(mjcf(self.params, self.timestep, arm=self.arm, drive=self.drive))
        # an unstable step is reported (SimulationError), not silently restarted from the model's origin
        self.model.opt.disableflags |= int(mj.mjtDisableBit.mjDSBL_AUTORESET)
        self.data = mj.MjData(self.model)
        self._goal = 0.0
        self._unstable = ""  # the message, once MuJoCo found the simulation unstable
        self._wheel_geoms = [mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_GEOM, f"wheel_{s}{e}") for s, e in WHEELS]

        def address(name: str) -> tuple[int, int]:
            j = mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_JOINT, name)
            return int(self.model.jnt_qposadr[j]), int(self.model.jnt_dofadr[j])

        (self._qR, self._vR), (self._qL, self._vL) = address("wheel_Rfront"), address("wheel_Lfront")
        joints = ARM_JOINTS if self.arm is not None else ()
        self._qa = [address(j)[0] for j in joints]
        self._va = [address(j)[1] for j in joints]
        self._arm_act = [mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_ACTUATOR, j) for j in joints]
        self._wheel_v = [address(f"wheel_{s_}{e}")[1] for s_, e in WHEELS]
        if self.drive is not None:
            # each wheel's motor: the law at [R, L] of the front wheels, then of the rear wheels
            self._motors = WheelMotors(self.drive, self._wheel_v)
        self.servos = plant_servos(self.servos, self.arm is not None, "MujocoRobot")
        if self.servos is not None:
            # the law's buffers, checked once: each time step reads the joints into them and calls the C
            self._law = native_function("servo_torque", "al5a")
            self._q_cmd, self._q_s, self._dq_s = np.zeros(4), np.zeros(4), np.zeros(4)
            self._ps, self._tau_s = self.servos.as_vector(), np.zeros(4)
            self._law_at = self._law.addresses([self._q_cmd, self._q_s, self._dq_s, self._ps], [self._tau_s])

    def reset(self, pose=(0.0, 0.0, 0.0), q_a=None) -> None:
        """Put G at (x, y) with heading theta, at rest, the wheels on the floor (settled for 0.2 s);
        with an arm, its joints at ``q_a`` (held while the contacts settle)."""
        x, y, th = plant_pose(pose, "MujocoRobot.reset")
        mj = self._mj
        if q_a is not None and not self._qa:
            raise InputError("MujocoRobot.reset: q_a given, but this MuJoCo robot has no arm")
        qa = np.zeros(len(self._qa)) if q_a is None else real_vector(q_a, "MujocoRobot.reset: q_a", len(self._qa),
                                                                         ARM_JOINTS)
        if np.abs(qa).max(initial=0.0) > 2 * math.pi:
            raise InputError(f"MujocoRobot.reset: q_a = {qa.tolist()}: each joint angle must be within +-2 pi rad")
        mj.mj_resetData(self.model, self.data)
        self._unstable = ""
        self.data.qpos[0:3] = [x, y, self.params.r]
        self.data.qpos[3:7] = [math.cos(th / 2), 0.0, 0.0, math.sin(th / 2)]
        self.data.ctrl[:] = 0.0
        n = int(round(SETTLE / self.timestep))  # let the contacts settle under gravity

        def settle() -> None:
            for _ in range(n):
                self.data.qpos[self._qa] = qa
                self.data.qvel[self._va] = 0.0
                mj.mj_step(self.model, self.data)

        self._guarded(settle, " while its wheels settle on the floor (reset)")
        z = float(self.data.qpos[2])
        mj.mj_resetData(self.model, self.data)
        self.data.qpos[0:3] = [x, y, z]
        self.data.qpos[3:7] = [math.cos(th / 2), 0.0, 0.0, math.sin(th / 2)]
        self.data.qpos[7:] = 0.0  # the hinges
        self.data.qpos[self._qa] = qa
        mj.mj_forward(self.model, self.data)
        self._goal = float(self.data.time)
        if self.drive is not None:
            self._motors.volts[:] = 0.0

    def _guarded(self, steps, when: str) -> None:
        """Run ``steps`` (MuJoCo steps) with MuJoCo's warnings caught: a warning that the
        simulation is unstable (positions, velocities or accelerations not finite or huge; MuJoCo
        says it once), a :class:`SimulationError` naming the time, and so is every later step."""
        if self._unstable:
            raise SimulationError(self._unstable)
        mj = self._mj
        said: list[str] = []
        previous = mj.get_mju_user_warning()
        mj.set_mju_user_warning(said.append)
        try:
            steps()
        finally:
            mj.set_mju_user_warning(previous)
        if said:
            bad = [w for w in (mj.mjtWarning.mjWARN_BADQPOS, mj.mjtWarning.mjWARN_BADQVEL,
                               mj.mjtWarning.mjWARN_BADQACC, mj.mjtWarning.mjWARN_BADCTRL)
                   if self.data.warning[int(w)].number > 0]
            if bad or not np.all(np.isfinite(self.data.qpos)):
                self._unstable = (f"the MuJoCo robot became unstable{when} by t = {self.data.time:.6g} s "
                                  f"(MuJoCo: {' '.join(said[0].split())}): the robot's parameters or the time step "
                                  f"{self.timestep:g} s are beyond what MuJoCo integrates")
                raise SimulationError(self._unstable)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def state(self) -> np.ndarray:
        """[x_G, y_G, theta, phi_R, phi_L, dx_G, dy_G, dtheta, dphi_R, dphi_L] (world frame, yaw from
        the quaternion); with an arm, the joints after phi_L and their rates after dphi_L."""
        qp, qv = self.data.qpos, self.data.qvel
        w, qx, qy, qz = qp[3:7]
        th = math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        # free joint: linear velocity in the world frame, angular in the body frame
        R = np.empty(9)
        self._mj.mju_quat2Mat(R, qp[3:7])
        omega_world = R.reshape(3, 3) @ qv[3:6]
        return np.array([qp[0], qp[1], th, qp[self._qR], qp[self._qL], *qp[self._qa],
                         qv[0], qv[1], omega_world[2], qv[self._vR], qv[self._vL], *qv[self._va]])

    def step(self, tau, duration: float) -> None:
        """Hold the side torques ``tau = [tau_R, tau_L]`` [N m] for ``duration`` [s] (each wheel gets
        half); with an arm, the servos' torques follow in ``tau`` (with ``servos``: the servos' commanded
        angles [rad], held over the step, the torques from their law). With a drive train, ``tau`` is
        the volts ``[V_R, V_L]`` (each side's two motors get its volts, clamped to +-V_bat), then the
        arm's torques or the servos' angles. ``duration``: at least one time step; the robot's clock
        follows the requested times (whole time steps, the rounding not accumulating)."""
        who = "MujocoRobot.step"
        duration = engine_step(duration, self.timestep, who, "MuJoCo")
        servo = self.servos is not None
        angles = 4 if servo else 0
        size = 2 + len(self._arm_act)
        if self.drive is None:
            tau = plant_torques(tau, size, self.time, "the MuJoCo robot", angles=angles)
            tR, tL = tau[0], tau[1]
            self.data.ctrl[:4] = [tR / 2, tR / 2, tL / 2, tL / 2]
        else:
            tau = plant_volts(tau, size, self.time, who, angles=angles)
            self._motors.volts[:] = tau[:2]
        if servo:
            self._q_cmd[:] = tau[2:]
        else:
            self.data.ctrl[self._arm_act] = tau[2:]
        self._goal += duration
        n = max(1, int(round((self._goal - self.data.time) / self.timestep)))
        mj, model, data = self._mj, self.model, self.data

        laws = []
        if servo:
            qa, va, act, qs, dqs, ts = self._qa, self._va, self._arm_act, self._q_s, self._dq_s, self._tau_s
            call, (ins, outs) = self._law.call_at, self._law_at

            def servo_law() -> None:
                np.take(data.qpos, qa, out=qs)
                np.take(data.qvel, va, out=dqs)
                call(ins, outs)
                data.ctrl[act] = ts
            laws.append(servo_law)
        if self.drive is not None:
            motors, ctrl = self._motors, data.ctrl

            def drive_law() -> None:
                motors.run(data.qvel)
                ctrl[:4] = motors.torques()  # [RF, RR, LF, LR], each wheel at its own rate
            laws.append(drive_law)

        def steps() -> None:
            for _ in range(n):
                for law in laws:
                    law()
                mj.mj_step(model, data)

        self._guarded(steps, "")

    def servo_torque(self) -> np.ndarray:
        """The servos' torques [N m] of the last MuJoCo time step (with ``servos``)."""
        if self.servos is None:
            raise InputError("this MuJoCo robot has no servos: MujocoRobot(params, arm=..., servos=ServoParams.al5a())")
        return self._tau_s.copy()

    def drive_state(self) -> dict[str, np.ndarray]:
        """The motors of the last MuJoCo time step, [R, L]: ``V`` (the volts held, clamped to
        +-V_bat), ``current`` (each side's motors' mean current [A]), ``tau`` (each side's torque at
        its wheels [N m]) and ``P_elec``, ``P_mech``, ``P_copper``, ``P_gear`` (each side's powers [W]),
        the law's figures at each wheel's own rate (its motor's), the side's two motors together."""
        self._drive_needed()
        return self._motors.state()

    def currents(self) -> np.ndarray:
        """Each side's motor current now [A, R then L] (``drive_state()["current"]``)."""
        return self.drive_state()["current"]

    def _drive_needed(self) -> DriveParams:
        if self.drive is None:
            raise InputError("this MuJoCo robot has no drive train: MujocoRobot(params, drive=DriveParams.a4wd1())")
        return self.drive

    def wheel_loads(self) -> np.ndarray:
        """Each wheel's normal force from the floor now [N], as [RF, RR, LF, LR]: MuJoCo's own contact
        forces (``mj_contactForce``, the normal row of each wheel's contacts)."""
        mj, model, data = self._mj, self.model, self.data
        mj.mj_forward(model, data)
        out, f6 = np.zeros(4), np.zeros(6)
        for k in range(data.ncon):
            c = data.contact[k]
            for j, gid in enumerate(self._wheel_geoms):
                if gid in (c.geom1, c.geom2):
                    mj.mj_contactForce(model, data, k, f6)
                    out[j] += f6[0]
        return out

    def tool_position(self) -> np.ndarray:
        """The arm's tool point in the world as MuJoCo places it (independent of the generated kinematics)."""
        if self.arm is None:
            raise InputError("this MuJoCo robot has no arm: MujocoRobot(params, arm=ArmParams.preset())")
        sid = self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_SITE, "tool")
        return self.data.site_xpos[sid].copy()


#: the models with a drive train (``forward_dynamics_volts``)
VOLTS_MODELS = ("skid_steer", "mobile_manipulator")


@lru_cache(maxsize=4)
def _volts_jacobian(model: str) -> ca.Function:
    """d xdot / d x of ``forward_dynamics_volts`` at rest, as a function of (u, p, pd) (built once per model)."""
    f = load("casadi", model=model)["forward_dynamics_volts"]
    x = ca.MX.sym("x", f.size1_in(0))
    u, p, pd = ca.MX.sym("u", f.size1_in(1)), ca.MX.sym("p", f.size1_in(2)), ca.MX.sym("pd", f.size1_in(3))
    J = ca.jacobian(f(x, u, p, pd), x)
    return ca.Function("J", [u, p, pd], [ca.substitute(J, x, ca.DM.zeros(f.size1_in(0)))])


def volts_rate(params: Params | ManipulatorParams, drive: DriveParams) -> float:
    """|lambda|_max [1/s] of the model in volts at rest, at 0 V and at +-V_bat on both sides: the
    friction's mode slowed by the rotors' inertia, and the gear friction's sign, steepest at rest
    (its slope (1 - eta) n k_t |I| / omega_g grows with the current)."""
    J = _volts_jacobian(params.MODEL)
    p, pd = params.as_vector(), drive.as_vector()
    n_u = J.size1_in(0)
    worst = 0.0
    for v in (0.0, drive.V_bat, -drive.V_bat):
        u = np.zeros(n_u)
        u[:2] = v
        worst = max(worst, float(np.abs(np.linalg.eigvals(np.asarray(J(u, p, pd)))).max()))
    return worst


class ModelRobot:
    """One of the project's models behind the same interface as :class:`MujocoRobot` (``reset``,
    ``state``, ``step``): classical RK4 on the generated ``forward_dynamics`` with the torques
    held over each ``step``, in substeps of at most ``substep`` [s].

    ``params`` picks the model (``SkidSteerParams``, ``RigidBodyParams``, ``Params``, or
    ``ManipulatorParams``: the whole body's 18 states and 6 torques, started by ``set_state``). The
    state is always given in the skid-steer layout; for the constrained models theta =
    c (phi_R - phi_L) and the pose rates follow from the wheel rates (eq. 12).

    ``substep``: by default :data:`SUBSTEP`, or a smaller round step where the model's friction
    needs it (``engine.stable_step``); a given one beyond RK4's stability limit on the friction's
    fastest mode is refused (``engine.check_rk4_step``).

    With ``drive`` (``DriveParams``; the skid-steer and whole-body models), ``step`` takes volts
    ``[V_R, V_L]`` (then the servos' torques, or with ``servos`` their angles) and integrates the generated
    ``forward_dynamics_volts`` (the motors' law, the rotors' inertia on the wheels) the same way;
    the substep also keeps RK4 stable on the drive's fastest mode (:func:`volts_rate`), and
    :meth:`drive_state` gives the motors' currents and powers.

    ``servos`` (``ServoParams``, with ``ManipulatorParams`` only): the arm's joints are driven by
    their servos, ``step`` takes ``[tau_R, tau_L, q_psi, q_alpha, q_beta, q_gamma]`` (the side
    torques and the servos' commanded angles) and the generated ``servo_torque`` is part of the
    integrated right-hand side (every RK4 stage evaluates it at that stage's joint angles and
    rates). The servos' stiffest mode is far slower than the friction's that sets the substep
    (the preset's: about 1e2 rad/s against the friction's 1e4), so the substep is the same.
    """

    def __init__(self, params, substep: float | None = None, backend: str = "casadi", drive: Any = None,
                 servos: Any = None):
        if not isinstance(params, (Params, ManipulatorParams)):
            raise InputError(f"params = {type(params).__name__} object: expected a Params object "
                             "(SkidSteerParams, RigidBodyParams, Params or ManipulatorParams)")
        drive = plant_drive(drive, "ModelRobot")
        if drive is not None and params.MODEL not in VOLTS_MODELS:
            raise InputError(f"ModelRobot: the {params.MODEL} model has no drive train: a drive needs SkidSteerParams "
                             "or ManipulatorParams")
        servos = plant_servos(servos, isinstance(params, ManipulatorParams), "ModelRobot")
        lam = fastest_rate(params) if drive is None else max(fastest_rate(params), volts_rate(params, drive))
        default = stable_step(SUBSTEP, lam)
        if substep is None:
            substep = default
        else:
            substep = positive(substep, "substep")
            check_rk4_step(substep, lam, f"the {params.MODEL} model", default, fix="use a smaller substep",
                           name="substep")
        self.params, self.substep, self.drive, self.servos = params, substep, drive, servos
        F = load(backend, model=params.MODEL)
        n = params.n_state
        p = ca.DM(params.as_vector())
        if drive is None:
            fd = F["forward_dynamics"]

            def f(xx, uu):
                return fd(xx, uu, p)
        else:
            fv, pd = F["forward_dynamics_volts"], ca.DM(drive.as_vector())
            fd = fv

            def f(xx, uu):
                return fv(xx, uu, p, pd)
        self._n_tau = fd.size1_in(1)
        if servos is not None:
            law = load(backend, model="al5a")["servo_torque"]
            ps = ca.DM(servos.as_vector())

            def rhs(xx: ca.MX, uu: ca.MX) -> ca.MX:  # the servos' torques at this stage's joints
                return f(xx, ca.vertcat(uu[:2], law(uu[2:], xx[5:9], xx[14:18], ps)))

            x, tau = ca.MX.sym("x", n), ca.MX.sym("tau", self._n_tau)
            self._law = ca.Function("servo", [x, tau], [law(tau[2:], x[5:9], x[14:18], ps)])
        else:
            rhs = f
        self._rk4 = rk4_function("rk4", rhs, n, self._n_tau)
        self._body = None if not params.CONSTRAINED else F["body_kinematics"]
        self._hold: dict[int, ca.Function] = {}
        self.x = np.zeros(n)
        self._t = 0.0
        self._volts = np.zeros(2)
        nq = n // 2
        self._rates = [nq + 3, nq + 4]  # dphi_R, dphi_L in the skid-steer and whole-body layouts

    def reset(self, pose=(0.0, 0.0, 0.0)) -> None:
        x, y, th = plant_pose(pose, "ModelRobot.reset")
        self.x = np.zeros(self.params.n_state)
        if isinstance(self.params, Params) and self.params.CONSTRAINED:
            half = th / (2 * self.params.c)
            self.x[0:4] = [x, y, half, -half]
        else:
            self.x[0:3] = [x, y, th]
        self._t = 0.0
        self._volts = np.zeros(2)

    def set_state(self, x) -> None:
        """Start from the state ``x`` (the model's own layout), at t = 0."""
        self.x, self._t = plant_state(x, self.x.size, "ModelRobot.set_state"), 0.0

    @property
    def time(self) -> float:
        return self._t

    def state(self) -> np.ndarray:
        if not (isinstance(self.params, Params) and self.params.CONSTRAINED) or self._body is None:
            return self.x.copy()
        q, dl = self.x[:4], self.x[4:]
        G_dot = np.asarray(self._body(q, dl, self.params.as_vector())).reshape(-1)
        th = self.params.c * (q[2] - q[3])
        return np.array([q[0], q[1], th, q[2], q[3], G_dot[0], G_dot[1], G_dot[2], dl[0], dl[1]])

    def step(self, tau, duration: float) -> None:
        """Hold ``tau`` (the model's torques: [tau_R, tau_L], the servos' after them on the whole
        body; with ``servos``, the servos' commanded angles after the side torques; with a drive
        train the volts [V_R, V_L] in the side torques' place) for ``duration`` [s], in RK4 substeps
        of at most ``substep``."""
        duration = plant_step(duration, "ModelRobot.step")
        angles = 4 if self.servos is not None else 0
        if self.drive is None:
            tau = plant_torques(tau, self._n_tau, self._t, f"the {self.params.MODEL} model", angles=angles)
        else:
            tau = plant_volts(tau, self._n_tau, self._t, "ModelRobot.step", angles=angles)
        self.x = hold_rk4(self._rk4, self._hold, self.x, tau, self._t, duration, self.substep, "ModelRobot.step",
                          f"the {self.params.MODEL} model")
        self._t += duration
        self._u = tau
        if self.drive is not None:
            self._volts = tau[:2].copy()

    def drive_state(self) -> dict[str, np.ndarray]:
        """The motors at the present state with the volts last held: ``V`` [R, L], each motor's
        ``current`` [A], each side's ``tau`` [N m], ``P_elec``, ``P_mech``, ``P_copper``, ``P_gear``
        [W] (the drive's law, :meth:`DriveParams.power`, the generated ``drive``'s)."""
        if self.drive is None:
            raise InputError("this model robot has no drive train: ModelRobot(params, drive=DriveParams.a4wd1())")
        return drive_record(self.drive, self._volts, self.x[self._rates])

    def currents(self) -> np.ndarray:
        """Each motor's current now [A, R then L] (``drive_state()["current"]``)."""
        return self.drive_state()["current"]

    def servo_torque(self) -> np.ndarray:
        """The servos' torques [N m] at the present state and the last step's commands (with ``servos``)."""
        if self.servos is None:
            raise InputError("this model has no servos: ModelRobot(ManipulatorParams, servos=ServoParams.al5a())")
        u = getattr(self, "_u", np.concatenate([np.zeros(2), self.x[5:9]]))
        return np.asarray(self._law(self.x, u)).reshape(-1)
