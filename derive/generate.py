"""Generate a tree: every model of a registry and its components, the docs and the manifest."""

from __future__ import annotations

import multiprocessing as mp
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from . import docs, units
from .codegen.banner import banner, md_banner
from .codegen.writer import empty, write_component, write_manifest, write_model
from .core.pipeline import derive_all_in_parallel
from .models import COMPONENTS, MODELS


class _Forked:
    """``fn()`` in a forked process (it inherits every derivation made so far); ``result()``
    waits for its return value (raising what it raised)."""

    def __init__(self, fn: Callable[[], Any], name: str):
        self._recv, send = mp.get_context("fork").Pipe(duplex=False)

        def run() -> None:
            try:
                send.send((True, fn()))
            except BaseException:
                send.send((False, traceback.format_exc()))
            finally:
                send.close()

        self.name = name
        self._proc = mp.get_context("fork").Process(target=run, name=f"derive-{name}")
        self._proc.start()
        send.close()

    def wait(self) -> None:
        """Wait for the process, whatever it returns."""
        self._proc.join()
        self._recv.close()

    def result(self) -> Any:
        try:
            ok, value = self._recv.recv()
        except EOFError:
            ok, value = False, "the process ended without a result"
        self._proc.join()
        if not ok:
            raise RuntimeError(f"derive: {self.name} failed:\n{value}")
        return value


def write_all(out: Path, models: dict | None = None, components: dict | None = None,
              on_c_source: Callable[[str, Path], None] | None = None) -> None:
    """Regenerate ``out`` from scratch (it is emptied first) with the models ``models`` (name ->
    declaration, the default model first; the registry's by default) and the components
    ``components`` (the registry's by default; none with a registry of one's own).

    Each component, each model's functions and the docs are written by a process of their own
    (forked once the derivations they need are made). ``on_c_source(name, path)`` is called with
    each C source as soon as it is written (to start compiling it while the rest is generated)."""
    if models is None:
        models = MODELS
        components = COMPONENTS if components is None else components
    elif components is None:
        components = {}
    out = empty(out)
    sources: list[tuple[str, Path]] = []

    def collect(name: str, path: Path) -> None:
        sources.append((name, path))

    def written(job: _Forked) -> dict:
        entry, c_sources = job.result()
        for name, path in c_sources:
            if on_c_source is not None:
                on_c_source(name, path)
        return entry

    def writing(write: Callable[..., dict], *args) -> Callable[[], tuple[dict, list]]:
        def run() -> tuple[dict, list]:
            sources.clear()
            return write(*args, collect), list(sources)
        return run

    # a component needs no derivation: it is written while the models are derived
    comp_jobs = {name: _Forked(writing(write_component, c, out), name) for name, c in components.items()}
    try:
        derive_all_in_parallel(list(models.values()))
        for model in models.values():  # a model with a dimensionally inconsistent term does not generate
            units.assert_consistent(model)
    except BaseException:
        for job in comp_jobs.values():
            job.wait()
        raise
    default = next(iter(models))
    jobs = {}
    # the largest first: the processes share the machine's cores
    for name, model in sorted(models.items(), key=lambda kv: -len(kv[1].q) * len(kv[1].params)):
        others = tuple(m for n, m in models.items() if n != name)
        jobs[name] = _Forked(writing(write_model, model, out, "" if name == default else name, others), name)
    docs_job = _Forked(lambda: docs.write_docs(out / "docs", models), "docs")
    entries = {name: written(jobs[name]) for name in models}
    comps = {name: written(job) for name, job in comp_jobs.items()}
    docs_job.result()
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
* `casadi/al5a/`, `c/al5a/` — the AL5A arm's kinematics and fixed-base dynamics (`derive/models/al5a/`),
  a component beside the models (`manifest.json`: `components`).
* `casadi/mobile_manipulator/`, `c/mobile_manipulator/` — the whole-body model (the skid-steer platform
  with the arm's links as rigid bodies, `derive/models/mobile_manipulator/`) and its controller.
* `manifest.json` — every function's inputs, outputs, shapes, units, paper equation, size, and
  the SHA-256 of every file here; the runtime refuses files that do not match it.
* `docs/equations.md`, `docs/errata.md` — the derived equations and the paper's errata.
"""
