"""The skid-steer estimator (the generated EKF, ``a4wd1_codegen.estimator``) on the skid-steer model's
plant with simulated sensors: consistency over a seeded Monte Carlo, late fixes replayed at their
time, dead reckoning's drift over a lap; the generated functions (VM and C, Jacobians, covariance)
and the checked doors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from a4wd1_codegen import Estimator, EstimatorNoise, InputError, SensorSpec, SkidSteerParams, load
from a4wd1_codegen.estimator import MOTION_PRESETS, SKID_STATE, STATE
from a4wd1_codegen.studies import estimation as E

SKID = SkidSteerParams.paper()
POSE30 = SensorSpec.preset("encoders+gyro+pose30")
DEAD = SensorSpec.preset("encoders+gyro")
N = len(STATE)
PHI = slice(STATE.index("phi_R"), STATE.index("phi_L") + 1)
NOISE_INDEX = {name: i for i, name in enumerate(EstimatorNoise.NAMES)}


@pytest.fixture(scope="module")
def truth():
    """One lap of Test 2 on the skid-steer model at mu = 0.6, 100 Hz (about 2 s to compute)."""
    return E.truth("model", 0.6, duration=20.0, dt=0.01)


@pytest.fixture(scope="module")
def vm():
    return load("casadi", model="skid_steer")


def _state(rng: np.random.Generator, omega: float | None = None) -> np.ndarray:
    """A plausible estimator state: pose, speeds, accelerations, ICR, track scale, slip, rolling-radius
    scale, bias, wheel angles."""
    om = rng.uniform(-1, 1) if omega is None else omega
    return np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-4, 4), rng.uniform(-0.4, 0.4), om,
                     rng.uniform(-0.5, 0.5), rng.uniform(-2, 2), rng.uniform(-0.05, 0.1), rng.uniform(0.95, 1.1),
                     rng.uniform(-0.02, 0.02), rng.uniform(0.97, 1.03), rng.uniform(-0.01, 0.01), rng.uniform(-50, 50),
                     rng.uniform(-50, 50)])


def _covariance(rng: np.random.Generator) -> np.ndarray:
    A = rng.normal(size=(N, N)) * 0.01
    return A @ A.T + 1e-6 * np.eye(N)


def _noise(motion: str = "model") -> np.ndarray:
    return EstimatorNoise.for_sensors(POSE30, 0.01, motion).as_vector()


# --- the measured claims -------------------------------------------------------------------------
def test_consistency_over_a_monte_carlo(truth):
    """12 windows of 4 s spread over the lap, each with its own sensor seed and a start drawn from the
    prior. At each sample the runs' mean NEES (pose and velocity, 5 dof) and NIS (3 dof each) of a
    consistent filter lies within [chi2_0.025(12 n), chi2_0.975(12 n)] / 12 with probability 0.95:
    NEES 3.37..6.94, NIS 1.78..4.54. The mean over the samples must lie within those bounds, and at
    least 80 % of the samples (measured: 98 %, 84 %, 99 %; samples are correlated in time)."""
    c = E.consistency(truth, POSE30, runs=12, duration=4.0, motion="model")
    assert c.nees.bounds == pytest.approx((3.37, 6.94), abs=0.01)
    for stat in (c.nees, c.nis_odometry, c.nis_pose):
        lo, hi = stat.bounds
        assert lo <= stat.mean <= hi, stat
        assert stat.inside >= 0.8, stat
    assert c.position_rms < 0.002  # after each run's first second (the prior's 1 cm settling): measured 0.75 mm


def test_late_fixes_replayed_beat_fixes_applied_as_if_current(truth):
    """The 30 ms late fixes applied when they were taken give a several times smaller pose error than
    the same fixes applied on arrival (same runs, same seeds; measured 0.74 mm and 1.6 mrad against
    8.1 mm and 9.3 mrad rms)."""
    d = E.delay_comparison(truth, POSE30, runs=5, duration=4.0, motion="model")
    (pos_r, head_r), (pos_i, head_i) = d["replay"], d["ignore"]
    assert pos_r < 0.25 * pos_i and head_r < 0.25 * head_i, d


def test_dead_reckoning_drifts_and_fixes_hold_it(truth):
    """With encoders and gyro only the estimate drifts over one lap (20 s, about 5 m): finite, below
    2 % of the distance (measured 17 mm), and far above the drift with the pose fixes (0.2 mm)."""
    dead = E.lap_drift(truth, DEAD, seed=0, motion="model")
    assert EstimatorNoise.for_sensors(DEAD, 0.01).q_rho == 0.0  # no pose source: the radius's scale is held
    fixed = E.lap_drift(truth, POSE30, seed=0, motion="model")
    assert all(math.isfinite(v) for v in (dead.position, dead.heading, fixed.position, fixed.heading))
    assert dead.position < 0.1 and dead.heading < 0.05
    assert dead.position > 10 * fixed.position
    # the estimator knows it is drifting: its own uncertainty grows to the drift's order
    assert dead.sigma_position > 10 * fixed.sigma_position and dead.position < 4 * dead.sigma_position


def test_a_late_fix_replayed_equals_the_fix_on_time(truth):
    """The replay is exact: a stream whose fixes arrive 30 ms late ends where the same stream with
    each fix delivered at the sample it was taken at ends (once every fix has arrived)."""
    sim = POSE30.simulator(11)
    stream = [(float(truth.t[k]), sim.measure(float(truth.t[k]), truth.x[k])) for k in range(150)]
    on_time = [(t, {**m, "pose": None, "pose_time": None}) for t, m in stream]
    index = {round(t, 9): i for i, (t, _) in enumerate(stream)}
    for _, m in stream:
        if m["pose"] is not None:
            i = index[round(m["pose_time"], 9)]
            on_time[i][1].update(pose=m["pose"], pose_time=m["pose_time"])
    ends = []
    for meas in (stream, on_time):
        est = Estimator(SKID, POSE30, 0.01, motion="model")
        est.reset(truth.x[0, :3])
        for t, m in meas:
            est.update(t, m)
        ends.append((est.state, est.P))
    assert np.allclose(ends[0][0], ends[1][0], rtol=0, atol=1e-12)
    assert np.allclose(ends[0][1], ends[1][1], rtol=0, atol=1e-15)


def test_skid_state_follows_the_plant(truth):
    """The estimate in the skid-steer layout after 3 s with pose fixes: the pose within a few mm,
    the wheel angles from the counts within a count, the rates near the plant's."""
    sim = POSE30.simulator(5)
    est = Estimator(SKID, POSE30, 0.01, motion="model")
    est.reset(truth.x[0, :3])
    for k in range(301):
        est.update(float(truth.t[k]), sim.measure(float(truth.t[k]), truth.x[k]))
    x, xt = est.skid_state(), truth.x[300]
    assert x.shape == (len(SKID_STATE),)
    assert np.hypot(*(x[0:2] - xt[0:2])) < 0.003 and abs(x[2] - xt[2]) < 0.01
    assert np.all(np.abs(x[3:5] - (xt[3:5] - truth.x[0, 3:5])) <= 2 * np.pi / POSE30.encoder_cpr)
    assert np.all(np.abs(x[5:8] - xt[5:8]) < 0.01) and np.all(np.abs(x[8:10] - xt[8:10]) < 0.1)
    # the slip-aware model: the estimated wheel rates differ from the no-slip ones (u +- l omega) / r
    u, om = est.state[3], est.state[4]
    no_slip = np.array([u + SKID.L / 2 * om, u - SKID.L / 2 * om]) / SKID.r
    assert np.abs(x[8:10] - xt[8:10]).max() < np.abs(no_slip - xt[8:10]).max()


