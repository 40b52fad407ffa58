"""Study of 001: robust performance of a direct-drive robot by feedback linearisation,
closed-loop identification over 16 postures and mu-synthesis per joint.

Reproduces 001 secs. II-V on the nonlinear model :class:`flexrobust.models.DirectDriveArm`
(001's DH table, base mounting resonance near 28 Hz, posture-dependent structural resonances)
in the 1 kHz sampled-data loop with the two-sample input delay, ~1e-5 rad encoder quantisation
and the 60 / 30 / 15 N m torque limits:

1. computed torque along the reference (001 eq. (2)) and the closed-loop identification of
   001 sec. II, eq. (8), for every joint at the 16 postures of joints 2 and 3 (multiples of
   pi/2): PD of bandwidth ``ident_bandwidth_hz``, a shaped multisine on the joint being
   identified, that joint moving slowly at constant speed; ``S`` from the excitation, then
   ``G = (1/S - 1)/C`` with the unreliable band masked
   (:mod:`~flexrobust.studies._direct_drive_ident`);
2. the cross-term check of 001 sec. IV (:func:`flexrobust.ident.coupling_check`, two orders
   of magnitude in the range of rigid dynamics ``coupling_band_hz``) on 3 x 3 FRFs measured
   with random excitation of all joints at ``coupling_levels`` x ``coupling_levels`` postures;
3. nominal FRF (9b), parametric ``P0`` (double integrator, delay, low-frequency part), the
   uncertainty of eq. (10) and ``W_delta`` by :func:`flexrobust.ucover`;
4. weights ``W_S`` (integral action, bandwidth, lift at 28 Hz for joint 1) and ``W_U``
   (roll-off), the interconnection of eq. (14), D-K iteration (5 iterations, D-scales of order
   2 as in 001) and the largest bandwidth with a certified mu peak below ``mu_target``; the
   controller discretised at 1 kHz (:mod:`~flexrobust.studies._direct_drive_design`);
5. verification: ``|T|``, ``|S|``, ``|U|`` against their bounds on all measured FRFs with the
   discrete controller, and the three loops together on the arm linearised at every posture
   (:mod:`~flexrobust.studies._direct_drive_verify`);
6. the tracking task (all joints pi rad in 1 s, quintic) with the mu controllers and with the
   best PD tuned on the same data, nonlinear simulation; error ranges against 001's numbers
   and the spectrum ratio ``|E/Q_r|`` against ``1/|W_S|``
   (:mod:`~flexrobust.studies._direct_drive_tracking`).

Choices where 001 is silent are stated where they are made (the helper modules) and listed in
:data:`DEFAULTS`. ``quick=True`` replaces the expensive settings by those of :data:`QUICK`
(4 postures, short records, fewer iterations) for tests; explicit overrides win.

Command line: ``python -m flexrobust.studies.direct_drive_mu [--json] [--out DIR]
[--<override> VALUE ...]`` (e.g. ``--quick true``, ``--posture-levels 2``).
"""

from __future__ import annotations

import json
import sys
import time
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, LowCoherenceWarning
from ..ident.coupling_check import coupling_check
from ..lti.freqresp import frd_to_array, freqresp
from ..models.direct_drive import DirectDriveArm
from ..report.files import jsonable
from ..sim.trajectories import quintic
from ._cli import run_study_command
from ._direct_drive_design import design_joint
from ._direct_drive_figures import study_figures
from ._direct_drive_ident import (coupling_experiment, identification_postures, identify_joint,
                                  pd_feedback, pd_gains)
from ._direct_drive_tracking import pd_controller, spectrum_ratio, track, tune_pd
from ._direct_drive_verify import experiment_model, mimo_stability, verify_joint

__all__ = ["DEFAULTS", "QUICK", "PUBLISHED", "StudyResult", "run", "main"]


