"""Identification: the fit recovers a model robot's parameters, reports what a log cannot tell,
reads CSV and MCAP alike, and refuses bad input with one line."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from a4wd1_codegen import InputError
from a4wd1_codegen.bristle import BristleParams
from a4wd1_codegen.identify import DEFAULT_FREE, identify
from a4wd1_codegen.logs import read_log, write_csv, write_log
from a4wd1_codegen.studies.identification import (
    Plan,
    block_plan,
    draw_truth,
    measured,
    multisine_plan,
    naive_plan,
    run_plan,
    study_robot,
)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def robot():
    return draw_truth(seed=1)


@pytest.fixture(scope="module")
def model_log(robot):
    """8 s of a multisine program on the model robot (the truth drawn by the test, not the code)."""
    return run_plan("model", robot, multisine_plan(8.0, seed=2))


def test_recovers_model_robot(robot, model_log):
    free = ("mu", "k_t", "R")
    p0, d0 = measured(robot, free)
    est = identify(model_log, free=free, params=p0, drive=d0)
    truth = {"mu": robot.params.mu, "k_t": robot.drive.k_t, "R": robot.drive.R}
    for n in free:
        lo, hi = est.ci95[n]
        assert lo < est.estimate[n] < hi
        # the model is the plant: the estimate is the truth to within its own interval's width
        # (about four standard deviations), and close
        assert abs(est.estimate[n] - truth[n]) < (hi - lo), (n, est.estimate[n], truth[n], est.ci95[n])
        assert abs(est.estimate[n] / truth[n] - 1) < 0.005, (n, est.estimate[n], truth[n])
        assert abs(est.start[n] / truth[n] - 1) > 0.01
    v, lo, hi = est.derived["k_t/R"]
    assert lo < robot.drive.k_t / robot.drive.R < hi
    assert est.params.mu == est.estimate["mu"] and est.drive.R == est.estimate["R"]
    assert est.drive.k_e / est.drive.k_t == pytest.approx(d0.k_e / d0.k_t)  # one constant in SI
    assert est.unidentifiable == []
    # the residuals are the sensors' noise: the encoders' quantization (one count / sqrt(12) =
    # 1.5e-4 rad), the fixes' 2 mm
    assert est.residual_rms["encoder"] < 2.5e-4
    assert est.residual_rms["pose_xy"] < 0.0025
    # white: the intervals are the sensors' noise's alone
    assert est.correlation_time["encoder"] < 1.5 and est.correlation_time["pose_xy"] < 1.5, est.correlation_time


def test_the_correlation_time_counts_the_independent_samples():
    from a4wd1_codegen.identify import _correlation_time

    rng = np.random.default_rng(5)
    w = rng.normal(size=20000)
    assert _correlation_time(w) == pytest.approx(1.0, abs=0.1)
    ar = np.zeros_like(w)
    for k in range(1, w.size):
        ar[k] = 0.8 * ar[k - 1] + w[k]
    assert _correlation_time(ar) == pytest.approx((1 + 0.8) / (1 - 0.8), rel=0.2)  # 9 for an AR(1) of 0.8
    # two series interleaved (the wheels): each one's time, not the pair's
    assert _correlation_time(np.ravel(np.column_stack([ar, w])), 2) == pytest.approx(0.5 * (9 + 1), rel=0.2)
    assert _correlation_time(np.ones(8)) == 1.0


def test_the_wider_of_two_covariances_is_at_least_each():
    from a4wd1_codegen.identify import _wider

    a = np.array([[1.0, 0.3], [0.3, 4.0]])
    b = np.array([[3.0, -0.5], [-0.5, 0.5]])
    c = _wider(a, b)
    assert np.allclose(c, c.T)
    assert np.linalg.eigvalsh(c - a).min() > -1e-12 and np.linalg.eigvalsh(c - b).min() > -1e-12
    assert np.allclose(_wider(a, 0.5 * a), a) and np.allclose(_wider(a, 2.0 * a), 2.0 * a)


def test_recovers_the_rolling_resistance_from_zero(robot):
    """A robot with rolling resistance (c_rr = 0.02) fitted from the preset's 0 (an additive
    parameter): 4 s of the multisine give it to 2 %, its interval holding the truth."""
    rolling = type(robot)(robot.params.replace(c_rr=0.02), robot.drive, robot.seed)
    log = run_plan("model", rolling, multisine_plan(4.0, seed=3))
    p0, d0 = measured(rolling, ("c_rr", "mu"))
    assert p0.c_rr == 0.0
    est = identify(log, free=("c_rr", "mu"), params=p0, drive=d0)
    lo, hi = est.ci95["c_rr"]
    assert lo < 0.02 < hi, est.ci95
    assert est.estimate["c_rr"] == pytest.approx(0.02, rel=0.02)
    assert est.params.c_rr == est.estimate["c_rr"]
    assert est.unidentifiable == []


def test_straight_runs_cannot_tell_the_yaw_inertia(robot):
    """Driving only straight, the yaw inertia never acts: the fit says so and leaves it alone."""
    t = np.arange(400) * 0.01
    V = np.where((t // 1.0)[:, None] % 2 == 0, 6.0, -6.0) * np.ones((1, 2))
    log = run_plan("model", robot, Plan(t, V, "straight"))
    p0, d0 = measured(robot, ("mu", "I_c"))
    est = identify(log, free=("mu", "I_c"), params=p0, drive=d0)
    assert "I_c" in est.unidentifiable
    assert est.estimate["I_c"] == pytest.approx(p0.I_c, rel=0.05)
    assert est.identifiability["rank"] < 2
    assert any("I_c" in d["names"] and d["std"] > 0.3 for d in est.identifiability["directions"])


def test_csv_and_mcap_give_the_same_fit(robot, model_log, tmp_path):
    short = model_log.rows(slice(0, 300))
    write_csv(short, tmp_path / "run.csv")
    write_log(short, tmp_path / "run.mcap")
    a, b = read_log(tmp_path / "run.csv"), read_log(tmp_path / "run.mcap")
    # the fit is a function of the log alone: the two formats give the same log, field by field
    for name in ("t", "u", "encoder", "gyro", "pose", "pose_time", "segment", "truth", "estimate"):
        va, vb = getattr(a, name), getattr(b, name)
        assert (va is None) == (vb is None), name
        if va is not None:
            assert va.dtype == vb.dtype and np.array_equal(va, vb, equal_nan=va.dtype.kind == "f"), name
    assert a.inputs == b.inputs  # (the CSV keeps no metadata, and the fit reads none)
    p0, d0 = measured(robot, ("mu",))
    est = identify(b, free=("mu",), params=p0, drive=d0)
    lo, hi = est.ci95["mu"]
    assert lo < est.estimate["mu"] < hi and abs(est.estimate["mu"] / robot.params.mu - 1) < 0.01
    assert est.interval_method == "fisher"  # 3 s: six intervals, too few clusters for the sandwich


def test_recovers_the_model_robot_with_stiction(robot):
    """4 s of the multisine on the model with stiction (the bristle law, its preset constants),
    fitted with ``friction="bristle"`` (the tread deflections part of each interval's start) from
    two starts of mu, as the docs advise for stiction (its fit has several minima): mu and the
    motor constants to 1 %, each interval holding the truth; the residuals the sensors' noise."""
    log = run_plan("bristle", robot, multisine_plan(4.0, seed=2))
    free = ("mu", "k_t", "R")
    p0, d0 = measured(robot, free)
    est = identify(log, free=free, params=p0, drive=d0, friction="bristle", starts=[{"mu": 0.7}, {"mu": 1.0}])
    assert len(est.starts) == 2
    truth = {"mu": robot.params.mu, "k_t": robot.drive.k_t, "R": robot.drive.R}
    for n in free:
        lo, hi = est.ci95[n]
        assert lo < truth[n] < hi, (n, est.ci95[n], truth[n])
        assert abs(est.estimate[n] / truth[n] - 1) < 0.01, (n, est.estimate[n], truth[n])
    assert est.residual_rms["encoder"] < 2.5e-4
    assert est.states.shape == (log.n, 10)


def test_radau_step_follows_the_model_with_stiction(robot):
    """The fit's step on the bristle law against the bristle robot's RK4, over 1 s of a turn from
    rest (the treads wind up, then slide): the pose to 1e-4 m and rad."""
    from a4wd1_codegen.identify import _Stepper

    t = np.arange(100) * 0.01
    log = run_plan("bristle", robot, Plan(t, np.tile([7.0, 3.0], (100, 1)), "turn"))
    step = _Stepper("volts", "c", "bristle", BristleParams.preset().as_vector())
    x = np.r_[log.truth[0], np.zeros(8)]
    p, pd = robot.params.as_vector(), robot.drive.as_vector()
    for k in range(99):
        x = step(x, log.u[k], p, pd, 0.01)[0]
    assert np.max(np.abs(x[:3] - log.truth[-1, :3])) < 1e-4


@pytest.mark.parametrize("kwargs, words", [
    ({"free": ("mu", "mass")}, "unknown parameter name(s) mass"),
    ({"friction": "lugre"}, "friction = 'lugre': expected one of regularized, bristle"),
    ({"bristle": "stiff"}, "bristle = str object: expected BristleParams"),
    ({"bristle": BristleParams.preset()}, "bristle given, but friction = 'regularized'"),
    ({"free": ("mu", "mu")}, "mu named twice"),
    ({"free": ()}, "name at least one parameter"),
    ({"model": "tricycle"}, "model = 'tricycle'"),
    ({"loss": "cauchy"}, "loss = 'cauchy'"),
    ({"chunk": 0.0}, "chunk = 0: must be in (0.02, 10]"),
])
def test_bad_input(model_log, kwargs, words):
    with pytest.raises(InputError) as exc:
        identify(model_log, **kwargs)
    assert words in str(exc.value)


def test_torque_log_has_no_drive(model_log):
    log = model_log.rows(slice(0, 50))
    log.inputs = "torque"
    with pytest.raises(InputError, match="this log holds torques"):
        identify(log, free=("mu", "R"))


def test_not_a_log():
    with pytest.raises(InputError, match="expected a RobotLog"):
        identify({"t": [0, 1]})


def test_of_several_starts_the_most_likely_fit_is_kept(robot, model_log):
    """Two starts held near where they begin (two Gauss-Newton steps): the one at the truth explains
    the log better (its misfit, n log RMS^2 summed over the channels, is the lower) and is kept;
    both are reported, the kept one first."""
    truth = robot.params.mu
    p0, d0 = measured(robot, ("mu",))
    short = model_log.rows(slice(0, 300))
    est = identify(short, free=("mu",), params=p0, drive=d0, max_iter=2,
                   starts=[{"mu": 0.4 * truth}, {"mu": 1.001 * truth}], model_std={"mu": 0.01})
    assert [st["mu"] for st, _ in est.starts] == [1.001 * truth, 0.4 * truth]
    assert est.model_std == {"mu": 0.01}  # the kept fit carries the model's error and both its intervals
    assert est.ci95["mu"][0] < est.fit_ci95["mu"][0] < est.estimate["mu"] < est.fit_ci95["mu"][1] < est.ci95["mu"][1]
    assert est.starts[0][1] < est.starts[1][1]
    assert est.estimate["mu"] == pytest.approx(truth, rel=0.01) and est.start["mu"] == 1.001 * truth
    assert est.misfit() == est.starts[0][1]
    assert "Fitted from 2 starts" in est.markdown()


@pytest.mark.parametrize("starts, words", [
    ({"mu": 0.5}, "expected a list of starting points"),
    ([], "expected a list of starting points"),
    ([{"R": 5.0}], "starts[0]: R not among the free parameters (mu)"),
    ([{"mu": -1.0}], "mu = -1.0"),
])
def test_bad_starts(model_log, starts, words):
    with pytest.raises(InputError) as exc:
        identify(model_log, free=("mu",), starts=starts)
    assert words in str(exc.value)


def test_the_study_refuses_an_unknown_start():
    with pytest.raises(InputError, match="start = 'middle': expected 'presets' or 'truth'"):
        study_robot(2, naive_plan(1.0), start="middle")
    with pytest.raises(InputError, match="plant = 'gazebo': expected 'mujoco', 'drake', 'model' or 'bristle'"):
        run_plan("gazebo", draw_truth(1), naive_plan(1.0))


def test_the_study_takes_its_logs_from_drake_too():
    """A program run on the Drake build of a drawn robot: the log of its sensors, with the true
    states, that moved the robot as the model's own run does (within 5 % after 1 s)."""
    from a4wd1_codegen.studies.experiments import engines

    if "Drake" not in engines():
        pytest.skip("Drake is not installed")
    robot, plan = draw_truth(1), naive_plan(1.0)
    drake, model = run_plan("drake", robot, plan), run_plan("model", robot, plan)
    assert drake.meta["plant"] == "drake" and drake.truth is not None
    dx, mx = drake.truth[-1, :3] - drake.truth[0, :3], model.truth[-1, :3] - model.truth[0, :3]
    assert np.linalg.norm(mx) > 0.05
    assert np.linalg.norm(dx - mx) < 0.05 * np.linalg.norm(mx)


def test_naive_plan_is_runs_and_spins():
    plan = naive_plan(6.0, volts=6.0, block=1.5)
    assert plan.V.shape == (600, 2)
    assert set(map(tuple, plan.V.tolist())) == {(6.0, 6.0), (-6.0, -6.0), (6.0, -6.0), (-6.0, 6.0)}


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "a4wd1_codegen", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=900)


