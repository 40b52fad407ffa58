"""Tests of the flexible-joint robot and of the numba serial-chain dynamics against Pinocchio
(000 sec. 2.1.6; Spong's model)."""

from importlib.resources import files

import numpy as np
import pinocchio as pin
import pytest

import flexrobust as fr
from flexrobust.models import (FlexibleJointRobot, HarmonicDriveParameters, LinearSpringDrive,
                               SerialChain)
from flexrobust.models.serial_chain import cholesky_solve
from flexrobust.sim import checks
from flexrobust.sim.plant import Plant

URDF = files("flexrobust") / "data" / "hd_arm_3dof.urdf"
RNG = np.random.default_rng(2024)
# an elbow arm in DH form (rows alpha, a, d), inertial data in DH frame i
DH = [[-np.pi / 2, 0.0, 0.0], [0.0, 0.4, 0.3], [0.3, 0.0, 0.0]]
MASSES = [5.0, 4.0, 2.5]
COMS = [[0.0, 0.15, 0.0], [-0.2, 0.0, 0.0], [-0.15, 0.0, 0.0]]
INERTIAS = [[0.05, 0.02, 0.05], [0.005, 0.06, 0.06], [0.002, 0.02, 0.02]]
SPRING = LinearSpringDrive(stiffness=1.2e4, rotor_inertia=3.3e-5, gear_ratio=100.0)


def _random_physical_inertias(n):
    out = []
    for _ in range(n):
        Q, _ = np.linalg.qr(RNG.normal(size=(3, 3)))
        s = RNG.uniform(0.01, 0.1, 3)
        out.append(Q @ np.diag([s[1] + s[2], s[0] + s[2], s[0] + s[1]]) @ Q.T)
    return np.array(out)


def _random_chain(n):
    dh = np.vstack([RNG.uniform(-3, 3, n), RNG.uniform(-0.5, 0.5, n), RNG.uniform(-0.5, 0.5, n)])
    return SerialChain.from_dh(dh, RNG.uniform(0.5, 3.0, n), _random_physical_inertias(n),
                               RNG.uniform(-0.2, 0.2, (n, 3)), theta_offset=RNG.uniform(-1, 1, n))


def _pin_terms(model, q, v, a):
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    return (M, pin.nonLinearEffects(model, data, q, v), pin.computeGeneralizedGravity(
        model, data, q), pin.rnea(model, data, q, v, a))


@pytest.mark.parametrize("n", [1, 3, 6])
def test_numba_chain_matches_pinocchio(n):
    """M, nonlinear effects, gravity and inverse dynamics against Pinocchio's crba,
    nonLinearEffects, computeGeneralizedGravity and rnea to 1e-12 (round-off)."""
    chain = _random_chain(n)
    model = chain.to_pinocchio()
    for _ in range(5):
        q, v, a = RNG.uniform(-3, 3, n), RNG.uniform(-2, 2, n), RNG.uniform(-2, 2, n)
        M, h, g, tau = _pin_terms(model, q, v, a)
        M_ours, h_ours = chain.dynamics(q, v)
        np.testing.assert_allclose(M_ours, M, atol=1e-12 * np.abs(M).max())
        np.testing.assert_allclose(h_ours, h, atol=1e-12 * np.abs(h).max())
        np.testing.assert_allclose(chain.gravity_torque(q), g, atol=1e-12 * np.abs(g).max())
        np.testing.assert_allclose(chain.inverse_dynamics(q, v, a), tau,
                                   atol=1e-12 * np.abs(tau).max())


@pytest.mark.parametrize("n", [1, 3, 6])
def test_cholesky_solve_matches_numpy_and_rejects_indefinite_matrices(n):
    """The Cholesky solve of the link accelerations agrees with LAPACK on random symmetric
    positive definite matrices (condition up to 1e6) and reports indefinite, singular and NaN
    matrices instead of returning a solution."""
    for _ in range(20):
        Q, _ = np.linalg.qr(RNG.normal(size=(n, n)))
        M = Q @ np.diag(np.logspace(0, RNG.uniform(0, 6), n)) @ Q.T
        b = RNG.normal(size=n)
        x = np.empty(n)
        assert cholesky_solve(M.copy(), b, x)
        reference = np.linalg.solve(M, b)
        assert np.abs(x - reference).max() <= 1e-9 * np.abs(reference).max()
    x = np.empty(n)
    for bad in (-np.eye(n), np.zeros((n, n)), np.full((n, n), np.nan)):
        assert not cholesky_solve(bad, np.ones(n), x)
    if n > 1:
        assert not cholesky_solve(np.array([[1.0, 2.0], [2.0, 1.0]]), np.ones(2), np.empty(2))


