"""The semantic drift report: what changed between two generated trees, function by function.

``make check-generated`` runs it before the byte diff. It reports, in this order:

1. a change of a model's parameter vector (names or order): every caller is affected;
2. functions added or removed, and changed signatures (input and output names and shapes);
3. for every function whose file changed, the outputs and entries whose values changed (each
   function evaluated on both trees at the same seeded inputs, the parameters at typical values
   of the contract's units), and for each changed entry its symbolic difference, derived - committed, simplified
   by SymPy (from the two CasADi expression graphs, for functions small enough to expand).
"""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import numpy as np
import sympy as sp

from a4wd1_codegen import contract

#: functions with more nodes than this are reported numerically only
MAX_NODES = 400
#: differences of fewer distinct subexpressions than this are simplified by SymPy
SIMPLIFY_OPS = 80
N_POINTS = 6

_BINARY = {
    ca.OP_ADD: lambda a, b: a + b, ca.OP_SUB: lambda a, b: a - b, ca.OP_MUL: lambda a, b: a * b,
    ca.OP_DIV: lambda a, b: a / b, ca.OP_POW: lambda a, b: a**b, ca.OP_CONSTPOW: lambda a, b: a**b,
    ca.OP_ATAN2: sp.atan2, ca.OP_FMIN: sp.Min, ca.OP_FMAX: sp.Max,
    ca.OP_IF_ELSE_ZERO: lambda c, x: sp.Piecewise((x, sp.Ne(c, 0)), (0, True)),
    ca.OP_LT: lambda a, b: sp.Piecewise((1, a < b), (0, True)), ca.OP_LE: lambda a, b: sp.Piecewise((1, a <= b), (0, True)),
    ca.OP_AND: lambda a, b: sp.Piecewise((1, sp.And(sp.Ne(a, 0), sp.Ne(b, 0))), (0, True)),
    ca.OP_OR: lambda a, b: sp.Piecewise((1, sp.Or(sp.Ne(a, 0), sp.Ne(b, 0))), (0, True)),
}
_UNARY = {
    ca.OP_NEG: lambda a: -a, ca.OP_SQ: lambda a: a**2, ca.OP_SQRT: sp.sqrt, ca.OP_SIN: sp.sin, ca.OP_COS: sp.cos,
    ca.OP_TAN: sp.tan, ca.OP_ATAN: sp.atan, ca.OP_EXP: sp.exp, ca.OP_LOG: sp.log, ca.OP_FABS: sp.Abs,
    ca.OP_TWICE: lambda a: 2 * a, ca.OP_INV: lambda a: 1 / a, ca.OP_NOT: lambda a: sp.Piecewise((1, sp.Eq(a, 0)), (0, True)),
}


class TooLarge(Exception):
    pass


def sx_to_sympy(e: ca.SX, memo: dict) -> sp.Expr:
    """One SX scalar as a SymPy expression (the operations CasADi's code generator uses here)."""
    if e.is_constant():
        v = float(e)
        return sp.Integer(int(v)) if v.is_integer() else sp.Float(v, 17)
    if e.is_symbolic():
        return sp.Symbol(e.name())
    key = e.element_hash()
    if key in memo:
        return memo[key]
    if len(memo) > MAX_NODES:
        raise TooLarge
    op = e.op()
    if op in _BINARY:
        out = _BINARY[op](sx_to_sympy(e.dep(0), memo), sx_to_sympy(e.dep(1), memo))
    elif op in _UNARY:
        out = _UNARY[op](sx_to_sympy(e.dep(0), memo))
    else:
        raise TooLarge
    memo[key] = out
    return out


def _manifest(root: Path) -> dict:
    try:
        return json.loads((root / "manifest.json").read_text())
    except (OSError, ValueError):
        return {}


def _signature(meta: dict) -> tuple:
    return (tuple((i["name"], tuple(i["shape"])) for i in meta.get("inputs", [])),
            tuple((o["name"], tuple(o["shape"])) for o in meta.get("outputs", [])))


