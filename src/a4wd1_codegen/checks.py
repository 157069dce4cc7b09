"""The checked doors for numbers: every parameter passes through here once.

A number is accepted as a Python ``int`` or ``float``, a NumPy real scalar of any integer or
float dtype, or a 0-d array of one; it leaves as a Python ``float``. Refused, each with one line
naming the parameter, the value and the rule: ``bool``, complex numbers, strings, ``None`` and
other objects, NaN and infinities, values beyond a float, magnitudes outside the range the
models are checked for, and values breaking the parameter's sign rule.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .contract import MAX_MAGNITUDE, MIN_MAGNITUDE
from .errors import InputError

#: the sign rules of the contract (``Quantity.rule``) and their tests
RULES = {"": lambda v: True, "> 0": lambda v: v > 0.0, ">= 0": lambda v: v >= 0.0}


def _label(name: str, what: str) -> str:
    return f"{what} {name}" if what else name


def _suffix(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def shown(value: Any) -> str:
    """``repr(value)``, cut to 40 characters: how an error message quotes what it was given."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def real_number(value: Any, name: str, *, unit: str = "", rule: str = "", what: str = "parameter",
                magnitude: tuple[float, float] | None = (MIN_MAGNITUDE, MAX_MAGNITUDE)) -> float:
    """``value`` as a float, or an :class:`InputError` naming ``what name``, the value and the rule.

    ``rule``: ``""`` (any real), ``"> 0"`` or ``">= 0"``; ``unit`` is shown in brackets;
    ``magnitude``: the range a nonzero value's magnitude must lie in (``None``: any finite value).
    """
    label = _label(name, what)
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{label} = {shown(value)}: must be a real number{_suffix(unit)}, "
                         f"not {type(value).__name__}")
    try:
        x = float(value)
    except OverflowError:
        raise InputError(f"{label} = {str(value)[:20]}...: too large for a float") from None
    if not math.isfinite(x):
        if isinstance(value, np.floating) and np.isfinite(value):  # a long double beyond a float
            raise InputError(f"{label} = {value}: too large for a float")
        raise InputError(f"{label} = {x}: must be finite{_suffix(unit)}")
    if magnitude is not None and x != 0.0 and not magnitude[0] <= abs(x) <= magnitude[1]:
        raise InputError(f"{label} = {x:g}: outside the physical range {magnitude[0]:g} <= |value| <= "
                         f"{magnitude[1]:g}{_suffix(unit) or ' (SI)'} that the model is checked for")
    if rule not in RULES:
        raise ValueError(f"unknown rule {rule!r}")  # pragma: no cover - a programming error
    if not RULES[rule](x):
        raise InputError(f"{label} = {x}: must be {rule}{_suffix(unit)}")
    return x


def flag(value: Any, name: str, *, what: str = "parameter") -> bool:
    """``value`` as a bool: ``True``/``False`` (or NumPy's), anything else an :class:`InputError`."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(f"{_label(name, what)} = {shown(value)}: must be True or False, not {type(value).__name__}")
    return bool(value)


def real_vector(value: Any, name: str, size: int, names: Sequence[str] | None = None) -> np.ndarray:
    """``value`` as a float vector of ``size`` entries (any shape with one non-unit axis, such as a
    column), every entry real and finite; otherwise an :class:`InputError` naming ``name``."""
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError) as exc:
        raise InputError(f"{name} = {shown(value)}: not an array of numbers ({exc})") from None
    if arr.size != size or sum(n != 1 for n in arr.shape) > 1:
        raise InputError(f"{name} has shape {arr.shape}: expected ({size},)")
    if arr.dtype.kind not in "iuf":
        raise InputError(f"{name} = {shown(value)}: must be real numbers, not {arr.dtype} entries")
    try:
        arr = arr.astype(float).reshape(-1)
    except OverflowError:  # pragma: no cover - integer dtypes fit a float
        raise InputError(f"{name}: entries too large for a float") from None
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        which = ", ".join(f"{names[i]} = {arr[i]}" if names else f"{name}[{i}] = {arr[i]}" for i in bad[:4])
        raise InputError(f"{name} has entries that are not finite: {which}; every entry must be finite")
    return arr


def in_range(value: Any, name: str, lo: float, hi: float, *, unit: str = "", lo_open: bool = True,
             hi_open: bool = False) -> float:
    """``value`` as a float within ``lo .. hi`` (open or closed at each end, as stated), or an
    :class:`InputError` naming ``name``, the value and the interval."""
    x = real_number(value, name, unit=unit, what="", magnitude=None)
    low_ok = x > lo if lo_open else x >= lo
    high_ok = x < hi if hi_open else x <= hi
    if not (low_ok and high_ok):
        interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        said = f"{name} {x:g}" if name.startswith("--") else f"{name} = {x:g}"  # a flag as it was typed
        raise InputError(f"{said}: must be in {interval}{_suffix(unit)}")
    return x


#: the friction coefficients a run takes: above 10 no rubber-on-floor pair is meant
MU_RANGE = (0.0, 10.0)


def friction(value: Any, name: str = "mu") -> float:
    """A floor's friction coefficient, in (0, 10]: the one rule of every command and function."""
    return in_range(value, name, *MU_RANGE)


def frictions(text: str, name: str = "--mu") -> tuple[float, ...]:
    """Comma-separated friction coefficients (``"0.3,0.6,1.0"``), each by :func:`friction`."""
    pieces = [v.strip() for v in str(text).split(",")]
    if not pieces or any(not v for v in pieces):
        raise InputError(f"{name} {text!r}: expected comma-separated numbers, e.g. 0.3,0.6,1.0")
    out = []
    for v in pieces:
        try:
            number = float(v)
        except ValueError:
            raise InputError(f"{name} {text!r}: {v!r} is not a number") from None
        out.append(friction(number, f"{name} entry"))
    return tuple(out)


def name_values(text: str, name: str, expected: str = "name=value[,name=value]") -> dict[str, float]:
    """Comma-separated assignments (``"r=0.0005,L=0.003"``) as names to numbers, or an
    :class:`InputError` naming the option ``name``, the text and the piece that is not one (or
    the name given twice)."""
    out = {}
    for item in str(text).split(","):
        key, eq, value = item.partition("=")
        try:
            if not eq or not key.strip():
                raise ValueError
            number = float(value)
        except ValueError:
            raise InputError(f"{name} {text!r}: expected {expected}, got {item!r}") from None
        if key.strip() in out:
            raise InputError(f"{name} {text!r}: {key.strip()} given twice")
        out[key.strip()] = number
    return out


def positive(value: Any, name: str, *, unit: str = "s") -> float:
    """A finite number > 0 (a duration, a step, a bound), or an :class:`InputError` naming it."""
    return real_number(value, name, unit=unit, rule="> 0", what="", magnitude=None)
