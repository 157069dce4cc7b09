"""The paper's lumped kinetic energy, eq. (39)."""

from __future__ import annotations

import sympy as sp

from ...core.symbols import I, I_w, c, d, dphi_L, dphi_R, dx_G, dy_G, m, m_c, theta


def lumped_kinetic_energy() -> sp.Expr:
    """K of eq. (39), with the cross-term offset d that the printed equation omits.

    K = 1/2 m (dx_G^2 + dy_G^2) + m_c d c (dphi_R - dphi_L)(dy_G cos(theta) - dx_G sin(theta))
        + 1/2 I_w (dphi_R^2 + dphi_L^2) + 1/2 I c^2 (dphi_R - dphi_L)^2
    """
    dth = c * (dphi_R - dphi_L)
    return (
        sp.Rational(1, 2) * m * (dx_G**2 + dy_G**2)
        + m_c * d * dth * (dy_G * sp.cos(theta) - dx_G * sp.sin(theta))
        + sp.Rational(1, 2) * I_w * (dphi_R**2 + dphi_L**2)
        + sp.Rational(1, 2) * I * dth**2
    )
