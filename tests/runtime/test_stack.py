"""The stack on the robot's terms: voltages out, sensor readings in, the board's rate and delay.

Each run drives a plant that differs from the stack's model (a seeded draw of masses, inertias
and motor constants) by voltages only, and feeds the stack only what the sensors read."""

from __future__ import annotations

import numpy as np
import pytest

import a4wd1_codegen as a4
from a4wd1_codegen.mujoco_plant import MujocoRobot
from a4wd1_codegen.studies.robot import criteria, draw_robot, radius_markdown, radius_sweep, robot_monte_carlo, run_stack

REF = np.array([1.0, 0.0, 0.0, 0.3, 0.0, 0.0])


def test_contract_names_and_defaults():
    stack = a4.make_stack("skid_steer")
    assert stack.dt == 0.01 and stack.delay == 1
    assert stack.sensors == a4.SensorSpec.preset("encoders+gyro+pose30")
    assert stack.drive == a4.DriveParams.a4wd1()
    # the torque-speed envelope binds, not the torque bound; the speed bound is under no-load
    assert stack.controller.tau_max == pytest.approx(float(np.max(stack.drive.limits(np.zeros(2))[1])))
    assert stack.controller.dphi_max < stack.drive.no_load_speed


@pytest.mark.parametrize("kwargs, words", [
    ({"model": "paper"}, "unknown stack model"),
    ({"drive": 12.0}, "DriveParams"),
    ({"sensors": "encoders"}, "SensorSpec"),
    ({"params": a4.Params.paper()}, "SkidSteerParams"),
    ({"delay": 2}, "0 or 1"),
    ({"delay": True}, "0 or 1"),
    ({"dt": 0.0}, "dt"),
    ({"dt": float("nan")}, "dt"),
])
def test_bad_construction_is_one_line(kwargs, words):
    with pytest.raises(a4.InputError, match=words) as exc:
        a4.make_stack(**kwargs)
    assert "\n" not in str(exc.value)


def test_step_delays_the_command_by_one_sample():
    """With one sample of computation delay, the command returned at a sample is the one computed
    at the previous sample (the first is zero); without delay it is the current one."""
    sim_spec = a4.SensorSpec.preset("encoders+gyro+pose30")
    x = np.zeros(10)
    x[:3] = (1.0 - 0.12, 0.0, np.pi / 2)
    delayed = a4.make_stack(sensors=sim_spec)
    delayed.reset(x[:3])
    sim = sim_spec.simulator(3)
    out = [delayed.step(0.0, sim.measure(0.0, x), REF)]
    pending = [delayed._pending.copy()]
    for k in range(1, 5):
        t = k * 0.01
        out.append(delayed.step(t, sim.measure(t, x), REF))
        pending.append(delayed._pending.copy())
    assert np.all(out[0] == 0.0)
    for k in range(1, 5):
        assert np.array_equal(out[k], pending[k - 1])
    assert np.any(pending[-1] != 0.0)


def test_step_refuses_time_going_back_and_bad_reference():
    spec = a4.SensorSpec.preset("encoders+gyro")
    stack = a4.make_stack(sensors=spec)
    stack.reset((0.0, 0.0, 0.0))
    sim = spec.simulator(1)
    x = np.zeros(10)
    stack.step(0.0, sim.measure(0.0, x), REF)
    with pytest.raises(a4.InputError, match="not after"):
        stack.step(0.0, sim.measure(0.0, x), REF)
    with pytest.raises(a4.InputError, match="ref"):
        stack.step(0.01, sim.measure(0.01, x), REF[:4])
    with pytest.raises(a4.InputError, match="finite"):
        stack.step(0.02, sim.measure(0.02, x), np.full(6, np.nan))


def test_draw_is_seeded_and_within_its_spread():
    a, b, c = draw_robot(5), draw_robot(5), draw_robot(6)
    assert a == b and a != c
    nom, drive = a4.SkidSteerParams.paper(), a4.DriveParams.a4wd1()
    for name in ("m_c", "m_w", "m_m", "I_c", "I_w", "I_wz"):
        assert abs(getattr(a.params, name) / getattr(nom, name) - 1) <= 0.2 + 1e-12
    assert abs(a.drive.R / drive.R - 1) <= 0.1 + 1e-12
    assert a.drive.k_t / drive.k_t == pytest.approx(a.drive.k_e / drive.k_e)
    assert a.mu in (0.3, 0.6, 1.0)
    assert {draw_robot(s).mu for s in range(30)} == {0.3, 0.6, 1.0}


