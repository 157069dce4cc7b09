"""The runtime: simulation properties, backends and methods agree, figures, CSV, report, CLI."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import a4wd1_codegen as a4
from a4wd1_codegen import Params, simulate
from a4wd1_codegen.gains import Gains
from a4wd1_codegen.scenarios import SCENARIOS, Scenario
from a4wd1_codegen.signals import Ellipse, FunctionTrajectory
from a4wd1_codegen.studies.report import TOL_ELIMINATED, measure, table_markdown

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def run2():
    return simulate("test2", backend="c")


def test_runtime_never_imports_sympy():
    code = ("import importlib, pkgutil, sys, a4wd1_codegen as a; a.simulate('test2', duration=1.0); a.load('casadi'); "
            "[importlib.import_module(m.name) for m in pkgutil.walk_packages(a.__path__, 'a4wd1_codegen.') "
            "if not m.name.endswith('__main__')]; "
            "assert 'sympy' not in sys.modules, 'sympy imported'; print('ok')")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT / "tests")
    assert res.returncode == 0 and "ok" in res.stdout, res.stderr


def test_stable_gains_drive_the_error_to_zero(run2):
    en = run2.error_norm
    assert en.max() > 0.01  # there was an error to remove: the robot starts at rest
    assert en[-1] < 1e-5
    assert run2.settling_time(TOL_ELIMINATED) < 5.0


def test_shapes_and_contract_arrays(run2):
    N = run2.t.size
    assert N == 20001 and run2.t[-1] == pytest.approx(20.0)
    for name, cols in (("x", 6), ("z", 2), ("y", 2), ("y_d", 2), ("e", 2), ("tau", 2)):
        assert getattr(run2, name).shape == (N, cols), name
    assert np.allclose(run2.e, run2.y - run2.y_d)


def test_constraints_hold_along_a_run(run2):
    F = a4.load("casadi")
    p = run2.plant.as_vector()
    idx = np.linspace(0, run2.t.size - 1, 200).astype(int)
    for k in idx:
        q, dl = run2.x[k, :4], run2.x[k, 4:]
        qdot = np.asarray(F.null_space(q, p)) @ dl
        res = np.asarray(F.constraint_matrix(q, p)) @ qdot
        assert np.abs(res).max() < 1e-14 * max(1.0, np.abs(qdot).max())
    # and the integrated path itself has no lateral slip: central differences of x_G, y_G
    h = run2.t[1] - run2.t[0]
    vx = (run2.x[2:, 0] - run2.x[:-2, 0]) / (2 * h)
    vy = (run2.x[2:, 1] - run2.x[:-2, 1]) / (2 * h)
    th = run2.theta[1:-1]
    lateral = -np.sin(th) * vx + np.cos(th) * vy
    assert np.abs(lateral).max() < 1e-6


def test_power_balance_along_a_run(run2):
    """K(T) - K(0) = int tau . delta dt (no perturbation, controller model = plant)."""
    F = a4.load("casadi")
    p = run2.plant.as_vector()
    N = run2.t.size
    qdot = np.einsum("nij,nj->ni", np.asarray(F.null_space.map(N)(run2.x[:, :4].T, p)).T.reshape(N, 2, 4).transpose(0, 2, 1),
                     run2.x[:, 4:])
    K = np.asarray(F.kinetic_energy.map(N)(run2.x[:, :4].T, qdot.T, p)).reshape(-1)
    power = np.sum(run2.tau * run2.x[:, 4:], axis=1)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(run2.t))])
    assert np.abs((K - K[0]) - work).max() < 1e-6 * max(K.max(), 1e-12) + 1e-12
    assert K.max() > 1e-3  # the robot really moves


def test_backends_agree():
    a = simulate("test4", backend="c", duration=5.0)
    b = simulate("test4", backend="casadi", duration=5.0)
    assert np.abs(a.x - b.x).max() < 1e-10
    assert np.abs(a.tau - b.tau).max() < 1e-10


@pytest.mark.slow
def test_rk4_and_cvodes_agree():
    a = simulate("test4", method="rk4", duration=10.0)
    b = simulate("test4", method="cvodes", duration=10.0)
    assert a.t.shape == b.t.shape
    assert np.abs(a.x - b.x).max() < 1e-5
    assert np.abs(a.e - b.e).max() < 1e-6


def test_rk4_converges_at_fourth_order():
    ref = simulate("circle", duration=4.0, dt=1e-3)
    errs = []
    for dt in (0.04, 0.02):
        r = simulate("circle", duration=4.0, dt=dt)
        errs.append(np.abs(r.x[-1] - ref.x[-1]).max())
    assert 12 < errs[0] / errs[1] < 20  # 2^4 = 16


def test_user_trajectory_equals_builtin():
    ell = Ellipse(a=1.0, b=0.6, period=20.0)

    def f(t):
        return ell(t)

    scn = SCENARIOS["test3"].with_(trajectory=FunctionTrajectory(f), name="user")
    a = simulate(scn, duration=3.0)  # a table of the function's values, through rk4_chunk
    b = simulate("test3", duration=3.0)  # the ellipse's coefficients, through rk4_chunk_matched
    # the two loops evaluate the ellipse differently (cos/sin vs rotated phasors): rounding only
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.y_d, b.y_d, rtol=0, atol=1e-13)
    np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=1e-12)


def test_model_uncertainty_leaves_an_error_that_matched_models_do_not():
    good = simulate("test2", duration=20.0)
    wrong = SCENARIOS["mismatch"].controller
    bad = simulate(SCENARIOS["test2"].with_(controller=wrong), duration=20.0)
    assert good.error_norm[-2000:].max() < 1e-5
    assert bad.error_norm[-2000:].max() > 100 * good.error_norm[-2000:].max()


def test_csv_and_plot(tmp_path, run2):
    path = tmp_path / "run.csv"
    run2.to_csv(str(path))
    with path.open() as fh:
        rows = list(csv.reader(fh))
    # the contract's header as DESIGN.md spells it, not the constant that wrote it
    assert ",".join(rows[0]) == "t,x_G,y_G,theta,phi_R,phi_L,dphi_R,dphi_L,x_F,y_F,x_d,y_d,e1,e2,tau_R,tau_L"
    assert len(rows) == run2.t.size + 1
    last = np.array(rows[-1], dtype=float)
    assert np.allclose(last, run2.table()[-1], rtol=1e-9)
    from a4wd1_codegen.plots import plot_run

    png = tmp_path / "run.png"
    plot_run(run2, str(png))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind


def test_claimed_vs_measured_is_computed(run2):
    row = measure(run2)
    en = run2.error_norm
    assert row.max_error == pytest.approx(en.max())
    assert row.final_error == pytest.approx(en[-1])
    assert row.max_error_after_claim == pytest.approx(en[run2.t >= 3.0].max())
    assert row.claim_holds == (en[run2.t >= 3.0].max() < TOL_ELIMINATED)
    assert row.analysis.stable
    md = table_markdown([row])
    assert f"{row.max_error_after_claim * 1e3:.1f} mm" in md


def test_test1_is_marginal_and_keeps_its_error():
    """Test 1's gains sit on the Routh boundary (k_d k_p = k_i gamma): the error never dies."""
    r = simulate("test1", duration=20.0)
    row = measure(r)
    assert row.analysis.marginal and not row.claim_holds
    assert r.error_norm[-1] > 0.05


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "a4wd1_codegen", *args], capture_output=True, text=True, cwd=cwd)


