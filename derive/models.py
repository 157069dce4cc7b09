"""Models of the robot: each gives the kinetic energy and its parameters; the pipeline does the rest.

A new model of the same robot (or a new robot on the same constraints) is a new
:class:`Model` here, not a new pipeline.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import sympy as sp

from .symbols import I, I_w, PARAMS, c, d, dphi_L, dphi_R, dx_G, dy_G, m, m_c, theta


@dataclass(frozen=True)
class Model:
    """A model of the robot for the derivation pipeline.

    Attributes
    ----------
    name : str
        Model name; the default model is generated at the top of ``generated/``, any other
        under ``generated/<kind>/<name>/``.
    params : tuple of sympy.Symbol
        The parameter vector ``p`` in order (the first nine are the contract's).
    kinetic_energy : callable
        ``() -> sympy.Expr``: K in the symbols of :mod:`derive.symbols`.
    equation : str
        The paper equation the kinetic energy stands for.
    description : str
        One line for the docs.
    """

    name: str
    params: tuple[sp.Symbol, ...]
    kinetic_energy: Callable[[], sp.Expr]
    equation: str
    description: str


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


PAPER = Model(
    name="paper",
    params=PARAMS,
    kinetic_energy=lumped_kinetic_energy,
    equation="(39)",
    description="the paper's lumped kinetic energy (39), with the cross-term offset d",
)

MODELS: dict[str, Model] = {PAPER.name: PAPER}
DEFAULT_MODEL = PAPER.name