def test_cli_identify_and_excite(model_log, tmp_path):
    write_csv(model_log.rows(slice(0, 300)), tmp_path / "run.csv")
    res = _cli("identify", "--log", str(tmp_path / "run.csv"), "--free", "mu", "--measured-std", "r=0.0005,L=0.003",
               "--model-std", "mu=0.02", "--out", str(tmp_path / "id"))
    assert res.returncode == 0, res.stderr
    for name in ("identification.md", "identification.json", "params.toml", "residuals.png"):
        assert (tmp_path / "id" / name).stat().st_size > 0
    import json

    doc = json.loads((tmp_path / "id" / "identification.json").read_text())
    assert doc["measured_std"] == {"r": 0.0005, "L": 0.003} and doc["free"] == ["mu"]
    assert doc["model_std"] == {"mu": 0.02}
    lo, hi = doc["ci95"]["mu"]
    flo, fhi = doc["fit_ci95"]["mu"]
    assert lo < flo < doc["estimate"]["mu"] < fhi < hi
    res = _cli("identify", "--log", str(tmp_path / "run.csv"), "--free", "mu", "--model-std", "yaw_inertia=0.02",
               "--out", str(tmp_path / "id5"))
    assert res.returncode == 2 and "model_std: 'yaw_inertia' is not a figure this fit reports" in res.stderr
    for form, words in (("mujoco", "model_std = 'mujoco': measured for the fit of the default free parameters"),
                        ("mujoco,d=0.01", "either 'mujoco' or figures name=value[,name=value], not both")):
        res = _cli("identify", "--log", str(tmp_path / "run.csv"), "--free", "mu", "--model-std", form,
                   "--out", str(tmp_path / "id6"))
        assert res.returncode == 2 and words in res.stderr, res.stderr
    res = _cli("identify", "--log", str(tmp_path / "run.csv"), "--free", "mu", "--measured-std", "r:0.0005",
               "--out", str(tmp_path / "id4"))
    assert res.returncode == 2 and "--measured-std 'r:0.0005': expected name=value" in res.stderr
    assert "Traceback" not in res.stderr
    res = _cli("excite", "--naive", "--duration", "3", "--out", str(tmp_path / "plan.csv"))
    assert res.returncode == 0, res.stderr
    rows = (tmp_path / "plan.csv").read_text().splitlines()
    assert rows[0] == "t,V_R,V_L" and len(rows) == 301
    res = _cli("identify", "--log", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "id2"))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    res = _cli("identify", "--log", str(tmp_path / "run.csv"), "--free", "mu", "--friction", "bristle",
               "--out", str(tmp_path / "id3"))
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "id3" / "identification.md").read_text().startswith("# Identification")


