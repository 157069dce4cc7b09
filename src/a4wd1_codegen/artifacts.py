"""Find, verify and load the generated functions (CasADi VM or compiled C).

The generated files ship inside the package (``a4wd1_codegen._generated``, which in a source
checkout is the ``generated/`` folder). ``manifest.json`` lists the SHA-256 of every file; a
file that does not match is refused, with the advice to run ``make derive``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import tempfile
from collections.abc import Iterator, Mapping
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import casadi as ca

from .errors import InputError, StaleArtifactError

BACKENDS = ("casadi", "c")
CFLAGS = ("-O3", "-std=c99", "-fPIC", "-shared")
REGENERATE = "run `make derive` (or reinstall the package)"


def generated_dir() -> Path:
    """The folder of generated files: ``$A4WD1_GENERATED`` if set, else the packaged copy."""
    env = os.environ.get("A4WD1_GENERATED")
    if env:
        return Path(env)
    return Path(str(resources.files("a4wd1_codegen._generated")))


@lru_cache(maxsize=None)
def _read_manifest(folder: str) -> dict[str, Any]:
    path = Path(folder) / "manifest.json"
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise StaleArtifactError(f"no generated manifest at {path}: {REGENERATE}") from None
    except json.JSONDecodeError as exc:
        raise StaleArtifactError(f"generated manifest {path} is corrupted ({exc}): {REGENERATE}") from None


def manifest(folder: Path | None = None) -> dict[str, Any]:
    """The parsed ``manifest.json``."""
    return _read_manifest(str(folder or generated_dir()))


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def verify_file(folder: Path, rel: str) -> Path:
    """Check one generated file against the manifest; return its path."""
    man = manifest(folder)
    path = folder / rel
    want = man["files"].get(rel)
    if want is None:
        raise StaleArtifactError(f"{rel} is not listed in the generated manifest: {REGENERATE}")
    if not path.is_file():
        raise StaleArtifactError(f"generated file {path} is missing: {REGENERATE}")
    if _sha256(path) != want:
        raise StaleArtifactError(
            f"generated file {path} does not match the manifest (stale or edited by hand): {REGENERATE}"
        )
    return path


def model_entry(model: str, folder: Path | None = None) -> dict[str, Any]:
    man = manifest(folder)
    try:
        return man["models"][model]
    except KeyError:
        raise InputError(
            f"unknown model {model!r}: expected one of {', '.join(sorted(man['models']))}"
        ) from None


def cache_dir() -> Path:
    """Where compiled libraries are kept: ``$A4WD1_CACHE`` or ``~/.cache/a4wd1_codegen``."""
    env = os.environ.get("A4WD1_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "a4wd1_codegen"


def library_path(model: str, source_sha256: str) -> Path:
    """Where the compiled library of a C source is cached (keyed by the source's hash)."""
    return cache_dir() / f"a4wd1_{model}_{source_sha256[:16]}.so"


def build_library(src: Path, out: Path) -> Path:
    """Compile ``src`` into the shared library ``out``, atomically (a no-op if it exists)."""
    if out.is_file():
        return out
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise StaleArtifactError("no C compiler found (set CC) to build the 'c' backend; use backend='casadi'")
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, suffix=".so.tmp")
    os.close(fd)
    try:
        res = subprocess.run([cc, *CFLAGS, str(src), "-o", tmp, "-lm"], capture_output=True, text=True)
        if res.returncode != 0:
            raise StaleArtifactError(f"compiling {src} failed:\n{res.stderr.strip()}")
        os.replace(tmp, out)  # atomic: a concurrent build never sees half a library
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out


def compile_library(model: str = "paper", folder: Path | None = None) -> Path:
    """Compile the model's generated C into a shared library, cached by the source's hash."""
    folder = folder or generated_dir()
    entry = model_entry(model, folder)
    src = verify_file(folder, entry["c_source"])
    return build_library(src, library_path(model, manifest(folder)["files"][entry["c_source"]]))


class Functions(Mapping[str, ca.Function]):
    """The generated functions of one model and backend, by their contract names.

    ``fns["mass_matrix"]`` or ``fns.mass_matrix``; ``fns.manifest`` gives their metadata.
    """

    def __init__(self, funcs: dict[str, ca.Function], backend: str, model: str, entry: dict[str, Any]):
        self._funcs = funcs
        self.backend = backend
        self.model = model
        self.entry = entry

    def __getitem__(self, name: str) -> ca.Function:
        try:
            return self._funcs[name]
        except KeyError:
            raise KeyError(f"no generated function {name!r}; have {', '.join(self._funcs)}") from None

    def __getattr__(self, name: str) -> ca.Function:
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            return self._funcs[name]
        except KeyError:
            raise AttributeError(f"no generated function {name!r}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._funcs)

    def __len__(self) -> int:
        return len(self._funcs)

    def __repr__(self) -> str:
        return f"<a4wd1 functions model={self.model!r} backend={self.backend!r}: {', '.join(self._funcs)}>"


@lru_cache(maxsize=None)
def _load(backend: str, model: str, folder: str) -> Functions:
    root = Path(folder)
    entry = model_entry(model, root)
    funcs: dict[str, ca.Function] = {}
    if backend == "casadi":
        for name, meta in entry["functions"].items():
            path = verify_file(root, meta["file"])
            try:
                funcs[name] = ca.Function.load(str(path))
            except RuntimeError as exc:
                raise StaleArtifactError(f"cannot load {path} ({str(exc).splitlines()[-1]}): {REGENERATE}") from None
    else:
        lib = compile_library(model, root)
        for name in entry["functions"]:
            funcs[name] = ca.external(name, str(lib))
    return Functions(funcs, backend, model, entry)


def load(backend: str = "casadi", model: str = "paper") -> Functions:
    """The generated functions of ``model`` on ``backend`` (``"casadi"`` VM or compiled ``"c"``)."""
    if backend not in BACKENDS:
        raise InputError(f"unknown backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    return _load(backend, model, str(generated_dir()))
