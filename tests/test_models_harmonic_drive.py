"""Tests of the harmonic-drive joint (000 ch. 2): hysteresis, kinematic constraint, stiction,
amplifier limits, linearisation and integrator accuracy."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import flexrobust as fr
from flexrobust.models import HarmonicDriveJoint, HarmonicDriveParameters, hysteresis_loop
from flexrobust.models.harmonic_drive import flexspline_torque
from flexrobust.sim import checks
from flexrobust.sim.plant import Plant

# a frictionless, conservative joint (free mode, no hysteresis, no damping)
CONSERVATIVE = dict(B_v=0.0, tau_fc=0.0, tau_static=0.0, B_f=0.0, damping=0.0)


def test_default_joint_is_a_100_to_1_drive_with_the_thesis_motor():
    hd = fr.models.HarmonicDriveJoint()
    p = hd.parameters
    assert p.N == 100.0 and p.ratio == 100.0
    # 000 sec. 4.1: the motor delivers up to 1.12 N m at the 3 A current range
    assert p.k_t * p.I_s == pytest.approx(1.12, rel=0.01)
    assert hd.state_names == ("q_m", "dq_m", "q_rev", "tau_rev", "dir", "friction",
                              "amplifier")
    assert hd.output_names == ("tau_j", "q_m", "dq_m")
    # the catalogue stiffness fit: 40 N m (rated) at about 2.2 mrad of torsion
    assert p.torsion_at(40.0) == pytest.approx(2.17e-3, rel=0.02)


@pytest.mark.parametrize("field, value, message", [
    ("J_wg", 0.0, "J_wg"), ("a2", -1.0, "a2"), ("N", 0.0, "N"), ("I_s", -3.0, "I_s"),
    ("k_sw", 2.0e4, "soft-windup"), ("tau_static", 0.01, "static friction"),
    ("output", "wave", "output"), ("B_f", float("nan"), "B_f")])
def test_bad_parameters_raise_model_error(field, value, message):
    with pytest.raises(fr.ModelError, match=message):
        HarmonicDriveJoint(**{field: value})


def test_bad_joint_options_raise():
    with pytest.raises(fr.ModelError, match="mode"):
        HarmonicDriveJoint(mode="fixed")
    with pytest.raises(fr.ModelError, match="link_inertia"):
        HarmonicDriveJoint(mode="free", link_inertia=0.0)
    with pytest.raises(fr.ModelError, match="sensor_stiffness"):
        HarmonicDriveJoint(sensor_stiffness=-1.0)
    with pytest.raises(fr.InputError, match="integration method"):
        HarmonicDriveJoint(method="euler")


def test_hysteresis_loop_width_is_two_coulomb_levels():
    """000 eq. (2.7): far from the reversal points the loading and unloading branches are the
    spring curve +- B_f, so the loop is 2 B_f wide (gamma * 2 mrad = 7: tanh = 1 - 2e-6)."""
    p = HarmonicDriveParameters()
    up = np.linspace(-2.5e-3, 2.5e-3, 2001)
    path = np.concatenate([up, up[::-1], up])  # settle on the loop first
    tau = hysteresis_loop(p, path, q_rev=-2.5e-3, tau_rev=float(p.stiffness(-2.5e-3)) - p.B_f,
                          direction=1.0)
    loading, unloading = tau[-2001:], tau[2001:4002][::-1]
    mid = np.abs(up) < 5e-4
    np.testing.assert_allclose(loading[mid] - unloading[mid], 2 * p.B_f, rtol=1e-4)
    np.testing.assert_allclose(0.5 * (loading + unloading)[mid], p.stiffness(up[mid]),
                               atol=1e-3 * p.B_f)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-3e-3, 3e-3), min_size=2, max_size=12))
def test_hysteresis_stays_within_the_coulomb_band(turning_points):
    """000 eq. (2.7): tau_s - B_f <= tau_h <= tau_s + B_f along any load history."""
    p = HarmonicDriveParameters()
    path = np.concatenate([np.linspace(a, b, 50) for a, b in
                           zip([0.0] + turning_points[:-1], turning_points)])
    tau = hysteresis_loop(p, path)
    band = np.abs(tau - p.stiffness(path))
    assert np.all(band <= p.B_f * (1 + 1e-12))


def test_hysteresis_depends_on_the_load_history():
    """Two histories ending at the same torsion give different torques; the slope right after
    a full reversal is tau_s' + 2 gamma B_f (000: gamma sets the loading-unloading slope)."""
    p = HarmonicDriveParameters()
    q_end = 5e-4
    a = hysteresis_loop(p, np.concatenate([np.linspace(0, 2e-3, 200),
                                           np.linspace(2e-3, q_end, 200)]))[-1]
    b = hysteresis_loop(p, np.linspace(0, q_end, 200))[-1]
    assert a < b - p.B_f           # unloading branch lies below the virgin loading curve
    q_star, tau_star = 2.5e-3, float(p.stiffness(2.5e-3)) + p.B_f  # on the upper branch
    dq = 1e-9
    slope = (flexspline_torque(q_star - dq, q_star, tau_star, -1.0, p.a1, p.a2, p.k_sw, p.a_sw,
                               p.B_f, p.gamma) - tau_star) / -dq
    expected = p.tangent_stiffness(q_star) + 2 * p.gamma * p.B_f
    assert slope == pytest.approx(float(expected), rel=1e-5)


