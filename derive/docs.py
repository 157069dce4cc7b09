"""generated/docs: each model's pages (``Model.docs``: the paper's ``equations.md`` and
``errata.md``) and ``units.md``, the dimensional analysis of every model of the registry."""

from __future__ import annotations

from pathlib import Path

from .units import units_md


def write_docs(out: Path, models: dict) -> None:
    """The pages of the models ``models`` (name -> declaration) into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    for model in models.values():
        if model.docs is not None:
            for name, text in model.docs(model, models).items():
                (out / name).write_text(text)
    (out / "units.md").write_text(units_md(models.values()))
