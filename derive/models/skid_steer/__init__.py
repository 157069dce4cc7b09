"""The skid-steer model: the rigid bodies with theta independent, no slip constraints, regularized
Coulomb friction at four wheel contacts (``contact.py``), its own controller (``control.py``) and
an extended Kalman filter on what the robot measures (``estimator.py``); beside the regularized
law, stiction (``bristle.py``) and tyre slip stiffness (``tyre.py``)."""

from __future__ import annotations

import sympy as sp

from ...codegen.drive import DriveLayer
from ...codegen.free import build_free
from ...core import drive as dr
from ...core.bodies import kinetic_energy_of
from ...core.free import derive_free
from ...core.model import Model
from ...core.symbols import PARAMS_SKID, d, dtheta, f_G, m_c, m_m, q_free, qdot_free
from ..paper.constraints import output_point
from ..rigid_body.energy import rigid_bodies
from .bristle import STATE as BRISTLE_STATE
from .bristle import bristle_functions
from .contact import ASSUMPTIONS, SKID_CONTACT, WHEELS, slope_potential
from .control import no_slip_controllers, skid_controller
from .estimator import NOISE, STATE, UNITS, ekf_functions
from .tyre import tyre_functions

#: inputs of the unconstrained (skid-steer) model's functions
FREE_INPUT_DOC = {
    "q": "[x_G, y_G, theta, phi_R, phi_L] (m, m, rad, rad, rad), theta independent",
    "qdot": "dq/dt (m/s, m/s, rad/s, rad/s, rad/s)",
    "x": "[q; qdot] (10)",
    "p": f"parameter vector [{', '.join(str(s_) for s_ in PARAMS_SKID)}] (SI)",
    "xi": "closed-loop state [x; controller state]: [x; z] (12), [x; s] (17) under the skid-steer controller",
    "xi0": "initial closed-loop state [x; controller state]",
    "s": "controller state [z1, z2, u_r, omega_r, i_u, i_omega, x0] (rad s, rad s, m/s, rad/s, m, rad, m)",
    "p_ctrl": "the controller's model parameters (SI), that model's layout",
    "xe": f"estimator state [{', '.join(STATE)}] ({', '.join(UNITS)})",
    "P": f"the estimator's covariance ({len(STATE)} x {len(STATE)}, SI)",
    "dt": "prediction step (s)",
    "noise": f"the estimator's noise figures [{', '.join(NOISE)}] (SI, a4wd1_codegen.contract.ESTIMATOR_NOISE)",
    "z_odo": "[phi_R, phi_L, gyro]: wheel angles from the encoder counts since reset (rad), the gyro's yaw rate (rad/s)",
    "z_pose": "a pose fix [x_G, y_G, theta] (m, m, rad)",
    "phi": "wheel angles [phi_R, phi_L] from the encoder counts (rad)",
    # stiction (``bristle.py``)
    "xb": f"[x; z] (18): the state, then each wheel's tread deflection [{', '.join(BRISTLE_STATE[:2])}, ...] (m), "
          "wheels RF, RR, LF, LR",
    "pb": "the bristle law's constants [sigma_0, sigma_1] (1/m, s/m; a4wd1_codegen.contract.BRISTLE)",
    # tyre slip stiffness (``tyre.py``)
    "pt": "the tyre law's slip stiffnesses per unit load [k_x, k_y] (1, 1/rad; a4wd1_codegen.contract.TYRE)",
    # the drive train's (``DRIVE``): volts in, the motors' currents and powers out
    "V": dr.INPUT_DOC["V"],
    "dphi": dr.INPUT_DOC["dphi"],
    "pd": dr.INPUT_DOC["pd"],
}

#: the drive train: two DC gear motors per side on one driver channel, the model in volts
#: (``drive``, ``drive_limits``, ``drive_inverse``, ``forward_dynamics_volts``, ``rk4_step_volts``),
#: and the model with stiction in volts (``forward_dynamics_volts_bristle``)
DRIVE = DriveLayer(rk4_step=True, variants=("forward_dynamics_bristle",))


def skid_kinetic_energy() -> sp.Expr:
    """K of the skid-steer model: the same bodies as ``rigid_body``, theta independent."""
    return kinetic_energy_of(rigid_bodies(), dtheta)


def skid_potential() -> sp.Expr:
    """V of the skid-steer model: gravity along an inclined floor (0 on a level one), the mass
    centre on the heading axis at (m_c d + m_m f_G) / m ahead of G."""
    return slope_potential((m_c * d + m_m * f_G, sp.S.Zero))


def _manifest(q, qdot) -> dict:
    state = [str(s_) for s_ in q] + [str(s_) for s_ in qdot]
    return {"state": state, "closed_loop_state": state + ["z1", "z2"], "constraints": None,
            "wheels": [w[0] for w in WHEELS], "assumptions": list(ASSUMPTIONS), "drive": DRIVE.manifest}


_FACTOR = {name: sp.factor for name in ("M", "M_inv", "C", "h", "h_dot", "N")}

MODEL = Model(
    name="skid_steer",
    params=PARAMS_SKID,
    kinetic_energy=skid_kinetic_energy,
    equation="(39), assembled from the bodies, theta independent",
    description="skid steering: the rigid bodies, no slip constraints, regularized Coulomb friction at four wheel contacts",
    derivation=derive_free,
    builder=build_free,
    output=output_point,
    forces=SKID_CONTACT,
    potential=skid_potential,
    compact=_FACTOR,
    controllers=(no_slip_controllers, skid_controller, ekf_functions, bristle_functions, tyre_functions),
    drive=DRIVE,
    input_docs=FREE_INPUT_DOC,
    signal_loops={"rk4_chunk_signals": "closed_loop"},
    manifest=_manifest(q_free, qdot_free),
)
