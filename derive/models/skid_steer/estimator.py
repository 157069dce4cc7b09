r"""An extended Kalman filter for the skid-steer robot, composed in CasADi SX on the model's geometry.

It estimates what the skid-steer controller (``control.py``) reads, from what the A4WD1 has:
wheel encoders, a yaw gyro and, when there is one, a late absolute pose fix.

**State** (14), ``xe = [x_G, y_G, theta, u, omega, a_u, a_omega, x0, alpha, s_d, rho, b_g, phi_R, phi_L]``:

* the pose of G, the body velocity (``u`` forward, ``omega`` yaw rate) and its rates ``a_u``,
  ``a_omega``. The lateral velocity is not a state of its own: a skid-steer robot turns about the
  point of zero lateral velocity at ``x0`` ahead of G, so ``w = -x0 omega`` (the relation the
  controller's ICR adaptation uses). The accelerations are states because a robot under a
  controller accelerates smoothly: a random-acceleration model (white acceleration) that covers
  the start from rest is several times too uncertain once the robot cruises, a held acceleration
  with a random walk (white jerk) is right in both;
* ``x0``, that ICR offset;
* ``alpha`` and ``s_d``, the slip-aware encoder model: the sides' wheels slide while the robot
  turns, so their speeds are not the body's, ``rho r dphi_{R,L} = u +- (L/2) (alpha omega + s_d
  tanh(omega / OMEGA_SLIP))``. ``alpha`` is the effective track-width scale of the sides' ICRs
  (1 without slip; it holds MuJoCo's floor, 1.00..1.05 over Test 2); ``s_d`` a yaw-rate offset of
  the slip, set in over ``OMEGA_SLIP`` (it holds the skid-steer model's regularized Coulomb floor,
  where ``r (dphi_R - dphi_L) / L - omega`` stays at 0.012 rad/s whatever the turn rate, which a
  scale alone would follow only by changing with omega);
* ``rho``, the rolling-radius scale: the wheels roll on ``rho r``, not on the radius ``r`` the
  model was given. A radius measured 1 mm off (1.7 %) or a tyre pressed flatter under the load
  makes the encoders read the same fraction too fast or too slow at every speed (a driven
  wheel's longitudinal slip, which follows the traction force, shows in it only on average);
  with the scale held at 1 the filter takes the encoders' speed over the pose fixes' and lags the
  truth by the distance that fraction accumulates between them (15-20 mm on Test 2 for a radius
  1.4 mm off, with fixes at 30 Hz). The fixes make it observable whenever the robot drives.
  Without a pose source every reading depends on ``u / rho`` alone, and the runtime holds it at
  its start (its prior variance and random walk zero);
* ``b_g``, the gyro's bias;
* ``phi_R, phi_L``, the wheel angles since reset that the side speeds integrate to. The encoder
  increment over a sample is the difference of two consecutive counts. Fed as a speed
  measurement, its quantization error would be the difference of two uniform errors, correlated
  from one sample to the next (a moving average, which a Kalman filter takes for white noise),
  and it would be the mean speed over the sample, not the speed at its end. With the angles in
  the state, the count since reset is the measurement, its quantization is white noise on the
  angle, and the increment over the sample is exactly what the filter predicts from its previous
  angle and its velocity estimate.

**Extended, not unscented.** The measurements are linear in the state; the nonlinearities are the
pose's rotation over a sample (``omega dt``, a few hundredths of a radian at 100 Hz) and the
products ``alpha omega``, ``x0 omega`` of well-known factors, where the linearization error is
far below the noise. The EKF's Jacobians come exactly from CasADi's algorithmic differentiation
of the same SX expressions, and its C is a fixed sequence of operations without a square root
(the innovation covariance is factored by LDL^T); a UKF's 29 sigma points and a matrix square
root per step would cost many times as much for no gain here.

**Prediction** over ``dt``: the accelerations, ``x0``, ``alpha``, ``s_d``, ``rho`` and the bias are held,
the speeds change linearly, and the pose moves along the arc of the step's mean speeds
``u_m = u + a_u dt/2``, ``omega_m = omega + a_omega dt/2`` (exact for constant speeds; the rest
is of order ``a omega dt^3``, below a micrometre):

.. math::

    \Delta [x_G, y_G] = dt\, \mathrm{sinc}(\omega_m dt/2)\, R(\theta + \omega_m dt/2) [u_m, -x_0 \omega_m]^T,
    \quad \Delta\theta = \omega_m dt, \quad \Delta\phi_{R,L} = dt\, (u_m \pm v(\omega_m)) / (\rho r)

(``sinc(a) = sin(a)/a``, its series below ``SINC_SERIES``; ``v`` the half difference of the side
speeds above). The noise enters as white noise on the rates of ``u``, ``omega`` (densities
``q_u``, ``q_omega``: what the held acceleration misses within a sample), ``a_u``, ``a_omega``
(``q_a``, ``q_eps``: the jerk), ``x0``, ``alpha``, ``s_d``, ``rho``, ``b_g`` (random walks ``q_x0``,
``q_alpha``, ``q_sd``, ``q_rho``, ``q_bias``) and ``phi_R``, ``phi_L``: the slip the side-speed model leaves
out, as a mean part alike on both sides (``q_slip_mean``) and a part opposite on the two
(``q_slip_diff``). With ``A`` the continuous model's Jacobian and ``Q_c`` those densities
squared, the discrete covariance is Van Loan's integral with the transition's series to
``ORDER`` = 3,

.. math::

    Q = \int_0^{dt} \Phi(s) Q_c \Phi(s)^T ds = \sum_{i,j=0}^{3} \frac{A^i Q_c A^{jT} dt^{i+j+1}}{i!\, j!\, (i+j+1)},
    \quad \Phi(s) = \sum_{k=0}^{3} \frac{(A s)^k}{k!},

exact for the linearized model, whose longest chain has four integrators (yaw jerk to yaw
acceleration, yaw rate, heading and position: ``A^4 = 0``), and positive semidefinite however
it is truncated (an integral of such terms). ``P <- F P F^T + Q`` with ``F`` the Jacobian of the
discrete step.

**Updates**: ``z_odo = [phi_R, phi_L, gyro]`` (wheel angles from the counts, the gyro's sample) with
``h = [phi_R, phi_L, omega + b_g]``; the pose fix ``z_pose = [x_G, y_G, theta]`` with the heading's
innovation wrapped to [-pi, pi]. Each in Joseph form, ``P <- (I - K H) P (I - K H)^T + K R K^T``,
symmetrized, with the innovation ``nu``, its covariance ``S`` and ``nis = nu^T S^-1 nu`` among the
outputs (``S`` factored by LDL^T). A fix that arrives late is applied at the time it was taken by
the runtime (``a4wd1_codegen.estimator``: history and replay), with these same functions.
"""