#: Overridable parameters of :func:`run` (SI units; Hz where the name says so). Per-joint
#: entries are lists of three values (or one value for all joints).
DEFAULTS: dict = {
    # 1. identification (001 sec. II)
    "posture_levels": 4,                 # joints 2, 3 over 4 multiples of pi/2: 16 postures
    "ident_bandwidth_hz": 3.0,           # PD of eq. (8): natural frequency (001: ~4 Hz)
    "ident_damping": 0.8,
    "ident_speed": 0.05,                 # rad/s of the moving joint
    "period": 1.0,                       # s, multisine period (1 Hz resolution)
    "periods": 8,                        # averaged periods (one more is the transient)
    "excitation_band_hz": [[0.5, 300.0], [0.5, 300.0], [0.5, 450.0]],   # joint 3: its
                                         # elbow-rotor resonance near 450 Hz is measured
    "excitation_knee_hz": 150.0,         # per-line amplitude ~ (f/knee)^slope ...
    "excitation_slope": 1.5,
    "excitation_floor": 0.25,            # ... clipped to [floor, 1]
    "excitation_fraction": 0.75,         # of the torque left after gravity
    "max_std_error": 0.1,                # relative random error of G above which unreliable
    "seed": 0,
    # 2. cross terms (001 sec. IV)
    "coupling_levels": 2,                # postures of the 3 x 3 measurement: 2 x 2
    "coupling_duration": 20.0,           # s of random excitation per posture
    "coupling_band_hz": [0.0, 20.0],     # "range of rigid dynamics" (001: below 20 Hz)
    "coupling_threshold": 1e-2,          # two orders of magnitude
    # 3. nominal model and uncertainty (eqs. (7), (9), (10))
    "nominal_method": "mean",            # (9b); "minimax" for (9a)
    "nominal_orders": [[2, 2], [0, 0], [0, 0]],   # poles, zeros of R(s) in R/s^2 e^-s tau
    "nominal_band_hz": [36.0, 25.0, 25.0],
    "delay_max": 0.01,                   # s, bound of the delay fit
    "pade_order": 2,
    "integrator_shift": 1.0,             # rad/s: 1/s -> 1/(s + eps) for the synthesis
    "weight_max_order": 8,
    "weight_tol_db": 3.0,
    "weight_low_factor": 2.0,            # |W_delta| below the reliable band <= 2 x envelope
    "weight_root_factor": 10.0,          # poles/zeros of W_delta below 10 x top data frequency
    # 4. performance weights and synthesis (eqs. (11)-(16))
    "ws_peak": 2.0,                      # M_s: |S| <= 2 at high frequency
    "ws_resonance_hz": [28.0, None, None],
    "ws_resonance_gain": 1.5,
    "ws_resonance_damping": 0.05,
    "wu_max": 1e6,                       # rad/s^2 per rad: |U| bound below the corner
    "wu_corner_hz": 200.0,               # roll-off of U from here ...
    "wu_ratio": 3.0,                     # ... up to wu_ratio times the corner
    "bandwidth_range_hz": [1.5, 25.0],
    "bandwidth_steps": 5,
    "mu_target": 1.0,
    "dk_iterations": 5,                  # 001: five D-K iterations
    "dscale_order": 2,                   # 001: 2nd-order D-scales (None: automatic)
    "design_grid": [0.1, 3000.0, 150],   # rad/s: low, high, points of the D-K grid
    # 6. tracking (001 sec. V)
    "tracking_start": [0.0, 0.0, 0.0],
    "tracking_distance": float(np.pi),   # rad, every joint
    "tracking_duration": 1.0,            # s
    "tracking_time": 2.0,                # s simulated
    "feedforward": False,                # add qdd_r to u (001 eq. (8) has none)
    "pd_frequency_grid_hz": [2.0, 30.0, 20],
    "pd_damping_grid": [0.5, 0.7, 1.0, 1.4],
    "pd_filter_grid": [None, 6.0, 3.0],  # roll-off w_f / w_n of the PD (None: none)
    "spectrum_floor": 1e-3,
    "quick": False,
}

#: The reduced settings of ``quick=True`` (tests): 4 postures, short records, 2 iterations.
QUICK: dict = {
    "posture_levels": 2, "periods": 3, "coupling_levels": 1, "coupling_duration": 6.0,
    "bandwidth_steps": 2, "dk_iterations": 2, "pd_frequency_grid_hz": [2.0, 30.0, 8],
    "pd_damping_grid": [0.7, 1.0], "tracking_time": 1.5,
}

#: 001 sec. V: tracking error ranges (rad) per joint, mu controllers and best-tuned PD.
PUBLISHED: dict = {
    "mu": [[-1e-3, 1e-3], [-1e-3, 1e-3], [-2e-3, 2e-3]],
    "pd": [[-2.5e-3, 2.7e-3], [-1.7e-3, 2.8e-3], [-4.1e-3, 7e-3]],
}

