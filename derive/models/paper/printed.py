"""The paper's equations as printed, transcribed with their numbers, beside the derived ones.

Each :class:`Printed` holds the printed form (our transcription of the OCR'd text, with the
reading of any garbled symbol recorded in ``reading``) and the derived form of the same
quantity. ``verdict`` is ``"agrees"`` or ``"erratum"``; tests/test_conformance.py proves
each verdict and pins each erratum's exact difference, and ``generated/docs/errata.md`` is
written from this list.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ...core import symbols as s
from ...core.constrained import Derivation
from . import constraints as kin

# symbols that appear only in printed forms
V_G, omega = sp.symbols("V_G omega", real=True)
n1 = 2 * s.f_G * sp.sin(s.theta) / s.L  # (13)
n2 = 2 * s.f_G * sp.cos(s.theta) / s.L
ddtheta = sp.Symbol("ddtheta", real=True)
cos, sin = sp.cos(s.theta), sp.sin(s.theta)
dth = s.c * (s.dphi_R - s.dphi_L)  # theta' on the reduced coordinates
ddth = s.c * (s.ddphi_R - s.ddphi_L)


@dataclass(frozen=True)
class Printed:
    """One printed equation of the paper and the derived form of the same quantity."""

    number: str
    quantity: str
    printed: sp.Matrix
    derived: sp.Matrix
    verdict: str  # "agrees" | "erratum"
    test: str  # the test in tests/test_conformance.py that proves the verdict
    cause: str = ""
    consequence: str = ""
    reading: str = ""
    printed_text: str = ""  # short forms for the errata table
    derived_text: str = ""

    @property
    def is_erratum(self) -> bool:
        return self.verdict == "erratum"


def _M(*rows) -> sp.Matrix:
    return sp.Matrix(rows)


def _el_lhs(D: Derivation) -> sp.Matrix:
    """Derived left sides of (40)-(43): M qddot + C - E tau + A^T lambda (the sign convention of (44))."""
    return D.M * s.qddot + D.C - D.E * s.tau + D.A.T * s.lam


#: the printed equations that are dimension errata (the rest of the errata are signs, omissions, ...)
DIMENSION_ERRATA = ("(11)", "(35), (37)", "(38)", "(39)", "(40)-(43)", "(44) M", "(44) C")

_EQUATIONS: dict[int, tuple[Derivation, tuple]] = {}


def equations(D: Derivation) -> tuple[Printed, ...]:
    """Every printed equation beside its derived form, ``D`` the paper model's derivation (once per ``D``)."""
    hit = _EQUATIONS.get(id(D))
    if hit is None or hit[0] is not D:
        hit = _EQUATIONS[id(D)] = (D, _equations(D))
    return hit[1]