def test_radau_step_follows_the_model(robot):
    """One Radau IIA step per 10 ms sample against the plant's RK4 at its own substep, over 1 s of
    turn from rest (the gear friction's sign change included): the fit's integrator is the model's,
    to tens of micrometres on the pose and a few encoder counts on the wheels."""
    from a4wd1_codegen.identify import _Stepper

    t = np.arange(100) * 0.01
    log = run_plan("model", robot, Plan(t, np.tile([7.0, 3.0], (100, 1)), "turn"))
    step = _Stepper("volts", "c")
    x = log.truth[0].copy()
    p, pd = robot.params.as_vector(), robot.drive.as_vector()
    for k in range(99):
        x = step(x, log.u[k], p, pd, 0.01)[0]
    assert np.max(np.abs(x[:3] - log.truth[-1, :3])) < 5e-5
    assert np.max(np.abs(x[3:5] - log.truth[-1, 3:5])) < 5e-4


def test_the_yaw_inertia_comes_with_its_interval(robot, model_log):
    """With I_c and d free the fit reports the robot's yaw inertia about G (what turning sees)
    with a 95 % interval: it holds the truth, and is within 2 % of it."""
    free = ("mu", "I_c", "d")
    p0, d0 = measured(robot, free)
    est = identify(model_log, free=free, params=p0, drive=d0)
    v, lo, hi = est.derived["yaw_inertia"]
    truth = robot.params.yaw_inertia
    assert v == pytest.approx(est.params.yaw_inertia, rel=1e-12)
    assert lo < truth < hi, (lo, truth, hi)
    assert abs(v / truth - 1) < 0.02
    assert abs(p0.yaw_inertia / truth - 1) > 0.002  # the start was off (by I_c alone)
    assert "yaw_inertia (derived)" in est.markdown()


