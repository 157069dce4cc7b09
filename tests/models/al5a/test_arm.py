"""The AL5A arm's generated kinematics: inverse after forward is the identity on the front
branch, forward after inverse reaches the target, the reach and joint limits are reported, the
geometric Jacobian is the derivative of the forward kinematics (position and orientation), and
the composition with the platform places the gripper in the world."""

from __future__ import annotations

import numpy as np
import pytest

import a4wd1_codegen as a4
from a4wd1_codegen import InputError
from a4wd1_codegen.arm import ARM_NAMES, ArmParams

P = ArmParams.preset()
PA = P.as_vector()


@pytest.fixture(scope="module", params=["casadi", "c"])
def arm(request):
    return a4.load(request.param, model="al5a")


def _front_poses(n: int, seed: int) -> list[np.ndarray]:
    """Joint vectors within the limits whose tool is ahead of the yaw axis (the branch the
    inverse kinematics returns; the arm folded back over the top is the other one)."""
    rng = np.random.default_rng(seed)
    lim = P.limits()
    out = []
    vm = a4.load("casadi", model="al5a")
    while len(out) < n:
        q = rng.uniform(lim[:, 0], lim[:, 1])
        x, y = np.asarray(vm.arm_forward_kinematics(q, PA)[0]).ravel()[:2]
        if x * np.cos(q[0]) + y * np.sin(q[0]) > 0.01:
            out.append(q)
    return out


def _fk(arm, q, pa=PA):
    return np.asarray(arm.arm_forward_kinematics(q, pa)[0]).ravel()


def test_inverse_after_forward_is_the_identity(arm):
    for q in _front_poses(300, 1):
        pose = _fk(arm, q)
        elbow = 1.0 if q[2] <= 0 else -1.0
        qi, reach, ok = (np.asarray(v).ravel() for v in arm.arm_inverse_kinematics(pose[[0, 1, 2, 4]], elbow, PA))
        assert reach[0] == 1 and ok[0] == 1
        np.testing.assert_allclose(qi, q, rtol=0, atol=1e-8)


def test_forward_after_inverse_reaches_the_target_on_both_elbow_branches(arm):
    rng = np.random.default_rng(2)
    hits = 0
    for _ in range(300):
        # targets in a box around the workspace; both branches of each reachable one
        t = np.array([rng.uniform(0.02, 0.25), rng.uniform(-0.2, 0.2), rng.uniform(0.05, 0.35), rng.uniform(-1.2, 1.2)])
        for elbow in (1.0, -1.0):
            q, reach, _ = (np.asarray(v).ravel() for v in arm.arm_inverse_kinematics(t, elbow, PA))
            if reach[0]:
                hits += 1
                pose = _fk(arm, q)
                np.testing.assert_allclose(pose[[0, 1, 2, 4]], t, rtol=0, atol=1e-10)
                assert (q[2] <= 1e-12) if elbow > 0 else (q[2] >= -1e-12)
    assert hits > 100


def test_folded_branch_reaches_behind_the_yaw_axis(arm):
    """``arm_inverse_kinematics_folded``: the arm facing away from the target, reaching back over its
    yaw axis, on both elbow branches; some such poses are within
    the joints' limits, and a target behind is one the front branch cannot reach within them."""
    rng = np.random.default_rng(7)
    hits = inside = 0
    for _ in range(300):
        t = np.array([rng.uniform(-0.25, -0.02), rng.uniform(-0.2, 0.2), rng.uniform(0.05, 0.35),
                      rng.uniform(np.pi - 1.2, np.pi + 1.2)])
        for elbow in (1.0, -1.0):
            q, reach, ok = (np.asarray(v).ravel() for v in arm.arm_inverse_kinematics_folded(t, elbow, PA))
            if reach[0]:
                hits += 1
                pose = _fk(arm, q)
                np.testing.assert_allclose(pose[[0, 1, 2, 4]], t, rtol=0, atol=1e-10)
                # facing away from the target, the tool behind the yaw axis in the arm's own plane
                assert abs(q[0]) < np.pi / 2 and pose[0] * np.cos(q[0]) + pose[1] * np.sin(q[0]) < 0
                if ok[0]:
                    inside += 1
                    front = np.asarray(arm.arm_inverse_kinematics(t, elbow, PA)[2]).item()
                    assert front == 0  # the front branch would turn the base beyond its limits
    assert hits > 100 and inside > 5


