"""Tyre slip stiffness: the skid-steer model's brush-type tyre law, and the turning geometry it
gives against the regularized Coulomb law and a Pioneer 3-AT's published measurements."""

from __future__ import annotations

import numpy as np
import pytest

from a4wd1_codegen import InputError, load
from a4wd1_codegen.mujoco_plant import ModelRobot
from a4wd1_codegen.params import SkidSteerParams
from a4wd1_codegen.studies.experiments import engines
from a4wd1_codegen.studies.turning import LAMBDAS, MEASURED, a4wd1_table, fit_k_y, geometries, held_turn, pioneer_table
from a4wd1_codegen.turning import pioneer_3at, steady_turn, turning_geometry
from a4wd1_codegen.tyre import TyreParams, TyreRobot, tyre_fastest_rate
from derive.models.skid_steer.contact import WHEELS

SKID = SkidSteerParams.paper()
PT = TyreParams.preset()


def _state(rng, wheel_speed: float = 20.0) -> np.ndarray:
    return np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-5, 5, 2), rng.uniform(-1, 1, 2),
                           rng.uniform(-3, 3, 1), rng.uniform(-wheel_speed, wheel_speed, 2)])


def _rolling_state(rng) -> np.ndarray:
    """A state near rolling: each side's rim speed within a few percent of its ground speed, a
    small sideways slip and yaw rate."""
    th, u, w, om = rng.uniform(-3, 3), rng.uniform(-2, 2), rng.uniform(-0.03, 0.03), rng.uniform(-0.2, 0.2)
    c, s = np.cos(th), np.sin(th)
    rims = np.array([u + om * SKID.L / 2, u - om * SKID.L / 2]) * (1 + rng.uniform(-0.03, 0.03, 2))
    return np.r_[rng.uniform(-1, 1, 2), th, rng.uniform(-5, 5, 2), c * u - s * w, s * u + c * w, om, rims / SKID.r]


def _patch(sigma: np.ndarray, mu: float, k_x: float, k_y: float, n: int = 200_000) -> np.ndarray:
    """One wheel's force per unit load and per mu from a brush patch integrated numerically: the
    patch [0, 2a] under a parabolic pressure q(xi) = 3/(4a) (xi/a)(2 - xi/a) (unit load); the tread
    entering at xi = 0 carried by the floor, so its deflection at xi is sigma xi and its stress
    [c_x sigma_x, c_y sigma_y] xi (c = k / (2 a^2): the patch's slip stiffness is k per unit load)
    while that stays within mu q(xi), then sliding with mu q(xi) against the slip."""
    a = 1.0  # the result does not depend on the patch's length
    xi = (np.arange(n) + 0.5) * (2 * a / n)
    q = 3 / (4 * a) * (xi / a) * (2 - xi / a)
    stress = np.outer(xi, [k_x * sigma[0], k_y * sigma[1]]) / (2 * a**2)
    sticks = np.linalg.norm(stress, axis=1) <= mu * q
    first_slide = np.argmin(sticks) if not sticks.all() else n
    sticks[first_slide:] = False  # once the tread slides it slides to the trailing edge
    slide = -np.outer(q, sigma / np.linalg.norm(sigma)) * mu
    per = np.where(sticks[:, None], -stress, slide)
    return per.sum(axis=0) * (2 * a / n) / mu


