"""The rigid-body model beside the paper's lumped K (39): closed-form difference, the exact lumped
mapping, an independent derivation with sympy.physics.mechanics, and the runtime."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import a4wd1_codegen as a4
from a4wd1_codegen.params import RigidBodyParams
from derive.core import symbols as s
from derive.core.simplify import is_zero
from derive.models import derive
from derive.models.paper.energy import lumped_kinetic_energy
from derive.models.rigid_body.energy import rigid_kinetic_energy

DP, DR = derive("paper"), derive("rigid_body")
dth = s.c * (s.dphi_R - s.dphi_L)
v_lat = s.dy_G * sp.cos(s.theta) - s.dx_G * sp.sin(s.theta)


def _expected_dK():
    return (s.m_m * s.f_G * dth * v_lat  # the arm's cross term
            + sp.Rational(1, 2) * s.I_w * (s.dphi_R**2 + s.dphi_L**2)  # four wheels spin, (39) counts two
            + sp.Rational(1, 2) * (4 * s.m_w * (s.a**2 + s.l**2)  # the wheel masses' parallel-axis yaw inertia
                                   + 4 * s.I_wz - 4 * s.I_w  # wheels' yaw inertia where (39) puts their spin inertia
                                   + s.m_m * s.f_G**2) * dth**2)  # the arm's yaw inertia about G


def test_K_rigid_minus_K_paper_in_closed_form():
    dK = rigid_kinetic_energy() - lumped_kinetic_energy()
    assert is_zero(dK - _expected_dK())


def test_exact_lumped_mapping():
    """(39) reproduces the rigid-body model exactly with d' = d + m_m f_G / m_c, I_w' = 2 I_w and
    I_c' = I_c + 4 m_w (a^2 + l^2) + 4 I_wz + m_m f_G^2 - 8 I_w: K, hence M, C and the reduced dynamics."""
    mapping = {s.d: s.d + s.m_m * s.f_G / s.m_c, s.I_w: 2 * s.I_w,
               s.I_c: s.I_c + 4 * s.m_w * (s.a**2 + s.l**2) + 4 * s.I_wz + s.m_m * s.f_G**2 - 8 * s.I_w}
    assert is_zero(lumped_kinetic_energy().xreplace(mapping) - rigid_kinetic_energy())
    for name in ("SMS", "bias", "M", "C"):
        assert is_zero(getattr(DP, name).xreplace(mapping) - getattr(DR, name)), name


def test_the_two_models_coincide_only_without_arm_offset_and_wheel_inertia():
    """K_rigid = K_paper for every motion iff m_m f_G = 0, I_w = 0 and m_w (a^2 + l^2) + I_wz = 0:
    never, for wheels with mass or spin inertia."""
    S_, C_ = sp.symbols("S C")
    dK = sp.expand(_expected_dK().xreplace({sp.sin(s.theta): S_, sp.cos(s.theta): C_}))
    free = sp.symbols("m_m I_w I_wz", real=True)  # unconstrained in sign, to let the solver answer
    dK = dK.xreplace(dict(zip((s.m_m, s.I_w, s.I_wz), free)))
    coeffs = sp.Poly(dK, s.dx_G, s.dy_G, s.dphi_R, s.dphi_L).coeffs()
    sols = sp.solve(coeffs, list(free), dict=True)
    assert len(sols) == 1
    sol = sols[0]
    assert sol[free[0]] == 0 and sol[free[1]] == 0
    assert sp.expand(sol[free[2]] + s.m_w * (s.a**2 + s.L**2 / 4)) == 0  # I_wz = -m_w (a^2 + l^2) < 0: impossible


def test_yaw_inertia_differs_by_more_than_an_order_of_magnitude():
    rb, pp = RigidBodyParams.paper(), a4.Params.paper()
    assert rb.yaw_inertia / pp.I > 10
    # and the generated reduced inertias show it: the difference of SMS entries is 2 c^2 x (yaw inertia)
    F_r, F_p = a4.load("casadi", model="rigid_body"), a4.load("casadi")
    Sr, Sp = np.asarray(F_r.reduced_inertia(np.zeros(4), rb.as_vector())), np.asarray(F_p.reduced_inertia(np.zeros(4), pp.as_vector()))
    c2 = pp.c**2
    # S^T M S = [[A, B], [B, A]] with A - B = 2 c^2 I_yaw + (spin inertia of one side)
    assert (Sr[0, 0] - Sr[0, 1] - 2 * rb.I_w) / (2 * c2) == pytest.approx(rb.yaw_inertia, rel=1e-12)
    assert (Sp[0, 0] - Sp[0, 1] - pp.I_w) / (2 * c2) == pytest.approx(pp.I, rel=1e-12)