def test_out_of_reach_and_out_of_limits_are_reported(arm):
    far = np.array([0.6, 0.0, 0.15, 0.0])  # 0.6 m ahead: beyond L_1 + L_2 + L_3
    q, reach, _ = (np.asarray(v).ravel() for v in arm.arm_inverse_kinematics(far, 1.0, PA))
    assert reach[0] == 0 and np.all(np.isfinite(q))  # the nearest pose: the arm stretched out
    near = np.array([P.L_3, 0.0, P.h_0, 0.0])  # the wrist on the shoulder axis: closer than |L_1 - L_2|
    assert np.asarray(arm.arm_inverse_kinematics(near, 1.0, PA)[1]).item() == 0
    behind = np.array([-0.15, 0.01, 0.15, 0.0])  # behind the robot: psi outside [-90, 90] degrees
    q, reach, ok = (np.asarray(v).ravel() for v in arm.arm_inverse_kinematics(behind, 1.0, PA))
    assert reach[0] == 1 and ok[0] == 0 and abs(q[0]) > np.pi / 2
    assert np.asarray(arm.arm_within_limits(q, PA)).item() == 0
    assert np.asarray(arm.arm_within_limits(np.array([0.0, 1.0, -1.0, 0.0]), PA)).item() == 1
    tight = P.replace(alpha_max=0.5)  # the limits are parameters
    assert np.asarray(arm.arm_within_limits(np.array([0.0, 1.0, -1.0, 0.0]), tight.as_vector())).item() == 0


def test_jacobian_is_the_derivative_of_the_forward_kinematics(arm):
    import casadi as ca

    vm = a4.load("casadi", model="al5a")
    qs = ca.SX.sym("q", 4)
    dfk = ca.Function("dfk", [qs], [ca.jacobian(vm.arm_forward_kinematics(qs, PA)[0][:3], qs)])
    eps = 1e-6
    for q in _front_poses(40, 3):
        J = np.asarray(arm.arm_jacobian(q, PA))
        np.testing.assert_allclose(J[:3], np.asarray(dfk(q)), rtol=0, atol=1e-12)
        for i in range(4):
            dq = np.zeros(4)
            dq[i] = eps
            # position: central differences
            fd = (_fk(arm, q + dq)[:3] - _fk(arm, q - dq)[:3]) / (2 * eps)
            np.testing.assert_allclose(J[:3, i], fd, rtol=0, atol=1e-8)
            # orientation: dR/dq R^T is the skew matrix of the joint's angular-velocity column
            Rp, Rm, R = (np.asarray(arm.arm_forward_kinematics(v, PA)[1]) for v in (q + dq, q - dq, q))
            W = (Rp - Rm) / (2 * eps) @ R.T
            np.testing.assert_allclose(W, -W.T, atol=1e-8)
            np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], J[3:, i], rtol=0, atol=1e-8)


def test_the_gripper_in_the_world_follows_the_platform(arm):
    rng = np.random.default_rng(4)
    for q in _front_poses(30, 5):
        base = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-np.pi, np.pi)])
        world, Rw = (np.asarray(v) for v in arm.gripper_pose(base, q, PA))
        local, R = (np.asarray(v) for v in arm.arm_forward_kinematics(q, PA))
        c, s = np.cos(base[2]), np.sin(base[2])
        Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        np.testing.assert_allclose(world.ravel()[:3], np.r_[base[:2], 0] + Rz @ local.ravel()[:3], atol=1e-14)
        assert world.ravel()[3] == pytest.approx(base[2] + q[0]) and world.ravel()[4] == pytest.approx(local.ravel()[4])
        np.testing.assert_allclose(Rw, Rz @ R, atol=1e-14)
        target = world.ravel()[[0, 1, 2, 4]]
        qi = np.asarray(arm.gripper_inverse_kinematics(base, target, 1.0 if q[2] <= 0 else -1.0, PA)[0]).ravel()
        np.testing.assert_allclose(qi, q, atol=1e-8)


def test_the_preset_is_the_documented_assumption():
    assert P.mass == pytest.approx(a4.Params.paper().m_m, rel=1e-15)  # the paper's m_m, split over the links
    assert P.L_1 == pytest.approx(3.75 * 0.0254) and P.L_2 == pytest.approx(4.25 * 0.0254)
    from a4wd1_codegen.artifacts import manifest

    assert list(manifest()["components"]["al5a"]["params"]) == list(ARM_NAMES)
    assert ArmParams.preset(a4.Params.paper().replace(m_m=0.8)).mass == pytest.approx(0.8)