def test_the_generated_law_is_a_brush_patch_integrated():
    """At random states, each wheel's force over mu times its (transferred) load equals a brush
    patch with a parabolic pressure integrated numerically (:func:`_patch`), to 2e-4: its
    gripping part, where the patch starts to slide, and its sliding part; with equal stiffnesses
    the magnitude is the brush model's mu N (1 - (1 - zeta)^3)."""
    ft = load("casadi", model="skid_steer")["friction_forces_tyre"]
    rng = np.random.default_rng(3)
    p = SKID.as_vector()
    grips = []
    for pt in (PT, TyreParams(k_x=12.0, k_y=12.0)):
        for _ in range(40):
            x = _rolling_state(rng) if rng.random() < 0.7 else _state(rng)
            F, slip, grip, N, _ = (np.asarray(v) for v in ft(x, p, pt.as_vector()))
            for i, (_, _, _, k) in enumerate(WHEELS):
                V = np.hypot(SKID.r * x[5 + k], SKID.v_s)
                if V < 100 * SKID.v_s or np.linalg.norm(slip[:, i]) < 100 * SKID.v_s:
                    continue  # the regularizations at v_s: the patch has none
                got = F[:, i] / (SKID.mu * N.ravel()[i])
                np.testing.assert_allclose(got, _patch(slip[:, i] / V, SKID.mu, pt.k_x, pt.k_y), atol=2e-4)
                if pt.k_x == pt.k_y:
                    zeta = pt.k_x * np.linalg.norm(slip[:, i]) / V / (3 * SKID.mu)
                    assert np.linalg.norm(got) == pytest.approx(1 - max(1 - zeta, 0.0) ** 3, abs=1e-4)
            grips.extend(grip.ravel())
    assert min(grips) == 0.0 and max(grips) > 0.5  # both sliding and gripping wheels were drawn