def _equations(D: Derivation) -> tuple[Printed, ...]:
    W = kin.wheel_kinematics()
    G12 = kin.body_kinematics()
    F13 = kin.front_point_kinematics()
    A5P = kin.constraint_matrix_5_P()
    m, mc, I, Iw, c, l, r, d, fG = s.m, s.m_c, s.I, s.I_w, s.c, s.l, s.r, s.d, s.f_G
    dxP, dyP, dthP = s.dx_P, s.dy_P, s.dtheta
    out: list[Printed] = []
    add = out.append

    # --- kinematics (2)-(13) ------------------------------------------------------------------
    vel = G12 * s.delta
    add(Printed("(2)-(3)", "velocity of G along the heading: [dx_G, dy_G] = V_G [cos, sin]",
                _M(V_G * cos, V_G * sin).xreplace({V_G: (W * s.delta)[0]}), vel[:2, :], "agrees",
                "test_printed_equations_that_agree"))
    add(Printed("(4)", "heading from the velocity: theta = atan(dy_G / dx_G)",
                _M(sp.atan(vel[1] / vel[0])), _M(s.theta), "erratum", "test_eq4_heading_only_modulo_pi",
                printed_text="θ = atan(ẏ_G / ẋ_G)", derived_text="θ = atan2(ẏ_G, ẋ_G) for V_G > 0",
                cause="atan(dy/dx) returns a value in (-pi/2, pi/2): it equals theta only modulo pi "
                      "(and is undefined at rest); for theta = 3 pi/4 moving forward it gives -pi/4",
                consequence="correct form: theta = atan2(dy_G, dx_G) when V_G > 0; not used further by the paper"))
    add(Printed("(5), (7), (8)", "wheel rim speeds V_R, V_L = r dphi_R, r dphi_L", _M(s.r * s.dphi_R, s.r * s.dphi_L),
                kin.wheel_speeds(), "agrees", "test_printed_equations_that_agree"))
    add(Printed("(6), (9)", "V_G = (V_L + V_R)/2, omega = (V_R - V_L)/L = (r/L)(dphi_R - dphi_L)",
                _M((s.r * s.dphi_L + s.r * s.dphi_R) / 2, s.r / s.L * (s.dphi_R - s.dphi_L)),
                W * s.delta, "agrees", "test_printed_equations_that_agree"))
    add(Printed("(10)", "unicycle map [V_G, omega] -> [dx_G, dy_G, dtheta]",
                _M([cos, 0], [sin, 0], [0, 1]), kin.unicycle_map(), "agrees", "test_printed_equations_that_agree"))
    add(Printed("(11)", "wheel map delta -> [V_G, omega]",
                _M([sp.Rational(1, 2), sp.Rational(1, 2)], [s.r / s.L, -s.r / s.L]), W, "erratum",
                "test_eq11_missing_radius",
                printed_text="[1/2, 1/2; r/L, −r/L]", derived_text="[r/2, r/2; r/L, −r/L]",
                cause="row 1 lacks the wheel radius: it maps rad/s to m/s, so it needs a length; "
                      "with (6)-(8), V_G = (r/2)(dphi_R + dphi_L)",
                consequence="(10)*(11) as printed does not give (12) as printed; (12) is right"))
    add(Printed("(12)", "body map delta -> [dx_G, dy_G, dtheta]",
                _M([s.r / 2 * cos, s.r / 2 * cos], [s.r / 2 * sin, s.r / 2 * sin], [s.r / s.L, -s.r / s.L]),
                G12, "agrees", "test_printed_equations_that_agree"))
    add(Printed("(13)", "front-point map delta -> [dx_F, dy_F, dtheta], n1 = 2 f_G sin/L, n2 = 2 f_G cos/L",
                s.r / 2 * _M([cos - n1, cos + n1], [sin + n2, sin - n2], [2 / s.L, -2 / s.L]),
                F13, "agrees", "test_printed_equations_that_agree"))

    # --- constraints (14)-(27) ----------------------------------------------------------------
    add(Printed("(14)", "no lateral velocity of G: dy_G cos - dx_G sin = 0",
                _M(s.dy_G * cos - s.dx_G * sin), (kin.constraint_matrix_5()[0, :] * s.q5dot_G), "agrees",
                "test_printed_equations_that_agree"))
    add(Printed("(15)-(16)", "P, d behind G: x_P = x_G - d cos, y_P = y_G - d sin",
                _M(s.x_G - d * cos, s.y_G - d * sin),
                _M(s.x_P, s.y_P).xreplace({s.x_P: s.x_G - d * cos, s.y_P: s.y_G - d * sin}), "agrees",
                "test_printed_equations_that_agree"))
    # velocities of P from (15)-(16): d/dt with dtheta
    dP = _M(s.dx_G + d * s.dtheta * sin, s.dy_G - d * s.dtheta * cos)
    dP_derived = sp.Matrix([sp.diff(s.x_G - d * cos, s.theta) * s.dtheta + s.dx_G,
                            sp.diff(s.y_G - d * sin, s.theta) * s.dtheta + s.dy_G])
    add(Printed("(17)-(20)", "velocity of P and its inverse: dx_P = dx_G + d dtheta sin, dy_P = dy_G - d dtheta cos",
                dP, dP_derived, "agrees", "test_printed_equations_that_agree"))
    # (21): from (14) with (19)-(20)
    printed21 = _M(dyP * cos - dxP * sin - d * dthP)
    derived21 = (A5P[0, :] * s.q5dot_P)
    add(Printed("(21)", "lateral constraint in the coordinates at P",
                printed21, derived21, "erratum", "test_eq21_sign_of_d",
                printed_text="ẏ_P cos θ − ẋ_P sin θ − d θ̇ = 0", derived_text="ẏ_P cos θ − ẋ_P sin θ + d θ̇ = 0",
                cause="substituting (19)-(20) into (14) gives dy_P cos - dx_P sin + d dtheta = 0: the sign of "
                      "d dtheta is wrong (printed - derived = -2 d dtheta)",
                consequence="row 1 of (27) inherits the sign (-d for +d); the printed (21) does not hold "
                            "on motions that satisfy (14), and it is not (36) in the coordinates at G"))
    add(Printed("(22)-(23)", "rolling without slip of the right and left wheels",
                _M(dxP * cos + dyP * sin + l * dthP - s.dphi_R * r, dxP * cos + dyP * sin - l * dthP - s.dphi_L * r),
                -(A5P[1:, :] * s.q5dot_P), "agrees", "test_printed_equations_that_agree"))
    add(Printed("(27)", "A(q) of the five-coordinate model at P",
                _M([-sin, cos, -d, 0, 0], [-cos, -sin, -l, r, 0], [-cos, -sin, l, 0, r]), A5P, "erratum",
                "test_eq27_row1_inherits_21",
                printed_text="row 1: [−sin θ, cos θ, −d, 0, 0]", derived_text="row 1: [−sin θ, cos θ, +d, 0, 0]",
                cause="entry (1,3) is -d; the derivation from (14), (19), (20) gives +d (the erratum of (21))",
                consequence="a motion of the reduced model (qdot = S delta) violates the printed row 1 by 2 d dtheta"))
    add(Printed("text after (28)", "\"(22) and (23) are the nonholonomic constraint and (21) is the holonomic constraint\"",
                _M(0), _M(1), "erratum", "test_holonomic_statement_reversed",
                printed_text="(21) holonomic; (22), (23) nonholonomic", derived_text="(21) nonholonomic; (22) − (23) holonomic, giving (33)",
                cause="the 1-form of (21) is not integrable (omega ^ d omega = -d theta ^ dx ^ dy != 0), so (21) is "
                      "nonholonomic; the difference of (22) and (23), 2 l dtheta - r dphi_R + r dphi_L, is exact "
                      "and integrates to (33): that is the holonomic one",
                consequence="the text itself uses the correct classification at (32)-(33)",
                reading="a statement, not an equation: 0 stands for 'holonomic', 1 for 'nonholonomic' in the table"))

    # --- reduction (32)-(38) ------------------------------------------------------------------
    add(Printed("(32)", "(22) - (23): 2 l dtheta = r (dphi_R - dphi_L)",
                _M(2 * l * s.dtheta - r * (s.dphi_R - s.dphi_L)),
                (A5P[2, :] - A5P[1, :]) * s.q5dot_P, "agrees", "test_printed_equations_that_agree"))
    add(Printed("(33)", "theta = c (phi_R - phi_L), c = r / (2 l)", _M(s.r / (2 * l) * (s.phi_R - s.phi_L)),
                _M(s.theta_of_q), "agrees", "test_printed_equations_that_agree"))
    sum_derived = _M(r / 2 * (s.dphi_R + s.dphi_L))
    add(Printed("(35), (37)", "(22) + (23): dx cos + dy sin = ... (dphi_R + dphi_L)",
                _M(s.c * (s.dphi_R + s.dphi_L)), sum_derived, "erratum", "test_eq35_37_factor",
                printed_text="ẋ cos θ + ẏ sin θ = c (φ̇_R + φ̇_L)", derived_text="ẋ cos θ + ẏ sin θ = (r/2)(φ̇_R + φ̇_L) = c l (φ̇_R + φ̇_L)",
                cause="adding (22) and (23) gives 2 (dx cos + dy sin) = r (dphi_R + dphi_L): the factor is r/2 = c l, "
                      "not c = r/(2l); c (dphi_R + dphi_L) is in rad/s where the left side is in m/s",
                consequence="the reduced A of (38) inherits it, and with it A S != 0"))
    add(Printed("(36)", "no lateral velocity of G: dx_G sin - dy_G cos = 0", _M(s.dx_G * sin - s.dy_G * cos),
                -(D.A[0, :] * s.qdot), "agrees", "test_printed_equations_that_agree"))
    add(Printed("(38)", "reduced A(q), 2x4", _M([-sin, cos, 0, 0], [-cos, -sin, s.c, s.c]), D.A, "erratum",
                "test_eq38_A_S_nonzero",
                printed_text="row 2: [−cos θ, −sin θ, c, c]", derived_text="row 2: [−cos θ, −sin θ, r/2, r/2]",
                cause="row 2 carries c where (35)-(37), correctly added, give r/2; with the printed A, "
                      "A S = [0, 0; c - c l, c - c l] != 0 (it vanishes only if l = 1, a length equal to a number)",
                consequence="(48) eliminates lambda with S^T A^T = 0, which fails for the printed A; the multipliers "
                            "enter (42)-(43) as c lambda_2 instead of (r/2) lambda_2"))

    # --- dynamics (39)-(45) ---------------------------------------------------------------------
    K_printed = (sp.Rational(1, 2) * m * (s.dx_G**2 + s.dy_G**2) + mc * dth * (s.dy_G * cos - s.dx_G * sin)
                 + sp.Rational(1, 2) * Iw * (s.dphi_R**2 + s.dphi_L**2) + sp.Rational(1, 2) * I * dth**2)
    add(Printed("(39)", "kinetic energy K", _M(K_printed), _M(D.K), "erratum", "test_eq39_missing_d",
                printed_text="… + m_c c (φ̇_R − φ̇_L)(ẏ_G cos θ − ẋ_G sin θ) + …", derived_text="… + m_c d c (φ̇_R − φ̇_L)(ẏ_G cos θ − ẋ_G sin θ) + …",
                cause="the cross term m_c c (dphi_R - dphi_L)(dy_G cos - dx_G sin) has units kg m/s^2, not J: it "
                      "lacks the length d, the offset of the platform's mass centre (the contract's d)",
                consequence="(40)-(44) inherit the missing d in every m_c term",
                reading="'m_c c (dphi_R - . phi_L)' read as m_c c (dphi_R - dphi_L)"))
    EL = _el_lhs(D)
    printed_EL = _M(
        m * s.ddx_G - mc * (ddth * sin + dth**2 * cos) - s.lam1 * sin - s.lam2 * cos,
        m * s.ddy_G + mc * (ddth * cos - dth**2 * sin) + s.lam1 * cos - s.lam2 * sin,
        mc * c * (s.ddy_G * cos - s.ddx_G * sin) + (I * c**2 + Iw) * s.ddphi_R - I * c**2 * s.ddphi_L - s.tau_R + c * s.lam2,
        -mc * c * (s.ddy_G * cos - s.ddx_G * sin) - I * c**2 * s.ddphi_R + (I * c**2 + Iw) * s.ddphi_L - s.tau_L + c * s.lam2,
    )
    add(Printed("(40)-(43)", "Euler-Lagrange equations with multipliers", printed_EL, EL, "erratum",
                "test_eq40_43_differences",
                printed_text="m_c (θ̈ sin θ + θ̇² cos θ), …, + c λ_2", derived_text="m_c d (θ̈ sin θ + θ̇² cos θ), …, + (r/2) λ_2",
                cause="every m_c term lacks d (from (39)), and the multiplier enters (42)-(43) as c lambda_2 where the "
                      "corrected A of (38) gives (r/2) lambda_2",
                consequence="with the printed equations the reduced dynamics would have the wrong coupling; the "
                            "lambda-free form (48) is unaffected by the multiplier error once A is corrected",
                reading="theta'' in (40)-(41) is c (phi_R'' - phi_L''); theta_R'', theta_L'' in (42)-(43) read as phi_R'', phi_L''"))
    # (31): d/dt dK/dqdot_i - dK/dq_i = Q_i - a_1i lambda_1 - a_2i lambda_2, with Q = E tau and a_ji of A
    el31 = sp.Matrix([s.ddt(sp.diff(D.K, s.qdot[i])) - s.dq(D.K, i) for i in range(4)])
    Q = D.E * s.tau
    add(Printed("(31)", "Lagrange equations with multipliers, i = 1..4",
                el31 - (Q - D.A.T * s.lam), D.M * s.qddot + D.C - D.E * s.tau + D.A.T * s.lam, "agrees",
                "test_printed_equations_that_agree",
                reading="d/dx read as d/dt; a_ji taken from the reduced A (i runs over the four coordinates of (34)), "
                        "corrected as in (38)"))
    add(Printed("(44) M", "inertia matrix M(q)",
                _M([m, 0, -mc * c * sin, mc * c * sin], [0, m, mc * c * cos, -mc * c * cos],
                   [-mc * c * sin, mc * c * cos, I * c**2 + Iw, -I * c**2],
                   [mc * c * sin, -mc * c * cos, -I * c**2, I * c**2 + Iw]),
                D.M, "erratum", "test_eq44_M_missing_d",
                printed_text="M_13 = −m_c c sin θ, M_23 = m_c c cos θ, …", derived_text="M_13 = −m_c d c sin θ, M_23 = m_c d c cos θ, …",
                cause="the coupling entries lack d (from (39)): M_13 maps rad/s^2 to N, so it needs kg m, not kg",
                consequence="a simulation with the printed M has the wrong coupling between translation and yaw"))
    add(Printed("(44) C", "velocity terms C(q, qdot)",
                _M(-mc * dth**2 * cos, -mc * dth**2 * sin, 0), D.C, "erratum", "test_eq44_C_shape_and_d",
                printed_text="C = [−m_c θ̇² cos θ; −m_c θ̇² sin θ; 0] (3 rows)", derived_text="C = [−m_c d θ̇² cos θ; −m_c d θ̇² sin θ; 0; 0]",
                cause="C is printed with 3 entries for 4 coordinates (its 4th entry, 0, is missing) and lacks d",
                consequence="M qddot + C in (44) is not defined as printed (4 + 3 rows)",
                reading="theta' in C is c (phi_R' - phi_L')"))
    add(Printed("(44) E", "input matrix E", _M([0, 0], [0, 0], [1, 0], [0, 1]), D.E, "agrees",
                "test_printed_equations_that_agree"))
    add(Printed("(45)", "null-space basis S(q)", _M([c * l * cos, c * l * cos], [c * l * sin, c * l * sin], [1, 0], [0, 1]),
                D.S, "agrees", "test_printed_equations_that_agree"))

    # --- reduced dynamics (48)-(50) -------------------------------------------------------------
    on = {s.dx_G: (D.S * s.delta)[0], s.dy_G: (D.S * s.delta)[1]}
    lhs48 = (D.S.T * D.M * (D.S * s.ddelta + D.S_dot * s.delta) + D.S.T * D.C).xreplace(on)
    add(Printed("(46)-(47)", "qdot = S delta with delta = [dphi_R, dphi_L]: the last two rows of S delta are delta",
                (D.S * s.delta)[2:, :], s.delta, "agrees", "test_printed_equations_that_agree",
                reading="(47) printed as [phi_R, dphi_I]: read as [dphi_R, dphi_L]"))
    add(Printed("(48)", "S^T M (S ddelta + Sdot delta) + S^T C = tau (lambda eliminated)",
                lhs48, D.SMS * s.ddelta + D.bias, "agrees", "test_eq48_to_50_reduction",
                reading="valid because S^T E = I and S^T A^T = 0 hold for the corrected A of (38)"))
    add(Printed("(49)-(50)", "state-space form xdot = [S delta; rho + (S^T M S)^-1 tau]",
                sp.Matrix.vstack(D.S * s.delta, D.SMS_inv * (-D.S.T * D.M * D.S_dot * s.delta - D.S.T * D.C) + D.SMS_inv * s.tau),
                D.xdot, "agrees", "test_eq48_to_50_reduction"))

    # --- output and linearisation (51)-(61) -----------------------------------------------------
    add(Printed("(51)", "output y = h(q) = [x_G + f_G cos, y_G + f_G sin]", _M(s.x_G + fG * cos, s.y_G + fG * sin),
                D.h, "agrees", "test_printed_equations_that_agree"))
    add(Printed("(52)", "ydot = J_h S delta = Phi delta", s.jacobian_q(D.h) * D.S * s.delta, D.Phi * s.delta, "agrees",
                "test_printed_equations_that_agree"))
    Phi_printed = _M([c * l * cos - c * fG * sin, c * l * cos + c * fG * sin],
                     [c * l * sin - c * fG * cos, c * l * sin + c * fG * cos])
    add(Printed("(53)", "decoupling matrix Phi = J_h S", Phi_printed, D.Phi, "erratum", "test_eq53_row2_signs",
                printed_text="row 2: [c l sin θ − c f_G cos θ, c l sin θ + c f_G cos θ]", derived_text="row 2: [c l sin θ + c f_G cos θ, c l sin θ − c f_G cos θ]",
                cause="row 2 has the signs of its f_G terms swapped: J_h S gives [c l sin + c f_G cos, c l sin - c f_G cos], "
                      "as does the paper's own (13)",
                consequence="det of the printed Phi is 2 c^2 l f_G cos(2 theta): singular at theta = pi/4 + k pi/2, four "
                            "times on every lap of the ellipse, so the torque law (57) fails there; the derived "
                            "det Phi = -r^2 f_G / L never vanishes for f_G != 0"))
    add(Printed("(54)", "yddot = Phi_dot delta + Phi ddelta", D.Phi_dot * s.delta + D.Phi * s.ddelta,
                s.ddt(D.Phi * s.delta).xreplace(on),
                "agrees", "test_printed_equations_that_agree",
                reading="the text says 'differentiate (46) again'; it is (52) that is differentiated"))
    u = s.ddelta
    add(Printed("(55)-(57)", "input transformation u = Phi^-1 (v - Phi_dot delta)", D.Phi_inv * (s.v - D.Phi_dot * s.delta),
                D.u_law, "agrees", "test_printed_equations_that_agree"))
    add(Printed("(58)-(59)", "yddot = v under (57); xdot = [S delta; u]",
                (D.Phi_dot * s.delta + D.Phi * D.u_law), s.v, "agrees", "test_printed_equations_that_agree"))
    add(Printed("(60)", "torque law tau = S^T (M Sdot delta + C) + S^T M S u",
                (D.S.T * (D.M * D.S_dot * s.delta + D.C)).xreplace(on) + D.SMS * u,
                D.bias + D.SMS * u, "agrees", "test_eq60_inverts_49"))

    yd_dd = sp.Matrix(sp.symbols("ydd_d1 ydd_d2", real=True))
    add(Printed("(61)", "error dynamics: with e = y - y_d and (58), edd = v - ydd_d",
                s.v - yd_dd, (D.Phi_dot * s.delta + D.Phi * D.u_law) - yd_dd, "agrees",
                "test_printed_equations_that_agree"))

    # --- control law (62) ---------------------------------------------------------------------
    e1, e2, ed1, ed2, z1, z2, yd1, yd2 = sp.symbols("e1 e2 edot1 edot2 z1 z2 yddd1 yddd2", real=True)
    kp1, kp2, kd1, kd2, ki1, ki2 = sp.symbols("k_p1 k_p2 k_d1 k_d2 k_i1 k_i2", real=True)
    add(Printed("(62)", "nonlinear PID v",
                _M(yd1 - kp1 * e1 - kd2 * ed1 - ki1 * z1, yd2 - kp2 * e2 - kd2 * ed2 - ki2 * z2),
                _M(yd1 - kp1 * e1 - kd1 * ed1 - ki1 * z1, yd2 - kp2 * e2 - kd2 * ed2 - ki2 * z2), "erratum",
                "test_eq62_index",
                printed_text="v_1 = ÿ_d1 − k_p1 e_1 − k_d2 ė_1 − k_i1 z_1", derived_text="v_1 = ÿ_d1 − k_p1 e_1 − k_d1 ė_1 − k_i1 z_1",
                cause="row 1 uses k_d2, the derivative gain of axis 2, where every other gain of row 1 is of axis 1",
                consequence="harmless when both axes share gains, as in Tests 1-4; with per-axis gains row 1 would "
                            "couple the axes' tuning",
                reading="z_i = int_0^t atan(gamma_i e_i) dt"))
    return tuple(out)


def errata(D: Derivation) -> tuple[Printed, ...]:
    return tuple(e for e in equations(D) if e.is_erratum)