_PER_JOINT = ("nominal_orders", "nominal_band_hz", "ws_resonance_hz", "excitation_band_hz")


@dataclass(frozen=True)
class StudyResult:
    """Outcome of :func:`run`.

    Attributes
    ----------
    numbers : dict
        Headline numbers (JSON-serialisable): ``joints`` (one dict per joint: ``mu_peak``,
        ``mu_target_met``, ``bandwidth_hz``, ``trade_off``, ``weight_orders``,
        ``controller_order``, ``nominal``, ``worst_WS_S``, ``worst_Wdelta_T``, ``worst_WU_U``,
        ``worst_robust_performance``, ``worst_Wdelta_T0``, ``postures_T_within_bound``,
        ``postures_robust_performance``, ``identification``, ``pd``, ``tracking_error_mu``,
        ``tracking_error_pd``, ``tracking_error_001_mu``, ``tracking_error_001_pd``,
        ``spectrum_ratio``), ``coupling``, ``mimo_stability``, ``torque_peak_mu``,
        ``torque_peak_pd``, ``run_times_s``.
    arrays : dict of str to ndarray
        Tracking records (``t``, ``reference``, ``error_mu``, ``error_pd``, ``torque_mu``,
        ``torque_pd``), the postures (``postures``, K x 3) and per joint ``j`` (1-based): the
        measured FRFs (``frf_omega_j`` (nw,), ``frf_j`` (K, nw) complex, ``frf_reliable_j``),
        the design model ``P0_j`` (nw,), ``|W_delta|`` (``W_delta_j``), the envelope
        ``|Delta|`` of 001 eq. (10) (``Delta_j``) with the frequencies where every FRF is
        reliable (``Delta_reliable_j``), and the mu bound (``mu_omega_j``, ``mu_upper_j``).
    figures : dict of str to matplotlib.figure.Figure
        The figures (empty with ``figures=False``).
    parameters : dict
        The parameters the study ran with.
    designs : tuple of JointDesign
        Per joint: nominal, fit, weights, the mu-synthesis and the 1 kHz controller
        (:class:`~flexrobust.studies._direct_drive_design.JointDesign`).
    pd : tuple of StateSpace
        The tuned PD controllers (1 kHz) of the comparison.
    """

    numbers: dict
    arrays: dict
    figures: dict
    parameters: dict
    designs: tuple = ()
    pd: tuple = ()

    def to_json(self) -> dict:
        """Numbers and parameters as JSON-serialisable data."""
        return jsonable({"numbers": self.numbers, "parameters": self.parameters})


# -- parameters --------------------------------------------------------------------------------

def _parameters(overrides: dict) -> dict:
    unknown = sorted(set(overrides) - set(DEFAULTS) - {"figures"})
    if unknown:
        raise InputError(f"unknown study parameter(s) {unknown}; known: {sorted(DEFAULTS)}")
    given = {k: v for k, v in overrides.items() if k != "figures"}
    p = {**DEFAULTS, **(QUICK if given.get("quick") else {}), **given}
    for name in _PER_JOINT:                  # the command line makes one value a 1-list
        if isinstance(p[name], list) and len(p[name]) == 1:
            p[name] = p[name][0]
    for name in ("posture_levels", "periods", "coupling_levels"):
        if int(p[name]) < 1:
            raise InputError(f"{name} must be a positive integer; got {p[name]!r}")
    if not 0.0 < float(p["excitation_fraction"]) < 1.0:
        raise InputError(f"excitation_fraction must lie in (0, 1); got "
                         f"{p['excitation_fraction']!r}")
    return p


# -- steps -------------------------------------------------------------------------------------

def _identification(arm, p):
    """Step 1: the 16 (``posture_levels^2``) closed-loop experiments per joint."""
    postures = identification_postures(p["posture_levels"])
    runs = []
    for j in range(3):
        runs.append([identify_joint(arm, j, posture, p, seed=(int(p["seed"]), j, k))
                     for k, posture in enumerate(postures)])
    return runs


