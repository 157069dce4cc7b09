"""Exact symbolic identities of the derivation (issue: foundation). Each would fail if the
derivation were wrong; all are simplified to zero modulo sin^2 + cos^2 = 1."""

from __future__ import annotations

import pytest
import sympy as sp

from derive.core import symbols as s
from derive.core.constrained import on_constraints
from derive.core.lagrange import euler_lagrange
from derive.core.simplify import canon, is_zero
from derive.models import derive
from derive.models.paper import constraints as kin

D = derive("paper")


def test_A_S_is_zero():
    assert is_zero(D.A * D.S)
    assert D.A.shape == (2, 4) and D.S.shape == (4, 2)


def test_S_is_a_basis_of_the_null_space():
    # rank 2: the lower 2x2 block of S is the identity
    assert D.S[2:, :] == sp.eye(2)
    # and A has full row rank 2 (a nonzero 2x2 minor: columns x_G, y_G)
    assert canon(D.A[:, :2].det()) == 1


def test_ST_E_is_identity():
    assert D.S.T * D.E == sp.eye(2)


def test_ST_AT_is_zero():
    assert is_zero(D.S.T * D.A.T)


def test_mass_matrix_symmetric():
    """A Hessian is symmetric by construction: this guards a refactor that would build M another way
    (from the Euler-Lagrange terms, say), not the present code."""
    assert is_zero(D.M - D.M.T)


def test_mass_matrix_is_the_hessian_of_K_and_K_is_quadratic():
    assert is_zero(sp.Rational(1, 2) * (s.qdot.T * D.M * s.qdot)[0, 0] - D.K)


def test_mass_matrix_positive_definite_condition():
    """M > 0 iff I + I_w/(2c^2) > m_c^2 d^2 / m: the leading minors, in closed form.

    Rotating (dx_G, dy_G) into the heading frame is orthogonal, so definiteness is read on
    the velocities (v_long, v_lat, dphi_R, dphi_L); eliminating v_lat leaves the wheels' block
    I_w 1 + (I - m_c^2 d^2/m) c^2 [1 -1; -1 1] plus the longitudinal m.
    """
    R = sp.Matrix([[sp.cos(s.theta), -sp.sin(s.theta), 0, 0],
                   [sp.sin(s.theta), sp.cos(s.theta), 0, 0],
                   [0, 0, 1, 0], [0, 0, 0, 1]])
    Mb = (R.T * D.M * R).applyfunc(canon)  # constant: no theta left
    assert not any(e.has(s.theta) for e in Mb)
    minors = [canon(Mb[:k, :k].det()) for k in range(1, 5)]
    m, c = s.m, s.c
    eff = s.I - s.m_c**2 * s.d**2 / m  # yaw inertia left after the lateral elimination
    assert is_zero(minors[0] - m)
    assert is_zero(minors[1] - m**2)
    assert is_zero(minors[2] - m * (m * (s.I_w + eff * c**2)))
    assert is_zero(minors[3] - m**2 * s.I_w * (s.I_w + 2 * eff * c**2))
    # so M > 0 iff I_w + 2 eff c^2 > 0, i.e. I + I_w/(2 c^2) > m_c^2 d^2 / m;
    # the parallel-axis theorem (I_c >= m_c d^2 >= m_c^2 d^2 / m) makes it hold for a real body.
    # Positive parameters alone do not suffice: a counterexample with a long offset d.
    bad = {s.r: 0.06, s.L: 0.34, s.f_G: 0.1, s.d: 0.5, s.m_c: 2.0, s.m_w: 0.01, s.m_m: 0.0, s.I_c: 1e-4, s.I_w: 1e-6}
    eig = sp.Matrix(Mb.subs(bad)).evalf()
    import numpy as np

    assert np.linalg.eigvalsh(np.array(eig, dtype=float)).min() < 0


def test_euler_lagrange_equals_M_qddot_plus_C():
    EL = euler_lagrange(D.K)
    assert is_zero(EL - (D.M * s.qddot + D.C))


def test_five_coordinate_and_reduced_constraints_admit_the_same_motions():
    # every reduced motion qdot = S delta satisfies the three constraints of (27) ...
    S5 = kin.holonomic_elimination() * D.S
    assert is_zero(kin.constraint_matrix_5() * S5)
    # ... and the five-coordinate model has exactly 2 freedoms too (rank A5 = 3)
    assert kin.constraint_matrix_5().subs(s.theta, sp.Rational(3, 10)).rank() == 3
    # the rolling rows coincide after theta = c (phi_R - phi_L): their difference is (32)
    A3 = kin.eliminated_constraints()
    assert is_zero(A3[1, :] - A3[2, :])


def test_det_phi_closed_form_and_singular_iff_fG_zero():
    assert is_zero(D.Phi_det - (-s.r**2 * s.f_G / s.L))
    assert sp.solve(D.Phi_det, s.f_G) == [0]
    assert is_zero(D.Phi * D.Phi_inv - sp.eye(2))


def test_yddot_equals_v_under_the_torque_law():
    ddelta = D.xdot[4:, 0].xreplace({s.tau_R: D.torque[0], s.tau_L: D.torque[1]})
    ydd = D.Phi_dot * s.delta + D.Phi * ddelta
    assert is_zero(ydd - s.v)


def test_output_acceleration_is_second_derivative_of_h():
    ydot = on_constraints(s.jacobian_q(D.h) * s.qdot, D.S)
    ydd = on_constraints(s.ddt(ydot), D.S)
    assert is_zero(ydd - D.ydd)