@pytest.mark.parametrize("output, ratio", [("flexspline", 100.0), ("circular", 101.0)])
def test_kinematic_constraint_and_port_torques(output, ratio):
    """000 eqs. (2.10)-(2.12): q_wg = (N+1) q_c - N q_f, tau_f = N tau_w, tau_c = (N+1)
    tau_w; a frictionless restrained joint settles at the link torque r k_t i."""
    hd = HarmonicDriveJoint(output=output, mode="free", link_inertia=0.3,
                            tau_fc=0.0, tau_static=0.0, B_f=0.0)
    x = np.array([0.31, 2.0e-3, 4.0, 0.03, 0.0, 0.0, 1.0, 1.0, 0.0])
    q_wg, q_c, q_f = hd.port_angles(x)
    assert q_wg == pytest.approx((101.0 * q_c - 100.0 * q_f), abs=1e-15)
    tau = hd.port_torques(x)
    assert tau.tau_f == pytest.approx(100.0 * tau.tau_w, rel=1e-14)
    assert tau.tau_c == pytest.approx(101.0 * tau.tau_w, rel=1e-14)
    link_side = tau.tau_f if output == "flexspline" else tau.tau_c
    assert hd.joint_torque(x) == pytest.approx(link_side, rel=1e-14)
    # restrained and damped: the joint torque settles at r * k_t * k_a * u
    rest = HarmonicDriveJoint(output=output, tau_fc=0.0, tau_static=0.0, B_f=0.0, B_v=2e-3)
    res = rest.simulate(0.5, 4.0, 1e-3)
    p = rest.parameters
    assert rest.parameters.ratio == ratio
    assert res.signal("tau_j")[-1] == pytest.approx(ratio * p.k_t * p.k_a * 4.0, rel=1e-6)


def test_stiction_holds_below_breakaway_and_releases_above():
    hd = HarmonicDriveJoint()
    p = hd.parameters
    below = 0.9 * p.tau_static / (p.k_t * p.k_a)
    res = hd.simulate(1.0, below, 1e-3)
    assert np.all(res.x[:, 0] == 0.0) and np.all(res.x[:, 1] == 0.0)
    res = hd.simulate(0.2, 1.2 * p.tau_static / (p.k_t * p.k_a), 1e-3)
    assert res.x[-1, 0] > 0.0


