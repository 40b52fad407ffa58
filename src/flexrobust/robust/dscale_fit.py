"""D (and G) scalings of mu-synthesis: per-frequency data, stable rational fits of
automatically chosen order, and the scaled generalised plant of the K-step.

Notation (blocks as in :mod:`flexrobust.uncertain.blocks`): the closed loop
``N = F_l(P, K)`` is ``n x m`` (rows: the ``z`` signals entering Delta, columns: the ``w``
signals it returns); block ``k`` reads the rows ``z_k`` and drives the columns ``w_k``.

**D-K (complex blocks; Doyle 1985, 001 sec. III).** ``mu(N) <= sigma_max(D_l N D_r^-1)`` for
scalings ``d_k`` that commute with Delta (``d_k I`` on ``z_k`` and ``w_k``). The K-step
minimises ``||D_l F_l(P, K) D_r^-1||_inf`` with stable, minimum-phase ``D_k(s)`` fitted to the
magnitudes ``|d_k(jw)|`` (the last block is normalised to ``D = 1``):

    P_D = diag(D_l, I_y) P diag(D_r^-1, I_u).

**D,G-K (real blocks; Young 1996, "Controller design with real parametric uncertainty",
Int. J. Control 65(3)).** The mixed bound (Fan, Tits & Doyle 1991; :mod:`.mu_upper_dg`) is
``mu(N) <= beta`` if ``N^H D^H D N + j(Ghat N - N^H Ghat^H) <= beta^2 D^H D``. With
``X = D_l N D_r^-1 / beta`` and ``Y = D_l^-H Ghat^H D_r^-1 / beta`` (``Y`` nonzero only at
(``z_k``, ``w_k``) of the real blocks) completing the square gives the equivalent

    X^H X + j(Y^H X - X^H Y) <= I   <=>   sigma_max((X - jY)(I + Y^H Y)^-1/2) <= 1,

Young, Newlin & Doyle's scaled form. For the K-step it must become the H-infinity norm of an
LFT of K with *stable* pieces, which ``jY`` is not: a real-rational ``Phi(s)`` with
``Phi(jw) = jY(w)`` on the axis is para-skew (``Phi(-s) = -Phi(s)``), hence has mirror-image
poles. The derivation used here (scalar G per block, so that all factors commute):

1. Fit a stable ``F(s)`` with ``Im F(jw) = y(w) / 2`` (``y = g / |D(jw)|^2`` per real block,
   :func:`.analytic_completion_fit.fit_imaginary_part`) and set ``Phi = (F(s) - F(-s)) /
   beta``; on the axis ``Phi = 2j Im F / beta = jY``.
2. Take the normalised right coprime factorisation ``Phi = N_G M_G^-1`` (stable, with
   ``M_G^~ M_G + N_G^~ N_G = I``; Zhou, Doyle & Glover 1996, sec. 13.5). Then on the axis
   ``|M_G|^2 = (1 + Y^2)^-1`` and ``N_G = jY M_G``, so ``[M_G; N_G]`` is a stable inner
   column and ``jY`` is absorbed into stable factors:

       (X - jY)(I + Y^2)^-1/2 = (X M_G - N_G) u(w),   |u(w)| = 1,

   hence ``sigma_max`` is unchanged and the condition is ``||X M_G - N_G||_inf <= 1``, i.e.
   ``F_l(P_DG, K)`` with

       P_DG = [[D_l P11 D_r^-1 M_G / beta - N_G,  D_l P12 / beta],
               [P21 D_r^-1 M_G,                   P22         ]].

   Every added factor is stable and enters in series (``M_G``, ``N_G`` share the factor's
   states), so ``F_l(P_DG, K)`` is internally stable iff ``F_l(P, K)`` is. ``M_G`` has the
   right-half-plane zeros of the mirror poles, which is why G needs this factorisation
   rather than a minimum-phase fit. ``beta`` enters ``Phi``, so the D,G-K step searches the
   smallest ``beta`` with an admissible controller (:mod:`.dgk_iteration`).

Per frequency, the level a set of scalings certifies is ``mu_fit(w) = sqrt(lambda_max(X^H X
+ j(Y^H X - X^H Y)))`` at ``beta = 1`` (:func:`certified_level`; mussv's certificate, the
LMI being homogeneous in ``beta``): the K-step at level ``beta`` is feasible for the previous
controller iff ``mu_fit <= beta`` everywhere. (The scaled form itself saturates at 1 where a
large G switches a real block off, so it cannot measure slack.) Fit orders are chosen per
iteration: the smallest common order (up to a cap) with
``max_w (mu_fit(w) - mu_target(w)) / beta <= tol``. The least-squares weight of each fit at
each frequency is the larger of ``mu / peak`` and the inverse of the error that scaling
tolerates there before the bound rises by ``tol`` (measured on a ladder of steps, since the
bound is far from quadratic in the scalings: :func:`_fit_weights`); with real blocks a few
Lawson-type rounds raise the weights where a fit still exceeds its target, and if no order
fits, the best low-order fit is refined on the bound itself (:mod:`.dscale_refine`: the
K-step needs a low peak of ``mu_fit``, not closeness to targets that are not unique). Fitted
roots stay within a decade of the frequencies where mu is at least a quarter of the level
(:func:`_root_band`): elsewhere the data are flat, and a root near the slowest plant modes or
``s = 0`` breaks the H-infinity assumptions of the scaled plant.

Data. Where the optimal scalings are not unique mussv's are often extreme, above all with real
blocks (a G of 1e6 with a D of 1e-4 switches a block off); such data no low-order fit follows.
Before fitting, wherever a replacement still certifies ``max(mu + (beta - mu)/2, 0.9 beta)``:
where mu is below a quarter of the level, ``d`` is interpolated (log-log) and ``y = 0``
(:func:`_clean`); each real block's ``y`` is shrunk to just inside the smallest admissible
multiple (:func:`_g_band`); and each block's scalings move towards the previous iteration's
rational ones (:func:`_toward`). Repeated scalar blocks (size >= 2) get a scalar ``D`` (the
geometric mean of the eigenvalues of mussv's Hermitian scaling) and a scalar ``G`` (its mean
eigenvalue): still a valid (if more conservative) scaling, the next D-step being exact.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import control as ct
import numpy as np

from ..errors import DataError
from ..uncertain.blocks import BlockStructure
from .analytic_completion_fit import (RANGE_MARGIN, PoleResidueFit, fit_imaginary_part,
                                      fit_minimum_phase, minimum_phase_response, root_band)
from .dscale_refine import refine
from .mussv import MuResult, MuScalings
from .reduction import _left_ncf

log = logging.getLogger("flexrobust.robust.musyn")

__all__ = ["ScalingTargets", "ScalingFit", "scaling_targets", "fit_scalings", "scaled_bound",
           "certified_level",
           "ScaledPlant"]

_WEIGHT_FLOOR = 1e-3      # relative weight of frequencies far below the peak
_RELEVANT = 0.25          # frequencies with mu below this fraction of the peak: data cleaned
_STEPS = np.array([0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.2])   # ladder of the fit weights
_EXTRAPOLATION_CAP = np.log(10.0)   # largest change of log d by over-relaxation
_SHRINK_STEPS = 40        # geometric ladder of G multiples: _T_MIN ... _T_MAX
_T_MIN, _T_MAX = 1e-4, 3.0
_G_MARGIN = 1.5           # shrunk G: this far inside its admissible band
_CAP_FRACTION = 0.9       # regularised scalings certify at least this fraction of the level
_TOWARD_STEPS = 10        # resolution of the move towards the previous scalings
_REFINE_ORDER = 2         # refinement on the bound: from the best fit up to this order
_NEGLIGIBLE_G = 1e-9      # a fitted G below this (relative to the level) is dropped
_REWEIGHT_ROUNDS = 6      # least-squares rounds per order towards the minimax fit (real blocks)


@dataclass(frozen=True)
class ScalingTargets:
    """Per-frequency data the rational scalings are fitted to.

    Attributes
    ----------
    omega : ndarray (nw,)
    d : tuple of ndarray (nw,)
        Target magnitude per block (the last block is 1).
    y : tuple of ndarray (nw,) or None
        G data per real block, ``y_k = g_k / d_k^2`` (``None`` for complex blocks).
    level : float
        The level ``beta`` the targets refer to (the mu peak of the current best controller).
    rho : ndarray (nw,)
        Certified level of the target scalings on the current closed loop, relative to
        ``level`` (<= 1 up to the extrapolation).
    mu : ndarray (nw,)
        mu upper bound of the current closed loop relative to ``level`` (fit weights).
    band : tuple of ndarray (nw,) or None
        Width of the admissible band of each real block's G data (relative to the level;
        None for complex blocks).
    """

    omega: np.ndarray
    d: tuple
    y: tuple
    level: float
    rho: np.ndarray
    mu: np.ndarray
    band: tuple


@dataclass(frozen=True)
class ScalingFit:
    """Rational scalings of one iteration.

    Attributes
    ----------
    d : tuple of MinimumPhaseFit or None
        ``D_k(s)`` per block (``None``: unit scaling, the normalised last block).
    f : tuple of PoleResidueFit or None
        ``F_k(s)`` per real block (G scaling, ``Im F = g / (2 |D|^2)``), None otherwise.
    orders : tuple of int
        D order per block (0 for the unit block).
    g_orders : tuple of int
        F order per real block, in block order (empty without real blocks).
    error : float
        ``max (rho_fit - rho_target)`` on the grid (0 if the fit is nowhere worse).
    rho : ndarray (nw,)
        Certified level of the fitted scalings on the current closed loop, relative to the
        targets' level.
    peak : float
        Largest such level on the grid and on the denser, wider check grid (the previous
        controller's level in the K-step).
    """

    d: tuple
    f: tuple
    orders: tuple
    g_orders: tuple
    error: float
    rho: np.ndarray
    peak: float

    def magnitudes(self, omega) -> list:
        """``|D_k(jw)|`` per block on ``omega``."""
        w = np.asarray(omega, float)
        return [np.ones(w.size) if fit is None else np.abs(fit.response(w)) for fit in self.d]

    def g_values(self, omega) -> list:
        """``y_k(w) = 2 Im F_k(jw)`` per block (None for complex blocks)."""
        return [None if fit is None else 2.0 * fit.response(omega).imag for fit in self.f]

    def scalings(self, structure: BlockStructure, omega) -> MuScalings:
        """The fitted scalings on ``omega`` in mussv's form (a warm start of the next D-step:
        where the optimal scalings are not unique, mussv then stays near these smooth ones and
        the next fit sees consistent data)."""
        w = np.asarray(omega, float)
        d, y = self.magnitudes(w), self.g_values(w)
        ds, gs = [], []
        for b, dk, yk in zip(structure, d, y):
            eye = np.eye(b.rows)
            ds.append(dk if b.kind == "full" else dk[:, None, None] * eye)
            gs.append(None if b.kind != "real" else
                      (np.zeros(w.size) if yk is None else yk * dk ** 2)[:, None, None] * eye)
        return MuScalings(structure, tuple(ds), tuple(gs))


# ---------------------------------------------------------------------------------------------
# data
# ---------------------------------------------------------------------------------------------

def _block_values(structure: BlockStructure, scalings: MuScalings):
    """Scalar d and g per block from mussv's scalings (module docstring: repeated blocks)."""
    d, g = [], []
    for b, dk, gk in zip(structure, scalings.d, scalings.g):
        dk = np.asarray(dk)
        if b.kind == "full":
            d.append(np.abs(dk).astype(float))
        else:
            d.append(np.abs(np.linalg.det(dk)) ** (1.0 / b.rows))
        g.append(None if gk is None else np.real(np.trace(np.asarray(gk), axis1=1, axis2=2))
                 / b.rows)
    return d, g