def test_chain_from_pinocchio_handles_any_revolute_axis():
    """RX, RY, RZ and unaligned axes are brought to z by a change of body frame."""
    model = pin.Model()
    joints = [pin.JointModelRX(), pin.JointModelRY(),
              pin.JointModelRevoluteUnaligned(np.array([0.0, 0.6, 0.8])), pin.JointModelRZ()]
    parent = 0
    for k, jm in enumerate(joints):
        placement = pin.SE3(pin.exp3(RNG.normal(size=3)), RNG.normal(size=3) * 0.3)
        parent = model.addJoint(parent, jm, placement, f"j{k}")
        inertia = pin.Inertia(RNG.uniform(1, 3), RNG.normal(size=3) * 0.1,
                              _random_physical_inertias(1)[0])
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    chain = SerialChain.from_pinocchio(model)
    q, v, a = RNG.normal(size=4), RNG.normal(size=4), RNG.normal(size=4)
    M, h, g, tau = _pin_terms(model, q, v, a)
    np.testing.assert_allclose(chain.mass_matrix(q), M, atol=1e-12)
    np.testing.assert_allclose(chain.nonlinear_effects(q, v), h, atol=1e-12)
    data = model.createData()
    pin.computePotentialEnergy(model, data, q)
    assert chain.potential_energy(q) == pytest.approx(data.potential_energy, abs=1e-12)


def test_chain_dynamics_identities_by_finite_differences():
    """g = dV/dq, and the passivity identity qd^T (C qd) = qd^T Mdot qd / 2 with
    Mdot = sum_k dM/dq_k qd_k, both by central differences (tolerance from the O(e^2) error)."""
    chain = _random_chain(4)
    q, v = RNG.uniform(-3, 3, 4), RNG.uniform(-2, 2, 4)
    e = 1e-6
    dV = [(chain.potential_energy(q + e * d) - chain.potential_energy(q - e * d)) / (2 * e)
          for d in np.eye(4)]
    np.testing.assert_allclose(chain.gravity_torque(q), dV, rtol=1e-7, atol=1e-8)
    Mdot = (chain.mass_matrix(q + e * v) - chain.mass_matrix(q - e * v)) / (2 * e)
    coriolis = chain.nonlinear_effects(q, v) - chain.gravity_torque(q)
    assert v @ coriolis == pytest.approx(0.5 * v @ Mdot @ v, rel=1e-7)
    # h - g is quadratic in the rates
    np.testing.assert_allclose(chain.nonlinear_effects(q, 2 * v) - chain.gravity_torque(q),
                               4 * coriolis, rtol=1e-12, atol=1e-12)


def test_dh_convention_matches_the_dh_matrix_product():
    """Distal DH: T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i) (001 Table 1)."""
    chain = SerialChain.from_dh(DH, MASSES, INERTIAS, COMS)
    model = chain.to_pinocchio()
    data = model.createData()
    q = RNG.uniform(-3, 3, 3)
    pin.forwardKinematics(model, data, q)
    T = np.eye(4)
    alpha, a, d = np.asarray(DH)
    for i in range(3):
        c, s, ca, sa = np.cos(q[i]), np.sin(q[i]), np.cos(alpha[i]), np.sin(alpha[i])
        T = T @ np.array([[c, -s * ca, s * sa, a[i] * c], [s, c * ca, -c * sa, a[i] * s],
                          [0, sa, ca, d[i]], [0, 0, 0, 1]])
        body = data.oMi[i + 1]
        origin = body.rotation @ np.array([a[i], 0.0, d[i]]) + body.translation
        np.testing.assert_allclose(origin, T[:3, 3], atol=1e-14)