from __future__ import annotations

import math

import casadi as ca

from a4wd1_codegen import contract

from ...codegen.free import ldl_solve
from ...core import symbols as s

#: the estimator's state
STATE = ("x_G", "y_G", "theta", "u", "omega", "a_u", "a_omega", "x0", "alpha", "s_d", "rho", "b_g", "phi_R",
         "phi_L")
#: its units, in order
UNITS = ("m", "m", "rad", "m/s", "rad/s", "m/s^2", "rad/s^2", "m", "1", "rad/s", "1", "rad/s", "rad", "rad")
#: the yaw rate over which the sides' slip offset s_d sets in, tanh(omega / OMEGA_SLIP) [rad/s]
OMEGA_SLIP = 0.05
#: the noise figures (the input ``noise``), the contract's order
NOISE = contract.names(contract.ESTIMATOR_NOISE)
#: the half yaw step below which sinc uses its series 1 - a^2/6 + a^4/120 [rad]
SINC_SERIES = 1e-3
N = len(STATE)
_I = {name: i for i, name in enumerate(STATE)}


def _geometry(p: ca.SX, model) -> tuple[ca.SX, ca.SX]:
    """The wheel radius and half the track from the model's parameter vector."""
    return p[model.params.index(s.r)], p[model.params.index(s.L)] / 2