def _layout(structure: BlockStructure):
    return structure.m_row_slices(), structure.m_col_slices()


def _scaled(Nw, structure, d, y, level):
    """``X = D N D^-1 / level`` (nw, n, m) and the dense ``Y = y / level`` (or None)."""
    zsl, wsl = _layout(structure)
    nw, n, m = Nw.shape
    left, right = np.empty((nw, n)), np.empty((nw, m))
    for dk, zs, ws in zip(d, zsl, wsl):
        left[:, zs] = dk[:, None]
        right[:, ws] = dk[:, None]
    X = Nw * (left[:, :, None] / (right[:, None, :] * np.reshape(level, (-1, 1, 1))))
    if all(yk is None for yk in y):
        return X, None
    Y = np.zeros((nw, n, m))
    for b, yk, zs, ws in zip(structure, y, zsl, wsl):
        if yk is not None:
            idx = np.arange(b.rows)
            Y[:, zs.start + idx, ws.start + idx] = (yk / level)[:, None]
    return X, Y


def scaled_bound(Nw: np.ndarray, structure: BlockStructure, d, y, level) -> np.ndarray:
    """``rho(w) = sigma_max((X - jY)(I + Y^H Y)^-1/2)`` with ``X = D N D^-1 / level`` and
    ``Y = y / level`` (module docstring), for per-block magnitudes ``d`` and G values ``y``
    (None for complex blocks); ``level`` a number or one per frequency; shape ``(nw,)``."""
    X, Y = _scaled(Nw, structure, d, y, level)
    if Y is not None:
        col = 1.0 / np.sqrt(1.0 + np.sum(Y ** 2, axis=1))     # Y has one entry per column
        X = (X - 1j * Y) * col[:, None, :]
    return np.linalg.svd(X, compute_uv=False)[:, 0]


