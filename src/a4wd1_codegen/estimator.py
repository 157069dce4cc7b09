r"""The skid-steer robot's state from what it measures: encoders, a gyro and late pose fixes.

>>> est = Estimator(SkidSteerParams.paper(), SensorSpec.preset("encoders+gyro+pose30"), dt=0.01)
>>> est.reset(pose0=(x_G, y_G, theta))
>>> est.update(t, meas)            # once per sample: meas as SensorSpec.measure gives it
>>> x = est.skid_state()           # the skid-steer layout (10) the controllers read

The filter is the generated extended Kalman filter of the skid-steer model
(``derive/models/skid_steer/estimator.py``: its state, model, noise and Jacobians): the functions
``ekf_predict``, ``ekf_update`` (encoders and gyro), ``ekf_update_pose`` and ``ekf_skid_state``, on
the compiled C (``backend="c"``, through :func:`~a4wd1_codegen.native.native_function`) or the
CasADi VM. Its state is :data:`STATE`, ``[x_G, y_G, theta, u, omega, a_u, a_omega, x0, alpha, s_d,
rho, b_g, phi_R, phi_L]``: the pose, the forward speed and yaw rate and their rates, the ICR offset
(lateral velocity ``-x0 omega``), the track-width scale and the slip offset of the slip-aware
encoder model, the rolling-radius scale (the wheels roll on ``rho r``: a radius measured a
millimetre off, a tyre flattened by its load), the gyro bias and the wheel angles.

Each :meth:`Estimator.update` predicts to the sample's time, fuses the wheel angles (from the
counts: a count ``c`` of the floor-quantized encoder stands for ``(c + 1/2) 2 pi / cpr``, the
middle of its interval) and the gyro, and, when ``meas["pose"]`` holds a fix, fuses it **at the
time it was taken** (``meas["pose_time"]``): the estimator keeps the last ``history`` seconds of
samples (the state and covariance before each, its measurements, the fixes that belong to it),
inserts the fix at its place, and replays the samples from there with the same functions. A fix
older than the history is dropped (counted in :attr:`Estimator.dropped`). ``delay="ignore"``
applies each fix as if it were taken now, for comparison only.

Noise figures (:class:`EstimatorNoise`): the sensors' from the :class:`SensorSpec` (the encoder's
quantization, the gyro's white noise over the sample and its resolution, the bias walk, the pose
noise) and the motion model's densities, from a preset measured on a plant (:data:`MOTION_PRESETS`).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from . import contract
from .artifacts import load
from .checks import in_range, positive, real_number, real_vector
from .errors import InputError, SimulationError
from .native import native_function
from .params import SkidSteerParams
from .paramset import ParamSet, parameters
from .sensors import SensorSpec

#: the estimator's state (the generated functions' ``xe``)
STATE = ("x_G", "y_G", "theta", "u", "omega", "a_u", "a_omega", "x0", "alpha", "s_d", "rho", "b_g", "phi_R",
         "phi_L")
#: the skid-steer layout of :meth:`Estimator.skid_state`
SKID_STATE = ("x_G", "y_G", "theta", "phi_R", "phi_L", "dx_G", "dy_G", "dtheta", "dphi_R", "dphi_L")
N = len(STATE)
_PHI = slice(STATE.index("phi_R"), STATE.index("phi_L") + 1)
_RHO = STATE.index("rho")
#: two times closer than this are the same instant [s] (a caller's clock rounding)
TIME_TOLERANCE = 1e-9
#: the smallest measurement noise the filter takes (a perfect sensor's figure is raised to it), SI
NOISE_FLOOR = 1e-6
#: the motion model's noise densities (SI, :data:`contract.ESTIMATOR_NOISE`), what the kinematic
#: model leaves out, for two kinds of floor. Each set was chosen so that the filter is consistent
#: (NEES and NIS near their means) over seeded Monte Carlo runs on Test 2 at 100 Hz with the
#: "encoders+gyro+pose30" sensors (docs/estimator.md):
#:
#: * ``"model"``: the skid-steer model's plant (``ModelRobot``): smooth accelerations (yaw
#:   acceleration 0.15 rad/s^2 rms once under way), a mean wheel speed that does not jitter;
#: * ``"mujoco"``: the MuJoCo robot at mu = 0.6, whose contacts chatter: its yaw rate and mean
#:   wheel speed jump by 0.007 rad/s and 1.9 mm/s rms from one sample to the next, so the white
#:   parts ``q_omega`` and ``q_slip_*`` are larger. The default: conservative on a smoother plant.
#:
#: Both: jerk densities ``q_a``, ``q_eps`` for the controller's accelerations (up to 0.5 m/s^2 and
#: 2.5 rad/s^2 at the start from rest); ``x0`` within 0.083..0.096 m and the sides' speed
#: difference over L omega within 1.00..1.07 over Test 2 on both plants, moving with the turn
#: (``q_x0``, ``q_alpha``, ``q_sd``; ``studies.estimation.plant_figures``).
MOTION_PRESETS: dict[str, dict[str, float]] = {
    "model": {"q_u": 0.0005, "q_omega": 0.001, "q_a": 0.1, "q_eps": 0.5, "q_x0": 0.001, "q_alpha": 0.03,
              "q_sd": 0.005, "q_rho": 0.0002, "q_slip_mean": 0.0001, "q_slip_diff": 0.0001},
    "mujoco": {"q_u": 0.0005, "q_omega": 0.05, "q_a": 0.1, "q_eps": 0.5, "q_x0": 0.002, "q_alpha": 0.03,
               "q_sd": 0.005, "q_rho": 0.0002, "q_slip_mean": 0.0005, "q_slip_diff": 0.0005},
}
#: the names of the motion figures
MOTION = tuple(MOTION_PRESETS["model"])
#: the motion preset by default
DEFAULT_MOTION = "mujoco"
#: the rolling-radius scale's prior standard deviation by default, with a pose source: a radius
#: of 60 mm known within 1.2 mm (a tyre measured with calipers, then flattened by its load).
#: Without a pose source the scale cannot be observed and is held at its start: every reading
#: then depends on u / rho, and a filter left free drifts along that direction (a lap of Test 2
#: on the model's robot: rho 1.00 -> 1.13, the position 146 mm off mid-lap against 24 mm held)
SIGMA_RHO = 0.02
#: the plausible rolling-radius scales [-]
RHO_RANGE = (0.5, 2.0)


@parameters
class EstimatorNoise(ParamSet):
    """The estimator's noise figures (SI; standard deviations or roots of densities).

    Attributes
    ----------
    q_u, q_omega : float
        Densities of the random forward and yaw acceleration [m/s^2/sqrt(Hz), rad/s^2/sqrt(Hz)].
    q_a, q_eps : float
        Jerk densities: the random walks of the held accelerations [m/s^3/sqrt(Hz), rad/s^3/sqrt(Hz)].
    q_x0, q_alpha : float
        Random walks of the ICR offset [m/sqrt(s)] and the track-width scale [1/sqrt(s)].
    q_sd, q_rho : float
        Random walks of the sides' slip offset [rad/s/sqrt(s)] and the rolling-radius scale [1/sqrt(s)].
    q_slip_mean, q_slip_diff : float
        Densities of the wheel-rate error the slip-aware side-speed model leaves [rad/s/sqrt(Hz)]:
        its part alike on both sides (the mean) and its part opposite on the two (half the difference).
    q_bias : float
        Gyro bias random walk [rad/s^2/sqrt(Hz)].
    r_enc : float
        Wheel-angle measurement noise [rad]: one count's quantization, (2 pi / cpr) / sqrt(12).
    r_gyro : float
        Gyro noise of one sample [rad/s]: the white noise averaged over the sample and the resolution's rounding.
    r_xy, r_theta : float
        Pose fix noise per axis [m] and in heading [rad].
    """

    QUANTITIES: ClassVar[tuple[contract.Quantity, ...]] = contract.ESTIMATOR_NOISE
    NAMES: ClassVar[tuple[str, ...]] = contract.names(contract.ESTIMATOR_NOISE)
    WHAT: ClassVar[str] = "noise figure"

    q_u: float
    q_omega: float
    q_a: float
    q_eps: float
    q_x0: float
    q_alpha: float
    q_sd: float
    q_rho: float
    q_slip_mean: float
    q_slip_diff: float
    q_bias: float
    r_enc: float
    r_gyro: float
    r_xy: float
    r_theta: float

    @classmethod
    def for_sensors(cls, sensors: SensorSpec, dt: float = 0.01, motion: str = DEFAULT_MOTION,
                    **figures: float) -> EstimatorNoise:
        """The figures for ``sensors`` sampled every ``dt`` [s]; the motion model's from the preset
        ``motion`` (:data:`MOTION_PRESETS`) unless given by name in ``figures``. A sensor's zero
        noise is raised to :data:`NOISE_FLOOR` (a Kalman update needs some). Without a pose
        source ``q_rho`` is 0: the rolling-radius scale is held (:data:`SIGMA_RHO`)."""
        if not isinstance(sensors, SensorSpec):
            raise InputError(f"sensors = {type(sensors).__name__} object: expected a SensorSpec")
        dt = positive(dt, "dt")
        if motion not in MOTION_PRESETS:
            raise InputError(f"motion = {motion!r}: expected one of {', '.join(map(repr, MOTION_PRESETS))}")
        unknown = sorted(set(figures) - set(MOTION))
        if unknown:
            raise InputError(f"unknown motion noise figure(s) {', '.join(unknown)}: expected any of {', '.join(MOTION)}")
        count = 2 * math.pi / sensors.encoder_cpr
        interval = max(dt, 1.0 / sensors.gyro_rate)  # the gyro's reading averages over the sample
        r_gyro = math.sqrt(sensors.gyro_sigma**2 / interval + sensors.gyro_lsb**2 / 12)
        held = {} if sensors.pose_rate > 0 else {"q_rho": 0.0}
        return cls(**{**MOTION_PRESETS[motion], **held, **figures}, q_bias=sensors.gyro_bias_walk,
                   r_enc=count / math.sqrt(12),
                   r_gyro=max(r_gyro, NOISE_FLOOR), r_xy=max(sensors.pose_sigma, NOISE_FLOOR),
                   r_theta=max(sensors.pose_sigma_theta, NOISE_FLOOR))

    @classmethod
    def paper(cls) -> EstimatorNoise:
        """The figures of the ``"encoders+gyro+pose30"`` sensors at 100 Hz, the default motion preset."""
        return cls.for_sensors(SensorSpec.preset("encoders+gyro+pose30"), 0.01)


@dataclass
class _Sample:
    """One sample of the history: its time and measurements, the fixes that belong to it (taken
    after the previous sample, up to this one), the estimate before it and after it."""

    t: float
    z_odo: np.ndarray
    fixes: list[tuple[float, np.ndarray]]
    start: tuple[float, np.ndarray, np.ndarray]  # (t, xe, P) the sample starts from
    x: np.ndarray
    P: np.ndarray
    nis_odo: float
    nis_fix: list[float]


class Estimator:
    """The skid-steer robot's EKF on the robot's sensors: :meth:`reset`, then :meth:`update` at each sample.

    Parameters
    ----------
    params : SkidSteerParams
        The estimator's model of the robot (the wheel radius and track are what it uses).
    sensors : SensorSpec
        The sensors the measurements come from (their noise figures, the encoder's resolution).
    dt : float
        The sample period [s] the gyro's noise is stated for (each update predicts by the
        actual time since the previous one).
    backend : str
        ``"c"`` (the compiled generated C) or ``"casadi"`` (the VM).
    noise : EstimatorNoise or None
        The noise figures; by default :meth:`EstimatorNoise.for_sensors` of ``sensors`` and ``motion``.
    delay : str
        ``"replay"``: a late fix is applied at the time it was taken; ``"ignore"``: as if taken now.
    history : float
        How far back [s] a late fix is still applied.
    motion : str
        The motion model's noise preset (:data:`MOTION_PRESETS`) when ``noise`` is not given.

    Attributes
    ----------
    state : np.ndarray
        The estimate (14), :data:`STATE`.
    P : np.ndarray
        Its covariance (14 x 14).
    nis : dict
        The normalized innovations squared of the last update: ``"odometry"`` (encoders and gyro,
        3 degrees of freedom) and ``"pose"`` (the fix fused at this update, 3 degrees of freedom,
        or ``None``).
    dropped : int
        Fixes older than the history, not applied.
    """

    def __init__(self, params: SkidSteerParams | None = None, sensors: SensorSpec | None = None, dt: float = 0.01,
                 backend: str = "c", noise: EstimatorNoise | None = None, delay: str = "replay", history: float = 0.5,
                 motion: str = DEFAULT_MOTION):
        params = SkidSteerParams.paper() if params is None else params
        if type(params) is not SkidSteerParams:
            raise InputError(f"params = {type(params).__name__} object: the estimator needs a SkidSteerParams")
        sensors = SensorSpec.preset("encoders+gyro+pose30") if sensors is None else sensors
        if not isinstance(sensors, SensorSpec):
            raise InputError(f"sensors = {type(sensors).__name__} object: expected a SensorSpec")
        self.dt = positive(dt, "dt")
        noise = EstimatorNoise.for_sensors(sensors, self.dt, motion) if noise is None else noise
        if not isinstance(noise, EstimatorNoise):
            raise InputError(f"noise = {type(noise).__name__} object: expected an EstimatorNoise")
        if noise.q_rho > 0 and sensors.pose_rate == 0:
            raise InputError(f"noise.q_rho = {noise.q_rho!r} with sensors that have no pose source: the rolling-radius "
                             "scale is not observable without one (a free one drifts); give q_rho = 0")
        if delay not in ("replay", "ignore"):
            raise InputError(f"delay = {delay!r}: expected 'replay' (apply a fix when it was taken) or 'ignore'")
        self.history = in_range(history, "history", 0.0, 60.0, unit="s", lo_open=False)
        self.params, self.sensors, self.noise, self.delay, self.backend = params, sensors, noise, delay, backend
        self._p = params.as_vector()
        self._n = noise.as_vector()
        self._count = 2 * math.pi / sensors.encoder_cpr
        fns = load(backend, model="skid_steer")
        self._calls = {name: self._caller(fns, name) for name in ("ekf_predict", "ekf_update", "ekf_update_pose",
                                                                     "ekf_skid_state")}
        self.reset()

    # --- the generated functions ----------------------------------------------------------------
    def _caller(self, fns, name: str):
        """``f(*inputs) -> outputs`` (numpy, each in its CasADi shape) of the generated ``name``."""
        f = fns[name]
        shapes = [(f.size1_out(i), f.size2_out(i)) for i in range(f.n_out())]
        if self.backend != "c":
            return lambda *args: [np.asarray(o, dtype=float).reshape(s) for o, s in zip(f.call(list(args)), shapes)]
        nf = native_function(name, "skid_steer")
        ins = [np.zeros(n) for n in nf.nnz_in]
        outs = [np.zeros(s[0] * s[1]) for s in shapes]
        in_addrs, out_addrs = nf.addresses(ins, outs)  # checked once: the buffers stay for the object's life

        def call(*args):
            for buf, a in zip(ins, args):
                buf[:] = np.ravel(a, order="F")  # CasADi's column-major layout
            nf.call_at(in_addrs, out_addrs)
            return [o.reshape(s, order="F").copy() for o, s in zip(outs, shapes)]

        return call

    def _predict(self, x: np.ndarray, P: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        xn, Pn, _ = self._calls["ekf_predict"](x, P, np.array([dt]), self._p, self._n)
        return xn.reshape(-1), Pn

    def _fuse(self, name: str, x: np.ndarray, P: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        xn, Pn, _, _, nis, _ = self._calls[name](x, P, z, self._p, self._n)
        return xn.reshape(-1), Pn, float(nis[0, 0])

    # --- the user's doors -----------------------------------------------------------------------
    def reset(self, pose0: Any = (0.0, 0.0, 0.0), *, sigma_pose: Any = (0.01, 0.01), velocity: Any = (0.0, 0.0),
              sigma_velocity: Any = (0.01, 0.01), sigma_acceleration: Any = (0.5, 2.0), x0: float | None = None,
              sigma_x0: float = 0.01,
              alpha: float = 1.0, sigma_alpha: float = 0.05, sigma_sd: float = 0.02, rho: float = 1.0,
              sigma_rho: float | None = None, sigma_bias: float | None = None, phi0: Any = (0.0, 0.0)) -> None:
        """Start afresh at ``pose0 = (x_G, y_G, theta)``; the first :meth:`update` is the start's time.

        The prior: the pose within ``sigma_pose = (m per axis, rad)``, the body velocity
        ``velocity = (u, omega)`` within ``sigma_velocity`` (at rest by default), the
        accelerations 0 within ``sigma_acceleration`` (m/s^2, rad/s^2), the ICR offset
        ``x0`` within ``sigma_x0`` [m] (by default at the axle nearer the mass centre,
        ``a sign(x_c)``: the more heavily loaded wheels roll while the others slide, measured
        x0 = 0.083..0.096 m with a = 0.095 m on the skid-steer model and MuJoCo over Test 2), the
        track-width scale ``alpha`` within ``sigma_alpha``, the slip offset 0 within ``sigma_sd``
        [rad/s] (the skid-steer model's floor has 0.012 rad/s), the rolling-radius scale ``rho``
        within ``sigma_rho`` (the wheels roll on ``rho r``: by default 1 within
        :data:`SIGMA_RHO` with a pose source, held at 1 without one; 0 holds it where it starts,
        for good if the noise's ``q_rho`` is 0 too), the gyro bias 0 within
        ``sigma_bias`` (the sensors' turn-on bias). The wheel angles start at the first
        update's counts; ``phi0``: the wheels' angles when the encoders read zero (for
        :meth:`skid_state`)."""
        pose = real_vector(pose0, "pose0", 3, ("x_G", "y_G", "theta"))
        sp = real_vector(sigma_pose, "sigma_pose", 2)
        vel = real_vector(velocity, "velocity", 2, ("u", "omega"))
        sv = real_vector(sigma_velocity, "sigma_velocity", 2)
        sa = real_vector(sigma_acceleration, "sigma_acceleration", 2)
        xc = self.params.mass_centre_offset
        x0 = self.params.a * float(np.sign(xc)) if x0 is None else real_number(x0, "x0", unit="m", what="", magnitude=None)
        alpha = real_number(alpha, "alpha", rule="> 0", what="", magnitude=None)
        rho = in_range(rho, "rho", *RHO_RANGE, lo_open=False)
        if sigma_rho is None:
            sigma_rho = SIGMA_RHO if self.sensors.pose_rate > 0 else 0.0
        sigma_rho = in_range(sigma_rho, "sigma_rho", 0.0, 0.5, lo_open=False)
        if sigma_rho > 0 and self.sensors.pose_rate == 0:
            raise InputError(f"sigma_rho = {sigma_rho!r} with sensors that have no pose source: the rolling-radius "
                             "scale is not observable without one (a free one drifts); give sigma_rho = 0")
        sb = self.sensors.gyro_bias if sigma_bias is None else real_number(sigma_bias, "sigma_bias", unit="rad/s",
                                                                          rule=">= 0", what="", magnitude=None)
        sigmas = [*sp[[0, 0, 1]], *sv, *sa, real_number(sigma_x0, "sigma_x0", unit="m", rule=">= 0", what="", magnitude=None),
                  real_number(sigma_alpha, "sigma_alpha", rule=">= 0", what="", magnitude=None),
                  real_number(sigma_sd, "sigma_sd", unit="rad/s", rule=">= 0", what="", magnitude=None),
                  sigma_rho, sb,
                  self.noise.r_enc, self.noise.r_enc]
        if any(v < 0 for v in sigmas):
            raise InputError(f"sigma_pose = {sp.tolist()}, sigma_velocity = {sv.tolist()}, sigma_acceleration = {sa.tolist()}: "
                             "standard deviations must be >= 0")
        self._phi0 = real_vector(phi0, "phi0", 2, ("phi_R", "phi_L"))
        self._x = np.array([*pose, *vel, 0.0, 0.0, x0, alpha, 0.0, rho, 0.0, 0.0, 0.0])
        var = np.maximum(np.array(sigmas), NOISE_FLOOR) ** 2
        if sigmas[_RHO] == 0.0:  # rho known: held exactly where it starts (with q_rho = 0, for good)
            var[_RHO] = 0.0
        self._P = np.diag(var)
        self._t: float | None = None
        self._counts = np.zeros(2)
        self._hist: deque[_Sample] = deque()
        self.dropped = 0
        self.nis: dict[str, float | None] = {"odometry": None, "pose": None}

    @property
    def state(self) -> np.ndarray:
        return self._x.copy()

    @property
    def P(self) -> np.ndarray:
        return self._P.copy()

    @property
    def t(self) -> float | None:
        """The time of the estimate (the last update's), ``None`` before the first."""
        return self._t

    def skid_state(self) -> np.ndarray:
        """The estimate in the skid-steer layout (10), :data:`SKID_STATE`: the wheel angles from the
        encoder counts (``phi0 + (c + 1/2) 2 pi / cpr``), the pose's and the wheels' rates from the
        estimated body velocity, ICR offset and track scale."""
        phi = self._phi0 + (self._counts + 0.5) * self._count
        return self._calls["ekf_skid_state"](self._x, phi, self._p)[0].reshape(-1)

    def update(self, t: float, meas: Mapping[str, Any]) -> None:
        """Fuse one sample's measurements ``meas`` (``SensorSpec.measure``'s dict) taken at ``t`` [s]."""
        t, counts, gyro, fix = self._read(t, meas)
        z = np.array([*((counts + 0.5) * self._count), gyro])
        if self._t is None:  # the first sample: the wheel angles start at its counts
            self._x[_PHI] = z[0:2]
            start = (t, self._x.copy(), self._P.copy())
        else:
            start = (self._t, self._x, self._P)
        sample = _Sample(t, z, [], start, self._x, self._P, math.nan, [])
        self._run(sample)
        self._hist.append(sample)
        while self._hist and self._hist[0].t < t - self.history - TIME_TOLERANCE:
            self._hist.popleft()
        self._t, self._counts = t, counts
        self.nis = {"odometry": sample.nis_odo, "pose": None}
        if fix is not None:
            self._fix(*fix)
        last = self._hist[-1]
        if not (np.all(np.isfinite(last.x)) and np.all(np.isfinite(last.P))):
            raise SimulationError(f"estimator at t = {t:g} s: the estimate is not finite")
        self._x, self._P = last.x, last.P

    # --- inside ----------------------------------------------------------------------------------
    def _read(self, t: Any, meas: Any) -> tuple[float, np.ndarray, float, tuple[float, np.ndarray] | None]:
        """The checked sample: time, counts, gyro and the fix (time, pose) or None; nothing changes on an error."""
        t = real_number(t, "t", unit="s", what="", magnitude=None)
        if self._t is not None and t < self._t - TIME_TOLERANCE:
            raise InputError(f"t = {t!r} s is before the previous update's t = {self._t!r} s: time must not go backwards "
                             "(reset() to start again)")
        if not isinstance(meas, Mapping):
            raise InputError(f"meas = {type(meas).__name__} object: expected a mapping with 'encoder' and 'gyro' "
                             "(and 'pose', 'pose_time')")
        missing = [k for k in ("encoder", "gyro") if k not in meas]
        if missing:
            raise InputError(f"meas has no {' or '.join(repr(k) for k in missing)}: expected the keys 'encoder', 'gyro' "
                             "(and 'pose', 'pose_time')")
        enc = np.asarray(meas["encoder"])
        if enc.shape != (2,) or enc.dtype.kind not in "iuf":
            raise InputError(f"meas['encoder'] = {meas['encoder']!r}: expected 2 integer counts [R, L]")
        if enc.dtype.kind == "f" and not (np.all(np.isfinite(enc)) and np.all(enc == np.round(enc))):
            raise InputError(f"meas['encoder'] = {enc.tolist()}: counts must be whole numbers")
        counts = enc.astype(float)
        gyro = real_number(meas["gyro"], "meas['gyro']", unit="rad/s", what="", magnitude=None)
        fix = None
        pose = meas.get("pose")
        if pose is not None:
            zp = real_vector(pose, "meas['pose']", 3, ("x_G", "y_G", "theta"))
            if meas.get("pose_time") is None:
                raise InputError("meas['pose_time'] is missing: a pose fix needs the time it was taken")
            tf = real_number(meas["pose_time"], "meas['pose_time']", unit="s", what="", magnitude=None)
            if tf > t + TIME_TOLERANCE:
                raise InputError(f"meas['pose_time'] = {tf!r} s is after t = {t!r} s: a fix cannot be taken in the future")
            fix = (t if self.delay == "ignore" else tf, zp)
        return t, counts, gyro, fix

    def _run(self, s: _Sample) -> None:
        """Process sample ``s`` from its start: each fix at its time, then the prediction to ``s.t``
        and the encoders and gyro."""
        tc, x, P = s.start
        s.nis_fix = []
        for tf, zp in s.fixes:
            if tf - tc > TIME_TOLERANCE:
                x, P = self._predict(x, P, tf - tc)
                tc = tf
            x, P, nis = self._fuse("ekf_update_pose", x, P, zp)
            s.nis_fix.append(nis)
        if s.t - tc > TIME_TOLERANCE:
            x, P = self._predict(x, P, s.t - tc)
        s.x, s.P, s.nis_odo = self._fuse("ekf_update", x, P, s.z_odo)

    def _fix(self, tf: float, zp: np.ndarray) -> None:
        """Insert the fix taken at ``tf`` into the sample it belongs to and replay from there."""
        hist = self._hist
        if tf < hist[0].start[0] - TIME_TOLERANCE:  # before the oldest sample kept
            self.dropped += 1
            return
        k = next(i for i, s in enumerate(hist) if s.t >= tf - TIME_TOLERANCE)  # tf <= t: the last sample at least
        s = hist[k]
        s.fixes = sorted([*s.fixes, (tf, zp)], key=lambda f: f[0])
        position = next(i for i, f in enumerate(s.fixes) if f[0] == tf and f[1] is zp)
        for i in range(k, len(hist)):
            if i > k:
                hist[i].start = (hist[i - 1].t, hist[i - 1].x, hist[i - 1].P)
            self._run(hist[i])
        self.nis = {"odometry": hist[-1].nis_odo, "pose": s.nis_fix[position]}


__all__ = ["DEFAULT_MOTION", "MOTION", "MOTION_PRESETS", "RHO_RANGE", "SIGMA_RHO", "SKID_STATE", "STATE", "Estimator", "EstimatorNoise"]
