"""Worst-case peak gain of an uncertain system (MATLAB ``wcgain``).

The worst-case gain at frequency ``w`` is ``g(w) = max sigma_max(F_u(M(jw), Delta))`` over the
normalised perturbations (``||Delta|| <= 1``). By the main loop theorem (Packard & Doyle 1993,
Thm. 4.3) ``g(w) >= beta`` iff the skewed structured singular value of

    N(beta) = [[M11, M12], [M21 / beta, M22 / beta]]

with the structure ``diag(Delta, Delta_p)`` (``Delta_p`` a full complex ``nu x ny`` block) is
``>= 1``, provided ``mu(M11) < 1`` (robust stability at that frequency). Hence per frequency:

* upper bound: the smallest ``beta`` with ``mu_upper(N(beta)) <= 1``, by bisection (batched over
  frequencies, in log beta, to a relative resolution of 1e-5; every evaluation warm-starts from
  the frequency's previous scalings and stops once it is decided against 1); infinite where
  ``mu_upper(M11) >= 1``;
* lower bound: the gain actually attained by an explicit perturbation in the unit ball (the
  uncertainty part of the skewed-mu worst perturbation at the bisection's end, rescaled into the
  unit ball, compared with the nominal gain and, for real parameters, the vertices of the box).

The peak over frequency is found on a grid that resolves the lightly damped modes, with local
refinement (:mod:`.frequency_sweep`). The worst perturbation is returned as element values that
reproduce the lower bound when substituted.
"""

from __future__ import annotations

import itertools
import logging
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..errors import AssumptionError, NumericalWarning
from ..lti.freqresp import as_omega, freqresp
from ..lti.grids import frequency_grid
from ..uncertain.blocks import Block, BlockStructure
from .frequency_sweep import Sweep, refine_peaks
from .mu_upper_dg import herm
from .mussv import MuScalings, mu_upper_bound, mussv
from .perturbations import element_values
from .robstab import _check_poles, _loop_data

__all__ = ["WorstCaseGainResult", "wcgain"]

log = logging.getLogger(__name__)

_BISECTION_STEPS = 30         # at most; each point stops at the resolution below
_BISECTION_RTOL = 1e-4        # relative resolution of the certified worst-case gain
_DECISION_ITER = 25           # optimiser iterations per decision against 1
_MAX_VERTEX_PARAMS = 8


@dataclass(frozen=True)
class WorstCaseGainResult:
    """Result of :func:`wcgain`.

    Attributes
    ----------
    lower, upper : float
        Bounds of the worst-case peak gain over frequency (``inf`` upper bound when the system
        is not robustly stable for the unit ball).
    critical_frequency : float
        Frequency (rad/s) where :attr:`worst_perturbation` attains :attr:`lower`.
    worst_perturbation : dict
        Element values (own units) that attain the lower bound at the critical frequency.
    omega, gain_upper, gain_lower : ndarray
        The frequency sweep and the per-frequency bounds.
    """

    lower: float
    upper: float
    critical_frequency: float
    worst_perturbation: dict
    omega: np.ndarray = field(repr=False)
    gain_upper: np.ndarray = field(repr=False)
    gain_lower: np.ndarray = field(repr=False)

    @property
    def destabilizing(self) -> dict:
        """Alias of :attr:`worst_perturbation` (the field name robstab uses)."""
        return self.worst_perturbation


def _lft_gain(Mw, nw, nz, Delta):
    """sigma_max of F_u(M, Delta) for stacks ``Mw (k, nz+ny, nw+nu)``, ``Delta (k, nw, nz)``."""
    M11, M12, M21, M22 = Mw[:, :nz, :nw], Mw[:, :nz, nw:], Mw[:, nz:, :nw], Mw[:, nz:, nw:]
    X = np.linalg.solve(np.eye(nz)[None] - M11 @ Delta, M12)
    F = M22 + M21 @ Delta @ X
    return np.linalg.svd(F, compute_uv=False)[:, 0]


def _vertex_deltas(lftd) -> np.ndarray | None:
    if not all(b.kind == "real" for b in lftd.blocks) or len(lftd.blocks) > _MAX_VERTEX_PARAMS:
        return None
    counts = [c for _, c in lftd.elements]
    signs = np.array(list(itertools.product([-1.0, 1.0], repeat=len(counts))))
    d = np.repeat(signs, counts, axis=1)
    return d[:, :, None] * np.eye(d.shape[1])[None]