@pytest.mark.parametrize("change,rule", [({"L_1": -0.1}, r"L_1 = -0.1: must be > 0 \[m\]"),
                                         ({"m_2": -1.0}, r"m_2 = -1.0: must be >= 0 \[kg\]"),
                                         ({"beta_min": 0.5, "beta_max": 0.0}, "need min < max"),
                                         ({"h_0": float("nan")}, r"h_0 = nan: must be finite \[m\]")])
def test_bad_arm_parameters_are_refused_with_the_rule(change, rule):
    with pytest.raises(InputError, match=rule):
        P.replace(**change)


def _random_joints(n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    lim = P.limits()
    return [rng.uniform(lim[:, 0], lim[:, 1]) for _ in range(n)]


def test_arm_mass_matrix_matches_pinocchio_on_the_urdf_written_from_the_same_parameters(arm):
    """An independent rigid-body library (Pinocchio's CRBA and gravity) on ``ArmParams.urdf()``."""
    import pinocchio as pin  # in the [dev] extra (a missing one fails, never skips)

    from a4wd1_codegen.params import G0

    model = pin.buildModelFromXML(P.urdf())
    model.gravity.linear = np.array([0.0, 0.0, -G0])
    data = model.createData()
    assert [n for n in model.names][1:] == ["psi", "alpha", "beta", "gamma"]
    pi_ = P.inertia_vector()
    for q in _random_joints(100, 6):
        M_pin = pin.crba(model, data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        M = np.asarray(arm.arm_mass_matrix(q, PA, pi_))
        np.testing.assert_allclose(M, M_pin, rtol=0, atol=1e-10 * np.abs(M_pin).max())
        G = np.asarray(arm.arm_gravity(q, PA, pi_)).ravel()
        np.testing.assert_allclose(G, pin.computeGeneralizedGravity(model, data, q), rtol=0, atol=1e-10)
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_arm_mass_matrix_is_the_kinetic_energy_of_the_moving_links(arm):
    """0.5 qdot' M qdot equals the links' kinetic energy, each link's velocity taken by finite
    differences of the generated forward kinematics of its mass centre (a bar's centre is half-way)."""
    rng = np.random.default_rng(8)
    q, qd = _random_joints(1, 9)[0], rng.uniform(-1, 1, 4)
    M = np.asarray(arm.arm_mass_matrix(q, PA, P.inertia_vector()))
    # the tool point of a shortened arm is each link's mass centre
    eps = 1e-6

    def centre(qq, k):
        p = P.replace(L_3=1e-9) if k < 3 else P.replace(L_3=P.L_3 / 2)
        if k == 1:
            p = p.replace(L_1=P.L_1 / 2, L_2=1e-9)
        elif k == 2:
            p = p.replace(L_2=P.L_2 / 2)
        return _fk(arm, qq, p.as_vector())[:3]

    K = 0.0
    for k, (m, _length) in enumerate(((P.m_1, P.L_1), (P.m_2, P.L_2), (P.m_3, P.L_3)), start=1):
        v = (centre(q + eps * qd, k) - centre(q - eps * qd, k)) / (2 * eps)
        K += 0.5 * m * v @ v
    # rotational energy, from the generated Jacobian's angular rows (the same for every link up to
    # the joints it follows): turntable about z, each bar about its pitch axis and the vertical
    w = np.asarray(arm.arm_jacobian(q, PA))[3:]
    w2 = P.w_link ** 2
    K += 0.5 * (P.m_0 * P.r_base ** 2 / 2) * qd[0] ** 2
    th = np.cumsum(q[1:])
    for j, (m, L) in enumerate(((P.m_1, P.L_1), (P.m_2, P.L_2), (P.m_3, P.L_3))):
        om = w[:, 0] * qd[0] + w[:, 1] * qd[1:2 + j].sum()  # yaw, then the pitch rates up to the link
        c, s = np.cos(q[0]), np.sin(q[0])
        Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        t_ = -th[j]
        Ry = np.array([[np.cos(t_), 0, np.sin(t_)], [0, 1, 0], [-np.sin(t_), 0, np.cos(t_)]])
        R = Rz @ Ry
        Ib = np.diag([m * w2 / 6, m * (L * L + w2) / 12, m * (L * L + w2) / 12])
        K += 0.5 * om @ R @ Ib @ R.T @ om
    assert 0.5 * qd @ M @ qd == pytest.approx(K, rel=1e-8)