def certified_level(Nw: np.ndarray, structure: BlockStructure, d, y) -> np.ndarray:
    """The level the scalings certify at each frequency, ``sqrt(lambda_max(X^H X +
    j(Y^H X - X^H Y)))`` with ``X = D N D^-1`` and ``Y = y`` (unscaled): the smallest
    ``beta`` with ``rho(beta) <= 1`` (the LMI is homogeneous of degree -2 in ``beta``), i.e.
    mussv's certificate of the given scalings; ``sigma_max(D N D^-1)`` without real blocks.
    Unlike the scaled form ``rho`` it does not saturate at 1 when a large G switches a real
    block off."""
    return np.sqrt(np.maximum(_lmi_value(Nw, structure, d, y, 1.0), 0.0))


def _lmi_value(Nw, structure, d, y, level) -> np.ndarray:
    """``lambda_max(X^H X + j(Y^H X - X^H Y))`` (<= 1 iff the scaled bound is <= 1)."""
    X, Y = _scaled(Nw, structure, d, y, level)
    H = X.conj().swapaxes(1, 2) @ X
    if Y is not None:
        YX = Y.swapaxes(1, 2) @ X
        H = H + 1j * (YX - YX.conj().swapaxes(1, 2))
    return np.linalg.eigvalsh(H)[:, -1]