def test_sliding_the_tyre_law_is_the_regularized_law():
    """Where every patch slides (grip 0) the forces, loads and generalized force are the
    regularized Coulomb law's exactly."""
    ft = load("casadi", model="skid_steer")["friction_forces_tyre"]
    fr = load("casadi", model="skid_steer")["friction_forces"]
    rng = np.random.default_rng(5)
    p, pt = SKID.as_vector(), PT.as_vector()
    n = 0
    for _ in range(60):
        x = _state(rng)
        F, _, grip, N, Q = (np.asarray(v) for v in ft(x, p, pt))
        if grip.max() > 0:
            continue
        n += 1
        Fr, _, Nr, Qr = (np.asarray(v) for v in fr(x, p))
        np.testing.assert_allclose(F, Fr, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(N, Nr, rtol=1e-12)
        np.testing.assert_allclose(Q, Qr, rtol=1e-12, atol=1e-12)
    assert n >= 20


def test_a_small_slip_gives_the_stiffnesses_and_no_force_exceeds_mu_n():
    """Rolling at 1 m/s with a slip ratio of 1e-4 and a slip angle of 2e-4 rad, each wheel pushes
    with -N [k_x kappa, k_y alpha] (to the brush law's next order, 3 zeta); at random states no
    wheel's force exceeds mu N."""
    ft = load("casadi", model="skid_steer")["friction_forces_tyre"]
    p, pt = SKID.as_vector(), PT.as_vector()
    x = np.zeros(10)
    x[5], x[6] = 1.0, 2e-4  # dx, dy: ahead, a little to the left, theta = 0
    x[8] = x[9] = (1.0 - 1e-4) / SKID.r  # the rims 1e-4 slower than the ground: braking
    F, slip, grip, N, _ = (np.asarray(v) for v in ft(x, p, pt))
    V = np.hypot(1.0 - 1e-4, SKID.v_s)
    want = -N.reshape(1, 4) * np.array([[PT.k_x], [PT.k_y]]) * slip / V
    np.testing.assert_allclose(F, want, rtol=5e-3)
    assert grip.min() > 0.99
    rng = np.random.default_rng(11)
    for _ in range(200):
        F, _, _, N, _ = (np.asarray(v) for v in ft(_state(rng, rng.choice([0.3, 3.0, 30.0])), p, pt))
        assert (np.linalg.norm(F, axis=0) <= SKID.mu * N.ravel() * (1 + 1e-12)).all()


def test_the_force_is_continuously_differentiable_where_the_patch_starts_to_slide():
    """Across the slip at which a patch begins to slide (grip 0), the force's derivative in the
    state has no jump: just below and just above, the Jacobians agree to the step."""
    import casadi as ca

    ft = load("casadi", model="skid_steer")["friction_forces_tyre"]
    p, pt = SKID.as_vector(), PT.as_vector()
    X = ca.MX.sym("x", 10)
    F = ft(X, p, pt)[0]
    jac = ca.Function("dF_dx", [X], [ca.jacobian(F, X)])
    grip = ca.Function("grip", [X], [ft(X, p, pt)[2]])

    def at(w: float) -> np.ndarray:
        x = np.zeros(10)
        x[5], x[6] = 1.0, w  # rolling ahead at 1 m/s, slipping sideways at w
        x[8] = x[9] = 1.0 / SKID.r
        return x

    lo, hi = 0.0, 1.0  # the sideways slip at which the patches start to slide
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if np.asarray(grip(at(mid))).min() > 0 else (lo, mid)
    below, above = np.asarray(jac(at(lo - 1e-7))), np.asarray(jac(at(hi + 1e-7)))
    assert np.abs(below).max() > 1.0
    np.testing.assert_allclose(below, above, atol=1e-4 * np.abs(below).max())


def test_turning_in_place_on_equal_loads_the_effective_track_is_the_geometrys():
    """The Pioneer's mass centre midway between its axles: turning in place, both laws slide and
    give chi = 1 + (2a/L)^2 (the moment balance of four equal Coulomb forces); the regularized law
    keeps it at every lambda (to 0.1 %), and its side ICRs move by less than a millimetre with the
    turn; turning in place every patch of the tyre law slides."""
    p3 = pioneer_3at()
    want = 1 + (2 * p3.a / p3.L) ** 2
    geo = geometries(p3)
    for law in ("regularized", "tyre"):
        assert geo[law].chi[0] == pytest.approx(want, rel=2e-4)
    assert np.ptp(geo["regularized"].chi) < 1e-3 * want
    reg = geo["regularized"]
    assert np.ptp(reg.icr_left) < 1e-3 and np.ptp(reg.icr_right) < 1e-3  # within a millimetre
    spin = geo["tyre"].turns[0]
    x = np.r_[np.zeros(5), spin.u, spin.w, spin.omega, spin.v_R / p3.r, spin.v_L / p3.r]
    grip = np.asarray(load("casadi", model="skid_steer")["friction_forces_tyre"](x, p3.as_vector(), PT.as_vector())[2])
    assert grip.max() == 0.0  # turning in place, every patch slides


def test_the_tyre_law_turns_as_the_pioneer_was_measured_to():
    """With the preset stiffnesses the Pioneer's ICR coefficient is Wang et al.'s measurement at
    both ends of their table (turning in place: the geometry, within 0.05 %; on the widest path,
    where k_y was fitted: within 0.2 %) and falls from one to the other without rising; the
    regularized law misses the far end by more than 3 %, since it does not fall."""
    geo = geometries(pioneer_3at())
    tyre, reg = geo["tyre"], geo["regularized"]
    for lam, chi, rel in ((0.0, MEASURED[0.0], 5e-4), (7.0, MEASURED[7.0], 2e-3)):
        assert tyre.chi[LAMBDAS.index(lam)] == pytest.approx(chi, rel=rel)
    assert (np.diff(tyre.chi) <= 1e-4).all()
    assert tyre.chi[0] - tyre.chi[-1] > 0.03
    assert reg.chi[-1] / MEASURED[7.0] - 1 > 0.03
    assert "1.4662" in pioneer_table(geo) and "| 7 |" in pioneer_table(geo)


def test_the_fitted_lateral_stiffness_reaches_the_far_end():
    k_y = fit_k_y(10.0)
    chi = turning_geometry(pioneer_3at(), [7.0], law="tyre", tyre=TyreParams(k_x=10.0, k_y=k_y)).chi[0]
    assert chi == pytest.approx(MEASURED[7.0], abs=1e-6)
    assert k_y == pytest.approx(PT.k_y, rel=0.01)  # the preset is this fit, rounded


@pytest.mark.slow
def test_the_steady_turn_is_an_equilibrium_of_the_simulated_robot():
    """Integrated in time (RK4 on the regularized model, the tyre model's own plant) with the
    steady turn's torques held, the robot started on the steady turn stays on it for a second
    (a check of the Newton solution by another road: the torques are held, not the speeds, and a
    torque-driven turn on sliding wheels is only neutrally stable, so a start off the turn would
    not come back to it)."""
    for law, make in (("regularized", lambda: ModelRobot(SKID)), ("tyre", lambda: TyreRobot(SKID, PT))):
        turn = steady_turn(SKID, 0.3, 0.1, law)
        want = np.array([turn.u, turn.w, turn.omega, 0.3 / SKID.r, 0.1 / SKID.r])
        bot = make()
        bot.set_state(np.r_[np.zeros(5), want])  # theta = 0: the body frame is the world's
        bot.step([turn.tau_R, turn.tau_L], 1.0)
        x = bot.state()
        c, s = np.cos(x[2]), np.sin(x[2])
        got = np.array([c * x[5] + s * x[6], -s * x[5] + c * x[6], x[7], x[8], x[9]])
        np.testing.assert_allclose(got, want, rtol=1e-6, err_msg=law)
        assert x[2] == pytest.approx(turn.omega, rel=1e-6)  # a full second at the yaw rate


def _held_field(params, law: str, v: np.ndarray, wheels: np.ndarray) -> np.ndarray:
    """The body-frame accelerations ``[du, dw, domega]`` at the body velocity ``v`` (theta = 0)
    with the wheels held at ``wheels``: the torques that keep the wheels' accelerations zero,
    solved from the generated dynamics (affine in the torques: three evaluations)."""
    F = load("casadi", model="skid_steer")
    p = params.as_vector()

    def acc(tau):
        x = np.r_[np.zeros(5), v, wheels]
        out = F["forward_dynamics"](x, tau, p) if law == "regularized" else \
            F["forward_dynamics_tyre"](x, tau, p, PT.as_vector())
        return np.asarray(out).ravel()[5:]

    a0, a1, a2 = acc(np.zeros(2)), acc(np.array([1.0, 0.0])), acc(np.array([0.0, 1.0]))
    D = np.column_stack([a1[3:] - a0[3:], a2[3:] - a0[3:]])
    tau = np.linalg.solve(D, -a0[3:])
    a = acc(tau)
    return np.array([a[0] + v[2] * v[1], a[1] - v[2] * v[0], a[2]])


@pytest.mark.parametrize("law", ["regularized", "tyre"])
def test_a_steady_turn_is_stable_with_its_rim_speeds_held(law):
    """The linearization about the turn, the rim speeds held, equals the finite differences of
    the held dynamics (the torques solved from the wheels' accelerations, another road than the
    Schur complement of the residual's Jacobian), to 1e-4 of its largest entry; on the A4WD1 and
    the Pioneer every turn of the tables is stable."""
    for params in (SKID, pioneer_3at()):
        for v_R, v_L in ((0.3, -0.3), (0.3, 0.1), (0.3, 0.3 * 6 / 8)):
            turn = steady_turn(params, v_R, v_L, law)
            v0, wheels = np.array([turn.u, turn.w, turn.omega]), np.array([v_R, v_L]) / params.r
            assert np.abs(_held_field(params, law, v0, wheels)).max() < 1e-6  # the turn itself
            fd = np.column_stack([(_held_field(params, law, v0 + e, wheels) - _held_field(params, law, v0 - e, wheels))
                                  / (2 * 1e-7) for e in 1e-7 * np.eye(3)])
            want = np.sort_complex(np.linalg.eigvals(fd))
            got = np.sort_complex(np.array(turn.eigenvalues))
            np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-4 * np.abs(want).max())
            assert turn.stable and max(e.real for e in turn.eigenvalues) < 0
    assert turning_geometry(SKID, [0, 1, 7], law=law).stable.all()