def _sinc(a: ca.SX) -> ca.SX:
    """sin(a)/a, by its series near 0 (both branches finite, so their derivatives are too)."""
    big = ca.fabs(a) > SINC_SERIES
    a_safe = ca.if_else(big, a, 1.0)
    return ca.if_else(big, ca.sin(a_safe) / a_safe, 1 - a**2 / 6 + a**4 / 120)


def turning(xe: ca.SX, l: ca.SX) -> ca.SX:
    """Half the sides' speed difference: ``l (alpha omega + s_d tanh(omega / OMEGA_SLIP))``."""
    om = xe[_I["omega"]]
    return l * (xe[_I["alpha"]] * om + xe[_I["s_d"]] * ca.tanh(om / OMEGA_SLIP))


def continuous(xe: ca.SX, r: ca.SX, l: ca.SX) -> ca.SX:
    """d xe / dt of the kinematic model (the held states' rates zero)."""
    th, u, om, x0 = xe[_I["theta"]], xe[_I["u"]], xe[_I["omega"]], xe[_I["x0"]]
    w = -x0 * om
    c, sn = ca.cos(th), ca.sin(th)
    out = [ca.SX(0)] * N
    out[_I["x_G"]], out[_I["y_G"]], out[_I["theta"]] = u * c - w * sn, u * sn + w * c, om
    out[_I["u"]], out[_I["omega"]] = xe[_I["a_u"]], xe[_I["a_omega"]]
    v = turning(xe, l)
    rr = xe[_I["rho"]] * r
    out[_I["phi_R"]], out[_I["phi_L"]] = (u + v) / rr, (u - v) / rr
    return ca.vertcat(*out)


def transition(xe: ca.SX, dt: ca.SX, r: ca.SX, l: ca.SX) -> ca.SX:
    """The state after ``dt`` with the accelerations, x0, alpha, s_d and rho held: the speeds change
    linearly, the pose moves along the arc of the step's mean speeds (exact for constant speeds)."""
    th, x0 = xe[_I["theta"]], xe[_I["x0"]]
    u_m = xe[_I["u"]] + xe[_I["a_u"]] * dt / 2  # the step's mean speeds
    om_m = xe[_I["omega"]] + xe[_I["a_omega"]] * dt / 2
    w_m = -x0 * om_m
    half = om_m * dt / 2
    k = dt * _sinc(half)
    thm = th + half
    c, sn = ca.cos(thm), ca.sin(thm)
    out = [xe[i] for i in range(N)]
    out[_I["x_G"]] = xe[_I["x_G"]] + k * (u_m * c - w_m * sn)
    out[_I["y_G"]] = xe[_I["y_G"]] + k * (u_m * sn + w_m * c)
    out[_I["theta"]] = th + om_m * dt
    out[_I["u"]] = xe[_I["u"]] + xe[_I["a_u"]] * dt
    out[_I["omega"]] = xe[_I["omega"]] + xe[_I["a_omega"]] * dt
    mean = ca.vertcat(*[u_m if i == _I["u"] else om_m if i == _I["omega"] else xe[i] for i in range(N)])
    v = turning(mean, l)
    rr = xe[_I["rho"]] * r
    out[_I["phi_R"]] = xe[_I["phi_R"]] + dt * (u_m + v) / rr
    out[_I["phi_L"]] = xe[_I["phi_L"]] + dt * (u_m - v) / rr
    return ca.vertcat(*out)


#: the order of the transition's series in Q (A^ORDER is the last power kept)
ORDER = 3


