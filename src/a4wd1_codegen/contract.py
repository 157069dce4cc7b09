"""The parameter contract: every model's parameter vector, in order, with units and meanings.

This module is the one place where the names, their order and their SI units are written down.
The runtime's parameter classes (:mod:`a4wd1_codegen.params`, :mod:`a4wd1_codegen.arm`,
:mod:`a4wd1_codegen.manipulator`) and the derivation's symbols (``derive/core/symbols.py``) are both
built from it, so a generated function's ``p`` and the runtime's ``as_vector()`` cannot drift.

It imports nothing but the standard library: the derivation reads it at build time without the
runtime's numerics.

Each entry's ``rule`` is the sign every value must obey (``"> 0"``, ``">= 0"`` or ``""`` for any
real number); rules that tie parameters together (``I_c >= m_c d^2``, ``f_G != 0``) belong to
the classes.
"""

from __future__ import annotations

from dataclasses import dataclass

#: standard gravity [m/s^2]: the skid-steer model's normal loads, the arm's gravity torques
G = 9.80665
#: the friction coefficient of the presets [-]: rubber on a sealed concrete or wooden floor. It is
#: the skid-steer controller's estimate on every floor, and the default plant's floor.
MU_ESTIMATE = 0.6

#: every nonzero parameter's magnitude must lie in this range (SI): far outside it the models'
#: arithmetic (squares, products of masses and lengths) overflows or loses all precision
MIN_MAGNITUDE, MAX_MAGNITUDE = 1e-9, 1e6


@dataclass(frozen=True)
class Quantity:
    """One entry of a parameter vector: its name, SI unit, sign rule and a one-line meaning."""

    name: str
    unit: str
    rule: str
    meaning: str


Q = Quantity

# --- the platform models ------------------------------------------------------------------------
#: the paper's lumped model (eq. 39): the nine contract parameters
PAPER: tuple[Quantity, ...] = (
    Q("r", "m", "> 0", "wheel radius"),
    Q("L", "m", "> 0", "distance between the left and right wheels (l = L/2)"),
    Q("f_G", "m", "", "distance from G ahead to the front point F, the arm base and controlled output"),
    Q("d", "m", "", "offset of the platform's mass centre ahead of G (negative: behind G)"),
    Q("m_c", "kg", "> 0", "platform mass without wheels and motor rotors"),
    Q("m_w", "kg", "> 0", "mass of each wheel plus its motor rotor"),
    Q("m_m", "kg", ">= 0", "manipulator mass, lumped at F"),
    Q("I_c", "kg*m^2", "> 0", "platform yaw inertia about G"),
    Q("I_w", "kg*m^2", "> 0", "spin inertia of each wheel plus rotor about its axle"),
)
#: the rigid-body model: the paper's nine, then the wheelbase and the wheels' yaw inertia
RIGID_BODY: tuple[Quantity, ...] = PAPER + (
    Q("a", "m", "> 0", "half wheelbase: the wheels sit at (+-a, +-L/2) from G"),
    Q("I_wz", "kg*m^2", "> 0", "yaw inertia of each wheel about its vertical diameter"),
)
#: the skid-steer model: the rigid-body model's eleven, then the wheel-floor friction, the
#: height that sets the load transfer, the rolling resistance and the floor's slope
SKID_STEER: tuple[Quantity, ...] = RIGID_BODY + (
    Q("mu", "1", "> 0", "Coulomb friction coefficient, wheel on floor"),
    Q("v_s", "m/s", "> 0", "slip-speed scale of the regularized Coulomb law"),
    Q("h_c", "m", ">= 0", "height above the floor of the platform's and the arm's mass (the wheels' centres are at r)"),
    Q("c_rr", "1", ">= 0", "rolling-resistance coefficient: each wheel's rolling is resisted by a moment c_rr r N about its axle"),
    Q("slope", "rad", ">= 0", "the floor's inclination to the horizontal (0: level), below pi/4"),
    Q("slope_dir", "rad", "", "the direction in which the floor rises, in the world frame, from its x axis"),
)

