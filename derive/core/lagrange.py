"""Lagrange's equations: M, C, G and E from the kinetic and potential energies, eqs. (29)-(44)."""

from __future__ import annotations

import sympy as sp

from .simplify import canon, canon_matrix
from .symbols import ddt, dq, q, qddot, qdot


def inverse_2x2(A: sp.Matrix) -> sp.Matrix:
    """Closed-form inverse of a 2x2 matrix (adjugate over determinant)."""
    det = canon(A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0])
    return sp.Matrix([[A[1, 1], -A[0, 1]], [-A[1, 0], A[0, 0]]]) / det


def mass_matrix(K: sp.Expr) -> sp.Matrix:
    """M(q) = d^2 K / d qdot^2, eq. (44): the qddot coefficients of the Euler-Lagrange equations (31)."""
    return canon_matrix(sp.hessian(K, list(qdot)))


def euler_lagrange(K: sp.Expr) -> sp.Matrix:
    """d/dt dK/dqdot_i - dK/dq_i, i = 1..4, the left side of eq. (31) (theta eliminated by (33))."""
    return sp.Matrix([ddt(sp.diff(K, qdot[i])) - dq(K, i) for i in range(4)])


def coriolis(K: sp.Expr) -> sp.Matrix:
    """C(q, qdot) of eq. (44): the Euler-Lagrange terms left at qddot = 0."""
    EL = euler_lagrange(K)
    return canon_matrix(EL.xreplace({a: 0 for a in qddot}))


def input_matrix(actuated: tuple[sp.Symbol, ...], q_: sp.Matrix = q) -> sp.Matrix:
    """E(q) of eq. (44): the inputs do virtual work sum tau_i dq_i on the ``actuated`` coordinates."""
    return sp.Matrix(actuated).jacobian(q_).T


def lagrange_terms(K: sp.Expr, q_: sp.Matrix, qd: sp.Matrix) -> tuple[sp.Matrix, sp.Matrix]:
    """M = d^2 K / d qdot^2 and C = the Euler-Lagrange terms at qddot = 0, for coordinates
    ``q_`` that are all independent (eq. 31 with no holonomic elimination):
    C_i = sum_j d^2 K/(d qdot_i d q_j) qdot_j - dK/dq_i."""
    n = len(q_)
    M = canon_matrix(sp.hessian(K, list(qd)))
    C = sp.Matrix([sum(sp.diff(K, qd[i], q_[j]) * qd[j] for j in range(n)) - sp.diff(K, q_[i]) for i in range(n)])
    return M, canon_matrix(C)


def gravity(V: sp.Expr, q_: sp.Matrix) -> sp.Matrix:
    """G = dV/dq, in M qddot + C + G = E tau + Q."""
    return canon_matrix(sp.Matrix([V]).jacobian(q_).T)


def inverse_spd(M: sp.Matrix) -> sp.Matrix:
    """Closed-form inverse of a symmetric mass matrix, block by block: the coordinates that no
    other coordinate couples to (here the wheel spins) are inverted on their own."""
    n = M.shape[0]
    coupled = [i for i in range(n) if any(M[i, j] != 0 for j in range(n) if j != i)]
    Minv = sp.zeros(n, n)
    for i in range(n):
        if i not in coupled:
            Minv[i, i] = 1 / M[i, i]
    if coupled:
        blk = canon_matrix(M.extract(coupled, coupled).inv(method="LU"))
        for a_, i in enumerate(coupled):
            for b_, j in enumerate(coupled):
                Minv[i, j] = blk[a_, b_]
    return Minv


__all__ = ["inverse_2x2", "mass_matrix", "euler_lagrange", "coriolis", "input_matrix", "lagrange_terms", "gravity",
           "inverse_spd"]
