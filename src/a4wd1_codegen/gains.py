"""NPID gains of eq. (62) and their linearised analysis.

Under the torque law the error obeys ``e'' = v - y_d'' + eta`` (61), (63). With the NPID (62),
``v = y_d'' - k_p e - k_d e' - k_i z`` and ``z' = atan(gamma e)``, each axis obeys
``e'' = -k_p e - k_d e' - k_i z + eta``; differentiated once,

    e''' + k_d e'' + k_p e' + k_i atan(gamma e) = eta',

and linearised about ``e = 0`` (``atan(gamma e) ~ gamma e``) its characteristic polynomial is

    s^3 + k_d s^2 + k_p s + k_i gamma.

Routh-Hurwitz: stable iff ``k_d > 0``, ``k_i gamma > 0`` and ``k_d k_p > k_i gamma``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .checks import real_number, real_vector
from .errors import InputError

#: the largest gain magnitude accepted: far beyond any useful NPID, short of overflowing its analysis
MAX_GAIN = 1e6


def _pair(name: str, value: Any) -> tuple[float, float]:
    """One gain per axis: a real number for both, or one per axis (through the checked doors)."""
    if np.ndim(value) == 0 and not isinstance(value, (list, tuple)):
        x = real_number(value, name, what="gain", magnitude=None)
        arr = np.array([x, x])
    else:
        arr = real_vector(value, f"gain {name}", 2) if np.size(value) != 1 else \
            np.repeat(real_number(np.asarray(value).reshape(-1)[0], name, what="gain", magnitude=None), 2)
    if np.any(np.abs(arr) > MAX_GAIN):
        raise InputError(f"gain {name} = {arr.tolist()}: beyond |gain| <= {MAX_GAIN:g}")
    return float(arr[0]), float(arr[1])


@dataclass(frozen=True)
class Gains:
    """Per-axis NPID gains of eq. (62): ``k_p`` [1/s^2], ``k_d`` [1/s], ``k_i`` [m/(rad s^3)], ``gamma`` [1/m].

    A scalar applies to both axes.
    """

    k_p: Any = 1.0
    k_d: Any = 1.0
    k_i: Any = 1.0
    gamma: Any = 1.0

    def __post_init__(self) -> None:
        for name in ("k_p", "k_d", "k_i", "gamma"):
            object.__setattr__(self, name, _pair(name, getattr(self, name)))

    def as_vector(self) -> np.ndarray:
        """``[k_p1, k_p2, k_d1, k_d2, k_i1, k_i2, gamma1, gamma2]``, the generated functions' layout."""
        return np.array([*self.k_p, *self.k_d, *self.k_i, *self.gamma], dtype=float)

    def axis(self, i: int) -> GainAnalysis:
        return analyse(self.k_p[i], self.k_d[i], self.k_i[i], self.gamma[i])

    def describe(self) -> str:
        def fmt(pair: tuple[float, float]) -> str:
            return f"{pair[0]:g}" if pair[0] == pair[1] else f"({pair[0]:g}, {pair[1]:g})"

        return f"k_p={fmt(self.k_p)}, k_i={fmt(self.k_i)}, k_d={fmt(self.k_d)}, gamma={fmt(self.gamma)}"


@dataclass(frozen=True)
class GainAnalysis:
    """Linearised closed-loop error dynamics of one axis."""

    coefficients: tuple[float, float, float, float]  # s^3 + a2 s^2 + a1 s + a0
    poles: tuple[complex, ...]
    routh_first_column: tuple[float, float, float, float]
    stable: bool  # asymptotically stable (all poles in the open left half-plane)
    marginal: bool  # on the Routh boundary k_d k_p = k_i gamma (poles on the imaginary axis)
    decay_rate: float  # -max Re(pole) [1/s]
    settling_time_2pct: float  # 4 / decay_rate [s] (inf if not stable)
    peak_gain: float  # sup_w |E(jw) / eta(jw)| [s^2]: the steady error amplitude per unit sinusoid, worst frequency
    peak_frequency: float  # the w [rad/s] where it is reached
    l1_norm: float = math.nan  # ||g||_1 [s^2], g the impulse response eta -> e: sup |e| per unit sup |eta|, any signal
    integrator_pole: bool = False  # k_i gamma = 0: the pole at 0 is the integral state's; e itself converges

    def verdict(self) -> str:
        if self.stable:
            return "stable"
        if self.integrator_pole:
            return ("e converges (k_i gamma = 0: the pole at s = 0 belongs to the integral state, which holds "
                    "its value; the error's own poles are stable)")
        if self.marginal:
            return "marginally stable (poles on the imaginary axis)"
        return "unstable"

    def worst_case_error(self, eta_bound: float) -> tuple[float, float]:
        """(steady amplitude under the worst sinusoid of amplitude eta_bound, bound over every signal
        with |eta| <= eta_bound): eta_bound * peak_gain <= eta_bound * ||g||_1 [m], linearized."""
        return eta_bound * self.peak_gain, eta_bound * self.l1_norm


