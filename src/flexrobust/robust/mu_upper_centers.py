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
Algebra Appl. 188: analytic centres of the sublevel sets; the predictor, the normalisation, the
line searches and the stopping rules are ours). For a level ``lambda`` above the optimum the set

    C(lambda) = {x : F(x) = lambda B(x) - A(x) > 0,  P_k(x) > 0,  n'x = 1}

is convex; its analytic centre minimises ``phi = -log det F - sum_k log det P_k`` (self-concordant),
and the centres converge to an optimal ``x`` as ``lambda`` decreases to ``lambda*``. Each point
keeps a level and an iterate near its centre:

1. corrector: Newton steps on ``phi`` at a fixed level. Along a direction ``d``,
   ``phi(a d) - phi(0) = -sum_j log(1 + a c_j)`` with ``c`` the eigenvalues of
   ``F^-1/2 F(d) F^-1/2`` and of the blocks of ``P(d)``, so the step length is minimised exactly
   (one eigen-decomposition per step, not one per trial);
2. at a centre, with ``mu = 1 / tr(F^-1 B)`` and ``W = mu F^-1`` (so ``tr(W B) = 1``), the
   homogeneity of ``phi`` gives on the exact centre, for the normalisation ``n_i = tr(W_ref B_i)``
   of the previous centre's dual, ``Z_k - lambda W_k - S_k = -c W_ref,k`` per block (``Z = M W
   M^H``, ``S_k = mu P_k^-1 >= 0``, ``c = (m + q) mu / tr(W_ref)``, ``q = sum_k dim P_k``) and the
   G-condition ``tr(W A_i) = 0``: W is Lagrange-dual feasible for the largest level
   ``lambda_low`` with ``(lambda - lambda_low) W_k >= c W_ref,k - S_k``;
3. predictor: the tangent ``dx/dlambda`` of the path of centres (implicit function theorem on the
   centring equations) and ``d mu/d lambda`` give the level that reduces ``mu`` by ``KAPPA``; the
   step goes at most FRACTION of the way to the boundary along the tangent, and the level is kept
   a fraction SIGMA of the old distance above the new point's own generalized eigenvalue.

Stopping. A point stops when ``sqrt(upper^2 / lambda_low) - 1 <= tol`` at a tightly centred
point (the gap is exact on the path and an estimate near it), when its bound is below ``tol``
times its starting bound (the D,G bound of degenerate purely real problems may only approach
zero), or, with a decision level, when its bound is below the level or ``lambda - (m + q) mu``
(the value of ``lambda_low`` for a normalisation that has caught up with its dual, the better
estimate near a singular optimum, where the lagging normalisation makes ``lambda_low`` weak) is
above it. A point also stops when the scaling of one of its blocks would become ill-conditioned
(``cond(D_k) > COND_MAX``): the certificate ``(D, G)`` could no longer be evaluated to working
accuracy (``G`` is applied through ``D^-1`` on both sides).

Certificate: the returned bound is the exact ``lambda_max(A, B)`` at the best well-conditioned
point found (recomputed from the returned scalings).

