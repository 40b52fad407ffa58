"""Tests of flexrobust.studies.direct_drive_mu (001 as a workflow), on the reduced settings of
``quick=True`` (4 postures, 3 averaged periods, 2 D-K iterations): the pipeline end to end,
identification against the model, the uncertainty weight against the data, stability of the
sampled MIMO loop at every posture, the mu certificate, the JSON keys and the command line."""

import json
import os
import subprocess
import sys

import control as ct
import numpy as np
import pytest

import flexrobust as fr
from flexrobust.models import DirectDriveArm
from flexrobust.studies import direct_drive_mu as study
from flexrobust.studies._direct_drive_ident import pd_feedback, pd_gains
from flexrobust.studies._direct_drive_verify import along_reference_plant

JOINT_KEYS = {
    "joint", "mu_peak", "mu_target_met", "bandwidth_hz", "trade_off", "weight_orders",
    "W_delta_mean_gap_db", "controller_order", "dk_iterations", "dscale_orders",
    "musyn_stop_reason", "nominal", "worst_WS_S", "worst_Wdelta_T", "worst_Wdelta_T0",
    "worst_WU_U", "worst_robust_performance", "postures_T_within_bound",
    "postures_robust_performance", "postures", "identification", "pd", "tracking_error_mu",
    "tracking_error_pd", "tracking_error_001_mu", "tracking_error_001_pd", "spectrum_ratio"}


@pytest.fixture(scope="module")
def arm():
    return DirectDriveArm()


@pytest.fixture(scope="module")
def result():
    return study.run(quick=True, figures=False)


def _experiment_reference(arm, posture, joint, omega, pd):
    """The model's FRF of ``joint`` as the closed-loop experiment measures it, built from
    ``plant_frf`` (continuous, with the two-sample delay) with the zero-order hold's
    ``(1 - exp(-jwT))/(jwT)`` and the other two joints under the identification PD (aliasing
    neglected: below 100 Hz it is under 1.5 % for the double integrator)."""
    T = arm.sample_time
    P = arm.plant_frf(omega, posture) * ((1 - np.exp(-1j * omega * T)) / (1j * omega * T))[
        :, None, None]
    C = fr.freqresp(pd, omega)[:, 0, 0]
    o = [k for k in range(3) if k != joint]
    out = np.empty(omega.size, complex)
    for k in range(omega.size):
        Poo = P[k][np.ix_(o, o)]
        out[k] = P[k][joint, joint] - P[k][joint, o] @ np.linalg.solve(
            np.eye(2) + C[k] * Poo, C[k] * P[k][o, joint])
    return out


def test_pipeline_runs_end_to_end(result):
    """Every joint gets a controller, a certificate, a verification and tracking numbers; the
    mu target of 001 eq. (15) is met on these data (the bandwidth search ends below it, for
    joint 1 at the low end of the range: its posture-dependent base anti-resonance costs
    bandwidth); the nonlinear tracking run stays bounded (errors below 0.5 rad)."""
    joints = result.numbers["joints"]
    assert [j["joint"] for j in joints] == [1, 2, 3]
    for j, d in zip(joints, result.designs):
        assert j["mu_peak"] == pytest.approx(d.mu_peak)
        assert j["mu_target_met"] and j["mu_peak"] < 1.0
        assert j["postures"] == 4
        assert d.K.dt == pytest.approx(1e-3)
        lo, hi = j["tracking_error_mu"]
        assert lo < 0.0 < hi and hi - lo < 0.5
        bw = [b for b, _ in j["trade_off"]]
        assert min(bw) <= j["bandwidth_hz"] <= max(bw)
    assert result.numbers["run_times_s"]["total"] > 0


def test_identified_frf_matches_plant_frf_where_reliable(result, arm):
    """001 sec. II: G = (1/S - 1)/C from the closed-loop experiment agrees with the model's
    ``plant_frf`` (with the hold and the other joints under their PD) at the reliable
    frequencies from 6 to 100 Hz. Tolerance: the estimates of ``quick`` average 3 periods and
    are kept up to a 10 % random error (1 sigma), the encoder quantisation being the noise;
    so the median error must stay below 5 % and 95 % of the points below 25 %."""
    kp, kd = pd_gains(study.DEFAULTS["ident_bandwidth_hz"], study.DEFAULTS["ident_damping"])
    pd = pd_feedback(kp, kd, arm.sample_time)
    for j in (1, 2, 3):
        w = result.arrays[f"frf_omega_{j}"]
        band = (w >= 2 * np.pi * 6) & (w <= 2 * np.pi * 100)
        errors = []
        for posture, G, rel in zip(result.arrays["postures"], result.arrays[f"frf_{j}"],
                                   result.arrays[f"frf_reliable_{j}"]):
            ref = _experiment_reference(arm, posture, j - 1, w[band], pd)
            errors.append(np.abs(G[band] / ref - 1)[rel[band]])
        err = np.concatenate(errors)
        assert err.size > 100
        assert np.median(err) < 0.05, j
        assert np.percentile(err, 95) < 0.25, j


