"""Generate a tree: every model of a registry and its components, the docs and the manifest."""

from __future__ import annotations

import multiprocessing as mp
from pathlib import Path
from typing import Callable

from . import docs, units
from .codegen.banner import banner, md_banner
from .codegen.writer import empty, write_component, write_manifest, write_model
from .core.pipeline import derive_all_in_parallel
from .models import COMPONENTS, MODELS


def write_all(out: Path, models: dict | None = None, components: dict | None = None,
              on_c_source: Callable[[str, Path], None] | None = None) -> None:
    """Regenerate ``out`` from scratch (it is emptied first) with the models ``models`` (name ->
    declaration, the default model first; the registry's by default) and the components
    ``components`` (the registry's by default; none with a registry of one's own).

    ``on_c_source(name, path)`` is called as soon as a C source is written (to start compiling
    it while the rest is generated)."""
    if models is None:
        models = MODELS
        components = COMPONENTS if components is None else components
    elif components is None:
        components = {}
    out = empty(out)
    derive_all_in_parallel(list(models.values()))
    for model in models.values():  # a model with a dimensionally inconsistent term does not generate
        units.assert_consistent(model)
    # the docs are independent of the code generation: a forked process writes them meanwhile
    docs_proc = mp.get_context("fork").Process(target=docs.write_docs, args=(out / "docs", models), name="derive-docs")
    docs_proc.start()
    try:
        default = next(iter(models))
        entries = {}
        for name, model in models.items():
            others = tuple(m for n, m in models.items() if n != name)
            entries[name] = write_model(model, out, "" if name == default else name, others, on_c_source)
        comps = {name: write_component(c, out, on_c_source) for name, c in components.items()}
    finally:
        docs_proc.join()
    if docs_proc.exitcode != 0:
        raise RuntimeError(f"writing {out / 'docs'} failed (exit code {docs_proc.exitcode})")
    (out / "README.md").write_text(md_banner() + "\n" + README_TEXT)
    # generated/ is installed as the package a4wd1_codegen._generated (package data)
    (out / "__init__.py").write_text(banner("#") + '"""Generated functions and docs of a4wd1_codegen (package data)."""\n')
    write_manifest(out, models, default, entries, comps)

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