def test_the_study_sums_up_against_the_acceptance_figures():
    from a4wd1_codegen.studies.identification import StudyRow, acceptance_markdown

    def row(seed, mu_err, d_err, covered_mu, track):
        return StudyRow(seed, {}, {}, {}, {"mu": mu_err, "d": d_err, "yaw_inertia": 0.05, "k_t/R": 0.01},
                        {"mu": covered_mu, "d": True, "yaw_inertia": True, "k_t/R": False}, 10.0 * seed, track, [])

    rows = [row(1, 0.05, 0.004, True, {"identified": 5.0, "true": 4.5, "preset": 6.0,
                                       "identified_rms": 2.0, "true_rms": 1.9, "preset_rms": 2.5}),
            row(2, -0.2, -0.02, False, {"identified": 7.0, "true": 5.0, "preset": 6.0,
                                        "identified_rms": 2.0, "true_rms": 2.1, "preset_rms": 2.5})]
    rows[0].fit_covered = {"mu": False, "d": False, "yaw_inertia": True, "k_t/R": False}
    rows[1].fit_covered = {"mu": False, "d": True, "yaw_inertia": True, "k_t/R": False}
    text = "\n".join(acceptance_markdown(rows))
    rms_mu = 100 * math.sqrt((math.log1p(0.05) ** 2 + math.log1p(-0.2) ** 2) / 2)  # 15.84 %, in log
    assert f"| mu | 10 % | 1 of 2 | -20.00 % | {rms_mu:.3g} % | 1 of 2 | 0 of 2 |" in text
    assert "| d | 1 cm | 1 of 2 | -2.00 cm | 1.44 cm | 2 of 2 | 1 of 2 |" in text
    assert "hold the truth in 5 of 8 (robot, figure) pairs (62 %); without the model's own error in them, in 3 (38 %)" \
        in text
    assert "The slowest fit took 20 s" in text
    assert "within 20 % of the true ones' max |e| after 3 s on 1 of 2 robots, better than the presets' on 1 of 2" in text
    assert "within 20 % of the true ones' RMS |e| after 3 s on 2 of 2 robots, better than the presets' on 2 of 2" in text


