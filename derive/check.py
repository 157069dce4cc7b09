"""``python -m derive.check``: regenerate into a temporary folder and compare with ``generated/``.

Exit status 1, with a diff, when ``generated/`` is stale: run ``make derive``.
"""

from __future__ import annotations

import difflib
import filecmp
import sys
import tempfile
from pathlib import Path

from .generate import write_all

ROOT = Path(__file__).resolve().parent.parent


def compare(committed: Path, fresh: Path) -> list[str]:
    """Differences between two generated trees, as human-readable lines (empty when identical)."""
    problems: list[str] = []
    a = {p.relative_to(committed).as_posix() for p in committed.rglob("*") if p.is_file() and "__pycache__" not in p.parts}
    b = {p.relative_to(fresh).as_posix() for p in fresh.rglob("*") if p.is_file() and "__pycache__" not in p.parts}
    for rel in sorted(b - a):
        problems.append(f"missing from generated/: {rel}")
    for rel in sorted(a - b):
        problems.append(f"not produced by the derivation (stale): {rel}")
    for rel in sorted(a & b):
        pa, pb = committed / rel, fresh / rel
        if filecmp.cmp(pa, pb, shallow=False):
            continue
        problems.append(f"differs: {rel}")
        try:
            old, new = pa.read_text().splitlines(), pb.read_text().splitlines()
        except UnicodeDecodeError:
            continue
        diff = list(difflib.unified_diff(old, new, f"generated/{rel}", f"fresh/{rel}", lineterm="", n=1))
        problems.extend(diff[:40] + (["  ..."] if len(diff) > 40 else []))
    return problems


def main() -> int:
    committed = ROOT / "generated"
    # the semantic report loads both trees with CasADi: only needed when they differ
    from .semantic import semantic_report

    with tempfile.TemporaryDirectory() as tmp:
        fresh = Path(tmp) / "generated"
        write_all(fresh)
        problems = compare(committed, fresh)
        semantic = semantic_report(committed, fresh) if problems else []
    if problems:
        if semantic:
            print("What changed, function by function (derived - committed):")
            print("\n".join(semantic))
            print("\nThe files that differ:")
        print("\n".join(problems))
        print("generated/ is stale: run `make derive` and commit the result")
        return 1
    print("generated/ matches the derivation")
    return 0


if __name__ == "__main__":
    sys.exit(main())
