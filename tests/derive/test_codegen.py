"""Generated functions: contract, agreement SymPy / CasADi VM / compiled C, finite differences,
C warnings, sizes."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import mpmath
import numpy as np
import pytest
import sympy as sp

from a4wd1_codegen import Params
from a4wd1_codegen.artifacts import generated_dir, manifest
from derive.core import symbols as s
from derive.models.paper import constraints as kin

ROOT = Path(__file__).resolve().parents[2]
RTOL = 1e-12

X = list(s.q) + list(s.delta)
P = list(s.PARAMS)
Q5 = list(s.q5_G)

CONTRACT = {  # name: (inputs, rows of output 0, cols)
    "kinetic_energy": (["q", "qdot", "p"], 1, 1),
    "mass_matrix": (["q", "p"], 4, 4),
    "coriolis": (["q", "qdot", "p"], 4, 1),
    "constraint_matrix": (["q", "p"], 2, 4),
    "null_space": (["q", "p"], 4, 2),
    "reduced_inertia": (["q", "p"], 2, 2),
    "forward_dynamics": (["x", "tau", "p"], 6, 1),
    "output": (["q", "p"], 2, 1),
    "decoupling_matrix": (["q", "p"], 2, 2),
    "decoupling_matrix_dot": (["q", "delta", "p"], 2, 2),
    "torque_law": (["x", "v", "p"], 2, 1),
}


def _sympy_reference(D):
    """name -> (sympy matrix, input symbol groups) for every function that has a SymPy twin."""
    dd = D.xdot[4:, 0]
    lam = D.lam.xreplace({s.ddphi_R: dd[0], s.ddphi_L: dd[1]})
    return {
        "kinetic_energy": (sp.Matrix([D.K]), ["q", "qdot", "p"]),
        "mass_matrix": (D.M, ["q", "p"]),
        "coriolis": (D.C, ["q", "qdot", "p"]),
        "constraint_matrix": (D.A, ["q", "p"]),
        "null_space": (D.S, ["q", "p"]),
        "reduced_inertia": (D.SMS, ["q", "p"]),
        "forward_dynamics": (D.xdot, ["x", "tau", "p"]),
        "output": (D.h, ["q", "p"]),
        "decoupling_matrix": (D.Phi, ["q", "p"]),
        "decoupling_matrix_dot": (D.Phi_dot, ["q", "delta", "p"]),
        "torque_law": (D.torque, ["x", "v", "p"]),
        "wheel_kinematics": (kin.wheel_kinematics() * s.delta, ["delta", "p"]),
        "body_kinematics": (kin.body_kinematics() * s.delta, ["q", "delta", "p"]),
        "front_point_kinematics": (kin.front_point_kinematics() * s.delta, ["q", "delta", "p"]),
        "constraint_matrix_5": (kin.constraint_matrix_5(), ["q5", "p"]),
        "constraint_forces": (lam, ["x", "tau", "p"]),
    }


GROUPS = {"q": list(s.q), "qdot": list(s.qdot), "delta": list(s.delta), "x": X, "tau": list(s.tau),
          "v": list(s.v), "p": P, "q5": Q5}


def _lambdify(expr, groups, params=P):
    """The SymPy expression evaluated in 40-digit arithmetic: an exact reference."""
    e = expr if "q5" in groups else expr.xreplace({s.theta: s.theta_of_q})
    f = sp.lambdify([params if g == "p" else GROUPS[g] for g in groups], e, modules="mpmath")

    def ref(*args):
        with mpmath.workdps(40):
            out = f(*[[mpmath.mpf(float(v)) for v in a] for a in args])
            return np.array(sp.Matrix(out).tolist(), dtype=float) if not np.isscalar(out) else np.array([[float(out)]])
    return ref


def _args(sample, groups):
    vals = {"q": sample["q"], "qdot": sample["qdot"], "delta": sample["delta"], "tau": sample["tau"],
            "v": sample["v"], "p": sample["p"],
            "x": np.concatenate([sample["q"], sample["delta"]]),
            "q5": np.array([sample["q"][0], sample["q"][1], sample["qdot"][0], sample["q"][2], sample["q"][3]])}
    return [vals[g] for g in groups]


def _relerr(a, b):
    a, b = np.asarray(a, float).reshape(-1, order="F"), np.asarray(b, float).reshape(-1, order="F")
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300) if np.any(b) else np.max(np.abs(a))


def test_contract_signatures(vm):
    for name, (inputs, rows, cols) in CONTRACT.items():
        f = vm[name]
        assert f.name() == name
        assert [f.name_in(i) for i in range(f.n_in())] == inputs
        assert (f.size1_out(0), f.size2_out(0)) == (rows, cols)


@pytest.fixture(scope="module")
def models():
    """model name -> (derivation, VM functions, C functions, parameter symbols, sample parameters)."""
    import a4wd1_codegen as a4
    from a4wd1_codegen.params import RigidBodyParams
    from derive.models import derive

    rng = np.random.default_rng(11)
    base = RigidBodyParams.paper().as_vector()
    rigid_p = []
    while len(rigid_p) < 200:
        f = rng.uniform(0.5, 1.5, base.size)
        try:
            rigid_p.append(RigidBodyParams.from_vector(base * f).as_vector())
        except a4.InputError:
            continue
    return {"rigid_body": (derive("rigid_body"), a4.load("casadi", model="rigid_body"), a4.load("c", model="rigid_body"),
                           list(s.PARAMS_RIGID), rigid_p)}


@pytest.mark.parametrize("model", ["paper", "rigid_body"])
@pytest.mark.parametrize("name", [
    "kinetic_energy", "mass_matrix", "coriolis", "constraint_matrix", "null_space", "reduced_inertia",
    "forward_dynamics", "output", "decoupling_matrix", "decoupling_matrix_dot", "torque_law",
    "wheel_kinematics", "body_kinematics", "front_point_kinematics", "constraint_matrix_5", "constraint_forces"])
def test_sympy_vm_c_agree(name, model, D, vm, cfn, samples, models):
    params, plist = P, None
    if model != "paper":
        D, vm, cfn, params, plist = models[model]
    expr, groups = _sympy_reference(D)[name]
    ref = _lambdify(expr, groups, params)
    worst_vm = worst_c = 0.0
    for k, smp in enumerate(samples):
        if plist is not None:
            smp = {**smp, "p": plist[k]}
        args = _args(smp, groups)
        want = np.asarray(ref(*args), dtype=float)
        got_vm = np.asarray(vm[name](*args))
        got_c = np.asarray(cfn[name](*args))
        assert got_vm.shape == want.shape
        worst_vm = max(worst_vm, _relerr(got_vm, want))
        worst_c = max(worst_c, _relerr(got_c, got_vm))
    assert worst_vm <= RTOL, f"{name}: SymPy vs CasADi VM relative error {worst_vm:.3g}"
    assert worst_c <= RTOL, f"{name}: CasADi VM vs C relative error {worst_c:.3g}"


def _npid_sympy():
    e, ed, z, ydd = (sp.Matrix(sp.symbols(f"{n}1 {n}2", real=True)) for n in ("e", "ed", "z", "ydd"))
    g = sp.Matrix(sp.symbols("kp1 kp2 kd1 kd2 ki1 ki2 g1 g2", real=True))
    v = sp.Matrix([ydd[i] - g[i] * e[i] - g[2 + i] * ed[i] - g[4 + i] * z[i] for i in range(2)])
    zd = sp.Matrix([sp.atan(g[6 + i] * e[i]) for i in range(2)])
    return sp.lambdify([list(e), list(ed), list(z), list(ydd), list(g)], [v, zd], modules="numpy")


def test_npid_agrees(vm, cfn):
    ref = _npid_sympy()
    rng = np.random.default_rng(62)
    for _ in range(200):
        args = [rng.uniform(-1, 1, 2) for _ in range(4)] + [rng.uniform(0.1, 6, 8)]
        v_ref, zd_ref = (np.asarray(a, float).reshape(-1) for a in ref(*args))
        for F in (vm, cfn):
            v, zd = (np.asarray(a).reshape(-1) for a in F["npid"](*args))
            assert _relerr(v, v_ref) <= RTOL and _relerr(zd, zd_ref) <= RTOL


def test_closed_loop_is_the_composition(vm, cfn, samples):
    """closed_loop = forward_dynamics(torque_law(npid(...)) + eta torque), on both backends."""
    rng = np.random.default_rng(63)
    for smp in samples:
        p = smp["p"]
        x = np.concatenate([smp["q"], smp["delta"]])
        z = rng.uniform(-1, 1, 2)
        ref = rng.uniform(-1, 1, 6)
        g = rng.uniform(0.5, 5, 8)
        y = np.asarray(vm.output(x[:4], p)).reshape(-1)
        ydot = np.asarray(vm.decoupling_matrix(x[:4], p)) @ x[4:]
        v, zd = (np.asarray(a).reshape(-1) for a in vm.npid(y - ref[:2], ydot - ref[2:4], z, ref[4:], g))
        tau = np.asarray(vm.torque_law(x, v, p)).reshape(-1)
        want = np.concatenate([np.asarray(vm.forward_dynamics(x, tau, p)).reshape(-1), zd])
        for F in (vm, cfn):
            got, tq = (np.asarray(a).reshape(-1) for a in F.closed_loop(np.concatenate([x, z]), ref, np.zeros(2), g, p, p))
            assert _relerr(got, want) <= 1e-11
            assert _relerr(tq, tau) <= 1e-11


def test_eta_adds_to_the_output_acceleration(vm, samples):
    """With eta, yddot = v + eta exactly (eq. 63) when the controller's model is the plant."""
    for smp in samples[:50]:
        p = smp["p"]
        xi = np.concatenate([smp["q"], smp["delta"], np.zeros(2)])
        ref = np.zeros(6)
        g = np.array([2, 2, 5, 5, 3, 3, 2, 2.0])
        eta = smp["v"]
        d0 = np.asarray(vm.closed_loop(xi, ref, np.zeros(2), g, p, p)[0]).reshape(-1)
        d1 = np.asarray(vm.closed_loop(xi, ref, eta, g, p, p)[0]).reshape(-1)
        Phi = np.asarray(vm.decoupling_matrix(xi[:4], p))
        assert np.allclose(Phi @ (d1[4:6] - d0[4:6]), eta, rtol=1e-10, atol=1e-12)