def _coupling(arm, p):
    """Step 2: the 3 x 3 FRFs and :func:`coupling_check` in the rigid range."""
    lo, hi = (2 * np.pi * float(f) for f in p["coupling_band_hz"])
    out = []
    for k, posture in enumerate(identification_postures(p["coupling_levels"])):
        est = coupling_experiment(arm, posture, p, seed=(int(p["seed"]), 3, k)).estimate
        w = est.omega
        chk = coupling_check(est, threshold=float(p["coupling_threshold"]),
                             mask=(w >= lo) & (w <= hi))
        out.append((posture, est, chk))
    return out


def _coupling_numbers(coupling, p) -> dict:
    checks = [c for _, _, c in coupling]
    k = int(np.argmax([c.worst for c in checks]))
    worst = checks[k]
    w = coupling[k][1].omega
    thr = float(p["coupling_threshold"])
    # the highest tested frequency below which every posture keeps two orders of magnitude
    ratio = np.max([np.where(c.reliable, c.ratio.max(axis=1), 0.0) for c in checks], axis=0)
    tested = np.any([c.reliable for c in checks], axis=0)
    bad = np.flatnonzero(tested & (ratio > thr))
    below = w[tested & (w < w[bad[0]])] if bad.size else w[tested]
    return {"decoupled": all(c.decoupled for c in checks), "threshold": thr,
            "band_hz": p["coupling_band_hz"], "worst_ratio": worst.worst,
            "worst_frequency_hz": worst.worst_frequency / (2 * np.pi),
            "worst_joint": worst.worst_joint + 1,
            "worst_posture": coupling[k][0].tolist(),
            "two_orders_up_to_hz": float(below.max() / (2 * np.pi)) if below.size else 0.0,
            "ratio_by_frequency": {f"{f:.0f}": float(r) for f, r in
                                   zip(w[tested] / (2 * np.pi), ratio[tested])},
            "postures": [c[0].tolist() for c in coupling]}


def _identification_numbers(arm, runs, joint, p) -> dict:
    """Reliability and accuracy of the identified FRFs of one joint (accuracy against the
    model's sampled FRF with the other joints under the identification PD)."""
    kp, kd = pd_gains(p["ident_bandwidth_hz"], p["ident_damping"])
    pd = pd_feedback(kp, kd, arm.sample_time)
    errors = []
    for r in runs:
        G = r.estimate.response[:, 0, 0]
        ref = experiment_model(arm, r.posture, joint, pd, r.estimate.omega)
        errors.append(np.abs(G / ref - 1)[r.estimate.reliable])
    err = np.concatenate(errors)
    rel = np.array([r.estimate.reliable for r in runs])
    w = runs[0].estimate.omega
    return {"reliable_fraction": float(rel.mean()),
            "reliable_in_all": int(np.all(rel, axis=0).sum()),
            "frequencies": int(w.size),
            "closed_loop_bandwidth_hz": float(np.mean([r.estimate.bandwidth for r in runs])
                                              / (2 * np.pi)),
            "error_vs_model_median": float(np.median(err)),
            "error_vs_model_p95": float(np.percentile(err, 95)),
            "saturated_samples": int(sum(r.saturated_samples for r in runs)),
            "speed": float(runs[0].speed)}


def _frequencies_hz(z_roots, dt) -> list:
    """Natural frequencies (Hz) of z-plane roots (upper half plane and real ones)."""
    s = np.log(np.asarray(z_roots, dtype=complex)) / dt
    return sorted(float(abs(r) / (2 * np.pi)) for r in s if r.imag >= 0)