@pytest.mark.parametrize("error", [-1.4e-3, 1.4e-3])
def test_a_radius_measured_wrong_is_learnt_from_the_fixes(truth, error):
    """Given a wheel radius 1.4 mm off (2.3 %), the filter learns the rolling-radius scale from the
    pose fixes within a lap (rho -> r_true / r_given) and keeps the pose within millimetres. With
    rho held at 1 it takes the encoders' wrong speed and lags the truth by the distance the error
    accumulates between fixes (measured: 0.65 mm against 18 mm rms after 5 s)."""
    given = SKID.replace(r=SKID.r + error)
    errs = []
    for sigma_rho in (None, 0.0):
        sim = POSE30.simulator(7)
        noise = EstimatorNoise.for_sensors(POSE30, 0.01, "model", **({} if sigma_rho is None else {"q_rho": 0.0}))
        est = Estimator(given, POSE30, 0.01, noise=noise)
        est.reset(truth.x[0, :3], **({} if sigma_rho is None else {"sigma_rho": 0.0}))
        e = []
        for k in range(len(truth.t)):
            est.update(float(truth.t[k]), sim.measure(float(truth.t[k]), truth.x[k]))
            if truth.t[k] >= 5.0:
                e.append(np.hypot(*(est.state[0:2] - truth.x[k, 0:2])))
        errs.append(math.sqrt(np.mean(np.square(e))))
        rho = est.state[STATE.index("rho")]
        if sigma_rho is None:
            assert rho == pytest.approx(SKID.r / given.r, rel=1e-3)
            assert abs(rho - SKID.r / given.r) < 3 * math.sqrt(est.P[STATE.index("rho"), STATE.index("rho")])
        else:  # held exactly: its row and column of P stay zero, so nothing else feels it
            assert rho == 1.0 and not est.P[STATE.index("rho")].any() and not est.P[:, STATE.index("rho")].any()
    learnt, held = errs
    assert learnt < 0.0015 and held > 10 * learnt, errs


