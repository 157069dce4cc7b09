"""Lagrange's equations: M, C, G and E from the kinetic and potential energies, eqs. (29)-(44)."""

from __future__ import annotations

from math import lcm

import sympy as sp

from .polynomial import TrigRing
from .simplify import canon, canon_matrix
from .symbols import ddt, dq, q, qddot, qdot, theta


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


class _Polynomial:
    """Derivatives of an expanded polynomial in the rates, the coordinates, the sines and cosines
    of their (linear) combinations and the parameters, by sparse polynomial arithmetic: the same
    expanded expressions ``sp.diff`` gives, without its general machinery (which dominates on
    the large energies)."""

    def __init__(self, expr: sp.Expr, q_: sp.Matrix):
        self.trig_ring = tr = TrigRing([expr])
        self.ring, self.gen = tr.ring, tr.gen
        self.q = list(q_)
        self.P = tr(expr)
        trig = sorted({f.args[0] for f in expr.atoms(sp.sin, sp.cos)}, key=sp.default_sort_key)
        # d(sin u)/dq_j and d(cos u)/dq_j in the ring
        self.chain = {j: [(self.gen[sp.sin(u)], self.gen[sp.cos(u)], tr(sp.cos(u) * sp.diff(u, qj)),
                           tr(-sp.sin(u) * sp.diff(u, qj)))
                          for u in trig if sp.diff(u, qj) != 0]
                      for j, qj in enumerate(self.q)}

    def d_coordinate(self, R, j: int):
        """The total derivative of ``R`` with respect to the coordinate ``q_j``."""
        qj = self.q[j]
        out = R.diff(self.gen[qj]) if qj in self.gen else self.ring.zero
        for s_, c_, ds, dc in self.chain[j]:
            out = out + R.diff(s_) * ds + R.diff(c_) * dc
        return out

    def d_rate(self, R, qdi: sp.Symbol):
        return R.diff(self.gen[qdi]) if qdi in self.gen else self.ring.zero

    def expr(self, R) -> sp.Expr:
        return self.trig_ring.expr(R)

    @staticmethod
    def denominators(R) -> int:
        """The least common multiple of the denominators of ``R``'s coefficients."""
        out = 1
        for c_ in R.values():
            out = lcm(out, int(c_.denominator))
        return out

    def canon(self, R, den: int) -> sp.Expr:
        """:func:`derive.core.simplify.canon` of the polynomial ``R`` written with the common
        denominator ``den`` (what ``together`` finds: the least common multiple of the
        denominators of the rational numbers of the form ``R`` stands for), sin(theta)^k reduced
        by sin^2 + cos^2 = 1 in the ring."""
        num = self.trig_ring.pythagoras(R * den, theta)
        e = self.expr(num)
        return e if den == 1 else e / sp.Integer(den)


def lagrange_terms(K: sp.Expr, q_: sp.Matrix, qd: sp.Matrix) -> tuple[sp.Matrix, sp.Matrix]:
    """M = d^2 K / d qdot^2 and C = the Euler-Lagrange terms at qddot = 0, for coordinates
    ``q_`` that are all independent (eq. 31 with no holonomic elimination):
    C_i = sum_j d^2 K/(d qdot_i d q_j) qdot_j - dK/dq_i.

    ``K`` is an expanded polynomial in the rates, the coordinates, the parameters and the sines
    and cosines of linear combinations of the coordinates (every energy of this project)."""
    n = len(q_)
    Kp = _Polynomial(sp.expand(K), q_)
    dK = [Kp.d_rate(Kp.P, qd[i]) for i in range(n)]
    d2 = [[Kp.d_rate(dK[i], qd[j]) for j in range(n)] for i in range(n)]
    M = sp.Matrix(n, n, lambda i, j: Kp.canon(d2[i][j], Kp.denominators(d2[i][j])))
    C = []
    for i in range(n):
        # C_i = sum_j (d dK_i / dq_j) qdot_j - dK/dq_i: a factor with several terms stays a
        # factor of its qdot_j, the single terms join the sum (and its common denominator)
        terms = [Kp.d_coordinate(dK[i], j) for j in range(n)]
        loose = -Kp.d_coordinate(Kp.P, i)
        den = 1
        for j, A in enumerate(terms):
            if len(A) > 1:
                den = lcm(den, Kp.denominators(A))
            else:
                loose += A * Kp.gen[qd[j]]
        den = lcm(den, Kp.denominators(loose))
        total = loose + sum((A * Kp.gen[qd[j]] for j, A in enumerate(terms) if len(A) > 1), Kp.ring.zero)
        C.append(Kp.canon(total, den))
    return M, sp.Matrix(C)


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