def _mechanics_accelerations():
    """The rigid-body model derived independently with sympy.physics.mechanics: frames, bodies,
    the nonholonomic constraints, LagrangesMethod. Returns a numeric function for qddot."""
    from sympy.physics import mechanics as me

    t = me.dynamicsymbols._t
    x, y, pR, pL = me.dynamicsymbols("x y phi_R phi_L")
    q = [x, y, pR, pL]
    qd = [v.diff(t) for v in q]
    th = s.c * (pR - pL)
    N = me.ReferenceFrame("N")
    B = N.orientnew("B", "Axis", [th, N.z])
    O = me.Point("O")
    O.set_vel(N, 0)
    G = O.locatenew("G", x * N.x + y * N.y)
    G.set_vel(N, G.pos_from(O).dt(N))
    bodies = []
    Pc = G.locatenew("Pc", s.d * B.x)
    Pc.v2pt_theory(G, N, B)
    Icm = s.I_c - s.m_c * s.d**2  # the platform about its own mass centre
    bodies.append(me.RigidBody("platform", Pc, B, s.m_c, (me.inertia(B, 0, 0, Icm), Pc)))
    forces = []
    for side, sy, phi, tq in (("R", -1, pR, s.tau_R), ("L", 1, pL, s.tau_L)):
        for end, sx in (("f", 1), ("r", -1)):
            W = B.orientnew(f"W{side}{end}", "Axis", [phi, B.y])
            Pw = G.locatenew(f"P{side}{end}", sx * s.a * B.x + sy * s.l * B.y)
            Pw.v2pt_theory(G, N, B)
            bodies.append(me.RigidBody(f"w{side}{end}", Pw, W, s.m_w, (me.inertia(B, s.I_wz, s.I_w, s.I_wz), Pw)))
        # the motor torque drives the wheel axle (split over the two wheels of the side) against the platform
        for end in ("f", "r"):
            forces.append((next(b.frame for b in bodies if b.name == f"w{side}{end}"), tq / 2 * B.y))
        forces.append((B, -tq * B.y))
    F = G.locatenew("F", s.f_G * B.x)
    F.v2pt_theory(G, N, B)
    bodies.append(me.Particle("arm", F, s.m_m))
    Lag = me.Lagrangian(N, *bodies)
    cons = [-sp.sin(th) * qd[0] + sp.cos(th) * qd[1],
            -sp.cos(th) * qd[0] - sp.sin(th) * qd[1] + s.r / 2 * (qd[2] + qd[3])]
    lm = me.LagrangesMethod(Lag, q, forcelist=forces, frame=N, nonhol_coneqs=cons)
    lm.form_lagranges_equations()
    # [M_full] [qdot; qddot; lambda] = forcing_full, solved numerically (a symbolic inverse is slow)
    sym_q = [sp.Symbol(f"q{i}") for i in range(4)]
    sym_qd = [sp.Symbol(f"qd{i}") for i in range(4)]
    sub = {**{qd[i]: sym_qd[i] for i in range(4)}, **{q[i]: sym_q[i] for i in range(4)}}
    args = [sym_q, sym_qd, [s.tau_R, s.tau_L], list(s.PARAMS_RIGID)]
    Mf = sp.lambdify(args, lm.mass_matrix_full.xreplace(sub), modules="numpy")
    ff = sp.lambdify(args, lm.forcing_full.xreplace(sub), modules="numpy")

    def qddot(qv, qdv, tau, p):
        sol = np.linalg.solve(np.asarray(Mf(qv, qdv, tau, p), float), np.asarray(ff(qv, qdv, tau, p), float).reshape(-1))
        return sol[4:8]
    return qddot


@pytest.mark.slow
def test_independent_derivation_with_sympy_mechanics():
    qdd_mech = _mechanics_accelerations()
    F = a4.load("casadi", model="rigid_body")
    rng = np.random.default_rng(9)
    base = RigidBodyParams.paper().as_vector()
    for _ in range(25):
        factors = rng.uniform(0.7, 1.3, base.size)
        factors[3] = rng.uniform(0.5, 1.0)  # d: keep I_c >= m_c d^2
        p = RigidBodyParams.from_vector(base * factors).as_vector()
        q = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-5, 5, 2)])
        delta = rng.uniform(-5, 5, 2)
        tau = rng.uniform(-0.2, 0.2, 2)
        x = np.concatenate([q, delta])
        xdot = np.asarray(F.forward_dynamics(x, tau, p)).reshape(-1)
        S = np.asarray(F.null_space(q, p))
        qdot = S @ delta
        # qddot = S ddelta + Sdot delta, Sdot by a central difference along the motion
        h = 1e-7
        Sdot = (np.asarray(F.null_space(q + h * qdot, p)) - np.asarray(F.null_space(q - h * qdot, p))) / (2 * h)
        ours = S @ xdot[4:] + Sdot @ delta
        theirs = np.asarray(qdd_mech(q, qdot, tau, p), dtype=float).reshape(-1)
        assert np.allclose(ours, theirs, rtol=1e-6, atol=1e-8), (ours, theirs)


def test_runtime_loads_the_rigid_body_model_under_the_contract_names():
    for backend in ("casadi", "c"):
        F = a4.load(backend, model="rigid_body")
        assert F.model == "rigid_body"
        f = F["mass_matrix"]
        assert [f.name_in(i) for i in range(f.n_in())] == ["q", "p"] and f.size1_in(1) == 11
        assert "closed_loop_ctrl_paper" in F


def test_paper_controller_on_the_rigid_plant():
    matched = a4.simulate("test2-rigid-matched")
    mismatch = a4.simulate("test2-rigid")
    lumped = a4.simulate("test2")
    # a controller on the right model linearises exactly: the same error as the lumped loop ...
    assert np.abs(matched.e - lumped.e).max() < 1e-9
    # ... but needs other torques for the same motion
    assert np.abs(matched.tau).max() > 1.1 * np.abs(lumped.tau).max()
    # the paper's lumped controller on the real (rigid-body) plant tracks far worse
    assert mismatch.error_norm[-5000:].max() > 1e3 * matched.error_norm[-5000:].max()
    assert mismatch.error_norm.max() > 3 * lumped.error_norm.max()


def test_rigid_params_validation():
    with pytest.raises(a4.InputError, match="a = -0.1: must be > 0"):
        RigidBodyParams.paper().replace(a=-0.1)
    with pytest.raises(a4.InputError, match="parallel-axis theorem"):
        RigidBodyParams.paper().replace(I_c=1e-5)
    with pytest.raises(a4.InputError, match="expected a RigidBodyParams"):
        a4.simulate("test2-rigid", params=a4.Params.paper(), duration=1.0)
