"""Targeted, fast simplification.

Every expression of this model is a rational function of the parameters, the rates and
``sin(theta)``, ``cos(theta)``. Reducing polynomials modulo ``sin^2 + cos^2 = 1`` (keeping
``sin`` to degree at most one) gives a canonical form, so two expressions are equal iff their
difference reduces to zero. This is exact, and far cheaper than blanket ``simplify``.
"""

from __future__ import annotations

import sympy as sp

from .symbols import theta

_S, _C = sp.sin(theta), sp.cos(theta)


def _reduce_poly(expr: sp.Expr) -> sp.Expr:
    expr = sp.expand(expr)
    if not expr.has(_S):
        return expr
    # sin^k -> sin^(k mod 2) (1 - cos^2)^(k // 2)
    repl = {}
    for power in expr.atoms(sp.Pow):
        if power.base == _S and power.exp.is_Integer and power.exp >= 2:
            k = int(power.exp)
            repl[power] = _S ** (k % 2) * (1 - _C**2) ** (k // 2)
    return sp.expand(expr.xreplace(repl)) if repl else expr


def canon(expr: sp.Expr) -> sp.Expr:
    """Canonical form modulo ``sin^2 + cos^2 = 1``: a reduced numerator over a reduced denominator."""
    expr = sp.sympify(expr)
    num, den = sp.fraction(sp.together(expr))
    num, den = _reduce_poly(num), _reduce_poly(den)
    if den == 1:
        return num
    return num / den


def canon_matrix(mat: sp.Matrix) -> sp.Matrix:
    return mat.applyfunc(canon)


def is_zero(expr: sp.Expr | sp.Matrix) -> bool:
    """Exactly zero, modulo the Pythagorean identity."""
    if isinstance(expr, sp.MatrixBase):
        return all(is_zero(e) for e in expr)
    num, _ = sp.fraction(sp.together(sp.sympify(expr)))
    return _reduce_poly(num) == 0


def nice(expr: sp.Expr) -> sp.Expr:
    """A compact form for display and code generation: canonical, then factored per term."""
    e = canon(expr)
    num, den = sp.fraction(e)
    num = sp.collect(sp.factor_terms(num), [_S, _C])
    return num / den if den != 1 else num


def nice_matrix(mat: sp.Matrix) -> sp.Matrix:
    return mat.applyfunc(nice)