def test_a_long_log_takes_the_wider_of_the_fisher_and_the_sandwich_intervals(robot):
    """Ten clusters of four shooting intervals (here 10 s of 0.25 s intervals): the intervals are
    the wider of the Fisher information's and the cluster-robust sandwich's; on the model's own
    log they hold the truth."""
    log = run_plan("model", robot, multisine_plan(10.0, seed=4))
    free = ("mu", "k_t", "R")
    p0, d0 = measured(robot, free)
    est = identify(log, free=free, params=p0, drive=d0, chunk=0.25)
    assert est.interval_method == "fisher+sandwich"
    truth = {"mu": robot.params.mu, "k_t": robot.drive.k_t, "R": robot.drive.R}
    for n in free:
        lo, hi = est.ci95[n]
        assert lo < truth[n] < hi, (n, est.ci95[n], truth[n])



def test_plans_compare_by_their_intervals_at_the_truth():
    """The comparison table: a row per plan, its D-criterion and each interval's half-width
    those of identify(at_truth=True) on the nominal robot's log of it."""
    from a4wd1_codegen.drive import DriveParams
    from a4wd1_codegen.params import SkidSteerParams
    from a4wd1_codegen.sensors import SensorSpec
    from a4wd1_codegen.studies.identification import SENSORS, Robot, compare_plans, score

    plans = [multisine_plan(4.0, seed=7), naive_plan(4.0)]
    lines = compare_plans(plans)
    assert len(lines) == 4 and lines[0].startswith("| plan | log det F | mu ± |")
    p, d, spec = SkidSteerParams.paper(), DriveParams.a4wd1(), SensorSpec.preset(SENSORS)
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    for plan, line in zip(plans, lines[2:]):
        cells = dict(zip(header, (c.strip() for c in line.strip("|").split("|"))))
        d_score, rep = score(run_plan("model", Robot(p, d, 0), plan, spec), DEFAULT_FREE, p, d, spec)
        assert float(cells["log det F"]) == pytest.approx(d_score, abs=0.006)
        lo, hi = rep.ci95["mu"]
        assert cells["mu ±"].endswith("%")
        assert float(cells["mu ±"].split()[0]) == pytest.approx(50 * (hi - lo) / rep.estimate["mu"], rel=2e-3)
        lo, hi = rep.ci95["d"]
        assert cells["d ±"].endswith("cm") and float(cells["d ±"].split()[0]) == pytest.approx(50 * (hi - lo), rel=2e-3)


def test_the_local_search_improves_the_best_candidate():
    """Refining never lowers the D-criterion, and on a short program it raises it; the refined
    program stays a multisine within the battery's voltage."""
    from a4wd1_codegen.studies.identification import design_plan

    plain = design_plan(4.0, candidates=2, refine=0)
    refined = design_plan(4.0, candidates=2, refine=6)
    assert refined.score > plain.score
    assert refined.meta["refined"] >= 1 and "refined in 6 steps" in refined.name
    assert np.abs(refined.V).max() <= 12.0 and refined.V.shape == plain.V.shape
    with pytest.raises(InputError, match="refine"):
        design_plan(4.0, candidates=1, refine=-1)


