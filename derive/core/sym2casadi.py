"""Our own SymPy -> CasADi SX converter.

It walks the expression tree once, memoising every sub-expression, so a sub-expression shared
inside one SymPy expression becomes one SX node; CasADi's ``cse`` then merges what is common
across outputs. Only the operations this project uses are supported; anything else raises.
"""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca
import sympy as sp

_UNARY = {
    sp.sin: ca.sin,
    sp.cos: ca.cos,
    sp.tan: ca.tan,
    sp.atan: ca.atan,
    sp.asin: ca.asin,
    sp.acos: ca.acos,
    sp.exp: ca.exp,
    sp.log: ca.log,
    sp.sinh: ca.sinh,
    sp.cosh: ca.cosh,
    sp.tanh: ca.tanh,
    sp.Abs: ca.fabs,
    sp.sign: ca.sign,
}


class UnsupportedExpression(TypeError):
    """The converter met a SymPy node it does not translate."""


class Converter:
    """Translate SymPy expressions to CasADi SX given a binding of symbols to SX values."""

    def __init__(self, bindings: Mapping[sp.Symbol, ca.SX]):
        self._memo: dict[sp.Basic, ca.SX] = {}
        for sym, val in bindings.items():
            self._memo[sym] = val

    def bind(self, more: Mapping[sp.Symbol, ca.SX]) -> Converter:
        """A converter with this one's bindings (and what it has converted) and ``more``."""
        out = Converter(more)
        out._memo = {**self._memo, **out._memo}
        return out

    def __call__(self, expr: sp.Basic | sp.MatrixBase) -> ca.SX:
        if isinstance(expr, sp.MatrixBase):
            rows, cols = expr.shape
            out = ca.SX(rows, cols)
            for i in range(rows):
                for j in range(cols):
                    out[i, j] = self.scalar(expr[i, j])
            return out
        return self.scalar(sp.sympify(expr))

    def scalar(self, e: sp.Basic) -> ca.SX:
        hit = self._memo.get(e)
        if hit is not None:
            return hit
        out = self._convert(e)
        self._memo[e] = out
        return out

    def _convert(self, e: sp.Basic) -> ca.SX:
        if e.is_Integer:
            return ca.SX(int(e))
        if e.is_Rational:
            return ca.SX(int(e.p)) / ca.SX(int(e.q))
        if e.is_Float:
            return ca.SX(float(e))
        if e is sp.pi:
            return ca.SX(float(sp.pi.evalf(17)))
        if e.is_Symbol:
            raise UnsupportedExpression(f"unbound symbol {e}")
        if e.is_Add:
            terms = [self.scalar(a) for a in e.args]
            acc = terms[0]
            for t in terms[1:]:
                acc = acc + t
            return acc
        if e.is_Mul:
            num, den = [], []
            for a in e.args:
                if a.is_Pow and a.exp.is_Rational and a.exp.is_negative:
                    den.append(self.scalar(a.base ** (-a.exp)))
                elif a.is_Rational and not a.is_Integer and a.p == 1:
                    den.append(ca.SX(int(a.q)))
                elif a == -1:
                    num.insert(0, ca.SX(-1))
                else:
                    num.append(self.scalar(a))
            acc = num[0] if num else ca.SX(1)
            for t in num[1:]:
                acc = acc * t
            if den:
                d = den[0]
                for t in den[1:]:
                    d = d * t
                acc = acc / d
            return acc
        if e.is_Pow:
            base, exp = e.args
            b = self.scalar(base)
            if exp.is_Integer:
                k = int(exp)
                if k == 2:
                    return b * b
                if k == -1:
                    return 1 / b
                if k < 0:
                    return 1 / self.scalar(base ** (-exp))
                return ca.constpow(b, k)
            if exp == sp.Rational(1, 2):
                return ca.sqrt(b)
            if exp == sp.Rational(-1, 2):
                return 1 / ca.sqrt(b)
            return ca.power(b, self.scalar(exp))
        if e.func in _UNARY:
            (arg,) = e.args
            return _UNARY[e.func](self.scalar(arg))
        if e.func is sp.atan2:
            y, x = e.args
            return ca.atan2(self.scalar(y), self.scalar(x))
        if e.func in (sp.Min, sp.Max):  # clamps (the drive's voltage and current limits)
            pick = ca.fmin if e.func is sp.Min else ca.fmax
            args = sorted(e.args, key=sp.default_sort_key)  # a fixed order: the same graph every run
            acc = self.scalar(args[0])
            for a in args[1:]:
                acc = pick(acc, self.scalar(a))
            return acc
        raise UnsupportedExpression(f"cannot convert {e.func.__name__}: {e}")


def to_casadi(expr: sp.Basic | sp.MatrixBase, bindings: Mapping[sp.Symbol, ca.SX]) -> ca.SX:
    """Convert one expression or matrix with the given symbol bindings."""
    return Converter(bindings)(expr)