# --- stiction: the skid-steer model's bristle friction -------------------------------------------
#: the bristle law's constants (``pb`` of ``forward_dynamics_bristle``), per unit load
BRISTLE: tuple[Quantity, ...] = (
    Q("sigma_0", "1/m", "> 0", "tread stiffness per unit load: sigma_0 N per metre of deflection held, mu/sigma_0 sliding"),
    Q("sigma_1", "s/m", ">= 0", "tread damping per unit load, fading out above a slip of V_DAMP"),
)
#: the slip speed below which the bristle's relaxation is regularized [m/s] (a held wheel creeps at about it)
BRISTLE_EPS_SLIP = 1e-6
#: the slip speed above which the bristle's damping fades [m/s]
BRISTLE_V_DAMP = 0.01

# --- tyre slip stiffness: the skid-steer model's brush-type tyre law -----------------------------
#: the tyre law's constants (``pt`` of ``forward_dynamics_tyre``), per unit load
TYRE: tuple[Quantity, ...] = (
    Q("k_x", "1", "> 0", "longitudinal slip stiffness per unit load: k_x N newtons per unit slip ratio"),
    Q("k_y", "1/rad", "> 0", "lateral (cornering) stiffness per unit load: k_y N newtons per radian of slip angle"),
)
#: the smoothing of the tyre law's normalized slip magnitude near zero slip [-]
TYRE_EPS = 1e-6

# --- the AL5A arm --------------------------------------------------------------------------------
#: the arm's joints, base yaw first
JOINTS: tuple[str, ...] = ("psi", "alpha", "beta", "gamma")
_JOINT_WHAT = {"psi": "base yaw", "alpha": "shoulder pitch", "beta": "elbow", "gamma": "wrist pitch"}
#: ``p_arm`` of the generated arm functions: the geometry, then each joint's [min, max]
ARM_KINEMATICS: tuple[Quantity, ...] = (
    Q("h_0", "m", "> 0", "shoulder axis above the floor"),
    Q("L_1", "m", "> 0", "shoulder to elbow"),
    Q("L_2", "m", "> 0", "elbow to wrist"),
    Q("L_3", "m", "> 0", "wrist to the tool point"),
) + tuple(Q(f"{j}_{end}", "rad", "", f"{_JOINT_WHAT[j]} joint's {'lower' if end == 'min' else 'upper'} limit")
          for j in JOINTS for end in ("min", "max"))
#: ``p_inertia`` of ``arm_mass_matrix`` and ``arm_gravity``: the link masses and the bodies' sizes
ARM_INERTIA: tuple[Quantity, ...] = (
    Q("m_0", "kg", ">= 0", "base: yaw servo and turntable, on the yaw axis"),
    Q("m_1", "kg", ">= 0", "upper arm"),
    Q("m_2", "kg", ">= 0", "forearm"),
    Q("m_3", "kg", ">= 0", "wrist and gripper"),
    Q("w_link", "m", "> 0", "side of each link's square section"),
    Q("r_base", "m", "> 0", "radius of the turntable's disc"),
)
#: every parameter of the arm (``ArmParams``' fields, in order)
ARM: tuple[Quantity, ...] = ARM_KINEMATICS + ARM_INERTIA
_ARM = {q.name: q for q in ARM}
#: the arm's entries of the whole-body parameter vector, after the skid-steer model's 17
ARM_IN_P: tuple[str, ...] = ("h_0", "L_1", "L_2", "L_3", "m_1", "m_2", "m_3", "w_link", "r_base")
#: the whole-body model: the skid-steer model's 17, then the arm's geometry and link masses (the
#: turntable has what the links leave of m_m)
MOBILE_MANIPULATOR: tuple[Quantity, ...] = SKID_STEER + tuple(_ARM[n] for n in ARM_IN_P)

# --- the AL5A's servos ---------------------------------------------------------------------------
#: each servo's figures in the servo law's vector ``ps``: one entry per joint (in :data:`JOINTS`'
#: order) of each, grouped by figure (``tau_s_psi, tau_s_alpha, ..., db_gamma``)
SERVO_FIGURES: tuple[tuple[str, str, str, str], ...] = (
    ("tau_s", "N*m", "> 0", "stall torque"),
    ("omega_0", "rad/s", "> 0", "no-load speed"),
    ("k_p", "N*m/rad", "> 0", "position gain of the servo's own proportional loop"),
    ("b", "N*m*s/rad", ">= 0", "damping of the servo's loop (the motor's back-EMF slope by default)"),
    ("db", "rad", ">= 0", "deadband: the half-width of the error band in which the servo gives no drive"),
)
#: ``ps`` of the generated ``servo_torque``: every servo figure of every joint
SERVO_LAW: tuple[Quantity, ...] = tuple(Q(f"{n}_{j}", unit, rule, f"{_JOINT_WHAT[j]} servo's {what}")
                                        for n, unit, rule, what in SERVO_FIGURES for j in JOINTS)
