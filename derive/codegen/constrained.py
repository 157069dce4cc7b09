"""The functions of a constrained model, from its derivation (``derive.core.constrained``).

Each function gets named inputs and outputs. The blocks of the derivation (S, S^T M S, its
inverse, the bias n, Phi, Phi^-1, dPhi/dt) are converted once per function and composed in SX
exactly as the paper composes them, so the generated graph stays small; tests check every
composed function against the corresponding SymPy expression.

In order: the plant's functions (through the torque law), the functions the model's constraints
add, the constraint forces, then each of the model's controllers (``Model.controllers``).
"""

from __future__ import annotations

import casadi as ca
import sympy as sp

from ..core import symbols as s
from ..core.pipeline import derive
from ..core.sym2casadi import Converter
from .spec import Spec, adder, compact, input_docs

#: blocks whose entries are large sums: pulled-out common factors are enough (factoring is slow)
_TERMS_ONLY = ("K", "lam")


#: the blocks the functions are converted from
BLOCKS = ("K", "M", "C", "A", "S", "SMS", "bias", "Phi", "Phi_inv", "Phi_dot", "h", "lam")
_COMPACT: dict[tuple, sp.Matrix | sp.Expr] = {}


def compact_block(model, name: str) -> sp.Matrix | sp.Expr:
    """The quantity ``name`` of the model's derivation in compact form, computed once."""
    key = (model, name)
    if key not in _COMPACT:
        _COMPACT[key] = compact(getattr(derive(model), name), sp.factor_terms if name in _TERMS_ONLY else sp.factor)
    return _COMPACT[key]


def prepare(model) -> None:
    """Every block in compact form, once (``derive.core.pipeline``: before the processes that
    build the models are forked; the functions of every model its controller runs on use them)."""
    for name in BLOCKS:
        compact_block(model, name)


def inv2_sx(A: ca.SX) -> ca.SX:
    """Closed-form inverse of a 2x2 SX matrix."""
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    return ca.vertcat(ca.horzcat(A[1, 1], -A[0, 1]), ca.horzcat(-A[1, 0], A[0, 0])) / det


class Blocks:
    """Binds the SymPy symbols of one constrained derivation to SX inputs and converts its blocks."""

    def __init__(self, D):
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
        params = self.D.model.params
        b: dict[sp.Symbol, ca.SX] = {sym: p[i] for i, sym in enumerate(params)}
        for i, sym in enumerate(s.q):
            b[sym] = q[i]
        c_ = p[params.index(s.r)] / p[params.index(s.L)]
        b[s.theta] = c_ * (q[2] - q[3])
        if qdot is not None:
            for i, sym in enumerate(s.qdot):
                b[sym] = qdot[i]
        if delta is not None:
            b[s.dphi_R], b[s.dphi_L] = delta[0], delta[1]
        if extra:
            b.update(extra)
        return Converter(b)


def state_rate(bl: dict[str, ca.SX], dl: ca.SX, tt: ca.SX) -> ca.SX:
    """(49): xdot = [S delta; (S^T M S)^-1 (tau - n)]."""
    return ca.vertcat(ca.mtimes(bl["S"], dl), ca.mtimes(bl["SMS_inv"], tt - bl["bias"]))


def torque_for(bl: dict[str, ca.SX], dl: ca.SX, vv: ca.SX) -> ca.SX:
    """(57), (60): tau = n + S^T M S Phi^-1 (v - dPhi/dt delta)."""
    u = ca.mtimes(bl["Phi_inv"], vv - ca.mtimes(bl["Phi_dot"], dl))
    return bl["bias"] + ca.mtimes(bl["SMS"], u)


