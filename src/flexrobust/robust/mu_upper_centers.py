"""Upper bound of the structured singular value with repeated real scalar blocks: the D,G bound as
a generalized eigenvalue problem, solved by path following on the analytic centres (a method of
centres with a predictor).

The bound (Fan, Tits & Doyle 1991, IEEE TAC 36(1), Thm. 4.1; :mod:`.mu_upper_dg` states it):
``mu(M) <= beta`` if for some structured ``x = (P, G)``, ``P >= 0``,

    beta^2 B(x) - A(x) >= 0,   B(x) = P_r,   A(x) = M^H P_l M + j (Ghat M - M^H Ghat^H).   (FTD)

Both ``A`` and ``B`` are linear in ``x``, so the optimal ``beta^2`` is the generalized eigenvalue
problem (GEVP) ``lambda* = min_x lambda_max(A(x), B(x))``, quasi-convex with convex sublevel sets.

Why not the smoothed Newton method of :mod:`.mu_upper_dg`: with repeated real blocks the optimal
``P`` is often singular on a real block (the parameter is switched off in some directions). In the
logarithmic coordinates of that method such an optimum lies at infinity and is reached only
asymptotically, and its smoothing-based optimality estimate fails there. In the affine coordinates
used here it is a boundary point of the cone ``P >= 0`` at finite distance, which a barrier method
approaches at a fixed rate per decade of its barrier parameter.

Method (Boyd & El Ghaoui 1993, "Method of centers for minimizing generalized eigenvalues", Linear
Algebra Appl. 188: analytic centres of the sublevel sets; the predictor, the normalisation and the
stopping rule are ours). For a level ``lambda`` above the optimum the set

    C(lambda) = {x : F(x) = lambda B(x) - A(x) > 0,  P_k(x) > 0,  n'x = 1}

is convex; its analytic centre minimises ``phi = -log det F - sum_k log det P_k`` (self-concordant),
and the centres converge to an optimal ``x`` as ``lambda`` decreases to ``lambda*``. Each point
keeps a level and an iterate near its centre:

1. corrector: Newton steps on ``phi`` at a fixed level with a backtracking line search;
2. at a centre, with ``mu = 1 / tr(F^-1 B)`` and ``W = mu F^-1`` (so ``tr(W B) = 1``), the
   normalisation is reset to ``n_i = tr(W B_i)``. The homogeneity of ``phi`` then gives, on the
   exact centre, ``Z_k - lambda W_k - S_k = -(m + q) mu W_k`` for every block (``Z = M W M^H``,
   ``S_k = mu P_k^-1 >= 0``, ``q = sum_k dim P_k``): W is Lagrange-dual feasible for the level
   ``lambda - (m + q) mu`` - the duality-gap estimate of the path;
3. predictor: the tangent ``dx/dlambda`` of the path of centres (implicit function theorem on the
   centring equations) and ``d mu/d lambda`` give the level that reduces ``mu`` by ``KAPPA``; the
   step is halved until the predicted point is strictly inside, and the level is kept a fraction
   ``SIGMA`` of the old distance above the predicted point's own generalized eigenvalue.

Certificate: the returned bound is the exact ``lambda_max(A, B)`` at the best point found
(recomputed from the returned scalings). The reported gap is ``sqrt(upper^2 / lambda_low) - 1``
with ``lambda_low`` the larger of the path estimate (step 2) and the rigorous Lagrange-dual bound
``min_k lambda_min(W_k^-1 Z_k)`` of ``W`` projected onto the G-condition ``tr(W A_i) = 0``
(:func:`.mu_upper_dg.dual_level`; rigorous, but weak where ``W`` has tiny eigenvalues).

Everything is computed in the frame of the current scalings (``X = D_l M D_r^-1``, so ``B = I``,
``A = H`` and the eigenvectors of ``H`` diagonalise ``F``), which keeps the computation well
conditioned as ``P`` approaches the boundary; steps move the frame by ``D <- (I + E)^(1/2) D``.
The derivative pieces are those of :mod:`.mu_upper_dg`.
"""

from __future__ import annotations

import numpy as np

from .mu_layout import MuLayout
from .mu_upper_dg import (DGBound, Frame, apply_step, d_pieces, finish, g_pieces, herm,
                          initial_frame, rdot, scalings_from_osborne, step_matrices)

__all__ = ["centers_upper_bound"]