def analyse(k_p: float, k_d: float, k_i: float, gamma: float, tol: float = 1e-12) -> GainAnalysis:
    """Poles and Routh-Hurwitz verdict of ``s^3 + k_d s^2 + k_p s + k_i gamma``."""
    checked = {}
    for name, val in (("k_p", k_p), ("k_d", k_d), ("k_i", k_i), ("gamma", gamma)):
        checked[name] = real_number(val, name, what="gain", magnitude=None)
        if abs(checked[name]) > MAX_GAIN:
            raise InputError(f"gain {name} = {checked[name]:g}: beyond |gain| <= {MAX_GAIN:g}, where the analysis overflows")
    a2, a1, a0 = checked["k_d"], checked["k_p"], checked["k_i"] * checked["gamma"]
    poles = tuple(sorted(np.roots([1.0, a2, a1, a0]).astype(complex), key=lambda z: (z.real, z.imag)))
    # Routh array first column: 1, a2, (a2 a1 - a0)/a2, a0
    b1 = (a2 * a1 - a0) / a2 if a2 != 0 else -math.inf
    col = (1.0, a2, b1, a0)
    stable = a2 > 0 and a0 > 0 and a2 * a1 - a0 > tol * max(1.0, abs(a0))
    marginal = a2 > 0 and a0 > 0 and abs(a2 * a1 - a0) <= tol * max(1.0, abs(a0))
    decay = -max(z.real for z in poles)
    if marginal:
        decay = 0.0
    settle = 4.0 / decay if stable and decay > 0 else math.inf
    integrator = a0 == 0.0 and a2 > 0 and a1 > 0  # s (s^2 + k_d s + k_p): e's own poles are stable
    if integrator:
        decay = -max(z.real for z in poles if abs(z) > 0)
        settle = 4.0 / decay
    peak, w_peak = eta_to_error_peak(a2, a1, a0) if stable or integrator else (math.inf, math.nan)
    l1 = eta_to_error_l1(a2, a1, a0, decay) if stable or integrator else math.inf
    return GainAnalysis((1.0, a2, a1, a0), poles, col, stable, marginal, decay, settle, peak, w_peak, l1, integrator)


def eta_to_error_l1(k_d: float, k_p: float, k_i_gamma: float, decay: float) -> float:
    """``||g||_1``: the integral of |g(t)|, g the impulse response of ``s / (s^3 + k_d s^2 + k_p s + k_i gamma)``.

    For every perturbation with ``|eta(t)| <= b``, ``|e(t)| <= b ||g||_1`` (the linearized error,
    from rest), and the bound is reached by ``eta = b sign(g(T - t))``; a sinusoid can only reach
    ``b sup_w |G(jw)| <= b ||g||_1``. The companion-form state ``x' = A x, x(0) = B`` is stepped
    exactly by ``exp(A h)`` (scaling and squaring of its Taylor series) over 40 decay times, and
    |g| integrated by Simpson's rule on 40 000 intervals.
    """
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-k_i_gamma, -k_p, -k_d]])
    C = np.array([0.0, 1.0, 0.0])  # numerator s: g = d/dt of the impulse response of 1/den
    T = 40.0 / decay
    n = 40_000
    h = T / n
    # exp(A h) by scaling and squaring a 12-term Taylor series
    k = max(0, int(math.ceil(math.log2(max(np.abs(A).sum(axis=1).max() * h, 1e-12)))) + 1)
    M = A * (h / 2**k)
    E, term = np.eye(3), np.eye(3)
    for j in range(1, 13):
        term = term @ M / j
        E = E + term
    for _ in range(k):
        E = E @ E
    x = np.array([0.0, 0.0, 1.0])
    g = np.empty(n + 1)
    for i in range(n + 1):
        g[i] = C @ x
        x = E @ x
    w = np.ones(n + 1)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    return float(np.abs(g) @ w * h / 3.0)


def eta_to_error_gain(w: np.ndarray, k_d: float, k_p: float, k_i_gamma: float) -> np.ndarray:
    """``|G(jw)|`` of the linearised ``G(s) = E(s)/eta(s) = s / (s^3 + k_d s^2 + k_p s + k_i gamma)``."""
    s = 1j * np.asarray(w, dtype=float)
    return np.abs(s / (s**3 + k_d * s**2 + k_p * s + k_i_gamma))


def eta_to_error_peak(k_d: float, k_p: float, k_i_gamma: float) -> tuple[float, float]:
    """H-infinity norm of G (a stable G): a log grid over 1e-4..1e4 rad/s, then golden-section refinement."""
    w = np.logspace(-4, 4, 8001)
    g = eta_to_error_gain(w, k_d, k_p, k_i_gamma)
    i = int(np.argmax(g))
    lo, hi = math.log(w[max(i - 1, 0)]), math.log(w[min(i + 1, w.size - 1)])
    phi = (math.sqrt(5) - 1) / 2
    for _ in range(80):
        m1, m2 = hi - phi * (hi - lo), lo + phi * (hi - lo)
        if eta_to_error_gain(np.exp([m1]), k_d, k_p, k_i_gamma)[0] < eta_to_error_gain(np.exp([m2]), k_d, k_p, k_i_gamma)[0]:
            lo = m1
        else:
            hi = m2
    w_peak = math.exp((lo + hi) / 2)
    return float(eta_to_error_gain(np.array([w_peak]), k_d, k_p, k_i_gamma)[0]), w_peak