def test_a_fix_older_than_the_history_is_dropped(truth):
    est = Estimator(SKID, POSE30, 0.01, history=0.1)
    est.reset(truth.x[0, :3])
    enc = np.zeros(2, dtype=np.int64)
    for k in range(30):
        est.update(0.01 * k, {"encoder": enc, "gyro": 0.0, "pose": None, "pose_time": None})
    before = est.state
    est.update(0.30, {"encoder": enc, "gyro": 0.0, "pose": np.array([1.0, 0.0, 0.0]), "pose_time": 0.05})
    assert est.dropped == 1 and est.nis["pose"] is None
    assert abs(est.state[0] - before[0]) < 1e-6  # the old fix moved nothing


# --- the generated functions ---------------------------------------------------------------------
@pytest.mark.parametrize("name", ["ekf_predict", "ekf_update", "ekf_update_pose", "ekf_skid_state"])
def test_casadi_vm_and_c_agree(vm, name):
    c = load("c", model="skid_steer")
    rng = np.random.default_rng(3)
    for _ in range(5):
        x, P = _state(rng), _covariance(rng)
        args = {"ekf_predict": (x, P, 0.01, SKID.as_vector(), _noise()),
                "ekf_update": (x, P, [x[PHI][0] + 1e-3, x[PHI][1] - 1e-3, x[4] + 0.01], SKID.as_vector(), _noise()),
                "ekf_update_pose": (x, P, [x[0] + 0.01, x[1], x[2] + 6.3], SKID.as_vector(), _noise()),
                "ekf_skid_state": (x, x[PHI], SKID.as_vector())}[name]
        for a, b in zip(vm[name].call(list(args)), c[name].call(list(args))):
            assert np.allclose(np.asarray(a), np.asarray(b), rtol=1e-10, atol=1e-13)


def test_the_estimator_runs_the_same_on_both_backends(truth):
    sim = [POSE30.simulator(2) for _ in range(2)]
    ests = [Estimator(SKID, POSE30, 0.01, backend=b) for b in ("c", "casadi")]
    for est in ests:
        est.reset(truth.x[0, :3])
    for k in range(60):
        for s, est in zip(sim, ests):
            est.update(float(truth.t[k]), s.measure(float(truth.t[k]), truth.x[k]))
    assert np.allclose(ests[0].state, ests[1].state, rtol=0, atol=1e-11)
    assert np.allclose(ests[0].P, ests[1].P, rtol=0, atol=1e-14)


