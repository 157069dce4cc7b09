"""Rigid bodies on the platform and their kinetic energy, from each body's world position."""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .symbols import c, dphi_L, dphi_R, dx_G, dy_G, theta, x_G, y_G


@dataclass(frozen=True)
class Body:
    """A rigid body of the robot, in the body frame (x ahead, y to the left, origin G).

    ``offset`` is its mass centre; ``yaw_inertia`` its inertia about the vertical axis through
    that centre; ``spin_inertia`` and ``spin_rate`` its rotation about its own lateral axle
    (wheels). Vertical and axle axes are principal axes, so no cross terms arise.
    """

    name: str
    mass: sp.Expr
    offset: tuple[sp.Expr, sp.Expr]
    yaw_inertia: sp.Expr
    spin_inertia: sp.Expr = sp.S.Zero
    spin_rate: sp.Expr = sp.S.Zero


def kinetic_energy_of(bodies: tuple[Body, ...], dth: sp.Expr | None = None) -> sp.Expr:
    """Sum of 1/2 m |v|^2 + 1/2 I_yaw dtheta^2 + 1/2 I_spin spin^2 over the bodies, with every
    velocity obtained by differentiating the body's world position (no lumped constants).

    ``dth`` is the yaw rate: ``c (dphi_R - dphi_L)`` on the paper's constraints (default), the
    independent rate ``dtheta`` without them."""
    dth = c * (dphi_R - dphi_L) if dth is None else dth
    K = sp.S.Zero
    for b in bodies:
        bx, by = b.offset
        px = x_G + bx * sp.cos(theta) - by * sp.sin(theta)
        py = y_G + bx * sp.sin(theta) + by * sp.cos(theta)
        vx = sp.diff(px, x_G) * dx_G + sp.diff(px, theta) * dth
        vy = sp.diff(py, y_G) * dy_G + sp.diff(py, theta) * dth
        K += (b.mass * (vx**2 + vy**2) + b.yaw_inertia * dth**2 + b.spin_inertia * b.spin_rate**2) / 2
    return sp.expand(K)


__all__ = ["Body", "kinetic_energy_of"]
