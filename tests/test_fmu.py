"""The FMUs of ``a4wd1 fmu``: FMPy's validator finds no problem, and FMPy's simulation of each
agrees with the runtime (the closed loop with ``simulate("test2")``, the open loops with an
independent integration of the generated dynamics)."""

from __future__ import annotations

import zipfile

import fmpy  # in the [dev] extra: a missing one fails the suite, it never skips it
import numpy as np
import pytest

import a4wd1_codegen as a4
from a4wd1_codegen.artifacts import manifest
from a4wd1_codegen.fmu import FMUS, build_all
from a4wd1_codegen.registry import params_class


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return build_all(tmp_path_factory.mktemp("fmu"))


def test_every_fmu_validates_with_no_problem(fmus):
    from fmpy.validation import validate_fmu

    assert set(fmus) == set(FMUS)
    for name, path in fmus.items():
        assert validate_fmu(str(path)) == [], name
        with zipfile.ZipFile(path) as z:  # a binary for this platform, and the sources
            names = z.namelist()
        assert any(n.startswith("binaries/") and n.endswith((".so", ".dylib", ".dll")) for n in names), names
        assert f"sources/{name}.c" in names


def test_closed_loop_fmu_starts_at_test2_and_matches_the_runtime(fmus):
    md = fmpy.read_model_description(str(fmus["a4wd1_paper_closed_loop"]))
    start = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
    scn = a4.get_scenario("test2")
    g = scn.gains.as_vector()
    assert [start[n] for n in manifest()["gains"]] == pytest.approx(g, abs=0)
    from a4wd1_codegen.simulate import initial_state

    xi0 = initial_state(scn, scn.plant_params())
    assert [start[n] for n in manifest()["closed_loop_state"]] == pytest.approx(xi0, abs=1e-15)
    assert {v.name for v in md.modelVariables if v.causality == "output"} == {"x_F", "y_F", "e1", "e2", "tau_R", "tau_L"}
    res = fmpy.simulate_fmu(str(fmus["a4wd1_paper_closed_loop"]), stop_time=20.0, output_interval=0.01,
                            relative_tolerance=1e-11, output=["x_F", "y_F", "e1", "e2", "tau_R", "tau_L"])
    ref = a4.simulate("test2")
    idx = np.rint(res["time"] / ref.t[1]).astype(int)
    assert res["time"][-1] == pytest.approx(20.0)
    for col, want in (("x_F", ref.y[:, 0]), ("y_F", ref.y[:, 1]), ("e1", ref.e[:, 0]), ("e2", ref.e[:, 1])):
        assert np.abs(res[col] - want[idx]).max() < 1e-6, col  # measured: 2e-10 m
    assert np.abs(res["tau_R"] - ref.tau[idx, 0]).max() < 1e-6
    assert np.abs(res["tau_L"] - ref.tau[idx, 1]).max() < 1e-6
    assert np.ptp(res["x_F"]) > 1.9 and np.abs(res["tau_R"]).max() > 1e-3  # it goes round the ellipse


def test_closed_loop_fmu_parameters_change_the_run(fmus):
    """The gains and the ellipse are live parameters: a larger ellipse and other gains give the
    runtime's answer for that scenario."""
    from a4wd1_codegen.gains import Gains
    from a4wd1_codegen.signals import Ellipse

    res = fmpy.simulate_fmu(str(fmus["a4wd1_paper_closed_loop"]), stop_time=5.0, output_interval=0.01,
                            relative_tolerance=1e-11, output=["e1", "e2"],
                            start_values={"ellipse_a": 1.5, "k_p1": 4.0, "k_p2": 4.0})
    base = a4.get_scenario("test2")
    g = base.gains
    scn = a4.Scenario(**{**base.__dict__, "name": "fmu-check", "duration": 5.0,
                                   "trajectory": Ellipse(a=1.5, b=0.6, period=20.0),
                                   "gains": Gains(k_p=(4.0, 4.0), k_d=g.k_d, k_i=g.k_i, gamma=g.gamma)})
    # the FMU keeps Test 2's start state; the runtime starts F on the (new) ellipse: start it there
    from a4wd1_codegen.simulate import initial_state

    ref = a4.simulate(scn, x0=initial_state(base, base.plant_params()))
    idx = np.rint(res["time"] / ref.t[1]).astype(int)
    assert np.abs(res["e1"] - ref.e[idx, 0]).max() < 1e-6
    assert np.abs(res["e2"] - ref.e[idx, 1]).max() < 1e-6