def _fd(f, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = []
    for i in range(x.size):
        d = np.zeros_like(x)
        d[i] = h * max(1.0, abs(x[i]))
        cols.append((f(x + d) - f(x - d)) / (2 * d[i]))
    return np.column_stack(cols)


@pytest.mark.parametrize("omega", [None, 1e-5, 0.0])  # the sinc's series branch at a small yaw rate
def test_jacobians_against_finite_differences(vm, omega):
    rng = np.random.default_rng(8)
    p, nv = SKID.as_vector(), _noise()
    for _ in range(4):
        x, P = _state(rng, omega), _covariance(rng)
        xn, _, F = vm["ekf_predict"](x, P, 0.02, p, nv)
        fd = _fd(lambda v: np.asarray(vm["ekf_predict"](v, P, 0.02, p, nv)[0]).ravel(), x)
        assert np.allclose(np.asarray(F), fd, rtol=1e-6, atol=1e-8)
        for name, z in (("ekf_update", [1.0, -1.0, 0.3]), ("ekf_update_pose", [0.1, 0.2, 0.3])):
            H = np.asarray(vm[name](x, P, z, p, nv)[5])
            fd = _fd(lambda v, name=name, z=z: np.asarray(vm[name](v, P, z, p, nv)[2]).ravel(), x)
            assert np.allclose(-H, fd, rtol=1e-6, atol=1e-8)


def test_covariance_symmetric_positive_and_joseph(vm):
    """Q is positive semidefinite; each update's P is symmetric, positive and equals the Joseph form
    (I - K H) P (I - K H)^T + K R K^T; the pose innovation's heading is wrapped."""
    rng = np.random.default_rng(4)
    p, nv = SKID.as_vector(), _noise()
    R_odo = np.diag([nv[NOISE_INDEX["r_enc"]] ** 2] * 2 + [nv[NOISE_INDEX["r_gyro"]] ** 2])
    for _ in range(5):
        x, P = _state(rng), _covariance(rng)
        _, Pn, F = (np.asarray(o) for o in vm["ekf_predict"](x, P, 0.01, p, nv))
        assert np.linalg.eigvalsh(Pn - F @ P @ F.T).min() > -1e-15
        z = np.array([x[PHI][0] + 2e-3, x[PHI][1], x[4] + x[STATE.index("b_g")] + 0.02])
        xu, Pu, nu, S, nis, H = (np.asarray(o) for o in vm["ekf_update"](x, P, z, p, nv))
        assert np.allclose(nu.ravel(), [2e-3, 0.0, 0.02], rtol=0, atol=1e-12)
        K = P @ H.T @ np.linalg.inv(S)
        joseph = (np.eye(N) - K @ H) @ P @ (np.eye(N) - K @ H).T + K @ R_odo @ K.T
        assert np.array_equal(Pu, Pu.T) and np.linalg.eigvalsh(Pu).min() > 0
        assert np.allclose(Pu, joseph, rtol=1e-9, atol=1e-14)
        assert np.allclose(xu.ravel(), x + K @ nu.ravel(), rtol=1e-9, atol=1e-12)
        assert nis.item() == pytest.approx((nu.T @ np.linalg.solve(S, nu)).item(), rel=1e-9)
        nu_p = np.asarray(vm["ekf_update_pose"](x, P, [x[0], x[1], x[2] + 2 * np.pi + 0.1], p, nv)[2]).ravel()
        assert nu_p[2] == pytest.approx(0.1)


def test_noise_figures_from_the_sensors():
    n = EstimatorNoise.for_sensors(POSE30, 0.01, "mujoco")
    assert n.r_enc == pytest.approx(2 * np.pi / 12000 / np.sqrt(12))
    assert n.r_gyro == pytest.approx(np.sqrt(POSE30.gyro_sigma**2 / 0.01 + POSE30.gyro_lsb**2 / 12))
    assert (n.r_xy, n.r_theta, n.q_bias) == (POSE30.pose_sigma, POSE30.pose_sigma_theta, POSE30.gyro_bias_walk)
    assert n.q_omega == MOTION_PRESETS["mujoco"]["q_omega"]
    perfect = EstimatorNoise.for_sensors(SensorSpec.preset("perfect"), 0.01)
    assert perfect.r_gyro > 0 and perfect.r_xy > 0  # raised to the floor: a Kalman update needs some noise
    assert EstimatorNoise.for_sensors(POSE30, 0.01, q_a=0.3).q_a == 0.3


# --- the checked doors ---------------------------------------------------------------------------
GOOD = {"encoder": np.array([3, -2], dtype=np.int64), "gyro": 0.01, "pose": None, "pose_time": None}


@pytest.mark.parametrize("meas, message", [
    ({"gyro": 0.0}, "no 'encoder'"),
    ({"encoder": np.zeros(2, dtype=np.int64)}, "no 'gyro'"),
    ([1, 2], "expected a mapping"),
    ({**GOOD, "encoder": np.zeros(3, dtype=np.int64)}, "expected 2 integer counts"),
    ({**GOOD, "encoder": np.array([1.5, 2.0])}, "whole numbers"),
    ({**GOOD, "encoder": np.array(["a", "b"])}, "expected 2 integer counts"),
    ({**GOOD, "gyro": float("nan")}, "must be finite"),
    ({**GOOD, "gyro": "fast"}, "real number"),
    ({**GOOD, "pose": np.array([0.0, np.nan, 0.0]), "pose_time": 0.0}, "not finite"),
    ({**GOOD, "pose": np.zeros(2), "pose_time": 0.0}, "shape"),
    ({**GOOD, "pose": np.zeros(3)}, "pose_time"),
    ({**GOOD, "pose": np.zeros(3), "pose_time": 0.5}, "in the future"),
])
def test_bad_measurements_are_refused_and_change_nothing(meas, message):
    est = Estimator(SKID, POSE30, 0.01)
    est.reset((0.1, 0.2, 0.3))
    est.update(0.0, GOOD)
    before, P = est.state, est.P
    with pytest.raises(InputError, match=message):
        est.update(0.01, meas)
    assert np.array_equal(est.state, before) and np.array_equal(est.P, P) and est.t == 0.0


def test_time_must_not_go_backwards():
    est = Estimator(SKID, POSE30, 0.01)
    est.reset()
    est.update(1.0, GOOD)
    with pytest.raises(InputError, match="backwards"):
        est.update(0.99, GOOD)
    with pytest.raises(InputError, match="t ="):
        est.update(float("inf"), GOOD)


@pytest.mark.parametrize("kwargs, message", [
    ({"params": object()}, "SkidSteerParams"),
    ({"sensors": "encoders+gyro"}, "SensorSpec"),
    ({"dt": 0.0}, "dt"),
    ({"delay": "later"}, "delay"),
    ({"noise": [1, 2]}, "EstimatorNoise"),
    ({"motion": "ice"}, "motion"),
    ({"history": -1.0}, "history"),
    ({"sensors": DEAD, "noise": EstimatorNoise.paper()}, r"noise.q_rho = 0.0002 with sensors that have no pose source"),
])
def test_bad_construction_is_refused(kwargs, message):
    with pytest.raises(InputError, match=message):
        Estimator(**{"params": SKID, "sensors": POSE30, **kwargs})


def test_bad_reset_is_refused():
    est = Estimator(SKID, POSE30, 0.01)
    with pytest.raises(InputError, match="pose0"):
        est.reset((0.0, 0.0))
    with pytest.raises(InputError, match="sigma_pose"):
        est.reset((0.0, 0.0, 0.0), sigma_pose=(-0.01, 0.01))
    with pytest.raises(InputError, match="alpha"):
        est.reset((0.0, 0.0, 0.0), alpha=0.0)
    for bad, rule in ((0.0, r"rho = 0: must be in \[0.5, 2\]"), (float("nan"), "rho = nan"), (True, "rho"),
                      ("1", "rho"), (3.0, r"\[0.5, 2\]")):
        with pytest.raises(InputError, match=rule):
            est.reset((0.0, 0.0, 0.0), rho=bad)
    for bad in (-0.01, 0.6, float("inf")):
        with pytest.raises(InputError, match="sigma_rho"):
            est.reset((0.0, 0.0, 0.0), sigma_rho=bad)
    with pytest.raises(InputError, match="sigma_rho = 0.02 with sensors that have no pose source"):
        Estimator(SKID, DEAD, 0.01).reset((0.0, 0.0, 0.0), sigma_rho=0.02)