#: a typical magnitude of each SI unit of the contract, for the inputs the report evaluates at
_TYPICAL = {"m": 0.1, "kg": 1.0, "kg*m^2": 0.01, "m/s": 0.02, "rad": 1.0, "rad/s": 10.0, "N*m": 1.0, "1": 0.6,
            "1/s": 5.0, "1/s^2": 20.0}


def _values(quantities: tuple) -> np.ndarray:
    """One valid vector of the contract's ``quantities``: a typical magnitude of each unit (a
    joint's lower limit negative, a flag on)."""
    out = []
    for q in quantities:
        v = 1.0 if q.rule == "flag" else _TYPICAL.get(q.unit, 1.0)
        out.append(-v if q.name.endswith("_min") else v)
    return np.array(out)


def _presets(model: str) -> dict[str, list[tuple[tuple[str, ...], np.ndarray]]]:
    """Input name (``p``, ``p_ctrl``, ``p_arm``, ``p_inertia``) -> the (names, vector) an input of
    that name of ``model``'s functions may be, from the parameter contract, told apart by their
    sizes (a controller's ``p_ctrl`` may be a platform model's ``p``)."""
    def entry(quantities):
        return (contract.names(quantities), _values(quantities))

    if model in contract.CONTROLLERS:
        platform = [entry(contract.PAPER), entry(contract.RIGID_BODY)]
        return {"p": [entry(contract.MODELS[model])], "p_ctrl": platform + [entry(contract.CONTROLLERS[model])]}
    if model in contract.MODELS:
        return {"p_arm": [entry(contract.MODELS[model])], "p_inertia": [entry(contract.ARM_INERTIA)]}
    return {}


def _preset(model: str, name: str, size: int) -> tuple[tuple[str, ...], np.ndarray] | None:
    return next((c for c in _presets(model).get(name, []) if c[1].size == size), None)


def _inputs(f: ca.Function, model: str, rng: np.random.Generator) -> list[np.ndarray]:
    args = []
    for i in range(f.n_in()):
        name, shape = f.name_in(i), (f.size1_in(i), f.size2_in(i))
        preset = _preset(model, name, shape[0] * shape[1])
        if preset is not None:
            v = preset[1]
        elif name == "p_ctrl":
            v = rng.uniform(0.5, 1.5, shape[0])
        elif name == "h":
            v = np.array([1e-3])
        else:
            v = rng.uniform(-1.0, 1.0, shape[0] * shape[1])
        args.append(np.asarray(v, dtype=float).reshape(shape, order="F"))
    return args


def _names(f: ca.Function, model: str) -> dict:
    """SX element names (``p_8``, ``q_2``) -> the contract's names (``I_w``, ``phi_R``) where known."""
    state4 = ["x_G", "y_G", "phi_R", "phi_L"]
    state5 = ["x_G", "y_G", "theta", "phi_R", "phi_L"]
    out = {}
    for i in range(f.n_in()):
        nm, n = f.name_in(i), f.nnz_in(i)
        labels = None
        preset = _preset(model, nm, n)
        if preset is not None:
            labels = list(preset[0])
        elif nm in ("q", "qdot", "x", "xi", "delta"):
            base = state4 if n in (4, 6, 8) else state5
            full = base + ["d" + b for b in base]
            labels = {"q": base, "qdot": ["d" + b for b in base], "delta": ["dphi_R", "dphi_L"]}.get(nm)
            if labels is None:
                labels = (base + ["dphi_R", "dphi_L"] if n in (6, 8) else full) + [f"s{k}" for k in range(n)]
        if labels:
            for k in range(min(n, len(labels))):
                out[sp.Symbol(f"{nm}_{k}")] = sp.Symbol(labels[k] if nm not in ("xi", "x") or k < len(labels) else f"{nm}_{k}")
    return out


def _entry(shape: tuple[int, int], k: int) -> str:
    rows, cols = shape
    i, j = k % rows, k // rows
    return f"[{i}, {j}]" if cols > 1 else f"[{i}]"


