"""Benchmark of ``fr.musyn`` (D-K iteration) against dkpy 0.1.9 on the distillation column
robust-performance problem, and of the two D-scale fitting methods.

Problem (issue 3; Skogestad & Postlethwaite, Multivariable Feedback Control, Example 8.13 /
Table 8.2): LV plant ``G = 1/(75 s + 1) [[87.8, -86.4], [108.2, -109.6]]``, diagonal input
multiplicative uncertainty ``W_I = (s + 0.2)/(0.5 s + 1)`` (two 1x1 complex blocks), performance
weight ``W_P = 0.5 (10 s + 1)/(10 s + 1e-5)`` on S (the epsilon of dkpy's example), the
performance block 2x2; grid ``logspace(-3, 3, 61)`` (dkpy's example). dkpy builds the same
plant (``dkpy.example_skogestad2006_p325``); its runs: fixed fit order 4 with 3 iterations
(the issue's reference, 1.036 in 12.4 s there) and automatic order (max order 4, 3 iterations,
``max_mu_fit_error=1e-2``, as in its example ``3_example_dk_iter_auto_order.py``; SLICOT
H-infinity synthesis and cvxpy's default solver, MOSEK being unavailable). Every controller is
also re-checked here by ``fr.mussv`` on a dense 2000-point grid (dkpy's own mu is on its 61
points). Times are single runs in this process, side by side.

The second table times one iteration's D-scale fits at orders 0..5: the exact log-Chebyshev
SDP :func:`flexrobust.lti.magfit.fit_magnitude` (``bound="approx"``) against this package's
least-squares fit on the analytic completion (:mod:`flexrobust.robust.analytic_completion_fit`),
with the largest dB error of each.

Our run is timed twice: with the default stopping rules (iterating while mu improves) and with
``target=1.014``, dkpy's best published mu for the problem (the issue's bar: reach it, and
10x faster than dkpy).

Run:  OPENBLAS_NUM_THREADS=1 PYTHONPATH=src:/tmp/mu_dkpy python bench/bench_musyn.py [--no-dkpy]
"""

from __future__ import annotations

import argparse
import time
import warnings

import control as ct
import numpy as np

import flexrobust as fr
from flexrobust.errors import NumericalWarning

OMEGA = np.logspace(-3, 3, 61)
DENSE = np.logspace(-4, 4, 2000)


def distillation():
    G = ct.append(ct.ss(ct.tf([1], [75, 1])), ct.ss(ct.tf([1], [75, 1]))) * \
        np.array([[87.8, -86.4], [108.2, -109.6]])
    return fr.robust_performance_plant(G, ct.tf([1, 0.2], [0.5, 1]),
                                       0.5 * ct.tf([10, 1], [10, 1e-5]),
                                       kind="input_multiplicative", structure="diagonal")


def dense_mu(P, K, blocks):
    """Independent re-check: mu upper bound of F_l(P, K) on 2000 points (inf if unstable)."""
    CL = fr.lower_lft(P, K)
    if fr.stability_margin(CL) <= 0:
        return np.inf
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        return fr.mussv(CL, blocks, DENSE, lower=False).peak_upper


def run_ours(gp, target=0.0):
    t0 = time.perf_counter()
    res = fr.musyn(gp.P, gp.nmeas, gp.ncon, gp.blocks, omega=OMEGA, target=target)
    return time.perf_counter() - t0, res


DKPY_BEST = 1.014   # dkpy's best published mu for this problem (issue 3)


def run_dkpy(kind):
    import dkpy

    eg = dkpy.example_skogestad2006_p325()
    common = dict(controller_synthesis=dkpy.HinfSynSlicot(),
                  structured_singular_value=dkpy.SsvLmiBisection(),
                  d_scale_fit=dkpy.DScaleFitSlicot())
    if kind == "fixed":
        it = dkpy.DkIterFixedOrder(**common, n_iterations=3, fit_order=4)
    else:
        it = dkpy.DkIterAutoOrder(**common, max_mu=1, max_mu_fit_error=1e-2, max_iterations=3,
                                  max_fit_order=4)
    blocks = [dkpy.ComplexFullBlock(1, 1), dkpy.ComplexFullBlock(1, 1),
              dkpy.ComplexFullBlock(2, 2)]
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        K, N, mu, _, _ = it.synthesize(eg["P"], eg["n_y"], eg["n_u"], OMEGA, blocks)
    return time.perf_counter() - t0, K, mu, eg["P"]


