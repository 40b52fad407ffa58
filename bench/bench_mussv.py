"""Benchmark of ``fr.mussv`` against SLICOT AB13MD (slycot), dkpy's ``SsvLmiBisection``
(cvxpy + Clarabel) and the floor, a bare batched ``numpy.linalg.svd`` of the same matrices.

Problems (issue 2, "Numbers to reach"): 12x12 complex matrices with three 4x4 full blocks on 200
frequencies, taken (a) from a random stable 12x12 state-space system on a log grid and (b) as
i.i.d. random matrices; and the mixed case with four 1x1 real scalars added (16x16). All
timings are the best of ``--repeats`` runs (the floor, which is cheap, of at least 20, so that
the ratios to it are not flattered by a slow floor on a loaded machine); the system cases pass
``omega``, so ``mussv`` warm starts along the grid; the i.i.d. cases start every point cold.
They are measured side by side in this process; dkpy runs on ``--dkpy-points`` frequencies
only (it is ~0.4 s per point) and its time is scaled to 200.

Run:  PYTHONPATH=src python bench/bench_mussv.py [--repeats 3] [--dkpy-points 8]
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

import numpy as np

import flexrobust as fr

NW = 200


def best_time(fn, repeats):
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def stable_system_response(n_io, n_states, seed):
    """Frequency response (NW, n_io, n_io) of a random stable real system with some lightly
    damped modes, on 200 log-spaced frequencies."""
    rng = np.random.default_rng(seed)
    wn = np.logspace(-0.5, 1.5, n_states // 2)
    zeta = rng.uniform(0.01, 0.3, wn.size)
    A = np.zeros((n_states, n_states))
    for i, (w, z) in enumerate(zip(wn, zeta)):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[0, 1], [-w * w, -2 * z * w]]
    T = rng.standard_normal((n_states, n_states))
    A = T @ A @ np.linalg.inv(T)
    B = rng.standard_normal((n_states, n_io))
    C = rng.standard_normal((n_io, n_states))
    D = 0.5 * rng.standard_normal((n_io, n_io))
    import control as ct
    omega = np.logspace(-1, 2, NW)
    return fr.freqresp(ct.ss(A, B, C, D), omega), omega


def iid_matrices(n, seed):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((NW, n, n)) + 1j * rng.standard_normal((NW, n, n))


def ab13md_all(M, nblock, itype):
    from slycot import ab13md
    nb, it = np.array(nblock), np.array(itype)
    return np.array([ab13md(Mk, nb, it)[0] for Mk in M])


def dkpy_points(M, idx):
    try:
        import dkpy
    except ImportError:
        return None, None
    est = dkpy.SsvLmiBisection(n_jobs=-1)
    os.environ["PYTHONWARNINGS"] = "ignore"          # joblib workers: dkpy's bisection chatter
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        mu, _, _, _ = est.compute_ssv(np.moveaxis(M[idx], 0, -1), [[4, 4]] * 3)
    return time.perf_counter() - t0, np.asarray(mu, float)


def run_case(name, M, blk, nblock, itype, repeats, dk_n, rows, omega=None):
    svd_t, _ = best_time(lambda: np.linalg.svd(M), max(repeats, 20))
    full_t, res = best_time(lambda: fr.mussv(M, blk, omega), repeats)
    up_t, _ = best_time(lambda: fr.mussv(M, blk, omega, lower=False), repeats)
    ab_t, ref = best_time(lambda: ab13md_all(M, nblock, itype), max(1, repeats - 1))
    rel = res.upper / ref - 1
    gap = res.gap
    rows.append((name, "batched numpy.linalg.svd (floor)", svd_t, ""))
    rows.append((name, "mussv upper + lower (whole grid)", full_t,
                 f"{full_t / svd_t:.1f}x floor; gap upper/lower-1: median {np.median(gap):.1e},"
                 f" max {np.max(gap):.1e}"))
    rows.append((name, "mussv upper only", up_t,
                 f"{ab_t / up_t:.1f}x faster than ab13md"))
    rows.append((name, "slycot ab13md point by point", ab_t,
                 f"mussv/ab13md-1: max {rel.max():+.1e}, min {rel.min():+.1e}"))
    rows.append((name, "  -> ab13md / mussv (upper+lower)", ab_t / full_t, "ratio"))
    if dk_n and len(nblock) == 3:
        idx = np.linspace(0, NW - 1, dk_n).astype(int)
        dk_t, dk_mu = dkpy_points(M, idx)
        if dk_t is None:
            rows.append((name, "dkpy SsvLmiBisection", np.nan, "dkpy not installed "
                         "(pip install 'flexrobust[bench]')"))
        else:
            per = dk_t / dk_n
            drel = np.abs(res.upper[idx] / dk_mu - 1).max()
            rows.append((name, f"dkpy SsvLmiBisection ({dk_n} pts, x{NW // dk_n})", per * NW,
                         f"{per * 1e3:.0f} ms/pt; {per * NW / full_t:.0f}x slower than mussv; "
                         f"|mussv/dkpy-1| max {drel:.1e} (dkpy bisection rtol 1e-4)"))
    return res, ref


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--dkpy-points", type=int, default=8)
    args = ap.parse_args()
    rows = []
    Ms, w = stable_system_response(12, 16, seed=1)
    run_case("complex 3x[4,4], 12x12 system", Ms, [[4, 4]] * 3, [4, 4, 4], [2, 2, 2],
             args.repeats, args.dkpy_points, rows, omega=w)
    Mi = iid_matrices(12, seed=2)
    run_case("complex 3x[4,4], 12x12 i.i.d.", Mi, [[4, 4]] * 3, [4, 4, 4], [2, 2, 2],
             args.repeats, 0, rows)
    Mm, w = stable_system_response(16, 16, seed=3)
    blk = [[4, 4]] * 3 + [[-1, 0]] * 4
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", fr.NumericalWarning)
        res, ref = run_case("mixed +4 real, 16x16 system", Mm, blk, [4, 4, 4, 1, 1, 1, 1],
                            [2, 2, 2, 1, 1, 1, 1], args.repeats, 0, rows, omega=w)
    worse = res.upper / ref - 1
    rows.append(("mixed +4 real, 16x16 system", "  upper worse than ab13md by", worse.max(),
                 f"fraction (goal <= 5e-3); points not certified: {int((~res.converged).sum())}"
                 f"; warnings: {len(caught) // (2 * args.repeats) if caught else 0}"))
    Mmi = iid_matrices(16, seed=4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fr.NumericalWarning)
        res, ref = run_case("mixed +4 real, 16x16 i.i.d.", Mmi, blk, [4, 4, 4, 1, 1, 1, 1],
                            [2, 2, 2, 1, 1, 1, 1], args.repeats, 0, rows)
    rows.append(("mixed +4 real, 16x16 i.i.d.", "  upper worse than ab13md by",
                 (res.upper / ref - 1).max(), "fraction (goal <= 5e-3)"))
    w1 = max(len(r[0]) for r in rows)
    w2 = max(len(r[1]) for r in rows)
    print(f"{'problem':<{w1}}  {'method':<{w2}}  {'time [s] / value':>16}  notes")
    for name, meth, val, note in rows:
        print(f"{name:<{w1}}  {meth:<{w2}}  {val:16.4g}  {note}")


if __name__ == "__main__":
    main()
