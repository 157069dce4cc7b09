"""Exact claims of the gain analysis: the L1 bound of the perturbation's effect, the sinusoidal peak
below it, and the k_i gamma = 0 case labelled as what it is."""

from __future__ import annotations

import numpy as np
import pytest

from a4wd1_codegen.cli import main
from a4wd1_codegen.gains import analyse


def _impulse_closed_form(k_d, k_p, k_i_gamma, t):
    """g(t) = sum over the (distinct) poles p of s/den'(s) at p, times e^{p t}: partial fractions."""
    den = np.array([1.0, k_d, k_p, k_i_gamma])
    poles = np.roots(den)
    dden = np.polyder(den)
    return np.real(sum(p / np.polyval(dden, p) * np.exp(p * t) for p in poles))


@pytest.mark.parametrize("gains", [(2, 5, 3, 2), (6, 3, 2, 3), (10.1, 4.16, 2.17, 3.87)])
def test_l1_norm_against_partial_fractions(gains):
    kp, kd, ki, gam = gains
    a = analyse(kp, kd, ki, gam)
    t = np.linspace(0.0, 40.0 / a.decay_rate, 2_000_001)
    g = _impulse_closed_form(kd, kp, ki * gam, t)
    assert a.l1_norm == pytest.approx(np.trapezoid(np.abs(g), t), rel=1e-5)
    assert a.peak_gain < a.l1_norm  # the sinusoid cannot reach the bound


def test_the_l1_bound_is_reached_by_a_bang_bang_perturbation():
    """eta = 3 sign(g(T - t)) drives the linearised error of Test 4's gains to 3 ||g||_1 at T."""
    kp, kd, ki, gam = 2, 5, 3, 2
    a = analyse(kp, kd, ki, gam)
    T = 40.0 / a.decay_rate
    t = np.linspace(0.0, T, 400_001)
    g = _impulse_closed_form(kd, kp, ki * gam, t)
    eta = 3.0 * np.sign(g[::-1])  # e(T) = integral of g(T - s) eta(s) ds
    e_T = np.trapezoid(g[::-1] * eta, t)
    sine, l1 = a.worst_case_error(3.0)
    assert e_T == pytest.approx(l1, rel=1e-3)
    assert sine == pytest.approx(3.0 * 1.2806, rel=1e-3) and l1 == pytest.approx(4.891, rel=1e-3)


def test_integrator_pole_is_labelled_exactly():
    a = analyse(6, 3, 0, 3)
    assert not a.stable and a.integrator_pole
    assert a.verdict().startswith("e converges")
    assert a.settling_time_2pct == pytest.approx(4.0 / 1.5)
    assert np.isfinite(a.l1_norm) and np.isfinite(a.peak_gain)
    assert analyse(1, 1, 1, 1).verdict().startswith("marginally stable")  # Test 1 stays what it was
    assert analyse(1, -1, 1, 1).verdict() == "unstable"


def test_gains_command_prints_the_bounds(capsys):
    assert main(["gains", "--kp", "2", "--kd", "5", "--ki", "3", "--gamma", "2", "--eta", "3"]) == 0
    out = capsys.readouterr().out
    assert "peak gain 1.281 s^2 at 1.113 rad/s" in out
    assert "L1 norm 1.63 s^2" in out
    assert "steady sinusoid 3.842 m at worst, any signal 4.891 m at most" in out
    assert "2 % settling of the linearised error 50.91 s" in out
