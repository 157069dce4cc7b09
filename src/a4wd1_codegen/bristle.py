"""Stiction on the skid-steer model: the bristle friction's parameters and a plant that integrates it.

The regularized Coulomb law of the skid-steer model creeps below breakaway; the bristle law of
``derive/models/skid_steer/bristle.py`` holds (its generated ``forward_dynamics_bristle``, the
state ``[x; z]`` with each wheel's tread deflection ``z``). :class:`BristleRobot` steps it with
side torques, with the plants' interface (``reset``, ``step``, ``state``, ``time``), so that
what runs on :class:`~a4wd1_codegen.mujoco_plant.ModelRobot` or
:class:`~a4wd1_codegen.mujoco_plant.MujocoRobot` (``studies.validate.breakaway``, a controller's
loop) runs on it too.

>>> bot = BristleRobot(SkidSteerParams.paper())
>>> bot.reset()
>>> bot.step([0.05, -0.05], 1.0)  # a quarter of the breakaway torque, turning in place
>>> bool(abs(bot.state()[7]) < 1e-4)  # it holds: no creep
True
"""

from __future__ import annotations

import math
from typing import ClassVar

import casadi as ca
import numpy as np

from . import contract
from .artifacts import load
from .checks import positive
from .contract import BRISTLE_NAMES, BRISTLE_V_DAMP
from .engine import RK4_LIMIT
from .errors import InputError
from .mujoco_plant import HeldRK4Plant, drive_record, plant_drive, plant_step, plant_torques, plant_volts, rk4_function, volts_rate
from .params import G0, SkidSteerParams, skid_steer_params
from .paramset import ParamSet, parameters

#: the bristle state's size (two deflections per wheel)
N_BRISTLE = 8
#: the substep of the RK4 integration [s]
SUBSTEP = 2e-4
#: the largest slip speed the substep is checked for [m/s]: the bristle relaxes at
#: sigma_0 |s| / mu, the state's fastest rate while a wheel slides
MAX_SLIP = 3.0


@parameters
class BristleParams(ParamSet):
    """The bristle friction law's two constants (per unit load).

    Attributes
    ----------
    sigma_0 : float
        Stiffness of a wheel's tread per unit load [1/m]: held, a wheel gives ``sigma_0 N`` newtons
        per metre of deflection; sliding steadily, its deflection is ``mu / sigma_0``. 600 1/m:
        1 mm at mu = 0.6, stiff enough that a held robot does not visibly move, soft enough that
        RK4 takes it at the skid-steer model's 0.2 ms step.
    sigma_1 : float
        Damping of the deflection per unit load [s/m], active below the slip speed ``V_DAMP``:
        8 s/m damps the robot's rocking on its treads (at about 12 Hz) to half critical.
    """

    QUANTITIES: ClassVar[tuple[contract.Quantity, ...]] = contract.BRISTLE
    NAMES: ClassVar[tuple[str, ...]] = BRISTLE_NAMES
    WHAT: ClassVar[str] = "bristle parameter"

    sigma_0: float
    sigma_1: float

    @classmethod
    def preset(cls) -> BristleParams:
        """sigma_0 = 600 1/m, sigma_1 = 8 s/m (assumptions, see the attributes)."""
        return cls(sigma_0=600.0, sigma_1=8.0)


