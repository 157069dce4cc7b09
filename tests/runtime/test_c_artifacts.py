"""The generated C as other tools use it: prefixed symbols that link into one binary, exact
derivatives through ``casadi.external``, and the CasADi-version rule for the ``.casadi`` files."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from a4wd1_codegen import StaleArtifactError, load
from a4wd1_codegen.artifacts import (
    build_library,
    c_symbol,
    check_casadi_version,
    derivative_objects,
    derivative_plan,
    derivative_source,
    generated_dir,
    manifest,
)
from a4wd1_codegen.c_code import NO_JACOBIAN
from a4wd1_codegen.drive import DriveParams
from a4wd1_codegen.native import NativeFunction
from a4wd1_codegen.params import Params, RigidBodyParams, SkidControllerParams, SkidSteerParams
from a4wd1_codegen.registry import params_class

ROOT = Path(__file__).resolve().parents[2]
MODELS = ("paper", "rigid_body", "skid_steer")
DERIVATIVE_PREFIXES = ("fwd1_", "adj1_", "jac_adj1_", "jac_")
#: one worker builds the derivative libraries (minutes of compiling) while the other runs other tests
pytestmark = pytest.mark.xdist_group("derivatives")


@pytest.mark.slow
def test_every_exported_symbol_names_the_project_and_the_model():
    man = manifest()
    for model in MODELS:
        entry = man["models"][model]
        assert entry["c_prefix"] == f"a4wd1_{model}_"
        kept = derivative_plan(model)["kept"]
        assert set(kept) == set(entry["functions"])
        for name, meta in entry["functions"].items():
            assert meta["c_symbol"] == f"a4wd1_{model}_{name}"
            assert kept[name]
            for d in kept[name]:
                assert d.startswith(DERIVATIVE_PREFIXES) and d.endswith(meta["c_symbol"]), d


@pytest.fixture(scope="module")
def one_library(tmp_path_factory):
    """Every model's functions and derivatives linked into one shared library: the functions' C
    compiled at -O0 and the derivatives' objects, every file of them, those the derivative
    libraries link (compiled once, cached; the link is what is tested: a duplicate global symbol
    among any of the files fails it)."""
    gen = generated_dir()
    man = manifest()
    sources = [p for m in MODELS for p in (gen / man["models"][m]["c_source"], *derivative_objects(m))]
    assert all(len(derivative_source(m)[0]) == len(derivative_objects(m)) > 1 for m in MODELS)  # split into files
    out = tmp_path_factory.mktemp("onelib") / "liball.so"
    return build_library(sources, out, ("-O0", "-std=c99", "-fPIC", "-shared"))


@pytest.mark.slow
def test_all_models_link_into_one_library_and_each_prefixed_function_runs(one_library):
    import ctypes

    lib = ctypes.CDLL(str(one_library))
    q = np.array([0.3, -0.2, 0.4, 1.1, -0.7])
    for model in MODELS:
        p = params_class(model).paper().as_vector()
        nq = 5 if model == "skid_steer" else 4
        f = NativeFunction(lib, "mass_matrix", c_symbol(model, "mass_matrix"))
        M = np.zeros((nq, nq))
        f([q[:nq].copy(), p], [M])
        want = np.asarray(load("casadi", model=model).mass_matrix(q[:nq], p))
        np.testing.assert_allclose(M.T, want, rtol=1e-13, atol=1e-15)
    if shutil.which("nm"):
        syms = subprocess.run(["nm", "-D", "--defined-only", str(one_library)], capture_output=True, text=True,
                              check=True).stdout.split()
        exported = [s for s in syms[2::3] if not s.startswith("_")]
        assert exported
        bad = [s for s in exported if not any(s.removeprefix(d).startswith(f"a4wd1_{m}_")
                                              for m in MODELS for d in ("", *DERIVATIVE_PREFIXES))]
        assert not bad, bad[:10]


#: the controllers' parameter presets by the length of their vector
CONTROLLER_PRESETS = {9: Params.paper, 11: RigidBodyParams.paper, 13: SkidSteerParams.paper, 20: SkidControllerParams.paper}


def _sample(f: ca.Function, model: str, rng: np.random.Generator) -> list[ca.DM]:
    """Finite inputs for every input of ``f``: the model's preset for ``p``, a short step for
    ``h`` (1000 chunk steps stay bounded), and values in [0.5, 1.5] for the rest, including the
    nominal outputs and seeds of a derivative function."""
    args = []
    for k in range(f.n_in()):
        name, sp = f.name_in(k), f.sparsity_in(k)
        if name == "p":
            val = params_class(model).paper().as_vector()
        elif name == "p_ctrl" and sp.nnz() in CONTROLLER_PRESETS:  # a controller's model: a robot, not noise
            val = CONTROLLER_PRESETS[sp.nnz()]().as_vector()
        elif name == "pd":
            val = DriveParams.a4wd1().as_vector()
        elif name == "h":
            val = np.array([1e-5])
        else:
            val = rng.uniform(0.5, 1.5, sp.nnz())
        args.append(ca.DM(sp, val))
    return args


def _compare(d_c: ca.Function, d_vm: ca.Function, model: str, rng: np.random.Generator,
             generated: bool = True) -> None:
    """``d_c`` equals ``d_vm`` on one draw of inputs; ``generated``: ``d_c`` is the generated
    derivative itself, not one CasADi assembled from others."""
    if generated:
        assert d_c.class_name() == "External", d_c  # the generated derivative, not a fallback
    args = _sample(d_vm, model, rng)
    got, want = d_c.call(args), d_vm.call(args)
    for g, w in zip(got, want):
        g, w = np.asarray(ca.densify(g)), np.asarray(ca.densify(w))
        assert np.isfinite(w).all()
        np.testing.assert_allclose(g, w, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(w).max()), err_msg=d_c.name())


@pytest.fixture(scope="module")
def c_with_derivatives():
    with ThreadPoolExecutor(len(MODELS)) as pool:  # the first build takes tens of seconds each
        return dict(zip(MODELS, pool.map(lambda m: load("c", model=m, derivatives=True), MODELS)))


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS)
def test_generated_c_derivatives_equal_the_vms(model, c_with_derivatives):
    C, VM = c_with_derivatives[model], load("casadi", model=model)
    kept = derivative_plan(model)["kept"]
    n_hess = 0
    for name in C:
        rng = np.random.default_rng([15, zlib.crc32(name.encode())])  # each function its own draws
        fc, fv = C[name], VM[name]
        derivs = set(kept[name])
        _compare(fc.forward(1), fv.forward(1), model, rng)
        _compare(fc.reverse(1), fv.reverse(1), model, rng)
        if f"jac_{c_symbol(model, name)}" in derivs:
            _compare(fc.jacobian(), fv.jacobian(), model, rng)
        else:
            # only chunks go without, another model's controller on this plant, and the estimator's
            # updates: their Jacobian with respect to the covariance (196 entries in, 196 out) is
            # beyond the budget
            cross = name.startswith(NO_JACOBIAN)
            assert name.endswith("_chunk") or "_chunk_" in name or name.startswith("ekf_update") or cross, name
            if cross:  # assembled by CasADi from the directional derivatives, exactly
                _compare(fc.jacobian(), fv.jacobian(), model, rng, generated=False)
        if f"jac_adj1_{c_symbol(model, name)}" in derivs:
            _compare(fc.reverse(1).jacobian(), fv.reverse(1).jacobian(), model, rng)
            n_hess += 1
    assert n_hess >= 5  # the model functions have exact second derivatives


@pytest.mark.slow
def test_without_derivatives_the_c_evaluates_but_refuses_to_differentiate():
    f = load("c").output
    assert np.asarray(f(np.zeros(4), params_class("paper").paper().as_vector())).shape == (2, 1)
    with pytest.raises(RuntimeError, match="a4wd1_paper_output"):
        f.jacobian()


def test_casadi_older_than_the_manifest_is_refused_with_the_way_out(tmp_path, monkeypatch):
    from a4wd1_codegen import artifacts

    monkeypatch.setattr(artifacts.ca, "__version__", "3.7.2")
    with pytest.raises(StaleArtifactError) as err:
        check_casadi_version()
    msg = str(err.value)
    want = manifest()["versions"]["casadi"]
    assert f"written by CasADi {want}" in msg and "CasADi 3.7.2 cannot read them" in msg
    assert "backend='c'" in msg and f"casadi=={want}" in msg
    monkeypatch.setattr(artifacts.ca, "__version__", "3.10.0")  # newer reads older files: no refusal
    check_casadi_version()
    monkeypatch.setattr(artifacts.ca, "__version__", want)
    check_casadi_version()


@pytest.mark.slow
def test_under_casadi_3_7_the_c_backend_works_and_casadi_files_are_refused(tmp_path, c_with_derivatives):
    """Installs CasADi 3.7.2 (no dependencies) into a folder put first on the path, and runs
    ``tests/tools/casadi_compat.py`` with it; its values must equal the pinned CasADi's."""
    target = tmp_path / "casadi37"
    inst = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target),
                           "casadi==3.7.2"], capture_output=True, text=True)
    assert inst.returncode == 0, inst.stderr[-2000:]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(target), str(ROOT / "src")])}  # this tree's runtime
    run = subprocess.run([sys.executable, str(ROOT / "tests" / "tools" / "casadi_compat.py")], capture_output=True,
                         text=True, env=env)
    assert run.returncode == 0, run.stderr[-2000:]
    old = json.loads(run.stdout)
    assert old["casadi"] == "3.7.2"
    assert old["refusal"] and "cannot read them" in old["refusal"] and "backend='c'" in old["refusal"]
    for model in ("paper", "skid_steer"):
        F = c_with_derivatives[model]
        p = params_class(model).paper().as_vector()
        n = F.forward_dynamics.size1_in(0)
        x, tau = np.linspace(0.1, 0.9, n), np.array([0.05, -0.02])
        np.testing.assert_allclose(old[model]["xdot"], np.asarray(F.forward_dynamics(x, tau, p)).ravel(), rtol=1e-14)
        J = np.asarray(load("casadi", model=model).forward_dynamics.jacobian()(x, tau, p, np.zeros(n))[0])
        np.testing.assert_allclose(old[model]["jac_x"], J, rtol=1e-10, atol=1e-12)
    from a4wd1_codegen import simulate

    np.testing.assert_allclose(old["test2_final_e"], simulate("test2", duration=1.0, backend="c").e[-1], rtol=1e-12)
