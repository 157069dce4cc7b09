"""Dimensional analysis of every derived quantity and every printed equation (``make check-units``).

The algebra is ``derive/core/dimensions.py``. Run as ``python -m derive.units``: a table of every
equation, consistent or not, with the offending term and its dimension; exit status 1 when a
derived quantity is inconsistent (the printed equations that are dimension errata are expected to
be flagged, and are listed). :func:`assert_consistent` runs in ``make derive``, so a model with an
inconsistent term does not generate.
"""

from __future__ import annotations

import sys

import sympy as sp

from .codegen.banner import md_banner
from .core.dimensions import (  # noqa: F401
    ACCEL,
    DIMS,
    ENERGY,
    FORCE,
    INERTIA,
    LENGTH,
    MASS,
    NAMED,
    ONE,
    RATE,
    RATE2,
    SPEED,
    TORQUE,
    Check,
    D,
    Dim,
    DimensionError,
    add,
    check_entry,
    check_matrix,
    declare,
    dim,
    dim_of_symbol,
    scale,
    show,
    sub,
)
from .core.pipeline import derive
from .models import COMPONENTS, MODELS


def _declare(models) -> None:
    """Every model's and component's own symbols, before any of their expressions is checked."""
    for m in (*COMPONENTS.values(), *models):
        declare(m.dims)


def check_model(model) -> list[Check]:
    """Every derived quantity of one model (a :class:`~derive.core.model.Model` or a name in ``MODELS``):
    K, M, C, h and those of its derivation's kind."""
    model = MODELS[model] if isinstance(model, str) else model
    _declare([model])
    return derive(model).unit_checks(model.name)


def check_printed(models=None) -> list[Check]:
    """Every printed equation, entry by entry: homogeneous, and of the derived entry's dimension."""
    out = []
    for model in (MODELS.values() if models is None else models):
        if model.printed is None:
            continue
        _declare([model])
        for eq in model.printed(derive(model)):
            P, Dm = sp.Matrix(eq.printed), sp.Matrix(eq.derived)
            for i in range(P.rows):
                for j in range(P.cols):
                    want = None
                    # a printed vector shorter than the derived one (a missing last entry): same rows, in order
                    if Dm.cols == P.cols and P.rows <= Dm.rows and Dm[i, j] != 0:
                        try:
                            want = dim(sp.sympify(Dm[i, j]))
                        except DimensionError:
                            want = None
                    tag = f"[{i}, {j}]" if P.cols > 1 else f"[{i}]"
                    out.append(check_entry(f"printed {eq.number}", tag, P[i, j], want))
    return out


def dimension_errata(models=None) -> tuple[str, ...]:
    """The printed equations that are dimension errata (the rest of the errata are signs, omissions, ...)."""
    return tuple(n for m in (MODELS.values() if models is None else models) for n in m.dimension_errata)


def table(checks: list[Check]) -> str:
    """Markdown: one row per equation (entries folded), consistent or not, with the first problem."""
    rows: dict[str, list[Check]] = {}
    for c in checks:
        rows.setdefault(c.name, []).append(c)
    lines = ["| equation | entries | consistent | offending entry: term and dimension |", "|---|---|---|---|"]
    for name, cs in rows.items():
        bad = [c for c in cs if not c.ok]
        dims = sorted({show(c.dim) for c in cs if c.dim is not None})
        what = f"{bad[0].entry} {bad[0].problem}".replace("|", "\\|") if bad else ", ".join(dims)
        lines.append(f"| {name} | {len(cs)} | {'yes' if not bad else '**no**'} | {what} |")
    return "\n".join(lines)


class InconsistentModel(ValueError):
    """A model whose derived quantities are not dimensionally consistent: it must not generate."""


def assert_consistent(model) -> list[Check]:
    """The model's checks; raises :class:`InconsistentModel` when one fails (``make derive`` calls this)."""
    model = MODELS[model] if isinstance(model, str) else model
    checks = check_model(model)
    bad = [c for c in checks if not c.ok]
    if bad:
        raise InconsistentModel(f"model {model.name!r} is dimensionally inconsistent: "
                                + "; ".join(f"{c.name}{c.entry} {c.problem}" for c in bad[:5]))
    return checks


def units_md(models=None) -> str:
    """generated/docs/units.md: the tables of :func:`main`."""
    models = list(MODELS.values()) if models is None else list(models)
    derived = [c for m in models for c in check_model(m)]
    printed = check_printed(models)
    return (md_banner() + "\n# Dimensional analysis\n\n"
            "Every derived quantity of every model and every printed equation of the paper, entry by entry "
            "(`python -m derive.units`, `make check-units`; the algebra: `derive/units.py`). SI dimensions over "
            "kg, m, s; angles are dimensionless.\n\n## Derived\n\n" + table(derived)
            + "\n\n## As printed in the paper\n\n" + table(printed) + "\n")


def main() -> int:
    derived = [c for m in MODELS.values() for c in check_model(m)]
    printed = check_printed()
    print("# Dimensional analysis\n")
    print("Derived quantities of every model:\n")
    print(table(derived))
    print("\nThe paper's equations as printed:\n")
    print(table(printed))
    bad_derived = [c for c in derived if not c.ok]
    flagged = sorted({c.name.removeprefix("printed ") for c in printed if not c.ok})
    missing = [n for n in dimension_errata() if n not in flagged]
    print(f"\n{len(derived)} derived entries, {len(bad_derived)} inconsistent; printed equations flagged: {', '.join(flagged)}")
    if bad_derived:
        print("FAILED: a derived quantity is dimensionally inconsistent")
        return 1
    if missing:
        print(f"FAILED: the dimension errata {', '.join(missing)} were not flagged")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
