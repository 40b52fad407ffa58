"""Tests of flexrobust.hinfsyn: optimal gamma against closed forms, python-control and an LMI
solution; closed-loop stability and the independently recomputed norm; the certified bracket;
discrete time; every standard assumption and bad input with its message."""

import warnings

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import flexrobust as fr


def sp_example_2_11():
    """Skogestad & Postlethwaite, Multivariable Feedback Control, Example 2.11 (the mixed-
    sensitivity case of python-control's own tests): gamma ~ 1.37."""
    s = ct.tf("s")
    G = 200 / ((10 * s + 1) * (0.05 * s + 1) ** 2)
    return fr.mixsyn_plant(G, (s / 1.5 + 10) / (s + 1e-3), 1).P


def loop_shaping_plant(G):
    """4-block plant: w = [output disturbance, input disturbance], z = [y; u], u = K y, so that
    F_l(P, K) = [I; K] (I - G K)^-1 [I, G]."""
    G = ct.ss(G)
    A, B, C, D = (np.asarray(m) for m in (G.A, G.B, G.C, G.D))
    n = A.shape[0]
    return ct.ss(A, np.hstack([np.zeros((n, 1)), B, B]), np.vstack([C, np.zeros((1, n)), C]),
                 [[1, D[0, 0], D[0, 0]], [0, 0, 1], [1, D[0, 0], D[0, 0]]])


def lmi_gamma(P, nmeas, ncon):
    """Optimal gamma by the Gahinet-Apkarian (1994) LMIs (projection lemma): an independent
    reference that handles D11 != 0 and D22 != 0."""
    import cvxpy as cp

    n = P.nstates
    nw, nz = P.ninputs - ncon, P.noutputs - nmeas
    A, B, C, D = (np.asarray(m) for m in (P.A, P.B, P.C, P.D))
    B1, B2, C1, C2 = B[:, :nw], B[:, nw:], C[:nz], C[nz:]
    D11, D12, D21 = D[:nz, :nw], D[:nz, nw:], D[nz:, :nw]
    N12 = sla.block_diag(sla.null_space(np.hstack([B2.T, D12.T])), np.eye(nw))
    N21 = sla.block_diag(sla.null_space(np.hstack([C2, D21])), np.eye(nz))
    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, n), symmetric=True)
    g = cp.Variable()
    M1 = cp.bmat([[A @ X + X @ A.T, X @ C1.T, B1], [C1 @ X, -g * np.eye(nz), D11],
                  [B1.T, D11.T, -g * np.eye(nw)]])
    M2 = cp.bmat([[A.T @ Y + Y @ A, Y @ B1, C1.T], [B1.T @ Y, -g * np.eye(nw), D11.T],
                  [C1, D11, -g * np.eye(nz)]])
    L1, L2 = N12.T @ M1 @ N12, N21.T @ M2 @ N21
    cons = [(L1 + L1.T) / 2 << -1e-7 * np.eye(L1.shape[0]),
            (L2 + L2.T) / 2 << -1e-7 * np.eye(L2.shape[0]),
            cp.bmat([[X, np.eye(n)], [np.eye(n), Y]]) >> 0]
    cp.Problem(cp.Minimize(g), cons).solve(solver="CLARABEL")
    return float(g.value)


