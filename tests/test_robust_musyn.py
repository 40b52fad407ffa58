"""Tests of flexrobust.musyn: D-K iteration on the distillation column (Skogestad &
Postlethwaite sec. 8.12; the numbers of issue 3), D,G-K iteration on an uncertain plant with
real parameters validated by sampling them, the iteration's invariants (closed loop stable
after every K-step, mu never increasing between accepted iterations), the independently
recomputed certificate, discrete time, the discretised controller, and bad input."""

import logging
import warnings

import control as ct
import numpy as np
import pytest

import flexrobust as fr
from flexrobust.errors import NumericalWarning
from flexrobust.lti.freqresp import freqresp


def distillation():
    """LV distillation column with diagonal input uncertainty and a performance weight on S
    (Skogestad & Postlethwaite, Multivariable Feedback Control, 2nd ed., Example 8.13 / Table
    8.2; the epsilon of the integrator as in dkpy's example)."""
    G = ct.append(ct.ss(ct.tf([1], [75, 1])), ct.ss(ct.tf([1], [75, 1]))) * \
        np.array([[87.8, -86.4], [108.2, -109.6]])
    return fr.robust_performance_plant(G, ct.tf([1, 0.2], [0.5, 1]),
                                       0.5 * ct.tf([10, 1], [10, 1e-5]),
                                       kind="input_multiplicative", structure="diagonal")


def servo(percent=30.0):
    """Second-order mode with uncertain stiffness and damping (real parameters) in a tracking
    loop: inputs [r; u], outputs [W_S e; W_U u; e]."""
    k = fr.ureal("k", 1.0, percent=percent)
    c = fr.ureal("c", 0.4, percent=50)
    s = ct.tf("s")
    G = 1 / (s ** 2 + c * s + k)
    one = ct.ss([], [], [], [[1.0]])
    Y = fr.uncertain.append(one, G, one) * np.array([[1, 0], [0, 1], [0, 1]], float)
    return fr.uncertain.append(ct.ss(ct.tf([0.5, 0.3], [1, 0.003])), ct.ss([], [], [], [[0.1]]),
                               one) * np.array([[1, -1, 0], [0, 0, 1], [1, -1, 0]], float) * Y


@pytest.fixture(scope="module")
def dk_result():
    gp = distillation()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        return fr.musyn(gp.P, gp.nmeas, gp.ncon, gp.blocks, omega=np.logspace(-3, 3, 61),
                        max_iter=4, certificate_points=150)


@pytest.fixture(scope="module")
def dgk_result():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        return fr.musyn(servo(), 1, 1, omega=np.logspace(-1.5, 1.5, 60), max_iter=3,
                        certificate_points=120)


def test_distillation_reaches_dkpy_fixed_order_result(dk_result):
    """Issue 3: dkpy 0.1.9 with fixed fit order 4 and 3 iterations on the same 61 points
    reaches mu = 1.036; 4 iterations with automatic orders must do at least as well
    (certified on the dense grid). The first design is the H-infinity one (mu ~ 1.18)."""
    assert dk_result.method == "dk"
    assert dk_result.history[0].mu_peak == pytest.approx(1.18, rel=0.01)
    assert dk_result.mu_peak <= 1.036
    assert dk_result.K.nstates == dk_result.best_iteration.controller_order


def test_closed_loop_stable_after_every_k_step(dk_result, dgk_result):
    for res in (dk_result, dgk_result):
        for it in res.history:
            assert it.stable == np.isfinite(it.mu_peak)
        assert all(it.stable for it in res.history if it.accepted)
        assert fr.stability_margin(res.CL) > 0
        assert fr.stability_margin(fr.lower_lft(res.P, res.K)) > 0


def test_mu_never_increases_between_accepted_iterations(dk_result, dgk_result):
    for res in (dk_result, dgk_result):
        accepted = [it.mu_peak for it in res.history if it.accepted]
        assert accepted[0] == res.history[0].mu_peak
        assert all(b < a for a, b in zip(accepted, accepted[1:]))
        assert res.best_iteration.mu_peak == min(accepted)
        for it in res.history[1:]:
            assert it.accepted == (it.mu_peak < min(x.mu_peak for x in res.history[:it.index]
                                                    if x.accepted))