def test_phi_dot_by_finite_differences(vm, samples):
    for smp in samples[:100]:
        q, dl, p = smp["q"], smp["delta"], smp["p"]
        qdot = np.asarray(vm.null_space(q, p)) @ dl
        h = 1e-6
        fd = (np.asarray(vm.decoupling_matrix(q + h * qdot, p)) - np.asarray(vm.decoupling_matrix(q - h * qdot, p))) / (2 * h)
        an = np.asarray(vm.decoupling_matrix_dot(q, dl, p))
        assert np.allclose(fd, an, rtol=1e-6, atol=1e-7 * max(1, np.abs(an).max()))


def test_closed_loop_linearises_by_finite_differences(vm, samples):
    """Integrate forward_dynamics under torque_law with a constant v: y(t) = y0 + ydot0 t + v t^2/2."""
    for smp in samples[:10]:
        p = smp["p"]
        x = np.concatenate([smp["q"], smp["delta"] * 0.1])
        v = smp["v"]

        def f(xx):
            return np.asarray(vm.forward_dynamics(xx, vm.torque_law(xx, v, p), p)).reshape(-1)

        y0 = np.asarray(vm.output(x[:4], p)).reshape(-1)
        yd0 = np.asarray(vm.decoupling_matrix(x[:4], p)) @ x[4:]
        h, T = 1e-3, 0.2
        xx = x.copy()
        for _ in range(int(round(T / h))):
            k1 = f(xx); k2 = f(xx + h / 2 * k1); k3 = f(xx + h / 2 * k2); k4 = f(xx + h * k3)
            xx = xx + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        y = np.asarray(vm.output(xx[:4], p)).reshape(-1)
        assert np.allclose(y, y0 + yd0 * T + 0.5 * v * T**2, atol=1e-9), (y, y0 + yd0 * T + 0.5 * v * T**2)


