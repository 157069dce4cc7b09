"""Steady turns of the skid-steer model: the effective track width and the side ICRs.

A skid-steer robot whose sides roll at the rim speeds ``v_R`` and ``v_L`` settles into a circle.
Its body-frame velocity ``[u, w]`` and yaw rate ``omega`` are whatever the friction balances at,
not what an ideal differential drive would do: the sides slip. Three numbers describe it (as in
the ICR kinematics of Mandow et al. 2007 and Wang et al. 2015):

* the **side ICRs**: the lateral coordinates ``y_R = (u - v_R)/omega`` and ``y_L = (u - v_L)/omega``
  (body frame, y to the left) of the points of the platform that move with each side's rim speed;
* the **effective track width** ``y_L - y_R = (v_R - v_L)/omega``, and the **ICR coefficient**
  ``chi`` = it over the track ``L`` (1 for an ideal differential drive, above 1 when the sides slip);
* the body's ICR ``(-w/omega, u/omega)``.

:func:`steady_turn` finds the steady state of the generated forward dynamics with the sides held
at their speeds: the torques that hold them, the body's velocity and yaw rate, such that the
body-frame accelerations vanish, by Newton's method on CasADi's derivatives of the generated
functions. It does so for the regularized Coulomb law (``forward_dynamics``) or the brush-type
tyre law with slip stiffness (``forward_dynamics_tyre``, :class:`TyreParams`).
:func:`turning_geometry` sweeps the turn through the *path-curvature variable*
``lambda = (v_R + v_L)/(v_R - v_L)``: 0 turns in place, and ``lambda`` is the turning radius in
half-tracks that an ideal differential drive with these rim speeds would follow.

>>> turn = steady_turn(pioneer_3at(), 0.3, -0.3)  # turning in place
>>> round(turn.chi, 4)  # 1 + (2a/L)^2: its mass centre midway between the axles
1.4661
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import contract
from .artifacts import load
from .checks import friction, positive, real_number, real_vector, shown
from .errors import InputError
from .params import SkidSteerParams, skid_steer_params
from .tyre import TyreParams, tyre_params

#: the friction laws a steady turn can be found on
LAWS = ("regularized", "tyre")
#: the Newton iterations' tolerance on the residual accelerations [m/s^2, rad/s^2], and the
#: largest residual a returned turn may have
TOLERANCE, ACCEPT = 1e-10, 1e-6
#: the widest turn :func:`turning_geometry` takes: lambda half-tracks for an ideal differential drive
MAX_LAMBDA = 1e4
#: the fastest rim speed a steady turn is solved at [m/s], far beyond any robot the model describes
MAX_SPEED = 100.0
#: below this outer rim speed [m/s] a turn Newton's method misses is for want of speed
SLOW = 0.05


def pioneer_3at(mu: float = contract.MU_ESTIMATE) -> SkidSteerParams:
    """A Pioneer 3-AT in the skid-steer model's terms, from its vendor's robot description
    (MobileRobots' ``amr-ros-config``, ``pioneer3at.urdf.xacro``): axles 0.135 m ahead of and
    0.134 m behind the origin (a = 0.1345 m), the wheels' centres 0.156 + 0.041 = 0.197 m to each
    side (L = 0.394 m), wheel radius 0.111 m and 1.2 kg per wheel, the description's 21.5 kg
    chassis with its batteries. The description does not place the mass centre along the robot;
    it is taken midway between the axles, at their height (a turn in place depends on it: 1 cm
    ahead lowers its ICR coefficient by about 1 %). The inertias follow from the masses and the
    chassis' box (0.508 x 0.497 m) where the description gives none; ``mu`` sets the floor."""
    m_c, m_w, r = 21.5, 1.2, 0.111
    length, width = 0.508, 0.497
    return SkidSteerParams.paper().replace(
        r=r, L=2 * 0.197, a=0.1345, f_G=0.2, d=0.0, m_c=m_c, m_w=m_w, m_m=0.0,
        I_c=m_c * (length**2 + width**2) / 12, I_w=m_w * r**2 / 2, I_wz=m_w * (3 * r**2 + 0.075**2) / 12,
        mu=friction(mu), h_c=r)


@dataclass(frozen=True)
class SteadyTurn:
    """A steady turn of the skid-steer model with its sides' rim speeds held.

    Attributes
    ----------
    v_R, v_L : float
        The sides' rim speeds ``r dphi`` [m/s].
    u, w, omega : float
        The body-frame velocity of G (ahead, to the left) [m/s] and the yaw rate [rad/s].
    tau_R, tau_L : float
        The side torques that hold the rim speeds [N m].
    L : float
        The track, between the wheels' centres [m].
    eigenvalues : tuple of complex
        The body's velocity ``[u, w, omega]`` linearized about the turn, the rim speeds held
        (the torques whatever holds them) [1/s]: the turn is :attr:`stable` where each has a
        negative real part.
    """

    v_R: float
    v_L: float
    u: float
    w: float
    omega: float
    tau_R: float
    tau_L: float
    L: float
    eigenvalues: tuple[complex, ...]

    @property
    def slowest(self) -> float:
        """The largest real part of the :attr:`eigenvalues` [1/s]: the slowest decay of a small
        disturbance of the velocity (the fastest growth where positive)."""
        return max(e.real for e in self.eigenvalues)

    @property
    def stable(self) -> bool:
        """Whether the robot returns to this turn from a small disturbance of its velocity, its
        rim speeds held: every :attr:`eigenvalue <eigenvalues>` has a negative real part."""
        return self.slowest < 0.0

    @property
    def track_width(self) -> float:
        """The effective track width ``(v_R - v_L) / omega`` [m]."""
        return (self.v_R - self.v_L) / self.omega

    @property
    def chi(self) -> float:
        """The ICR coefficient: the effective track width over the track ``L``."""
        return self.track_width / self.L

    @property
    def icr_right(self) -> float:
        """The right side's ICR, its lateral body-frame coordinate ``(u - v_R)/omega`` [m]."""
        return (self.u - self.v_R) / self.omega

    @property
    def icr_left(self) -> float:
        """The left side's ICR, ``(u - v_L)/omega`` [m]."""
        return (self.u - self.v_L) / self.omega

    @property
    def icr_body(self) -> tuple[float, float]:
        """The body's ICR ``(-w/omega, u/omega)`` in the body frame [m]: the turn's centre."""
        return -self.w / self.omega, self.u / self.omega

    @property
    def radius(self) -> float:
        """The radius of G's circle, ``sqrt(u^2 + w^2)/|omega|`` [m]."""
        return math.hypot(self.u, self.w) / abs(self.omega)


def _dynamics(params: SkidSteerParams, law: str, tyre: TyreParams | None):
    F = load("casadi", model="skid_steer")
    p = ca.DM(params.as_vector())
    if law == "regularized":
        fd = F["forward_dynamics"]
        return lambda x, tau: fd(x, tau, p)
    fdt, pt = F["forward_dynamics_tyre"], ca.DM(tyre.as_vector())  # type: ignore[union-attr]
    return lambda x, tau: fdt(x, tau, p, pt)


def _solver(params: SkidSteerParams, law: str, tyre: TyreParams | None) -> tuple[ca.Function, ca.Function]:
    """Newton's method on the steady-turn residual (on the CasADi VM, which differentiates the
    generated dynamics): unknowns ``[u, w, omega, tau_R, tau_L]``, parameters ``[dphi_R, dphi_L]``;
    at theta = 0 the body frame is the world's, and a steady turn has ``ddx = -omega w``,
    ``ddy = omega u`` and no other acceleration."""
    fd = _dynamics(params, law, tyre)
    z, wheels = ca.MX.sym("z", 5), ca.MX.sym("dphi", 2)
    u, w, om = z[0], z[1], z[2]
    x = ca.vertcat(ca.MX.zeros(5), u, w, om, wheels)
    acc = fd(x, z[3:5])[5:]
    res = ca.vertcat(acc[0] + om * w, acc[1] - om * u, acc[2], acc[3], acc[4])
    g = ca.Function("steady_turn_residual", [z, wheels], [res, ca.jacobian(res, z)])
    opts = {"abstol": TOLERANCE, "max_iter": 200, "error_on_fail": False}
    root = ca.Function("steady_turn_root", [z, wheels], [res])
    return ca.rootfinder("steady_turn", "newton", root, opts), g


def _held_jacobian(J: np.ndarray) -> np.ndarray:
    """The Jacobian of the body's velocity ``[u, w, omega]`` with the rim speeds held, from that
    of the steady-turn residual ``J`` (5 x 5, to ``[u, w, omega, tau_R, tau_L]``; its rows the
    body-frame accelerations and the wheels'): the torques are those that keep the wheels'
    accelerations zero, so the reduced matrix is the Schur complement ``A - B D^-1 C``. (On the
    skid-steer model the torques act on the wheels alone, B = 0, so it is ``A``; the form holds
    for a model whose mass matrix couples them.)"""
    A, B, C, D = J[:3, :3], J[:3, 3:], J[3:, :3], J[3:, 3:]
    return A - B @ np.linalg.solve(D, C)


def _checked(params, law: str, tyre) -> TyreParams | None:
    """The arguments every steady turn shares, checked: the tyre law's constants where it is
    the law (the preset if None), None otherwise."""
    skid_steer_params(params, "a steady turn")
    if not isinstance(law, str) or law not in LAWS:
        raise InputError(f"unknown friction law {law!r}: expected one of {', '.join(LAWS)}")
    if params.slope != 0.0:
        raise InputError(f"slope = {params.slope:g} rad: a steady turn needs a level floor (slope = 0); on an "
                         "inclined one gravity turns with the robot and no turn is steady")
    if law == "tyre":
        return tyre_params(tyre)
    if tyre is not None:
        raise InputError(f"tyre = {tyre!r} with the regularized law: the tyre law's constants need law='tyre'")
    return None


def steady_turn(params: SkidSteerParams, v_R: float, v_L: float, law: str = "regularized",
                tyre: TyreParams | None = None) -> SteadyTurn:
    """The steady turn with the sides' rim speeds held at ``v_R`` and ``v_L`` [m/s] on the
    skid-steer model (a level floor) with the friction ``law`` (``"regularized"`` or ``"tyre"``,
    the latter with ``tyre``, :meth:`TyreParams.preset` by default). The speeds must differ (a
    straight run has no turn) and lie within +-:data:`MAX_SPEED`. Newton's method starts from an
    ideal differential drive's turn with the geometry's ICR coefficient; where it does not
    converge, an :class:`~a4wd1_codegen.errors.InputError` says so. The turn found is an
    equilibrium; :attr:`SteadyTurn.stable` says whether the robot returns to it. Near the slip
    speed ``v_s`` the tyre law's turns may be missed or unstable: turning in place at 1 mm/s,
    Newton's method misses the A4WD1's and finds the Pioneer 3-AT an unstable one."""
    tyre = _checked(params, law, tyre)
    return _steady_turn(params, v_R, v_L, law, _solver(params, law, tyre))


def _steady_turn(params: SkidSteerParams, v_R, v_L, law: str, solver: tuple[ca.Function, ca.Function]) -> SteadyTurn:
    v_R = real_number(v_R, "v_R", unit="m/s", what="", magnitude=None)
    v_L = real_number(v_L, "v_L", unit="m/s", what="", magnitude=None)
    if max(abs(v_R), abs(v_L)) > MAX_SPEED:
        raise InputError(f"v_R = {v_R:g}, v_L = {v_L:g} m/s: each rim speed must be within +-{MAX_SPEED:g} m/s")
    if abs(v_R - v_L) <= 1e-9 * max(1.0, abs(v_R) + abs(v_L)):
        raise InputError(f"v_R = {v_R:g}, v_L = {v_L:g} m/s: a steady turn needs the sides' speeds to differ")
    solve, residual = solver
    a, half = params.a, params.L / 2
    chi0 = 1 + (a / half) ** 2  # turning in place on equal loads
    guess = [(v_R + v_L) / 2, 0.0, (v_R - v_L) / (chi0 * params.L), 0.0, 0.0]
    wheels = [v_R / params.r, v_L / params.r]
    z = np.asarray(solve(guess, wheels)).ravel()
    r, J = (np.asarray(v) for v in residual(z, wheels))
    res = np.abs(r).max()
    if not (np.isfinite(z).all() and res < ACCEPT):
        why = "try faster sides" if max(abs(v_R), abs(v_L)) < SLOW else "the model may have no steady turn there"
        raise InputError(f"Newton's method did not converge to a steady turn at v_R = {v_R:g}, v_L = {v_L:g} m/s "
                         f"on the {law} law (residual {res:.3g}, accepted below {ACCEPT:g}): {why}")
    u, w, omega, tau_R, tau_L = (float(v) for v in z)
    eig = tuple(complex(e) for e in sorted(np.linalg.eigvals(_held_jacobian(J)), key=lambda e: (e.real, e.imag)))
    return SteadyTurn(v_R, v_L, u, w, omega, tau_R, tau_L, params.L, eig)


def _each(name: str, doc: str) -> property:
    """A :class:`TurningGeometry` property: each turn's ``name``, as an array."""
    return property(lambda self: np.array([getattr(turn, name) for turn in self.turns]), doc=doc)


@dataclass(frozen=True)
class TurningGeometry:
    """Steady turns over the path-curvature variable ``lam = (v_R + v_L)/(v_R - v_L)``, and each
    :class:`SteadyTurn` figure over them as an array."""

    lam: np.ndarray
    turns: tuple[SteadyTurn, ...]

    chi = _each("chi", "The ICR coefficients.")
    track_width = _each("track_width", "The effective track widths [m].")
    icr_right = _each("icr_right", "The right side's ICRs [m].")
    icr_left = _each("icr_left", "The left side's ICRs [m].")
    radius = _each("radius", "The radii of G's circles [m].")
    stable = _each("stable", "Whether each turn is stable, its rim speeds held.")


def turning_geometry(params: SkidSteerParams, lam, speed: float = 0.3, law: str = "regularized",
                     tyre: TyreParams | None = None) -> TurningGeometry:
    """Steady turns at the path-curvature variables ``lam`` (a non-empty sequence, each in
    [0, :data:`MAX_LAMBDA`]) with the outer side's rim speed ``speed`` [m/s]: ``v_R = speed``,
    ``v_L = speed (lam - 1)/(lam + 1)`` (turning left)."""
    tyre = _checked(params, law, tyre)
    sequence = isinstance(lam, (list, tuple)) or (isinstance(lam, np.ndarray) and lam.ndim >= 1)
    lam_ = real_vector(lam, "lam", len(lam)) if sequence and len(lam) else None
    if lam_ is None or ((lam_ < 0) | (lam_ > MAX_LAMBDA)).any():
        raise InputError(f"lam = {shown(lam)}: expected a non-empty sequence of numbers in [0, {MAX_LAMBDA:g}] "
                         "(0: turning in place)")
    speed = positive(speed, "speed", unit="m/s")
    solver = _solver(params, law, tyre)
    turns = tuple(_steady_turn(params, speed, speed * (lm - 1) / (lm + 1), law, solver) for lm in lam_)
    return TurningGeometry(lam_, turns)


__all__ = ["ACCEPT", "LAWS", "MAX_LAMBDA", "MAX_SPEED", "TOLERANCE", "SteadyTurn", "TurningGeometry", "pioneer_3at",
           "steady_turn", "turning_geometry"]