def test_near_the_slip_speed_a_tyre_turn_can_be_unstable_and_says_so():
    """Turning in place at 1 mm/s (below v_s = 3 mm/s) the tyre law's steady turn on the Pioneer
    is an equilibrium the robot leaves: an eigenvalue with a positive real part, as the finite
    differences of the held dynamics find too."""
    p3 = pioneer_3at()
    turn = steady_turn(p3, 1e-3, -1e-3, "tyre")
    v0, wheels = np.array([turn.u, turn.w, turn.omega]), np.array([1e-3, -1e-3]) / p3.r
    fd = np.column_stack([(_held_field(p3, "tyre", v0 + e, wheels) - _held_field(p3, "tyre", v0 - e, wheels))
                          / (2 * 1e-9) for e in 1e-9 * np.eye(3)])
    assert np.linalg.eigvals(fd).real.max() > 0
    assert not turn.stable and max(e.real for e in turn.eigenvalues) > 0


def test_the_held_jacobian_is_the_schur_complement_and_an_unstable_turn_says_so():
    """Where the torques cannot hold the wheels without pushing the body away, the turn reads
    unstable: a residual Jacobian whose reduced block has a positive eigenvalue."""
    from a4wd1_codegen.turning import SteadyTurn, _held_jacobian

    rng = np.random.default_rng(4)
    J = rng.normal(size=(5, 5))
    red = _held_jacobian(J)
    # by elimination: the torques t with C v + D t = 0, then A v + B t
    v = rng.normal(size=3)
    t = np.linalg.solve(J[3:, 3:], -J[3:, :3] @ v)
    np.testing.assert_allclose(red @ v, J[:3, :3] @ v + J[:3, 3:] @ t, rtol=1e-12)
    turn = SteadyTurn(0.3, 0.1, 0.2, 0.0, 0.5, 0.1, 0.1, 0.3, (complex(-3.0), complex(0.5)))
    assert not turn.stable
    assert SteadyTurn(0.3, 0.1, 0.2, 0.0, 0.5, 0.1, 0.1, 0.3, (complex(-3.0, 1.0), complex(-3.0, -1.0))).stable


