"""The free derivation: a model without constraints, M qddot + C + G = E tau + Q."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import sympy as sp

from . import dimensions as dm
from .constrained import _energy_checks
from .lagrange import gravity, input_matrix, inverse_spd, lagrange_terms
from .simplify import canon_matrix


@dataclass(frozen=True)
class FreeDerivation:
    """Every derived quantity of an unconstrained model: M qddot + C + G = E tau + Q (friction)."""

    model: Any  # derive.core.model.Model
    K: sp.Expr
    M: sp.Matrix  # (n x n), n = len(model.q)
    M_inv: sp.Matrix | None  # None: M is solved numerically in the generated code
    C: sp.Matrix
    E: sp.Matrix  # n x len(actuated), the inputs' virtual work
    contact: Any  # derive.core.contact.Contact
    h: sp.Matrix  # the output point
    J_h: sp.Matrix  # dh/dq
    h_dot: sp.Matrix  # J_h qdot
    V: sp.Expr = sp.S.Zero  # potential energy
    G: sp.Matrix | None = None  # dV/dq, in M qddot + C + G = E tau + Q
    tool: sp.Matrix | None = None  # the model's tool point in the world, if it declares one

    @property
    def Q(self) -> sp.Matrix:
        return self.contact.Q

    def unit_checks(self, name: str) -> list[dm.Check]:
        """Every derived quantity and its expected dimension (``derive.units``)."""
        q = [dm.dim_of_symbol(c) for c in self.model.q]
        gen_force = [dm.sub(dm.ENERGY, qi) for qi in q]
        out = _energy_checks(name, self, q)
        if self.M_inv is not None:
            out += dm.check_matrix(f"{name}: M^-1", self.M_inv, lambda i, j: dm.sub(dm.add(q[i], q[j]), dm.INERTIA))
        if self.G is not None and any(g != 0 for g in self.G):
            out += [dm.check_entry(f"{name}: V", "", self.V, dm.ENERGY)]
            out += dm.check_matrix(f"{name}: G gravity", self.G, lambda i, j: gen_force[i])
        if self.tool is not None:
            out += dm.check_matrix(f"{name}: tool position", self.tool[:3, :], dm.LENGTH)
        c = self.contact
        out += dm.check_matrix(f"{name}: slip", c.slip, dm.SPEED)
        out += dm.check_matrix(f"{name}: normal loads", c.N, dm.FORCE)
        out += dm.check_matrix(f"{name}: friction forces", c.F, dm.FORCE)
        out += dm.check_matrix(f"{name}: Q friction", c.Q, lambda i, j: gen_force[i])
        out += [dm.check_entry(f"{name}: friction power", "", c.power, dm.D(m=1, l=2, t=-3))]
        out += dm.check_matrix(f"{name}: h_dot", self.h_dot, dm.SPEED)
        return out


def derive_free(model) -> FreeDerivation:
    """The unconstrained equations of ``model`` (a :class:`derive.core.model.Model`)."""
    qv, qd = model.q, model.qdot
    K = model.kinetic_energy()
    M, C = lagrange_terms(K, qv, qd)
    V = model.potential() if model.potential else sp.S.Zero
    G = gravity(V, qv)
    E = input_matrix(model.actuated, qv)
    h = model.output()
    J_h = h.jacobian(qv)
    M_inv = inverse_spd(M) if model.symbolic_inverse else None
    tool = model.tool() if model.tool else None
    return FreeDerivation(model=model, K=K, M=M, M_inv=M_inv, C=C, E=E, contact=model.forces.contact(model), h=h,
                          J_h=J_h, h_dot=canon_matrix(J_h * qd), V=V, G=G, tool=tool)


__all__ = ["FreeDerivation", "derive_free"]
