"""generated/ is reproducible byte for byte and matches the derivation (the drift check)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from derive.check import compare

ROOT = Path(__file__).resolve().parents[2]

#: the tests of fresh derivations share one (on one worker)
pytestmark = pytest.mark.xdist_group("derive")


def _derive(out: Path, seed: str) -> None:
    env = {**os.environ, "PYTHONHASHSEED": seed}
    subprocess.run([sys.executable, "-m", "derive", "--out", str(out), "--quiet"], cwd=ROOT, env=env, check=True)


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    """generated/ written afresh under a fixed hash seed other than 0 (a derivation takes tens of
    seconds: the two tests below share it)."""
    out = tmp_path_factory.mktemp("derive") / "b"
    _derive(out, "12345")
    return out


@pytest.mark.slow
def test_derive_is_byte_identical_across_runs_and_hash_seeds(fresh, tmp_path):
    """Runs under two other hash seeds (a fixed one and a random one) give the committed files
    byte for byte."""
    _derive(tmp_path / "c", "random")
    assert compare(ROOT / "generated", fresh) == []
    assert compare(ROOT / "generated", tmp_path / "c") == []


@pytest.mark.slow
def test_committed_generated_matches_the_derivation(fresh):
    problems = compare(ROOT / "generated", fresh)
    assert problems == [], "generated/ is stale: run `make derive`\n" + "\n".join(problems)


def test_check_reports_a_stale_file(tmp_path):
    import shutil

    shutil.copytree(ROOT / "generated", tmp_path / "g", ignore=shutil.ignore_patterns("__pycache__"))
    path = tmp_path / "g" / "c" / "a4wd1.h"
    path.write_text(path.read_text() + "/* edited by hand */\n")
    problems = compare(tmp_path / "g", ROOT / "generated")
    assert any("differs: c/a4wd1.h" in p for p in problems)
    assert any("edited by hand" in p for p in problems)


def test_every_generated_file_has_the_banner_and_no_timestamp():
    man = json.loads((ROOT / "generated" / "manifest.json").read_text())
    for rel in man["files"]:
        if rel.endswith(".casadi"):
            continue  # CasADi's serialization format; the manifest and generated/README.md say it
        text = (ROOT / "generated" / rel).read_text()
        assert "GENERATED FILE - DO NOT EDIT BY HAND." in text.split("\n", 5)[0] + text.split("\n", 5)[1], rel
        assert "/work/" not in text and "/home/" not in text and "/tmp/" not in text, rel


def test_manifest_hashes_match_files():
    import hashlib

    man = json.loads((ROOT / "generated" / "manifest.json").read_text())
    for rel, digest in man["files"].items():
        assert hashlib.sha256((ROOT / "generated" / rel).read_bytes()).hexdigest() == digest, rel


@pytest.mark.slow
def test_semantic_drift_names_functions_and_entries(tmp_path):
    """One more spin inertia in the paper model's K, in a temporary copy: the report names the
    functions and entries it changes, with the symbolic difference, and leaves the others alone."""
    from dataclasses import replace

    import sympy as sp

    from derive.core import symbols as s
    from derive.generate import write_all
    from derive.models import COMPONENTS, MODELS
    from derive.semantic import semantic_report

    old = MODELS["paper"]
    new = replace(old, kinetic_energy=lambda: old.kinetic_energy() + sp.Rational(1, 2) * s.I_w * s.dphi_R**2)
    write_all(tmp_path / "fresh", models={**MODELS, "paper": new}, components=COMPONENTS)
    report = semantic_report(ROOT / "generated", tmp_path / "fresh")
    text = "\n".join(report)
    assert "paper: mass_matrix changed" in text
    assert "mass_matrix[2, 2]: derived - committed = I_w" in text
    assert "kinetic_energy[0]: derived - committed = I_w*dphi_R**2/2" in text
    assert "reduced_inertia[0, 0]: derived - committed = I_w" in text
    assert "mass_matrix[3, 3]" not in text  # the left wheel is untouched
    # the other models change only where they use the paper model: its controller on their plants
    others = [line for line in report if line.startswith(("rigid_body:", "skid_steer:"))]
    assert others and all("_ctrl_paper changed" in line for line in others)
    assert "rigid_body: closed_loop_ctrl_paper changed" in others


def test_semantic_drift_reports_parameter_order_and_signatures_first(tmp_path):
    import shutil

    from derive.semantic import semantic_report

    shutil.copytree(ROOT / "generated", tmp_path / "g", ignore=shutil.ignore_patterns("__pycache__"))
    man = json.loads((tmp_path / "g" / "manifest.json").read_text())
    p = man["models"]["paper"]["params"]
    p[0], p[1] = p[1], p[0]
    man["models"]["rigid_body"]["functions"]["output"]["inputs"][0]["shape"] = [5, 1]
    (tmp_path / "g" / "manifest.json").write_text(json.dumps(man))
    report = semantic_report(tmp_path / "g", ROOT / "generated")
    assert report[0].startswith("model paper: parameter vector changed: ['L', 'r'")
    assert any(r.startswith("rigid_body: output signature changed") for r in report)