KAPPA = 10.0            # reduction of mu per predictor step
DEC_CENTRE = 0.2        # Newton decrement below which a point counts as centred
DEC_FINAL = 1e-3        # ... and for accepting its lower estimate as a stopping certificate
REFINE_MAX = 4          # corrector steps at most spent on reaching DEC_FINAL
RHO_MAX = 4.0           # normalisation mismatch beyond which a centre is re-centred first
COND_MAX = 1e8          # largest condition number of the scalings relative to the start
SIGMA = 0.1             # level kept this fraction of the old distance above the predicted point
MARGIN_COLD = 0.1       # first level above the starting bound (relative), from Osborne
MARGIN_WARM = 0.01      # the same from a warm start
RIDGE = 1e-12           # regularisation of the G part of the Newton system (flat directions)
ARMIJO = 1e-4
LS_TRIALS = 30
PRED_TRIALS = 12


# ---------------------------------------------------------------------------------------------
# constants of the barrier
# ---------------------------------------------------------------------------------------------

class _Barrier:
    """The log-det barrier of the blocks of ``P`` at the frame point (``P_k = I``): gradient
    ``-tr(E_i)`` and Hessian ``tr(E_i E_j)`` of ``-sum log det(I + E_k)``, and
    ``q = sum_k dim P_k`` (one per full block: ``P_k = p_k I``, barrier ``-log p_k``)."""

    def __init__(self, layout: MuLayout):
        p = layout.n_params
        self.grad, self.hess = np.zeros(p), np.zeros(p)
        self.q = 0
        for g in layout.groups:
            for b in range(g.n_blocks):
                o = g.d_offset + b * g.n_params
                if g.kind == "full":
                    self.grad[o], self.hess[o] = -1.0, 1.0
                    self.q += 1
                else:
                    r = g.rows
                    self.grad[o:o + r], self.hess[o:o + r] = -1.0, 1.0
                    self.hess[o + r:o + r * r] = 2.0
                    self.q += r

    @staticmethod
    def normalisation(layout: MuLayout, wref):
        """``n_i = tr(W_ref B_i)``: the normalisation ``n'x = 1`` in frame coordinates for a
        reference ``W_ref`` (nw, m, m) given in the frame."""
        nw = wref.shape[0]
        out = np.zeros((nw, layout.n_params))
        for g in layout.groups:
            Wb = wref[:, g.wcols[:, :, None], g.wcols[:, None, :]]       # (nw, nb, r, r)
            if g.kind == "full":
                val = np.trace(Wb, axis1=2, axis2=3).real[:, :, None]
            else:
                val = np.einsum("wbij,pji->wbp", Wb, g.basis_w).real
            out[:, g.d_offset:g.d_offset + g.n_blocks * g.n_params] = val.reshape(nw, -1)
        return out

    def value(self, layout: MuLayout, y):
        """``-sum log det(I + E_k(y))`` per point; inf outside the cone."""
        nw = y.shape[0]
        out = np.zeros(nw)
        for g in layout.groups:
            c = y[:, g.d_offset:g.d_offset + g.n_blocks * g.n_params].reshape(
                nw, g.n_blocks, g.n_params)
            if g.kind == "full":
                ev = 1.0 + c[:, :, 0]
            else:
                ev = np.linalg.eigvalsh(np.eye(g.rows) + np.einsum("wbp,pij->wbij", c, g.basis_w))
                ev = ev.reshape(nw, -1)
            ok = (ev > 0).all(axis=1)
            out += np.where(ok, -np.log(np.where(ev > 0, ev, 1.0)).sum(axis=1), np.inf)
        return out


# ---------------------------------------------------------------------------------------------
# the centring problem at the frame point
# ---------------------------------------------------------------------------------------------