def _behind(robot, d: float):
    """The robot with its mass centre ``d`` from G, its own yaw inertia kept."""
    from a4wd1_codegen.studies.robot import Robot

    p = robot.params
    own = p.I_c - p.m_c * p.d**2
    return Robot(p.replace(d=d, I_c=own + p.m_c * d**2), robot.drive, robot.seed)


def test_a_free_yaw_inertia_keeps_the_parallel_axis_bound_as_d_moves(robot):
    """The mass centre 2.8 cm behind G, the fit starting 2 cm ahead with the preset's I_c, which
    at the truth's d is below m_c d^2: I_c is fitted as the platform's own inertia plus m_c d^2,
    so every step is a valid robot, and d comes out."""
    truth = _behind(robot, -0.028)
    free = ("mu", "I_c", "d")
    p0, d0 = measured(truth, free)
    assert p0.I_c < p0.m_c * truth.params.d**2  # the start's I_c with the truth's d: not a robot
    log = run_plan("model", truth, multisine_plan(8.0, seed=2))
    est = identify(log, free=free, params=p0, drive=d0)
    assert est.params.I_c >= est.params.m_c * est.params.d**2
    assert abs(est.estimate["d"] - truth.params.d) < 2e-3, est.estimate
    lo, hi = est.ci95["I_c"]
    assert lo < est.estimate["I_c"] < hi and lo >= est.params.m_c * est.params.d**2 * 0.5
    assert est.at_limit == []


def test_a_parameter_beyond_the_fits_range_ends_at_its_edge_and_is_named(robot):
    """The truth 5.5 cm from the start (the range is 5 steps of 1 cm): the step that would cross
    the edge is cut back to it, the fit goes on, and the report names the parameter."""
    truth = _behind(robot, -0.035)
    free = ("mu", "I_c", "d")
    p0, d0 = measured(truth, free)
    log = run_plan("model", truth, multisine_plan(8.0, seed=2))
    est = identify(log, free=free, params=p0, drive=d0)
    assert est.estimate["d"] == pytest.approx(p0.d - 0.05, abs=1e-12)
    assert est.at_limit == ["d"]
    assert "(at the edge of the fit's range: start it nearer)" in est.markdown()
    # from a start nearer the truth, the same log gives it
    near = identify(log, free=free, params=p0.replace(d=-0.01), drive=d0)
    assert near.at_limit == [] and abs(near.estimate["d"] - truth.params.d) < 2e-3


def test_a_measured_parameter_held_at_its_value_widens_the_intervals_by_its_spread(robot, model_log):
    """Consider parameters: the wheel radius given one standard deviation too large (0.5 mm, a
    caliper's) moves the fitted resistance by about the same fraction, far outside the interval
    that takes the radius as exact; given with its spread it is held at its value (the
    estimates do not change) and the intervals widen to hold the truth."""
    free = ("mu", "k_t", "R")
    p0, d0 = measured(robot, free)
    sd = 5e-4
    p_off = p0.replace(r=p0.r + sd)
    exact = identify(model_log, free=free, params=p_off, drive=d0)
    wide = identify(model_log, free=free, params=p_off, drive=d0, measured_std={"r": sd})
    assert wide.free == free and wide.measured_std == {"r": sd}
    for n in free:
        assert wide.estimate[n] == pytest.approx(exact.estimate[n], rel=1e-9)
        assert wide.std[n] > exact.std[n]
    R, kr = robot.drive.R, robot.drive.k_t / robot.drive.R
    assert abs(exact.estimate["R"] / R - 1) > 0.004  # the radius's 0.8 % shows in R
    assert not exact.ci95["R"][0] < R < exact.ci95["R"][1]
    assert not exact.derived["k_t/R"][1] < kr < exact.derived["k_t/R"][2]
    assert wide.ci95["R"][0] < R < wide.ci95["R"][1]
    assert wide.derived["k_t/R"][1] < kr < wide.derived["k_t/R"][2]
    assert wide.std["R"] < 0.02 * R  # wider by what r's spread leaves open, not unbounded
    assert "Given as measured" in wide.markdown() and "r ± 0.0005" in wide.markdown()


