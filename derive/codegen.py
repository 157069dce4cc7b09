"""CasADi functions from the derivation: the contract's functions and the extras.

Each function gets named inputs and outputs. The blocks of the derivation (S, S^T M S, its
inverse, the bias n, Phi, Phi^-1, dPhi/dt) are converted once per function and composed in SX
exactly as the paper composes them, so the generated graph stays small; tests check every
composed function against the corresponding SymPy expression.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
import sympy as sp

from . import symbols as s
from .dynamics import Derivation, derive
from .models import Model
from .kinematics import body_kinematics, front_point_kinematics, wheel_kinematics
from .sym2casadi import Converter
from a4wd1_codegen.loops import (CHUNK, SIGNAL_DOC, SIGNAL_SIZE, SIGNAL_TERMS,  # noqa: F401 - the derivation's names
                                 build_chunk, build_signal_chunk)

#: gains vector layout of the NPID, eq. (62)
GAIN_NAMES = ("k_p1", "k_p2", "k_d1", "k_d2", "k_i1", "k_i2", "gamma1", "gamma2")


@dataclass(frozen=True)
class Spec:
    """Metadata of one generated function, for the manifest."""

    name: str
    equation: str
    doc: str
    inputs: tuple[tuple[str, str], ...]  # (name, unit/meaning)
    outputs: tuple[tuple[str, str], ...]


INPUT_DOC = {
    "q": "[x_G, y_G, phi_R, phi_L] (m, m, rad, rad), eq. (34)",
    "qdot": "dq/dt (m/s, m/s, rad/s, rad/s)",
    "q5": "[x_G, y_G, theta, phi_R, phi_L] (m, m, rad, rad, rad), eq. (25)",
    "x": "[q; delta] (6), eq. (49)",
    "delta": "[dphi_R, dphi_L] (rad/s), eq. (47)",
    "tau": "[tau_R, tau_L] (N m)",
    "v": "output acceleration command (m/s^2), eq. (56)",
    "p": "parameter vector [r, L, f_G, d, m_c, m_w, m_m, I_c, I_w] (SI)",
    "p_ctrl": "the controller's model parameters (SI), same layout as p",
    "e": "output error y - y_d (m)",
    "edot": "de/dt (m/s)",
    "z": "NPID integral state, int atan(gamma e) dt (rad s)",
    "ydd_d": "desired output acceleration (m/s^2)",
    "gains": "[k_p1, k_p2, k_d1, k_d2, k_i1, k_i2, gamma1, gamma2] (1/s^2, 1/s^2, 1/s, 1/s, m/(rad s^3), m/(rad s^3), 1/m, 1/m)",
    "xi": "closed-loop state [x; z] (8)",
    "ref": "[y_d; dy_d/dt; d2y_d/dt2] (6) (m, m/s, m/s^2)",
    "eta": "perturbation of the output acceleration, eq. (63) (m/s^2)",
    "ref3": "ref at t, t + h/2, t + h, stacked (18)",
    "eta3": "eta at t, t + h/2, t + h, stacked (6)",
    "h": "step size (s)",
    "xi0": "initial closed-loop state (8)",
    "REF": f"ref3 for each of {CHUNK} steps (18 x {CHUNK})",
    "ETA": f"eta3 for each of {CHUNK} steps (6 x {CHUNK})",
    "t0": "time of xi0 (s)",
    "REFC": "the reference y_d as coefficients (10, see SIGNAL_DOC)",
    "ETAC": "the perturbation eta as coefficients (10, see SIGNAL_DOC)",
}


#: blocks whose entries are large sums: pulled-out common factors are enough (factoring is slow)
_TERMS_ONLY = ("K", "lam")


def compact(expr: sp.Matrix | sp.Expr, how=sp.factor) -> sp.Matrix | sp.Expr:
    """Factored form of each entry: fewer operations and no cancellation between expanded terms
    (e.g. (dphi_R - dphi_L)^2 rather than dphi_R^2 - 2 dphi_R dphi_L + dphi_L^2)."""
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(how)
    return how(expr)


@lru_cache(maxsize=None)
def compact_block(model: Model, name: str) -> sp.Matrix | sp.Expr:
    """The quantity ``name`` of the model's derivation in compact form, computed once."""
    return compact(getattr(derive(model), name), sp.factor_terms if name in _TERMS_ONLY else sp.factor)


