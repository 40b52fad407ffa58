"""Benchmark of ``fr.mussv`` with repeated real scalar blocks, and of ``robstab`` / ``wcgain`` on an
uncertain two-mass servo whose parameters enter several times (issue 2).

Parts (all ratios are measured side by side in this process; no absolute-time assertions):

1. random repeated-real and mixed structures: the mussv upper bound against the optimal D,G
   bound (Fan, Tits & Doyle 1991, Thm. 4.1) of an independent LMI solver (cvxpy + Clarabel,
   bisection on beta, ``--lmi-points`` matrices per structure), and against the lower bound;
2. the servo of :mod:`flexrobust.demo` (``J_L`` +-50 %, ``k`` +-30 %, each a repeated real
   scalar of the LFT) closed with an H-infinity mixed-sensitivity controller: mussv on its
   frequency response (time against a batched SVD of the grid), then the wall time and the
   bounds of ``robstab`` and ``wcgain``.

The script uses only the public API, so the same file times another checkout; ``--save`` and
``--compare`` print the time ratios and the ratios of the upper bounds between two runs:

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=/path/to/other/src python \
        bench/bench_mussv_repeated_real.py --save other.npz
    OPENBLAS_NUM_THREADS=1 PYTHONPATH=src python bench/bench_mussv_repeated_real.py \
        --compare other.npz
"""

from __future__ import annotations

import argparse
import time
import warnings

import control as ct
import numpy as np

import flexrobust as fr
from flexrobust.robust.mu_lmi import dg_lmi_bound
from flexrobust.uncertain import as_block_structure

J_M, C_SHAFT, SHIFT = 2.0e-4, 2.0e-3, 1e-3


def have_cvxpy():
    try:
        import cvxpy  # noqa: F401
        return True
    except ImportError:
        return False


def quiet(fn):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fr.NumericalWarning)
        return fn()


def timed(fn, repeats=1):
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = quiet(fn)
        best = min(best, time.perf_counter() - t0)
    return best, out


def tightness(name, M, bs, res, npts, rows):
    """Rows comparing res.upper with the LMI optimum on npts matrices and with res.lower."""
    pos = res.lower > 0
    gap = res.upper[pos] / res.lower[pos] - 1
    rows.append((name, "upper/lower - 1 where lower > 0 (median, max; #lower = 0)",
                 f"{np.median(gap):.2e}, {gap.max():.2e}; {int((~pos).sum())}" if pos.any()
                 else f"-; {int((~pos).sum())}"))
    if not have_cvxpy() or npts == 0:
        rows.append((name, "upper/LMI - 1", "cvxpy not installed"))
        return
    idx = np.linspace(0, M.shape[0] - 1, npts).astype(int)
    rel = []
    for k in idx:
        up = float(res.upper[k])
        if up <= 0:
            continue
        ref = dg_lmi_bound(M[k], bs, up)
        rel.append(up / ref - 1)
    rel = np.array(rel)
    rows.append((name, f"upper/LMI - 1 ({rel.size} pts: max, min)",
                 f"{rel.max():+.2e}, {rel.min():+.2e}"))


def random_structures(args, rows, saved):
    rng = np.random.default_rng(5)
    cases = [("real 3x[-2,0]", [[-2, 0]] * 3),
             ("real [-3,0],[-2,0],[-1,0]", [[-3, 0], [-2, 0], [-1, 0]]),
             ("mixed [-3,0],[-2,0],[2,2]", [[-3, 0], [-2, 0], [2, 2]]),
             ("mixed [-2,0],[2,0],[1,1],[-1,0]", [[-2, 0], [2, 0], [1, 1], [-1, 0]])]
    for name, blk in cases:
        bs = as_block_structure(blk)
        M = rng.standard_normal((args.nw,) + bs.m_shape) + 1j * rng.standard_normal(
            (args.nw,) + bs.m_shape)
        svd_t, _ = timed(lambda: np.linalg.svd(M), 3)
        t, res = timed(lambda: fr.mussv(M, bs), args.repeats)
        rows.append((name, f"mussv upper+lower, {args.nw} i.i.d. [s]",
                     f"{t:.3f} ({t / svd_t:.0f}x batched SVD)"))
        rows.append((name, "points not certified to tol", f"{int((~res.converged).sum())}"))
        tightness(name, M, bs, res, args.lmi_points, rows)
        saved[name] = (t, res.upper)