Everything is computed in the frame of the current scalings (``X = D_l M D_r^-1``, so ``B = I``,
``A = H`` and the eigenvectors of ``H`` diagonalise ``F``), which keeps the computation well
conditioned as ``P`` approaches the boundary; steps move the frame by ``D <- (I + E)^(1/2) D``.
The derivative pieces and the frame updates are those of :mod:`.mu_upper_dg`.
"""

from __future__ import annotations

import numpy as np

from .mu_layout import MuLayout
from .mu_upper_dg import (DGBound, Frame, apply_step, d_pieces, finish, g_pieces, herm,
                          initial_frame, rdot, scalings_from_osborne, step_matrices)

__all__ = ["centers_upper_bound"]

KAPPA = 10.0            # reduction of mu per predictor step
DEC_CENTRE = 0.5        # Newton decrement below which a point counts as centred
DEC_FINAL = 1e-3        # ... and for accepting its lower estimate as a stopping certificate
REFINE_MAX = 4          # corrector steps at most spent on reaching DEC_FINAL
DECIDE_MARGIN = 1e-3    # relative margin of the decision estimate over a decision level
SIGMA = 0.1             # level kept this fraction of the old distance above the predicted point
FRACTION = 0.9          # predictor: fraction of the way to the boundary along the tangent
MARGIN_COLD = 0.1       # first level above the starting bound (relative), from Osborne
MARGIN_WARM = 0.01      # the same from a warm start
COND_MAX = 1e6          # largest condition number of the scaling of a block
COND_WARM = 1e3         # ... of a usable warm start
RIDGE = 1e-12           # regularisation of the G part of the Newton system (flat directions)
LS_TRIALS = 20          # Newton iterations of the exact line search
ALPHA_MAX = 1e3         # longest step along a Newton direction (unbounded lines)


# ---------------------------------------------------------------------------------------------
# the barrier of P and the normalisation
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

    @staticmethod
    def block_eigenvalues(layout: MuLayout, y):
        """Eigenvalues ``(nw, q)`` of the blocks ``E_k(y)`` of a step of ``P`` (one per full
        block): ``P_k = I + a E_k`` stays positive definite while ``1 + a e > 0``."""
        nw = y.shape[0]
        out = []
        for g in layout.groups:
            c = y[:, g.d_offset:g.d_offset + g.n_blocks * g.n_params].reshape(
                nw, g.n_blocks, g.n_params)
            if g.kind == "full":
                out.append(c[:, :, 0])
            else:
                S = np.einsum("wbp,pij->wbij", c, g.basis_w)
                out.append(np.linalg.eigvalsh(S).reshape(nw, -1))
        return np.concatenate(out, axis=1)


# ---------------------------------------------------------------------------------------------
# the centring problem at the frame point
# ---------------------------------------------------------------------------------------------

def _solve_stack(A, B):
    """``A^-1 B`` for stacks of matrices; least squares for the singular ones (a point whose
    bound has reached zero makes its Newton system singular)."""
    try:
        return np.linalg.solve(A, B)
    except np.linalg.LinAlgError:
        return np.stack([np.linalg.lstsq(a, b, rcond=None)[0] for a, b in zip(A, B)])


class _Local:
    """Derivatives of ``phi`` at the frame point (``y = 0``) for the points of a batch, the
    Newton step, the tangent of the path, and both along lines in closed form.

    In the eigenbasis ``V`` of ``H``: ``Ah_i = V^H (lambda B_i - A_i) V`` (so ``V^H F(y) V =
    diag(lambda - lam) + sum_i y_i Ah_i``), ``Bh_i = V^H B_i V``, ``Ch_i = V^H A_i V``;
    ``r = 1 / (lambda - lam)`` are the eigenvalues of ``F^-1``."""

    def __init__(self, layout: MuLayout, fr: Frame, level, bar: _Barrier, nvec):
        nd = layout.n_d
        Y = fr.X @ fr.V
        Us, Vs = [], []
        for g in layout.groups:
            U, Vt, _ = d_pieces(g, Y, fr.V)
            Us.append(U), Vs.append(Vt)
        Bh = np.concatenate(Vs, axis=1)
        Ch = np.concatenate(Us, axis=1)
        if layout.mixed:
            Ch = np.concatenate([Ch] + [g_pieces(g, Y, fr.V) for g in layout.real_groups],
                                axis=1)
        Ah = -Ch
        Ah[:, :nd] += level[:, None, None, None] * Bh
        r = 1.0 / (level[:, None] - fr.lam)
        self.Y, self.lam, self.V, self.r = Y, fr.lam, fr.V, r
        dA = np.einsum("wpaa->wpa", Ah).real
        dB = np.zeros_like(dA)
        dB[:, :nd] = np.einsum("wpaa->wpa", Bh).real
        grad = -np.einsum("wpa,wa->wp", dA, r) + bar.grad
        hess = rdot(Ah, (r[:, :, None] * r[:, None, :])[:, None] * Ah)
        hess[:, np.arange(nd), np.arange(nd)] += bar.hess[:nd]
        self.dgdl = np.einsum("wpa,wa->wp", dA, r * r) - np.einsum("wpa,wa->wp", dB, r)
        self.mu = 1.0 / r.sum(axis=1)
        self.W = (fr.V * (self.mu[:, None] * r)[:, None, :]) @ herm(fr.V)     # mu F^-1
        n_new = np.einsum("wpa,wa->wp", dB, self.mu[:, None] * r)             # tr(W B_i)
        self.dh_dl = -(r * r).sum(axis=1)
        self.finite = np.isfinite(hess).all(axis=(1, 2)) & np.isfinite(grad).all(axis=1)
        hess = np.where(self.finite[:, None, None], hess, np.eye(hess.shape[1]))
        if layout.mixed:                          # flat G directions (D ones have the barrier)
            ig = np.arange(nd, hess.shape[1])
            top = np.abs(hess[:, ig, ig]).max(axis=1)
            hess[:, ig, ig] += RIDGE * top[:, None] + 1e-300
        rhs = np.stack([-grad, nvec, -self.dgdl, n_new], axis=2)
        sol = _solve_stack(hess, np.where(self.finite[:, None, None], rhs, 0.0))
        self.step = _constrained(sol[:, :, 0], sol[:, :, 1], nvec)
        self.dec = np.sqrt(np.maximum(-(grad * self.step).sum(axis=1), 0.0))
        self.tangent = _constrained(sol[:, :, 2], sol[:, :, 3], n_new)
        self.c_step = self._line(layout, Ah, self.step)
        self.c_tan = self._line(layout, Ah, self.tangent)
        self.Ct = np.einsum("wp,wpab->wab", self.tangent, Ch)           # V^H A(t) V
        self.Bt = np.einsum("wp,wpab->wab", self.tangent[:, :nd], Bh)   # V^H B(t) V

    def _line(self, layout: MuLayout, Ah, direction):
        """``c`` such that ``phi(a d) - phi(0) = -sum_j log(1 + a c_j)`` along ``d``: the
        eigenvalues of ``F^-1/2 F(d) F^-1/2`` and of the blocks of ``P(d)``."""
        sr = np.sqrt(self.r)
        D = np.einsum("wp,wpab->wab", direction, Ah)
        nu = np.linalg.eigvalsh(sr[:, :, None] * D * sr[:, None, :])
        return np.concatenate([nu, _Barrier.block_eigenvalues(layout, direction)], axis=1)

    def take(self, idx):
        out = object.__new__(_Local)
        out.__dict__.update({k: v[idx] for k, v in self.__dict__.items()})
        return out


def _constrained(a, b, n):
    """``a - b (n'a)/(n'b)``: the solution of the Newton system on ``n'y = 0``, from
    ``H a = rhs`` and ``H b = n``."""
    nb = (n * b).sum(axis=1)
    return a - b * ((n * a).sum(axis=1) / np.where(np.abs(nb) > 1e-300, nb, 1e-300))[:, None]


def _affine_pair(lam):
    """``(1 + l)^(1/2)`` and its inverse: the affine update ``P <- D^H (I + E) D``."""
    s = np.sqrt(1.0 + lam)
    return s, 1.0 / s


def _relative_gap(top, low):
    """``sqrt(top / low) - 1`` (bounds of beta^2), inf where ``low`` is not positive."""
    ok = low > 0
    ratio = np.maximum(top, 0.0) / np.where(ok, low, 1.0)
    return np.where(ok, np.sqrt(ratio) - 1.0, np.inf)


def _block_condition(layout: MuLayout, Dr):
    """Largest condition number of the scalar blocks of ``D_r`` (1 for full blocks)."""
    out = np.ones(Dr.shape[0])
    for g in layout.groups:
        if g.kind != "full" and g.rows > 1:
            sv = np.linalg.svd(Dr[:, g.wcols[:, :, None], g.wcols[:, None, :]], compute_uv=False)
            out = np.maximum(out, (sv[..., 0] / np.maximum(sv[..., -1], 1e-300)).max(axis=1))
    return out


def _starting_scalings(layout: MuLayout, M, start):
    """Dense starting scalings and the warm-start mask: a warm start whose scaling of some block
    is already ill-conditioned (``cond(D_k) > COND_WARM``, typically the nearly singular optimum
    of a neighbouring problem) leaves the path no room below COND_MAX; such points start from
    Osborne balancing instead."""
    cold = scalings_from_osborne(layout, M)
    if start is None:
        return cold, np.zeros(M.shape[0], bool)
    warm = _block_condition(layout, start[1]) <= COND_WARM
    pick = (lambda a, b: None if a is None else np.where(warm[:, None, None], a, b))
    return tuple(pick(a, b) for a, b in zip(start, cold)), warm


def _lower_estimates(layout: MuLayout, loc: _Local, bar: _Barrier, level, wref):
    """The lower estimates of ``lambda*`` at centred points (module docstring, step 2 and
    "Stopping"): the largest level for which ``W`` is dual feasible on the exact centre of the
    normalisation ``W_ref``, and ``lambda - (m + q) mu``, its value for ``W_ref = W``."""
    c = (layout.m + bar.q) * loc.mu / np.trace(wref, axis1=1, axis2=2).real
    out = np.array(level, float)
    for g in layout.groups:
        sel = (slice(None), g.wcols[:, :, None], g.wcols[:, None, :])
        Wk, Rk = loc.W[sel], wref[sel]                                 # (nw, nb, r, r)
        if g.kind == "full":
            drop = ((c[:, None] * np.trace(Rk, axis1=2, axis2=3).real - loc.mu[:, None])
                    / np.trace(Wk, axis1=2, axis2=3).real)
        else:
            # W is positive definite in theory; where round-off made it not, no estimate
            ew = np.linalg.eigvalsh(Wk)
            definite = ew[..., 0] > 1e-13 * np.abs(ew[..., -1])
            L = np.linalg.inv(np.linalg.cholesky(np.where(definite[..., None, None], Wk,
                                                          np.eye(g.rows))))
            drop = np.linalg.eigvalsh(c[:, None, None, None] * (L @ Rk @ herm(L))
                                      - loc.mu[:, None, None, None] * (L @ herm(L)))[..., -1]
            drop = np.where(definite, drop, np.inf)
        out = np.minimum(out, level - np.maximum(drop, 0.0).max(axis=1))
    return out, level - (layout.m + bar.q) * loc.mu


# ---------------------------------------------------------------------------------------------
# driver
# ---------------------------------------------------------------------------------------------

class _Path:
    """Per-point state of the path following: frame, level, normalisation, best point, gap."""

    def __init__(self, layout: MuLayout, M, start, tol, target):
        nw = M.shape[0]
        self.layout, self.tol = layout, tol
        scal, warm = _starting_scalings(layout, M, start)
        self.fr = initial_frame(M, *scal)
        top = self.fr.lam[:, -1]
        self.level = top + np.where(warm, MARGIN_WARM, MARGIN_COLD) * np.abs(top) + 1e-300
        self.bar = _Barrier(layout)
        self.wref = np.tile(np.eye(layout.m, dtype=complex), (nw, 1, 1))
        self.best = self.fr.take(np.arange(nw))
        self.best_lam = top.copy()
        self.low = np.full(nw, -np.inf)
        self.guess = np.full(nw, -np.inf)
        self.gap = np.full(nw, np.inf)
        self.converged = np.zeros(nw, bool)
        self.floor = (tol * np.sqrt(np.maximum(top, 0.0))) ** 2
        self.target = None if target is None else np.asarray(target, float) ** 2
        self.active = np.ones(nw, bool)
        self.refines = np.zeros(nw, int)
        self.settle(np.arange(nw))

    def decisive(self, idx, est, guess):
        """Would the estimates end the points of ``idx`` (module docstring, "Stopping")? Such
        estimates are accepted only from tightly centred points."""
        out = _relative_gap(self.best_lam[idx], est) <= self.tol
        if self.target is not None:
            out |= guess > self.target[idx] * (1.0 + DECIDE_MARGIN)
        return out

    def settle(self, idx):
        """Stop the points of ``idx`` that are done (module docstring, "Stopping")."""
        top = self.best_lam[idx]
        gap = np.where(top <= 0, 0.0, np.maximum(_relative_gap(top, self.low[idx]), 0.0))
        self.gap[idx] = gap
        done = (gap <= self.tol) | (top <= self.floor[idx])
        if self.target is not None:
            done |= (top < self.target[idx]) | (
                self.guess[idx] > self.target[idx] * (1.0 + DECIDE_MARGIN))
        self.converged[idx] |= done
        self.active[idx] &= ~done

    def move(self, idx, step):
        """Move the frames of ``idx`` by the affine steps; the reference dual of the
        normalisation moves with them (``W_ref <- T W_ref T^H``, ``T = (I + E_r)^(1/2)``, so that
        the normalisation stays the same functional of the scalings)."""
        mats = step_matrices(self.layout, step, _affine_pair)
        eR = mats[2]
        self.wref[idx] = eR @ self.wref[idx] @ herm(eR)
        new = apply_step(self.fr.take(idx), mats)
        fine = _block_condition(self.layout, new.Dr) < COND_MAX
        self.active[idx[~fine]] = False
        self.fr.put(idx, new)
        top = new.lam[:, -1]
        better = fine & (top < self.best_lam[idx])
        self.best_lam[idx[better]] = top[better]
        self.best.put(idx[better], new.take(better))
        lev = self.level[idx]
        self.level[idx] = np.where(lev > top, lev, top + 1e-9 * np.abs(top) + 1e-300)


def _corrector(path: _Path, idx, loc: _Local):
    """Newton steps on phi at fixed levels with the exact line search (module docstring,
    step 1): ``-sum log(1 + a c_j)`` minimised over ``a`` by safeguarded Newton iterations
    (the centre can lie far along a block's scale, beyond the unit Newton step). Returns the
    points whose step failed."""
    c = loc.c_step
    neg = np.where(c < 0, -c, 0.0).max(axis=1)
    amax = np.where(neg > 0, 1.0 / np.maximum(neg, 1e-300), np.inf)
    a = np.minimum(1.0, 0.5 * amax)
    for _ in range(LS_TRIALS):
        z = 1.0 + a[:, None] * c
        d1 = -(c / z).sum(axis=1)
        d2 = ((c / z) ** 2).sum(axis=1)
        new = a - d1 / np.maximum(d2, 1e-300)
        new = np.minimum(np.where(new >= amax, 0.5 * (a + amax), np.maximum(new, 0.5 * a)),
                         ALPHA_MAX)
        done = np.abs(new - a) <= 1e-3 * a
        a = new
        if done.all():
            break
    z = 1.0 + a[:, None] * c
    ok = loc.finite & (z > 0).all(axis=1)
    ok[ok] = (-np.log(z[ok]).sum(axis=1)) < 0.0
    go = np.flatnonzero(ok)
    if go.size:
        path.move(idx[go], a[go, None] * loc.step[go])
    return idx[~ok]


def _predictor(path: _Path, idx, loc: _Local, est):
    """Reset the normalisation to the centre's dual and follow the tangent of the path to a
    level with a smaller mu (module docstring, step 3)."""
    level = path.level[idx]
    top = path.fr.lam[idx, -1]
    h = 1.0 / loc.mu
    dmu = -(loc.dh_dl - (loc.dgdl * loc.tangent).sum(axis=1)) / h ** 2
    dl = np.where(dmu > 0, -(loc.mu - loc.mu / KAPPA) / np.where(dmu > 0, dmu, 1.0),
                  -0.5 * (level - top))
    dl = np.where(est < level, np.maximum(dl, -0.99 * (level - est)), dl)
    c = loc.c_tan                 # F(a t) > 0 (at this level) and P > 0 iff 1 + a c > 0
    pos = np.where(c > 0, c, 0.0).max(axis=1)
    a = np.maximum(dl, FRACTION * np.where(pos > 0, -1.0 / np.maximum(pos, 1e-300), -np.inf))
    B = loc.Bt * a[:, None, None]
    B[:, np.arange(B.shape[1]), np.arange(B.shape[1])] += 1.0
    A = loc.Ct * a[:, None, None]
    A[:, np.arange(A.shape[1]), np.arange(A.shape[1])] += loc.lam
    L = np.linalg.inv(np.linalg.cholesky(B))
    new_top = np.linalg.eigvalsh(L @ A @ herm(L))[:, -1]
    path.wref[idx] = loc.W
    path.level[idx] = np.maximum(level + a, new_top + SIGMA * (level - top))
    path.move(idx, a[:, None] * loc.tangent)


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
        when None (or where the warm start is ill-conditioned).
    tol : float
        Relative optimality gap at which a point stops (module docstring, "Stopping").
    max_iter : int
        Newton iterations (corrector or predictor steps) for the batch.
    target : array_like (nw,) or None
        Decision levels: a point stops as soon as its bound is below its level, or its
        optimum is estimated above it; such points count as converged.
    """
    path = _Path(layout, M, start, tol, target)
    it = 0
    while path.active.any() and it < max_iter:
        it += 1
        ia = np.flatnonzero(path.active)
        loc = _Local(layout, path.fr.take(ia), path.level[ia], path.bar,
                     _Barrier.normalisation(layout, path.wref[ia]))
        path.active[ia[~loc.finite]] = False
        centred = loc.finite & (loc.dec < DEC_CENTRE)
        again = np.zeros(ia.size, bool)
        ic = np.flatnonzero(centred)
        if ic.size:
            sub = loc.take(ic)
            est, guess = _lower_estimates(layout, sub, path.bar, path.level[ia[ic]],
                                          path.wref[ia[ic]])
            decisive = path.decisive(ia[ic], est, guess)
            path.refines[ia[ic[decisive]]] += 1
            tight = decisive & ((sub.dec < DEC_FINAL) | (path.refines[ia[ic]] > REFINE_MAX))
            path.low[ia[ic[tight]]] = np.maximum(path.low[ia[ic[tight]]], est[tight])
            path.guess[ia[ic[tight]]] = np.maximum(path.guess[ia[ic[tight]]], guess[tight])
            path.settle(ia[ic[tight]])
            again[ic[decisive & ~tight]] = True
            go = np.flatnonzero(~decisive & path.active[ia[ic]])
            if go.size:
                _predictor(path, ia[ic[go]], sub.take(go), est[go])
        iw = np.flatnonzero(loc.finite & (~centred | again))
        if iw.size:
            path.active[_corrector(path, ia[iw], loc.take(iw))] = False
        path.settle(ia[path.active[ia]])
    return finish(M, path.best, path.gap, path.converged, it)