def inv2_sx(A: ca.SX) -> ca.SX:
    """Closed-form inverse of a 2x2 SX matrix."""
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    return ca.vertcat(ca.horzcat(A[1, 1], -A[0, 1]), ca.horzcat(-A[1, 0], A[0, 0])) / det


class _Builder:
    """Binds the SymPy symbols to SX inputs and converts derivation blocks."""

    def __init__(self, D: Derivation):
        self.D = D
        self.p = ca.SX.sym("p", len(D.model.params))

    def blocks(self, xq: ca.SX, xd: ca.SX, pp: ca.SX) -> dict[str, ca.SX]:
        """The blocks the dynamics and the torque law are composed of, at (q, delta, p)."""
        c2 = self.conv(xq, pp, delta=xd)
        out = {k: c2(self.block(k)) for k in ("S", "SMS", "bias", "Phi", "Phi_inv", "Phi_dot", "h")}
        out["SMS_inv"] = inv2_sx(out["SMS"])  # 2x2: cheaper here than factoring SymPy's inverse
        return out

    def block(self, name: str) -> sp.Matrix:
        """The derivation's quantity ``name`` in compact form."""
        return compact_block(self.D.model, name)

    def conv(self, q: ca.SX, p: ca.SX, qdot: ca.SX | None = None, delta: ca.SX | None = None,
             extra: dict | None = None) -> Converter:
        b: dict[sp.Symbol, ca.SX] = {sym: p[i] for i, sym in enumerate(self.D.model.params)}
        for i, sym in enumerate(s.q):
            b[sym] = q[i]
        c_ = p[0] / p[1]
        b[s.theta] = c_ * (q[2] - q[3])
        if qdot is not None:
            for i, sym in enumerate(s.qdot):
                b[sym] = qdot[i]
        if delta is not None:
            b[s.dphi_R], b[s.dphi_L] = delta[0], delta[1]
        if extra:
            b.update(extra)
        return Converter(b)


def _adder(funcs: dict[str, ca.Function], specs: dict[str, Spec], input_doc: dict[str, str] | None = None):
    """``add(name, ins, outs, equation, doc)``: build one function (with CSE) and record its spec."""
    docs = {**INPUT_DOC, **(input_doc or {})}

    def add(name: str, ins: list[tuple[str, ca.SX]], outs: list[tuple[str, ca.SX, str]],
            equation: str, doc: str) -> None:
        f = ca.Function(name, [v for _, v in ins], [v for _, v, _ in outs],
                        [n for n, _ in ins], [n for n, _, _ in outs], {"cse": True})
        funcs[name] = f
        specs[name] = Spec(name, equation, doc,
                           tuple((n, docs[n]) for n, _ in ins),
                           tuple((n, u) for n, _, u in outs))

    return add


