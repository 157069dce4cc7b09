"""The paper's controller: the nonlinear PID of eq. (62) on the front point F and the torque law
(57), (60) that linearizes the output; its closed loops on a constrained plant, eq. (63)."""

from __future__ import annotations

import casadi as ca

from ...codegen.constrained import Blocks, state_rate, torque_for
from ...codegen.rk4 import add_rk4_step
from ...core.constrained import Derivation

#: gains vector layout of the NPID, eq. (62)
GAIN_NAMES = ("k_p1", "k_p2", "k_d1", "k_d2", "k_i1", "k_i2", "gamma1", "gamma2")


def npid_sx(ee: ca.SX, ed: ca.SX, zz: ca.SX, ydd: ca.SX, g: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The nonlinear PID of eq. (62): v = yddot_d - k_p e - k_d edot - k_i z, dz/dt = atan(gamma e)."""
    kp, kd, ki, gam = g[0:2], g[2:4], g[4:6], g[6:8]
    vv = ydd - kp * ee - kd * ed - ki * zz
    return vv, ca.atan(gam * ee)


def has_torque_law(D) -> bool:
    """A derivation a torque law (57), (60) can be designed on: a constrained one."""
    return isinstance(D, Derivation)


def npid_torque_law(ctx) -> None:
    """``npid``; the closed loop under the NPID and the torque law designed on the plant's model
    and on each other constrained model (suffix ``_ctrl_<model>``), each with its RK4 step; and
    the matched closed loop (one parameter vector)."""
    add, funcs, B, D, p = ctx.add, ctx.funcs, ctx.B, ctx.D, ctx.p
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

    def closed_loop(xx: ca.SX, rr: ca.SX, et: ca.SX, g: ca.SX, pp: ca.SX, pc: ca.SX, Bc: Blocks):
        xs, zz = xx[:6], xx[6:]
        bc = Bc.blocks(xs[:4], xs[4:], pc)
        y = bc["h"]
        ydot = ca.mtimes(bc["Phi"], xs[4:])
        vv, zd = npid_sx(y - rr[0:2], ydot - rr[2:4], zz, rr[4:6], g)
        tq = torque_for(bc, xs[4:], vv)
        bp = B.blocks(xs[:4], xs[4:], pp)
        # eta enters as an output acceleration (63): the plant torque that adds eta to yddot
        t_eta = ca.mtimes(bp["SMS"], ca.mtimes(bp["Phi_inv"], et))
        return ca.vertcat(state_rate(bp, xs[4:], tq + t_eta), zd), tq, y

    ref3 = ca.SX.sym("ref3", 18)
    eta3 = ca.SX.sym("eta3", 6)
    hh = ca.SX.sym("h")
    for Dc in (D, *(c for c in ctx.others if c.model.name != D.model.name and has_torque_law(c))):
        suffix = "" if Dc is D else f"_ctrl_{Dc.model.name}"
        Bc = B if Dc is D else Blocks(Dc)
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


__all__ = ["GAIN_NAMES", "npid_sx", "has_torque_law", "npid_torque_law"]
