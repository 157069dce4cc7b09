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
import threading
from collections.abc import Iterator, Mapping
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import casadi as ca

from . import c_code, contract, loops
from .errors import InputError, StaleArtifactError

BACKENDS = ("casadi", "c")
# A shared library must be position-independent, which costs the generated loops about 10 %
# against the same code linked into a program; two flags win most of it back (measured on the
# 1000-step chunks): -fno-semantic-interposition (the exported functions cannot be replaced at
# load time, so calls between them are direct) and -fno-plt (libm's functions called through the
# GOT, without the PLT's extra jump).
CFLAGS = ("-O3", "-std=c99", "-fPIC", "-fno-semantic-interposition", "-fno-plt", "-shared")
# The derivatives are about ten times the functions' C; -O1 compiles them in half the time of
# -O3 (about 30 s instead of 65 s for skid_steer on this machine).
DERIVATIVE_CFLAGS = ("-O1", "-std=c99", "-fPIC", "-shared")
REGENERATE = "run `make derive` (or reinstall the package)"


def generated_dir() -> Path:
    """The folder of generated files: ``$A4WD1_GENERATED`` if set, else the packaged copy."""
    env = os.environ.get("A4WD1_GENERATED")
    if env:
        return Path(env)
    return _packaged_dir()


@lru_cache(maxsize=1)
def _packaged_dir() -> Path:
    return Path(str(resources.files("a4wd1_codegen._generated")))


