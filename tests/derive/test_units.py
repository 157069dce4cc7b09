"""Dimensional analysis (derive/units.py): every derived quantity of every model is consistent, the
paper's dimension errata are flagged with their term, and a model with an inconsistent term does
not generate."""

from __future__ import annotations

from dataclasses import replace

import pytest
import sympy as sp

from derive import units as u
from derive.core import symbols as s
from derive.core.constrained import Derivation
from derive.models import MODELS, derive
from derive.models.paper import MODEL as PAPER


@pytest.mark.parametrize("model", list(MODELS))
def test_every_derived_quantity_is_consistent(model):
    checks = u.check_model(model)
    assert len(checks) > 40
    bad = [c for c in checks if not c.ok]
    assert not bad, bad[:3]
    names = {c.name.split(": ")[1] for c in checks}
    assert {"K", "M", "C"} <= names
    if isinstance(derive(model), Derivation):
        assert {"A", "S", "S^T M S", "Phi", "Phi_dot", "torque law", "lambda"} <= names
    else:
        assert {"friction forces", "Q friction", "normal loads", "slip", "friction power"} <= names


def test_printed_dimension_errata_are_flagged_with_their_term():
    checks = u.check_printed()
    flagged = {c.name.removeprefix("printed "): c for c in checks if not c.ok}
    for number in u.dimension_errata():
        assert number in flagged, number
    assert "[kg m s^-2]" in flagged["(39)"].problem and "expected [kg m^2 s^-2]" in flagged["(39)"].problem
    assert "has [1], expected [m]" in flagged["(11)"].problem  # the missing wheel radius
    assert "has [s^-1], expected [m s^-1]" in flagged["(35), (37)"].problem  # a rate where a speed belongs
    # and nothing the paper prints correctly is flagged
    from derive.models.paper.printed import equations

    agrees = {e.number for e in equations(derive("paper")) if not e.is_erratum}
    assert not agrees & set(flagged)


def test_the_algebra():
    with pytest.raises(u.DimensionError, match="the argument of sin"):
        u.dim(sp.sin(s.x_G))
    with pytest.raises(u.DimensionError, match="different dimensions"):
        u.dim(s.x_G + s.dx_G)
    with pytest.raises(u.DimensionError, match="atan2"):
        u.dim(sp.atan2(s.y_G, s.dx_G))
    assert u.dim(sp.sqrt(s.dx_G**2 + s.v_s**2)) == u.SPEED
    assert u.dim(s.m_c * s.g0) == u.FORCE
    assert u.dim(sp.atan2(s.y_G, s.x_G) * s.r) == u.LENGTH
    with pytest.raises(KeyError, match="no dimension declared"):
        u.dim(sp.Symbol("mystery"))


def test_the_unweighted_pseudo_inverse_of_lambda_is_flagged():
    """What the units pass found in our own derivation: (A A^T)^-1 adds 1 to r^2; the weighted one does not."""
    A = derive("paper").A
    plain = u.check_matrix("A A^T", A * A.T)
    weighted = u.check_matrix("A W A^T", A * sp.diag(1, 1, 1 / s.r**2, 1 / s.r**2) * A.T)
    assert any(not c.ok for c in plain)
    assert all(c.ok for c in weighted)


def test_a_model_with_an_inconsistent_term_does_not_generate(tmp_path):
    """K plus a momentum (kg m/s): the units pass names the term, and make derive stops before writing code."""
    from derive.generate import write_all

    broken = replace(PAPER, name="broken", kinetic_energy=lambda: PAPER.kinetic_energy() + s.m_c * s.dx_G)
    with pytest.raises(u.InconsistentModel, match=r"broken: K .*term dx_G\*m_c has \[kg m s\^-1\], expected \[kg m\^2 s\^-2\]"):
        u.assert_consistent(broken)
    with pytest.raises(u.InconsistentModel):
        write_all(tmp_path / "generated", models={"broken": broken})
    assert not (tmp_path / "generated" / "casadi").exists()


def test_check_units_command_passes_and_lists_every_equation(capsys):
    assert u.main() == 0
    out = capsys.readouterr().out
    assert "printed (39)" in out and "skid_steer: friction forces" in out
    assert "0 inconsistent" in out