def servo_loop():
    """The demo servo closed with an H-infinity mixed-sensitivity controller (designed for the
    nominal plant with the double integrator shifted by -SHIFT, as in flexrobust.demo)."""
    s = ct.tf("s")
    J_L = fr.ureal("J_L", 6.0e-4, percent=50)
    k = fr.ureal("k", 0.8, percent=30)
    den = J_M * J_L * s ** 2 + C_SHAFT * (J_M + J_L) * s + k * (J_M + J_L)
    G = (C_SHAFT * s + k) / (s ** 2 * den)
    W_S = (s / 2 + 2.0) / (s + 2.0e-3)
    W_U = 0.05 * (s / 5 + 1) ** 2 / (s / 2000 + 1) ** 2
    Gn = ct.ss(G.nominal)
    Gd = ct.ss(Gn.A - SHIFT * np.eye(Gn.nstates), Gn.B, Gn.C, Gn.D)
    P, _, nmeas, ncon = fr.mixsyn_plant(Gd, W_S, W_U)
    K = fr.hinfsyn(P, nmeas, ncon)[0]
    return G, K, W_S


def servo(args, rows, saved):
    """mussv on the servo's uncertainty loop; its D,G LMI has no interior (margins ~ -1e-9 at
    every level), so the reference here is the other checkout's bound (``--compare``) and the
    destabilising parameters robstab finds."""
    G, K, W_S = servo_loop()
    T = fr.feedback(G * K, 1)
    lftd = T.to_lft()
    bs = lftd.blocks
    M11 = ct.ss(lftd.M.A, lftd.M.B[:, :lftd.nw], lftd.M.C[:lftd.nz],
                lftd.M.D[:lftd.nz, :lftd.nw])
    w = np.logspace(-1, 3, 200)
    Mw = fr.freqresp(M11, w)
    name = f"servo M11 {[[b.rows if b.kind != 'real' else -b.rows, 0] for b in bs]}"
    svd_t, _ = timed(lambda: np.linalg.svd(Mw), 3)
    t, res = timed(lambda: fr.mussv(Mw, bs, w), args.repeats)
    rows.append((name, "mussv upper+lower, 200 freqs [s]",
                 f"{t:.3f} ({t / svd_t:.0f}x batched SVD)"))
    rows.append((name, "peak upper; points certified to tol",
                 f"{res.upper.max():.6g}; {int(res.converged.sum())} of {w.size}"))
    saved[name] = (t, res.upper)
    if args.skip_analysis:
        return
    t, rs = timed(lambda: fr.robstab(T))
    rows.append(("servo", "robstab [s]", f"{t:.2f}  margin [{rs.lower:.6g}, {rs.upper:.6g}]"))
    saved["servo robstab"] = (t, np.array([rs.lower, rs.upper]))
    t, wc = timed(lambda: fr.wcgain(W_S * fr.feedback(1, G * K)))
    rows.append(("servo", "wcgain W_S S [s]", f"{t:.2f}  gain [{wc.lower:.6g}, {wc.upper:.6g}]"))
    saved["servo wcgain"] = (t, np.array([wc.lower, wc.upper]))


def compare(path, saved, rows):
    """Ratios against the numbers saved by another checkout's run (``--save``)."""
    other = np.load(path)
    for name, (t, val) in saved.items():
        if f"{name}|t" not in other:
            continue
        t0, v0 = float(other[f"{name}|t"]), other[f"{name}|v"]
        if name.startswith("servo ") and v0.size == 2:
            note = f"other [{v0[0]:.6g}, {v0[1]:.6g}]"
        else:
            r = val / np.where(v0 > 0, v0, 1.0)
            note = f"upper this/other: max {r.max():.6f}, median {np.median(r):.6f}"
        rows.append((name, "time other/this", f"{t0 / t:.2f}  {note}"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--nw", type=int, default=100, help="matrices per random structure")
    ap.add_argument("--lmi-points", type=int, default=5, help="LMI references per problem")
    ap.add_argument("--skip-analysis", action="store_true", help="no robstab / wcgain")
    ap.add_argument("--save", help="write the timings and bounds to this .npz")
    ap.add_argument("--compare", help="print ratios against a --save file of another run")
    args = ap.parse_args()
    rows, saved = [], {}
    random_structures(args, rows, saved)
    servo(args, rows, saved)
    if args.save:
        np.savez(args.save, **{f"{k}|t": v[0] for k, v in saved.items()},
                 **{f"{k}|v": v[1] for k, v in saved.items()})
    if args.compare:
        compare(args.compare, saved, rows)
    w1 = max(len(r[0]) for r in rows)
    w2 = max(len(r[1]) for r in rows)
    for a, b, c in rows:
        print(f"{a:<{w1}}  {b:<{w2}}  {c}", flush=True)


if __name__ == "__main__":
    main()
