"""Direct minimax refinement of rational D and G scalings on the scaled mu bound.

The fits of :mod:`.dscale_fit` follow per-frequency targets (mussv's optimal scalings,
regularised). Where the optimal scalings are not unique - typically with real blocks, where
an H-infinity design leaves mu flat over a band and mussv's D and G jump between equally good
values from one frequency to the next - no low-order rational function follows them, although
smooth scalings with almost the same bound exist. What the K-step needs is not closeness to
those targets but a low peak of the level the rational scalings certify (Young 1996, sec. 4:
the K-step of D,G-K iteration at level ``beta`` is feasible for the previous controller iff
the fitted scalings certify ``beta`` at every frequency; Doyle 1985 for D alone). So, when
the least-squares fit misses its tolerance, its parameters are refined by minimising that
peak directly: a smooth maximum (log-sum-exp) of the certified level
(:func:`.dscale_fit.certified_level`) over the iteration grid and the wider check grid,
by bounded quasi-Newton steps (L-BFGS-B) from the least-squares fit.

Parameters: every root of ``D_k`` (zeros and poles) and every pole of ``F_k`` by its
log-modulus, bounded to the admissible band of the fits (so no root approaches ``s = 0``
or leaves the frequencies where mu matters), and complex pairs by a damping ratio kept in
``[ZETA_MIN, 1)``; the log-gain of each ``D_k``; the residues of each ``F_k`` relative to
``level * |p|`` (the peak of ``Im F`` of a first-order term is ``c / (2 |p|)``). The root
pattern (real or complex) of the least-squares fit is kept.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from .analytic_completion_fit import ZETA_MIN, MinimumPhaseFit, PoleResidueFit

__all__ = ["refine"]

_SOFTNESS = 0.004     # log-sum-exp temperature, relative to the level
_MAX_ITER = 40        # L-BFGS-B iterations per round
_MAX_EVALS = 400      # objective evaluations per round (finite-difference gradients)
_ROUNDS = 4           # active-set rounds
_ACTIVE = 0.6         # active set: frequencies with a level above this fraction of the peak
_DAMPING_SPAN = 8.0   # bound of the damping parameter (logistic)


def _pack_roots(roots, band):
    """Parameters and bounds of a conjugate-closed root set (left half-plane)."""
    real = roots[roots.imag == 0].real
    pairs = roots[roots.imag > 0]
    lo, hi = np.log(band[0]), np.log(band[1])
    x, bounds = [], []
    for r in real:
        x.append(np.log(-r))
        bounds.append((lo, hi))
    for r in pairs:
        zeta = np.clip(-r.real / abs(r), ZETA_MIN + 1e-6, 1.0 - 1e-6)
        u = (zeta - ZETA_MIN) / (1.0 - ZETA_MIN)
        x += [np.log(abs(r)), np.clip(np.log(u / (1.0 - u)), -_DAMPING_SPAN, _DAMPING_SPAN)]
        bounds += [(lo, hi), (-_DAMPING_SPAN, _DAMPING_SPAN)]
    x = np.clip(np.asarray(x, float), [b[0] for b in bounds], [b[1] for b in bounds])
    return x, bounds, (real.size, pairs.size)


def _unpack_roots(x, pattern):
    n_real, n_pairs = pattern
    real = -np.exp(x[:n_real])
    out = [real.astype(complex)]
    for i in range(n_pairs):
        a, b = x[n_real + 2 * i], x[n_real + 2 * i + 1]
        zeta = ZETA_MIN + (1.0 - ZETA_MIN) / (1.0 + np.exp(-b))
        r = np.exp(a) * (-zeta + 1j * np.sqrt(1.0 - zeta ** 2))
        out.append(np.array([r, np.conj(r)]))
    return np.concatenate(out)


class _Layout:
    """Parameter vector <-> (D fits, F fits)."""

    def __init__(self, dfits, ffits, level, band):
        self.parts, x, bounds = [], [], []
        self.level, self.ffit_patterns = level, {}
        for k, f in enumerate(dfits):
            if f is None:
                continue
            for which in ("zeros", "poles"):
                px, pb, pat = _pack_roots(getattr(f, which), band)
                self.parts.append(("d", k, which, len(x), pat))
                x += list(px)
                bounds += pb
            self.parts.append(("d", k, "gain", len(x), None))
            x.append(np.log(f.gain))
            bounds.append((None, None))
        for k, f in enumerate(ffits):
            if f is None or f.order == 0:
                continue
            px, pb, pat = _pack_roots(f.poles, band)
            self.ffit_patterns[k] = pat
            self.parts.append(("f", k, "poles", len(x), pat))
            x += list(px)
            bounds += pb
            scale = self._scale(f.poles)
            self.parts.append(("f", k, "coef", len(x), f.order))
            x += list(f.coefficients / scale)
            bounds += [(None, None)] * f.order
        self.x0, self.bounds = np.asarray(x, float), bounds
        self.dfits, self.ffits = list(dfits), list(ffits)

    def _scale(self, poles):
        mods = [abs(p) for p in poles if p.imag == 0]
        for p in poles[poles.imag > 0]:
            mods += [abs(p), abs(p)]
        return self.level * np.asarray(mods)

    def build(self, x):
        d = {k: {} for k in range(len(self.dfits))}
        f = {k: {} for k in range(len(self.ffits))}
        for kind, k, what, i, pat in self.parts:
            if what == "gain":
                d[k]["gain"] = float(np.exp(x[i]))
            elif what == "coef":
                f[k]["coef"] = x[i:i + pat]
            else:
                size = pat[0] + 2 * pat[1]
                (d if kind == "d" else f)[k][what] = _unpack_roots(x[i:i + size], pat)
        dfits = [None if fit is None else
                 MinimumPhaseFit(d[k]["zeros"], d[k]["poles"], d[k]["gain"])
                 for k, fit in enumerate(self.dfits)]
        ffits = []
        for k, fit in enumerate(self.ffits):
            if fit is None or fit.order == 0:
                ffits.append(fit)
                continue
            n_real = self.ffit_patterns[k][0]
            roots = f[k]["poles"]       # real ones, then conjugate pairs (parameter order)
            poles = np.concatenate([roots[:n_real], roots[n_real::2]])
            ffits.append(PoleResidueFit(poles, f[k]["coef"] * self._scale(poles)))
        return dfits, ffits


def refine(dfits, ffits, grids, level: float, band, bound):
    """Minimise the smooth peak of ``bound(N, magnitudes, g_values) / level`` over the
    ``grids`` (pairs ``(omega, N(j omega))``) from the given fits (module docstring);
    returns the refined ``(dfits, ffits)`` (the inputs if nothing improves)."""
    layout = _Layout(dfits, ffits, level, band)
    if layout.x0.size == 0:
        return dfits, ffits

    w_all = np.concatenate([w for w, _ in grids])
    N_all = np.concatenate([N for _, N in grids])

    def levels(x, sel=slice(None)):
        ds, fs = layout.build(x)
        w = w_all[sel]
        mags = [np.ones(w.size) if f is None else np.abs(f.response(w)) for f in ds]
        ys = [None if f is None else 2.0 * f.response(w).imag for f in fs]
        return bound(N_all[sel], mags, ys) / level

    def objective(x, sel):
        r = levels(x, sel)
        if not np.all(np.isfinite(r)):
            return 1e6
        top = float(np.max(r))
        return top + _SOFTNESS * float(np.log(np.sum(np.exp((r - top) / _SOFTNESS))))

    x, peak = layout.x0, float(np.max(levels(layout.x0)))
    start = peak
    for _ in range(_ROUNDS):
        # active set: the frequencies near the current peak (the others only bound it from
        # below); refreshed every round, and the result judged on all frequencies
        r = levels(x)
        sel = np.flatnonzero(r >= _ACTIVE * float(np.max(r)))
        res = minimize(objective, x, args=(sel,), method="L-BFGS-B", bounds=layout.bounds,
                       options={"maxiter": _MAX_ITER, "maxfun": _MAX_EVALS})
        if not np.all(np.isfinite(res.x)):
            break
        new = float(np.max(levels(res.x)))
        if new >= peak * (1.0 - 1e-4):
            break
        x, peak = res.x, new
    if peak >= start:
        return dfits, ffits
    return layout.build(x)
