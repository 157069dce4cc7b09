"""The same robot in Drake: a second, independent physics engine beside MuJoCo.

Drake's ``MultibodyPlant`` is built in code from the project's parameter objects, the same
description :mod:`a4wd1_codegen.mujoco_plant` writes as MJCF, and nothing of the project's
derivation:

* ``chassis``: a free body whose frame sits at G at axle height; the platform's mass m_c at
  (d, 0, h_c - r) with yaw inertia I_c - m_c d^2 about its own centre (pitch and roll the same);
* the arm as a point mass m_m at F, h_c above the floor, welded to the chassis;
* four wheels at (+-a, +-L/2, 0) on revolute joints about the body's y axis (positive = forward),
  mass m_w, spin inertia I_w, yaw and roll inertia I_wz, each touching the floor as a sphere of
  radius r: one contact point below the axle;
* the two wheels of a side tied by a coupler constraint (ratio 1), each driven by half of the
  side's torque through its own joint actuator;
* the floor the half space z <= 0 (the wheels do not collide with each other), gravity tilted
  against ``slope_dir`` by ``slope`` on an inclined floor (as the MuJoCo robot's).

The contact is Drake's own: a discrete plant (time step :data:`TIMESTEP`), point contact with
Drake's default compliance (its penetration allowance, 1 mm) and Hunt-Crossley dissipation,
Coulomb friction mu (static and dynamic the same, as in the model), in the "lagged" convex
approximation (:data:`CONTACT_APPROXIMATION`) solved by SAP, Drake's convex solver. MuJoCo's
contact is a soft constraint solved by its own Newton method; the two share nothing but the
parameters, which is why their agreement means something.

Drake has no rolling friction: a floor with ``c_rr > 0`` is refused rather than run without it.
The arm's links and the servos are the MuJoCo robot's alone. With ``drive=DriveParams``, the
wheels are driven by the same generated ``drive`` law (the motors' current limit, back-EMF and
gear friction at each wheel's own rate, set before every Drake time step), and the rotors'
inertia n^2 J_m sits on each wheel's actuator.

``DrakeRobot`` has the ``reset/state/step`` interface of the other plants, so every experiment
of ``a4wd1 validate`` and the studies runs on it unchanged. Drake is an optional dependency
(``pip install 'a4wd1-codegen[drake]'``); this module imports it only when a robot is built.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from .checks import positive
from .errors import InputError, SimulationError
from .mujoco_plant import (
    SETTLE,
    WHEELS,
    WheelMotors,
    engine_step,
    floor_gravity,
    plant_drive,
    plant_pose,
    plant_torques,
    plant_volts,
    wheel_position,
)
from .params import SkidSteerParams, skid_steer_params

#: Drake's time step [s]: its discrete (SAP) contact solver's, the same every time step
TIMESTEP = 1e-3
#: Drake's discrete contact approximation: "lagged", the normal forces of each step's friction
#: taken from the step before (solved by SAP, which also keeps the coupler constraints). SAP's own
#: approximation, "sap", lifts a sliding wheel: under 12 V from rest, the wheels spinning, the
#: front wheels' loads drop to 0 for tens of milliseconds between 150 N spikes
CONTACT_APPROXIMATION = "lagged"
#: the range of time steps the Drake robot accepts [s]
MIN_TIMESTEP, MAX_TIMESTEP = 1e-5, 2e-3


class _NoDeformableNote(logging.Filter):
    """Drops Drake's note that a rigid half space takes no deformable contact (this robot has none)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith("Rigid (non-deformable) half spaces")


def _drake() -> Any:
    try:
        import pydrake.all as drake  # optional: only the Drake robot needs it
    except ImportError as exc:  # pragma: no cover - exercised where Drake is absent
        raise InputError("the Drake robot needs Drake: pip install 'a4wd1-codegen[drake]' "
                         "(or pip install drake)") from exc
    log = logging.getLogger("drake")
    if not any(isinstance(f, _NoDeformableNote) for f in log.filters):
        log.addFilter(_NoDeformableNote())
    return drake


