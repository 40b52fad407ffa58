"""An independent check of mixed-mu upper bounds: the D,G linear matrix inequality solved by a
general-purpose SDP solver (cvxpy + Clarabel, optional dependencies).

Fan, Tits & Doyle, "Robustness in the presence of mixed parametric uncertainty and unmodeled
dynamics", IEEE TAC 36(1), 1991, Thm. 4.1: ``mu(M) < beta`` if there are ``P > 0`` commuting
with the perturbations (the D scalings squared: a scalar times the identity on full blocks, a
full Hermitian matrix on repeated scalars) and ``G = G^H`` on the real blocks with

    M^H P M + j (G M - M^H G) - beta^2 P < 0.

:func:`dg_lmi_margin` maximises the margin ``s`` of that inequality (``... <= -s I``, ``tr P``
fixed to ``n``), so ``s > 0`` exactly when the bound certifies ``beta``; :func:`dg_lmi_bound`
bisects ``beta`` to the optimal D,G bound. :func:`flexrobust.mussv` computes the same bound by
its own algorithms; these functions exist to verify it (tests, benchmarks, users' audits).
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import InputError
from ..uncertain.blocks import as_block_structure

__all__ = ["dg_lmi_margin", "dg_lmi_bound"]


def _cvxpy():
    try:
        import cvxpy
    except ImportError as exc:      # pragma: no cover - cvxpy is a test dependency
        raise InputError("the LMI reference needs cvxpy and clarabel: "
                         "pip install cvxpy clarabel (both are in the 'test' extra)") from exc
    return cvxpy


def dg_lmi_margin(M, blocks, beta: float) -> float:
    """Largest ``s`` with ``M^H P M + j (G M - M^H G) - beta^2 P <= -s I`` over the scalings of
    ``blocks`` (module docstring); ``-inf`` if the solver returns no value."""
    cp = _cvxpy()
    bs = as_block_structure(blocks)
    M = np.asarray(M, dtype=complex)
    if M.shape != bs.m_shape:
        raise InputError(f"M is {M.shape} but the blocks need {bs.m_shape}")
    if not np.isfinite(beta) or beta <= 0:
        raise InputError(f"beta must be positive and finite; got {beta}")
    n = M.shape[0]
    P = cp.Variable((n, n), hermitian=True)
    G = cp.Variable((n, n), hermitian=True)
    s = cp.Variable()
    cons = [P >> 0, cp.real(cp.trace(P)) == n]
    pmask = np.zeros((n, n), bool)
    gmask = np.zeros((n, n), bool)
    for b, sl in zip(bs, bs.m_row_slices()):
        if b.kind == "full":
            cons.append(P[sl, sl] == P[sl.start, sl.start] * np.eye(b.rows))
        pmask[sl, sl] = True
        if b.kind == "real":
            gmask[sl, sl] = True
    cons += [P[i, j] == 0 for i, j in zip(*np.nonzero(~pmask))]
    cons += [G[i, j] == 0 for i, j in zip(*np.nonzero(~gmask))]
    lhs = M.conj().T @ P @ M + 1j * (G @ M - M.conj().T @ G) - beta ** 2 * P + s * np.eye(n)
    cons.append(0.5 * (lhs + lhs.H) << 0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)        # cvxpy's "may be inaccurate"
        cp.Problem(cp.Maximize(s), cons).solve(solver=cp.CLARABEL)
    return -np.inf if s.value is None else float(s.value)


def dg_lmi_bound(M, blocks, guess: float, rtol: float = 1e-5) -> float:
    """The optimal D,G upper bound of ``mu(M)`` to ``rtol`` (relative), by bisection on
    ``beta`` from a bracket around ``guess`` that is widened until its ends are infeasible and
    feasible."""
    if not np.isfinite(guess) or guess <= 0:
        raise InputError(f"guess must be positive and finite; got {guess}")
    lo, hi = guess * 0.99, guess * 1.01
    while dg_lmi_margin(M, blocks, lo) > 0:
        lo *= 0.9
    while dg_lmi_margin(M, blocks, hi) <= 0:
        hi *= 1.1
    while hi > lo * (1.0 + rtol):
        mid = np.sqrt(lo * hi)
        if dg_lmi_margin(M, blocks, mid) > 0:
            hi = mid
        else:
            lo = mid
    return hi