class _Local:
    """Derivatives of ``phi`` at the frame point (``y = 0``) for the points of a batch.

    In the eigenbasis ``V`` of ``H``: ``Ah_i = V^H (lambda B_i - A_i) V`` (so ``V^H F(y) V =
    diag(lambda - lam) + sum_i y_i Ah_i``), ``Bh_i = V^H B_i V``, ``Ch_i = V^H A_i V``;
    ``r = 1 / (lambda - lam)`` are the eigenvalues of ``F^-1``."""

    def __init__(self, layout: MuLayout, fr: Frame, level, bar: _Barrier, nvec):
        nw = level.size
        Y = fr.X @ fr.V
        Us, Vs = [], []
        for g in layout.groups:
            U, Vt, _ = d_pieces(g, Y, fr.V)
            Us.append(U), Vs.append(Vt)
        Bh = np.concatenate(Vs, axis=1)
        Ch = np.concatenate(Us, axis=1)
        self.K = None
        if layout.mixed:
            self.K = np.concatenate([g_pieces(g, Y, fr.V) for g in layout.real_groups], axis=1)
            Ch = np.concatenate([Ch, self.K], axis=1)
        nd = layout.n_d
        self.Bh, self.Ch, self.Y, self.lam, self.V = Bh, Ch, Y, fr.lam, fr.V
        self.Ah = -Ch
        self.Ah[:, :nd] += level[:, None, None, None] * Bh
        r = 1.0 / (level[:, None] - fr.lam)
        self.r = r
        dA = np.einsum("wpaa->wpa", self.Ah).real
        dB = np.zeros_like(dA)
        dB[:, :nd] = np.einsum("wpaa->wpa", Bh).real
        self.grad = -np.einsum("wpa,wa->wp", dA, r) + bar.grad
        hess = rdot(self.Ah, (r[:, :, None] * r[:, None, :])[:, None] * self.Ah)
        hess[:, np.arange(nd), np.arange(nd)] += bar.hess[:nd]
        dgdl = np.einsum("wpa,wa->wp", dA, r * r) - np.einsum("wpa,wa->wp", dB, r)
        self.mu = 1.0 / r.sum(axis=1)
        self.W = (fr.V * (self.mu[:, None] * r)[:, None, :]) @ herm(fr.V)     # mu F^-1
        self.n_new = np.einsum("wpa,wa->wp", dB, self.mu[:, None] * r)
        self.dh_dl = -(r * r).sum(axis=1)
        self.dgdl = dgdl
        self.finite = np.isfinite(hess).all(axis=(1, 2)) & np.isfinite(self.grad).all(axis=1)
        hess = np.where(self.finite[:, None, None], hess, np.eye(hess.shape[1]))
        if layout.mixed:                          # flat G directions (D ones have the barrier)
            ig = np.arange(nd, hess.shape[1])
            top = np.abs(hess[:, ig, ig]).max(axis=1)
            hess[:, ig, ig] += RIDGE * top[:, None] + 1e-300
        rhs = np.stack([-self.grad, nvec, -dgdl, self.n_new], axis=2)
        rhs = np.where(self.finite[:, None, None], rhs, 0.0)
        sol = np.linalg.solve(hess, rhs)
        self.step = _constrained(sol[:, :, 0], sol[:, :, 1], nvec)
        self.dec = np.sqrt(np.maximum(-(self.grad * self.step).sum(axis=1), 0.0))
        self.tangent = _constrained(sol[:, :, 2], sol[:, :, 3], self.n_new)

    def take(self, idx):
        out = object.__new__(_Local)
        for k, v in self.__dict__.items():
            out.__dict__[k] = None if v is None else v[idx]
        return out

    def phi(self, layout: MuLayout, bar: _Barrier, level, y):
        """The barrier at the trial steps ``y`` (inf outside the domain)."""
        F = np.einsum("wp,wpab->wab", y, self.Ah)
        F[:, np.arange(F.shape[1]), np.arange(F.shape[1])] += level[:, None] - self.lam
        return _logdet_barrier(F) + bar.value(layout, y)

    def top_eigenvalue(self, layout: MuLayout, y):
        """``lambda_max(A(y), B(y))`` of the pencil at the trial steps (inf where B(y) is not
        positive definite)."""
        nd = layout.n_d
        A = np.einsum("wp,wpab->wab", y, self.Ch)
        A[:, np.arange(A.shape[1]), np.arange(A.shape[1])] += self.lam
        B = np.einsum("wp,wpab->wab", y[:, :nd], self.Bh)
        B[:, np.arange(B.shape[1]), np.arange(B.shape[1])] += 1.0
        out = np.full(y.shape[0], np.inf)
        ok = np.linalg.eigvalsh(B)[:, 0] > 0
        if ok.any():
            L = np.linalg.inv(np.linalg.cholesky(B[ok]))
            out[ok] = np.linalg.eigvalsh(L @ A[ok] @ herm(L))[:, -1]
        return out


def _constrained(a, b, n):
    """``a - b (n'a)/(n'b)``: the solution of the Newton system on ``n'y = 0``, from
    ``H a = rhs`` and ``H b = n``."""
    nb = (n * b).sum(axis=1)
    return a - b * ((n * a).sum(axis=1) / np.where(np.abs(nb) > 1e-300, nb, 1e-300))[:, None]


