"""Contact forces by virtual work: from each contact's slip velocity and force to the
generalized force.

The slip velocity of each contact is linear in the rates, ``s_i = J_i(q) qdot``, so the
generalized force of the contact forces ``F_i`` is ``Q = sum_i J_i^T F_i`` and their power is
``Q . qdot = sum_i F_i . s_i``. A model's contact law (where the contacts are, their normal
loads, the friction law) is the model's own.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp


@dataclass(frozen=True)
class Contact:
    """The contact model of one derivation."""

    slip: sp.Matrix  # 2 x n_contacts, body frame, linear in qdot
    N: sp.Matrix  # n_contacts, normal loads
    F: sp.Matrix  # 2 x n_contacts, contact forces, body frame
    J: tuple[sp.Matrix, ...]  # J_i = d s_i / d qdot
    Q: sp.Matrix  # generalized contact force, sum J_i^T F_i
    power: sp.Expr  # sum F_i . s_i


def by_virtual_work(slip: sp.Matrix, N: sp.Matrix, F: sp.Matrix, n: int, qd: sp.Matrix) -> Contact:
    """The :class:`Contact` of the forces ``F`` (column i on contact i, slipping at column i of
    ``slip``) on ``n`` coordinates with rates ``qd``."""
    J = tuple(slip[:, i].jacobian(qd) for i in range(slip.shape[1]))
    Q = sp.zeros(n, 1)
    for i, Ji in enumerate(J):
        Q += Ji.T * F[:, i]
    power = sum((F[:, i].T * slip[:, i])[0] for i in range(slip.shape[1]))
    return Contact(slip=slip, N=N, F=F, J=J, Q=Q, power=power)


__all__ = ["Contact", "by_virtual_work"]
