"""The common function spec: each generated function's metadata, the inputs' meanings, the adder."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import sympy as sp

from .loops import CHUNK


@dataclass(frozen=True)
class Spec:
    """Metadata of one generated function, for the manifest."""

    name: str
    equation: str
    doc: str
    inputs: tuple[tuple[str, str], ...]  # (name, unit/meaning)
    outputs: tuple[tuple[str, str], ...]


#: the meaning of the inputs common to the models (a model's ``input_docs`` adds or overrides)
INPUT_DOC = {
    "q": "[x_G, y_G, phi_R, phi_L] (m, m, rad, rad), eq. (34)",
    "qdot": "dq/dt (m/s, m/s, rad/s, rad/s)",
    "q5": "[x_G, y_G, theta, phi_R, phi_L] (m, m, rad, rad, rad), eq. (25)",
    "x": "[q; delta] (6), eq. (49)",
    "delta": "[dphi_R, dphi_L] (rad/s), eq. (47)",
    "tau": "[tau_R, tau_L] (N m)",
    "v": "output acceleration command (m/s^2), eq. (56)",
    "p": "parameter vector [r, L, f_G, d, m_c, m_w, m_m, I_c, I_w] (SI)",
    "p_ctrl": "the controller's model parameters (SI), same layout as p",
    "e": "output error y - y_d (m)",
    "edot": "de/dt (m/s)",
    "z": "NPID integral state, int atan(gamma e) dt (rad s)",
    "ydd_d": "desired output acceleration (m/s^2)",
    "gains": "[k_p1, k_p2, k_d1, k_d2, k_i1, k_i2, gamma1, gamma2] (1/s^2, 1/s^2, 1/s, 1/s, m/(rad s^3), m/(rad s^3), 1/m, 1/m)",
    "xi": "closed-loop state [x; z] (8)",
    "ref": "[y_d; dy_d/dt; d2y_d/dt2] (6) (m, m/s, m/s^2)",
    "eta": "perturbation of the output acceleration, eq. (63) (m/s^2)",
    "ref3": "ref at t, t + h/2, t + h, stacked (18)",
    "eta3": "eta at t, t + h/2, t + h, stacked (6)",
    "h": "step size (s)",
    "xi0": "initial closed-loop state (8)",
    "REF": f"ref3 for each of {CHUNK} steps (18 x {CHUNK})",
    "ETA": f"eta3 for each of {CHUNK} steps (6 x {CHUNK})",
    "t0": "time of xi0 (s)",
    "REFC": "the reference y_d as coefficients (10, see SIGNAL_DOC)",
    "ETAC": "the perturbation eta as coefficients (10, see SIGNAL_DOC)",
}


def input_docs(model) -> dict[str, str]:
    """The meaning of every input of ``model``'s functions: the common ones, then the model's."""
    return {**INPUT_DOC, **model.input_docs}


def adder(funcs: dict[str, ca.Function], specs: dict[str, Spec], docs: dict[str, str]):
    """``add(name, ins, outs, equation, doc)``: build one function (with CSE) and record its spec."""

    def add(name: str, ins: list[tuple[str, ca.SX]], outs: list[tuple[str, ca.SX, str]],
            equation: str, doc: str) -> None:
        f = ca.Function(name, [v for _, v in ins], [v for _, v, _ in outs],
                        [n for n, _ in ins], [n for n, _, _ in outs], {"cse": True})
        funcs[name] = f
        specs[name] = Spec(name, equation, doc,
                           tuple((n, docs[n]) for n, _ in ins),
                           tuple((n, u) for n, _, u in outs))

    return add


def compact(expr: sp.Matrix | sp.Expr, how=sp.factor) -> sp.Matrix | sp.Expr:
    """Factored form of each entry: fewer operations and no cancellation between expanded terms
    (e.g. (dphi_R - dphi_L)^2 rather than dphi_R^2 - 2 dphi_R dphi_L + dphi_L^2)."""
    if isinstance(expr, sp.MatrixBase):
        return each_once(expr, how)
    return how(expr)


def each_once(mat: sp.Matrix, how) -> sp.Matrix:
    """``mat.applyfunc(how)``, ``how`` applied once to each distinct entry (a mass matrix is symmetric)."""
    done: dict = {}

    def once(e):
        if e not in done:
            done[e] = how(e)
        return done[e]

    return mat.applyfunc(once)


__all__ = ["Spec", "INPUT_DOC", "input_docs", "adder", "compact", "each_once"]
