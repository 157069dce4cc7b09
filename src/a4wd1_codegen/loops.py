"""The generated loops: ``CHUNK`` RK4 steps of a closed loop in one call, as CasADi functions.

Both builders take committed generated functions (an ``rk4_step``, or a ``closed_loop`` and
``output``) and return the loop around them, with CasADi only. The derivation uses them to write
the loops' C; the runtime uses them to assemble the loops' CasADi functions on first use, so the
same code gives both and the loops' serialized graphs (tens of MB) need not be committed.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

#: steps per call of the generated RK4 loop (``rk4_chunk``)
CHUNK = 1000


#: terms of one axis of a signal (the reference or the perturbation) in a signals chunk
SIGNAL_TERMS = 1
#: coefficients of one signal: per axis [c, v, (A, omega, phi) per term]
SIGNAL_SIZE = 2 * (2 + 3 * SIGNAL_TERMS)
SIGNAL_DOC = ("per axis i = 1, 2 the 5 numbers [c_i, v_i, A_i, omega_i, phi_i]: "
              "s_i(t) = c_i + v_i t + A_i cos(omega_i t + phi_i) "
              "(m or m/s^2, m/s or m/s^3, m or m/s^2, rad/s, rad); an ellipse, a figure-eight, a line, "
              "a constant or a sinusoidal perturbation are such signals")


def _signal_terms(coef: ca.SX) -> list[tuple[int, ca.SX, ca.SX, ca.SX]]:
    """(axis, A, omega, phi) of each cosine term of a signal."""
    per = SIGNAL_SIZE // 2
    return [(i, coef[i * per + 2 + 3 * j], coef[i * per + 3 + 3 * j], coef[i * per + 4 + 3 * j])
            for i in range(2) for j in range(SIGNAL_TERMS)]


def _signal(coef: ca.SX, t: ca.SX, C: ca.SX, S: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """A signal's value and first two derivatives at ``t``, from the cosines ``C`` and sines
    ``S`` of its terms' phases omega t + phi."""
    per = SIGNAL_SIZE // 2
    y = [coef[i * per] + coef[i * per + 1] * t for i in range(2)]
    dy = [coef[i * per + 1] for i in range(2)]
    ddy = [ca.SX(0), ca.SX(0)]
    for k, (i, A, w, _) in enumerate(_signal_terms(coef)):
        y[i] = y[i] + A * C[k]
        dy[i] = dy[i] - A * w * S[k]
        ddy[i] = ddy[i] - A * w * w * C[k]
    return ca.vertcat(*y), ca.vertcat(*dy), ca.vertcat(*ddy)


def build_chunk(step: ca.Function, name: str = "rk4_chunk", chunk: int = CHUNK) -> ca.Function:
    """``rk4_chunk``: ``chunk`` RK4 steps in one call (a generated loop), state after each step.

    Everything that depends only on the gains, the parameters and the step size is constant
    over a run: CasADi's ``extract_parametric`` lifts it out of the step, it is computed once
    per call, and the loop evaluates the rest (about 40 % fewer operations per step).
    """
    xi, ref3, eta3 = (ca.SX.sym(step.name_in(i), step.sparsity_in(i)) for i in range(3))
    consts = [ca.SX.sym(step.name_in(i), step.sparsity_in(i)) for i in range(3, step.n_in())]
    outs = step(xi, ref3, eta3, *consts)
    lifted, symbols, parametric = ca.extract_parametric(ca.veccat(*outs), ca.veccat(*consts))
    k_sym, k_val = ca.veccat(*symbols), ca.veccat(*parametric)
    sizes = [step.nnz_out(i) for i in range(step.n_out())]
    split = ca.vertsplit(lifted, [0, *list(np.cumsum(sizes))])
    # bare parameters may remain as leaves of the lifted graph: the step keeps them as inputs
    inner = ca.Function(f"{name}_step", [xi, ref3, eta3, k_sym, *consts], split, {"cse": True})
    pre = ca.Function(f"{name}_constants", consts, [k_val], {"cse": True})
    acc = inner.mapaccum(f"{name}_acc", chunk)
    xi0 = ca.MX.sym("xi0", step.size1_in(0))
    REF = ca.MX.sym("REF", step.size1_in(1), chunk)
    ETA = ca.MX.sym("ETA", step.size1_in(2), chunk)
    g = ca.MX.sym("gains", 8)
    p = ca.MX.sym("p", step.size1_in(4))
    pc = ca.MX.sym("p_ctrl", step.size1_in(5))
    h = ca.MX.sym("h")
    k = pre(g, p, pc, h)
    X, TAU, Y = acc(xi0, REF, ETA, *(ca.repmat(v, 1, chunk) for v in (k, g, p, pc, h)))
    return ca.Function(name, [xi0, REF, ETA, g, p, pc, h], [X, TAU, Y],
                       ["xi0", "REF", "ETA", "gains", "p", "p_ctrl", "h"], ["XI", "TAU", "Y"])