def _cap(mu_upper, level):
    """The level regularised scalings must still certify at each frequency: half the slack
    below the level, and at least ``_CAP_FRACTION`` of it (any scalings below the level leave
    the K-step its margin there)."""
    return np.maximum(mu_upper + 0.5 * np.maximum(level - mu_upper, 0.0), _CAP_FRACTION * level)


def _g_band(Nw, structure, d, y, mu_upper, level):
    """Shrunk G data and the width of their admissible bands (module docstring, "Data").

    For each real block in turn (the others as they are), along the family ``t y_k`` the
    certificate of the level :func:`_cap` holds on an interval ``[t_lo, t_hi]`` of ``t`` (the
    LMI is affine in ``t``, so the set is convex; it contains 1 for mussv's own scalings). Where the block does not matter it is wide and mussv's G is
    large (it switches the block off); a value a little inside the interval from its small end
    (``t_lo`` times ``_G_MARGIN``) is as good and far easier to fit. ``t`` runs over 0 and a
    geometric ladder, so that a G of 1e4 times the needed value is shrunk as well. Returns the
    data and, per block, the band width ``(t_hi - t) |y_k| / level`` (the fit weights narrow
    bands most; None for complex blocks)."""
    cap = _cap(mu_upper, level)
    ts = np.concatenate([[0.0], np.geomspace(_T_MIN, _T_MAX, _SHRINK_STEPS)])
    y, bands = list(y), [None] * len(y)
    for k, yk in enumerate(y):
        if yk is None:
            continue
        ok = np.stack([_lmi_value(Nw, structure, d, y[:k] + [t * yk] + y[k + 1:], cap) <= 1.0
                       for t in ts], axis=1)
        any_ok = ok.any(axis=1)
        lo = np.where(any_ok, ts[np.argmax(ok, axis=1)], 1.0)
        hi = np.where(any_ok, ts[ok.shape[1] - 1 - np.argmax(ok[:, ::-1], axis=1)], 1.0)
        t = np.minimum(lo * _G_MARGIN, np.maximum(hi, lo))
        y[k], bands[k] = t * yk, (hi - t) * np.abs(yk) / level
    return y, tuple(bands)


def _toward(Nw, structure, d, y, ref_d, ref_y, cap):
    """Move each block's scalings (``log d_k`` and ``y_k`` together) towards the reference,
    block by block, to the nearest point of a ladder of steps at which the certificate of
    ``cap`` still holds (module docstring, "Data"): mussv's scalings drift towards degenerate
    ones (a real block switched off by a D of 1e-4 and a G of 1e6) wherever that lowers the
    bound a little; the reference (the previous iteration's rational scalings) does not."""
    d, y = list(d), list(y)
    steps = np.linspace(1.0, 0.0, _TOWARD_STEPS + 1)
    for k in range(len(structure) - 1):
        chosen = np.zeros(cap.size)
        left = np.ones(cap.size, bool)
        for s in steps:
            dk = np.exp((1.0 - s) * np.log(d[k]) + s * np.log(ref_d[k]))
            yk = None if y[k] is None else (1.0 - s) * y[k] + s * ref_y[k]
            ok = left & (_lmi_value(Nw, structure, d[:k] + [dk] + d[k + 1:],
                                    y[:k] + [yk] + y[k + 1:], cap) <= 1.0)
            chosen[ok] = s
            left &= ~ok
        d[k] = np.exp((1.0 - chosen) * np.log(d[k]) + chosen * np.log(ref_d[k]))
        if y[k] is not None:
            y[k] = (1.0 - chosen) * y[k] + chosen * ref_y[k]
    return d, y