@pytest.mark.parametrize("spread, message", [
    ({"mu": 0.1}, "measured_std: mu is free"),
    ({"wheel": 0.1}, "measured_std: unknown parameter name 'wheel'"),
    ({"r": -1e-3}, "measured_std\\['r'\\]"),
    ({"r": 0.1}, "measured_std\\['r'\\] = 0.1: must be below the parameter's value 0.06"),
    ([("r", 1e-3)], "expected a mapping"),
])
def test_bad_measurement_spreads_are_refused(model_log, spread, message):
    with pytest.raises(InputError, match=message):
        identify(model_log, free=("mu",), measured_std=spread)


def test_the_models_own_error_widens_the_named_intervals_in_quadrature(robot, model_log):
    """``model_std`` leaves the estimates where they are and widens each named figure's interval
    by its standard deviation in quadrature: in log for a positive one (mu), in metres for the
    offset d, relative to the value for the derived yaw inertia's; a figure it does not name keeps
    the fit's own interval."""
    free = ("mu", "I_c", "d")
    p0, d0 = measured(robot, free)
    plain = identify(model_log, free=free, params=p0, drive=d0)
    form = {"mu": 0.02, "d": 0.004, "yaw_inertia": 0.03}
    wide = identify(model_log, free=free, params=p0, drive=d0, model_std=form)
    assert wide.model_std == form and plain.model_std == {}
    assert plain.fit_ci95 == {**plain.ci95, "yaw_inertia": plain.derived["yaw_inertia"][1:]}
    for n in free:
        assert wide.estimate[n] == plain.estimate[n]
        assert wide.fit_ci95[n] == pytest.approx(plain.ci95[n], rel=1e-12)
    mu, (lo, hi), (flo, fhi) = wide.estimate["mu"], wide.ci95["mu"], wide.fit_ci95["mu"]
    assert math.log(hi / mu) == pytest.approx(math.hypot(math.log(fhi / mu), 1.96 * 0.02), rel=1e-9)
    assert math.log(mu / lo) == pytest.approx(math.hypot(math.log(mu / flo), 1.96 * 0.02), rel=1e-9)
    d, (lo, hi), (flo, fhi) = wide.estimate["d"], wide.ci95["d"], wide.fit_ci95["d"]
    assert hi - d == pytest.approx(math.hypot(fhi - d, 1.96 * 0.004), rel=1e-9)
    assert wide.std["d"] == pytest.approx(math.hypot(plain.std["d"], 0.004), rel=1e-9)
    v, lo, hi = wide.derived["yaw_inertia"]
    assert hi - v == pytest.approx(math.hypot(plain.derived["yaw_inertia"][2] - v, 1.96 * 0.03 * v), rel=1e-9)
    assert wide.ci95["I_c"] == wide.fit_ci95["I_c"] == pytest.approx(plain.ci95["I_c"], rel=1e-12)
    text = wide.markdown()
    assert "The model's own error in the intervals" in text and "mu ± 2 %" in text and "d ± 0.004 m" in text


@pytest.mark.parametrize("form, message", [
    ({"v_s": 0.1}, "model_std: 'v_s' is not a figure this fit reports; expected any of mu, R, k_t/R"),
    ({"yaw_inertia": 0.1}, "model_std: 'yaw_inertia' is not a figure this fit reports"),
    ({"mu": -0.1}, "model_std\\['mu'\\] = -0.1: must be in \\(0, 5\\]"),
    ({"mu": float("nan")}, "model_std\\['mu'\\]"),
    ({"mu": 0.0}, "model_std\\['mu'\\] = 0: must be in \\(0, 5\\]"),
    ([("mu", 0.1)], "model_std = .*expected a mapping"),
    ("drake", "model_std = 'drake': expected 'mujoco' or a mapping"),
    ("mujoco", "model_std = 'mujoco': measured for the fit of the default free parameters \\(mu, v_s, I_c, d, k_t, "
               "R\\) with the regularized friction law, not of mu, R with the regularized law"),
])
def test_bad_model_errors_are_refused(model_log, form, message):
    with pytest.raises(InputError, match=message):
        identify(model_log, free=("mu", "R"), model_std=form)


def test_the_models_own_error_measured_on_mujoco_is_for_the_default_fit():
    from a4wd1_codegen.identify import DEFAULT_FREE, MUJOCO_MODEL_STD, _check_model_std

    assert _check_model_std("mujoco", DEFAULT_FREE, "regularized", False) == MUJOCO_MODEL_STD
    assert set(MUJOCO_MODEL_STD) == {*DEFAULT_FREE, "k_t/R", "yaw_inertia"} - {"v_s"}
    with pytest.raises(InputError, match="not of mu, v_s, I_c, d, k_t, R with the bristle law"):
        _check_model_std("mujoco", DEFAULT_FREE, "bristle", False)