def _logdet_barrier(F):
    """``-log det F`` per matrix (inf where F is not positive definite)."""
    ok = np.linalg.eigvalsh(F)[:, 0] > 0
    out = np.full(F.shape[0], np.inf)
    if ok.any():
        L = np.linalg.cholesky(F[ok])
        out[ok] = -2.0 * np.log(np.abs(np.diagonal(L, axis1=1, axis2=2))).sum(axis=1)
    return out


def _affine_pair(lam):
    """``(1 + l)^(1/2)`` and its inverse: the affine update ``P <- D^H (I + E) D``."""
    s = np.sqrt(1.0 + lam)
    return s, 1.0 / s


# ---------------------------------------------------------------------------------------------
# certificate
# ---------------------------------------------------------------------------------------------

def _path_lower(layout: MuLayout, loc: _Local, bar: _Barrier, level, wref):
    """Lower estimate of ``lambda*`` at centred points (module docstring, step 2), and the
    mismatch ``rho = max_k lambda_max(W_k^-1 W_ref,k) / tr(W_ref)`` of the normalisation.

    On the exact centre for the normalisation ``n_i = tr(W_ref B_i)`` the centring equations and
    the homogeneity of ``phi`` give, per block, ``Z_k - lambda W_k - S_k = -c W_ref,k`` with
    ``c = (m + q) mu / tr(W_ref)`` and ``S_k = mu I`` (the frame has ``P = I``, ``tr W = 1``),
    and the G part gives the G-condition ``tr(W A_i) = 0``; so ``W = mu F^-1`` is Lagrange-dual
    feasible for every level ``lambda'`` with ``(lambda - lambda') W_k >= c W_ref,k - S_k``
    (traces for full blocks). The largest such ``lambda'`` is returned: exact on the path, an
    estimate near it; it is close to ``lambda - (m + q) mu`` when ``rho`` is near one."""
    w = loc.mu[:, None] * loc.r
    W = (loc.V * w[:, None, :]) @ herm(loc.V)
    trr = np.trace(wref, axis1=1, axis2=2).real
    c = (layout.m + bar.q) * loc.mu / trr
    out = np.array(level, float)
    rho = np.zeros(level.size)
    for g in layout.groups:
        sel = (slice(None), g.wcols[:, :, None], g.wcols[:, None, :])
        Wk, Rk = W[sel], wref[sel]                                     # (nw, nb, r, r)
        if g.kind == "full":
            trw, trk = np.trace(Wk, axis1=2, axis2=3).real, np.trace(Rk, axis1=2, axis2=3).real
            drop = (c[:, None] * trk - loc.mu[:, None]) / trw
            ratio = trk / trw
        else:
            L = np.linalg.inv(np.linalg.cholesky(Wk))
            LRL = L @ Rk @ herm(L)
            drop = np.linalg.eigvalsh(c[:, None, None, None] * LRL
                                      - loc.mu[:, None, None, None] * (L @ herm(L)))[..., -1]
            ratio = np.linalg.eigvalsh(LRL)[..., -1]
        out = np.minimum(out, level - np.maximum(drop, 0.0).max(axis=1))
        rho = np.maximum(rho, ratio.max(axis=1) / trr)
    return out, rho


# ---------------------------------------------------------------------------------------------
# driver
# ---------------------------------------------------------------------------------------------

def _relative_gap(top, low):
    """``sqrt(top / low) - 1`` (bounds of beta^2), inf where ``low`` is not positive."""
    ok = low > 0
    ratio = np.maximum(top, 0.0) / np.where(ok, low, 1.0)
    return np.where(ok, np.sqrt(ratio) - 1.0, np.inf)