#: the servos' parameters (``ServoParams``' fields): the law's, then the command period
SERVO: tuple[Quantity, ...] = SERVO_LAW + (
    Q("period", "s", "> 0", "command period: one position pulse every period (50 Hz: 0.02 s)"),
)

# --- the controllers -----------------------------------------------------------------------------
#: the skid-steer controller's parameters after the model's 17 (its estimate of the robot)
SKID_CONTROLLER: tuple[Quantity, ...] = (
    Q("tau_max", "N*m", "> 0", "bound on each side's torque"),
    Q("dphi_max", "rad/s", "> 0", "bound on the wheel rates"),
    Q("k_u", "1/s", ">= 0", "proportional gain of the forward-speed loop"),
    Q("k_omega", "1/s", ">= 0", "proportional gain of the yaw-rate loop"),
    Q("ki_u", "1/s^2", ">= 0", "integral gain of the forward-speed loop"),
    Q("ki_omega", "1/s^2", ">= 0", "integral gain of the yaw-rate loop"),
    Q("k_x0", "1/s", ">= 0", "adaptation rate of the point of zero lateral velocity"),
)
#: the arm controller's parameters, after the skid-steer controller's and the arm's own
ARM_CONTROLLER: tuple[Quantity, ...] = (
    Q("k_task", "1/s", ">= 0", "gain of the closed-loop inverse kinematics on the gripper's pose"),
    Q("k_p_arm", "1/s^2", ">= 0", "proportional gain of the computed-torque joint loop"),
    Q("k_d_arm", "1/s", ">= 0", "derivative gain of the computed-torque joint loop"),
    Q("tau_arm_max", "N*m", "> 0", "bound on each servo's torque"),
    Q("lambda_dls", "m", ">= 0", "damping of the least-squares inverse of the arm's Jacobian"),
    Q("compensate", "1", "flag", "feed the arm's reaction forward to the platform (1) or not (0)"),
)

# --- the estimator -------------------------------------------------------------------------------
#: the skid-steer estimator's noise figures (``noise`` of the generated ``ekf_*`` functions): the
#: motion model's densities, then the sensors' figures. Each is a standard deviation or the root
#: of a power spectral density.
ESTIMATOR_NOISE: tuple[Quantity, ...] = (
    Q("q_u", "m/s^2/sqrt(Hz)", ">= 0", "forward-acceleration noise density (white, on top of the held acceleration)"),
    Q("q_omega", "rad/s^2/sqrt(Hz)", ">= 0", "yaw-acceleration noise density (white, on top of the held acceleration)"),
    Q("q_a", "m/s^3/sqrt(Hz)", ">= 0", "forward-jerk noise density (the acceleration's random walk)"),
    Q("q_eps", "rad/s^3/sqrt(Hz)", ">= 0", "yaw-jerk noise density (the yaw acceleration's random walk)"),
    Q("q_x0", "m/sqrt(s)", ">= 0", "random walk of the ICR offset x0 (the point of zero lateral velocity)"),
    Q("q_alpha", "1/sqrt(s)", ">= 0", "random walk of the effective track-width scale alpha"),
    Q("q_sd", "rad/s/sqrt(s)", ">= 0", "random walk of the sides' slip offset s_d (a yaw rate)"),
    Q("q_rho", "1/sqrt(s)", ">= 0", "random walk of the rolling-radius scale rho (the wheels roll on rho r)"),
    Q("q_slip_mean", "rad/s/sqrt(Hz)", ">= 0", "noise density of the sides' mean wheel rate (the longitudinal slip the model leaves out)"),
    Q("q_slip_diff", "rad/s/sqrt(Hz)", ">= 0", "noise density of half the sides' wheel-rate difference (the turn's slip left out)"),
    Q("q_bias", "rad/s^2/sqrt(Hz)", ">= 0", "random walk of the gyro bias"),
    Q("r_enc", "rad", "> 0", "wheel-angle measurement noise (the quantization: one count / sqrt(12))"),
    Q("r_gyro", "rad/s", "> 0", "gyro noise of one sample"),
    Q("r_xy", "m", "> 0", "pose fix position noise per axis"),
    Q("r_theta", "rad", "> 0", "pose fix heading noise"),
)