def test_stack_tracks_on_the_model_in_volts():
    """The generated model in volts, a drawn robot, pose fixes at 30 Hz, 30 ms late: the stack at
    100 Hz holds F on Test 2's ellipse, its voltages within the battery and currents within the
    driver's limit."""
    run = run_stack("model", draw_robot(2, mu=0.6), "encoders+gyro+pose30", duration=8.0)
    m = run.metrics
    ok, why = criteria(run)
    assert ok, (why, m)
    assert m["max_e_after_3s"] <= 0.02
    assert np.all(np.abs(run.volts) <= run.robot.drive.V_bat + 1e-9)
    assert np.max(np.abs(run.x_hat[:, :2] - run.x[:, :2])) < 0.02  # the estimate follows the truth


def test_a_wheel_radius_measured_wrong_is_learnt_with_fixes_and_held_without():
    """The stack given the radius 2 mm small (3.3 %) on the model's robot: with pose fixes its
    estimator's rolling-radius scale comes to the true radius over the given one and F's estimate
    stays as close to the truth as with the right radius. Without a pose source the scale cannot
    be observed and is held at 1, whatever the radius, and the wrong radius's estimate drifts
    away (measured over 10 s: 72 mm against 20 mm; with fixes 3.3 mm both)."""
    rows = radius_sweep((-2e-3, 0.0), duration=10.0, plant="model")
    by = {(err, pre): m for err, pre, m in rows}
    r = draw_robot(1).params.r
    wrong, right = by[(-2e-3, "encoders+gyro+pose30")], by[(0.0, "encoders+gyro+pose30")]
    assert wrong["final_rho"] == pytest.approx(r / (r - 2e-3), rel=2e-3)
    assert wrong["max_estimate_error"] < right["max_estimate_error"] + 1e-3
    blind_wrong, blind_right = by[(-2e-3, "encoders+gyro")], by[(0.0, "encoders+gyro")]
    assert blind_wrong["final_rho"] == blind_right["final_rho"] == 1.0
    assert blind_wrong["max_estimate_error"] > 2 * blind_right["max_estimate_error"]
    text = radius_markdown(rows)
    assert "| 58.0 (-2) | encoders+gyro+pose30 |" in text and text.count("\n") == len(rows) + 1


@pytest.mark.slow
@pytest.mark.parametrize("mu", [0.3, 1.0])
def test_stack_on_mujoco_meets_the_criteria(mu):
    """The done criteria on MuJoCo's robot with its own DC motors: Test 2 for 20 s."""
    run = run_stack("mujoco", draw_robot(1, mu=mu), "encoders+gyro+pose30")
    ok, why = criteria(run)
    assert ok, (why, run.metrics)


@pytest.mark.slow
def test_dead_reckoning_runs_and_drifts_more_than_with_fixes():
    """Without a pose source the stack completes the lap on its dead reckoning; its estimate ends
    farther from the truth than with the fixes."""
    blind = run_stack("mujoco", draw_robot(1, mu=0.6), "encoders+gyro", duration=20.0)
    fixed = run_stack("mujoco", draw_robot(1, mu=0.6), "encoders+gyro+pose30", duration=20.0)
    assert np.all(np.isfinite(blind.x_hat))
    assert blind.metrics["final_estimate_error"] > 2 * fixed.metrics["final_estimate_error"]


@pytest.mark.slow
def test_small_monte_carlo_on_mujoco():
    """A few drawn robots (the README's figure is measured over 200 by `a4wd1 stack --runs 200`)."""
    mc = robot_monte_carlo(runs=4, seed=10, workers=2)
    assert mc.max_e_after.shape == (4,)
    assert np.all(np.isfinite(mc.max_e_after))
    assert mc.percentile(95) <= 0.03
    assert np.all(mc.peak_volts <= 12.0 + 1e-9)


def test_every_drawn_robot_of_the_monte_carlo_builds_in_mujoco():
    """The 200 robots of the README's Monte Carlo are rigid bodies MuJoCo accepts (a wheel's spin
    inertia at most the sum of its other two)."""
    for seed in range(200):
        r = draw_robot(seed)
        MujocoRobot(r.params, drive=r.drive)