def function_changes(name: str, old: ca.Function, new: ca.Function, model: str) -> list[str]:
    """The changed outputs and entries of one function, with their symbolic differences."""
    rng = np.random.default_rng(7)
    points = [_inputs(new, model, rng) for _ in range(N_POINTS)]
    changed: dict[int, list[int]] = {}
    for args in points:
        a, b = old.call(args), new.call(args)
        for o in range(new.n_out()):
            x, y = np.asarray(a[o]).ravel(order="F"), np.asarray(b[o]).ravel(order="F")
            scale = np.maximum(1.0, np.abs(x))
            for k in np.nonzero(~np.isclose(x, y, rtol=1e-12, atol=0) & ((np.abs(x - y) > 1e-14 * scale) | np.isnan(x) != np.isnan(y)))[0]:
                changed.setdefault(o, [])
                if int(k) not in changed[o]:
                    changed[o].append(int(k))
    lines = []
    names = _names(new, model)
    sym_old = sym_new = None
    if old.is_a("SXFunction") and new.is_a("SXFunction") and new.n_nodes() < MAX_NODES:
        syms = [ca.SX.sym(new.name_in(i), new.sparsity_in(i)) for i in range(new.n_in())]
        sym_old, sym_new = old.call(syms), new.call(syms)
    for o, ks in sorted(changed.items()):
        shape = (new.size1_out(o), new.size2_out(o))
        for k in sorted(ks)[:6]:
            where = f"{name}{_entry(shape, k)}" if new.n_out() == 1 else f"{name}.{new.name_out(o)}{_entry(shape, k)}"
            text = "(a composed function: values differ)"
            if sym_new is not None:
                i, j = k % shape[0], k // shape[0]
                memo: dict = {}
                try:
                    d = sx_to_sympy(sym_new[o][i, j] - sym_old[o][i, j], memo)
                    d = d.xreplace(names)
                    if len(memo) < SIMPLIFY_OPS:
                        d = sp.simplify(d)
                    text = sp.sstr(d)
                    text = text if len(text) < 300 else text[:297] + "..."
                except TooLarge:
                    text = "(too large to print: values differ)"
            lines.append(f"  {where}: derived - committed = {text}")
        if len(ks) > 6:
            lines.append(f"  ... and {len(ks) - 6} more entries of output {new.name_out(o)}")
    return lines


def semantic_report(committed: Path, fresh: Path) -> list[str]:
    """The changes between two generated trees (empty when there are none), most serious first."""
    a, b = _manifest(committed), _manifest(fresh)
    out: list[str] = []
    ma, mb = a.get("models", {}), b.get("models", {})
    for model in sorted(set(ma) | set(mb)):
        if model not in mb:
            out.append(f"model {model}: removed")
            continue
        if model not in ma:
            out.append(f"model {model}: added")
            continue
        if ma[model].get("params") != mb[model].get("params"):
            out.append(f"model {model}: parameter vector changed: {ma[model].get('params')} -> {mb[model].get('params')}")
    for model in sorted(set(ma) & set(mb)):
        fa, fb = ma[model].get("functions", {}), mb[model].get("functions", {})
        for fn in sorted(set(fa) - set(fb)):
            out.append(f"{model}: function {fn} removed")
        for fn in sorted(set(fb) - set(fa)):
            out.append(f"{model}: function {fn} added")
        for fn in sorted(set(fa) & set(fb)):
            if _signature(fa[fn]) != _signature(fb[fn]):
                out.append(f"{model}: {fn} signature changed: {_signature(fa[fn])} -> {_signature(fb[fn])}")
        for fn in sorted(set(fa) & set(fb)):
            rel = fb[fn].get("file")
            if rel is None or _signature(fa[fn]) != _signature(fb[fn]):
                continue  # a loop assembled on first use changes with the step it repeats
            try:
                same = (committed / rel).read_bytes() == (fresh / rel).read_bytes()
            except OSError:
                same = False
            if same:
                continue
            try:
                old, new = ca.Function.load(str(committed / rel)), ca.Function.load(str(fresh / rel))
            except RuntimeError as exc:
                out.append(f"{model}: {fn}: cannot load ({str(exc).splitlines()[-1]})")
                continue
            lines = function_changes(fn, old, new, model)
            out.append(f"{model}: {fn} changed" + ("" if lines else " (same values: a different expression graph)"))
            out.extend(lines)
    return out