def _skewed_bound(N, blocks_aug, init):
    """Upper bounds of the skewed mu of ``N`` with their scalings, decided against 1 (the
    bisection compares with 1 only; any scaling is a valid certificate, so non-convergence
    only loosens the bound)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        res = mussv(N, blocks_aug, tol=1e-3, max_iter=_DECISION_ITER, lower=False, target=1.0,
                    init=init)
    return np.atleast_1d(res.upper), res.scalings


def _certified_beta(N1, sc, nz):
    """The smallest ``beta`` for which the scalings ``sc`` certify ``mu(N(beta)) <= 1``, with
    ``N(beta)`` the rows ``nz:`` of ``N1 = N(1)`` divided by ``beta``: the G scalings act on the
    uncertainty rows only, so the certificate ``N^H P_l N + j (Ghat N - N^H Ghat^H) <= P_r``
    (MuScalings) splits into ``A_d + A_y / beta^2 <= P_r`` and ``beta^2`` is the largest
    generalized eigenvalue of ``(A_y, P_r - A_d)`` (inf where ``P_r - A_d`` is not positive
    definite). Any evaluation of the bisection thereby yields a certified upper end."""
    Dl, Dr, Gh = sc.left(), sc.right(), sc.ghat()
    Pl, Pr = herm(Dl) @ Dl, herm(Dr) @ Dr
    Nd, Ny = N1[:, :nz, :], N1[:, nz:, :]
    R = Pr - herm(Nd) @ Pl[:, :nz, :nz] @ Nd
    if Gh is not None:
        GN = Gh @ N1
        R = R - 1j * (GN - herm(GN))
    Ay = herm(Ny) @ Pl[:, nz:, nz:] @ Ny
    out = np.full(N1.shape[0], np.inf)
    R = 0.5 * (R + herm(R))
    ok = np.isfinite(R).all(axis=(1, 2))
    if ok.any():
        lam, U = np.linalg.eigh(R[ok])
        pos = lam[:, 0] > 1e-12 * np.abs(lam[:, -1])
        Ri = (U * (1.0 / np.sqrt(np.where(pos[:, None], lam, 1.0)))[:, None, :]) @ herm(U)
        top = np.linalg.eigvalsh(Ri @ Ay[ok] @ Ri)[:, -1]
        out[np.flatnonzero(ok)[pos]] = np.sqrt(np.maximum(top[pos], 0.0))
    return out


def _gain_bisection(skewed, lo, hi, blocks_aug, nz, init=None):
    """Bracket and bisect (in log beta) the smallest certified ``beta``: ``mu_upper(N(hi)) <= 1``
    holds at the returned ``hi``; a point stops once ``hi / lo - 1 <= _BISECTION_RTOL``. Every
    evaluation starts from the point's latest scalings (the matrices change only by the scaling
    of the performance rows), and its scalings lower ``hi`` to the level they certify
    (:func:`_certified_beta`); ``init`` starts the first one (scalings of a neighbouring
    frequency). Returns lo, hi and the latest scalings."""
    sel = np.arange(hi.size)
    N1 = skewed(np.ones(hi.size), sel)
    mu, sc = _skewed_bound(skewed(hi, sel), blocks_aug, init)
    cert = _certified_beta(N1, sc, nz)
    for _ in range(60):                  # bracket: hi certified (mu(N(hi)) <= 1, or by cert)
        up = np.flatnonzero((mu > 1.0) & ~np.isfinite(cert))
        if up.size == 0:
            break
        hi[up] *= 2.0
        mu[up], new = _skewed_bound(skewed(hi[up], up), blocks_aug, sc.select(up))
        sc = sc.replaced(up, new)
        cert[up] = _certified_beta(N1[up], new, nz)
    hi = np.where(mu <= 1.0, np.minimum(hi, cert), cert)
    hi = np.maximum(hi, lo)
    for _ in range(_BISECTION_STEPS):
        pend = np.flatnonzero(hi > lo * (1.0 + _BISECTION_RTOL))
        if pend.size == 0:
            break
        mid = np.sqrt(lo[pend] * hi[pend])
        mu, new = _skewed_bound(skewed(mid, pend), blocks_aug, sc.select(pend))
        sc = sc.replaced(pend, new)
        ok = mu <= 1.0
        hi[pend[ok]], lo[pend[~ok]] = mid[ok], mid[~ok]
        hi[pend] = np.minimum(hi[pend], np.maximum(_certified_beta(N1[pend], new, nz),
                                                   lo[pend]))
    return lo, hi, sc


def _per_frequency(Mw, lftd, blocks_aug, vertices, near=None):
    """Upper and lower worst-case gain, the attaining perturbation and the skewed-mu scalings
    (None where not robustly stable) on one frequency batch; ``near`` = (upper bounds, scalings)
    of neighbouring frequencies starts the bracket and the optimiser there."""
    nw, nz = lftd.nw, lftd.nz
    k = Mw.shape[0]
    ny, nu = Mw.shape[1] - nz, Mw.shape[2] - nw
    rs = mu_upper_bound(Mw[:, :nz, :nw], lftd.blocks, target=1.0)
    stable = rs < 1.0
    nominal = np.linalg.svd(Mw[:, nz:, nw:], compute_uv=False)[:, 0]
    lo_beta = np.maximum(nominal, 1e-300)
    hi_beta = np.maximum(2.0 * lo_beta, 1.0)
    up = np.full(k, np.inf)
    lower = nominal.copy()
    best = np.zeros((k, nw, nz), dtype=complex)
    idx = np.flatnonzero(stable)
    if idx.size:
        def skewed(beta, sel):
            N = Mw[idx[sel]].copy()
            N[:, nz:, :] /= beta[:, None, None]
            return N
        init = None
        if near is not None:
            hi_beta[idx] = np.maximum(near[0][idx] * (1.0 + 1e-2), lo_beta[idx])
            init = near[1].select(idx)
        lo, hi, sc = _gain_bisection(skewed, lo_beta[idx].copy(), hi_beta[idx].copy(),
                                     blocks_aug, nz, init)
        up[idx] = hi
        with warnings.catch_warnings():        # only the perturbation is used from here
            warnings.simplefilter("ignore", NumericalWarning)
            res = mussv(skewed(lo, np.arange(idx.size)), blocks_aug, tol=1e-3, init=sc, max_iter=40)
        delta = np.asarray(res.delta).reshape((idx.size,) + blocks_aug.delta_shape)
        cand = np.nan_to_num(delta[:, :nw, :nz])     # NaN where no perturbation was found
        norms = np.array([max(_structured_norm(c, lftd.blocks), 1e-300) for c in cand])
        cand = cand / np.maximum(norms, 1.0)[:, None, None]
        g = _lft_gain(Mw[idx], nw, nz, cand)
        better = g > lower[idx]
        lower[idx[better]] = g[better]
        best[idx[better]] = cand[better]
    if vertices is not None and idx.size:
        for V in vertices:
            Vs = np.broadcast_to(V, (idx.size,) + V.shape)
            g = _lft_gain(Mw[idx], nw, nz, Vs.astype(complex))
            better = g > lower[idx]
            lower[idx[better]] = g[better]
            best[idx[better]] = V
    return up, np.minimum(lower, up), best, (idx, sc if idx.size else None)


def _nearest(memory, w):
    """Upper bounds and scalings at the nearest (in log frequency) evaluated frequencies, for the
    new frequencies ``w`` (refinement around peaks); None before the first evaluation."""
    if not memory:
        return None
    wm = np.concatenate([m[0] for m in memory])
    hm = np.concatenate([m[1] for m in memory])
    sm = MuScalings.concatenate([m[2] for m in memory])
    lw = np.log(np.maximum(w, 1e-300))[:, None]
    j = np.abs(lw - np.log(np.maximum(wm, 1e-300))[None, :]).argmin(axis=1)
    return hm[j], sm.select(j)


def _structured_norm(delta, blocks: BlockStructure) -> float:
    """max over blocks of the block's spectral norm (the unit ball of the structure)."""
    out, r0, c0 = 0.0, 0, 0
    for b in blocks:
        out = max(out, float(np.linalg.norm(delta[r0:r0 + b.rows, c0:c0 + b.cols], 2)))
        r0 += b.rows
        c0 += b.cols
    return out