def _design_numbers(d, check) -> dict:
    fit = d.fit
    return {
        "joint": d.joint + 1, "mu_peak": d.mu_peak, "mu_target_met": d.target_met,
        "bandwidth_hz": d.bandwidth_hz, "trade_off": [list(t) for t in d.trade_off],
        "weight_orders": {"W_delta": d.W_delta.nstates, "W_S": d.W_S.nstates,
                          "W_U": d.W_U.nstates},
        "W_delta_mean_gap_db": d.weight_fit.mean_gap_db,
        "controller_order": d.K.nstates,
        "dk_iterations": len(d.synthesis.history) - 1,
        "dscale_orders": list(d.synthesis.best_iteration.orders),
        "musyn_stop_reason": d.synthesis.stop_reason,
        "nominal": {"delay_samples": int(round(fit.delay / d.P0.dt)),
                    "delay_estimate_ms": 1e3 * d.delay_estimate,
                    "dc_gain_of_R": float(np.real(fit.response(np.array([1e-9]))[0])),
                    "poles_hz": _frequencies_hz(fit.poles, d.P0.dt),
                    "zeros_hz": _frequencies_hz(fit.zeros, d.P0.dt),
                    "fit_rms_error": fit.rms_error},
        "worst_WS_S": float(check.worst_WS_S.max()),
        "worst_Wdelta_T": float(check.worst_Wdelta_T.max()),
        "worst_Wdelta_T0": check.worst_Wdelta_T0,
        "worst_WU_U": float(check.worst_WU_U.max()),
        "worst_robust_performance": float(check.worst_robust_performance.max()),
        "postures_T_within_bound": int(check.T_within_bound.sum()),
        "postures_robust_performance": int(check.robust_performance.sum()),
        "postures": int(check.worst_WS_S.size),
    }


def _tracking(arm, designs, estimates, p):
    """Step 6: the best PD, the two nonlinear runs and the spectrum ratios."""
    start = np.asarray(p["tracking_start"], dtype=float)
    traj = quintic(start, start + float(p["tracking_distance"]), float(p["tracking_duration"]))
    dt = arm.sample_time
    pds = [tune_pd(d, e, traj, p, dt) for d, e in zip(designs, estimates)]
    pd_ctrls = [pd_controller(t.kp, t.kd, t.filter_hz, dt) for t in pds]
    mu_run = track(arm, [d.K for d in designs], traj, p["tracking_time"],
                   p["feedforward"])
    pd_run = track(arm, pd_ctrls, traj, p["tracking_time"], p["feedforward"])
    ratios = [spectrum_ratio(mu_run, j, float(p["spectrum_floor"])) for j in range(3)]
    return pds, pd_ctrls, mu_run, pd_run, ratios


def _spectrum_numbers(design, ratio) -> dict:
    w, r = ratio
    excess = r * np.abs(freqresp(design.W_S, w)[:, 0, 0])
    return {"fraction_below_bound": float(np.mean(excess < 1.0)),
            "worst_ratio_times_WS": float(np.max(excess)),
            "worst_frequency_hz": float(w[np.argmax(excess)] / (2 * np.pi)),
            "band_hz": [float(w.min() / (2 * np.pi)), float(w.max() / (2 * np.pi))]}


# -- run / CLI ---------------------------------------------------------------------------------

def run(**overrides) -> StudyResult:
    """Run the study (module docstring) with :data:`DEFAULTS` updated by ``overrides``
    (``figures=False`` skips the figures).

    Examples
    --------
    >>> res = run(quick=True, figures=False)                         # doctest: +SKIP
    >>> [j["mu_peak"] < 1 for j in res.numbers["joints"]]            # doctest: +SKIP
    [True, True, True]
    """
    p = _parameters(overrides)
    arm = DirectDriveArm()
    times, t0 = {}, time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LowCoherenceWarning)    # recorded in the masks
        runs = _identification(arm, p)
        times["identification"] = time.perf_counter() - t0
        coupling = _coupling(arm, p)
    times["coupling"] = time.perf_counter() - t0 - sum(times.values())
    estimates = [[r.estimate for r in jr] for jr in runs]
    designs = [design_joint(e, j, p, arm.sample_time) for j, e in enumerate(estimates)]
    times["design"] = time.perf_counter() - t0 - sum(times.values())
    checks = [verify_joint(d, e) for d, e in zip(designs, estimates)]
    postures = identification_postures(p["posture_levels"])
    radii_mu = mimo_stability(arm, [d.K for d in designs], postures)
    times["verification"] = time.perf_counter() - t0 - sum(times.values())
    pds, pd_ctrls, mu_run, pd_run, ratios = _tracking(arm, designs, estimates, p)
    radii_pd = mimo_stability(arm, pd_ctrls, postures)
    times["tracking"] = time.perf_counter() - t0 - sum(times.values())
    joints = []
    for j, (d, c) in enumerate(zip(designs, checks)):
        n = _design_numbers(d, c)
        n["identification"] = _identification_numbers(arm, runs[j], j, p)
        n["pd"] = pds[j]._asdict()
        n["tracking_error_mu"] = mu_run.error_range[j]
        n["tracking_error_pd"] = pd_run.error_range[j]
        n["tracking_error_001_mu"] = PUBLISHED["mu"][j]
        n["tracking_error_001_pd"] = PUBLISHED["pd"][j]
        n["spectrum_ratio"] = _spectrum_numbers(d, ratios[j])
        joints.append(n)
    figures = study_figures(designs, estimates, checks, mu_run, pd_run, ratios) \
        if overrides.get("figures", True) else {}
    times["total"] = time.perf_counter() - t0
    numbers = {"joints": joints, "coupling": _coupling_numbers(coupling, p),
               "mimo_stability": {"postures": [q.tolist() for q in postures],
                                  "spectral_radius_mu": radii_mu,
                                  "stable_mu": bool(np.all(radii_mu < 1.0)),
                                  "spectral_radius_pd": radii_pd,
                                  "stable_pd": bool(np.all(radii_pd < 1.0))},
               "torque_peak_mu": np.max(np.abs(mu_run.torque), axis=0),
               "torque_peak_pd": np.max(np.abs(pd_run.torque), axis=0),
               "run_times_s": times}
    arrays = {"t": mu_run.t, "reference": mu_run.reference, "error_mu": mu_run.error,
              "error_pd": pd_run.error, "torque_mu": mu_run.torque, "torque_pd": pd_run.torque,
              "postures": np.array(postures)}
    for d, e in zip(designs, estimates):
        arrays.update(_design_arrays(d, e))
    return StudyResult(numbers=jsonable(numbers), arrays=arrays, figures=figures,
                       parameters=jsonable(p), designs=tuple(designs), pd=tuple(pd_ctrls))