def test_cli_list_and_simulate(tmp_path):
    res = _cli("list")
    assert res.returncode == 0
    for name in ("test1", "test2", "test3", "test4"):
        assert name in res.stdout
    res = _cli("simulate", "--scenario", "test2", "--duration", "2", "--csv", str(tmp_path / "a.csv"),
               "--plot", str(tmp_path / "a.png"), "--backend", "casadi")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "a.csv").exists() and (tmp_path / "a.png").exists()


def test_cli_plant_and_controller_models(tmp_path):
    res = _cli("simulate", "--scenario", "test2", "--duration", "2", "--plant", "rigid_body", "--controller-model", "paper",
               "--csv", str(tmp_path / "r.csv"))
    assert res.returncode == 0, res.stderr
    mismatch = np.loadtxt(tmp_path / "r.csv", delimiter=",", skiprows=1)
    direct = simulate(SCENARIOS["test2-rigid"], duration=2.0)
    assert np.allclose(mismatch[:, 12:14], direct.e, atol=1e-9)
    rigid = tmp_path / "rigid.toml"
    rigid.write_text("[robot]\na = 0.12\nI_wz = 5e-4\n")
    res = _cli("simulate", "--scenario", "test2", "--duration", "1", "--plant", "rigid_body", "--params", str(rigid))
    assert res.returncode == 0, res.stderr
    res = _cli("simulate", "--scenario", "test2", "--duration", "1", "--params", str(rigid))
    assert res.returncode == 2 and "unknown parameter name(s) I_wz, a" in res.stderr
    res = _cli("simulate", "--plant", "tricycle")
    assert res.returncode == 2 and "unknown model 'tricycle'" in res.stderr