class Context:
    """What a constrained model's hooks build on: its derivation and blocks, the other models'
    derivations, the functions so far and the adder, and the common SX inputs."""

    def __init__(self, D, others: tuple):
        self.D, self.model, self.others = D, D.model, others
        self.B = Blocks(D)
        self._syms: dict[tuple[str, int], ca.SX] = {}
        self.funcs: dict[str, ca.Function] = {}
        self.specs: dict[str, Spec] = {}
        self.add = adder(self.funcs, self.specs, input_docs(D.model))
        self.p = self.B.p
        self.q = ca.SX.sym("q", 4)
        self.qdot = ca.SX.sym("qdot", 4)
        self.x = ca.SX.sym("x", 6)
        self.delta = ca.SX.sym("delta", 2)
        self.tau = ca.SX.sym("tau", 2)
        self.v = ca.SX.sym("v", 2)

    def sym(self, name: str, n: int) -> ca.SX:
        """The SX input ``name`` of size ``n`` that the model's controllers share (one per build)."""
        key = (name, n)
        if key not in self._syms:
            self._syms[key] = ca.SX.sym(name, n)
        return self._syms[key]

    def fd(self, xx: ca.SX, tt: ca.SX, pp: ca.SX) -> ca.SX:
        """The forward dynamics (49) at the state ``xx``."""
        return state_rate(self.B.blocks(xx[:4], xx[4:], pp), xx[4:], tt)

    def torque_law(self, xx: ca.SX, vv: ca.SX, pp: ca.SX) -> ca.SX:
        return torque_for(self.B.blocks(xx[:4], xx[4:], pp), xx[4:], vv)


def build_constrained(D, others: tuple = ()) -> tuple[dict[str, ca.Function], dict[str, Spec]]:
    """All generated functions of one constrained model (the plant), with their metadata, in a
    fixed order. ``others``: the other models' derivations, for controllers designed on them."""
    ctx = Context(D, others)
    B, add, model = ctx.B, ctx.add, D.model
    q, qdot, p, x, delta, tau, v = ctx.q, ctx.qdot, ctx.p, ctx.x, ctx.delta, ctx.tau, ctx.v

    cv = B.conv(q, p, qdot=qdot)
    add("kinetic_energy", [("q", q), ("qdot", qdot), ("p", p)], [("K", cv(B.block("K")), "J")],
        model.equation, f"kinetic energy K(q, qdot): {model.description}")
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
    add("forward_dynamics", [("x", x), ("tau", tau), ("p", p)], [("xdot", ctx.fd(x, tau, p), "SI")],
        "(49)-(50)", "state-space dynamics xdot = [S delta; rho + (S^T M S)^-1 tau]")
    add("output", [("q", q), ("p", p)], [("y", cv(B.block("h")), "m")],
        "(51)", "front point y = h(q) = [x_F, y_F]")
    add("decoupling_matrix", [("q", q), ("p", p)], [("Phi", cv(B.block("Phi")), "m/rad, 2x2")],
        "(53)", "decoupling matrix Phi = J_h S (corrected eq. 53)")
    cvd = B.conv(q, p, delta=delta)
    add("decoupling_matrix_dot", [("q", q), ("delta", delta), ("p", p)],
        [("Phi_dot", cvd(B.block("Phi_dot")), "m/(rad s), 2x2")],
        "(54)", "dPhi/dt along qdot = S delta")
    add("torque_law", [("x", x), ("v", v), ("p", p)], [("tau", ctx.torque_law(x, v, p), "N m")],
        "(57), (60)", "torque that gives yddot = v: tau = n + S^T M S Phi^-1 (v - dPhi/dt delta)")

    model.constraints.functions(ctx)

    # lambda(x, tau, ddelta) with ddelta taken from the forward dynamics
    xdot_fd = ctx.fd(x, tau, p)
    dd = ca.SX.sym("dd", 2)
    cl2 = B.conv(x[:4], p, delta=x[4:], extra={s.tau_R: tau[0], s.tau_L: tau[1],
                                                 s.ddphi_R: dd[0], s.ddphi_L: dd[1]})
    lam_dd = cl2(B.block("lam"))
    lam_sx = ca.substitute(lam_dd, dd, xdot_fd[4:])
    add("constraint_forces", [("x", x), ("tau", tau), ("p", p)], [("lambda", lam_sx, "N")],
        "(44)", "Lagrange multipliers of M qddot + C = E tau - A^T lambda on the motion")

    for controller in model.controllers:
        controller(ctx)
    return ctx.funcs, ctx.specs


build_constrained.prepare = prepare

__all__ = ["Blocks", "Context", "build_constrained", "compact_block", "inv2_sx", "state_rate", "torque_for"]