def npid_sx(ee: ca.SX, ed: ca.SX, zz: ca.SX, ydd: ca.SX, g: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The nonlinear PID of eq. (62): v = yddot_d - k_p e - k_d edot - k_i z, dz/dt = atan(gamma e)."""
    kp, kd, ki, gam = g[0:2], g[2:4], g[4:6], g[6:8]
    vv = ydd - kp * ee - kd * ed - ki * zz
    return vv, ca.atan(gam * ee)


def build(D: Derivation, controllers: tuple[Derivation, ...] = ()) -> tuple[dict[str, ca.Function], dict[str, Spec]]:
    """All generated functions of one model (the plant), with their metadata, in a fixed order.

    The closed loop is built with the controller on the same model, and once more for each
    model in ``controllers`` (suffix ``_ctrl_<model>``): a controller designed on one model
    running on a plant of another.
    """
    if D.model.has_arm:
        from . import whole_body

        return whole_body.build(D)
    if not D.model.constrained:
        return build_free(D, controllers)
    B = _Builder(D)
    funcs: dict[str, ca.Function] = {}
    specs: dict[str, Spec] = {}
    add = _adder(funcs, specs)

    q = ca.SX.sym("q", 4)
    qdot = ca.SX.sym("qdot", 4)
    p = B.p
    x = ca.SX.sym("x", 6)
    delta = ca.SX.sym("delta", 2)
    tau = ca.SX.sym("tau", 2)
    v = ca.SX.sym("v", 2)

    cv = B.conv(q, p, qdot=qdot)
    add("kinetic_energy", [("q", q), ("qdot", qdot), ("p", p)], [("K", cv(B.block("K")), "J")],
        D.model.equation, f"kinetic energy K(q, qdot): {D.model.description}")
    cv = B.conv(q, p)
    add("mass_matrix", [("q", q), ("p", p)], [("M", cv(B.block("M")), "SI, 4x4")],
        "(44)", "inertia matrix M(q) = d^2 K / d qdot^2")
    cv = B.conv(q, p, qdot=qdot)
    add("coriolis", [("q", q), ("qdot", qdot), ("p", p)], [("C", cv(B.block("C")), "N, N, N m, N m")],
        "(44)", "velocity terms C(q, qdot) of the Euler-Lagrange equations")
    cv = B.conv(q, p)
    add("constraint_matrix", [("q", q), ("p", p)], [("A", cv(B.block("A")), "2x4")],
        "(38)", "reduced constraint matrix A(q), A qdot = 0, A S = 0 (corrected eq. 38)")
    add("null_space", [("q", q), ("p", p)], [("S", cv(B.block("S")), "4x2")],
        "(45)", "null-space basis S(q) of A(q): qdot = S delta")
    add("reduced_inertia", [("q", q), ("p", p)], [("SMS", cv(B.block("SMS")), "kg m^2, 2x2")],
        "(48)", "reduced inertia S^T M S")

    blocks = B.blocks

    def state_rate(bl: dict[str, ca.SX], dl: ca.SX, tt: ca.SX) -> ca.SX:
        """(49): xdot = [S delta; (S^T M S)^-1 (tau - n)]."""
        return ca.vertcat(ca.mtimes(bl["S"], dl), ca.mtimes(bl["SMS_inv"], tt - bl["bias"]))

    def torque_for(bl: dict[str, ca.SX], dl: ca.SX, vv: ca.SX) -> ca.SX:
        """(57), (60): tau = n + S^T M S Phi^-1 (v - dPhi/dt delta)."""
        u = ca.mtimes(bl["Phi_inv"], vv - ca.mtimes(bl["Phi_dot"], dl))
        return bl["bias"] + ca.mtimes(bl["SMS"], u)

    def fd(xx: ca.SX, tt: ca.SX, pp: ca.SX) -> ca.SX:
        return state_rate(blocks(xx[:4], xx[4:], pp), xx[4:], tt)

    def torque_law(xx: ca.SX, vv: ca.SX, pp: ca.SX) -> ca.SX:
        return torque_for(blocks(xx[:4], xx[4:], pp), xx[4:], vv)

    add("forward_dynamics", [("x", x), ("tau", tau), ("p", p)], [("xdot", fd(x, tau, p), "SI")],
        "(49)-(50)", "state-space dynamics xdot = [S delta; rho + (S^T M S)^-1 tau]")
    add("output", [("q", q), ("p", p)], [("y", cv(B.block("h")), "m")],
        "(51)", "front point y = h(q) = [x_F, y_F]")
    add("decoupling_matrix", [("q", q), ("p", p)], [("Phi", cv(B.block("Phi")), "m/rad, 2x2")],
        "(53)", "decoupling matrix Phi = J_h S (corrected eq. 53)")
    cvd = B.conv(q, p, delta=delta)
    add("decoupling_matrix_dot", [("q", q), ("delta", delta), ("p", p)],
        [("Phi_dot", cvd(B.block("Phi_dot")), "m/(rad s), 2x2")],
        "(54)", "dPhi/dt along qdot = S delta")
    add("torque_law", [("x", x), ("v", v), ("p", p)], [("tau", torque_law(x, v, p), "N m")],
        "(57), (60)", "torque that gives yddot = v: tau = n + S^T M S Phi^-1 (v - dPhi/dt delta)")

    # --- extras ---------------------------------------------------------------------------
    cvd = B.conv(q, p, delta=delta)
    add("wheel_kinematics", [("delta", delta), ("p", p)],
        [("V", cvd(wheel_kinematics() * s.delta), "m/s, rad/s")],
        "(11)", "[V_G, omega] from the wheel rates (corrected eq. 11)")
    add("body_kinematics", [("q", q), ("delta", delta), ("p", p)],
        [("G_dot", cvd(body_kinematics() * s.delta), "m/s, m/s, rad/s")],
        "(12)", "[dx_G, dy_G, dtheta] from the wheel rates")
    add("front_point_kinematics", [("q", q), ("delta", delta), ("p", p)],
        [("F_dot", cvd(front_point_kinematics() * s.delta), "m/s, m/s, rad/s")],
        "(13)", "[dx_F, dy_F, dtheta] from the wheel rates")
    q5 = ca.SX.sym("q5", 5)
    c5 = Converter({**{sym: p[i] for i, sym in enumerate(D.model.params)},
                    **{sym: q5[i] for i, sym in enumerate(s.q5_G)}})
    add("constraint_matrix_5", [("q5", q5), ("p", p)], [("A5", c5(B.block("A5")), "3x5")],
        "(27)", "the three constraints (14), (22), (23) on q5 at G, A5 q5dot = 0")
    # lambda(x, tau, ddelta) with ddelta taken from the forward dynamics
    xdot_fd = fd(x, tau, p)
    dd = ca.SX.sym("dd", 2)
    cl2 = B.conv(x[:4], p, delta=x[4:], extra={s.tau_R: tau[0], s.tau_L: tau[1],
                                                 s.ddphi_R: dd[0], s.ddphi_L: dd[1]})
    lam_dd = cl2(B.block("lam"))
    lam_sx = ca.substitute(lam_dd, dd, xdot_fd[4:])
    add("constraint_forces", [("x", x), ("tau", tau), ("p", p)], [("lambda", lam_sx, "N")],
        "(44)", "Lagrange multipliers of M qddot + C = E tau - A^T lambda on the motion")

    # NPID, eq. (62)
    e = ca.SX.sym("e", 2)
    edot = ca.SX.sym("edot", 2)
    z = ca.SX.sym("z", 2)
    ydd_d = ca.SX.sym("ydd_d", 2)
    gains = ca.SX.sym("gains", 8)

    vv, zd = npid_sx(e, edot, z, ydd_d, gains)
    add("npid", [("e", e), ("edot", edot), ("z", z), ("ydd_d", ydd_d), ("gains", gains)],
        [("v", vv, "m/s^2"), ("zdot", zd, "rad")],
        "(62)", "nonlinear PID: v = yddot_d - k_p e - k_d edot - k_i z, dz/dt = atan(gamma e)")

    # closed loop: controller on its model p_ctrl, plant on p, perturbation eta as in (63)
    xi = ca.SX.sym("xi", 8)
    ref = ca.SX.sym("ref", 6)
    eta = ca.SX.sym("eta", 2)

    def closed_loop(xx: ca.SX, rr: ca.SX, et: ca.SX, g: ca.SX, pp: ca.SX, pc: ca.SX, Bc: _Builder):
        xs, zz = xx[:6], xx[6:]
        bc = Bc.blocks(xs[:4], xs[4:], pc)
        y = bc["h"]
        ydot = ca.mtimes(bc["Phi"], xs[4:])
        vv, zd = npid_sx(y - rr[0:2], ydot - rr[2:4], zz, rr[4:6], g)
        tq = torque_for(bc, xs[4:], vv)
        bp = blocks(xs[:4], xs[4:], pp)
        # eta enters as an output acceleration (63): the plant torque that adds eta to yddot
        t_eta = ca.mtimes(bp["SMS"], ca.mtimes(bp["Phi_inv"], et))
        return ca.vertcat(state_rate(bp, xs[4:], tq + t_eta), zd), tq, y

    ref3 = ca.SX.sym("ref3", 18)
    eta3 = ca.SX.sym("eta3", 6)
    hh = ca.SX.sym("h")
    for Dc in (D, *(c for c in controllers if c.model.name != D.model.name and c.model.constrained)):
        suffix = "" if Dc is D else f"_ctrl_{Dc.model.name}"
        Bc = B if Dc is D else _Builder(Dc)
        p_ctrl = ca.SX.sym("p_ctrl", len(Dc.model.params))
        who = "" if Dc is D else f" (controller on the {Dc.model.name} model)"
        xid, tq, _ = closed_loop(xi, ref, eta, gains, p, p_ctrl, Bc)
        add(f"closed_loop{suffix}", [("xi", xi), ("ref", ref), ("eta", eta), ("gains", gains), ("p", p), ("p_ctrl", p_ctrl)],
            [("xi_dot", xid, "SI"), ("tau", tq, "N m")],
            "(49), (60)-(63)", "closed-loop right-hand side: plant (49) under the NPID (62) and torque law (60), "
            "perturbed by eta (63)" + who)
        add_rk4_step(add, funcs, suffix, (xi, ref3, eta3, gains, p, p_ctrl, hh), 4, "(49), (60)-(63)",
                     "one classical RK4 step of closed_loop; tau and y at the step's start" + who)
    # matched: the controller's model is the plant's, one parameter vector; the plant's and the
    # controller's blocks (M, Phi, the bias, ...) are then the same subexpressions, shared by CSE
    xid, tq, y = closed_loop(xi, ref, eta, gains, p, p, B)
    add("closed_loop_matched", [("xi", xi), ("ref", ref), ("eta", eta), ("gains", gains), ("p", p)],
        [("xi_dot", xid, "SI"), ("tau", tq, "N m"), ("y", y, "m, F = h(q), eq. (51)")],
        "(49), (60)-(63)", "closed_loop with p_ctrl = p (the controller knows the plant): one parameter "
        "vector, the common subexpressions of plant and controller shared")
    return funcs, specs


def add_rk4_step(add, funcs: dict[str, ca.Function], suffix: str, inputs: tuple, nq: int, equation: str,
                 doc: str) -> None:
    """``rk4_step<suffix>``: one RK4 step of ``closed_loop<suffix>`` (:func:`rk4_sx`), with the
    controller's torque and the plant's F (its first ``nq`` states) at the step's start."""
    xi, ref3, eta3, gains, p, pc, hh = inputs
    xn, tau0 = rk4_sx(funcs[f"closed_loop{suffix}"], *inputs)
    y0 = funcs["output"](xi[:nq], p)
    add(f"rk4_step{suffix}", [("xi", xi), ("ref3", ref3), ("eta3", eta3), ("gains", gains), ("p", p), ("p_ctrl", pc), ("h", hh)],
        [("xi_next", xn, "SI"), ("tau", tau0, "N m, the controller's torque at xi"), ("y", y0, "m, the plant's F at xi")],
        equation, doc)


def rk4_sx(f_cl: ca.Function, xi: ca.SX, ref3: ca.SX, eta3: ca.SX, gains: ca.SX, p: ca.SX, pc: ca.SX,
           hh: ca.SX) -> tuple[ca.SX, ca.SX]:
    """One classical RK4 step of the closed loop ``f_cl``, its inputs at t, t + h/2, t + h; also
    the controller's torque at the step's start."""
    nr, ne = ref3.size1() // 3, eta3.size1() // 3
    stage = [(ref3[nr * k:nr * k + nr], eta3[ne * k:ne * k + ne]) for k in range(3)]
    k1, tau0 = f_cl(xi, *stage[0], gains, p, pc)
    k2 = f_cl(xi + hh / 2 * k1, *stage[1], gains, p, pc)[0]
    k3 = f_cl(xi + hh / 2 * k2, *stage[1], gains, p, pc)[0]
    k4 = f_cl(xi + hh * k3, *stage[2], gains, p, pc)[0]
    return xi + hh / 6 * (k1 + 2 * k2 + 2 * k3 + k4), tau0


#: inputs of the unconstrained (skid-steer) model's functions
FREE_INPUT_DOC = {
    "q": "[x_G, y_G, theta, phi_R, phi_L] (m, m, rad, rad, rad), theta independent",
    "qdot": "dq/dt (m/s, m/s, rad/s, rad/s, rad/s)",
    "x": "[q; qdot] (10)",
    "p": "parameter vector [r, L, f_G, d, m_c, m_w, m_m, I_c, I_w, a, I_wz, mu, v_s] (SI)",
    "xi": "closed-loop state [x; controller state]: [x; z] (12), [x; s] (17) under the skid-steer controller",
    "xi0": "initial closed-loop state [x; controller state]",
    "s": "controller state [z1, z2, u_r, omega_r, i_u, i_omega, x0] (rad s, rad s, m/s, rad/s, m, rad, m)",
    "p_ctrl": "the controller's model parameters (SI), that model's layout",
}


def friction_sx(D, c2: Converter, slip: sp.Matrix, N: sp.Matrix, pp: ca.SX) -> dict[str, ca.SX]:
    """The contact of an unconstrained model on SX at the state bound in ``c2``: each wheel's slip,
    normal load and regularized Coulomb force (the law of ``derive.contact.friction_forces``) and
    their generalized force ``Q = sum J_i^T F_i``."""
    params = D.model.params
    slip_, N_ = c2(slip), c2(N)
    F = ca.SX(2, slip_.size2())
    for i in range(slip_.size2()):
        den = ca.sqrt(slip_[0, i] ** 2 + slip_[1, i] ** 2 + pp[params.index(s.v_s)] ** 2)
        F[:, i] = -pp[params.index(s.mu)] * N_[i] * slip_[:, i] / den
    Q = ca.SX.zeros(len(D.model.q))
    for i, Ji in enumerate(D.contact.J):
        Q += ca.mtimes(c2(Ji).T, F[:, i])
    return {"slip": slip_, "N": N_, "F": F, "Q": Q}


def controller_state(x: ca.SX, pc: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The constrained models' coordinates from a measured skid-steer state: ``q_c = [x_G, y_G,
    phi_R', phi_L']`` with the mean wheel angle kept and ``c (phi_R' - phi_L') = theta`` (the
    measured heading, not the wheels'), and the measured wheel rates ``delta``."""
    c_ = pc[0] / pc[1]
    mean = (x[3] + x[4]) / 2
    qc = ca.vertcat(x[0], x[1], mean + x[2] / (2 * c_), mean - x[2] / (2 * c_))
    return qc, x[8:10]


def build_free(D, controllers: tuple[Derivation, ...] = ()) -> tuple[dict[str, ca.Function], dict[str, Spec]]:
    """All generated functions of an unconstrained model with friction (``skid_steer``).

    ``M qddot + C = E tau + Q(q, qdot)``, with ``Q`` the friction's generalized force by virtual
    work; the state is ``x = [q; qdot]`` (10). A controller designed on a constrained model
    runs on it through :func:`controller_state`; its NPID is fed with the measured rate of F.
    """
    funcs: dict[str, ca.Function] = {}
    specs: dict[str, Spec] = {}
    add = _adder(funcs, specs, FREE_INPUT_DOC)
    nq = len(s.q_free)
    model = D.model
    q = ca.SX.sym("q", nq)
    qdot = ca.SX.sym("qdot", nq)
    x = ca.SX.sym("x", 2 * nq)
    tau = ca.SX.sym("tau", 2)
    p = ca.SX.sym("p", len(model.params))

    def conv(qq: ca.SX, pp: ca.SX, qd: ca.SX | None = None) -> Converter:
        b: dict[sp.Symbol, ca.SX] = {sym: pp[i] for i, sym in enumerate(model.params)}
        b[s.g0] = ca.SX(s.G0_VALUE)
        b.update({sym: qq[i] for i, sym in enumerate(s.q_free)})
        if qd is not None:
            b.update({sym: qd[i] for i, sym in enumerate(s.qdot_free)})
        return Converter(b)

    def blk(name: str):
        return compact_free(model, name)

    cv = conv(q, p, qdot)
    add("kinetic_energy", [("q", q), ("qdot", qdot), ("p", p)], [("K", cv(blk("K")), "J")],
        model.equation, f"kinetic energy K(q, qdot): {model.description}")
    add("mass_matrix", [("q", q), ("p", p)], [("M", conv(q, p)(blk("M")), "SI, 5x5")],
        "(44)", "inertia matrix M(q) = d^2 K / d qdot^2 (theta independent)")
    add("coriolis", [("q", q), ("qdot", qdot), ("p", p)], [("C", cv(blk("C")), "N, N, N m, N m, N m")],
        "(44)", "velocity terms C(q, qdot) of the Euler-Lagrange equations")

    def contact_sx(xx: ca.SX, pp: ca.SX) -> dict[str, ca.SX]:
        return friction_sx(D, conv(xx[:nq], pp, xx[nq:]), blk("slip"), blk("N"), pp)

    ct = contact_sx(x, p)
    add("friction_forces", [("x", x), ("p", p)],
        [("F", ct["F"], "N, 2x4: [F_x; F_y] of wheels RF, RR, LF, LR, body frame"),
         ("slip", ct["slip"], "m/s, 2x4: [s_x; s_y] of each wheel's contact, body frame"),
         ("N", ct["N"], "N, normal load of each wheel"),
         ("Q", ct["Q"], "generalized friction force (N, N, N m, N m, N m), by virtual work")],
        "skid-steer", "regularized Coulomb friction F = -mu N s / sqrt(|s|^2 + v_s^2) at each wheel")

    slip_speed = ca.sqrt(ct["slip"][0, :] ** 2 + ct["slip"][1, :] ** 2).T
    add("slip_speeds", [("x", x), ("p", p)], [("slip", slip_speed, "m/s, |s| of wheels RF, RR, LF, LR")],
        "skid-steer", "each wheel's slip speed |s| (the CSV's slip columns)")
    fs = funcs["slip_speeds"]
    funcs["slip_speeds_chunk"] = fs.map("slip_speeds_chunk", "serial", CHUNK, [1], [])
    specs["slip_speeds_chunk"] = Spec("slip_speeds_chunk", "skid-steer", f"slip_speeds on {CHUNK} states at once",
                                      (("X", f"states (10 x {CHUNK})"), ("p", FREE_INPUT_DOC["p"])),
                                      (("SLIP", f"m/s, 4 x {CHUNK}"),))

    def accel(xx: ca.SX, tt: ca.SX, pp: ca.SX, extra: ca.SX | None = None) -> ca.SX:
        c2 = conv(xx[:nq], pp, xx[nq:])
        rhs = ca.mtimes(c2(D.E), tt) + contact_sx(xx, pp)["Q"] - c2(blk("C"))
        if extra is not None:
            rhs = rhs + extra
        return ca.mtimes(c2(blk("M_inv")), rhs)

    def fd(xx: ca.SX, tt: ca.SX, pp: ca.SX, extra: ca.SX | None = None) -> ca.SX:
        return ca.vertcat(xx[nq:], accel(xx, tt, pp, extra))

    add("forward_dynamics", [("x", x), ("tau", tau), ("p", p)], [("xdot", fd(x, tau, p), "SI")],
        "(31), no constraints", "xdot = [qdot; M^-1 (E tau + Q_friction - C)]")
    add("output", [("q", q), ("p", p)], [("y", conv(q, p)(blk("h")), "m")],
        "(51)", "front point y = h(q) = [x_F, y_F]")
    add("output_rate", [("q", q), ("qdot", qdot), ("p", p)], [("ydot", cv(blk("h_dot")), "m/s")],
        "(52)", "velocity of the front point, dh/dq qdot")

    def eta_force(xs: ca.SX, et: ca.SX) -> ca.SX:
        """eta of (63) on this plant: a horizontal force m eta at F (the force that would give the
        whole robot the acceleration eta), generalized by virtual work through dh/dq."""
        J_F = conv(xs[:nq], p)(D.J_h)
        m_p = p[model.params.index(s.m_c)] + 4 * p[model.params.index(s.m_w)] + p[model.params.index(s.m_m)]
        return ca.mtimes(J_F.T, m_p * et)

    # closed loops: a controller of a constrained model on this plant
    xi = ca.SX.sym("xi", 2 * nq + 2)
    ref = ca.SX.sym("ref", 6)
    eta = ca.SX.sym("eta", 2)
    gains = ca.SX.sym("gains", 8)
    z = ca.SX.sym("z", 2)
    ref3 = ca.SX.sym("ref3", 18)
    eta3 = ca.SX.sym("eta3", 6)
    hh = ca.SX.sym("h")
    for Dc in (c for c in controllers if c.model.constrained):
        suffix = f"_ctrl_{Dc.model.name}"
        Bc = _Builder(Dc)
        pc = ca.SX.sym("p_ctrl", len(Dc.model.params))
        # the measured F and its rate, on the controller's geometry (f_G)
        cm = Converter({**{sym: pc[i] for i, sym in enumerate(Dc.model.params) if sym in model.params},
                        **{sym: x[i] for i, sym in enumerate(s.q_free)},
                        **{sym: x[nq + i] for i, sym in enumerate(s.qdot_free)}})
        qc, dc = controller_state(x, pc)
        bc = Bc.blocks(qc, dc, pc)
        vv, zd = npid_sx(cm(blk("h")) - ref[0:2], cm(blk("h_dot")) - ref[2:4], z, ref[4:6], gains)
        u = ca.mtimes(bc["Phi_inv"], vv - ca.mtimes(bc["Phi_dot"], dc))
        tq = bc["bias"] + ca.mtimes(bc["SMS"], u)
        add(f"control{suffix}", [("x", x), ("z", z), ("ref", ref), ("gains", gains), ("p_ctrl", pc)],
            [("tau", tq, "N m"), ("zdot", zd, "rad")],
            "(57), (60), (62)", f"the {Dc.model.name} model's NPID and torque law on a measured skid-steer state "
            "(heading measured, NPID on the measured rate of F)")
        f_ctl = funcs[f"control{suffix}"]
        xs, zz = xi[:2 * nq], xi[2 * nq:]
        t_c, z_d = f_ctl(xs, zz, ref, gains, pc)
        add(f"closed_loop{suffix}", [("xi", xi), ("ref", ref), ("eta", eta), ("gains", gains), ("p", p), ("p_ctrl", pc)],
            [("xi_dot", ca.vertcat(fd(xs, t_c, p, eta_force(xs, eta)), z_d), "SI"), ("tau", t_c, "N m")],
            "(31), (60)-(63)", f"skid-steer plant under the {Dc.model.name} controller, eta as a force m eta at F")
        add_rk4_step(add, funcs, suffix, (xi, ref3, eta3, gains, p, pc, hh), nq, "(31), (60)-(63)",
                     f"one classical RK4 step of closed_loop{suffix}; tau and y at the step's start")

    # the model's own controller (derive/skid_control.py): friction-aware, torque-limited
    from . import skid_control as sc

    n_s = len(sc.STATE)
    sv = ca.SX.sym("s", n_s)
    pc = ca.SX.sym("p_ctrl", len(model.params) + len(sc.EXTRA))
    t_c, s_d = sc.controller(D, x, sv, ref, gains, pc, npid_sx)
    add("control", [("x", x), ("s", sv), ("ref", ref), ("gains", gains), ("p_ctrl", pc)],
        [("tau", t_c, "N m, clamped to +-tau_max"), ("s_dot", s_d, "rate of the controller state s")],
        "(62), skid-steer", "the skid-steer controller: NPID (62) on F, F linearized with the ICR offset, "
        "body-velocity loop with friction feed-forward, torque and wheel-speed limits, anti-windup")
    add("control_init", [("x", x), ("p_ctrl", pc)], [("s", sc.initial_state(D, x, pc), "controller state")],
        "skid-steer", "the controller's state at the measured state x (at rest: no integral, x0 at the mass centre)")
    f_ctl = funcs["control"]
    xi = ca.SX.sym("xi", 2 * nq + n_s)
    xs, ss = xi[:2 * nq], xi[2 * nq:]
    t_c, s_d = f_ctl(xs, ss, ref, gains, pc)
    add("closed_loop", [("xi", xi), ("ref", ref), ("eta", eta), ("gains", gains), ("p", p), ("p_ctrl", pc)],
        [("xi_dot", ca.vertcat(fd(xs, t_c, p, eta_force(xs, eta)), s_d), "SI"), ("tau", t_c, "N m")],
        "(31), (62), skid-steer", "skid-steer plant under its own controller, eta as a force m eta at F")
    add_rk4_step(add, funcs, "", (xi, ref3, eta3, gains, p, pc, hh), nq, "(31), (62), skid-steer",
                 "one classical RK4 step of closed_loop; tau and y at the step's start")
    return funcs, specs


#: the unconstrained model's blocks and their compact forms
_FREE_FACTOR = ("M", "M_inv", "C", "h", "h_dot")


@lru_cache(maxsize=None)
def compact_free(model: Model, name: str):
    D = derive(model)
    if name in ("slip", "N"):
        expr = getattr(D.contact, name)
    else:
        expr = getattr(D, name)
    return compact(expr, sp.factor if name in _FREE_FACTOR or name == "N" else sp.factor_terms)