def test_power_balance_constraint_forces_do_no_work():
    K = on_constraints(D.K, D.S)
    ddelta = D.xdot[4:, 0]
    dKdt = on_constraints(s.ddt(K), D.S).xreplace({s.ddphi_R: ddelta[0], s.ddphi_L: ddelta[1]})
    assert is_zero(dKdt - (s.tau.T * s.delta)[0, 0])
    # the bias n of (48) is gyroscopic: delta^T n = 0
    assert is_zero((s.delta.T * D.bias)[0, 0])


def test_front_point_velocity_of_13_equals_phi_delta():
    Fdot = kin.front_point_kinematics() * s.delta
    assert is_zero(Fdot[:2, 0] - D.Phi * s.delta)


def test_lagrange_multipliers_make_44_hold():
    """With ddelta from (49) and lambda from the elimination, M qddot + C = E tau - A^T lambda."""
    dd = D.xdot[4:, 0]
    sub = {s.ddphi_R: dd[0], s.ddphi_L: dd[1]}
    lam = D.lam.xreplace(sub)
    qdd = (D.S * dd + D.S_dot * s.delta)
    res = on_constraints(D.M * qdd + D.C - D.E * s.tau + D.A.T * lam, D.S)
    assert is_zero(res)


def test_reduced_inertia_is_constant_and_positive():
    assert not any(e.has(s.theta) for e in D.SMS)
    a, b = D.SMS[0, 0], D.SMS[0, 1]
    # eigenvalues a + b = m r^2/2 + ... > 0 and a - b = 2 I c^2 + I_w > 0 for positive parameters
    assert is_zero(a + b - (s.m * s.r**2 / 2 + s.I_w))
    assert is_zero(a - b - (2 * s.I * s.c**2 + s.I_w))


@pytest.mark.parametrize("name", ["S_dot", "Phi_dot"])
def test_time_derivatives_by_chain_rule(name):
    """dS/dt and dPhi/dt against a derivation with explicit functions of time."""
    t = sp.Symbol("t")
    fx, fy, fR, fL = (sp.Function(n)(t) for n in ("x", "y", "pR", "pL"))
    theta_t = s.c * (fR - fL)
    mat = D.S if name == "S_dot" else D.Phi
    timed = mat.xreplace({s.theta: theta_t, s.x_G: fx, s.y_G: fy})
    diff = timed.diff(t)
    back = {fR.diff(t): s.dphi_R, fL.diff(t): s.dphi_L}
    got = diff.xreplace(back).xreplace({theta_t: s.theta})
    got = got.applyfunc(lambda e: e.subs(theta_t, s.theta))
    assert is_zero(got - getattr(D, name))


@pytest.mark.slow
def test_lumped_model_derived_a_second_way_with_sympy_mechanics():
    """LagrangesMethod on the same K (39) with the nonholonomic constraints and the torques as
    generalised forces gives the constrained accelerations of our reduced dynamics (49)."""
    import numpy as np
    from sympy.physics import mechanics as me

    from derive.models.paper.energy import lumped_kinetic_energy

    t = me.dynamicsymbols._t
    q_t = me.dynamicsymbols("x y phi_R phi_L")
    qd_t = [v.diff(t) for v in q_t]
    th = s.c * (q_t[2] - q_t[3])
    K = lumped_kinetic_energy().xreplace({s.theta: th, **dict(zip(s.qdot, qd_t))})
    lag = K + s.tau_R * q_t[2] + s.tau_L * q_t[3]  # tau does the work tau . dphi
    cons = [-sp.sin(th) * qd_t[0] + sp.cos(th) * qd_t[1],
            -sp.cos(th) * qd_t[0] - sp.sin(th) * qd_t[1] + s.r / 2 * (qd_t[2] + qd_t[3])]
    lm = me.LagrangesMethod(lag, q_t, nonhol_coneqs=cons)
    lm.form_lagranges_equations()
    sub = {**dict(zip(qd_t, s.qdot)), **dict(zip(q_t, s.q))}
    args = [list(s.q), list(s.qdot), list(s.tau), list(s.PARAMS)]
    Mf = sp.lambdify(args, lm.mass_matrix_full.xreplace(sub))
    ff = sp.lambdify(args, lm.forcing_full.xreplace(sub))
    ours = sp.lambdify(args, (D.S * D.xdot[4:, 0] + D.S_dot * s.delta).xreplace({s.theta: s.theta_of_q}))
    rng = np.random.default_rng(31)
    for _ in range(20):
        p = [0.06, 0.34, 0.12, 0.02, 0.575, 0.332, 0.595, 4.15e-4, 6.609e-4] * rng.uniform(0.7, 1.3, 9)
        q = rng.uniform(-3, 3, 4)
        delta = rng.uniform(-5, 5, 2)
        th_v = p[0] / p[1] * (q[2] - q[3])
        qdot = np.array([p[0] / 2 * np.cos(th_v) * delta.sum(), p[0] / 2 * np.sin(th_v) * delta.sum(), *delta])
        tau = rng.uniform(-0.2, 0.2, 2)
        sol = np.linalg.solve(np.asarray(Mf(q, qdot, tau, p), float), np.asarray(ff(q, qdot, tau, p), float).reshape(-1))
        np.testing.assert_allclose(np.asarray(ours(q, qdot, tau, p), float).reshape(-1), sol[4:8], rtol=1e-9, atol=1e-12)