class _Path:
    """Per-point state of the path following: frame, level, normalisation, best point, gap."""

    def __init__(self, layout: MuLayout, M, start, tol, target):
        nw = M.shape[0]
        self.fr = initial_frame(M, *(start if start is not None else
                                     scalings_from_osborne(layout, M)))
        top = self.fr.lam[:, -1]
        margin = MARGIN_COLD if start is None else MARGIN_WARM
        self.level = top + margin * np.abs(top) + 1e-300
        self.bar = _Barrier(layout)
        self.wref = np.tile(np.eye(layout.m, dtype=complex), (nw, 1, 1))
        self.dr_start_inv = np.linalg.inv(self.fr.Dr)
        self.best = self.fr.take(np.arange(nw))
        self.best_lam = top.copy()
        self.low = np.full(nw, -np.inf)
        self.gap = np.full(nw, np.inf)
        self.converged = np.zeros(nw, bool)
        self.floor = (tol * np.sqrt(np.maximum(top, 0.0))) ** 2
        self.target = None if target is None else np.asarray(target, float) ** 2
        self.active = np.ones(nw, bool)
        self.refines = np.zeros(nw, int)
        self.renormed = np.zeros(nw, bool)
        self._settle(np.arange(nw), tol)

    def _settle(self, idx, tol):
        """Stop the points of ``idx`` that are done: bound zero (mu = 0 certified), converged,
        below the absolute floor, or decided against the target."""
        top = self.best_lam[idx]
        gap = np.where(top <= 0, 0.0, np.maximum(_relative_gap(top, self.low[idx]), 0.0))
        self.gap[idx] = gap
        done = (gap <= tol) | (top <= self.floor[idx])
        self.converged[idx] |= done
        if self.target is not None:
            decided = (top < self.target[idx]) | (low > self.target[idx])
            self.converged[idx] |= decided
            done |= decided
        self.active[idx] &= ~done

    def decisive(self, idx, est, tol):
        """Would the lower estimate ``est`` end the points of ``idx`` (gap below tol, or the
        target decided)? Such estimates are accepted only from tightly centred points."""
        out = _relative_gap(self.best_lam[idx], est) <= tol
        if self.target is not None:
            out |= est > self.target[idx]
        return out

    def move(self, layout: MuLayout, idx, step):
        """Move the frames of ``idx`` by the affine steps; the reference dual of the
        normalisation moves with them (``W_ref <- T W_ref T^H``, ``T = (I + E_r)^(1/2)``, so that
        the normalisation stays the same functional of the scalings)."""
        mats = step_matrices(layout, step, _affine_pair)
        eR = mats[2]
        self.wref[idx] = eR @ self.wref[idx] @ herm(eR)
        self.record(idx, apply_step(self.fr.take(idx), mats))

    def record(self, idx, new: Frame):
        """Frames after a step: the best point, levels kept above the new eigenvalue. A point
        whose scalings have become ill-conditioned relative to its start (``cond(T) >
        COND_MAX``, ``T = D_r D_r,start^-1``: the certificate would no longer be evaluable to
        working accuracy) stops at its best well-conditioned point."""
        sv = np.linalg.svd(new.Dr @ self.dr_start_inv[idx], compute_uv=False)
        fine = sv[:, -1] * COND_MAX > sv[:, 0]
        self.active[idx[~fine]] = False
        self.fr.put(idx, new)
        top = new.lam[:, -1]
        better = fine & (top < self.best_lam[idx])
        self.best_lam[idx[better]] = top[better]
        self.best.put(idx[better], new.take(better))
        lev = self.level[idx]
        self.level[idx] = np.where(lev > top, lev, top + 1e-9 * np.abs(top) + 1e-300)


def _corrector(layout, path: _Path, idx, loc: _Local):
    """Newton steps on phi with a line search: backtracking until the Armijo condition holds;
    where the full step is accepted, doubling while phi keeps decreasing (the centre can lie
    orders of magnitude away along a block's scale, which plain Newton steps on the log-det
    barrier cover by doubling P once per iteration). Returns the points whose search failed."""
    level = path.level[idx]
    f0 = loc.phi(layout, path.bar, level, np.zeros_like(loc.step))
    alpha = np.ones(idx.size)
    fa = np.full(idx.size, np.inf)
    pend = np.arange(idx.size)
    for _ in range(LS_TRIALS):
        f = loc.take(pend).phi(layout, path.bar, level[pend], alpha[pend, None] * loc.step[pend])
        good = f <= f0[pend] - ARMIJO * alpha[pend] * loc.dec[pend] ** 2
        fa[pend[good]] = f[good]
        pend = pend[~good]
        if pend.size == 0:
            break
        alpha[pend] *= 0.5
    ok = np.isfinite(fa)
    grow = np.flatnonzero(ok & (alpha == 1.0))
    for _ in range(LS_TRIALS):
        if grow.size == 0:
            break
        trial = 2.0 * alpha[grow]
        f = loc.take(grow).phi(layout, path.bar, level[grow], trial[:, None] * loc.step[grow])
        better = f < fa[grow]
        alpha[grow[better]], fa[grow[better]] = trial[better], f[better]
        grow = grow[better]
    go = np.flatnonzero(ok)
    if go.size:
        path.move(layout, idx[go], alpha[go, None] * loc.step[go])
    return idx[~ok]


