"""Tyre slip stiffness on the skid-steer model: the tyre law's parameters and a plant that integrates it.

The regularized Coulomb law of the skid-steer model slides as soon as a wheel slips by a few
``v_s``; the brush-type tyre law of ``derive/models/skid_steer/tyre.py`` grips with a longitudinal
and a lateral slip stiffness (``k_x``, ``k_y`` per unit load) on the slip over the rolling speed,
and slides from a slip set by ``mu`` on (its generated ``forward_dynamics_tyre``). Its turning
geometry therefore depends on the turn (:mod:`a4wd1_codegen.turning`). :class:`TyreRobot` steps
it with side torques, with the plants' interface (``reset``, ``step``, ``state``, ``time``).

>>> bot = TyreRobot(SkidSteerParams.paper())
>>> bot.reset()
>>> bot.step([0.4, 0.4], 0.5)
>>> bool(bot.state()[5] > 0.05)  # it drives ahead
True
"""

from __future__ import annotations

from typing import ClassVar

import casadi as ca
import numpy as np

from . import contract
from .artifacts import load
from .checks import positive
from .engine import check_rk4_step, rate_at_rest, stable_step
from .errors import InputError
from .mujoco_plant import SUBSTEP, HeldRK4Plant, plant_step, plant_torques, rk4_function
from .params import SkidSteerParams, skid_steer_params
from .paramset import ParamSet, parameters


@parameters
class TyreParams(ParamSet):
    """The tyre law's two slip stiffnesses per unit load (``pt`` of ``forward_dynamics_tyre``).

    Attributes
    ----------
    k_x : float
        Longitudinal slip stiffness per unit load [-]: at a small slip ratio ``kappa`` a wheel
        pushes with ``k_x N kappa``.
    k_y : float
        Lateral (cornering) stiffness per unit load [1/rad]: at a small slip angle ``alpha`` a
        wheel pushes sideways with ``k_y N alpha``.
    """

    QUANTITIES: ClassVar[tuple[contract.Quantity, ...]] = contract.TYRE
    NAMES: ClassVar[tuple[str, ...]] = contract.TYRE_NAMES
    WHAT: ClassVar[str] = "tyre parameter"

    k_x: float
    k_y: float

    @classmethod
    def preset(cls) -> TyreParams:
        """k_x = 10, k_y = 8 1/rad: with k_x taken at 10, the lateral stiffness that gives a
        Pioneer 3-AT (``turning.pioneer_3at``) its measured ICR coefficient on its widest measured
        path (``studies.turning``; the skid-steer page of the documentation); assumptions for the
        A4WD1's tyres, which nobody has measured."""
        return cls(k_x=10.0, k_y=8.0)


def tyre_params(tyre) -> TyreParams:
    """``tyre``, or the preset where it is None; anything but :class:`TyreParams` an error."""
    tyre = TyreParams.preset() if tyre is None else tyre
    if not isinstance(tyre, TyreParams):
        raise InputError(f"tyre = {type(tyre).__name__} object: expected TyreParams")
    return tyre


def tyre_fastest_rate(params: SkidSteerParams, tyre: TyreParams | None = None) -> float:
    """|lambda|_max [1/s] of the tyre model at rest, where its law is steepest (the rolling speed
    is only ``v_s`` there, so the stiffness acts on the slip over ``v_s``): the mode that bounds
    an explicit step (``engine.fastest_rate``'s, for the tyre law). ``tyre``: the preset if None."""
    params, tyre = skid_steer_params(params, "the tyre law's fastest rate"), tyre_params(tyre)
    return rate_at_rest("skid_steer", "forward_dynamics_tyre", tuple(params.as_vector().tolist()),
                        tuple(tyre.as_vector().tolist()))


class TyreRobot(HeldRK4Plant):
    """The skid-steer model with the tyre law (``forward_dynamics_tyre``), stepped with side torques.

    ``params``: the robot (:class:`~a4wd1_codegen.params.SkidSteerParams`); ``tyre``: the law's
    stiffnesses (:meth:`TyreParams.preset` by default); ``substep``: the RK4 step [s], by default
    the regularized model's or a smaller round one where the law's stiffness at rest needs it
    (``k / mu`` times the regularized law's rate, about 17 with the preset), a given one beyond
    RK4's limit refused; ``backend``: ``"casadi"`` or ``"c"``."""

    NAME = "the tyre robot"

    def __init__(self, params: SkidSteerParams, tyre: TyreParams | None = None, substep: float | None = None,
                 backend: str = "casadi"):
        params, tyre = skid_steer_params(params, "the tyre robot"), tyre_params(tyre)
        rate = tyre_fastest_rate(params, tyre)
        default = stable_step(SUBSTEP, rate)
        if substep is None:
            substep = default
        else:
            substep = positive(substep, "substep")
            check_rk4_step(substep, rate, "the skid-steer model with the tyre law", default,
                           fix="use a smaller substep", name="substep")
        self.params, self.tyre = params, tyre
        fd = load(backend, model="skid_steer")["forward_dynamics_tyre"]
        p, pt = ca.DM(params.as_vector()), ca.DM(tyre.as_vector())
        self._friction = load(backend, model="skid_steer")["friction_forces_tyre"]
        self._start(rk4_function("rk4_tyre", lambda x, tau: fd(x, tau, p, pt), 10, 2), 10, substep)

    def grip(self) -> np.ndarray:
        """The share of each wheel's contact patch that grips now (RF, RR, LF, LR; 0: it slides)."""
        out = self._friction(self.x, self.params.as_vector(), self.tyre.as_vector())
        return np.asarray(out[2]).ravel()

    def step(self, tau, duration: float) -> None:
        """Hold the side torques ``tau = [tau_R, tau_L]`` [N m] for ``duration`` [s], in RK4
        substeps of at most ``substep``."""
        duration = plant_step(duration, "TyreRobot.step")
        self._hold(plant_torques(tau, 2, self._t, "the tyre robot"), duration)


__all__ = ["TyreParams", "TyreRobot", "tyre_fastest_rate", "tyre_params"]