def _clean(Nw, omega, structure, d, y, mu_upper, level):
    """Replace the scalings where mu is far below the level (``< _RELEVANT * level``) by
    the log-log interpolation of ``d`` from the other frequencies and ``y = 0``, wherever
    that still certifies the level :func:`_cap`. There mussv's scalings are far
    from unique and often extreme (a real block switched off by a huge G and a D of 1e-9):
    fitting them would spend the order on frequencies that do not matter. When no grid
    frequency is relevant (the level is set outside the grid, by the D-step's mu at s = 0),
    there is nothing to interpolate from and the scalings are kept."""
    rel = mu_upper >= _RELEVANT * level
    if rel.all() or not rel.any():
        return d, y
    lw = np.log(omega)
    smooth = [np.where(rel, dk, np.exp(np.interp(lw, lw[rel], np.log(dk[rel])))) for dk in d]
    zero = [None if yk is None else np.where(rel, yk, 0.0) for yk in y]
    cap = _cap(mu_upper, level)
    ok = rel | (_lmi_value(Nw, structure, smooth, zero, cap) <= 1.0)
    return ([np.where(ok, a, b) for a, b in zip(smooth, d)],
            [None if yk is None else np.where(ok, a, yk) for a, yk in zip(zero, y)])


def scaling_targets(Nw: np.ndarray, omega: np.ndarray, structure: BlockStructure,
                    mu: MuResult, level: float, previous=None,
                    overrelax: float = 0.0) -> ScalingTargets:
    """Targets for the rational fit from mussv's result ``mu`` for the current best
    controller (closed-loop response ``Nw`` on ``omega``), at the level ``level``.

    ``previous`` (the :class:`ScalingFit` that produced that controller) and ``overrelax``
    (alpha >= 0) move the D targets further along the last change,
    ``log d_t = log d + alpha (log d - log |D_prev|)`` (capped at a factor 10): D-K iterations
    creep along flat valleys, and this over-relaxation takes larger steps there (a rejected
    step is undone by the caller). Scalings far below the peak are cleaned (:func:`_clean`),
    and the G data shrunk where the bound has slack (:func:`_g_band`).
    """
    d, g = _block_values(structure, mu.scalings)
    if previous is not None and overrelax > 0:
        prev = previous.magnitudes(omega)
        d = [dk * np.exp(np.clip(overrelax * (np.log(dk) - np.log(pk)), -_EXTRAPOLATION_CAP,
                                 _EXTRAPOLATION_CAP)) for dk, pk in zip(d, prev)]
    d[-1] = np.ones(omega.size)
    y = [None if gk is None else gk / dk ** 2 for gk, dk in zip(g, d)]
    upper = np.asarray(mu.upper, float)
    d, y = _clean(Nw, omega, structure, d, y, upper, level)
    if previous is not None and structure.has_real:
        cap = _cap(upper, level)
        ref_y = [np.zeros(omega.size) if v is None and yk is not None else v
                 for v, yk in zip(previous.g_values(omega), y)]
        d, y = _toward(Nw, structure, d, y, previous.magnitudes(omega), ref_y, cap)
    y, band = _g_band(Nw, structure, d, y, upper, level)
    rho = certified_level(Nw, structure, d, y) / level
    return ScalingTargets(omega, tuple(d), tuple(y), float(level), rho, upper / level, band)


# ---------------------------------------------------------------------------------------------
# fits of automatically chosen order
# ---------------------------------------------------------------------------------------------

def _tolerated(rho_of, steps, limit) -> np.ndarray:
    """Largest step of ``steps`` (increasing) up to which ``rho_of(+-step) <= limit``."""
    out = np.zeros(limit.size)
    alive = np.ones(limit.size, bool)
    for t in steps:
        ok = alive & (np.maximum(rho_of(t), rho_of(-t)) <= limit)
        out[ok] = t
        alive = ok
    return out


def _residual_weights(tolerance: np.ndarray) -> np.ndarray:
    w = 1.0 / np.maximum(tolerance, 0.5 * _STEPS[0])
    return np.maximum(w / np.max(w), _WEIGHT_FLOOR)


def _fit_weights(Nw, structure: BlockStructure, targets: ScalingTargets, tol: float):
    """Residual weights of every block's D fit and G fit: the inverse of the error each
    scaling tolerates at each frequency before the certified level exceeds the target by
    more than ``tol`` (log-error steps of ``log d_k``; steps of ``y_k`` in units of
    ``(level + |y_k|) / 2``), for D at least ``mu / peak`` (the frequencies near the peak).
    The bound is far from quadratic in the scalings (at some frequencies a factor 2 changes
    nothing and a factor 100 everything), so the tolerance is measured on a ladder of steps
    rather than by a derivative."""
    d, y, rho, level = list(targets.d), list(targets.y), targets.rho, targets.level
    limit = rho + tol

    def with_d(k, t):
        return certified_level(Nw, structure, [dk * np.exp(t) if i == k else dk
                                               for i, dk in enumerate(d)], y) / level

    def with_y(k, t, unit):
        return certified_level(Nw, structure, d, [yk + t * unit if i == k else yk
                                                  for i, yk in enumerate(y)]) / level

    near = np.maximum(targets.mu / np.max(targets.mu), _WEIGHT_FLOOR)
    wd, wg = [], []
    for k in range(len(structure)):
        tau = _tolerated(lambda t, k=k: with_d(k, t), _STEPS, limit)
        wd.append(np.maximum(_residual_weights(tau), near))
        if y[k] is None:
            wg.append(None)
            continue
        unit = 0.5 * (level + np.abs(y[k]))
        tau = _tolerated(lambda t, k=k, unit=unit: with_y(k, t, unit), _STEPS, limit)
        wg.append(_residual_weights(np.maximum(tau, 0.5 * _STEPS[0]) * unit))
    return wd, wg