def build_signal_chunk(f_cl: ca.Function, output: ca.Function, nq: int, name: str, chunk: int = CHUNK) -> ca.Function:
    """``chunk`` RK4 steps of the closed loop ``f_cl`` whose reference and perturbation are
    computed inside, from their coefficients (:data:`SIGNAL_DOC`), so that no table is built.

    The phases of the cosine terms are carried from step to step as unit phasors and advanced by
    the rotation through omega h/2 (computed once per call with everything else that depends
    only on the gains, parameters and step): two rotations per step instead of a cosine and a
    sine per term and stage. Each call starts from the exact phasors at ``t0``, so the rounding
    of the rotations never builds up past one chunk (about 1e-13). Outputs as ``rk4_chunk``,
    plus ``YD``, the reference at each step's start.
    """
    n_xi = f_cl.size1_in(0)
    consts_in = [(f_cl.name_in(i), f_cl.sparsity_in(i)) for i in range(3, f_cl.n_in())]  # gains, p[, p_ctrl]
    xi = ca.SX.sym("xi", n_xi)
    n_terms = 4 * SIGNAL_TERMS
    C, S, t = ca.SX.sym("C", n_terms), ca.SX.sym("S", n_terms), ca.SX.sym("t")
    RC, EC, h = ca.SX.sym("REFC", SIGNAL_SIZE), ca.SX.sym("ETAC", SIGNAL_SIZE), ca.SX.sym("h")
    cs = [ca.SX.sym(n, sp_) for n, sp_ in consts_in]
    consts = [RC, EC, *cs, h]
    terms = _signal_terms(RC) + _signal_terms(EC)
    w = ca.vertcat(*[tw for _, _, tw, _ in terms])
    cr, sr = ca.cos(w * h / 2), ca.sin(w * h / 2)

    def rotate(c_, s_):
        return c_ * cr - s_ * sr, s_ * cr + c_ * sr

    C1, S1 = rotate(C, S)
    C2, S2 = rotate(C1, S1)
    half = n_terms // 2
    stages = []
    for Ck, Sk, tk in ((C, S, t), (C1, S1, t + h / 2), (C2, S2, t + h)):
        stages.append((ca.vertcat(*_signal(RC, tk, Ck[:half], Sk[:half])), _signal(EC, tk, Ck[half:], Sk[half:])[0]))

    def f(x_, st):
        return f_cl(x_, st[0], st[1], *cs)

    k1, tau0, *y_cl = f(xi, stages[0])
    k2 = f(xi + h / 2 * k1, stages[1])[0]
    k3 = f(xi + h / 2 * k2, stages[1])[0]
    k4 = f(xi + h * k3, stages[2])[0]
    xn = xi + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    # F at the step's start: from the closed loop when it gives it (the same subexpressions)
    y0 = y_cl[0] if y_cl else output(xi[:nq], cs[1])
    outs = [xn, ca.vertcat(C2, S2, t + h), tau0, y0, stages[0][0][:2]]
    lifted, symbols, parametric = ca.extract_parametric(ca.veccat(*outs), ca.veccat(*consts))
    k_sym, k_val = ca.veccat(*symbols), ca.veccat(*parametric)
    sizes = [int(o.numel()) for o in outs]
    split = ca.vertsplit(lifted, [0, *list(np.cumsum(sizes))])
    phase = ca.vertcat(C, S, t)  # carried beside the state (two accumulators: XI is written in place)
    inner = ca.Function(f"{name}_step", [xi, phase, k_sym, *consts], split, {"cse": True})
    pre = ca.Function(f"{name}_constants", consts, [k_val], {"cse": True})
    t0s = ca.SX.sym("t0")
    ph = ca.vertcat(*[tw * t0s + tp for _, _, tw, tp in terms])
    start = ca.Function(f"{name}_phasors", [RC, EC, t0s], [ca.cos(ph), ca.sin(ph)], {"cse": True})
    acc = inner.mapaccum(f"{name}_acc", chunk, 2)
    xi0, t0 = ca.MX.sym("xi0", n_xi), ca.MX.sym("t0")
    RCm, ECm, hm = ca.MX.sym("REFC", SIGNAL_SIZE), ca.MX.sym("ETAC", SIGNAL_SIZE), ca.MX.sym("h")
    csm = [ca.MX.sym(n, sp_) for n, sp_ in consts_in]
    km = pre(RCm, ECm, *csm, hm)
    C0, S0 = start(RCm, ECm, t0)
    XI, _, TAU, Y, YD = acc(xi0, ca.vertcat(C0, S0, t0), *(ca.repmat(v, 1, chunk) for v in (km, RCm, ECm, *csm, hm)))
    names = ["xi0", "t0", "REFC", "ETAC", *[n for n, _ in consts_in], "h"]
    return ca.Function(name, [xi0, t0, RCm, ECm, *csm, hm], [XI, TAU, Y, YD], names, ["XI", "TAU", "Y", "YD"])


