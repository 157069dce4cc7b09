"""Polynomials in the sines and cosines of the coordinates, the rates and the parameters, by
SymPy's sparse polynomial rings: the expanded expressions that ``sp.expand`` gives, at a small
fraction of its cost on the large energies."""

from __future__ import annotations

import sympy as sp


class TrigRing:
    """The ring of polynomials over QQ in every symbol of ``exprs`` and the sine and cosine of
    every argument of a sine or cosine in them (each standing in the ring as a symbol of its own)."""

    def __init__(self, exprs):
        exprs = [sp.sympify(e) for e in exprs]
        args = set().union(*(e.atoms(sp.sin, sp.cos) for e in exprs))
        trig = sorted({f.args[0] for f in args}, key=sp.default_sort_key)
        atoms = [f for u in trig for f in (sp.sin(u), sp.cos(u))]
        rest = sorted(set().union(*(e.free_symbols for e in exprs)), key=sp.default_sort_key)
        names = [sp.Symbol(f"_trig{k}") for k in range(len(atoms))]
        self._forward, self._back = dict(zip(atoms, names)), dict(zip(names, atoms))
        self.ring, *gens = sp.ring(names + rest, sp.QQ)
        self.gen = dict(zip(atoms + rest, gens))

    def __call__(self, expr):
        return self.ring.from_expr(sp.sympify(expr).xreplace(self._forward))

    def matrix(self, M: sp.Matrix) -> list[list]:
        return [[self(M[i, j]) for j in range(M.cols)] for i in range(M.rows)]

    def expr(self, R) -> sp.Expr:
        """``R`` as an expanded SymPy expression."""
        return R.as_expr().xreplace(self._back)

    def pythagoras(self, R, angle: sp.Expr):
        """``R`` with sin(angle)^k = sin(angle)^(k mod 2) (1 - cos(angle)^2)^(k // 2)."""
        s_, c_ = self.gen.get(sp.sin(angle)), self.gen.get(sp.cos(angle))
        if s_ is None:
            return R
        i = self.ring.gens.index(s_)
        out = self.ring.zero
        for monom, coeff in R.terms():
            k = monom[i]
            term = self.ring({monom[:i] + (k % 2,) + monom[i + 1:]: coeff})
            out += term * (1 - c_**2) ** (k // 2) if k >= 2 else term
        return out


def matmul(A: list[list], B: list[list], zero) -> list[list]:
    """The product of two matrices of ring elements (lists of rows)."""
    return [[sum((A[i][k] * B[k][j] for k in range(len(B))), zero) for j in range(len(B[0]))] for i in range(len(A))]


def transpose(A: list[list]) -> list[list]:
    return [list(r) for r in zip(*A)]


__all__ = ["TrigRing", "matmul", "transpose"]