def test_the_a4wd1s_table_has_every_turn():
    geo = geometries(SKID, lam=(0.0, 3.0))
    text = a4wd1_table(geo)
    assert text.count("\n") == 3 and "| 3 |" in text
    assert geo["tyre"].chi[1] > geo["regularized"].chi[1]  # gripping sides: a wider effective track


def test_bad_input_is_refused_with_the_value_and_the_rule():
    with pytest.raises(InputError, match="v_R = 0.2, v_L = 0.2 m/s: a steady turn needs the sides. speeds to differ"):
        steady_turn(SKID, 0.2, 0.2)
    with pytest.raises(InputError, match="unknown friction law 'ice'"):
        steady_turn(SKID, 0.3, 0.1, "ice")
    with pytest.raises(InputError, match="v_L .*finite"):
        steady_turn(SKID, 0.3, float("nan"))
    with pytest.raises(InputError, match="k_y = -1.0"):
        TyreParams(k_x=10.0, k_y=-1.0)
    with pytest.raises(InputError, match="expected TyreParams"):
        steady_turn(SKID, 0.3, 0.1, "tyre", tyre=SKID)
    for lam in ([-1.0], [], "abc", [True], [1e9], np.array(2.0), 2.0):
        with pytest.raises(InputError, match="lam"):
            turning_geometry(SKID, lam)
    with pytest.raises(InputError, match=r"lam = \[-1, 0, 1, .*\.\.\.: expected") as long:
        turning_geometry(SKID, list(range(-1, 20000)))
    assert len(str(long.value)) < 200  # the value quoted, not printed whole
    for fast in ((1000.0, 0.0), (1e300, -1e300)):
        with pytest.raises(InputError, match="each rim speed must be within [+]-100 m/s"):
            steady_turn(SKID, *fast)
    with pytest.raises(InputError, match=r"mu = 100: must be in \(0, 10\]"):
        pioneer_3at(100.0)
    with pytest.raises(InputError, match="params = NoneType object: the tyre law's fastest rate needs SkidSteerParams"):
        tyre_fastest_rate(None)
    with pytest.raises(InputError, match="tyre = SkidSteerParams object: expected TyreParams"):
        tyre_fastest_rate(SKID, SKID)
    assert tyre_fastest_rate(SKID) == tyre_fastest_rate(SKID, PT)  # None: the preset
    with pytest.raises(InputError, match=r"^TyreRobot.set_state: x has entries that are not finite: x\[0\] = nan, x\[1\]"):
        TyreRobot(SKID).set_state(np.full(10, np.nan))
    with pytest.raises(InputError, match="slope = 0.2 rad: a steady turn needs a level floor"):
        steady_turn(SKID.replace(slope=0.2), 0.3, 0.1)
    with pytest.raises(InputError, match="with the regularized law"):
        steady_turn(SKID, 0.3, 0.1, tyre=PT)
    with pytest.raises(InputError, match="Newton's method did not converge.*: try faster sides"):
        steady_turn(SKID, 0.003, 0.001, "tyre")
    with pytest.raises(InputError, match="target = 1.9"):
        fit_k_y(10.0, target=1.9)
    with pytest.raises(InputError, match="substep = 0.0002 s is too large for RK4"):
        TyreRobot(SKID, substep=2e-4)
    assert 2.0 / tyre_fastest_rate(SKID, PT) >= TyreRobot(SKID).substep


