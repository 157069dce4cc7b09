"""Paper conformance: every printed equation of derive/printed.py is either reproduced exactly or
shown wrong, here, with the exact difference pinned and its cause demonstrated.

The pinned differences are typed in this file, independently of derive/models/paper/printed.py.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
import sympy as sp

from a4wd1_codegen.gains import analyse
from derive.core import symbols as s
from derive.core.simplify import canon, is_zero
from derive.models import derive
from derive.models.paper import constraints as kin
from derive.models.paper import printed

D = derive("paper")


def equations():
    return printed.equations(D)


EQ = {e.number: e for e in equations()}
cos, sin = sp.cos(s.theta), sp.sin(s.theta)
r, L, c, l, d, m_c, f_G = s.r, s.L, s.c, s.l, s.d, s.m_c, s.f_G
dth = c * (s.dphi_R - s.dphi_L)
ddth = c * (s.ddphi_R - s.ddphi_L)

# --- dimensional analysis: scale every symbol by its unit ------------------------------------------
ell, mu, T = sp.symbols("ell mu T", positive=True)
_UNITS = {
    **{sym: ell for sym in (s.r, s.L, s.d, s.f_G, s.x_G, s.y_G, s.x_P, s.y_P)},
    **{sym: mu for sym in (s.m_c, s.m_w, s.m_m)},
    **{sym: mu * ell**2 for sym in (s.I_c, s.I_w)},
    **{sym: ell / T for sym in (s.dx_G, s.dy_G, s.dx_P, s.dy_P)},
    **{sym: 1 / T for sym in (s.dphi_R, s.dphi_L, s.dtheta)},
    **{sym: ell / T**2 for sym in (s.ddx_G, s.ddy_G)},
    **{sym: 1 / T**2 for sym in (s.ddphi_R, s.ddphi_L)},
    **{sym: mu * ell**2 / T**2 for sym in (s.tau_R, s.tau_L)},
}


def homogeneous(expr: sp.Expr, unit: sp.Expr) -> bool:
    """True iff every term of ``expr`` has the dimension ``unit``."""
    scaled = expr.xreplace({k: k * u for k, u in _UNITS.items()})
    return is_zero(scaled - unit * expr)


def test_every_equation_names_an_existing_test():
    mod = sys.modules[__name__]
    for e in equations():
        assert hasattr(mod, e.test), f"{e.number}: no test {e.test}"
        assert e.verdict in ("agrees", "erratum")
        if e.is_erratum:
            assert e.cause and e.consequence, e.number


def test_the_paper_has_these_errata():
    assert sorted(e.number for e in equations() if e.is_erratum) == sorted([
        "(4)", "(11)", "(21)", "(27)", "text after (28)", "(35), (37)", "(38)", "(39)", "(40)-(43)",
        "(44) M", "(44) C", "(53)", "(62)"])


@pytest.mark.parametrize("number", [e.number for e in equations() if e.test == "test_printed_equations_that_agree"])
def test_printed_equations_that_agree(number):
    e = EQ[number]
    assert e.printed.shape == e.derived.shape
    assert is_zero(e.printed - e.derived), number


def test_eq4_heading_only_modulo_pi():
    e = EQ["(4)"]
    f = sp.lambdify([s.theta, s.dphi_R, s.dphi_L, s.r, s.L], e.printed[0])
    assert f(0.3, 1.0, 1.0, 0.06, 0.34) == pytest.approx(0.3)  # fine for |theta| < pi/2 forward
    assert f(3 * math.pi / 4, 1.0, 1.0, 0.06, 0.34) == pytest.approx(-math.pi / 4)  # off by pi
    vx, vy = math.cos(3 * math.pi / 4), math.sin(3 * math.pi / 4)
    assert math.atan2(vy, vx) == pytest.approx(3 * math.pi / 4)


def test_eq11_missing_radius():
    e = EQ["(11)"]
    assert e.printed - e.derived == sp.Matrix([[(1 - r) / 2, (1 - r) / 2], [0, 0]])
    # the derived map is dimensionally consistent, the printed one is not: V_G [m/s] from rad/s
    V_printed = (e.printed * s.delta)[0]
    V_derived = (e.derived * s.delta)[0]
    assert homogeneous(V_derived, ell / T) and not homogeneous(V_printed, ell / T)
    # (10) * (11) must give (12): with the derived (11) it does, with the printed one not
    assert is_zero(kin.unicycle_map() * e.derived - EQ["(12)"].printed)
    assert not is_zero(kin.unicycle_map() * e.printed - EQ["(12)"].printed)


def test_eq21_sign_of_d():
    e = EQ["(21)"]
    assert is_zero(e.printed[0] - e.derived[0] - (-2 * d * s.dtheta))
    # the derived form is (14) after (19)-(20): dx_G = dx_P - d dtheta sin, dy_G = dy_P + d dtheta cos
    c14 = s.dy_G * cos - s.dx_G * sin
    via = c14.xreplace({s.dx_G: s.dx_P - d * s.dtheta * sin, s.dy_G: s.dy_P + d * s.dtheta * cos})
    assert is_zero(via - e.derived[0])
    # and it is (36) in the coordinates at G, which the printed one is not
    back = {s.dx_P: s.dx_G + d * s.dtheta * sin, s.dy_P: s.dy_G - d * s.dtheta * cos}
    assert is_zero(e.derived[0].xreplace(back) - c14)
    assert is_zero(e.printed[0].xreplace(back) - (c14 - 2 * d * s.dtheta))


def test_eq27_row1_inherits_21():
    e = EQ["(27)"]
    diff = e.printed - e.derived
    expected = sp.zeros(3, 5)
    expected[0, 2] = -2 * d
    assert is_zero(diff - expected)
    # a motion of the reduced model (qdot = S delta), expressed at P, violates the printed row 1
    qd = D.S * s.delta
    dtheta_ = dth
    dxP = qd[0] + d * dtheta_ * sin
    dyP = qd[1] - d * dtheta_ * cos
    q5dot_P = sp.Matrix([dxP, dyP, dtheta_, s.dphi_R, s.dphi_L])
    assert is_zero(e.derived * q5dot_P)
    assert is_zero((e.printed * q5dot_P)[0] - (-2 * d * dtheta_))


def _one_form_twist(a: sp.Matrix, coords: list[sp.Symbol]) -> sp.Expr:
    """omega ^ d omega for omega = a . dq on three coordinates: a . curl(a)."""
    x, y, z = coords
    curl = sp.Matrix([sp.diff(a[2], y) - sp.diff(a[1], z), sp.diff(a[0], z) - sp.diff(a[2], x),
                      sp.diff(a[1], x) - sp.diff(a[0], y)])
    return canon((a.T * curl)[0])


def test_holonomic_statement_reversed():
    # (21) as a 1-form on (x_P, y_P, theta): non-integrable (Frobenius), both with the printed and the derived sign
    for row in (EQ["(27)"].printed[0, :3], EQ["(27)"].derived[0, :3]):
        assert _one_form_twist(row.T, [s.x_P, s.y_P, s.theta]) == -1
    # (22) - (23): constant coefficients 2l dtheta - r dphi_R + r dphi_L, so it is exact: integrable to (33)
    form = kin.pfaffian_forms()["(22)-(23)"]
    coords = list(s.q5_P)
    for i in range(5):
        for j in range(5):
            assert sp.diff(form[i], coords[j]) - sp.diff(form[j], coords[i]) == 0
    potential = sum(form[i] * coords[i] for i in range(5))  # its integral
    assert sp.solve(potential, s.theta) == [s.r * (s.phi_R - s.phi_L) / s.L]  # = c (phi_R - phi_L): (33)


def test_eq35_37_factor():
    e = EQ["(35), (37)"]
    assert is_zero(e.printed[0] - e.derived[0] - (c - r / 2) * (s.dphi_R + s.dphi_L))
    # adding (22) and (23) as printed gives the derived factor
    A = kin.constraint_matrix_5_P()
    summed = -((A[1, :] + A[2, :]) * s.q5dot_P)[0]  # = 2 (dx cos + dy sin) - r (dphi_R + dphi_L)
    lhs = s.dx_P * cos + s.dy_P * sin
    assert is_zero(summed - 2 * (lhs - e.derived[0]))
    assert homogeneous(e.derived[0], ell / T) and not homogeneous(e.printed[0], ell / T)


def test_eq38_A_S_nonzero():
    e = EQ["(38)"]
    assert is_zero(e.derived * D.S)
    AS = (e.printed * D.S).applyfunc(canon)
    assert is_zero(AS - sp.Matrix([[0, 0], [c - c * l, c - c * l]]))
    assert not is_zero(AS)
    # so S^T A^T lambda does not vanish for the printed A: (48) could not eliminate lambda
    assert not is_zero(D.S.T * e.printed.T * s.lam)


def test_eq39_missing_d():
    e = EQ["(39)"]
    cross = dth * (s.dy_G * cos - s.dx_G * sin)
    assert is_zero(e.printed[0] - e.derived[0] - m_c * (1 - d) * cross)
    assert homogeneous(e.derived[0], mu * ell**2 / T**2)
    assert not homogeneous(e.printed[0], mu * ell**2 / T**2)
    # numerically the printed K is the derived one with d = 1 m
    assert is_zero(e.printed[0] - e.derived[0].subs(d, 1))


def test_eq40_43_differences():
    e = EQ["(40)-(43)"]
    diff = (e.printed - e.derived).applyfunc(canon)
    expected = sp.Matrix([
        -m_c * (1 - d) * (ddth * sin + dth**2 * cos),
        m_c * (1 - d) * (ddth * cos - dth**2 * sin),
        m_c * c * (1 - d) * (s.ddy_G * cos - s.ddx_G * sin) + (c - r / 2) * s.lam2,
        -m_c * c * (1 - d) * (s.ddy_G * cos - s.ddx_G * sin) + (c - r / 2) * s.lam2,
    ])
    assert is_zero(diff - expected)
    # the derived equations are the Euler-Lagrange equations of K with the corrected A: every row has units of
    # force (rows 1-2) or torque (rows 3-4) once lambda carries N
    lam_units = {s.lam1: s.lam1 * mu * ell / T**2, s.lam2: s.lam2 * mu * ell / T**2}
    for i, unit in enumerate([mu * ell / T**2] * 2 + [mu * ell**2 / T**2] * 2):
        row = e.derived[i]
        scaled = row.xreplace({k: k * u for k, u in _UNITS.items()}).xreplace(lam_units)
        assert is_zero(scaled - unit * row), i


def test_eq44_M_missing_d():
    e = EQ["(44) M"]
    diff = e.printed - e.derived
    assert is_zero(diff - (1 - d) * D.M.applyfunc(lambda x: sp.diff(x, d)))
    # the translation-yaw coupling block must carry kg m
    assert homogeneous(D.M[0, 2] * s.ddphi_R, mu * ell / T**2)
    assert not homogeneous(e.printed[0, 2] * s.ddphi_R, mu * ell / T**2)


def test_eq44_C_shape_and_d():
    e = EQ["(44) C"]
    assert e.printed.shape == (3, 1) and D.C.shape == (4, 1) and D.M.shape == (4, 4)
    assert is_zero(e.printed - D.C[:3, :] - sp.Matrix([-m_c * (1 - d) * dth**2 * cos, -m_c * (1 - d) * dth**2 * sin, 0]))
    assert D.C[3] == 0


def test_eq48_to_50_reduction():
    # the elimination of lambda: S^T E = I and S^T A^T = 0 (corrected A)
    assert D.S.T * D.E == sp.eye(2)
    assert is_zero(D.S.T * D.A.T)
    for number in ("(48)", "(49)-(50)"):
        e = EQ[number]
        assert is_zero(e.printed - e.derived), number


def test_eq53_row2_signs():
    e = EQ["(53)"]
    assert is_zero(e.printed - e.derived - sp.Matrix([[0, 0], [-2 * c * f_G * cos, 2 * c * f_G * cos]]))
    # the derived Phi agrees with the paper's own (13); the printed one does not
    assert is_zero(EQ["(13)"].printed[:2, :] - e.derived)
    assert not is_zero(EQ["(13)"].printed[:2, :] - e.printed)
    # det of the printed Phi vanishes at theta = pi/4; the derived det is constant and nonzero
    det_p = canon(e.printed.det())
    assert is_zero(det_p - 2 * c**2 * l * f_G * sp.cos(2 * s.theta).expand(trig=True))
    assert det_p.subs(s.theta, sp.pi / 4) == 0
    assert is_zero(canon(e.derived.det()) + r**2 * f_G / L)


def test_eq60_inverts_49():
    e = EQ["(60)"]
    assert is_zero(e.printed - e.derived)
    # tau of (60) in (49) gives ddelta = u
    u = sp.Matrix(sp.symbols("u1 u2", real=True))
    tau = e.derived.xreplace({s.ddphi_R: u[0], s.ddphi_L: u[1]})
    dd = D.xdot[4:, 0].xreplace({s.tau_R: tau[0], s.tau_L: tau[1]})
    assert is_zero(dd - u)


def test_eq62_index():
    e = EQ["(62)"]
    kd1, kd2, ed1 = sp.symbols("k_d1 k_d2 edot1", real=True)
    assert sp.expand(e.printed - e.derived - sp.Matrix([(kd1 - kd2) * ed1, 0])) == sp.zeros(2, 1)
    assert e.printed != e.derived
    # with equal gains on both axes, as in Tests 1-4, the erratum has no effect
    assert sp.expand((e.printed - e.derived).subs(kd2, kd1)) == sp.zeros(2, 1)


# --- the simulation claims -----------------------------------------------------------------------
def test_characteristic_polynomial():
    """Linearise e'' = -k_p e - k_d e' - k_i z, z' = atan(gamma e) about 0: s^3 + k_d s^2 + k_p s + k_i gamma."""
    kp, kd, ki, g, sv = sp.symbols("k_p k_d k_i gamma s")
    e, ed, z = sp.symbols("e ed z")
    f = sp.Matrix([ed, -kp * e - kd * ed - ki * z, sp.atan(g * e)])
    Jac = f.jacobian([e, ed, z]).subs({e: 0, ed: 0, z: 0})
    poly = sp.expand((sv * sp.eye(3) - Jac).det())
    assert sp.expand(poly - (sv**3 + kd * sv**2 + kp * sv + ki * g)) == 0


def test_claims_test1_marginal():
    a = analyse(k_p=1, k_d=1, k_i=1, gamma=1)
    assert a.marginal and not a.stable
    assert sorted(abs(z.imag) for z in a.poles)[-1] == pytest.approx(1.0)
    assert min(abs(z.real) for z in a.poles) < 1e-9  # no decay: "eliminated after 9 s" cannot hold


def test_claims_test3_slower_than_test2():
    t2 = analyse(k_p=6, k_d=3, k_i=2, gamma=3)
    t3 = analyse(k_p=2, k_d=5, k_i=3, gamma=2)
    assert t2.stable and t3.stable
    assert t3.decay_rate < 0.1 < 0.7 < t2.decay_rate  # 0.0786 vs 0.702 1/s
    assert t3.settling_time_2pct > 10 * 2.0  # the claim is 2 s


def test_claims_test4_worst_case_perturbation():
    t4 = analyse(k_p=2, k_d=5, k_i=3, gamma=2)
    # the worst sinusoid with |eta| < 3 leaves an error amplitude of about 3.8 m
    assert 3.0 * t4.peak_gain > 3.0
    w = t4.peak_frequency
    s_ = 1j * w
    assert abs(s_ / (s_**3 + 5 * s_**2 + 2 * s_ + 6)) == pytest.approx(t4.peak_gain, rel=1e-9)
    ws = np.logspace(-3, 3, 20001)
    sj = 1j * ws
    assert np.abs(sj / (sj**3 + 5 * sj**2 + 2 * sj + 6)).max() <= t4.peak_gain * (1 + 1e-9)