def wcgain(usys, omega=None, *, refine: bool = True) -> WorstCaseGainResult:
    """Worst-case peak gain over the normalised unit ball of perturbations (module docstring).

    Parameters
    ----------
    usys : UncertainSystem
        Nominally stable uncertain system.
    omega : array_like, optional
        Frequency grid in rad/s (default: automatic, resolving lightly damped modes, with 0).
    refine : bool
        Refine the peaks of both bounds locally.
    """
    usys, lftd, _ = _loop_data(usys)
    M = lftd.M
    dt = float(M.dt or 0.0)
    if not _check_poles(np.asarray(M.A), dt):
        raise AssumptionError("the nominal system is unstable: its worst-case gain is infinite "
                              "(close the loop first)")
    ny, nu = M.noutputs - lftd.nz, M.ninputs - lftd.nw
    blocks_aug = BlockStructure(list(lftd.blocks) + [Block("full", nu, ny)])
    vertices = _vertex_deltas(lftd)

    memory = []                 # (frequencies, upper bounds, scalings) of the robustly stable

    def evaluate(w):
        near = _nearest(memory, w)
        up, lo, best, (idx, sc) = _per_frequency(freqresp(M, w), lftd, blocks_aug, vertices,
                                                  near)
        if idx.size:
            memory.append((w[idx], up[idx], sc))
        return {"upper": up, "lower": lo, "delta": best}

    w0 = (as_omega(omega) if omega is not None else
          np.unique(np.concatenate([[0.0], frequency_grid(M, n_points=150)])))
    sweep = Sweep(w0, evaluate(w0))
    if refine:
        sweep = refine_peaks(evaluate, sweep, ("upper", "lower"), n_peaks=2)
    i = sweep.argmax("lower")
    w_crit = float(sweep.omega[i])
    worst = element_values(lftd, sweep.data["delta"][i], w_crit)
    up, lo = float(sweep.data["upper"].max()), float(sweep.data["lower"][i])
    log.info("wcgain: worst-case gain in [%.6g, %.6g] at %.6g rad/s", lo, up, w_crit)
    return WorstCaseGainResult(lo, up, w_crit, worst, sweep.omega, sweep.data["upper"],
                               sweep.data["lower"])
