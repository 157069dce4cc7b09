"""Desired trajectories y_d(t) and perturbations eta(t) of eq. (63).

Every built-in signal writes its formula once, generically over an array module ``xp``
(``numpy`` for sampling, ``casadi`` for the adaptive integrator), so both paths evaluate the
very same expression. A trajectory returns ``(y_d, dy_d/dt, d2y_d/dt2)``, each of shape (N, 2).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .errors import InputError

Triple = tuple[np.ndarray, np.ndarray, np.ndarray]


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise InputError(f"{name} = {value}: must be a finite number > 0")
    return value


def _finite(name: str, value: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if shape is not None and arr.shape != shape:
        raise InputError(f"{name} has shape {arr.shape}: expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} = {arr.tolist()}: must be finite")
    return arr


class Trajectory:
    """Base class: subclasses implement :meth:`formula` generically over ``xp``."""

    name = "trajectory"
    analytic = True  # can be evaluated on CasADi symbols

    def formula(self, t: Any, xp: Any) -> tuple[list, list, list]:  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, t: np.ndarray) -> Triple:
        tab = self.table(t)
        return tab[:, 0:2], tab[:, 2:4], tab[:, 4:6]

    def table(self, t: np.ndarray) -> np.ndarray:
        """``[y_d, dy_d, ddy_d]`` at the times ``t``, as one (N, 6) array."""
        t = np.asarray(t, dtype=float).reshape(-1)
        out = np.empty((t.size, 6))
        for j, col in enumerate(c for comp in self.formula(t, np) for c in comp):
            out[:, j] = col
        return out

    def symbolic(self, t: ca.MX) -> ca.MX:
        """``[y_d; dy_d; ddy_d]`` (6x1) as a CasADi expression of ``t``."""
        y, yd, ydd = self.formula(t, ca)
        return ca.vertcat(*y, *yd, *ydd)

    def signal(self) -> np.ndarray | None:
        """The trajectory as the generated loops' signal coefficients (:func:`signal_coefficients`),
        or None if it is not of that form (then the loop takes a table)."""
        return None

    def describe(self) -> str:
        return self.name


def signal_coefficients(axes: Sequence[tuple[float, float, float, float, float]]) -> np.ndarray:
    """The coefficient vector of ``rk4_chunk_matched`` / ``rk4_chunk_signals`` (``REFC``, ``ETAC``):
    per axis ``(c, v, A, omega, phi)`` for ``s(t) = c + v t + A cos(omega t + phi)``."""
    out = np.array([float(v) for ax in axes for v in ax])
    if out.shape != (SIGNAL_SIZE,) or not np.all(np.isfinite(out)):
        raise InputError(f"signal coefficients {out.tolist()}: expected {SIGNAL_SIZE} finite numbers")
    return out


#: per axis (c, v, A, omega, phi): the layout of the generated signals chunks' coefficients
SIGNAL_SIZE = 10


@dataclass(frozen=True)
class Ellipse(Trajectory):
    """``y_d = centre + [a cos(w t + phase), b sin(w t + phase)]``, w = 2 pi / period."""

    a: float = 1.0
    b: float = 0.6
    period: float = 20.0
    centre: tuple[float, float] = (0.0, 0.0)
    phase: float = 0.0
    name: str = field(default="ellipse", init=False)

    def __post_init__(self) -> None:
        _positive("ellipse semi-axis a [m]", self.a)
        _positive("ellipse semi-axis b [m]", self.b)
        _positive("ellipse period [s]", self.period)
        _finite("ellipse centre [m]", self.centre, (2,))

    def formula(self, t, xp):
        w = 2 * math.pi / self.period
        ph = w * t + self.phase
        cx, cy = self.centre
        c_, s_ = xp.cos(ph), xp.sin(ph)
        return ([cx + self.a * c_, cy + self.b * s_],
                [-self.a * w * s_, self.b * w * c_],
                [-self.a * w * w * c_, -self.b * w * w * s_])

    def signal(self) -> np.ndarray:
        w = 2 * math.pi / self.period
        return signal_coefficients([(self.centre[0], 0.0, self.a, w, self.phase),
                                    (self.centre[1], 0.0, self.b, w, self.phase - math.pi / 2)])

    def describe(self) -> str:
        return f"ellipse a={self.a} m, b={self.b} m, period {self.period} s"


def Circle(radius: float = 0.8, period: float = 20.0, centre: tuple[float, float] = (0.0, 0.0)) -> Ellipse:
    """A circle: an ellipse with equal semi-axes."""
    return Ellipse(a=radius, b=radius, period=period, centre=centre)


@dataclass(frozen=True)
class FigureEight(Trajectory):
    """Lemniscate of Gerono: ``y_d = [a sin(w t), (b/2) sin(2 w t)]``."""

    a: float = 1.0
    b: float = 0.8
    period: float = 30.0
    name: str = field(default="figure-eight", init=False)

    def __post_init__(self) -> None:
        _positive("figure-eight a [m]", self.a)
        _positive("figure-eight b [m]", self.b)
        _positive("figure-eight period [s]", self.period)

    def formula(self, t, xp):
        w = 2 * math.pi / self.period
        s1, c1 = xp.sin(w * t), xp.cos(w * t)
        s2, c2 = xp.sin(2 * w * t), xp.cos(2 * w * t)
        h = self.b / 2
        return ([self.a * s1, h * s2],
                [self.a * w * c1, 2 * h * w * c2],
                [-self.a * w * w * s1, -4 * h * w * w * s2])

    def signal(self) -> np.ndarray:
        w = 2 * math.pi / self.period
        return signal_coefficients([(0.0, 0.0, self.a, w, -math.pi / 2), (0.0, 0.0, self.b / 2, 2 * w, -math.pi / 2)])

    def describe(self) -> str:
        return f"figure-eight a={self.a} m, b={self.b} m, period {self.period} s"


@dataclass(frozen=True)
class Line(Trajectory):
    """Straight line at constant velocity: ``y_d = start + velocity t``."""

    start: tuple[float, float] = (0.0, 0.0)
    velocity: tuple[float, float] = (0.2, 0.1)
    name: str = field(default="line", init=False)

    def __post_init__(self) -> None:
        _finite("line start [m]", self.start, (2,))
        vel = _finite("line velocity [m/s]", self.velocity, (2,))
        if not np.any(vel):
            raise InputError("line velocity = [0, 0]: must be non-zero (the heading is undefined)")

    def formula(self, t, xp):
        (x0, y0), (vx, vy) = self.start, self.velocity
        zero = 0 * t
        return ([x0 + vx * t, y0 + vy * t], [vx + zero, vy + zero], [zero, zero])

    def signal(self) -> np.ndarray:
        return signal_coefficients([(self.start[i], self.velocity[i], 0.0, 0.0, 0.0) for i in range(2)])

    def describe(self) -> str:
        return f"line from {self.start} m at {self.velocity} m/s"


class FunctionTrajectory(Trajectory):
    """A user trajectory: ``f(t) -> (y_d, dy_d, ddy_d)`` for an array ``t`` of N times, each (N, 2)."""

    analytic = False

    def __init__(self, f: Callable[[np.ndarray], Sequence[Any]], name: str = "user"):
        if not callable(f):
            raise InputError(f"trajectory {f!r} is not callable: expected f(t) -> (y, dy, ddy)")
        self.f = f
        self.name = name

    def table(self, t: np.ndarray) -> np.ndarray:
        return np.concatenate(self(t), axis=1)

    def __call__(self, t: np.ndarray) -> Triple:
        t = np.asarray(t, dtype=float).reshape(-1)
        out = self.f(t)
        if not isinstance(out, (tuple, list)) or len(out) != 3:
            raise InputError(f"trajectory {self.name!r} must return (y_d, dy_d, ddy_d), got {type(out).__name__}")
        arrs = []
        for label, a in zip(("y_d", "dy_d", "ddy_d"), out):
            a = np.asarray(a, dtype=float)
            if a.shape == (2, t.size) and t.size != 2:
                a = a.T
            if a.shape != (t.size, 2):
                raise InputError(f"trajectory {self.name!r}: {label} has shape {a.shape}, expected ({t.size}, 2)")
            if not np.all(np.isfinite(a)):
                raise InputError(f"trajectory {self.name!r}: {label} is not finite")
            arrs.append(a)
        return tuple(arrs)  # type: ignore[return-value]

    def symbolic(self, t: ca.MX) -> ca.MX:
        raise InputError(f"trajectory {self.name!r} is a Python function: method 'cvodes' needs a built-in trajectory; use method 'rk4'")


# --- perturbations eta(t), eq. (63)-(64) ------------------------------------------------------
class Perturbation:
    """eta(t): (N,) times -> (N, 2), bounded by ``bound`` per component, eq. (64)."""

    name = "eta"
    bound = 0.0
    analytic = True

    def formula(self, t, xp):  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        out = np.empty((t.size, 2))
        out[:, 0], out[:, 1] = self.formula(t, np)
        return out

    def symbolic(self, t: ca.MX) -> ca.MX:
        return ca.vertcat(*self.formula(t, ca))

    def signal(self) -> np.ndarray | None:
        """eta as signal coefficients (see :meth:`Trajectory.signal`), or None."""
        return None

    def describe(self) -> str:
        return self.name


@dataclass(frozen=True)
class NoPerturbation(Perturbation):
    name: str = field(default="none", init=False)

    def formula(self, t, xp):
        return (0 * t, 0 * t)

    def signal(self) -> np.ndarray:
        return np.zeros(SIGNAL_SIZE)

    def describe(self) -> str:
        return "no perturbation"


@dataclass(frozen=True)
class ConstantPerturbation(Perturbation):
    value: tuple[float, float] = (1.0, -1.0)
    name: str = field(default="constant", init=False)

    def __post_init__(self) -> None:
        _finite("constant perturbation eta [m/s^2]", self.value, (2,))

    @property
    def bound(self) -> float:  # type: ignore[override]
        return float(np.max(np.abs(self.value)))

    def formula(self, t, xp):
        return (self.value[0] + 0 * t, self.value[1] + 0 * t)

    def signal(self) -> np.ndarray:
        return signal_coefficients([(self.value[i], 0.0, 0.0, 0.0, 0.0) for i in range(2)])

    def describe(self) -> str:
        return f"constant eta = {list(self.value)} m/s^2"


@dataclass(frozen=True)
class SinusoidalPerturbation(Perturbation):
    """``eta_i = amplitude_i sin(2 pi f_i t + phase_i)``."""

    amplitude: tuple[float, float] = (2.9, 2.9)
    frequency: tuple[float, float] = (0.5, 0.3)
    phase: tuple[float, float] = (0.0, 1.0)
    name: str = field(default="sinusoidal", init=False)

    def __post_init__(self) -> None:
        _finite("perturbation amplitude [m/s^2]", self.amplitude, (2,))
        _finite("perturbation frequency [Hz]", self.frequency, (2,))
        _finite("perturbation phase [rad]", self.phase, (2,))

    @property
    def bound(self) -> float:  # type: ignore[override]
        return float(np.max(np.abs(self.amplitude)))

    def formula(self, t, xp):
        return tuple(self.amplitude[i] * xp.sin(2 * math.pi * self.frequency[i] * t + self.phase[i]) for i in range(2))

    def signal(self) -> np.ndarray:
        return signal_coefficients([(0.0, 0.0, self.amplitude[i], 2 * math.pi * self.frequency[i],
                                     self.phase[i] - math.pi / 2) for i in range(2)])

    def describe(self) -> str:
        return f"sinusoidal eta, amplitude {list(self.amplitude)} m/s^2, frequency {list(self.frequency)} Hz"


@dataclass(frozen=True)
class RandomPerturbation(Perturbation):
    """Seeded random eta: uniform knots in [-bound, bound] every ``hold`` s, linearly interpolated."""

    bound: float = 2.9
    hold: float = 0.5
    seed: int = 0
    horizon: float = 600.0
    name: str = field(default="random", init=False)

    def __post_init__(self) -> None:
        _positive("random perturbation bound [m/s^2]", self.bound)
        _positive("random perturbation hold time [s]", self.hold)
        _positive("random perturbation horizon [s]", self.horizon)

    def _knots(self) -> tuple[np.ndarray, np.ndarray]:
        n = int(math.ceil(self.horizon / self.hold)) + 1
        rng = np.random.default_rng(self.seed)
        return np.arange(n) * self.hold, rng.uniform(-self.bound, self.bound, size=(n, 2))

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        if t.size and (t.max() > self.horizon or t.min() < 0):
            raise InputError(f"random perturbation defined on [0, {self.horizon}] s, asked for t in "
                             f"[{t.min()}, {t.max()}] s")
        grid, vals = self._knots()
        out = np.empty((t.size, 2))
        for i in range(2):
            out[:, i] = np.interp(t, grid, vals[:, i])
        return out

    def symbolic(self, t: ca.MX) -> ca.MX:
        grid, vals = self._knots()
        f = ca.interpolant("eta_random", "linear", [grid.tolist()], vals.T.reshape(-1, order="F").tolist())
        return f(t)

    def describe(self) -> str:
        return f"seeded random eta, |eta_i| <= {self.bound} m/s^2, knots every {self.hold} s, seed {self.seed}"


class FunctionPerturbation(Perturbation):
    """A user perturbation ``f(t) -> (N, 2)``; ``bound`` is checked on every sample."""

    analytic = False

    def __init__(self, f: Callable[[np.ndarray], Any], bound: float, name: str = "user"):
        if not callable(f):
            raise InputError(f"perturbation {f!r} is not callable: expected f(t) -> array (N, 2)")
        self.f, self.bound, self.name = f, _positive("perturbation bound [m/s^2]", bound), name

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        a = np.asarray(self.f(t), dtype=float)
        if a.shape != (t.size, 2):
            raise InputError(f"perturbation {self.name!r} returned shape {a.shape}, expected ({t.size}, 2)")
        if not np.all(np.isfinite(a)):
            raise InputError(f"perturbation {self.name!r} is not finite")
        if np.max(np.abs(a)) > self.bound:
            raise InputError(f"perturbation {self.name!r} reaches |eta| = {np.max(np.abs(a)):.4g} > bound {self.bound}")
        return a

    def symbolic(self, t: ca.MX) -> ca.MX:
        raise InputError(f"perturbation {self.name!r} is a Python function: method 'cvodes' needs a built-in one; use 'rk4'")


def as_trajectory(obj: Any) -> Trajectory:
    if isinstance(obj, Trajectory):
        return obj
    if callable(obj):
        return FunctionTrajectory(obj)
    raise InputError(f"trajectory {obj!r}: expected a Trajectory or a function t -> (y, dy, ddy)")


def as_perturbation(obj: Any) -> Perturbation:
    if obj is None:
        return NoPerturbation()
    if isinstance(obj, Perturbation):
        return obj
    raise InputError(f"perturbation {obj!r}: expected a Perturbation (or None)")