def test_from_urdf_agrees_with_pinocchio_and_locks_joints():
    robot = FlexibleJointRobot.from_urdf(URDF)
    assert robot.chain.names == ("waist", "shoulder", "elbow")
    model = pin.buildModelFromUrdf(str(URDF))
    q, v = RNG.uniform(-3, 3, 3), RNG.uniform(-2, 2, 3)
    M, h, _, _ = _pin_terms(model, q, v, np.zeros(3))
    np.testing.assert_allclose(robot.chain.mass_matrix(q), M, atol=1e-12)
    np.testing.assert_allclose(robot.chain.nonlinear_effects(q, v), h, atol=1e-12)
    reduced = FlexibleJointRobot.from_urdf(URDF, joints={"shoulder": SPRING, "elbow": SPRING})
    assert reduced.chain.names == ("shoulder", "elbow") and reduced.nx == 8
    ref = pin.buildReducedModel(model, [model.getJointId("waist")], pin.neutral(model))
    M2, h2, _, _ = _pin_terms(ref, q[1:], v[1:], np.zeros(2))
    np.testing.assert_allclose(reduced.chain.dynamics(q[1:], v[1:])[0], M2, atol=1e-12)


def test_bad_robot_input_raises(tmp_path):
    with pytest.raises(fr.DimensionError, match="shape \\(3, n\\)"):
        FlexibleJointRobot.from_dh(np.zeros((3, 3, 1)), MASSES, INERTIAS, COMS)
    with pytest.raises(fr.DimensionError, match="rows alpha"):
        FlexibleJointRobot.from_dh(np.zeros((2, 3)), MASSES, INERTIAS, COMS)
    with pytest.raises(fr.ModelError, match="mass"):
        FlexibleJointRobot.from_dh(DH, [5.0, -1.0, 2.0], INERTIAS, COMS)
    with pytest.raises(fr.ModelError, match="not physical"):
        FlexibleJointRobot.from_dh(DH, MASSES, [[0.1, 0.01, 0.01]] * 3, COMS)
    with pytest.raises(fr.DimensionError, match="one drive per joint"):
        FlexibleJointRobot.from_dh(DH, MASSES, INERTIAS, COMS, joints=[SPRING, SPRING])
    with pytest.raises(fr.ModelError, match="stiffness"):
        LinearSpringDrive(stiffness=0.0, rotor_inertia=1e-5)
    with pytest.raises(fr.ModelError, match="does not exist"):
        FlexibleJointRobot.from_urdf(tmp_path / "missing.urdf")
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>"
                      "<parent link='a'/></robot>")
    with pytest.raises(fr.ModelError, match="could not load"):
        FlexibleJointRobot.from_urdf(broken)
    with pytest.raises(fr.ModelError, match="no joint"):
        FlexibleJointRobot.from_urdf(URDF, joints=["wrist"])


def _spong_pair():
    """The same arm with frictionless, linear harmonic drives and with linear springs."""
    hd = HarmonicDriveParameters(a1=0.0, k_sw=0.0, B_f=0.0, tau_fc=0.0, tau_static=0.0,
                                 B_v=1e-4, damping=0.5, I_s=1e6, V_s=1e9, a2=1.2e4)
    spring = LinearSpringDrive(stiffness=1.2e4, rotor_inertia=hd.J_wg, gear_ratio=100.0,
                               damping=0.5, motor_viscous=1e-4)
    return (FlexibleJointRobot.from_dh(DH, MASSES, INERTIAS, COMS, joints=hd),
            FlexibleJointRobot.from_dh(DH, MASSES, INERTIAS, COMS, joints=spring), hd)


def test_spong_reduction():
    """000 sec. 2.1.6: without friction and with a linear spring the HD robot is Spong's
    model (HD input in volts: motor torque k_t k_a u)."""
    robot_hd, robot_spong, hd = _spong_pair()
    x_hd = robot_hd.initial_state()
    x_sp = robot_spong.initial_state()
    x_hd[:3] = x_sp[:3] = [0.2, -0.4, 0.6]
    x_hd[3:6] = x_sp[3:6] = 100.0 * np.array([0.2, -0.4, 0.6])
    rng = np.random.default_rng(3)
    for _ in range(200):
        u = rng.normal(size=3) * 2.0
        x_hd = robot_hd.advance(x_hd, u, 1e-3)
        x_sp = robot_spong.advance(x_sp, u * hd.k_t * hd.k_a, 1e-3)
    np.testing.assert_allclose(x_hd[:12], x_sp, rtol=1e-9, atol=1e-11)