def _predictor(layout, path: _Path, idx, loc: _Local, est):
    """Reset the normalisation and follow the tangent of the path to a level with a smaller mu
    (module docstring, step 3)."""
    level = path.level[idx]
    top = path.fr.lam[idx, -1]
    h = 1.0 / loc.mu
    dmu = -(loc.dh_dl - (loc.dgdl * loc.tangent).sum(axis=1)) / h ** 2
    dl = np.where(dmu > 0, -(loc.mu - loc.mu / KAPPA) / np.where(dmu > 0, dmu, 1.0),
                  -0.5 * (level - top))
    dl = np.where(est < level, np.maximum(dl, -0.99 * (level - est)), dl)
    alpha = np.ones(idx.size)
    pend = np.arange(idx.size)
    new_level = top + SIGMA * (level - top)          # no acceptable step: a plain centre update
    step = np.zeros_like(loc.tangent)
    for _ in range(PRED_TRIALS):
        y = (alpha[pend] * dl[pend])[:, None] * loc.tangent[pend]
        sub = loc.take(pend)
        ty = sub.top_eigenvalue(layout, y)
        inside = (ty < level[pend]) & np.isfinite(path.bar.value(layout, y))
        hit = pend[inside]
        step[hit] = y[inside]
        new_level[hit] = np.maximum(level[hit] + alpha[hit] * dl[hit],
                                    ty[inside] + SIGMA * (level[hit] - top[hit]))
        pend = pend[~inside]
        if pend.size == 0:
            break
        alpha[pend] *= 0.5
    path.wref[idx] = loc.W
    path.renormed[idx] = False
    path.level[idx] = new_level
    path.move(layout, idx, step)


def centers_upper_bound(layout: MuLayout, M: np.ndarray, start=None, *, tol: float = 1e-4,
                        max_iter: int = 100, target=None) -> DGBound:
    """Minimise the D,G scaling bound on every matrix of ``M`` by path following on the
    analytic centres (module docstring).

    Parameters
    ----------
    layout : MuLayout
    M : ndarray (nw, n, m)
    start : tuple (Dl, Dr, Gh) or None
        Warm start (dense scalings as in :class:`~.mu_upper_dg.DGBound`); Osborne balancing
        when None.
    tol : float
        Relative optimality gap at which a point stops; a point also stops when its bound falls
        below ``tol`` times its starting bound (the D,G bound of degenerate purely real
        problems may only approach zero).
    max_iter : int
        Newton iterations (corrector or predictor steps) for the batch.
    target : array_like (nw,) or None
        Decision level: a point stops as soon as its bound is below its target, or its
        estimated optimum (the lower end of the gap) is above it; such points count as
        converged.
    """
    nw = M.shape[0]
    path = _Path(layout, M, start, tol, target)
    it = 0
    while path.active.any() and it < max_iter:
        it += 1
        ia = np.flatnonzero(path.active)
        loc = _Local(layout, path.fr.take(ia), path.level[ia], path.bar,
                     _Barrier.normalisation(layout, path.wref[ia]))
        path.active[ia[~loc.finite]] = False
        centred = loc.finite & (loc.dec < DEC_CENTRE)
        ic = np.flatnonzero(centred)
        again = np.zeros(ia.size, bool)
        if ic.size:
            sub = loc.take(ic)
            est, rho = _path_lower(layout, sub, path.bar, path.level[ia[ic]], path.wref[ia[ic]])
            stale = (rho > RHO_MAX) & ~path.renormed[ia[ic]]   # re-centre once on W's own
            path.wref[ia[ic[stale]]] = sub.W[stale]             # normalisation
            path.renormed[ia[ic[stale]]] = True
            decisive = ~stale & path.decisive(ia[ic], est, tol)
            path.refines[ia[ic[decisive]]] += 1
            tight = (sub.dec < DEC_FINAL) | (path.refines[ia[ic]] > REFINE_MAX)
            take = decisive & tight
            path.low[ia[ic[take]]] = np.maximum(path.low[ia[ic[take]]], est[take])
            path._settle(ia[ic[take]], tol)
            again[ic[stale | (decisive & ~tight)]] = True
            go = np.flatnonzero(~stale & ~decisive & path.active[ia[ic]])
            if go.size:
                _predictor(layout, path, ia[ic[go]], sub.take(go), est[go])
        iw = np.flatnonzero(loc.finite & (~centred | again))
        if iw.size:
            failed = _corrector(layout, path, ia[iw], loc.take(iw))
            path.active[failed] = False
        path._settle(ia[path.active[ia]], tol)
    return finish(M, path.best, path.gap, path.converged, it)
