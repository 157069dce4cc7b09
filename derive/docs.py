"""generated/docs: the derived equations and the errata report."""

from __future__ import annotations

from pathlib import Path


def write_docs(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
