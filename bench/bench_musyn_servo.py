"""Benchmark of D,G-K iteration against complex-only D-K on a flexible servo with real
parametric uncertainty, validated by sampling the parameters (issue 3).

Plant: two masses coupled by a spring and a damper, force on the first (motor) mass, position
of the second (load) mass measured and controlled; uncertain motor mass ``m1 = 1 kg +- 10 %``,
payload mass ``m2 = 0.5 kg +- 30 %`` and joint stiffness ``k = 100 N/m +- 30 %`` (``fr.ureal``; each
enters the LFT once, so three 1x1 real blocks), damping ``c = 0.5 N s/m``: a rigid-body mode and a
resonance between 13 and 23 rad/s over the parameter box; grid: 200 log-spaced points on
0.1..316 rad/s plus 60 on the resonance band. Performance: ``W_S = (s/2 + 0.5)/(s +
5e-4)`` on the tracking error and ``W_U = 0.05 (s/10 + 1)/(s/1000 + 1)`` on the force; the
structure is the three real blocks plus the 1x2 performance block.

Both designs are judged by the same certificate: the mixed mu upper bound of their closed loop on
the true (real) structure. D-K treats the parameters as complex in the iteration (the classical
approach), D,G-K uses the G scalings. Validation of each certificate ``beta = mu_peak``: for
normalised parameters within ``min(1, 1/beta)`` of the nominal the closed loop must be stable with
``||F_l(P, K)||_inf < beta`` (main loop theorem); checked on all vertices and random samples of the
box with ``UncertainSystem.substitute_normalized`` and ``fr.hinfnorm``.

Run:  OPENBLAS_NUM_THREADS=1 PYTHONPATH=src python bench/bench_musyn_servo.py [--samples 200]
"""

from __future__ import annotations

import argparse
import itertools
import time
import warnings

import control as ct
import numpy as np

import flexrobust as fr
from flexrobust.errors import NumericalWarning
from flexrobust.uncertain import append, lft

OMEGA = np.unique(np.concatenate([np.logspace(-1, 2.5, 200), np.linspace(10, 28, 60)]))


def servo():
    """Uncertain generalised plant, inputs [r; F], outputs [W_S e; W_U F; e]."""
    s = ct.tf("s")
    m1 = fr.ureal("m1", 1.0, percent=10)
    m2 = fr.ureal("m2", 0.5, percent=30)
    k = fr.ureal("k", 100.0, percent=30)
    c = 0.5
    # x1 = (F - f) / (m1 s^2), x2 = f / (m2 s^2), f = (k + c s)(x1 - x2): each element once
    U = append(1 / (m1 * s ** 2), 1 / (m2 * s ** 2), k + c * s)
    H = np.array([[0, 0, 1, 0], [1, 0, 0, -1], [0, 0, 0, 1], [0, 1, -1, 0]], float)
    G = lft(ct.ss([], [], [], H), U, 3, 3)
    one = ct.ss([], [], [], [[1.0]])
    W_S = ct.ss(ct.tf([0.5, 0.5], [1, 5e-4]))
    W_U = ct.ss(0.05 * ct.tf([0.1, 1], [1e-3, 1]))
    Y = append(one, G, one) * np.array([[1, 0], [0, 1], [0, 1]], float)
    return append(W_S, W_U, one) * np.array([[1, -1, 0], [0, 0, 1], [1, -1, 0]], float) * Y


def validate(usys, res, samples, seed=0):
    """(checked, worst ||F_l||/beta, all stable) over vertices and random samples."""
    names = sorted(usys.elements)
    radius = min(1.0, 1.0 / res.mu_peak)
    rng = np.random.default_rng(seed)
    points = [np.array(v, float) for v in itertools.product((-1, 1), repeat=len(names))]
    points += list(rng.uniform(-1, 1, (samples, len(names))))
    worst, stable = 0.0, True
    for p in points:
        P = usys.substitute_normalized(**dict(zip(names, radius * p)))
        CL = fr.lower_lft(P, res.K)
        if fr.stability_margin(CL) <= 0:
            stable = False
            continue
        worst = max(worst, fr.hinfnorm(CL).gain / res.mu_peak)
    return len(points), worst, stable


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=200)
    args = ap.parse_args()
    usys = servo()
    rows = []
    for method in ("dk", "dgk"):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NumericalWarning)
            res = fr.musyn(usys, 1, 1, omega=OMEGA, method=method)
        t = time.perf_counter() - t0
        n, worst, stable = validate(usys, res, args.samples)
        rows.append((method, t, res.history[0].mu_peak, res.best_iteration.mu_peak, res.mu_peak,
                     res.K.nstates, len(res.history) - 1, n, worst, stable))
    print("\nFlexible servo, real m1, m2, k (3 real blocks + 1x2 performance block)")
    print(f"{'method':6s} {'time s':>7s} {'mu Hinf':>8s} {'mu iter':>8s} {'mu cert.':>8s} "
          f"{'order':>5s} {'iter':>4s} {'samples':>7s} {'1-max|F|/cert':>13s} {'stable':>6s}")
    for method, t, mu0, mui, cert, nk, nit, n, worst, stable in rows:
        print(f"{method:6s} {t:7.1f} {mu0:8.4f} {mui:8.4f} {cert:8.4f} {nk:5d} {nit:4d} {n:7d} "
              f"{1.0 - worst:13.2e} {str(stable):>6s}")
    print("(mu Hinf: the initial H-infinity design on the true structure for dgk, on the "
          "complexified one for dk; mu iter: on the iteration grid and the iteration's "
          "structure; mu cert.: mixed mu of the final closed loop on the true structure; "
          "1 - max|F|/cert > 0 and stable: no sample violates the certificate)")
    dk, dgk = rows[0][4], rows[1][4]
    print(f"D,G-K certified mu {dgk:.4f} vs complex-only D-K {dk:.4f}: "
          f"{'lower' if dgk < dk else 'NOT lower'} by {100 * (1 - dgk / dk):.1f} %")


if __name__ == "__main__":
    main()