def test_rk4_step_matches_classical_rk4(vm, cfn):
    rng = np.random.default_rng(4)
    p = Params.paper().as_vector()
    g = np.array([2, 2, 5, 5, 3, 3, 2, 2.0])
    for _ in range(200):
        xi = np.concatenate([rng.uniform(-1, 1, 4), rng.uniform(-3, 3, 2), rng.uniform(-0.1, 0.1, 2)])
        ref3 = rng.uniform(-1, 1, 18)
        eta3 = rng.uniform(-1, 1, 6)
        h = 0.01

        def f(x, k):
            return np.asarray(vm.closed_loop(x, ref3[6 * k:6 * k + 6], eta3[2 * k:2 * k + 2], g, p, p)[0]).reshape(-1)

        k1 = f(xi, 0); k2 = f(xi + h / 2 * k1, 1); k3 = f(xi + h / 2 * k2, 1); k4 = f(xi + h * k3, 2)
        want = xi + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        tau_want = np.asarray(vm.closed_loop(xi, ref3[:6], eta3[:2], g, p, p)[1]).reshape(-1)
        y_want = np.asarray(vm.output(xi[:4], p)).reshape(-1)
        for F in (vm, cfn):
            got, tau, y = (np.asarray(a).reshape(-1) for a in F.rk4_step(xi, ref3, eta3, g, p, p, h))
            assert _relerr(got, want) <= 1e-12
            assert _relerr(tau, tau_want) <= 1e-12 and _relerr(y, y_want) <= 1e-12


