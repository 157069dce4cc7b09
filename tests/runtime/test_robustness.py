"""Robustness: bad input refused clearly, failed runs stopped with time and cause, stale or corrupted
artifacts refused, and properties of the generated code across the parameter space (Hypothesis)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import a4wd1_codegen as a4
from a4wd1_codegen import InputError, Params, SimulationError, SkidSteerParams, StaleArtifactError
from a4wd1_codegen.artifacts import _load, _read_manifest, generated_dir
from a4wd1_codegen.scenarios import SCENARIOS
from a4wd1_codegen.signals import Ellipse, FunctionPerturbation, FunctionTrajectory, Line

ROOT = Path(__file__).resolve().parents[2]


# --- bad input --------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, words", [
    ({"duration": "abc"}, "duration = 'abc': must be a real number"),
    ({"duration": -1.0}, "duration = -1.0"),
    ({"dt": float("nan")}, "dt = nan"),
    ({"duration": 1.0, "dt": 2.0}, "longer than the duration"),
    ({"method": "euler"}, "unknown method 'euler'"),
    ({"backend": "fpga"}, "unknown backend 'fpga'"),
    ({"tau_limit": 0.0}, "tau_limit = 0.0"),
])
def test_simulate_refuses_bad_arguments(kwargs, words):
    with pytest.raises(InputError) as exc:
        a4.simulate("test2", **kwargs)
    assert words in str(exc.value)


def test_unknown_names():
    with pytest.raises(InputError, match="unknown scenario 'test9'"):
        a4.simulate("test9")
    with pytest.raises(InputError, match="unknown model 'tricycle'"):
        a4.load("casadi", model="tricycle")
    with pytest.raises(InputError, match=r"unknown parameter name\(s\) mass"):
        Params.paper().replace(mass=1.0)


@pytest.mark.parametrize("changes, words", [
    ({"m_c": -0.5}, "m_c = -0.5: must be > 0"),
    ({"I_w": 0.0}, "I_w = 0.0: must be > 0"),
    ({"r": float("inf")}, "r = inf: must be finite"),
    ({"f_G": 0.0}, "f_G = 0.0: makes the decoupling matrix Phi singular"),
    ({"m_m": -1.0}, "m_m = -1.0: must be >= 0"),
    ({"d": 3.0, "I_c": 1e-6, "I_w": 1e-7}, "indefinite mass matrix"),
    ({"L": "wide"}, "L = 'wide': must be a real number"),
    ({"m_w": True}, "must be a real number"),
])
def test_params_validation(changes, words):
    with pytest.raises(InputError) as exc:
        Params.paper().replace(**changes)
    assert words in str(exc.value)


def test_mass_centre_behind_g():
    """d < 0 (the platform's mass centre behind G) is a real robot's; the parallel-axis rule and
    the axles still bound it."""
    p = SkidSteerParams.paper().replace(d=-0.02)
    assert p.d == -0.02 and p.mass_centre_offset < SkidSteerParams.paper().mass_centre_offset
    with pytest.raises(InputError, match="parallel-axis"):
        p.replace(I_c=0.5 * p.m_c * p.d**2)
    with pytest.raises(InputError, match="beyond the axles"):
        p.replace(d=-0.8, I_c=1.0)


def test_params_vector_shape():
    with pytest.raises(InputError, match=r"shape \(8,\): expected \(9,\)"):
        Params.from_vector(np.ones(8))


def test_signal_definitions_are_validated():
    with pytest.raises(InputError, match="ellipse period"):
        Ellipse(period=0.0)
    with pytest.raises(InputError, match="line velocity = \\[0, 0\\]"):
        Line(velocity=(0.0, 0.0))
    bad = FunctionTrajectory(lambda t: (np.zeros((t.size, 2)), np.zeros((t.size, 3)), np.zeros((t.size, 2))), "bad")
    with pytest.raises(InputError, match="dy_d has shape"):
        a4.simulate(SCENARIOS["test2"].with_(trajectory=bad), duration=0.5)
    nan = FunctionTrajectory(lambda t: (np.full((t.size, 2), np.nan),) * 3, "nan")
    with pytest.raises(InputError, match="not finite"):
        a4.simulate(SCENARIOS["test2"].with_(trajectory=nan), duration=0.5)
    loud = FunctionPerturbation(lambda t: np.full((t.size, 2), 5.0), bound=3.0, name="loud")
    with pytest.raises(InputError, match="reaches \\|eta\\| = 5 > bound 3"):
        a4.simulate(SCENARIOS["test2"].with_(perturbation=loud), duration=0.5)
    with pytest.raises(InputError, match="needs a built-in trajectory"):
        a4.simulate(SCENARIOS["test2"].with_(trajectory=FunctionTrajectory(Ellipse())), duration=0.5, method="cvodes")


# --- failures during a run ---------------------------------------------------------------------
def test_unstable_run_stops_with_time_and_cause():
    scn = SCENARIOS["test2"].with_(gains=a4.Gains(k_p=1e5, k_d=1e3, k_i=1, gamma=1))
    with pytest.raises(SimulationError) as exc:
        a4.simulate(scn, duration=5.0, dt=0.01, tau_limit=1e3)
    msg = str(exc.value)
    assert "at t = " in msg and ("non-finite" in msg or "runaway torque" in msg)


def test_runaway_torque_reported():
    with pytest.raises(SimulationError, match=r"runaway torque \|tau\| = .* N m > 0.001 N m at t = 0 s"):
        a4.simulate("test4", duration=1.0, tau_limit=1e-3)


def test_cli_failed_run_exits_1_without_traceback(tmp_path):
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    res = subprocess.run([sys.executable, "-m", "a4wd1_codegen", "simulate", "--scenario", "test4", "--duration", "1",
                          "--params", str(empty)], capture_output=True, text=True)
    assert res.returncode == 2 and "needs a [robot] table" in res.stderr and "Traceback" not in res.stderr
    res = subprocess.run([sys.executable, "-m", "a4wd1_codegen", "simulate", "--params", os.devnull],
                         capture_output=True, text=True)  # a device is not a parameter file, even an empty one
    assert res.returncode == 2 and "a character device, not a regular file" in res.stderr


def test_no_half_written_files(tmp_path):
    res = a4.simulate("test2", duration=0.5)
    target = tmp_path / "out.csv"
    target.write_text("old\n")

    class Boom(Exception):
        pass

    from a4wd1_codegen import iohelpers

    def failing(tmp: str) -> None:
        Path(tmp).write_text("half")
        raise Boom()

    with pytest.raises(Boom):
        iohelpers.atomic_write(target, failing)
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]
    res.to_csv(str(target))
    assert target.read_text().startswith("t,x_G")


# --- artifacts ---------------------------------------------------------------------------------
@pytest.fixture
def gen_copy(tmp_path, monkeypatch):
    dst = tmp_path / "generated"
    shutil.copytree(generated_dir(), dst, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setenv("A4WD1_GENERATED", str(dst))
    monkeypatch.setenv("A4WD1_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("A4WD1_CFLAGS", "-O0")  # what is tried is the cache's rules: a quicker build
    _load.cache_clear()
    _read_manifest.cache_clear()
    yield dst
    _load.cache_clear()
    _read_manifest.cache_clear()


def test_corrupted_casadi_file_is_refused(gen_copy):
    path = gen_copy / "casadi" / "mass_matrix.casadi"
    path.write_bytes(path.read_bytes()[:-10] + b"0123456789")
    with pytest.raises(StaleArtifactError, match="does not match the manifest .* run `make derive`"):
        a4.load("casadi")


def test_edited_c_source_is_refused(gen_copy):
    path = gen_copy / "c" / "a4wd1.c"
    path.write_text(path.read_text() + "\n/* tweak */\n")
    with pytest.raises(StaleArtifactError, match="a4wd1.c does not match the manifest"):
        a4.load("c")


def test_missing_file_and_manifest(gen_copy):
    (gen_copy / "casadi" / "output.casadi").unlink()
    with pytest.raises(StaleArtifactError, match="output.casadi is missing"):
        a4.load("casadi")
    (gen_copy / "manifest.json").unlink()
    _read_manifest.cache_clear()
    with pytest.raises(StaleArtifactError, match="no generated manifest"):
        a4.load("casadi")


def test_missing_compiled_library_is_rebuilt(gen_copy, tmp_path):
    F = a4.load("c")
    lib = next((tmp_path / "cache").glob("*.so"))
    lib.unlink()
    _load.cache_clear()
    F2 = a4.load("c")  # rebuilds instead of crashing inside C
    assert lib.exists()
    q, p = np.zeros(4), Params.paper().as_vector()
    assert np.array_equal(np.asarray(F.mass_matrix(q, p)), np.asarray(F2.mass_matrix(q, p)))


# --- properties across the parameter space (Hypothesis) ------------------------------------------
FACTOR = st.floats(0.3, 3.0)
ANGLE = st.floats(-50.0, 50.0)
RATE = st.floats(-20.0, 20.0)


@st.composite
def states(draw):
    base = Params.paper().as_vector()
    factors = np.array([draw(FACTOR) for _ in range(9)])
    p = base * factors
    p[2] *= draw(st.sampled_from([-1.0, 1.0]))
    try:
        P = Params.from_vector(p)
    except InputError:
        assume(False)  # an invalid draw is discarded, never replaced by the preset
    q = np.array([draw(st.floats(-5, 5)), draw(st.floats(-5, 5)), draw(ANGLE), draw(ANGLE)])
    delta = np.array([draw(RATE), draw(RATE)])
    tau = np.array([draw(st.floats(-2, 2)), draw(st.floats(-2, 2))])
    v = np.array([draw(st.floats(-3, 3)), draw(st.floats(-3, 3))])
    return P.as_vector(), q, delta, tau, v


SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@SETTINGS
@given(states())
def test_property_constraints_on_every_backend(vm, cfn, st_):
    p, q, *_ = st_
    for F in (vm, cfn):
        A, S = np.asarray(F.constraint_matrix(q, p)), np.asarray(F.null_space(q, p))
        assert np.abs(A @ S).max() <= 1e-15 * max(1.0, np.abs(A).max() * np.abs(S).max())
        E = np.array([[0, 0], [0, 0], [1, 0], [0, 1.0]])
        assert np.array_equal(S.T @ E, np.eye(2))


@SETTINGS
@given(states())
def test_property_mass_matrix_spd(vm, st_):
    p, q, *_ = st_
    M = np.asarray(vm.mass_matrix(q, p))
    assert np.array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0


@SETTINGS
@given(states())
def test_property_power_balance(vm, st_):
    """dK/dt = tau . delta along the constrained motion, by a central difference in time."""
    p, q, delta, tau, _ = st_
    x = np.concatenate([q, delta])

    def K(xx):
        qd = np.asarray(vm.null_space(xx[:4], p)) @ xx[4:]
        return float(vm.kinetic_energy(xx[:4], qd, p))

    xd = np.asarray(vm.forward_dynamics(x, tau, p)).reshape(-1)
    h = 1e-6
    dK = (K(x + h * xd) - K(x - h * xd)) / (2 * h)
    assert dK == pytest.approx(tau @ delta, rel=1e-5, abs=1e-6 * (1 + abs(K(x))))


@SETTINGS
@given(states())
def test_property_yddot_equals_v(vm, cfn, st_):
    p, q, delta, _, v = st_
    x = np.concatenate([q, delta])
    for F in (vm, cfn):
        tau = np.asarray(F.torque_law(x, v, p)).reshape(-1)
        dd = np.asarray(F.forward_dynamics(x, tau, p)).reshape(-1)[4:]
        ydd = np.asarray(F.decoupling_matrix_dot(q, delta, p)) @ delta + np.asarray(F.decoupling_matrix(q, p)) @ dd
        assert np.allclose(ydd, v, rtol=1e-9, atol=1e-9 * (1 + np.abs(v).max()))


@SETTINGS
@given(states())
def test_property_backends_agree(vm, cfn, st_):
    p, q, delta, tau, v = st_
    x = np.concatenate([q, delta])
    for name, args in (("forward_dynamics", (x, tau, p)), ("torque_law", (x, v, p)),
                       ("decoupling_matrix_dot", (q, delta, p)), ("coriolis", (q, np.concatenate([q[:2], delta]), p))):
        a, b = np.asarray(vm[name](*args)), np.asarray(cfn[name](*args))
        assert np.allclose(a, b, rtol=1e-13, atol=1e-13 * max(1.0, np.abs(a).max())), name


def rigid_vector(factors: np.ndarray) -> np.ndarray:
    """The rigid-body preset scaled by ``factors``, built valid: the platform's inertia about G raised
    to the parallel-axis bound 1.01 m_c d^2 where the draw put it below."""
    from a4wd1_codegen.params import RigidBodyParams

    p = RigidBodyParams.paper().as_vector() * factors
    p[7] = max(p[7], 1.01 * p[4] * p[3] ** 2)
    return p


@st.composite
def rigid_states(draw):
    from a4wd1_codegen.params import RigidBodyParams

    p = rigid_vector(np.array([draw(FACTOR) for _ in range(11)]))
    try:
        P = RigidBodyParams.from_vector(p)
    except InputError:
        assume(False)  # an invalid draw is discarded, never replaced by the preset
    q = np.array([draw(st.floats(-5, 5)), draw(st.floats(-5, 5)), draw(ANGLE), draw(ANGLE)])
    delta = np.array([draw(RATE), draw(RATE)])
    v = np.array([draw(st.floats(-3, 3)), draw(st.floats(-3, 3))])
    return P.as_vector(), q, delta, v


@SETTINGS
@given(rigid_states())
def test_property_rigid_body_model(st_):
    p, q, delta, v = st_
    for backend in ("casadi", "c"):
        F = a4.load(backend, model="rigid_body")
        M = np.asarray(F.mass_matrix(q, p))
        assert np.array_equal(M, M.T) and np.linalg.eigvalsh(M).min() > 0
        A, S = np.asarray(F.constraint_matrix(q, p)), np.asarray(F.null_space(q, p))
        assert np.abs(A @ S).max() <= 1e-15 * max(1.0, np.abs(A).max() * np.abs(S).max())
        x = np.concatenate([q, delta])
        tau = np.asarray(F.torque_law(x, v, p)).reshape(-1)
        dd = np.asarray(F.forward_dynamics(x, tau, p)).reshape(-1)[4:]
        ydd = np.asarray(F.decoupling_matrix_dot(q, delta, p)) @ delta + np.asarray(F.decoupling_matrix(q, p)) @ dd
        assert np.allclose(ydd, v, rtol=1e-9, atol=1e-9 * (1 + np.abs(v).max()))


# --- chunking, API types, buffers, library integrity --------------------------------------------

def test_inputs_are_never_evaluated_past_the_run():
    """A trajectory defined only on [0, T] works: the chunks' padding never asks it for t > T."""
    T = 1.2345

    def path(t):
        assert np.all(t <= T + 1e-12), f"asked for t = {t.max()} > {T}"
        return Line(start=(0.0, 0.0), velocity=(0.2, 0.0))(t)

    scn = SCENARIOS["line"].with_(trajectory=FunctionTrajectory(path))
    res = a4.simulate(scn, duration=T)
    assert res.t[-1] == pytest.approx(T, abs=1e-12)  # ends where asked, the step shortened to T/n
    assert res.t[1] <= 1e-3 and res.t.size == 1236


@pytest.mark.parametrize("kwargs, words", [
    ({"duration": True}, "duration = True: must be a real number"),
    ({"dt": 1j}, "dt = 1j: must be a real number"),
    ({"duration": "2"}, "duration = '2': must be a real number"),
    ({"x0": [1j] * 6}, "initial state"),
    ({"x0": "abcdef"}, "initial state"),
    ({"x0": np.zeros(7)}, "initial state has shape (7,)"),
    ({"params": "paper"}, "params = 'paper': expected a Params object"),
    ({"tau_limit": False}, "tau_limit = False"),
])
def test_api_refuses_wrong_types(kwargs, words):
    with pytest.raises(InputError) as exc:
        a4.simulate("test2", **kwargs)
    assert words in str(exc.value)


def test_controller_refuses_bad_measurements():
    ctrl = a4.make_controller("paper")
    with pytest.raises(InputError, match=r"x has shape \(6,\): expected \(10,\)"):
        ctrl.step(0.0, np.zeros(6), np.zeros(6))
    with pytest.raises(InputError, match="x = .*must be finite"):
        ctrl.step(0.0, np.full(10, np.nan), np.zeros(6))
    with pytest.raises(InputError, match="ref = 'abc'"):
        ctrl.step(0.0, np.zeros(10), "abc")
    with pytest.raises(InputError, match="unknown controller 'pid'"):
        a4.make_controller("pid")
    with pytest.raises(InputError, match="dt = True"):
        a4.make_controller("paper", dt=True)
    # a strided view is accepted (copied), not passed to C as it is
    x = np.zeros((10, 2))[:, 0]
    assert np.all(np.isfinite(ctrl.step(0.0, x, np.zeros(6))))


def test_native_calls_check_every_buffer():
    from a4wd1_codegen.native import native_function

    f = native_function("rk4_chunk")
    good_in = [np.zeros(n) for n in f.nnz_in]
    good_out = [np.zeros(n) for n in f.nnz_out]
    f(good_in, good_out)
    bad = [
        ([np.zeros(3)] + good_in[1:], good_out, "input 0 has 3 entries, expected 8"),
        ([np.zeros(8, dtype=np.float32)] + good_in[1:], good_out, "input 0 must be a C-contiguous float64"),
        ([np.zeros(16)[::2]] + good_in[1:], good_out, "input 0 must be a C-contiguous float64"),
        (good_in[:-1], good_out, "6 inputs given, expected 7"),
        (good_in, [np.zeros(10)] + good_out[1:], "output 0 has 10 entries"),
        (good_in, [np.zeros(8000)] + good_out[1:-1] + [np.zeros(2000)[::-1]], "output 2 must be"),
    ]
    for ins, outs, words in bad:
        with pytest.raises(ValueError, match=words):
            f(ins, outs)


def test_damaged_cached_library_is_rebuilt_not_loaded(tmp_path, monkeypatch):
    from a4wd1_codegen import artifacts

    monkeypatch.setenv("A4WD1_CACHE", str(tmp_path))
    monkeypatch.setenv("A4WD1_CFLAGS", "-O0")
    lib = artifacts.compile_library("paper")
    assert artifacts.library_ok(lib)
    for damage in (b"", lib.read_bytes()[:4096], b"\x7fELF" + b"\0" * 5000):
        lib.write_bytes(damage)
        assert not artifacts.library_ok(lib)
        again = artifacts.compile_library("paper")
        assert again == lib and artifacts.library_ok(lib)



@pytest.mark.parametrize("cls, n", [(Params, 9), ("rigid", 11)])
def test_parameter_strategies_are_mostly_effective(cls, n):
    """The share of effective draws of the strategies above (factors 0.3..3 on the preset; an
    invalid draw is discarded): measured on 4000 draws of the same distribution."""
    from a4wd1_codegen.params import RigidBodyParams

    klass = RigidBodyParams if cls == "rigid" else Params
    rng = np.random.default_rng(8)
    base = klass.paper().as_vector()
    ok = 0
    for _ in range(4000):
        if klass is Params:
            p = base * rng.uniform(0.3, 3.0, n)
            p[2] *= rng.choice([-1.0, 1.0])
        else:
            p = rigid_vector(rng.uniform(0.3, 3.0, n))
        try:
            klass.from_vector(p)
            ok += 1
        except InputError:
            pass
    share = ok / 4000
    assert share > 0.95, share