# --- the drive train ----------------------------------------------------------------------------
#: ``pd`` of the generated drive functions (``drive``, ``forward_dynamics_volts`` ...): one DC gear
#: motor's constants (each side has two in parallel, one per wheel), then the driver and battery.
#: Rules between them (0 < eta <= 1, k_t and k_e the same constant) belong to ``DriveParams``.
DRIVE: tuple[Quantity, ...] = (
    Q("R", "ohm", "> 0", "armature resistance of one motor"),
    Q("k_t", "N*m/A", "> 0", "torque constant of one motor, at its shaft"),
    Q("k_e", "V*s/rad", "> 0", "back-EMF constant of one motor, at its shaft"),
    Q("n", "1", "> 0", "gear ratio: the motor turns n times per wheel turn"),
    Q("eta", "1", "> 0", "gearbox efficiency when motoring (at most 1)"),
    Q("J_m", "kg*m^2", ">= 0", "rotor inertia of one motor about its shaft"),
    Q("V_bat", "V", "> 0", "battery voltage: the driver applies at most +-V_bat"),
    Q("I_max", "A", "> 0", "the driver's current limit per channel (one side, two motors)"),
)
#: motors per side, in parallel on one driver channel (one per wheel)
MOTORS_PER_SIDE = 2
#: wheel-speed scale of the gear friction's sign, tanh(dphi / GEAR_SIGN_SPEED) [rad/s]: 0.5 % of the
#: A4WD1's no-load speed; below it the gearbox loss fades smoothly to zero at rest
GEAR_SIGN_SPEED = 0.1

def names(quantities: tuple[Quantity, ...]) -> tuple[str, ...]:
    """The names of ``quantities``, in order."""
    return tuple(q.name for q in quantities)


def units(quantities: tuple[Quantity, ...]) -> dict[str, str]:
    """Name -> SI unit of ``quantities``, in order."""
    return {q.name: q.unit for q in quantities}


#: each model's parameter vector ``p``, in the contract's order (``al5a``: the arm's ``p_arm``)
MODELS: dict[str, tuple[Quantity, ...]] = {
    "paper": PAPER, "rigid_body": RIGID_BODY, "skid_steer": SKID_STEER,
    "mobile_manipulator": MOBILE_MANIPULATOR, "al5a": ARM_KINEMATICS,
}
#: each model's controller parameter vector ``p_ctrl`` (the paper's and the rigid-body law take ``p``)
CONTROLLERS: dict[str, tuple[Quantity, ...]] = {
    "paper": PAPER, "rigid_body": RIGID_BODY, "skid_steer": SKID_STEER + SKID_CONTROLLER,
    "mobile_manipulator": SKID_STEER + SKID_CONTROLLER + tuple(_ARM[n] for n in ARM_IN_P) + ARM_CONTROLLER,
}

#: contract order of the paper model's ``p``
PARAM_NAMES = names(PAPER)
RIGID_PARAM_NAMES = names(RIGID_BODY)
SKID_PARAM_NAMES = names(SKID_STEER)
ARM_NAMES = names(ARM_KINEMATICS)
SKID_CONTROLLER_EXTRA = names(SKID_CONTROLLER)
ARM_CONTROL = names(ARM_CONTROLLER)
SERVO_NAMES = names(SERVO_LAW)
#: SI unit of each platform parameter
PARAM_UNITS: dict[str, str] = units(SKID_STEER)
#: contract order of the drive parameters ``pd``
DRIVE_NAMES = names(DRIVE)
#: SI unit of each drive parameter
DRIVE_UNITS: dict[str, str] = units(DRIVE)
#: contract order of the bristle law's constants ``pb``
BRISTLE_NAMES = names(BRISTLE)
#: contract order of the tyre law's constants ``pt``
TYRE_NAMES = names(TYRE)
#: SI unit of each skid-steer controller parameter
CONTROLLER_UNITS: dict[str, str] = units(SKID_CONTROLLER)
