"""Write ``generated/``: serialized CasADi functions, one C source + header, the manifest, the docs.

Everything written here is deterministic: no timestamps, no absolute paths, sorted keys, and
a fixed order of functions. ``make derive`` twice gives byte-identical files.
"""

from __future__ import annotations

import ast
import hashlib
import json
import shutil
from pathlib import Path
from typing import Callable

import casadi as ca
import sympy as sp

from a4wd1_codegen.c_code import C_NAME, c_prefix, renamed, write_c
from a4wd1_codegen.loops import build_chunk, build_signal_chunk
from a4wd1_codegen.params import PARAM_UNITS

from . import codegen
from .dynamics import derive, derive_all_in_parallel
from .models import DEFAULT_MODEL, MODELS
from .writer_banner import BANNER_LINES, GENERATOR, banner, c_banner, md_banner

DERIVE_DIR = Path(__file__).resolve().parent


def _imported_runtime_modules(path: Path, package: Path) -> set[Path]:
    """The runtime modules (files of ``package``) that the module at ``path`` imports, found in its
    source (``from a4wd1_codegen.x import``, and in the runtime's own modules ``from .x import``).
    A package's ``__init__`` only re-exports: it is not followed."""
    found: set[Path] = set()
    in_package = package in path.parents
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names: list[str] = []
        if isinstance(node, ast.ImportFrom):
            if node.level and in_package:
                base = path.parent
                for _ in range(node.level - 1):
                    base = base.parent
                mod = ".".join(base.relative_to(package).parts + tuple((node.module or "").split(".")))
                names = [mod.strip(".")] if node.module else [".".join(base.relative_to(package).parts + (a.name,))
                                                                 for a in node.names]
            elif not node.level and node.module and node.module.split(".")[0] == package.name:
                rest = node.module.split(".")[1:]
                names = [".".join(rest)] if rest else [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            names = [".".join(a.name.split(".")[1:]) for a in node.names if a.name.split(".")[0] == package.name]
        for name in filter(None, names):
            base = package.joinpath(*name.split("."))
            for cand in (base.with_suffix(".py"), base / "__init__.py"):
                if cand.is_file() and cand.name != "__init__.py":
                    found.add(cand)
    return found


def input_files() -> list[Path]:
    """Every file the derivation reads: the sources of derive/ and, transitively, the runtime
    modules they import (the parameter contract, the loop and C builders)."""
    import a4wd1_codegen

    package = Path(a4wd1_codegen.__file__).resolve().parent
    files = set(DERIVE_DIR.rglob("*.py"))
    todo = list(files)
    while todo:
        for dep in _imported_runtime_modules(todo.pop(), package):
            if dep not in files:
                files.add(dep)
                todo.append(dep)
    return sorted(files, key=lambda f: _input_name(f, package))


def _input_name(path: Path, package: Path) -> str:
    return ("derive/" + path.relative_to(DERIVE_DIR).as_posix() if DERIVE_DIR in path.parents
            else "a4wd1_codegen/" + path.relative_to(package).as_posix())


def inputs_hash() -> str:
    """Hash of what the derivation depends on: every file it reads (:func:`input_files`) and the
    pinned versions."""
    import a4wd1_codegen

    package = Path(a4wd1_codegen.__file__).resolve().parent
    h = hashlib.sha256()
    h.update(f"sympy {sp.__version__}\ncasadi {ca.__version__}\n".encode())
    for path in input_files():
        h.update(_input_name(path, package).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def sha256_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _sparsity_shape(f: ca.Function, i: int, out: bool) -> list[int]:
    return [f.size1_out(i), f.size2_out(i)] if out else [f.size1_in(i), f.size2_in(i)]


def write_functions(name: str, funcs: dict[str, ca.Function], specs: dict, out: Path, subdir: str,
                    entry: dict, on_c_source: Callable[[str, Path], None] | None = None,
                    assembled: dict[str, dict] | None = None) -> None:
    """Save ``funcs`` (``.casadi`` files and one prefixed C source) under ``subdir`` and fill
    ``entry`` (the manifest's: functions, files, C symbols). ``assembled``: the loops the runtime
    assembles on first use from other committed functions (``a4wd1_codegen.loops``), by name, with
    what they are built from; their C is written, their serialized graph is not.
    ``on_c_source(name, path)`` is called as soon as the C source is written (to start compiling
    it while the rest is generated)."""
    assembled = assembled or {}
    cas_dir = out / "casadi" / subdir if subdir else out / "casadi"
    c_dir = out / "c" / subdir if subdir else out / "c"
    cas_dir.mkdir(parents=True, exist_ok=True)
    c_dir.mkdir(parents=True, exist_ok=True)
    entry.setdefault("functions", {})
    for fname, f in funcs.items():
        sp_ = specs[fname]
        meta: dict = {
            "equation": sp_.equation,
            "doc": sp_.doc,
            "inputs": [{"name": n, "shape": _sparsity_shape(f, i, False), "meaning": u}
                       for i, (n, u) in enumerate(sp_.inputs)],
            "outputs": [{"name": n, "shape": _sparsity_shape(f, i, True), "unit": u}
                        for i, (n, u) in enumerate(sp_.outputs)],
            "n_instructions": int(f.n_instructions()),
            "n_nodes": int(f.n_nodes()),
            "work": {"sz_arg": int(f.sz_arg()), "sz_res": int(f.sz_res()),
                     "sz_iw": int(f.sz_iw()), "sz_w": int(f.sz_w())},
        }
        if fname in assembled:
            meta["assembled"] = assembled[fname]
        else:
            path = cas_dir / f"{fname}.casadi"
            f.save(str(path))
            meta["file"] = path.relative_to(out).as_posix()
        entry["functions"][fname] = meta
    # One C source with every exported symbol prefixed (what the runtime's hot loops compile);
    # the derivatives are generated from the committed functions on first use.
    prefix = c_prefix(name)
    entry["c_prefix"] = prefix
    for n in funcs:
        entry["functions"][n]["c_symbol"] = prefix + n
    write_c(c_dir / C_NAME, [renamed(f, prefix + n) for n, f in funcs.items()], prefix, c_banner())
    entry["c_source"] = (c_dir / f"{C_NAME}.c").relative_to(out).as_posix()
    entry["c_header"] = (c_dir / f"{C_NAME}.h").relative_to(out).as_posix()
    if on_c_source is not None:
        on_c_source(name, c_dir / f"{C_NAME}.c")


def write_arm(out: Path, on_c_source: Callable[[str, Path], None] | None = None) -> dict:
    """The AL5A arm (``derive/arm.py``): a component at F, not a model of the platform."""
    from . import arm

    funcs, specs = arm.build()
    entry: dict = {"component": "al5a",
                   "description": "the AL5A arm at F: forward, differential and inverse kinematics, fixed-base dynamics",
                   "params": [str(s_) for s_ in arm.PARAMS], "param_units": arm.PARAM_UNITS,
                   "inertia_params": [str(s_) for s_ in arm.INERTIA_PARAMS], "inertia_units": arm.INERTIA_UNITS,
                   "joints": [str(s_) for s_ in arm.Q_ARM], "functions": {}}
    write_functions("al5a", funcs, specs, out, "al5a", entry, on_c_source)
    return entry


def write_model(model_name: str, out: Path, subdir: str,
                on_c_source: Callable[[str, Path], None] | None = None) -> dict:
    """Write one model's functions; returns its manifest entry (paths relative to ``out``).

    ``on_c_source(model, path)`` is called as soon as the C source is written (to start
    compiling it while the rest is generated)."""
    D = derive(model_name)
    others = tuple(derive(m) for m in MODELS if m != model_name)
    funcs, specs = codegen.build(D, others)
    if D.model.has_arm:
        from . import whole_body

        step_docs = whole_body.INPUT_DOC
    else:
        step_docs = codegen.INPUT_DOC if D.model.constrained else {**codegen.INPUT_DOC, **codegen.FREE_INPUT_DOC}
    assembled: dict[str, dict] = {}
    for step in [n for n in funcs if n.startswith("rk4_step")]:
        name = step.replace("rk4_step", "rk4_chunk")
        funcs[name] = build_chunk(funcs[step], name)
        assembled[name] = {"builder": "chunk", "step": step}
        specs[name] = codegen.Spec(
            name, specs[step].equation,
            f"{codegen.CHUNK} RK4 steps of {step.replace('rk4_step', 'closed_loop')} in one call; "
            "column k of XI is the state after step k+1",
            tuple((n, step_docs[n]) for n in ("xi0", "REF", "ETA", "gains", "p", "p_ctrl", "h")),
            (("XI", f"closed-loop states after each step ({funcs[step].size1_in(0)} x {codegen.CHUNK})"),
             ("TAU", f"controller torques at the start of each step ({funcs[step].size1_out(1)} x {codegen.CHUNK})"),
             ("Y", f"the plant's F at the start of each step (2 x {codegen.CHUNK})")),
        )
    # the run at the hardware limit: reference and perturbation computed inside the loop, and for
    # the no-slip models the matched closed loop (one parameter vector)
    sig = {"rk4_chunk_matched": "closed_loop_matched"} if D.model.constrained else {"rk4_chunk_signals": "closed_loop"}
    if D.model.has_arm:  # its reference has the gripper's path too: the table path only
        sig = {}
    for name, cl in sig.items():
        nq = funcs["output"].size1_in(0)
        funcs[name] = build_signal_chunk(funcs[cl], funcs["output"], nq, name)
        assembled[name] = {"builder": "signal_chunk", "closed_loop": cl, "output": "output", "nq": nq}
        f_ = funcs[name]
        docs = {**codegen.INPUT_DOC, **({} if D.model.constrained else codegen.FREE_INPUT_DOC),
                "REFC": f"the reference y_d as coefficients ({codegen.SIGNAL_SIZE}): " + codegen.SIGNAL_DOC,
                "ETAC": f"the perturbation eta as coefficients ({codegen.SIGNAL_SIZE}), the same form"}
        specs[name] = codegen.Spec(
            name, specs["rk4_step"].equation,
            f"{codegen.CHUNK} RK4 steps of {cl} in one call, the reference and the perturbation computed "
            "inside from their coefficients (no table); column k of XI is the state after step k+1",
            tuple((f_.name_in(i), docs[f_.name_in(i)]) for i in range(f_.n_in())),
            (("XI", f"closed-loop states after each step ({f_.size1_out(0)} x {codegen.CHUNK})"),
             ("TAU", f"controller torques at the start of each step (2 x {codegen.CHUNK})"),
             ("Y", f"the plant's F at the start of each step (2 x {codegen.CHUNK})"),
             ("YD", f"the reference y_d at the start of each step (2 x {codegen.CHUNK})")),
        )
    entry: dict = {"model": model_name, "description": D.model.description,
                   "params": [str(s_) for s_ in D.model.params], "functions": {}}
    if not D.model.constrained:
        from .contact import ASSUMPTIONS, WHEELS

        entry["state"] = [str(s_) for s_ in D.model.q] + [str(s_) for s_ in D.model.qdot]
        entry["closed_loop_state"] = entry["state"] + ["z1", "z2"]
        entry["constraints"] = None
        entry["wheels"] = [w[0] for w in WHEELS]
        entry["assumptions"] = list(ASSUMPTIONS)
        if D.model.has_arm:
            from . import whole_body

            entry["inputs"] = ["tau_" + {"phi_R": "R", "phi_L": "L"}.get(str(s_), str(s_)) for s_ in D.model.actuated]
            entry["closed_loop_state"] = entry["state"] + list(whole_body.STATE)
            entry["controller_state"] = list(whole_body.STATE)
            entry["controller_params"] = list(whole_body.ARM_CONTROL)
            entry["assumptions"] = list(ASSUMPTIONS[:2]) + list(whole_body.ASSUMPTIONS) + list(ASSUMPTIONS[3:])
    write_functions(model_name, funcs, specs, out, subdir, entry, on_c_source, assembled)
    return entry


def write_all(out: Path, on_c_source: Callable[[str, Path], None] | None = None) -> None:
    """Regenerate ``out`` from scratch (it is emptied first)."""
    out = Path(out)
    if out.exists():
        for child in out.iterdir():
            if child.is_dir():
                shutil.rmtree(child)
            else:
                child.unlink()
    out.mkdir(parents=True, exist_ok=True)
    derive_all_in_parallel(list(MODELS))
    from . import units

    for name in MODELS:  # a model with a dimensionally inconsistent term does not generate
        units.assert_consistent(name)
    from . import docs  # the docs need the whole derivation and the printed equations

    # the docs are independent of the code generation: a forked process writes them meanwhile
    import multiprocessing as mp

    docs_proc = mp.get_context("fork").Process(target=docs.write_docs, args=(out / "docs",), name="derive-docs")
    docs_proc.start()
    try:
        models = {}
        for name in MODELS:
            models[name] = write_model(name, out, "" if name == DEFAULT_MODEL else name, on_c_source)
        components = {"al5a": write_arm(out, on_c_source)}
    finally:
        docs_proc.join()
    if docs_proc.exitcode != 0:
        raise RuntimeError(f"writing {out / 'docs'} failed (exit code {docs_proc.exitcode})")
    (out / "README.md").write_text(md_banner() + "\n" + README_TEXT)
    # generated/ is installed as the package a4wd1_codegen._generated (package data)
    (out / "__init__.py").write_text(banner("#") + '"""Generated functions and docs of a4wd1_codegen (package data)."""\n')

    files = sorted(p for p in out.rglob("*") if p.is_file() and p.name != "manifest.json")
    manifest = {
        "_generated": list(BANNER_LINES),
        "generator": GENERATOR,
        "versions": {"sympy": sp.__version__, "casadi": ca.__version__},
        "inputs_sha256": inputs_hash(),
        "default_model": DEFAULT_MODEL,
        "param_names": [str(s_) for s_ in MODELS[DEFAULT_MODEL].params],
        "param_units": PARAM_UNITS,
        "state": ["x_G", "y_G", "phi_R", "phi_L", "dphi_R", "dphi_L"],
        "closed_loop_state": ["x_G", "y_G", "phi_R", "phi_L", "dphi_R", "dphi_L", "z1", "z2"],
        "gains": list(codegen.GAIN_NAMES),
        "chunk": codegen.CHUNK,
        "storage": "matrix outputs are dense, column-major (CasADi's order)",
        "models": models,
        "components": components,
        "files": {p.relative_to(out).as_posix(): sha256_file(p) for p in files},
    }
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")

README_TEXT = """
# generated/

Everything in this folder is written by `make derive` (`python -m derive --out generated`)
from the SymPy derivation in `derive/`. Do not edit it by hand: CI regenerates it and fails on
any difference (`make check-generated`).

* `casadi/<name>.casadi` — CasADi functions (`casadi.Function.load`), named inputs and outputs.
* `c/a4wd1.c`, `c/a4wd1.h` — the same functions as C99 source from CasADi's code generator,
  each exported as `a4wd1_<model>_<name>` (for example `a4wd1_paper_mass_matrix`), so that all
  models link into one binary.
* The loops `rk4_chunk*` (1000 RK4 steps in one call) are in the C; their CasADi functions are
  assembled by the runtime from the committed `rk4_step*` (or `closed_loop*`) on first use
  (`a4wd1_codegen.loops`; the manifest's `assembled` says from what), as their serialized graphs
  would be tens of MB.
* The derivatives' C (`fwd1_<symbol>`, `adj1_<symbol>`, `jac_<symbol>` and, for the model
  functions, `jac_adj1_<symbol>`, the names `casadi.external` looks up) is generated from the
  committed functions on first use (`load("c", derivatives=True)`) into the runtime's cache.
* `c/<model>/` — the same for the models other than the default.
* `casadi/al5a/`, `c/al5a/` — the AL5A arm's kinematics and fixed-base dynamics (`derive/arm.py`),
  a component beside the models (`manifest.json`: `components`).
* `casadi/mobile_manipulator/`, `c/mobile_manipulator/` — the whole-body model (the skid-steer platform
  with the arm's links as rigid bodies, `derive/whole_body.py`) and its controller.
* `manifest.json` — every function's inputs, outputs, shapes, units, paper equation, size, and
  the SHA-256 of every file here; the runtime refuses files that do not match it.
* `docs/equations.md`, `docs/errata.md` — the derived equations and the paper's errata.
"""
