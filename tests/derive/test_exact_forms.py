"""The fast paths of the derivation give the very expressions of the direct ones (the generated
code is converted from the expressions' structure, so equal values are not enough)."""

from __future__ import annotations

import pytest
import sympy as sp

from derive.core.lagrange import lagrange_terms
from derive.core.simplify import canon_matrix
from derive.models import MODELS


def _direct(K, q_, qd):
    n = len(q_)
    M = canon_matrix(sp.hessian(K, list(qd)))
    C = sp.Matrix([sum(sp.diff(K, qd[i], q_[j]) * qd[j] for j in range(n)) - sp.diff(K, q_[i]) for i in range(n)])
    return M, canon_matrix(C)


def test_lagrange_terms_by_polynomial_arithmetic_are_the_direct_ones():
    model = MODELS["skid_steer"]
    K = model.kinetic_energy()
    M, C = lagrange_terms(K, model.q, model.qdot)
    M0, C0 = _direct(K, model.q, model.qdot)
    assert all(a == b for a, b in zip(M, M0)) and all(a == b for a, b in zip(C, C0))


def test_lagrange_terms_keep_a_factor_with_its_rate():
    """A sum multiplying a rate stays a factor (its denominators count), a single term joins the sum."""
    x, th, dx, dth = sp.symbols("x theta_t dx dth", real=True)
    K = sp.Rational(1, 2) * dx**2 + sp.Rational(1, 3) * sp.cos(th) * dx * dth + sp.Rational(1, 12) * x**2 * dth**2
    q_, qd = sp.Matrix([x, th]), sp.Matrix([dx, dth])
    M, C = lagrange_terms(K, q_, qd)
    M0, C0 = _direct(K, q_, qd)
    assert list(M) == list(M0) and list(C) == list(C0)


@pytest.mark.slow
def test_the_whole_body_energy_by_polynomial_arithmetic_is_the_expanded_one():
    from derive.core.bodies import kinetic_energy_of
    from derive.core.symbols import dtheta, theta, x_G, y_G
    from derive.models.al5a import arm
    from derive.models.mobile_manipulator import energy as e
    from derive.models.rigid_body.energy import rigid_bodies

    K = MODELS["mobile_manipulator"].kinetic_energy()
    qv, qd = (sp.Matrix(v) for v in e.whole_body_coordinates())
    K0 = kinetic_energy_of(rigid_bodies()[:-1], dtheta)
    for mass, c_, R, Ib, om in e.arm_links_on_platform():
        vw = (sp.Matrix([x_G, y_G, 0]) + e._yaw(theta) * c_).jacobian(qv) * qd
        w = om + sp.Matrix([0, 0, 1]) * dtheta
        K0 += (mass * (vw.T * vw)[0] + (w.T * R * Ib * R.T * w)[0]) / 2
    K0 = sp.expand(K0)
    for a in (theta, arm.psi):
        K0 = sp.expand(K0.subs(sp.sin(a) ** 2, 1 - sp.cos(a) ** 2))
    assert K == K0


@pytest.mark.slow
def test_the_arm_jacobian_is_the_simplified_one():
    from derive.models.al5a import arm

    J = arm.geometric_jacobian()
    pos = arm.forward_kinematics()[:3, :]
    pitch = sp.Matrix([sp.sin(arm.psi), -sp.cos(arm.psi), 0])
    J0 = sp.Matrix.vstack(pos.jacobian(sp.Matrix(arm.Q_ARM)),
                          sp.Matrix.hstack(sp.Matrix([0, 0, 1]), pitch, pitch, pitch)).applyfunc(sp.simplify)
    assert list(J) == list(J0)