@pytest.mark.parametrize("model", ["paper", "rigid_body", "skid_steer"])
def test_open_loop_fmu_matches_the_generated_dynamics(fmus, model):
    from scipy.integrate import solve_ivp

    tau = np.array([0.05, 0.03])
    stop = 1.0
    inp = np.array([(0.0, *tau), (stop, *tau)], dtype=[("time", float), ("tau_R", float), ("tau_L", float)])
    res = fmpy.simulate_fmu(str(fmus[f"a4wd1_{model}"]), stop_time=stop, output_interval=0.01, input=inp,
                            relative_tolerance=1e-10, output=["x_F", "y_F"])
    F = a4.load("casadi", model=model)
    p = params_class(model).paper().as_vector()
    n = F.forward_dynamics.size1_in(0)
    sol = solve_ivp(lambda t, x: np.asarray(F.forward_dynamics(x, tau, p)).ravel(), (0, stop), np.zeros(n),
                    method="Radau", rtol=1e-11, atol=1e-13, t_eval=res["time"])
    nq = F.output.size1_in(0)
    y = np.array([np.asarray(F.output(x[:nq], p)).ravel() for x in sol.y.T])
    assert np.hypot(*y[-1]) > 0.05  # it moved
    assert np.abs(res["x_F"] - y[:, 0]).max() < 1e-7
    assert np.abs(res["y_F"] - y[:, 1]).max() < 1e-7


def test_whole_body_fmu_matches_the_generated_dynamics(fmus):
    """The mobile manipulator's FMU from its start (the arm on its first target): the servos hold
    the arm against gravity plus a little, the sides push unequally; F and the gripper as an
    independent integration (Radau) of the generated whole-body dynamics gives them."""
    from scipy.integrate import solve_ivp

    from a4wd1_codegen.manipulator import GripperTask, ManipulatorParams, initial_state
    from a4wd1_codegen.signals import Ellipse

    robot = ManipulatorParams.paper()
    p = robot.as_vector()
    F = a4.load("casadi", model="mobile_manipulator")
    x0 = initial_state(GripperTask(), Ellipse(a=1.0, b=0.6, period=20.0), robot)
    G = np.asarray(F.gravity(x0[:9], p)).ravel()
    tau = np.r_[0.05, 0.03, G[5:] + np.array([0.002, 0.01, -0.005, 0.002])]
    names = ["tau_R", "tau_L", "tau_psi", "tau_alpha", "tau_beta", "tau_gamma"]
    stop = 0.5
    inp = np.array([(0.0, *tau), (stop, *tau)], dtype=[("time", float)] + [(n, float) for n in names])
    out = ["x_F", "y_F", "x_gripper", "y_gripper", "z_gripper"]
    res = fmpy.simulate_fmu(str(fmus["a4wd1_mobile_manipulator"]), stop_time=stop, output_interval=0.01, input=inp,
                            relative_tolerance=1e-10, output=out)
    sol = solve_ivp(lambda t, x: np.asarray(F.forward_dynamics(x, tau, p)).ravel(), (0, stop), x0,
                    method="Radau", rtol=1e-11, atol=1e-13, t_eval=res["time"])
    want = np.array([np.r_[np.asarray(F.output(x[:9], p)).ravel(), np.asarray(F.gripper_pose(x[:9], p)).ravel()[:3]]
                     for x in sol.y.T])
    assert np.hypot(*(want[-1, :2] - want[0, :2])) > 0.005 and abs(want[-1, 4] - want[0, 4]) > 1e-3  # it moved
    for k, col in enumerate(out):
        assert np.abs(res[col] - want[:, k]).max() < 1e-7, col


def test_fmu_command_refuses_unknown_names_and_bad_folders(tmp_path, capsys):
    from a4wd1_codegen.cli import main

    assert main(["fmu", "--out", str(tmp_path), "--only", "a4wd1_nope"]) == 2
    assert "a4wd1_nope" in capsys.readouterr().err
    (tmp_path / "file").write_text("x")
    assert main(["fmu", "--out", str(tmp_path / "file")]) == 2
    assert main(["fmu", "--out", str(tmp_path / "one"), "--only", "a4wd1_paper"]) == 0
    assert (tmp_path / "one" / "a4wd1_paper.fmu").is_file()


def test_fmu_build_fails_loudly_when_casadis_exporter_output_changes(tmp_path):
    """The fixes patch known text; if a CasADi release changes it, the build must say so."""
    from a4wd1_codegen import StaleArtifactError
    from a4wd1_codegen.fmu import _fix_wrapper

    wrap = tmp_path / "m_wrap.c"
    wrap.write_text("int fmi3GetEventIndicators(void) { return 0; }\n")
    with pytest.raises(StaleArtifactError, match="event-indicator stub"):
        _fix_wrapper(wrap)