def process_noise(xe: ca.SX, dt: ca.SX, r: ca.SX, l: ca.SX, noise: ca.SX) -> ca.SX:
    """Q over ``dt``: Van Loan's integral of ``Phi(s) Q_c Phi(s)^T`` with the transition's series
    ``Phi(s) = sum_k (A s)^k / k!`` to k = ORDER about the continuous Jacobian A (positive
    semidefinite: an integral of such terms)."""
    q = {name: noise[i] for i, name in enumerate(NOISE)}
    dens = {"u": q["q_u"], "omega": q["q_omega"], "a_u": q["q_a"], "a_omega": q["q_eps"], "x0": q["q_x0"],
            "alpha": q["q_alpha"], "s_d": q["q_sd"], "rho": q["q_rho"], "b_g": q["q_bias"]}
    Qc = ca.SX.zeros(N, N)
    for name, d in dens.items():
        Qc[_I[name], _I[name]] = d**2
    # the wheel rates' errors: a mean part (both sides alike) and a difference part (opposite)
    qm, qd = q["q_slip_mean"] ** 2, q["q_slip_diff"] ** 2
    iR, iL = _I["phi_R"], _I["phi_L"]
    Qc[iR, iR] = qm + qd
    Qc[iL, iL] = qm + qd
    Qc[iR, iL] = qm - qd
    Qc[iL, iR] = qm - qd
    A = ca.jacobian(continuous(xe, r, l), xe)
    powers = [ca.SX.eye(N)]
    for _ in range(ORDER):
        powers.append(ca.mtimes(A, powers[-1]))
    Q = ca.SX.zeros(N, N)
    for i in range(ORDER + 1):
        left = ca.mtimes(powers[i], Qc)
        for j in range(ORDER + 1):
            # int_0^dt s^(i+j) ds / (i! j!)
            Q = Q + ca.mtimes(left, powers[j].T) * dt ** (i + j + 1) / (math.factorial(i) * math.factorial(j) * (i + j + 1))
    return (Q + Q.T) / 2


def _solve(S: ca.SX, B: ca.SX) -> ca.SX:
    """S^-1 B for the symmetric positive definite innovation covariance S, column by column."""
    return ca.horzcat(*[ldl_solve(S, B[:, j]) for j in range(B.size2())])