def test_the_models_own_error_is_not_at_the_truth(model_log):
    with pytest.raises(InputError, match="model_std and at_truth=True"):
        identify(model_log, free=("mu",), model_std={"mu": 0.01}, at_truth=True)


def test_block_programs_pair_each_move_with_its_reverse_within_the_battery():
    from a4wd1_codegen.drive import DriveParams
    from a4wd1_codegen.params import SkidSteerParams
    from a4wd1_codegen.studies.identification import BLOCK_LENGTH, Robot, block_plan, inside

    plan = block_plan(30.0, seed=4)
    rows = plan.meta["rows"]
    assert len(rows) % 2 == 0 and np.all(rows[0::2, 0] == rows[1::2, 0])
    assert np.all(rows[0::2, 1:] == -rows[1::2, 1:])
    assert np.all((rows[:, 0] >= BLOCK_LENGTH[0]) & (rows[:, 0] <= BLOCK_LENGTH[1]))
    assert np.abs(plan.V).max() <= 12.0 and plan.V.shape == (3000, 2)
    # a block that drives goes about `travel` at most: the nominal robot stays in the 2 m square
    log = run_plan("model", Robot(SkidSteerParams.paper(), DriveParams.a4wd1(), 0), plan)
    assert inside(log)
    assert block_plan(30.0, seed=4).V.tolist() == plan.V.tolist()  # seeded


def test_the_study_measures_the_given_parameters_with_a_users_errors():
    from a4wd1_codegen.studies.identification import MEASUREMENT_STD, measurement_std

    rob = draw_truth(3)
    exact, _ = measured(rob, DEFAULT_FREE)
    p, _ = measured(rob, DEFAULT_FREE, error=True)
    sd = measurement_std(rob.params)
    assert set(sd) == set(MEASUREMENT_STD) and sd["I_w"] == pytest.approx(0.1 * rob.params.I_w)
    z = [(getattr(p, n) - getattr(exact, n)) / s for n, s in sd.items()]
    assert all(v != 0.0 for v in z) and max(abs(v) for v in z) < 4.0
    assert measured(rob, DEFAULT_FREE, error=True)[0] == p  # seeded by the robot
    assert p.mu == exact.mu and p.d == exact.d  # the free ones still start at the presets


def test_name_value_options_parse_or_name_the_piece_that_is_not_one():
    from a4wd1_codegen.checks import name_values

    assert name_values("r=0.0005, L=0.003", "--measured-std") == {"r": 0.0005, "L": 0.003}
    for bad, piece in (("r:1", "'r:1'"), ("r=a", "'r=a'"), ("=1", "'=1'"), ("r=1,", "''")):
        with pytest.raises(InputError, match=f"--starts '{bad}': expected name=value.*, got {piece}"):
            name_values(bad, "--starts")
    with pytest.raises(InputError, match="--model-std 'mu=0.01, mu=0.02': mu given twice"):
        name_values("mu=0.01, mu=0.02", "--model-std")


def test_the_fit_ends_once_the_parameters_stop_moving_where_it_would_have_ended(monkeypatch):
    """On a MuJoCo log the damped steps crawl near the friction law's bend, moving the
    intervals' states and barely the parameters: the fit ends on the parameters' steps, in fewer
    steps, where the cost's criterion alone would have ended it, to a small part of a standard
    deviation."""
    import importlib

    idm = importlib.import_module("a4wd1_codegen.identify")
    robot = draw_truth(seed=17)
    log = run_plan("mujoco", robot, block_plan(7.0, seed=3))
    p0, d0 = measured(robot, DEFAULT_FREE)
    fast = identify(log, params=p0, drive=d0)
    monkeypatch.setattr(idm, "PARAMETER_STEP_TOL", 0.0)  # the cost's criterion alone
    slow = identify(log, params=p0, drive=d0)
    assert fast.iterations < slow.iterations
    for n in DEFAULT_FREE:
        assert abs(fast.estimate[n] - slow.estimate[n]) < 0.1 * slow.std[n], (n, fast.estimate[n], slow.estimate[n])
        assert fast.std[n] == pytest.approx(slow.std[n], rel=0.05)


def test_the_free_parameters_standard_deviations_are_the_inverses_diagonal():
    from a4wd1_codegen.identify import _free_sd

    rng = np.random.default_rng(0)
    A = rng.normal(size=(7, 7))
    H = A @ A.T + 0.1 * np.eye(7)
    sd = _free_sd(H, slice(2, 5))
    assert np.allclose(sd, np.sqrt(np.diag(np.linalg.inv(H))[2:5]))
    assert np.all(_free_sd(np.zeros((4, 4)), slice(1, 3)) == 0.0)  # singular: no step is small against it