class BristleRobot(HeldRK4Plant):
    """The skid-steer model with stiction (``forward_dynamics_bristle``), stepped with side torques.

    ``params``: the robot (:class:`~a4wd1_codegen.params.SkidSteerParams`); ``bristle``: the law's
    constants (:meth:`BristleParams.preset` by default); ``substep``: the RK4 step [s], refused
    where the bristle's relaxation at :data:`MAX_SLIP` would make RK4 unstable; ``backend``:
    ``"c"`` or ``"casadi"``. With ``drive`` (:class:`~a4wd1_codegen.drive.DriveParams`), the
    motors drive it (``forward_dynamics_volts_bristle``): ``step`` takes the volts ``[V_R, V_L]``
    and :meth:`drive_state` gives the motors' currents and powers, as on the other plants."""

    NAME = "the bristle robot"

    def __init__(self, params: SkidSteerParams, bristle: BristleParams | None = None, substep: float = SUBSTEP,
                 backend: str = "c", drive=None):
        skid_steer_params(params, "the bristle robot")
        bristle = BristleParams.preset() if bristle is None else bristle
        if not isinstance(bristle, BristleParams):
            raise InputError(f"bristle = {type(bristle).__name__} object: expected BristleParams")
        substep = positive(substep, "substep")
        drive = plant_drive(drive, "BristleRobot")
        damping_max = params.mu * math.sqrt(2 * math.e) / BRISTLE_V_DAMP
        if not bristle.sigma_1 < damping_max:
            raise InputError(f"sigma_1 = {bristle.sigma_1:g} s/m: must be < mu sqrt(2e) / V_DAMP = {damping_max:.4g} s/m "
                             f"at mu = {params.mu:g}, where the faded damping keeps each wheel's force within mu N")
        # the fastest modes: the deflection's relaxation while sliding, and the damping on a side's
        # spin inertia while held (the whole weight on one side, a bound)
        # (with the motors: their back-EMF and gear friction too, the rotors slowing the rest)
        rate = max(bristle.sigma_0 * MAX_SLIP / params.mu,
                   bristle.sigma_1 * params.r**2 * params.m * G0 / (2 * params.I_w),
                   0.0 if drive is None else volts_rate(params, drive))
        if substep * rate > RK4_LIMIT:
            raise InputError(f"substep = {substep:g} s is too large for RK4 on the bristle friction: its fastest mode "
                             f"is {rate:.4g} 1/s (the relaxation sigma_0 |s| / mu at a slip of {MAX_SLIP:g} m/s, the "
                             f"damping on the wheels or the motors), so RK4 needs substep < {RK4_LIMIT / rate:.3g} s")
        self.params, self.bristle, self.substep, self.drive = params, bristle, substep, drive
        F = load(backend, model="skid_steer")
        p, pb = ca.DM(params.as_vector()), ca.DM(bristle.as_vector())
        n = 10 + N_BRISTLE
        if drive is None:
            fd = F["forward_dynamics_bristle"]
            rk4 = rk4_function("rk4_bristle", lambda x, tau: fd(x, tau, p, pb), n, 2)
        else:
            fv, pd = F["forward_dynamics_volts_bristle"], ca.DM(drive.as_vector())
            rk4 = rk4_function("rk4_volts_bristle", lambda x, v: fv(x, v, p, pb, pd), n, 2)
        self._volts = np.zeros(2)
        self._start(rk4, n, substep)

    def reset(self, pose=(0.0, 0.0, 0.0)) -> None:
        """At rest at ``pose`` = (x_G, y_G, theta), the treads undeflected, at t = 0."""
        super().reset(pose)
        self._volts = np.zeros(2)

    def deflection(self) -> np.ndarray:
        """Each wheel's tread deflection [m], 4 x 2: wheels RF, RR, LF, LR, [z_x, z_y] body frame."""
        return self.x[10:].reshape(4, 2).copy()

    def step(self, tau, duration: float) -> None:
        """Hold the side torques ``tau = [tau_R, tau_L]`` [N m] (with a drive train: the volts
        ``[V_R, V_L]``) for ``duration`` [s], in RK4 substeps of at most ``substep``."""
        duration = plant_step(duration, "BristleRobot.step")
        if self.drive is None:
            tau = plant_torques(tau, 2, self._t, "the bristle robot")
        else:
            tau = plant_volts(tau, 2, self._t, "BristleRobot.step")
        self._hold(tau, duration)
        if self.drive is not None:
            self._volts = tau.copy()

    def drive_state(self) -> dict[str, np.ndarray]:
        """The motors at the present state with the volts last held, as
        :meth:`ModelRobot.drive_state <a4wd1_codegen.mujoco_plant.ModelRobot.drive_state>` gives them."""
        if self.drive is None:
            raise InputError("this bristle robot has no drive train: BristleRobot(params, drive=DriveParams.a4wd1())")
        return drive_record(self.drive, self._volts, self.x[8:10])

    def currents(self) -> np.ndarray:
        """Each motor's current now [A, R then L] (``drive_state()["current"]``)."""
        return self.drive_state()["current"]


__all__ = ["BristleParams", "BristleRobot", "MAX_SLIP", "N_BRISTLE", "SUBSTEP"]
