"""The A4WD1 as rigid bodies: platform, four wheels and the arm as a point mass at F."""

from __future__ import annotations

import sympy as sp

from ...core.bodies import Body, kinetic_energy_of
from ...core.symbols import I_c, I_w, I_wz, a, d, dphi_L, dphi_R, f_G, l, m_c, m_m, m_w


def rigid_bodies() -> tuple[Body, ...]:
    """The A4WD1 with its arm: platform (mass centre d ahead of G, yaw inertia I_c about G, so
    I_c - m_c d^2 about its own centre), four wheels at (+-a, +-l) spinning at dphi_R (right,
    y = -l) and dphi_L (left, y = +l), and the arm as a point mass at F."""
    wheels = tuple(
        Body(f"wheel_{side}{end}", m_w, (sx * a, sy * l), I_wz, I_w, rate)
        for side, sy, rate in (("R", -1, dphi_R), ("L", 1, dphi_L))
        for end, sx in (("front", 1), ("rear", -1))
    )
    return (Body("platform", m_c, (d, sp.S.Zero), I_c - m_c * d**2), *wheels, Body("arm", m_m, (f_G, sp.S.Zero), sp.S.Zero))


def rigid_kinetic_energy() -> sp.Expr:
    """K of the rigid-body model, assembled from :func:`rigid_bodies`."""
    return kinetic_energy_of(rigid_bodies())