def test_certificate_is_recomputed_independently(dk_result):
    """The certificate is mussv of the final closed loop on its own dense grid, from scratch:
    recomputing it gives the same bound, its grid is denser than the iteration grid, and an
    independent 3000-point grid finds no higher value (up to mussv's tolerance)."""
    res = dk_result
    assert res.mu.omega.size > 2 * res.omega.size
    again = fr.mussv(freqresp(res.CL, res.mu.omega), res.blocks, res.mu.omega)
    np.testing.assert_allclose(again.upper, res.mu.upper, rtol=1e-6)
    assert res.mu_peak >= res.mu.peak_upper
    dense = np.geomspace(res.omega[0] / 10, res.omega[-1] * 10, 3000)
    assert fr.mussv(res.CL, res.blocks, dense, lower=False).peak_upper <= res.mu_peak * (1 + 1e-3)
    assert np.all(res.mu.lower <= res.mu.upper * (1 + 1e-9))
    assert res.mu.peak_lower > 0.9 * res.mu_peak               # complex mu: a tight bound


def test_history_reports_orders_and_progress(dk_result, caplog):
    res = dk_result
    assert res.history[0].orders == () and np.isnan(res.history[0].fit_error)
    for it in res.history[1:]:
        assert len(it.orders) == len(res.blocks) and it.orders[-1] == 0
        assert max(it.orders) <= 5 and it.g_orders == ()
    gp = distillation()
    with caplog.at_level(logging.INFO, logger="flexrobust.robust.musyn"):
        fr.musyn(gp.P, gp.nmeas, gp.ncon, gp.blocks, omega=np.logspace(-3, 3, 31), max_iter=1,
                 certificate_points=40)
    text = caplog.text
    assert "iteration 0" in text and "iteration 1" in text and "certified mu peak" in text


def test_dgk_on_real_parameters_validated_by_sampling(dgk_result):
    """D,G-K on an uncertain plant (real stiffness and damping): the structure is the
    plant's real blocks plus the performance block, the design improves on the H-infinity
    start, and no sampled plant violates the certificate: for normalised parameters within
    1/mu_peak the closed loop is stable with ||F_l(P, K)||_inf < mu_peak (main loop theorem),
    checked on the substituted systems (vertices and random samples)."""
    res = dgk_result
    assert res.method == "dgk"
    assert [b.kind for b in res.blocks] == ["real", "real", "full"]
    assert res.mu_peak < res.history[0].mu_peak
    usys = servo()
    radius = min(1.0, 1.0 / res.mu_peak)
    rng = np.random.default_rng(1)
    deltas = [(a, b) for a in (-1, 1) for b in (-1, 1)] + [tuple(rng.uniform(-1, 1, 2))
                                                           for _ in range(12)]
    for dc, dk in deltas:
        P = usys.substitute_normalized(c=radius * dc, k=radius * dk)
        CL = fr.lower_lft(P, res.K)
        assert fr.stability_margin(CL) > 0
        assert fr.hinfnorm(CL).gain < res.mu_peak


def test_discrete_plant_and_discretised_controller(dk_result):
    """A discrete plant is solved through its Tustin equivalent; the controller comes back
    discrete with the plant's sample time. The continuous controller discretised by Tustin
    matches its continuous response below Nyquist/10 (000 implements its controllers so)."""
    dt = 0.5
    Kd = dk_result.discretize(dt)
    w = np.logspace(-3, np.log10(np.pi / dt / 10), 40)
    Kc = freqresp(dk_result.K, w)
    err = np.abs(freqresp(Kd, w) - Kc) / np.maximum(np.abs(Kc), 1e-12)
    assert np.max(err[np.abs(Kc) > 1e-6 * np.max(np.abs(Kc))]) < 0.05
    gp = distillation()
    Pd = fr.c2d(gp.P, dt, "tustin")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        res = fr.musyn(Pd, gp.nmeas, gp.ncon, gp.blocks, omega=np.logspace(-3, 0.5, 31),
                       max_iter=1, certificate_points=60)
    assert res.K.dt == dt and res.CL.dt == dt
    assert fr.stability_margin(res.CL) > 0
    assert res.mu_peak < 1.15


# --- bad input --------------------------------------------------------------------------------

def test_bad_partition_and_blocks():
    gp = distillation()
    P, blocks = gp.P, gp.blocks
    with pytest.raises(fr.DimensionError, match="nmeas"):
        fr.musyn(P, 0, 2, blocks)
    with pytest.raises(fr.DimensionError, match="ncon"):
        fr.musyn(P, 2, 6, blocks)
    with pytest.raises(fr.DimensionError, match="block structure"):
        fr.musyn(P, 2, 2, [[1, 1], [2, 2]])
    with pytest.raises(fr.InputError, match="blocks are required"):
        fr.musyn(P, 2, 2)
    with pytest.raises(fr.InputError, match="method"):
        fr.musyn(P, 2, 2, blocks, method="hinf")
    with pytest.raises(fr.InputError, match="max_order"):
        fr.musyn(P, 2, 2, blocks, max_order=-1)
    with pytest.raises(fr.InputError, match="fit_tol"):
        fr.musyn(P, 2, 2, blocks, fit_tol=0.0)
    with pytest.raises(fr.InputError, match="Nyquist"):
        fr.musyn(fr.c2d(P, 1.0), 2, 2, blocks, omega=[0.1, 10.0])