def test_no_chattering_when_the_motor_comes_to_rest():
    """After a pulse the motor decelerates by friction and sticks: the velocity becomes
    exactly zero and never changes sign again (no chattering), with a coarse 1 ms sample."""
    hd = HarmonicDriveJoint(mode="free", link_inertia=0.2)
    u = np.where(np.arange(0.0, 1.0 + 5e-4, 1e-3) < 0.05, 3.0, 0.0)
    res = hd.simulate(1.0, u, 1e-3)
    v = res.signal("x.dq_m")
    assert v[-1] == 0.0
    late = v[res.t > 0.6]
    assert np.count_nonzero(np.diff(np.sign(late))) == 0


def test_switches_are_located_so_that_the_solution_converges_with_the_step():
    """+-10 V square waves drive the free joint through every switch of the model (current
    limit, supply-voltage limit against the back EMF, stick and slip, load reversals): halving
    the step keeps the solution within 1e-7 of a reference with a step 16 times smaller, i.e.
    the events are located, not integrated across."""
    t = np.arange(0.0, 0.3 + 5e-4, 1e-3)
    u = np.where((t // 0.05) % 2 == 0, 10.0, -10.0)
    base = HarmonicDriveJoint(mode="free", link_inertia=0.05)
    runs = [HarmonicDriveJoint(mode="free", link_inertia=0.05, max_step=base.max_step / f,
                               event_tolerance=1e-12).simulate(0.3, u, 1e-3).x
            for f in (1, 2, 16)]
    ref = runs[-1]
    assert np.max(np.abs(ref[:, 2])) > 100.0                     # near the no-load speed
    assert np.any(ref[:, 7] == 0.0) and np.any(ref[:, 8] != 0.0)  # stuck, voltage-limited
    assert np.abs(np.diff(ref[:, 6])).sum() > 20                 # load reversals
    for x in runs[:-1]:
        scale = np.max(np.abs(ref[:, :4]), axis=0)
        assert np.max(np.abs(x[:, :4] - ref[:, :4]) / scale) < 1e-7


def test_amplifier_current_and_voltage_limits():
    """000 sec. 2.1.1: |i| <= I_s and r_m i + k_b w within +-V_s."""
    hd = HarmonicDriveJoint()
    p = hd.parameters
    x = hd.initial_state()
    assert hd.motor_current(x, [100.0]) == pytest.approx(p.I_s)
    x[1] = 100.0                       # 100 rad/s: back EMF 37.3 V of the 40 V supply
    assert hd.motor_current(x, [100.0]) == pytest.approx((p.V_s - p.k_b * 100.0) / p.r_m)
    assert hd.motor_current(x, [-100.0]) == pytest.approx(-p.I_s)


@pytest.mark.parametrize("options", [
    dict(), dict(mode="free"), dict(mode="free", sensor_stiffness=1.42e5),
    dict(sensor_stiffness=1.42e5), dict(output="circular", mode="free", damping=0.5)])
def test_analytic_jacobian_matches_finite_differences(options):
    hd = HarmonicDriveJoint(**options)
    rng = np.random.default_rng(7)
    x = hd.initial_state()
    nc = hd.n_continuous
    x[:nc // 2] = 0.3 * rng.normal(size=nc // 2) * np.r_[1.0, [1e-2] * (nc // 2 - 1)]
    x[nc // 2:nc] = rng.normal(size=nc // 2)
    x[nc:] = [1e-3, 5.0, -1.0, np.sign(x[nc // 2]), 0.0]   # sliding, amplifier free
    u = np.array([2.0])
    lin = hd.linearize(x, u)
    num = Plant.linearize(hd, x, u, step=1e-7)
    modes = [hd.state_names.index(m) for m in ("dir", "friction", "amplifier")]  # discrete
    for ours, ref in ((lin.A, num.A), (lin.B, num.B), (lin.C, num.C)):
        ref = np.array(ref)
        if ref.shape[1] == hd.nx:
            ref[:, modes] = 0.0
        np.testing.assert_allclose(ours, ref, rtol=1e-5, atol=1e-6 * np.abs(ref).max())


def test_linearize_matches_simulate_at_a_preloaded_equilibrium():
    """Issue 4: linearize agrees with finite differences of simulate to 1e-6 (no hysteresis
    or Coulomb friction, so the small signal is smooth; cubic stiffness and soft windup
    active at a 20 N m preload of the restrained joint)."""
    hd = HarmonicDriveJoint(tau_fc=0.0, tau_static=0.0, B_f=0.0, B_v=1e-3)
    p = hd.parameters
    x_op = hd.initial_state()
    x_op[0] = p.N * p.torsion_at(20.0)
    u_op = np.array([20.0 / p.N / (p.k_t * p.k_a)])
    assert checks.linearization_error(hd, x_op, u_op, t_final=0.05, amplitude=1e-5) < 1e-6


def test_free_joint_linearisation_is_the_two_inertia_oscillator():
    """Closed form: untwisted, frictionless, the free joint oscillates at
    w^2 = (a2 - k_sw) (1/(N^2 J_wg) + 1/J_l) (stiffness at zero torsion: soft windup)."""
    hd = HarmonicDriveJoint(mode="free", link_inertia=0.3, tau_fc=0.0, tau_static=0.0,
                            B_f=0.0, B_v=0.0)
    p = hd.parameters
    w = np.max(np.abs(np.linalg.eigvals(hd.linearize().A).imag))
    expected = np.sqrt((p.a2 - p.k_sw) * (1 / (p.N ** 2 * p.J_wg) + 1 / 0.3))
    assert w == pytest.approx(expected, rel=1e-12)


def test_one_sided_small_signal_along_the_hysteresis_branch():
    """With hysteresis the Jacobian is that of the branch the memory selects: a small step
    along that branch (before the response reverses) agrees with it to 1e-6."""
    hd = HarmonicDriveJoint(tau_fc=0.0, tau_static=0.0, B_v=1e-3)
    p = hd.parameters
    q0 = p.torsion_at(20.0)
    tau0 = float(p.stiffness(q0))
    x_op = np.array([p.N * q0, 0.0, q0, tau0, 1.0, 1.0, 0.0])  # just reversed, at rest
    u_op = np.array([tau0 / p.N / (p.k_t * p.k_a)])
    lin = fr.sim.LinearPlant(hd.linearize(x_op, u_op))
    a = 1e-7 * u_op[0]
    t_final = 4e-3                                     # half a period is about 8 ms
    y1 = hd.simulate(t_final, u_op + a, 1e-4, x0=x_op).y
    y0 = hd.simulate(t_final, u_op, 1e-4, x0=x_op).y
    yl = lin.simulate(t_final, [1.0], 1e-4, x0=np.zeros(hd.nx)).y
    fd = (y1 - y0) / a
    assert np.max(np.abs(fd - yl)) / np.max(np.abs(yl)) < 1e-6


def test_energy_drift_and_order_of_the_integrator(capsys):
    """Issue 4: undamped, unforced: energy drift over 10 s at the default step < 1e-6;
    halving the step shows the 8th order of DOP853."""
    hd = HarmonicDriveJoint(mode="free", link_inertia=0.3, **CONSERVATIVE)
    x0 = hd.initial_state()
    x0[0], x0[2] = 0.2, 5.0            # 2 mrad torsion (28 N m), motor spinning
    drift = checks.energy_drift(hd, x0, 10.0, 1e-3)
    coarse = HarmonicDriveJoint(mode="free", link_inertia=0.3, max_step=1.0, **CONSERVATIVE)
    study = checks.convergence_order(coarse, x0, 0.09, [1.5e-3, 7.5e-4, 3.75e-4])
    with capsys.disabled():
        print(f"\nHD joint: drift {drift:.2e} over 10 s at {hd.max_step * 1e3:.3g} ms; "
              f"steps {study.steps}, errors {study.errors}, orders {study.orders}, "
              f"energy drifts {study.energy_drift}")
    assert drift < 1e-6
    assert np.all(study.orders > 7.5)


def test_stacked_joints_advance_like_single_joints():
    joints = [HarmonicDriveJoint(B_f=b, mode="free") for b in (0.5, 2.0, 3.0)]
    batch = HarmonicDriveJoint.stack(joints)
    assert batch.max_step == min(j.max_step for j in joints)   # the common step
    for j in joints:
        j.max_step = batch.max_step
    x = np.tile(joints[0].initial_state(), (3, 1))
    u = np.array([[2.0], [3.0], [-1.0]])
    for _ in range(20):
        x_next = batch.advance(x, u, 1e-3)
        single = np.array([j.advance(x[i], u[i], 1e-3) for i, j in enumerate(joints)])
        np.testing.assert_array_equal(x_next, single)
        x = x_next
    with pytest.raises(fr.InputError, match="same type and structure"):
        HarmonicDriveJoint.stack([joints[0], HarmonicDriveJoint()])


def test_load_reversal_is_an_event_of_kind_2():
    """The reversal guard is declared of kind 2 (hybrid_rk: RK3 lets steps across it stand):
    its reset changes only the memory, and the right-hand side of the new branch differs from
    the old branch's by O((t - t_e)^2) after the event, so halving the time since the reversal
    quarters the difference (measured ratio close to 4)."""
    from flexrobust.models import hybrid_rk as hr
    from flexrobust.models.harmonic_drive import DRIVE_GUARD_KINDS, _joint_jump, _joint_rhs

    joint = HarmonicDriveJoint()
    assert DRIVE_GUARD_KINDS[0] == 2 and tuple(joint._kinds) == DRIVE_GUARD_KINDS
    p, w, u = joint._params[0], joint._work, np.zeros(1)
    # at rest at a torsion of 2 mrad on the virgin loading branch, sliding forwards: the
    # flex spline pulls the motor back, so the torsion rate turns negative from here
    x0 = np.array([2e-3 * joint.parameters.N, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0])
    reversed_ = x0.copy()
    _joint_jump(reversed_, 0, u, p, w)
    np.testing.assert_array_equal(reversed_[:2], x0[:2])            # memory only
    assert reversed_[4] == -1.0 and reversed_[2] == pytest.approx(2e-3)
    A, b = hr.tableau("dop853")[:2]
    K, xs = np.zeros((b.size, x0.size)), np.zeros(x0.size)
    f_old, f_new = np.zeros(x0.size), np.zeros(x0.size)

    def difference(t):
        xt = np.zeros(x0.size)
        hr._rk_step(_joint_rhs, x0, u, p, t, 2, A, b, K, xs, xt, w, False)   # old branch
        assert xt[1] < 0.0
        _joint_rhs(xt, u, p, f_old, w)
        xt[2:] = reversed_[2:]
        _joint_rhs(xt, u, p, f_new, w)
        return abs(f_new[1] - f_old[1])

    d1, d2 = difference(2e-5), difference(1e-5)
    assert d1 > 0.0
    assert 3.5 < d1 / d2 < 4.5


def test_rk3_keeps_its_order_across_the_load_reversals_of_the_joint():
    """RK3 lets its steps across the joint's load reversals stand (kind 2); under a 20 Hz
    command with 20 reversals in 0.5 s the motor angle still converges at order 3 against a
    fine DOP853 reference (measured: 3.7e-6 and 4.0e-7 rad at 0.2 and 0.1 ms steps)."""

    def run(joint):
        x, path, reversals = joint.initial_state(), [], 0
        for k in range(500):
            s = x[4]
            x = joint.advance(x, np.array([2.0 * np.sin(2 * np.pi * 20.0 * k * 1e-3)]), 1e-3)
            reversals += x[4] != s
            path.append(x[0])
        return np.array(path), reversals

    reference, n_reversals = run(HarmonicDriveJoint(max_step=2.5e-5, event_tolerance=1e-13))
    assert n_reversals >= 20
    errors = []
    for step in (2e-4, 1e-4):
        path, reversals = run(HarmonicDriveJoint(max_step=step, method="rk3"))
        assert reversals == n_reversals
        errors.append(np.abs(path - reference).max())
    assert errors[0] < 1e-5
    assert np.log2(errors[0] / errors[1]) > 2.5