@lru_cache(maxsize=None)
def _read_manifest(folder: str) -> dict[str, Any]:
    path = Path(folder) / "manifest.json"
    try:
        man = json.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise StaleArtifactError(f"no generated manifest at {path}: {REGENERATE}") from None
    except NotADirectoryError:
        raise StaleArtifactError(f"the generated folder {folder} is not a folder (check A4WD1_GENERATED)") from None
    except OSError as exc:
        raise StaleArtifactError(f"cannot read the generated manifest {path}: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise StaleArtifactError(f"generated manifest {path} is corrupted ({exc}): {REGENERATE}") from None
    if not (isinstance(man, dict) and isinstance(man.get("files"), dict) and isinstance(man.get("models"), dict)
            and all(isinstance(e, dict) and isinstance(e.get("functions"), dict) for e in man["models"].values())):
        raise StaleArtifactError(f"generated manifest {path} lacks its 'files' and 'models' tables: {REGENERATE}")
    return man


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
    """The manifest entry of a model of the platform, or of a component (``"al5a"``, the arm)."""
    man = manifest(folder)
    comps = man.get("components") or {}
    try:
        return man["models"][model] if model in man["models"] else comps[model]
    except (KeyError, TypeError):
        if isinstance(model, str) and model in contract.MODELS:  # a model the runtime has: the manifest lacks it
            raise StaleArtifactError(f"the generated manifest has no entry for the model {model!r}: {REGENERATE}") from None
        raise InputError(
            f"unknown model {model!r}: expected one of {', '.join(sorted([*man['models'], *comps]))}"
        ) from None


def cache_dir() -> Path:
    """Where compiled libraries are kept: ``$A4WD1_CACHE`` or ``~/.cache/a4wd1_codegen``."""
    env = os.environ.get("A4WD1_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "a4wd1_codegen"


def library_path(model: str, source_sha256: str, cflags: tuple[str, ...] = CFLAGS) -> Path:
    """Where the compiled library of a C source is cached, keyed by what shapes it: the source's
    hash and the compiler flags (a library built with other flags is another library)."""
    key = hashlib.sha256(f"{source_sha256} {' '.join(cflags)}".encode()).hexdigest()
    return cache_dir() / f"a4wd1_{model}_{key[:16]}.so"


def _stamp(out: Path) -> Path:
    """The file that records the SHA-256 of a built library, written after the library."""
    return out.with_name(out.name + ".sha256")


def library_ok(out: Path) -> bool:
    """The cached library exists and matches the hash recorded when it was built: a truncated,
    empty or foreign file (which could crash the process when loaded) is not."""
    try:
        want = _stamp(out).read_text().strip()
        return out.is_file() and out.stat().st_size > 0 and _sha256(out) == want
    except (OSError, UnicodeDecodeError):
        return False


def compiler() -> list[str]:
    """The C compiler command: ``$CC`` (split like a shell would, e.g. ``ccache gcc``), else cc or gcc."""
    import shlex

    env = os.environ.get("CC")
    if env:
        try:
            cmd = shlex.split(env)
        except ValueError as exc:
            raise StaleArtifactError(f"CC = {env!r} cannot be parsed ({exc})") from None
        if cmd:
            return cmd
    cc = shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise StaleArtifactError("no C compiler found (set CC) to build the 'c' backend; use backend='casadi'")
    return [cc]


def build_library(sources: Path | list[Path], out: Path, cflags: tuple[str, ...] = CFLAGS) -> Path:
    """Compile ``sources`` into the shared library ``out`` and record its hash, atomically (a no-op
    if a library whose hash matches is there). Concurrent builders each write their own
    temporary file and rename it into place, so none sees half a library."""
    if library_ok(out):
        return out
    sources = [sources] if isinstance(sources, Path) else list(sources)
    src = ", ".join(str(s) for s in sources)
    cmd = compiler()
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out.parent, suffix=".so.tmp")
        os.close(fd)
    except OSError as exc:
        raise StaleArtifactError(f"cannot use the library cache {out.parent} ({exc.strerror or exc}); "
                                 "set A4WD1_CACHE to a writable folder") from None
    try:
        try:
            res = subprocess.run([*cmd, *cflags, *map(str, sources), "-o", tmp, "-lm"], capture_output=True, text=True)
        except OSError as exc:
            raise StaleArtifactError(f"cannot run the C compiler {' '.join(cmd)!r}: {exc.strerror or exc}; "
                                     "set CC, or use backend='casadi'") from None
        if res.returncode != 0:
            err = (res.stderr or res.stdout).strip().splitlines()
            raise StaleArtifactError(f"compiling {src} with {' '.join(cmd)!r} failed: {err[0] if err else 'exit ' + str(res.returncode)}")
        digest = _sha256(Path(tmp))
        os.replace(tmp, out)
        fd, tmp_stamp = tempfile.mkstemp(dir=out.parent, suffix=".sha256.tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(digest + "\n")
        os.replace(tmp_stamp, _stamp(out))
    except OSError as exc:
        raise StaleArtifactError(f"cannot write the compiled library {out}: {exc.strerror or exc}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    if not library_ok(out):  # another process replaced it meanwhile with a different build
        raise StaleArtifactError(f"the compiled library {out} changed while it was built; run again")
    return out


def _derivative_key(model: str, folder: Path) -> str:
    """What shapes a model's derivative C: its committed functions (the manifest, which holds
    every file's hash and the CasADi that wrote them, the one that can read them) and the code
    that chooses and assembles the derivatives."""
    h = hashlib.sha256(f"{model}\0".encode())
    h.update((folder / "manifest.json").read_bytes())
    for mod in (c_code, loops):
        h.update(Path(mod.__file__).read_bytes())
    return h.hexdigest()


_DERIVATIVE_LOCK = threading.Lock()


def derivative_source(model: str = "paper", folder: Path | None = None) -> tuple[Path, dict[str, Any]]:
    """The C source of every derivative of ``model``'s functions, and its plan (per function, the
    derivatives it holds, ``kept``, and the kinds left out as too large, ``omitted``).

    The derivatives are not committed: they are generated on first use from the committed
    functions by CasADi (:func:`a4wd1_codegen.c_code.derivative_functions`, a few seconds per
    model), into the cache beside the compiled libraries, keyed by the manifest's hash."""
    folder = folder or generated_dir()
    entry = model_entry(model, folder)
    key = _derivative_key(model, folder)
    where = cache_dir() / f"a4wd1_{model}_derivatives_{key[:16]}"
    plan_path = where / "plan.json"
    with _DERIVATIVE_LOCK:
        try:
            plan = json.loads(plan_path.read_text())
            if plan.get("key") == key and (where / plan["source"]).is_file():
                return where / plan["source"], plan
        except (OSError, ValueError, KeyError, TypeError):
            pass
        try:
            funcs = _load("casadi", model, str(folder))
        except StaleArtifactError as exc:
            raise StaleArtifactError(f"the C derivatives of {model!r} are generated on first use from the .casadi files, "
                                     f"and {exc}") from None
        derivs, kept, omitted = c_code.derivative_functions(dict(funcs.items()), entry["c_prefix"])
        try:
            where.parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(dir=where.parent, prefix=f".{where.name}."))
        except OSError as exc:
            raise StaleArtifactError(f"cannot use the library cache {where.parent} ({exc.strerror or exc}); "
                                     "set A4WD1_CACHE to a writable folder") from None
        try:
            banner = ("/*\n * GENERATED FILE - DO NOT EDIT BY HAND.\n * The derivatives of the committed "
                      f"functions of model {model!r}, written on first use by a4wd1_codegen.c_code\n"
                      f" * (casadi {ca.__version__}); the cache key is {key[:16]}.\n */\n")
            c_code.write_c(tmp / f"{c_code.C_NAME}_derivatives", derivs, entry["c_prefix"] + "d_", banner)
            plan = {"key": key, "source": f"{c_code.C_NAME}_derivatives.c", "budget": c_code.DERIVATIVE_BUDGET,
                    "kept": kept, "omitted": omitted}
            (tmp / "plan.json").write_text(json.dumps(plan, indent=1, sort_keys=True) + "\n")
            if where.exists():
                shutil.rmtree(where, ignore_errors=True)
            os.replace(tmp, where)
        except OSError as exc:
            raise StaleArtifactError(f"cannot write the derivatives' C into {where}: {exc.strerror or exc}") from None
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
        return where / plan["source"], plan


def derivative_plan(model: str = "paper", folder: Path | None = None) -> dict[str, Any]:
    """Which derivatives the derivative library of ``model`` holds: ``kept`` (per function, the
    C names ``casadi.external`` finds) and ``omitted`` (per function, the kinds too large to
    generate; CasADi assembles them from the others when asked)."""
    return derivative_source(model, folder)[1]


def compile_library(model: str = "paper", folder: Path | None = None, derivatives: bool = False) -> Path:
    """Compile the model's generated C into a shared library, cached by the sources' hash.

    ``derivatives=True``: the library also holds every function's derivatives (``fwd1_``,
    ``adj1_``, ``jac_``, ``jac_adj1_`` symbols), which ``casadi.external`` finds. Their C is
    generated on first use (:func:`derivative_source`) and compiled at -O1; the first build of
    a model takes tens of seconds."""
    folder = folder or generated_dir()
    entry = model_entry(model, folder)
    if "c_source" not in entry:
        raise StaleArtifactError(f"the generated manifest has no c_source for model {model!r}: {REGENERATE}")
    sources = [verify_file(folder, entry["c_source"])]
    digest = manifest(folder)["files"][entry["c_source"]]
    if derivatives:
        src, _ = derivative_source(model, folder)
        sources.append(src)
        digest = hashlib.sha256((digest + _sha256(src)).encode()).hexdigest()
    name = model + ("_derivatives" if derivatives else "")
    cflags = DERIVATIVE_CFLAGS if derivatives else CFLAGS
    return build_library(sources, library_path(name, digest, cflags), cflags)


def c_symbol(model: str, name: str, folder: Path | None = None) -> str:
    """The exported C symbol of the generated function ``name`` of ``model`` (``a4wd1_<model>_<name>``)."""
    entry = model_entry(model, folder)
    try:
        return entry["functions"][name]["c_symbol"]
    except KeyError:
        raise StaleArtifactError(f"the generated manifest has no C symbol for {model}.{name}: {REGENERATE}") from None


def _version(text: str) -> tuple[int, ...]:
    parts = []
    for piece in text.split("."):
        digits = "".join(c for c in piece if c.isdigit())
        parts.append(int(digits) if digits else 0)
    return tuple(parts)


def check_casadi_version(folder: Path | None = None) -> None:
    """Refuse the serialized ``.casadi`` files when the running CasADi cannot read them.

    CasADi reads files serialized by its own release or an older one, not by a newer one (3.6,
    3.7, 3.8.0 and 3.8.1 refuse the files 3.8.2 writes). The generated C needs no CasADi at all,
    and ``casadi.external`` loads it from 3.6 on, so the error points there."""
    want = manifest(folder).get("versions", {}).get("casadi")
    have = ca.__version__
    if want and _version(have) < _version(want):
        raise StaleArtifactError(
            f"the generated .casadi files were written by CasADi {want} and CasADi {have} cannot read them "
            f"(CasADi reads its own release's files and older ones); use backend='c', which works with "
            f"CasADi 3.6 or newer, or install the pinned version: pip install 'casadi=={want}'")


class Functions(Mapping[str, ca.Function]):
    """The generated functions of one model and backend, by their contract names.

    ``fns["mass_matrix"]`` or ``fns.mass_matrix``; ``fns.manifest`` gives their metadata. On the
    CasADi VM, the loops (``rk4_chunk*``) are assembled from the committed step the first time
    they are asked for (:mod:`a4wd1_codegen.loops`).
    """

    def __init__(self, funcs: dict[str, ca.Function], backend: str, model: str, entry: dict[str, Any],
                 assemble: dict[str, Any] | None = None):
        self._funcs = funcs
        self._assemble = dict(assemble or {})
        self._names = [n for n in entry["functions"] if n in funcs or n in self._assemble]
        self._lock = threading.Lock()
        self.backend = backend
        self.model = model
        self.entry = entry

    def _get(self, name: str) -> ca.Function:
        f = self._funcs.get(name)
        if f is not None:
            return f
        build = self._assemble.get(name)
        if build is None:
            raise KeyError(name)
        with self._lock:
            if name not in self._funcs:
                self._funcs[name] = build()
            return self._funcs[name]

    def __getitem__(self, name: str) -> ca.Function:
        try:
            return self._get(name)
        except KeyError:
            raise KeyError(f"no generated function {name!r}; have {', '.join(self._names)}") from None

    def __getattr__(self, name: str) -> ca.Function:
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            return self._get(name)
        except KeyError:
            raise AttributeError(f"no generated function {name!r}") from None

    def __contains__(self, name: object) -> bool:
        return name in self._funcs or name in self._assemble

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __repr__(self) -> str:
        return f"<a4wd1 functions model={self.model!r} backend={self.backend!r}: {', '.join(self._names)}>"


def _assembler(funcs: Functions, name: str, how: Any, chunk: Any):
    """How the loop ``name`` is built from the committed functions (the manifest's ``assembled``)."""
    def bad() -> StaleArtifactError:
        return StaleArtifactError(f"the generated manifest's recipe for {funcs.model}.{name} is malformed: {REGENERATE}")

    if not isinstance(how, dict) or not isinstance(chunk, int) or isinstance(chunk, bool) or chunk < 1:
        raise bad()
    builder = how.get("builder")
    if builder == "chunk" and isinstance(how.get("step"), str):
        return lambda: loops.build_chunk(funcs._get(how["step"]), name, chunk)
    if (builder == "signal_chunk" and isinstance(how.get("closed_loop"), str) and isinstance(how.get("output"), str)
            and isinstance(how.get("nq"), int)):
        return lambda: loops.build_signal_chunk(funcs._get(how["closed_loop"]), funcs._get(how["output"]),
                                                how["nq"], name, chunk)
    raise bad()


@lru_cache(maxsize=None)
def _load(backend: str, model: str, folder: str, derivatives: bool = False) -> Functions:
    root = Path(folder)
    entry = model_entry(model, root)
    funcs: dict[str, ca.Function] = {}
    if backend == "casadi":
        check_casadi_version(root)
        recipes = {}
        for name, meta in entry["functions"].items():
            if isinstance(meta, dict) and "assembled" in meta:
                recipes[name] = meta["assembled"]
                continue
            if not isinstance(meta, dict) or not isinstance(meta.get("file"), str):
                raise StaleArtifactError(f"the generated manifest has no file for {model}.{name}: {REGENERATE}")
            path = verify_file(root, meta["file"])
            try:
                funcs[name] = ca.Function.load(str(path))
            except RuntimeError as exc:
                raise StaleArtifactError(f"cannot load {path} ({str(exc).splitlines()[-1]}): {REGENERATE}") from None
        out = Functions(funcs, backend, model, entry)
        chunk = manifest(root).get("chunk")
        out._assemble = {n: _assembler(out, n, how, chunk) for n, how in recipes.items()}
        out._names = list(entry["functions"])
        return out
    lib = compile_library(model, root, derivatives)
    if not library_ok(lib):
        raise StaleArtifactError(f"the compiled library {lib} does not match its recorded hash; delete it")
    for name in entry["functions"]:
        symbol = c_symbol(model, name, root)
        try:
            funcs[name] = ca.external(symbol, str(lib))
        except RuntimeError:
            raise StaleArtifactError(f"the compiled library {lib} has no function {symbol!r}, which the generated "
                                     f"manifest names for {model}.{name}: {REGENERATE}") from None
    return Functions(funcs, backend, model, entry)


def load(backend: str = "casadi", model: str = "paper", derivatives: bool = False) -> Functions:
    """The generated functions of ``model`` on ``backend`` (``"casadi"`` VM or compiled ``"c"``),
    by their contract names.

    The CasADi VM differentiates its functions itself. On ``"c"``, ``derivatives=True`` loads a
    library that also holds the generated derivatives (exact Jacobians and directional
    derivatives through ``casadi.external``; built once, in about half a minute); without it the
    C functions evaluate but cannot be differentiated."""
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise InputError(f"unknown backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    if not isinstance(model, str):
        raise InputError(f"model = {model!r}: expected a model name, one of {', '.join(contract.MODELS)}")
    if not isinstance(derivatives, bool):
        raise InputError(f"derivatives must be True or False, got {derivatives!r}")
    return _load(backend, model, str(generated_dir()), derivatives and backend == "c")