def test_bad_uncertain_plant():
    usys = servo()
    with pytest.raises(fr.DimensionError, match="nmeas"):
        fr.musyn(usys, 3, 1)
    with pytest.raises(fr.InputError, match="do not match"):
        fr.musyn(usys, 1, 1, blocks=[[-1, 0], [1, 2]])
    plain = fr.uncertain.as_uncertain(ct.ss(ct.tf([1], [1, 1])) * np.ones((2, 2)))
    with pytest.raises(fr.InputError, match="no uncertain elements"):
        fr.musyn(plain, 1, 1)


def test_improper_plant_and_unstable_weight():
    """An improper plant is refused; an unstable weight on an exogenous signal leaves a mode
    no controller can reach (assumption A1 of hinfsyn, with its remedy)."""
    gp = distillation()
    with pytest.raises(fr.InputError, match="improper"):
        fr.musyn(ct.tf([1, 0, 0], [1, 1]) * np.ones((3, 3)), 1, 1, [[1, 1], [1, 1]])
    # append an unstable weight 1/(s - 1) from w[0] to an extra output of z
    W = ct.ss(ct.tf([1], [1, -1]))
    P = gp.P
    A = np.block([[np.asarray(P.A), np.zeros((P.nstates, 1))],
                  [np.zeros((1, P.nstates)), np.asarray(W.A)]])
    B = np.vstack([np.asarray(P.B), np.hstack([np.zeros((1, 2)), np.asarray(W.B),
                                               np.zeros((1, 3))])])
    C = np.block([[np.asarray(P.C)[:4], np.zeros((4, 1))],
                  [np.zeros((1, P.nstates)), np.asarray(W.C)],
                  [np.asarray(P.C)[4:], np.zeros((2, 1))]])
    D = np.vstack([np.asarray(P.D)[:4], np.zeros((1, 6)), np.asarray(P.D)[4:]])
    bad = ct.ss(A, B, C, D)
    with pytest.raises(fr.NoStabilisingControllerError, match="stabilis"):
        fr.musyn(bad, 2, 2, [[1, 1], [1, 1], [2, 3]])


def test_no_stabilising_controller():
    """An unstable plant mode that the controls cannot move (assumption A1)."""
    P = ct.ss([[1.0]], [[1.0, 0.0]], [[1.0], [1.0]], [[0.0, 1.0], [1.0, 0.0]])
    with pytest.raises(fr.NoStabilisingControllerError):
        fr.musyn(P, 1, 1, [[1, 1]])


def test_k_step_assumption_failure_rejects_the_iteration_instead_of_aborting():
    """Regression (found by the 001 study): on a badly scaled D-scaled plant SLICOT's rank test
    fails inside a K-step although the unscaled plant passes it; musyn must reject that
    iteration and keep the best controller, not raise."""
    s = ct.tf("s")
    num, den = ct.pade(0.0023876667323365157, 2)
    P0 = ct.ss(0.9864895788881374 * ct.tf(num, den) / (s + 2.0) ** 2)
    Wd = ct.tf([1.7555640976457413e4, 2.6471789579442511e6, 2.0037101573671875e9,
                1.28332867152e11, 3.7266128056832e13],
               [1.0, 1.9671400246165523e6, 3.5385276104716563e9, 2.7695427867766992e11,
                2.3590742277053506e14])
    wb, wi, wu = 2 * np.pi * 6, 2 * np.pi * 2, 2 * np.pi * 60
    WS = 0.5 * ((s / wb + 1) / (s / wb + 1e-3)) ** 2 * (s + wi) / (s + 1e-3 * wi)
    WU = (1 / 3e4) * ((s / wu + 1) / (s / (30 * wu) + 1)) ** 2
    gp = fr.robust_performance_plant(P0, Wd, WS, WU)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = fr.musyn(gp.P, gp.nmeas, gp.ncon, gp.blocks, max_iter=3)
    assert np.isfinite(res.mu_peak)
    assert np.max(np.linalg.eigvals(res.CL.A).real) < 0
