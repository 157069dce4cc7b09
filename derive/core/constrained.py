"""The constrained reduction: from a model's kinetic energy and constraints to the torque law,
eqs. (29)-(61).

:func:`derive_constrained` runs every step once and returns a :class:`Derivation` holding each
quantity, named after it. The constraints are the model's (``Model.constraints``: ``A(q)`` and a
basis ``S(q)`` of its null space) on ``q = [x_G, y_G, phi_R, phi_L]`` with the heading
``theta = c (phi_R - phi_L)`` (:mod:`derive.core.symbols`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import sympy as sp

from . import dimensions as dm
from .lagrange import coriolis, input_matrix, inverse_2x2, mass_matrix
from .simplify import canon, canon_matrix
from .symbols import ddelta, ddt, delta, jacobian_q, qdot, r, tau, v


def on_constraints(expr: sp.Matrix | sp.Expr, S: sp.Matrix) -> sp.Matrix | sp.Expr:
    """Substitute qdot = S delta, eq. (46)."""
    qd = S * delta
    return expr.xreplace({qdot[0]: qd[0], qdot[1]: qd[1]})


@dataclass(frozen=True)
class Derivation:
    """Every derived quantity of one constrained model (SymPy expressions in :mod:`derive.core.symbols`)."""

    model: Any  # derive.core.model.Model
    K: sp.Expr  # (39)
    M: sp.Matrix  # (44)
    C: sp.Matrix  # (44)
    E: sp.Matrix  # (44)
    A: sp.Matrix  # (38)
    S: sp.Matrix  # (45)
    S_dot: sp.Matrix  # dS/dt along qdot = S delta
    SMS: sp.Matrix  # S^T M S, (48)
    SMS_inv: sp.Matrix
    bias: sp.Matrix  # n = S^T (M Sdot delta + C), (48)/(60)
    h: sp.Matrix  # (51)
    J_h: sp.Matrix  # (52)
    Phi: sp.Matrix  # (53)
    Phi_det: sp.Expr
    Phi_inv: sp.Matrix
    Phi_dot: sp.Matrix  # (54)
    lam: sp.Matrix  # the Lagrange multipliers eliminated from (44)

    # The composed quantities below are not needed to generate code (it composes the blocks
    # above in CasADi); they are derived on first use, for the tests and the docs.
    @cached_property
    def rho(self) -> sp.Matrix:
        """rho = -(S^T M S)^-1 n, eq. (50)."""
        return canon_matrix(-self.SMS_inv * self.bias)

    @cached_property
    def xdot(self) -> sp.Matrix:
        """xdot = [S delta; rho + (S^T M S)^-1 tau], eq. (49)."""
        return sp.Matrix.vstack(self.S * delta, canon_matrix(self.rho + self.SMS_inv * tau))

    @cached_property
    def u_law(self) -> sp.Matrix:
        """u = Phi^-1 (v - Phi_dot delta), eq. (57)."""
        return canon_matrix(self.Phi_inv * (v - self.Phi_dot * delta))

    @cached_property
    def torque(self) -> sp.Matrix:
        """tau = n + S^T M S u, eq. (60) with (57)."""
        return canon_matrix(self.bias + self.SMS * self.u_law)

    @property
    def ydd(self) -> sp.Matrix:
        """yddot = Phi_dot delta + Phi ddelta, eq. (54)."""
        return self.Phi_dot * delta + self.Phi * ddelta

    def unit_checks(self, name: str) -> list[dm.Check]:
        """Every derived quantity and its expected dimension (``derive.units``)."""
        q = [dm.dim_of_symbol(c) for c in self.model.q]
        out = _energy_checks(name, self, q)
        out += dm.check_matrix(f"{name}: A", self.A, lambda i, j: dm.sub(dm.LENGTH, q[j]))
        out += dm.check_matrix(f"{name}: S", self.S, lambda i, j: q[i])
        out += dm.check_matrix(f"{name}: S^T M S", self.SMS, dm.INERTIA)
        out += dm.check_matrix(f"{name}: bias n", self.bias, dm.TORQUE)
        out += dm.check_matrix(f"{name}: Phi", self.Phi, dm.LENGTH)
        out += dm.check_matrix(f"{name}: Phi_dot", self.Phi_dot, dm.SPEED)
        out += dm.check_matrix(f"{name}: lambda", self.lam, dm.FORCE)
        out += dm.check_matrix(f"{name}: torque law", self.torque, dm.TORQUE)
        return out


def _energy_checks(name: str, D, q: list) -> list[dm.Check]:
    """K, M, C and h of any derivation."""
    gen_force = [dm.sub(dm.ENERGY, qi) for qi in q]  # [Q_i] = [K] / [q_i]
    out = [dm.check_entry(f"{name}: K", "", D.K, dm.ENERGY)]
    out += dm.check_matrix(f"{name}: M", D.M, lambda i, j: dm.sub(dm.sub(dm.INERTIA, q[i]), q[j]))
    out += dm.check_matrix(f"{name}: C", D.C, lambda i, j: gen_force[i])
    out += dm.check_matrix(f"{name}: h", D.h, dm.LENGTH)
    return out


def derive_constrained(model) -> Derivation:
    """The reduction of ``model`` (a :class:`derive.core.model.Model`) onto its constraints."""
    K = model.kinetic_energy()
    M = mass_matrix(K)
    C = coriolis(K)
    E = input_matrix(model.actuated)
    A = model.constraints.matrix()
    S = model.constraints.null_space()
    S_dot = canon_matrix(on_constraints(ddt(S), S))
    SMS = canon_matrix(S.T * M * S)
    SMS_inv = canon_matrix(inverse_2x2(SMS))
    bias = canon_matrix(on_constraints(S.T * (M * S_dot * delta + C), S))
    h = model.output()
    J_h = jacobian_q(h)
    Phi = canon_matrix(J_h * S)
    Phi_det = sp.factor(canon(Phi.det()))
    Phi_inv = canon_matrix(inverse_2x2(Phi))
    Phi_dot = canon_matrix(on_constraints(ddt(Phi), S))
    # lambda from (44): A^T lambda = E tau - M qddot - C on the constrained motion. The right side
    # lies in the range of A^T, so any left inverse of A^T recovers lambda exactly; the weight
    # W = diag(1, 1, 1/r^2, 1/r^2) makes (A W A^T)^-1 A W dimensionally consistent (A's x, y
    # columns are dimensionless, its wheel columns lengths): the units pass (derive/units.py)
    # flags the unweighted (A A^T)^-1 A, which adds 1 to r^2.
    qdd = S * ddelta + S_dot * delta
    rhs = on_constraints(E * tau - M * qdd - C, S)
    W = sp.diag(1, 1, 1 / r**2, 1 / r**2)
    AWAt_inv = inverse_2x2(canon_matrix(A * W * A.T))
    lam_expr = canon_matrix(AWAt_inv * A * W * rhs)
    return Derivation(model=model, K=K, M=M, C=C, E=E, A=A, S=S, S_dot=S_dot, SMS=SMS, SMS_inv=SMS_inv, bias=bias,
                      h=h, J_h=J_h, Phi=Phi, Phi_det=Phi_det, Phi_inv=Phi_inv, Phi_dot=Phi_dot, lam=lam_expr)


__all__ = ["Derivation", "derive_constrained", "on_constraints"]