def test_closed_loop_size_is_near_minimal():
    fn = manifest()["models"]["paper"]["functions"]
    assert fn["closed_loop"]["n_instructions"] < 600
    assert fn["torque_law"]["n_instructions"] < 300


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_c_compiles_without_warnings_except_unused_parameters(tmp_path):
    """CasADi's uniform calling convention passes (arg, res, iw, w, mem) to every function,
    used or not: -Wunused-parameter is the only warning, and it is explained by that."""
    src = generated_dir() / "c" / "a4wd1.c"
    strict = subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Wno-unused-parameter", "-pedantic",
                             "-Werror", "-O2", "-c", str(src), "-o", str(tmp_path / "a.o")],
                            capture_output=True, text=True)
    assert strict.returncode == 0, strict.stderr
    loose = subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-O2", "-c", str(src), "-o", str(tmp_path / "b.o")],
                           capture_output=True, text=True)
    kinds = {line.rsplit("[", 1)[-1].rstrip("]") for line in loose.stderr.splitlines() if "warning:" in line}
    assert kinds <= {"-Wunused-parameter"}, kinds


@pytest.mark.parametrize("model", ["paper", "rigid_body"])
def test_rk4_chunk_equals_repeated_rk4_step(model):
    """The chunk lifts the parameter-only work out of the loop; it must still be the same steps."""
    import a4wd1_codegen as a4
    from a4wd1_codegen.registry import params_class

    F = a4.load("c", model=model)
    chunk = F.rk4_chunk
    n = chunk.size2_in(1)
    rng = np.random.default_rng(7)
    p = params_class(model).paper().as_vector()
    g = np.array([6, 6, 3, 3, 2, 2, 3, 3.0])
    REF = rng.uniform(-1, 1, (18, n)) * 0.1
    ETA = rng.uniform(-1, 1, (6, n))
    xi = np.concatenate([rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 2), [0.0, 0.0]])
    X, TAU, Y = (np.asarray(a) for a in chunk(xi, REF, ETA, g, p, p, 1e-3))
    for k in range(n):
        xn, tau, y = (np.asarray(a).reshape(-1) for a in F.rk4_step(xi, REF[:, k], ETA[:, k], g, p, p, 1e-3))
        assert np.allclose(TAU[:, k], tau, rtol=1e-12, atol=1e-15) and np.allclose(Y[:, k], y, rtol=1e-12, atol=1e-15)
        xi = xn
        assert np.allclose(X[:, k], xi, rtol=1e-11, atol=1e-13), k