def _degenerate_safe(fit, n: int):
    """``fit(n)``, or the highest lower order the data support (data that a lower order
    already fits exactly make the least-squares problem of order ``n`` rank deficient)."""
    order = n
    while True:
        try:
            return fit(order)
        except DataError:
            if order == 0:
                raise
            order -= 1


def _fit_order(targets: ScalingTargets, structure, completed, n: int, n_g: int, weights, Nw,
               tol: float, check):
    """Fits of D order ``n`` (and F order ``n_g``) and their error (on the grid, and on the
    ``check`` grid: nowhere above the targets' peak)."""
    w = targets.omega
    last = len(structure) - 1
    wd, wg = weights
    roots = _root_band(targets)
    dfits = tuple(None if k == last else _degenerate_safe(
        lambda order, k=k: fit_minimum_phase(w, targets.d[k], order, wd[k],
                                             completed=completed[k], band=roots), n)
        for k in range(len(structure)))
    mags = [np.ones(w.size) if f is None else np.abs(f.response(w)) for f in dfits]
    ffits, ys = [], []
    for yk, dk, dm, gw, band in zip(targets.y, targets.d, mags, wg, targets.band):
        if yk is None:
            ffits.append(None)
            ys.append(None)
            continue
        yk = yk * (dk / dm) ** 2                     # the same G with the fitted |D|
        gw = gw / (1.0 + band ** 2)
        fit = _degenerate_safe(lambda order, yk=yk, gw=gw: fit_imaginary_part(
            w, yk / 2.0, order, gw, band=roots), n_g)
        if np.max(np.abs(fit.response(w).imag)) <= _NEGLIGIBLE_G * targets.level:
            # G numerically zero: no factor (its mirror modes would be unobservable)
            fit = PoleResidueFit(np.zeros(0, complex), np.zeros(0))
        ffits.append(fit)
    return _assess(tuple(dfits), tuple(ffits), targets, structure, Nw, check)


def _root_band(targets: ScalingTargets) -> tuple[float, float]:
    """Admissible moduli of the fitted roots: within ``RANGE_MARGIN`` of the frequencies where
    mu is at least ``_RELEVANT`` of the level. Elsewhere the targets are flat (:func:`_clean`)
    and a root there only fits noise - and a root near the slowest plant modes (shifted
    integrators) or ``s = 0`` makes the scaled plant violate the H-infinity assumptions."""
    w = targets.omega
    rel = w[targets.mu >= _RELEVANT]
    if rel.size == 0:
        return root_band(w)
    return root_band(w, (rel[0] / RANGE_MARGIN, rel[-1] * RANGE_MARGIN))


def _assess(dfits, ffits, targets: ScalingTargets, structure, Nw, check) -> ScalingFit:
    """The :class:`ScalingFit` of given rational scalings: certified level, error and peak
    (on the grid and the ``check`` grid)."""
    w = targets.omega
    mags = [np.ones(w.size) if f is None else np.abs(f.response(w)) for f in dfits]
    ys = [None if f is None else 2.0 * f.response(w).imag for f in ffits]
    rho = certified_level(Nw, structure, mags, ys) / targets.level
    error = float(max(np.max(rho - targets.rho), 0.0))
    peak = float(np.max(rho))
    if check is not None:
        wc, Nc = check
        magc = [np.ones(wc.size) if f is None else np.abs(f.response(wc)) for f in dfits]
        yc = [None if f is None else 2.0 * f.response(wc).imag for f in ffits]
        peak = max(peak, float(np.max(certified_level(Nc, structure, magc, yc))) / targets.level)
        error = max(error, peak - float(np.max(targets.rho)))
    g_orders = tuple(f.order for f in ffits if f is not None)
    orders = tuple(0 if f is None else f.order for f in dfits)
    return ScalingFit(dfits, tuple(ffits), orders, g_orders, error, rho, peak)


