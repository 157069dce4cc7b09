"""generated/ is reproducible byte for byte and matches the derivation (the drift check)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from derive.check import compare

ROOT = Path(__file__).resolve().parent.parent


def _derive(out: Path, seed: str) -> None:
    env = {**os.environ, "PYTHONHASHSEED": seed}
    subprocess.run([sys.executable, "-m", "derive", "--out", str(out), "--quiet"], cwd=ROOT, env=env, check=True)


@pytest.mark.slow
def test_derive_is_byte_identical_across_runs_and_hash_seeds(tmp_path):
    _derive(tmp_path / "a", "0")
    _derive(tmp_path / "b", "12345")
    _derive(tmp_path / "c", "random")
    assert compare(tmp_path / "a", tmp_path / "b") == []
    assert compare(tmp_path / "a", tmp_path / "c") == []


@pytest.mark.slow
def test_committed_generated_matches_the_derivation(tmp_path):
    _derive(tmp_path / "fresh", "0")
    problems = compare(ROOT / "generated", tmp_path / "fresh")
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
