"""The paper's kinematics and constraints, eqs. (5)-(38). Each function is one quantity of the paper.

:data:`CONSTRAINTS` is what a model on these constraints declares (``Model.constraints``): the
reduced constraint matrix, its null space, and the kinematic functions they add to the model's.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import sympy as sp

from ...codegen.spec import compact
from ...core.simplify import canon_matrix
from ...core.sym2casadi import Converter
from ...core.symbols import (
    L,
    d,
    delta,
    f_G,
    l,
    phi_L,
    phi_R,
    q,
    q5_G,
    q5_P,
    r,
    theta,
    theta_of_q,
    x_G,
    x_P,
    y_G,
    y_P,
)


def wheel_speeds(dphi: sp.Matrix = delta) -> sp.Matrix:
    """[V_R, V_L] = r [dphi_R, dphi_L], eqs. (5), (7), (8)."""
    return r * dphi


def wheel_kinematics() -> sp.Matrix:
    """The 2x2 map [dphi_R, dphi_L] -> [V_G, omega], eq. (11) (V_G of (6), omega of (9))."""
    V_R, V_L = wheel_speeds()
    V_G = (V_R + V_L) / 2  # (6)
    omega = (V_R - V_L) / L  # (9)
    return sp.Matrix([V_G, omega]).jacobian(delta)


def unicycle_map() -> sp.Matrix:
    """The 3x2 map [V_G, omega] -> [dx_G, dy_G, dtheta], eq. (10) (from (2), (3))."""
    return sp.Matrix([[sp.cos(theta), 0], [sp.sin(theta), 0], [0, 1]])


def body_kinematics() -> sp.Matrix:
    """The 3x2 map delta -> [dx_G, dy_G, dtheta], eq. (12) = (10) * (11)."""
    return unicycle_map() * wheel_kinematics()


def output_point(q_: sp.Matrix | None = None) -> sp.Matrix:
    """y = h(q) = [x_F, y_F], the front point f_G ahead of G, eq. (51)."""
    return sp.Matrix([x_G + f_G * sp.cos(theta), y_G + f_G * sp.sin(theta)])


def front_point_kinematics() -> sp.Matrix:
    """The 3x2 map delta -> [dx_F, dy_F, dtheta], eq. (13), by differentiating (51) along (12)."""
    G = body_kinematics()
    F = output_point()
    # d/dt F = dF/dx_G dx_G + dF/dy_G dy_G + dF/dtheta dtheta
    rows = [
        F[i].diff(x_G) * G[0, :] + F[i].diff(y_G) * G[1, :] + F[i].diff(theta) * G[2, :]
        for i in range(2)
    ]
    return canon_matrix(sp.Matrix.vstack(*rows, G[2, :]))


# --- constraints --------------------------------------------------------------------------------
def lateral_direction() -> sp.Matrix:
    """Unit vector normal to the heading, [-sin theta, cos theta]."""
    return sp.Matrix([-sp.sin(theta), sp.cos(theta)])


def constraint_matrix_5() -> sp.Matrix:
    """A(q5) of eq. (27) for q5 = [x_G, y_G, theta, phi_R, phi_L] (eq. 25), A q5dot = 0.

    Row 1: G has no lateral velocity, eq. (14). Rows 2, 3: the right and left wheels roll
    without slip, eqs. (22), (23) (their contact points move at v +/- l dtheta along the heading).
    """
    s, co = sp.sin(theta), sp.cos(theta)
    return sp.Matrix(
        [
            [-s, co, 0, 0, 0],
            [-co, -s, -l, r, 0],
            [-co, -s, l, 0, r],
        ]
    )


def G_from_P() -> sp.Matrix:
    """q5 at G as a function of q5 at P: x_G = x_P + d cos(theta), y_G = y_P + d sin(theta), eqs. (15)-(16)."""
    return sp.Matrix([x_P + d * sp.cos(theta), y_P + d * sp.sin(theta), theta, phi_R, phi_L])


def constraint_matrix_5_P() -> sp.Matrix:
    """A(q5) of eq. (27) in the coordinates at P, eq. (24): A_G * d q5_G / d q5_P."""
    A_G = constraint_matrix_5().xreplace({x_G: x_P, y_G: y_P})
    T = G_from_P().jacobian(q5_P)
    return canon_matrix(A_G * T)


def holonomic_elimination() -> sp.Matrix:
    """d q5 / d q for q5 = [x_G, y_G, c (phi_R - phi_L), phi_R, phi_L], eq. (33)."""
    return sp.Matrix([x_G, y_G, theta_of_q, phi_R, phi_L]).jacobian(q)


def eliminated_constraints() -> sp.Matrix:
    """The three constraints of (27) on q of (34): A5 * d q5/d q (3x4, rank 2)."""
    return canon_matrix(constraint_matrix_5() * holonomic_elimination())


def constraint_matrix() -> sp.Matrix:
    """The reduced A(q) of eq. (38), 2x4: the lateral row and the rolling row.

    After theta = c (phi_R - phi_L) the two rolling rows of (27) coincide (their difference is
    the holonomic constraint (32)); one of them is kept.
    """
    A3 = eliminated_constraints()
    if canon_matrix(A3[1, :] - A3[2, :]) != sp.zeros(1, 4):
        raise AssertionError("the rolling rows do not coincide after the holonomic elimination")
    return sp.Matrix.vstack(A3[0, :], A3[1, :])


def null_space() -> sp.Matrix:
    """S(q) of eq. (45): qdot = S delta, read off the kinematics (12). Checked to span null(A)."""
    G = body_kinematics()
    return sp.Matrix.vstack(G[0, :], G[1, :], sp.eye(2))


def pfaffian_forms() -> dict[str, sp.Matrix]:
    """The constraint 1-forms of (21) and (22)-(23) on (x_P, y_P, theta, phi_R, phi_L), for the
    integrability (holonomic / nonholonomic) test."""
    A = constraint_matrix_5_P()
    return {"(21)": A[0, :], "(22)-(23)": A[1, :] - A[2, :]}


@cache
def _compact_A5() -> sp.Matrix:
    return compact(constraint_matrix_5(), sp.factor)


class PaperConstraints:
    """The paper's no-slip constraints (rolling without lateral slip, eqs. 14-38) on
    ``q = [x_G, y_G, phi_R, phi_L]`` with ``theta = c (phi_R - phi_L)``."""

    name = "paper"

    @staticmethod
    def matrix() -> sp.Matrix:
        return constraint_matrix()

    @staticmethod
    def null_space() -> sp.Matrix:
        return null_space()

    @staticmethod
    def functions(ctx) -> None:
        """The kinematics (11)-(13) and the constraints (27) on q5, after the plant's functions."""
        add, B, q, p, dl = ctx.add, ctx.B, ctx.q, ctx.p, ctx.delta
        cvd = B.conv(q, p, delta=dl)
        add("wheel_kinematics", [("delta", dl), ("p", p)],
            [("V", cvd(wheel_kinematics() * delta), "m/s, rad/s")],
            "(11)", "[V_G, omega] from the wheel rates (corrected eq. 11)")
        add("body_kinematics", [("q", q), ("delta", dl), ("p", p)],
            [("G_dot", cvd(body_kinematics() * delta), "m/s, m/s, rad/s")],
            "(12)", "[dx_G, dy_G, dtheta] from the wheel rates")
        add("front_point_kinematics", [("q", q), ("delta", dl), ("p", p)],
            [("F_dot", cvd(front_point_kinematics() * delta), "m/s, m/s, rad/s")],
            "(13)", "[dx_F, dy_F, dtheta] from the wheel rates")
        q5 = ca.SX.sym("q5", 5)
        c5 = Converter({**{sym: p[i] for i, sym in enumerate(ctx.model.params)},
                        **{sym: q5[i] for i, sym in enumerate(q5_G)}})
        add("constraint_matrix_5", [("q5", q5), ("p", p)], [("A5", c5(_compact_A5()), "3x5")],
            "(27)", "the three constraints (14), (22), (23) on q5 at G, A5 q5dot = 0")


CONSTRAINTS = PaperConstraints()

__all__ = [
    "CONSTRAINTS",
    "wheel_speeds",
    "wheel_kinematics",
    "unicycle_map",
    "body_kinematics",
    "output_point",
    "front_point_kinematics",
    "constraint_matrix_5",
    "constraint_matrix_5_P",
    "holonomic_elimination",
    "eliminated_constraints",
    "constraint_matrix",
    "null_space",
    "pfaffian_forms",
]