def kalman_update(xe: ca.SX, P: ca.SX, nu: ca.SX, H: ca.SX, R: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """``(xe+, P+, S, nis)`` of one update with innovation ``nu``, Jacobian ``H`` and noise ``R``:
    the gain ``K = P H^T S^-1``, the covariance in Joseph form and symmetrized."""
    S = ca.mtimes([H, P, H.T]) + R
    S = (S + S.T) / 2
    K = _solve(S, ca.mtimes(H, P)).T  # (S^-1 H P)^T = P H^T S^-1, P and S symmetric
    ikh = ca.SX.eye(N) - ca.mtimes(K, H)
    P_new = ca.mtimes([ikh, P, ikh.T]) + ca.mtimes([K, R, K.T])
    nis = ca.dot(nu, ldl_solve(S, nu))
    return xe + ca.mtimes(K, nu), (P_new + P_new.T) / 2, S, nis


def odometry(xe: ca.SX) -> ca.SX:
    """What the encoders and the gyro see: the wheel angles and the yaw rate plus the bias."""
    return ca.vertcat(xe[_I["phi_R"]], xe[_I["phi_L"]], xe[_I["omega"]] + xe[_I["b_g"]])


def pose(xe: ca.SX) -> ca.SX:
    """What a pose fix sees: the pose of G."""
    return ca.vertcat(xe[_I["x_G"]], xe[_I["y_G"]], xe[_I["theta"]])


def skid_state(xe: ca.SX, phi: ca.SX, r: ca.SX, l: ca.SX) -> ca.SX:
    """The estimate in the skid-steer layout (10): the wheel angles given (from the encoders), the
    pose's rate from the body velocity and x0, the wheel rates from the slip-aware side speeds on
    the rolling radius ``rho r``."""
    th, u, om, x0 = xe[_I["theta"]], xe[_I["u"]], xe[_I["omega"]], xe[_I["x0"]]
    w = -x0 * om
    c, sn = ca.cos(th), ca.sin(th)
    v = turning(xe, l)
    rr = xe[_I["rho"]] * r
    return ca.vertcat(xe[_I["x_G"]], xe[_I["y_G"]], th, phi[0], phi[1], u * c - w * sn, u * sn + w * c, om,
                      (u + v) / rr, (u - v) / rr)


def ekf_functions(ctx) -> None:
    """The estimator's functions: ``ekf_predict``, ``ekf_update`` (encoders and gyro),
    ``ekf_update_pose`` (a pose fix) and ``ekf_skid_state``."""
    p, model = ctx.p, ctx.model
    r, l = _geometry(p, model)

    def add(name, ins, outs, equation, doc):
        # every output dense: the runtime's buffers hold each matrix whole (a Jacobian's zeros too)
        ctx.add(name, ins, [(n, ca.densify(e), u) for n, e, u in outs], equation, doc)

    xe = ca.SX.sym("xe", N)
    P = ca.SX.sym("P", N, N)
    dt = ca.SX.sym("dt")
    noise = ca.SX.sym("noise", len(NOISE))
    q = {name: noise[i] for i, name in enumerate(NOISE)}
    state_doc = f"estimator state [{', '.join(STATE)}] ({', '.join(UNITS)})"
    square, rows = f"{N} x {N}", f"3 x {N}"  # the covariance's and the measurements' Jacobians' shapes

    x_next = transition(xe, dt, r, l)
    F = ca.jacobian(x_next, xe)
    P_next = ca.mtimes([F, P, F.T]) + process_noise(xe, dt, r, l, noise)
    add("ekf_predict", [("xe", xe), ("P", P), ("dt", dt), ("p", p), ("noise", noise)],
        [("xe_next", x_next, state_doc), ("P_next", (P_next + P_next.T) / 2, f"covariance ({square}, SI)"),
         ("F", F, f"Jacobian d xe_next / d xe ({square})")],
        "skid-steer EKF", "the estimator's prediction over dt: held accelerations, the pose along the arc of "
        "the step's mean speeds (w = -x0 omega), P <- F P F^T + Q (white jerk, Van Loan's Q with the series to A^3)")

    z_odo = ca.SX.sym("z_odo", 3)
    h = odometry(xe)
    H = ca.jacobian(h, xe)
    nu = z_odo - h
    R = ca.diag(ca.vertcat(q["r_enc"] ** 2, q["r_enc"] ** 2, q["r_gyro"] ** 2))
    x_u, P_u, S, nis = kalman_update(xe, P, nu, H, R)
    add("ekf_update", [("xe", xe), ("P", P), ("z_odo", z_odo), ("p", p), ("noise", noise)],
        [("xe_new", x_u, state_doc), ("P_new", P_u, f"covariance ({square}, SI), Joseph form"),
         ("nu", nu, "innovation z_odo - [phi_R, phi_L, omega + b_g] (rad, rad, rad/s)"),
         ("S", S, "innovation covariance (3 x 3)"), ("nis", nis, "normalized innovation squared nu^T S^-1 nu"),
         ("H", H, f"Jacobian of the measurement ({rows})")],
        "skid-steer EKF", "the estimator's update on the encoders' wheel angles and the gyro (bias b_g)")

    z_pose = ca.SX.sym("z_pose", 3)
    hp = pose(xe)
    Hp = ca.jacobian(hp, xe)
    d = z_pose - hp
    nu_p = ca.vertcat(d[0], d[1], ca.atan2(ca.sin(d[2]), ca.cos(d[2])))
    Rp = ca.diag(ca.vertcat(q["r_xy"] ** 2, q["r_xy"] ** 2, q["r_theta"] ** 2))
    x_p, P_p, S_p, nis_p = kalman_update(xe, P, nu_p, Hp, Rp)
    add("ekf_update_pose", [("xe", xe), ("P", P), ("z_pose", z_pose), ("p", p), ("noise", noise)],
        [("xe_new", x_p, state_doc), ("P_new", P_p, f"covariance ({square}, SI), Joseph form"),
         ("nu", nu_p, "innovation z_pose - [x_G, y_G, theta], heading wrapped to [-pi, pi] (m, m, rad)"),
         ("S", S_p, "innovation covariance (3 x 3)"), ("nis", nis_p, "normalized innovation squared nu^T S^-1 nu"),
         ("H", Hp, f"Jacobian of the measurement ({rows})")],
        "skid-steer EKF", "the estimator's update on a pose fix, at the time it was taken")

    phi = ca.SX.sym("phi", 2)
    add("ekf_skid_state", [("xe", xe), ("phi", phi), ("p", p)],
        [("x", skid_state(xe, phi, r, l), "the skid-steer state (10), what the controller reads")],
        "skid-steer EKF", "the estimate in the skid-steer layout: wheel angles from the encoders, rates from the estimate")


__all__ = ["NOISE", "STATE", "UNITS", "continuous", "ekf_functions", "kalman_update", "process_noise", "transition"]