def fit_scalings(Nw: np.ndarray, structure: BlockStructure, targets: ScalingTargets, *,
                 max_order: int, max_g_order: int, tol: float, min_order: int = 0,
                 check=None) -> ScalingFit:
    """Rational scalings of the smallest common order ``min_order <= n <= max_order`` whose
    certified level is within ``tol`` of the targets' (module docstring); the G order is
    ``min(n, max_g_order)``. ``check = (omega_c, N(j omega_c))``: a denser, wider grid on
    which the fitted level must not exceed the targets' peak by more than ``tol`` either (a
    fit is controlled only where it was fitted; the K-step sees all frequencies). Without
    success the best fit found is returned (and logged)."""
    w = targets.omega
    weights = _fit_weights(Nw, structure, targets, tol)
    completed = [None if k == len(structure) - 1 else minimum_phase_response(w, targets.d[k])
                 for k in range(len(structure))]
    best = low = None
    for n in range(min_order, max_order + 1):
        wd, wg = weights
        for _ in range(_REWEIGHT_ROUNDS if structure.has_real else 1):
            fit = _fit_order(targets, structure, completed, n, min(n, max_g_order), (wd, wg),
                             Nw, tol, check)
            if best is None or fit.error < best.error:
                best = fit
            if n <= _REFINE_ORDER and (low is None or fit.peak < low.peak):
                low = fit
            if fit.error <= tol:
                return fit
            # Lawson-type reweighting towards the minimax criterion: more weight where the
            # fitted bound exceeds the target
            excess = 1.0 + np.maximum(fit.rho - targets.rho - tol, 0.0) / tol
            wd = [w_ * excess for w_ in wd]
            wg = [None if w_ is None else w_ * excess for w_ in wg]
    if structure.has_real:
        best = _refined(Nw, structure, targets, best if low is None else low, best, check)
    log.info("musyn: scalings fitted to %.3g (> fit_tol %g) at the order cap %d; the best fit "
             "found (order %d) is used - raise max_order for a closer fit", best.error, tol,
             max_order, max(best.orders))
    return best


def _refined(Nw, structure, targets: ScalingTargets, start: ScalingFit, best: ScalingFit,
             check) -> ScalingFit:
    """Mixed structures whose targets do not fit (the optimal D,G scalings are not unique):
    ``start`` (the best fit of order <= ``_REFINE_ORDER``: few parameters, a fast and
    reliable search) refined on the bound (:mod:`.dscale_refine`) on the grid and the check
    grid beyond it; the result if its peak is below ``best``'s, else ``best``."""
    w = targets.omega
    grids = [(w, Nw)]
    if check is not None:
        out = (check[0] < w[0]) | (check[0] > w[-1])
        grids.append((check[0][out], check[1][out]))
    dfits, ffits = refine(start.d, start.f, grids, targets.level, _root_band(targets),
                          lambda N, mags, ys: certified_level(N, structure, mags, ys))
    refined = _assess(tuple(dfits), tuple(ffits), targets, structure, Nw, check)
    if refined.peak >= best.peak:
        return best
    log.info("musyn: scalings refined on the bound: peak %.4g -> %.4g (relative to the level; "
             "targets %.4g)", best.peak, refined.peak, float(np.max(targets.rho)))
    return refined


# ---------------------------------------------------------------------------------------------
# the scaled generalised plant
# ---------------------------------------------------------------------------------------------

def _static(D) -> ct.StateSpace:
    D = np.atleast_2d(np.asarray(D, float))
    return ct.ss(np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0)), D)


def _balanced(A, B, C, D) -> ct.StateSpace:
    """State-space with the system matrix balanced (SLICOT TB01ID): the scaled plant mixes
    time constants over many decades (weights with near-integrators, D scalings spanning the
    grid), and SB10FD's Riccati solutions fail numerically on the unbalanced form at levels
    that are feasible."""
    from slycot import tb01id

    if A.shape[0] == 0:
        return ct.ss(A, B, C, D)
    _, A, B, C, _ = tb01id(A.shape[0], B.shape[1], C.shape[0], 0.0, A.copy(), B.copy(),
                           C.copy(), job="A")
    return ct.ss(A, B, C, D)


def _inverse(sys: ct.StateSpace) -> ct.StateSpace:
    """Inverse of a biproper SISO system (stable: the fits are minimum phase)."""
    A, B, C, D = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D))
    Di = 1.0 / D[0, 0]
    return ct.ss(A - B @ C * Di, B * Di, -C * Di, [[Di]])


def _g_factor(fit: PoleResidueFit, beta: float):
    """Arrays of the stable inner column ``[M_G; N_G]`` of ``Phi = (F(s) - F(-s)) / beta``
    (normalised coprime factors, module docstring step 2)."""
    F = fit.system()
    A, B, C = (np.asarray(x, float) for x in (F.A, F.B, F.C))
    n = A.shape[0]
    # F(s) - F(-s): F(-s) = -C (sI + A)^-1 B + D
    Ap = np.block([[A, np.zeros((n, n))], [np.zeros((n, n)), -A]])
    Bp = np.vstack([B, B])
    Cp = np.hstack([C, C]) / beta
    Am, Bm, Cm, Dm = _left_ncf(Ap, Bp, Cp, np.zeros((1, 1)))   # [N M], SISO: a column too
    # transpose the 1x2 row [N M] into the 2x1 column [M; N]
    return Am.T, Cm.T, Bm.T[::-1], Dm.T[::-1]