def test_under_a_wheel_speed_loop_the_model_settles_on_its_steady_turn():
    """Each side's rim speed held by the study's PI loop on the regularized model (RK4, from
    rest): after 3 s the turn is the Newton solution's, to 1e-3."""
    held = held_turn("model", SKID, 0.3, 0.15)
    turn = steady_turn(SKID, held.v_R, held.v_L)
    assert held.v_R == pytest.approx(0.3, rel=1e-3) and held.v_L == pytest.approx(0.15, rel=1e-3)
    assert held.chi == pytest.approx(turn.chi, rel=1e-3)
    assert held.omega == pytest.approx(turn.omega, rel=1e-3)


@pytest.mark.slow
def test_on_drake_the_a4wd1_pivots_on_its_front_axle():
    """The A4WD1's front wheels carry two thirds of its weight and stick: on Drake, its wheels on
    the floor, turning in place and on a wide turn, chi is within 0.5 % of 1 (a differential drive
    on its front axle), where the regularized law's creep gives more on the wide turn. (MuJoCo's
    robot bounces in these turns: the next test.)"""
    engine = "Drake"
    if engine not in engines():
        pytest.skip(f"{engine} is not installed")
    for lam in (0.0, 7.0):
        held = held_turn(engine, SKID, 0.3, 0.3 * (lam - 1) / (lam + 1))
        assert not held.bounces, held  # every wheel on the floor
        assert held.chi == pytest.approx(1.0, abs=0.005), (lam, held)
    assert steady_turn(SKID, 0.3, 0.3 * 6 / 8).chi > 1.05


@pytest.mark.slow
def test_on_drake_the_pioneer_turns_as_the_regularized_law_does():
    if "Drake" not in engines():
        pytest.skip("Drake is not installed")
    p3 = pioneer_3at()
    for lam in (0.0, 7.0):
        held = held_turn("Drake", p3, 0.3, 0.3 * (lam - 1) / (lam + 1))
        assert not held.bounces, held
        assert held.chi == pytest.approx(steady_turn(p3, held.v_R, held.v_L).chi, rel=2e-3), (lam, held)


@pytest.mark.slow
def test_mujocos_robot_bounces_in_a_held_turn_where_drakes_stays_on_the_floor():
    """What the docs report of MuJoCo's robot in these turns: turning in place with its sides'
    speeds held, some wheel is off the floor in most samples (the reason its chi is not compared)."""
    if "MuJoCo" not in engines():
        pytest.skip("MuJoCo is not installed")
    for params in (SKID, pioneer_3at()):
        assert held_turn("MuJoCo", params, 0.3, -0.3).unloaded > 0.5


def test_a_held_turn_refuses_what_it_cannot_average():
    with pytest.raises(InputError, match="average = 0.0004 s"):
        held_turn("model", SKID, 0.3, 0.1, average=4e-4)
    with pytest.raises(InputError, match="average = 2 s, duration = 1 s"):
        held_turn("model", SKID, 0.3, 0.1, duration=1.0, average=2.0)
    with pytest.raises(InputError, match="duration = 0"):
        held_turn("model", SKID, 0.3, 0.1, duration=0.0)
    with pytest.raises(InputError, match="v_R = v_L = 0.3 m/s"):
        held_turn("model", SKID, 0.3, 0.3)
    with pytest.raises(InputError, match="v_L = nan"):
        held_turn("model", SKID, 0.3, float("nan"))
    with pytest.raises(InputError, match="v_R = 'a'"):
        held_turn("model", SKID, "a", 0.1)
    with pytest.raises(InputError, match="plant = 'gazebo'"):
        held_turn("gazebo", SKID, 0.3, 0.1)