def fit_table(gp):
    """Both D-scale fits of the first D-step's scalings (block 1), orders 0..5."""
    from flexrobust.lti.magfit import fit_magnitude
    from flexrobust.robust.analytic_completion_fit import fit_minimum_phase

    K, CL, _, _ = fr.hinfsyn(gp.P, gp.nmeas, gp.ncon)
    mu = fr.mussv(CL, gp.blocks, OMEGA, lower=False)
    d = np.asarray(mu.scalings.d[0])
    rows = []
    for n in range(6):
        t0 = time.perf_counter()
        sdp = fit_magnitude(OMEGA, d, n, bound="approx")
        t_sdp = time.perf_counter() - t0
        t0 = time.perf_counter()
        ls = fit_minimum_phase(OMEGA, d, n, np.ones(OMEGA.size))
        t_ls = time.perf_counter() - t0
        e_ls = np.max(np.abs(20 * np.log10(np.abs(ls.response(OMEGA)) / d)))
        rows.append((n, t_sdp * 1e3, sdp.error, t_ls * 1e3, e_ls))
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-dkpy", action="store_true", help="skip dkpy (it takes ~15-40 s)")
    args = ap.parse_args()
    gp = distillation()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        t_ours, res = run_ours(gp)
        t_target, res_target = run_ours(gp, target=DKPY_BEST)
    rows = [("flexrobust musyn (auto order)", t_ours, res.best_iteration.mu_peak, res.mu_peak,
             dense_mu(gp.P, res.K, gp.blocks), res.K.nstates, len(res.history) - 1),
            (f"flexrobust musyn (target {DKPY_BEST})", t_target,
             res_target.best_iteration.mu_peak, res_target.mu_peak,
             dense_mu(gp.P, res_target.K, gp.blocks), res_target.K.nstates,
             len(res_target.history) - 1)]
    if not args.no_dkpy:
        try:
            for kind in ("fixed", "auto"):
                t, K, mu, P = run_dkpy(kind)
                rows.append((f"dkpy 0.1.9 ({'order 4' if kind == 'fixed' else 'auto order'}, "
                             "3 it.)", t, mu, np.nan, dense_mu(P, K, gp.blocks), K.nstates, 3))
        except ImportError:
            print("dkpy is not importable (PYTHONPATH=src:/tmp/mu_dkpy): no dkpy rows")
    print("\nDistillation column, robust performance (61 points, 1e-3..1e3 rad/s)")
    print(f"{'method':36s} {'time s':>7s} {'mu grid':>8s} {'mu cert.':>8s} {'mu dense':>8s} "
          f"{'order K':>7s} {'iter':>4s} {'/ full':>7s} {'/ target':>8s}")
    for name, t, mu, cert, dense, nk, nit in rows:
        print(f"{name:36s} {t:7.2f} {mu:8.4f} {cert:8.4f} {dense:8.4f} {nk:7d} {nit:4d} "
              f"{t / t_ours:7.1f} {t / t_target:8.1f}")
    print("(mu grid: on the 61-point iteration grid; mu cert.: flexrobust's certificate; "
          "mu dense: fr.mussv on 2000 points for every controller; / full, / target: time "
          "over our default run and over our run stopped at dkpy's best published mu)")
    print("\nD-scale fit of one block (first D-step), orders 0..5")
    print(f"{'order':>5s} {'magfit SDP ms':>13s} {'max dB':>7s} {'LS completion ms':>16s} "
          f"{'max dB':>7s}")
    for n, t1, e1, t2, e2 in fit_table(gp):
        print(f"{n:5d} {t1:13.1f} {e1:7.3f} {t2:16.2f} {e2:7.3f}")
    print("\nWall time of each musyn iteration of the run above (s):",
          " ".join(f"{it.seconds:.3f}" for it in res.history))


if __name__ == "__main__":
    main()
