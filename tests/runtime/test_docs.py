"""The documentation: the site builds strictly, its contract page follows generated/manifest.json,
and the README stays a short front door whose first screen says how to run the project."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def manifest_functions() -> dict[str, list[str]]:
    manifest = json.loads((ROOT / "generated" / "manifest.json").read_text())
    groups = {**manifest.get("models", {}), **manifest.get("components", {})}
    return {name: list(group.get("functions", {})) for name, group in groups.items()}


@pytest.mark.slow
def test_docs_build_strictly_and_the_contract_lists_every_function(tmp_path):
    site = tmp_path / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    run = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
                         cwd=ROOT, capture_output=True, text=True, timeout=600, env=env)
    assert run.returncode == 0, run.stdout + run.stderr
    page = (site / "reference" / "contract" / "index.html").read_text()
    functions = manifest_functions()
    assert sum(map(len, functions.values())) > 50
    for group, names in functions.items():
        assert f'id="{group}"' in page, f"no section for {group}"
        for name in names:
            assert f"<code>{name}</code>" in page, f"{group}.{name} is missing from the contract page"
            assert f"<code>{group}.{name}</code>" in page, f"{group}.{name} has no entry of its own"
    # the pages made from generated/ are there, as make derive wrote them
    for page_dir in ("errata", "equations", "units"):
        assert (site / "paper" / page_dir / "index.html").exists()
    assert "test_eq53_row2_signs" in (site / "paper" / "errata" / "index.html").read_text()


def test_contract_page_renders_a_manifest_without_optional_fields():
    """The hook needs only a function's name, inputs and outputs; every other key may come or go."""
    spec = importlib.util.spec_from_file_location("docs_hook_pages", ROOT / "docs" / "hooks" / "pages.py")
    hook = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hook)
    manifest = {"models": {"m": {"functions": {"f": {"inputs": [{"name": "q"}], "outputs": [{"name": "y", "shape": [2, 3]}]},
                                               "g": {"inputs": [], "outputs": [], "file": "casadi/m/g.casadi", "where": "new"}}}}}
    md = hook.render_contract(manifest)
    assert "`f`" in md and "`g`" in md and "2×3" in md and "casadi/m/g.casadi" in md
    assert "where: new" in md  # a field the hook does not know is shown as it is
    full = json.loads((ROOT / "generated" / "manifest.json").read_text())
    md = hook.render_contract(full)
    for group, names in manifest_functions().items():
        for name in names:
            assert f"`{group}.{name}`" in md


def test_readme_is_a_short_front_door():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 200, f"README.md has {len(lines)} lines"
    first = "\n".join(lines[:40])
    assert "make all" in first and "make test" in first