def test_weight_bounds_the_data(result):
    """001 eq. (7): |W_delta| >= max_k |(G_k - P0)/P0| wherever every G_k is reliable,
    recomputed here from the FRFs and P0 (not from ucover's residuals); the weight is stable
    and minimum-phase."""
    for j, d in zip((1, 2, 3), result.designs):
        G, P0 = result.arrays[f"frf_{j}"], result.arrays[f"P0_{j}"]
        rel = result.arrays[f"Delta_reliable_{j}"]
        assert rel.sum() > 50
        envelope = np.max(np.abs(G / P0 - 1), axis=0)
        np.testing.assert_allclose(envelope, result.arrays[f"Delta_{j}"], rtol=1e-9)
        assert np.all(result.arrays[f"W_delta_{j}"][rel] >= envelope[rel] * (1 - 1e-9))
        assert np.all(np.abs(ct.poles(d.W_delta)) < 1) and np.all(np.abs(ct.zeros(d.W_delta)) < 1)


def test_controllers_stabilise_every_sampled_posture(result, arm):
    """The three 1 kHz controllers together stabilise the arm linearised at every posture of
    the identification (and one off the grid) under computed torque along the reference with
    the two-sample delay: closed-loop matrix assembled here from the state-space data (not by
    the study's python-control feedback), all eigenvalues inside the unit circle."""
    T, d = arm.sample_time, arm.input_delay
    K = ct.append(*[ct.ss(x.K) for x in result.designs])
    postures = list(result.arrays["postures"]) + [np.array([0.3, 0.7, -1.1])]
    for posture in postures:
        Pd = ct.ss(fr.c2d(along_reference_plant(arm, posture), T, "zoh"))
        n, nk = Pd.nstates, K.nstates
        # delay line: w_(k+1) = [u_k, w_k[0]], plant input = w_k[1] (d = 2 samples)
        A = np.zeros((n + 3 * d + nk,) * 2)
        A[:n, :n] = Pd.A
        A[:n, n + 3 * (d - 1):n + 3 * d] = Pd.B
        A[n + 3:n + 3 * d, n:n + 3 * (d - 1)] = np.eye(3 * (d - 1))
        # controller u = C_K x_K + D_K e, e = -y = -C_P x_P, state x_K+ = A_K x_K + B_K e
        A[n:n + 3, :n] = -K.D @ Pd.C
        A[n:n + 3, n + 3 * d:] = K.C
        A[n + 3 * d:, :n] = -K.B @ Pd.C
        A[n + 3 * d:, n + 3 * d:] = K.A
        assert np.max(np.abs(np.linalg.eigvals(A))) < 1.0, posture
    assert result.numbers["mimo_stability"]["stable_mu"]


def test_mu_certificate_rechecked_on_an_independent_grid(result):
    """001 eq. (15): the mu upper bound of the closed loop H (with the 1 kHz controller) on a
    grid the synthesis did not use stays below the certificate (0.5 % slack: the certificate
    refines its peaks, a fresh grid may sit just beside them)."""
    rng = np.random.default_rng(3)
    for d in result.designs:
        CL = d.synthesis.CL
        w = np.sort(rng.uniform(0.2, 3100.0, 60))
        mu = fr.mussv(fr.freqresp(CL, w), d.synthesis.blocks, w)
        assert mu.peak_upper <= d.mu_peak * 1.005


def test_json_has_the_documented_keys(result):
    n = result.numbers
    assert set(n) == {"joints", "coupling", "mimo_stability", "torque_peak_mu",
                      "torque_peak_pd", "run_times_s"}
    for j in n["joints"]:
        assert JOINT_KEYS <= set(j), JOINT_KEYS - set(j)
        assert set(j["weight_orders"]) == {"W_delta", "W_S", "W_U"}
    assert {"decoupled", "worst_ratio", "worst_frequency_hz", "two_orders_up_to_hz",
            "threshold", "band_hz"} <= set(n["coupling"])
    assert {"identification", "coupling", "design", "verification", "tracking",
            "total"} == set(n["run_times_s"])
    json.dumps(result.to_json())                      # JSON-serialisable throughout


def test_bad_input():
    with pytest.raises(fr.InputError, match="unknown study parameter"):
        study.run(no_such_parameter=1)
    with pytest.raises(fr.InputError, match="excitation_fraction"):
        study.run(excitation_fraction=1.5)
    with pytest.raises(fr.InputError, match="posture_levels"):
        study.run(posture_levels=0)


def test_command_line_json():
    """``python -m flexrobust.studies.direct_drive_mu --json`` on a minimal setting (one
    posture, short records) prints the numbers as JSON."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [os.path.join(os.path.dirname(__file__), "..", "src"), os.environ.get("PYTHONPATH", "")]),
        OPENBLAS_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "flexrobust.studies.direct_drive_mu", "--json", "--quick",
           "true", "--posture-levels", "1", "--periods", "2", "--bandwidth-steps", "1",
           "--dk-iterations", "1", "--coupling-duration", "3", "--tracking-time", "1.2"]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300, check=True)
    data = json.loads(out.stdout)
    assert len(data["numbers"]["joints"]) == 3
    assert data["parameters"]["posture_levels"] == 1