def test_equilibrium_and_linearize():
    robot = FlexibleJointRobot.from_dh(DH, MASSES, INERTIAS, COMS)
    x, u = robot.equilibrium(np.array([0.3, 0.5, -0.4]))
    assert np.max(np.abs(robot.derivatives(x, u))) < 1e-9
    np.testing.assert_allclose(robot.joint_torques(x), robot.chain.gravity_torque(x[:3]),
                               rtol=1e-10, atol=1e-10)
    # moving, sliding motors, hysteresis branch selected by the memory
    x[6:12] = RNG.normal(size=6)
    lin = robot.linearize(x, u)
    num = Plant.linearize(robot, x, u, step=1e-7)
    A = np.array(num.A)
    A[:, 18:] = 0.0                                  # the direction flags are discrete
    np.testing.assert_allclose(lin.A, A, rtol=1e-5, atol=1e-6 * np.abs(A).max())
    np.testing.assert_allclose(lin.B, num.B, rtol=1e-5, atol=1e-8 * np.abs(num.B).max())
    np.testing.assert_allclose(lin.C[:, :18], np.array(num.C)[:, :18], rtol=1e-5, atol=1e-3)


def test_linearize_matches_simulate_for_spong_robot():
    """Issue 4: linearize agrees with finite differences of simulate to 1e-6 (equilibrium
    under gravity; the spring robot is smooth)."""
    _, robot, _ = _spong_pair()
    x, u = robot.equilibrium(np.array([0.3, 0.5, -0.4]))
    assert checks.linearization_error(robot, x, u, t_final=0.05, amplitude=1e-5) < 1e-6


def test_energy_drift_and_order_spong_robot_under_gravity(capsys):
    """Issue 4: undamped, unforced (gravity is conservative): energy drift over 10 s at the
    default step < 1e-6; halving the step shows the order of DOP853."""
    spring = LinearSpringDrive(stiffness=1.2e4, rotor_inertia=3.3e-5)
    robot = FlexibleJointRobot.from_dh(DH, MASSES, INERTIAS, COMS, joints=spring)
    x0 = robot.initial_state()
    x0[:3] = [0.2, 0.7, -0.5]
    x0[3:6] = 100.0 * x0[:3] + [0.1, 0.1, -0.1]
    drift = checks.energy_drift(robot, x0, 10.0, 1e-3)
    coarse = FlexibleJointRobot.from_dh(DH, MASSES, INERTIAS, COMS, joints=spring,
                                        max_step=1.0)
    study = checks.convergence_order(coarse, x0, 0.03, [1e-3, 7.5e-4, 5e-4])
    with capsys.disabled():
        print(f"\nSpong robot: drift {drift:.2e} over 10 s at {robot.max_step * 1e3:.3g} ms; "
              f"steps {study.steps}, errors {study.errors}, orders {study.orders}")
    assert drift < 1e-6
    assert np.all(study.orders > 7.0)


def test_stacked_robots_advance_together():
    robots = [FlexibleJointRobot.from_dh(DH, MASSES, INERTIAS, COMS,
                                         joints=HarmonicDriveParameters(B_f=b))
              for b in (1.0, 2.0)]
    batch = FlexibleJointRobot.stack(robots)
    for r in robots:
        r.max_step = batch.max_step
    x = np.stack([r.equilibrium(np.array([0.0, 0.4, 0.2]))[0] for r in robots])
    u = np.array([[0.5, -2.0, 0.3], [0.2, -1.5, 0.1]])
    for _ in range(30):
        x_next = batch.advance(x, u, 1e-3)
        np.testing.assert_array_equal(x_next, [r.advance(x[i], u[i], 1e-3)
                                               for i, r in enumerate(robots)])
        x = x_next
    np.testing.assert_allclose(batch.energy(x), [r.energy(x[i]) for i, r in enumerate(robots)])


def test_dh_default_centres_of_mass_are_mid_link():
    """Without ``coms`` each link's centre of mass is the middle of its DH segment: a planar
    two-link arm under gravity along -y holds ``m1 g a1/2 + m2 g (a1 + a2/2)`` at the base."""
    dh = [[0.0, 0.0], [0.4, 0.3], [0.0, 0.0]]
    chain = SerialChain.from_dh(dh, [2.0, 1.0], [[1e-3] * 3] * 2, gravity=[0.0, -9.81, 0.0])
    expected = 9.81 * (2.0 * 0.2 + 1.0 * (0.4 + 0.15))
    assert chain.gravity_torque(np.zeros(2))[0] == pytest.approx(expected, rel=1e-12)