def _design_arrays(d, estimates) -> dict:
    j, w = d.joint + 1, d.omega
    return {f"frf_omega_{j}": w,
            f"frf_{j}": np.array([e.response[:, 0, 0] for e in estimates]),
            f"frf_reliable_{j}": np.array([e.reliable for e in estimates]),
            f"P0_{j}": freqresp(d.P0, w)[:, 0, 0],
            f"W_delta_{j}": np.abs(freqresp(d.W_delta, w)[:, 0, 0]),
            f"Delta_{j}": np.abs(frd_to_array(d.cover.residual)[:, 0, 0]),
            f"Delta_reliable_{j}": np.asarray(d.cover.reliable),
            f"mu_omega_{j}": np.asarray(d.synthesis.mu.omega),
            f"mu_upper_{j}": np.asarray(d.synthesis.mu.upper)}


def _table(result: StudyResult) -> str:
    rows = ["joint  mu peak  bw (Hz)  W_d ord  K ord  |WsS|  |WdT|   e_mu (mrad)      "
            "e_PD (mrad)      001 PD (mrad)"]
    for n in result.numbers["joints"]:
        em, ep, e1 = (np.array(n[k]) * 1e3 for k in ("tracking_error_mu", "tracking_error_pd",
                                                   "tracking_error_001_pd"))
        rows.append(f"{n['joint']:5d}  {n['mu_peak']:7.3f}  {n['bandwidth_hz']:7.2f}  "
                    f"{n['weight_orders']['W_delta']:7d}  {n['controller_order']:5d}  "
                    f"{n['worst_WS_S']:5.2f}  {n['worst_Wdelta_T']:5.2f}  "
                    f"[{em[0]:+.2f}, {em[1]:+.2f}]  [{ep[0]:+.2f}, {ep[1]:+.2f}]  "
                    f"[{e1[0]:+.1f}, {e1[1]:+.1f}]")
    return "\n".join(rows)


def _summary(result: StudyResult) -> str:
    extra = jsonable({k: result.numbers[k] for k in ("coupling", "mimo_stability", "run_times_s")})
    return _table(result) + "\n" + json.dumps(extra, indent=1)


def main(argv=None) -> int:
    """Command line entry point (module docstring)."""
    return run_study_command(argv, prog="python -m flexrobust.studies.direct_drive_mu",
                             description=__doc__.splitlines()[0], defaults=DEFAULTS, run=run,
                             summary=_summary, prefix="direct_drive_mu_", dpi=110)


if __name__ == "__main__":
    sys.exit(main())