def test_cli_params_file(tmp_path):
    good = tmp_path / "p.toml"
    good.write_text("[robot]\nm_m = 1.2\n")
    res = _cli("simulate", "--scenario", "test2", "--duration", "1", "--params", str(good))
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("args, words", [
    (("simulate", "--scenario", "nope"), "unknown scenario 'nope'"),
    (("simulate", "--dt", "0"), "dt = 0.0"),
    (("simulate", "--dt", "-1"), "dt = -1.0"),
    (("simulate", "--duration", "nan"), "duration = nan"),
    (("simulate", "--duration", "inf"), "duration = inf"),
    (("simulate", "--method", "euler"), "unknown method 'euler'"),
    (("simulate", "--backend", "gpu"), "unknown backend 'gpu'"),
    (("simulate", "--duration", "1", "--csv", "/nonexistent/dir/a.csv"), "does not exist"),
    (("simulate", "--params", "/nonexistent.toml"), "cannot read parameter file"),
])
def test_cli_bad_input_exits_2_with_one_line(args, words):
    res = _cli(*args)
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert words in res.stderr
    assert "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("text, words", [
    ("[robot]\nm_c = -1.0\n", "m_c = -1.0: must be > 0"),
    ("[robot]\nf_G = 0.0\n", "f_G = 0.0: makes the decoupling matrix Phi singular"),
    ("[robot]\nmass = 2.0\n", "unknown parameter name(s) mass"),
    ("[robot\nm_c = 1\n", "not valid TOML"),
    ("[robot]\nm_c = 'heavy'\n", "must be a real number"),
    ("[robot]\nm_m = -0.1\n", "m_m = -0.1: must be >= 0"),
    ("[robot]\nr = nan\n", "r = nan: must be finite"),
    ("[motor]\nR = 1\n", "unknown table(s) motor"),
])
def test_bad_params_files(tmp_path, text, words):
    path = tmp_path / "p.toml"
    path.write_text(text)
    res = _cli("simulate", "--duration", "1", "--params", str(path))
    assert res.returncode == 2
    assert words in res.stderr, res.stderr
    assert "Traceback" not in res.stderr


def test_paper_preset_in_si():
    p = Params.paper()
    assert p.r == pytest.approx(0.06) and p.L == pytest.approx(0.34)
    assert p.I_c == pytest.approx(4.15e-4) and p.I_w == pytest.approx(6.609e-4)
    assert p.m == pytest.approx(0.575 + 4 * 0.332 + 0.595)
    assert list(p.as_vector()) == [getattr(p, n) for n in a4.PARAM_NAMES]


def test_initial_state_puts_F_on_the_path():
    scn = SCENARIOS["test3"]
    r = simulate(scn, duration=0.01)
    assert np.allclose(r.y[0], r.y_d[0], atol=1e-12)
    assert math.isclose(r.theta[0], math.pi / 2, abs_tol=1e-12)  # tangent of the ellipse at t = 0


def test_gains_scalar_and_per_axis():
    g = Gains(k_p=[1, 2], k_d=3, k_i=4, gamma=5)
    assert list(g.as_vector()) == [1, 2, 3, 3, 4, 4, 5, 5]
    with pytest.raises(a4.InputError, match="gain k_p"):
        Gains(k_p=[1, 2, 3])


def test_scenario_and_state_validation():
    with pytest.raises(a4.InputError, match="initial state has shape"):
        simulate("test2", duration=1.0, x0=np.zeros(5))
    with pytest.raises(a4.InputError, match="not finite"):
        simulate("test2", duration=1.0, x0=[0, 0, 0, 0, np.nan, 0])
    with pytest.raises(a4.InputError, match="expected a Params"):
        simulate("test2", duration=1.0, params={"r": 1})
    assert isinstance(SCENARIOS["test2"], Scenario)


def test_native_and_casadi_external_paths_are_identical():
    """The zero-copy ctypes path runs the same compiled code as casadi.external."""
    from a4wd1_codegen.engine import rk4_run, step_inputs
    from a4wd1_codegen.simulate import initial_state

    scn = SCENARIOS["test4"]
    F_c = a4.load("c")
    REF, ETA = step_inputs(scn, 0.0, 1e-3, 2000)
    xi0 = initial_state(scn, scn.plant_params())
    p = scn.plant_params().as_vector()
    g = scn.gains.as_vector()
    native = rk4_run(F_c, REF, ETA, xi0, g, p, p, 1e-3, 1500)
    # the same through casadi.external, by a Functions object that reports another backend name
    ext = a4.Functions(dict(F_c), "external", "paper", F_c.entry)
    via_ext = rk4_run(ext, REF, ETA, xi0, g, p, p, 1e-3, 1500)
    for a, b in zip(native, via_ext):
        assert np.array_equal(a, b, equal_nan=True)


def test_cli_plant_override_keeps_the_scenarios_controller(tmp_path):
    """--plant alone changes the plant only: the paper's controller stays (test2 on the rigid body = test2-rigid)."""
    res = _cli("simulate", "--scenario", "test2", "--duration", "2", "--plant", "rigid_body", "--csv", str(tmp_path / "r.csv"))
    assert res.returncode == 0, res.stderr
    got = np.loadtxt(tmp_path / "r.csv", delimiter=",", skiprows=1)
    want = simulate(SCENARIOS["test2-rigid"], duration=2.0)
    assert want.scenario.controller_model == "paper"
    assert np.allclose(got[:, 14:16], want.tau, rtol=1e-8, atol=1e-12)