def test_skogestad_example_2_11_against_python_control():
    """gamma ~ 1.37 as in S&P; python-control's hinfsyn (SB10AD to ~1e-8) within 1e-3."""
    P = sp_example_2_11()
    K, CL, gamma, info = fr.hinfsyn(P, 1, 1)
    assert gamma == pytest.approx(1.37, abs=1e-2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gam_pc = ct.hinfsyn(P, 1, 1)[2]
    assert gamma == pytest.approx(gam_pc, rel=1e-3)
    assert info.method == "sb10fd" and info.stability_margin > 0


def test_python_control_octave_example_controller():
    """python-control's test (from Octave, also SLICOT): K = -1/(s + 3); its closed loop is
    identically zero, so gamma = 0."""
    P = ct.ss(-1, [[1, 1]], [[1], [1]], [[0, 1], [1, 0]])
    K, CL, gamma, info = fr.hinfsyn(P, 1, 1)
    w = np.logspace(-2, 2, 9)
    np.testing.assert_allclose(fr.freqresp(K, w)[:, 0, 0], -1 / (1j * w + 3), rtol=1e-6)
    assert gamma < 1e-8 and info.gamma_lower == 0.0


@pytest.mark.parametrize("G, gamma_opt", [
    (ct.tf([1], [1, 1]), np.sqrt(4 - 2 * np.sqrt(2))),
    (ct.tf([1], [1, -1]), np.sqrt(4 + 2 * np.sqrt(2)))])
def test_glover_mcfarlane_closed_form(G, gamma_opt):
    """Optimal robust stabilisation of normalised coprime factors (McFarlane & Glover 1990):
    gamma_opt = sqrt(1 + rho(X Z)); for 1/(s -+ 1) X = Z = +-1 + sqrt(2). The result must lie
    in [gamma_opt, gamma_opt (1 + gamma_tol)] (gamma_tol = 1e-4), and the bracket around it."""
    K, CL, gamma, info = fr.hinfsyn(loop_shaping_plant(G), 1, 1)
    assert gamma_opt * (1 - 1e-9) <= gamma <= gamma_opt * (1 + 1e-4)
    assert info.gamma_lower < gamma_opt <= info.gamma_level <= info.gamma_lower * (1 + 1e-4)


def test_glover_mcfarlane_discrete():
    """The bilinear map preserves the optimum: the Tustin-discretised problem has the same
    gamma_opt; K is discrete with the plant's sample time."""
    Pd = fr.c2d(loop_shaping_plant(ct.tf([1], [1, -1])), 0.05)
    K, CL, gamma, info = fr.hinfsyn(Pd, 1, 1)
    gamma_opt = np.sqrt(4 + 2 * np.sqrt(2))
    assert gamma_opt * (1 - 1e-9) <= gamma <= gamma_opt * (1 + 1e-4)
    assert K.dt == 0.05 and CL.dt == 0.05 and info.method == "sb10fd+tustin"
    assert np.max(np.abs(np.linalg.eigvals(CL.A))) < 1


def test_parrott_static_plant():
    """A static plant: min_k ||[[a, b], [c, k]]|| = max(||[a, b]||, ||[a; c]||) (Parrott 1978);
    the controller is static."""
    a, b, c = 1.0, 2.0, 0.5
    P = ct.ss(np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((3, 0)),
              [[a, b, 0], [c, 0, 1], [0, 1, 0]])
    K, CL, gamma, info = fr.hinfsyn(P, 1, 1)
    assert gamma == pytest.approx(max(np.hypot(a, b), np.hypot(a, c)), rel=1e-4)
    assert K.nstates == 0


def test_nonzero_d11_d22_against_lmi():
    """No loop-shifting needed: with D11 and D22 != 0 the optimum matches the LMI solution
    (to 2e-4: LMI solver accuracy with a 1e-7 strictness margin)."""
    rng = np.random.default_rng(3)
    A = rng.standard_normal((3, 3)) / np.sqrt(3) + 0.3 * np.eye(3)
    B = rng.standard_normal((3, 3))
    C = rng.standard_normal((3, 3))
    D = rng.standard_normal((3, 3))
    P = ct.ss(A, B, C, D)                     # w: 2, u: 1, z: 2, y: 1
    gamma = fr.hinfsyn(P, 1, 1).gamma
    assert gamma == pytest.approx(lmi_gamma(P, 1, 1), rel=2e-4)


def test_closed_loop_internally_stable_and_norm_verified():
    """CL holds the states of P and K (internal stability); gamma is its H-infinity norm by
    the level-set method too (independent of SLICOT), and the closed loop equals F_l(P, K)
    evaluated pointwise."""
    P = sp_example_2_11()
    K, CL, gamma, info = fr.hinfsyn(P, 1, 1)
    assert CL.nstates == P.nstates + K.nstates
    assert np.max(np.linalg.eigvals(CL.A).real) < 0
    assert fr.hinfnorm(CL, method="hamiltonian").gain == pytest.approx(gamma, rel=1e-6)
    w = np.logspace(-3, 3, 25)
    Pw, Kw = fr.freqresp(P, w), fr.freqresp(K, w)
    ref = Pw[:, :2, :1] + Pw[:, :2, 1:] @ Kw @ np.linalg.solve(
        np.eye(1) - Pw[:, 2:, 1:] @ Kw, Pw[:, 2:, :1])
    np.testing.assert_allclose(fr.freqresp(CL, w), ref, rtol=1e-6, atol=1e-9)
    assert list(K.input_labels) == ["v[0]"] and list(K.output_labels) == ["u[0]"]


def test_suboptimal_level_and_bracket():
    P = sp_example_2_11()
    opt = fr.hinfsyn(P, 1, 1)
    sub = fr.hinfsyn(P, 1, 1, gamma=2.0)
    assert opt.gamma <= sub.gamma < 2.0 and sub.info.gamma_level == 2.0
    with pytest.raises(fr.SynthesisError, match="below the optimum"):
        fr.hinfsyn(P, 1, 1, gamma=opt.info.gamma_lower * (1 - 1e-3))


def test_warm_start_bracket_gives_same_optimum_faster():
    P = sp_example_2_11()
    cold = fr.hinfsyn(P, 1, 1, gamma_tol=1e-3)
    warm = fr.hinfsyn(P, 1, 1, gamma_tol=1e-3, gamma_bracket=(1.3, 1.5))
    assert warm.gamma == pytest.approx(cold.gamma, rel=1e-3)
    assert warm.info.evaluations < cold.info.evaluations
    wrong = fr.hinfsyn(P, 1, 1, gamma_tol=1e-3, gamma_bracket=(0.1, 0.2))   # widened upward
    assert wrong.gamma == pytest.approx(cold.gamma, rel=1e-3)


# --- assumptions and bad input ----------------------------------------------------------------

def test_wrong_nmeas_ncon():
    P = sp_example_2_11()
    with pytest.raises(fr.DimensionError, match="ncon = 2 but P has only 2 inputs"):
        fr.hinfsyn(P, 1, 2)
    with pytest.raises(fr.DimensionError, match="nmeas = 3 but P has only 3 outputs"):
        fr.hinfsyn(P, 3, 1)
    with pytest.raises(fr.DimensionError, match="positive integer"):
        fr.hinfsyn(P, 0, 1)
    with pytest.raises(fr.DimensionError, match="positive integer"):
        fr.hinfsyn(P, 1, 1.0)


def test_d12_rank_needs_a_control_weight():
    P = fr.mixsyn_plant(ct.tf([1], [1, 1]), ct.tf([1], [1, 1])).P    # no W_U, G strictly proper
    with pytest.raises(fr.AssumptionError, match=r"\(A2\) fails: D12.*control weight"):
        fr.hinfsyn(P, 1, 1)


def test_d21_rank_needs_sensor_noise():
    # y = x (no exogenous input reaches the measurement directly)
    P = ct.ss(-1, [[1, 1]], [[1], [1]], [[0, 1], [0, 0]])
    with pytest.raises(fr.AssumptionError, match=r"\(A2\) fails: D21.*sensor-noise"):
        fr.hinfsyn(P, 1, 1)


def test_imaginary_axis_zero_of_p12():
    G = ct.ss(ct.tf([1, 0, 1], [1, 2, 1]))                   # zeros at +-j
    A, B, C, D = (np.asarray(m) for m in (G.A, G.B, G.C, G.D))
    P = ct.ss(A, np.hstack([np.zeros((2, 1)), B]), np.vstack([C, C]),
              [[1, D[0, 0]], [1, D[0, 0]]])
    with pytest.raises(fr.AssumptionError, match=r"\(A3\) fails.*s = 0\+1j"):
        fr.hinfsyn(P, 1, 1)


def test_imaginary_axis_zero_of_p21_integrating_plant():
    P = fr.mixsyn_plant(ct.tf([1], [1, 0]), ct.tf([1], [1, 1]), 0.1).P
    with pytest.raises(fr.AssumptionError, match=r"\(A4\) fails.*s = 0.*input-disturbance"):
        fr.hinfsyn(P, 1, 1)


def test_no_stabilising_controller():
    """An unstable mode the control cannot reach: no stabilising controller exists. The error
    is both an AssumptionError (A1) and a SynthesisError."""
    P = ct.ss([[1, 0], [0, -1]], [[1, 0], [0, 1]], [[1, 1], [1, 1]], [[0, 1], [1, 0]])
    with pytest.raises(fr.SynthesisError, match=r"\(A1\) fails.*not stabilisable.*s = 1"):
        fr.hinfsyn(P, 1, 1)
    with pytest.raises(fr.AssumptionError):
        fr.hinfsyn(P, 1, 1)


def test_undetectable_integrating_weight():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        P = ct.augw(ct.tf([1], [1, 1]), ct.tf([1], [1, 0]), ct.tf(1, 1))   # W_S = 1/s
    with pytest.raises(fr.NoStabilisingControllerError, match="not detectable.*W_S = 1/s"):
        fr.hinfsyn(P, 1, 1)


def test_other_bad_input():
    P = sp_example_2_11()
    with pytest.raises(fr.InputError, match="gamma_tol must lie in"):
        fr.hinfsyn(P, 1, 1, gamma_tol=0.0)
    with pytest.raises(fr.InputError, match="gamma must lie in"):
        fr.hinfsyn(P, 1, 1, gamma=-1.0)
    with pytest.raises(fr.InputError, match="gamma_bracket must satisfy"):
        fr.hinfsyn(P, 1, 1, gamma_bracket=(2.0, 1.0))
    with pytest.raises(fr.InputError, match="unspecified sample time"):
        fr.hinfsyn(ct.ss(P.A, P.B, P.C, P.D, True), 1, 1)
    with pytest.raises(fr.InputError, match="improper"):
        fr.hinfsyn(ct.tf([[[1, 0, 0], [1]], [[1], [1]]], [[[1, 1], [1]], [[1], [1, 1]]]), 1, 1)


def test_without_assumption_checks_the_failure_says_how_to_diagnose():
    """SLICOT does not flag D12 = 0 itself here (its Riccati equation fails at every level):
    the search ends, bounded, with a SynthesisError pointing at check_assumptions."""
    P = fr.mixsyn_plant(ct.tf([1], [1, 1]), ct.tf([1], [1, 1])).P    # D12 = 0
    with pytest.raises(fr.SynthesisError, match="check_assumptions=True"):
        fr.hinfsyn(P, 1, 1, check_assumptions=False)


def test_discrete_assumption_reported_in_z():
    """An integrating discrete plant 1/(z - 1) with only a reference input: (A4) fails at
    z = 1, reported in the z-plane."""
    P = fr.mixsyn_plant(ct.tf([0.1], [1, -1], 0.1), ct.tf([0.1], [1, -0.9], 0.1), 0.1).P
    with pytest.raises(fr.AssumptionError, match=r"\(A4\) fails.*z = 1\b"):
        fr.hinfsyn(P, 1, 1)


@pytest.mark.filterwarnings("ignore::flexrobust.NumericalWarning")
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1))
def test_random_plants_properties(seed):
    """On random plants satisfying the assumptions: internally stable closed loop, gamma
    confirmed by the level-set norm, and the certified bracket gamma_lower < gamma <=
    (1 + gamma_tol) gamma_lower (many of these plants have an optimum that is numerically
    zero; a NumericalWarning then reports that no lower bound is given)."""
    rng = np.random.default_rng(seed)
    n, nw, nz = (int(v) for v in rng.integers([1, 1, 1], [6, 3, 3]))
    A = rng.standard_normal((n, n)) / np.sqrt(n) - rng.uniform(-0.5, 1.0) * np.eye(n)
    D = rng.standard_normal((nz + 1, nw + 1))
    P = ct.ss(A, rng.standard_normal((n, nw + 1)), rng.standard_normal((nz + 1, n)), D)
    try:
        K, CL, gamma, info = fr.hinfsyn(P, 1, 1, gamma_tol=1e-3)
    except fr.AssumptionError:
        assume(False)
    assert np.max(np.linalg.eigvals(CL.A).real) < 0
    # the level-set value is attained (a lower bound); near-optimal loops with gamma ~ 1e4 are
    # ill-conditioned enough that the two norm algorithms (AB13DD and the level-set iteration)
    # differ by up to ~1e-5 relative (seed 5912320: 1.07e-5), hence 1e-4 both ways
    assert gamma * (1 - 1e-4) <= fr.hinfnorm(CL, method="hamiltonian").gain <= gamma * (1 + 1e-4)
    if info.gamma_lower > 0:
        assert info.gamma_lower < gamma * (1 + 1e-9) and gamma <= 1.001 * info.gamma_lower