class ScaledPlant:
    """The scaled generalised plant ``P_D`` (D-K) or ``P_DG(beta)`` (D,G-K), module docstring.

    The beta-independent part (D scalings around P) is built once; :meth:`at` adds the G
    factors of a given level.
    """

    def __init__(self, P: ct.StateSpace, nmeas: int, ncon: int, structure: BlockStructure,
                 fit: ScalingFit):
        self.structure, self.fit = structure, fit
        self.nmeas, self.ncon = nmeas, ncon
        n, m = structure.m_shape
        self.n, self.m = n, m
        self.real = [k for k, b in enumerate(structure) if b.kind == "real"
                     and fit.f[k] is not None and fit.f[k].order > 0]
        nu_g = n if self.real else 0
        dl, dri = [], []
        for b, dfit in zip(structure, fit.d):
            D = _static([[1.0]]) if dfit is None else dfit.system()
            dl += [D] * b.cols
            dri += [_inverse(D)] * b.rows
        eye = [_static(np.eye(nmeas))] + ([_static(np.eye(nu_g))] if nu_g else [])
        left = ct.append(*dl, *eye)
        right = ct.append(*dri, _static(np.eye(ncon)), *eye[1:])
        mid = ct.append(P, *eye[1:]) if nu_g else P
        self.core = ct.series(right, mid, left)     # [w; u; nu] -> [D_l z; y; nu]

    def at(self, beta: float) -> ct.StateSpace:
        """``P_DG(beta)`` (``P_D`` scaled by ``1/beta`` on z without real blocks)."""
        n, m, nm, nc = self.n, self.m, self.nmeas, self.ncon
        A, B, C, D = (np.asarray(x, float) for x in (self.core.A, self.core.B, self.core.C,
                                                     self.core.D))
        nu = n if self.real else 0
        out = np.zeros((n + nm, n + nm + nu))                  # [z/beta - nu; y]
        out[:n, :n] = np.eye(n) / beta
        out[n:, n:n + nm] = np.eye(nm)
        if nu:
            out[:n, n + nm:] = -np.eye(n)
        C, D = out @ C, out @ D
        if not self.real:
            return _balanced(A, B, C, D)
        Ag, Bg, Cg, Dg = self._g_column(beta)                 # w' -> [w (m); nu (n)]
        ng = Ag.shape[0]
        # inputs of core: [w (m); u (nc); nu (n)]; driven by [w'; u]
        Cw, Dw = np.vstack([Cg[:m], np.zeros((nc, ng)), Cg[m:]]), np.zeros((m + nc + n, m + nc))
        Dw[:m, :m], Dw[m:m + nc, m:], Dw[m + nc:, :m] = Dg[:m], np.eye(nc), Dg[m:]
        Bw = np.hstack([Bg, np.zeros((ng, nc))])
        As = np.block([[Ag, np.zeros((ng, A.shape[0]))], [B @ Cw, A]])
        Bs = np.vstack([Bw, B @ Dw])
        Cs = np.hstack([D @ Cw, C])
        return _balanced(As, Bs, Cs, D @ Dw)

    def _g_column(self, beta: float):
        """Block-diagonal ``w' -> [M_G w'; N_G w']`` over all columns (identity and zero on
        the columns of complex blocks)."""
        n, m = self.n, self.m
        zsl, wsl = _layout(self.structure)
        parts, Dg = [], np.zeros((m + n, m))
        Dg[:m, :m] = np.eye(m)
        for k in self.real:
            a, b, c, d = _g_factor(self.fit.f[k], beta)
            for i in range(self.structure[k].rows):
                col, row = wsl[k].start + i, zsl[k].start + i
                parts.append((a, b, c, d, col, row))
                Dg[col, col], Dg[m + row, col] = d[0, 0], d[1, 0]
        ng = sum(p[0].shape[0] for p in parts)
        Ag, Bg, Cg = np.zeros((ng, ng)), np.zeros((ng, m)), np.zeros((m + n, ng))
        i = 0
        for a, b, c, _, col, row in parts:
            k = a.shape[0]
            Ag[i:i + k, i:i + k] = a
            Bg[i:i + k, col] = b[:, 0]
            Cg[col, i:i + k], Cg[m + row, i:i + k] = c[0], c[1]
            i += k
        return Ag, Bg, Cg, Dg
