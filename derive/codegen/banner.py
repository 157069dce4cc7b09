"""The one banner of every generated text file (no timestamps, no paths)."""

from __future__ import annotations

import casadi as ca
import sympy as sp

GENERATOR = "derive (python -m derive --out generated), run by `make derive`"
BANNER_LINES = (
    "GENERATED FILE - DO NOT EDIT BY HAND.",
    f"Written by {GENERATOR}",
    f"from the SymPy derivation in derive/ (sympy {sp.__version__}, casadi {ca.__version__}).",
)


def banner(comment: str, close: str = "") -> str:
    body = "\n".join(f"{comment} {line}".rstrip() for line in BANNER_LINES)
    return body + (f"\n{close}" if close else "") + "\n"


def md_banner() -> str:
    return "<!--\n" + "\n".join(BANNER_LINES) + "\n-->"


def c_banner() -> str:
    return "/*\n" + "\n".join(f" * {line}" for line in BANNER_LINES) + "\n */\n"