@dataclass
class DrakeRobot:
    """The Drake robot, stepped with side torques; its state in the skid-steer layout.

    >>> bot = DrakeRobot(SkidSteerParams.paper())
    >>> bot.reset([0, 0, 0.3])            # x_G, y_G, theta (at rest)
    >>> bot.step([0.1, 0.1], 0.01)        # hold the torques for 10 ms
    >>> bot.state()                       # [x_G, y_G, theta, phi_R, phi_L, dx_G, dy_G, dtheta, dphi_R, dphi_L]

    With ``drive`` (``DriveParams``), ``step`` takes volts ``[V_R, V_L]``, and before every Drake
    time step each wheel's actuator gets half its side's torque from the generated ``drive`` law
    (compiled C) at that wheel's rate; :meth:`drive_state` gives the last time step's motors.
    """

    params: SkidSteerParams
    timestep: float = TIMESTEP
    drive: Any = None

    def __post_init__(self) -> None:
        p = skid_steer_params(self.params, "the Drake robot")
        if p.c_rr != 0:
            raise InputError(f"c_rr = {p.c_rr:g}: Drake has no rolling friction, so the Drake robot needs c_rr = 0 "
                             "(the MuJoCo robot has it)")
        ts = positive(self.timestep, "timestep")
        if not MIN_TIMESTEP <= ts <= MAX_TIMESTEP:
            raise InputError(f"timestep = {ts:g} s: the Drake robot's step must be in [{MIN_TIMESTEP:g}, "
                             f"{MAX_TIMESTEP:g}] s (default {TIMESTEP:g} s)")
        self.timestep = ts
        self.drive = plant_drive(self.drive, "DrakeRobot")
        dk = _drake()
        self._build(dk)
        self._goal = 0.0
        self._motors = None if self.drive is None else WheelMotors(self.drive, self._wheel_v)

    def _build(self, dk: Any) -> None:
        p = self.params
        builder = dk.DiagramBuilder()
        config = dk.MultibodyPlantConfig(time_step=self.timestep, discrete_contact_approximation=CONTACT_APPROXIMATION,
                                         contact_model="point", use_sampled_output_ports=False)
        plant, scene_graph = dk.AddMultibodyPlant(config, builder)
        z_c = p.h_c - p.r  # the platform's mass and the arm's at h_c above the floor (the frame is at the axles)
        izz_c = p.I_c - p.m_c * p.d**2
        inertia = dk.SpatialInertia.MakeFromCentralInertia
        chassis = plant.AddRigidBody("chassis", inertia(p.m_c, [p.d, 0.0, z_c], dk.RotationalInertia(izz_c, izz_c, izz_c)))
        tiny = 1e-7
        if p.m_m > 0:  # a robot without an arm (m_m = 0) has no arm body: Drake refuses a massless one
            arm = plant.AddRigidBody("arm", inertia(p.m_m, [0.0, 0.0, 0.0], dk.RotationalInertia(tiny, tiny, tiny)))
            plant.WeldFrames(chassis.body_frame(), arm.body_frame(), dk.RigidTransform([p.f_G, 0.0, z_c]))
        surface = dk.ProximityProperties()
        dk.AddContactMaterial(friction=dk.CoulombFriction(p.mu, p.mu), properties=surface)
        joints = {}
        for side, end in WHEELS:
            name = f"wheel_{side}{end}"
            axle = plant.AddFrame(dk.FixedOffsetFrame(f"axle_{side}{end}", chassis.body_frame(),
                                                      dk.RigidTransform([*wheel_position(p, side, end), 0.0])))
            wheel = plant.AddRigidBody(name, inertia(p.m_w, [0.0, 0.0, 0.0], dk.RotationalInertia(p.I_wz, p.I_w, p.I_wz)))
            joint = plant.AddJoint(dk.RevoluteJoint(name, axle, wheel.body_frame(), [0.0, 1.0, 0.0], 0.0))
            actuator = plant.AddJointActuator(name, joint)
            if self.drive is not None:  # the rotor's inertia, seen at the wheel through the gear
                actuator.set_default_rotor_inertia(self.drive.n**2 * self.drive.J_m)
                actuator.set_default_gear_ratio(1.0)
            plant.RegisterCollisionGeometry(wheel, dk.RigidTransform(), dk.Sphere(p.r), name, surface)
            joints[side + end] = joint
        plant.RegisterCollisionGeometry(plant.world_body(), dk.HalfSpace.MakePose([0.0, 0.0, 1.0], [0.0, 0.0, 0.0]),
                                        dk.HalfSpace(), "floor", surface)
        wheels = plant.CollectRegisteredGeometries([plant.GetBodyByName(f"wheel_{s}{e}") for s, e in WHEELS])
        scene_graph.collision_filter_manager().Apply(dk.CollisionFilterDeclaration().ExcludeWithin(wheels))
        for side in "RL":
            plant.AddCouplerConstraint(joints[side + "front"], joints[side + "rear"], 1.0)
        plant.mutable_gravity_field().set_gravity_vector(floor_gravity(p))
        # on its wheels before any reset (the older name where this Drake is older)
        set_default = getattr(plant, "SetDefaultFloatingBaseBodyPose", None) or plant.SetDefaultFreeBodyPose
        set_default(chassis, dk.RigidTransform([0.0, 0.0, p.r]))
        plant.Finalize()
        builder.ExportInput(plant.get_actuation_input_port(), "tau")
        self._diagram = builder.Build()
        self._plant, self._chassis = plant, chassis
        self._joints = [joints["Rfront"], joints["Lfront"]]
        # the actuators' order in the plant's actuation vector, as [RF, RR, LF, LR]
        order = [plant.get_joint_actuator(i).name() for i in plant.GetJointActuatorIndices()]
        self._act = np.array([order.index(f"wheel_{s}{e}") for s, e in WHEELS])
        self._wheel_v = np.array([joints[s + e].velocity_start() for s, e in WHEELS])
        # each wheel's body, by its index, to its place in [RF, RR, LF, LR] (the contacts name bodies)
        self._wheel_of = {plant.GetBodyByName(f"wheel_{s}{e}").index(): k for k, (s, e) in enumerate(WHEELS)}
        self._sim = dk.Simulator(self._diagram)
        self._ctx = self._sim.get_mutable_context()
        self._default = self._diagram.CreateDefaultContext()
        self._pc = plant.GetMyMutableContextFromRoot(self._ctx)
        self._u = self._diagram.get_input_port(0)
        self._tau = np.zeros(4)
        self._rpy, self._pose = dk.RollPitchYaw, dk.RigidTransform
        self._u.FixValue(self._ctx, self._tau)

    @property
    def time(self) -> float:
        return float(self._ctx.get_time())

    def _place(self, x: float, y: float, th: float, z: float) -> None:
        self._ctx.SetTimeStateAndParametersFrom(self._default)
        self._plant.SetFreeBodyPose(self._pc, self._chassis, self._pose(self._rpy(0.0, 0.0, th), [x, y, z]))
        self._tau[:] = 0.0
        self._u.FixValue(self._ctx, self._tau)
        self._sim.Initialize()

    def reset(self, pose=(0.0, 0.0, 0.0)) -> None:
        """Put G at (x, y) with heading theta, at rest, the wheels on the floor (settled for
        :data:`SETTLE` s, then the clock and the motion started again from that height)."""
        x, y, th = plant_pose(pose, "DrakeRobot.reset")
        self._place(x, y, th, self.params.r)
        self._advance(SETTLE, " while its wheels settle on the floor (reset)")
        z = float(self._plant.EvalBodyPoseInWorld(self._pc, self._chassis).translation()[2])
        self._place(x, y, th, z)
        self._goal = 0.0
        if self._motors is not None:
            self._motors.volts[:] = 0.0

    def _advance(self, t: float, when: str = "") -> None:
        try:
            self._sim.AdvanceTo(t)
        except RuntimeError as exc:  # SAP did not converge: the physics, not the caller's input
            raise SimulationError(f"the Drake robot failed{when} by t = {self.time:.6g} s (Drake: {exc}): the robot's "
                                  f"parameters or the time step {self.timestep:g} s are beyond what Drake integrates") from None
        if not np.all(np.isfinite(self._plant.GetPositionsAndVelocities(self._pc))):
            raise SimulationError(f"the Drake robot diverged{when} by t = {self.time:.6g} s (its state is no longer finite)")

    def state(self) -> np.ndarray:
        """[x_G, y_G, theta, phi_R, phi_L, dx_G, dy_G, dtheta, dphi_R, dphi_L] (world frame, yaw from
        the chassis' orientation)."""
        plant, pc = self._plant, self._pc
        X = plant.EvalBodyPoseInWorld(pc, self._chassis)
        V = plant.EvalBodySpatialVelocityInWorld(pc, self._chassis)
        th = self._rpy(X.rotation()).yaw_angle()
        (jR, jL), pos, vel = self._joints, X.translation(), V.translational()
        return np.array([pos[0], pos[1], th, jR.get_angle(pc), jL.get_angle(pc),
                         vel[0], vel[1], V.rotational()[2], jR.get_angular_rate(pc), jL.get_angular_rate(pc)])

    def step(self, tau, duration: float) -> None:
        """Hold the side torques ``tau = [tau_R, tau_L]`` [N m] for ``duration`` [s] (each wheel gets
        half); with a drive train, ``tau`` is the volts ``[V_R, V_L]`` (clamped to +-V_bat).
        ``duration``: at least one time step; the robot's clock follows the requested times (whole
        time steps, the rounding not accumulating)."""
        who = "DrakeRobot.step"
        duration = engine_step(duration, self.timestep, who, "Drake")
        h = self.timestep
        if self.drive is None:
            u = plant_torques(tau, 2, self.time, "the Drake robot")
        else:
            u = plant_volts(tau, 2, self.time, who)
        self._goal += duration
        k0 = int(round(self.time / h))
        n = max(1, int(round(self._goal / h)) - k0)
        t_end = (k0 + n) * h
        if self.drive is None:
            self._tau[self._act] = [u[0] / 2, u[0] / 2, u[1] / 2, u[1] / 2]
            self._u.FixValue(self._ctx, self._tau)
            self._advance(t_end)
            return
        motors = self._motors
        assert motors is not None
        motors.volts[:] = u
        for k in range(1, n + 1):
            motors.run(self._plant.GetVelocities(self._pc))
            self._tau[self._act] = motors.torques()  # [RF, RR, LF, LR], each wheel at its own rate
            self._u.FixValue(self._ctx, self._tau)
            self._advance((k0 + k) * h)

    def drive_state(self) -> dict[str, np.ndarray]:
        """The motors of the last Drake time step, [R, L]: as :meth:`MujocoRobot.drive_state
        <a4wd1_codegen.mujoco_plant.MujocoRobot.drive_state>`."""
        if self._motors is None:
            raise InputError("this Drake robot has no drive train: DrakeRobot(params, drive=DriveParams.a4wd1())")
        return self._motors.state()

    def currents(self) -> np.ndarray:
        """Each side's motor current now [A, R then L] (``drive_state()["current"]``)."""
        return self.drive_state()["current"]

    def wheel_loads(self) -> np.ndarray:
        """Each wheel's normal force from the floor now [N], as [RF, RR, LF, LR]: Drake's own
        contact forces along the floor's normal, at the present state (the plant's output ports
        are computed, not sampled at the last step)."""
        results = self._plant.get_contact_results_output_port().Eval(self._pc)
        out = np.zeros(4)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            for body, sign in ((info.bodyA_index(), -1.0), (info.bodyB_index(), 1.0)):
                k = self._wheel_of.get(body)
                if k is not None:  # the force on body B; the floor's normal is z
                    out[k] += sign * float(info.contact_force()[2])
        return out

