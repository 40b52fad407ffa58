"""A better conditioned realisation of a state-space model, by similarity.

Why: a closed loop built by interconnection can carry slow, nearly cancelled modes (a
controller designed with shifted integrators around a plant with exact ones) whose eigenvectors
are almost parallel; ``A`` is then nearly singular far beyond its eigenvalues (cond(A) = 3e15
for a loop with |lambda| from 1e-5 to 1e4), and every resolvent ``(s I - A)^-1`` near ``s = 0``
is computed with round-off of the order of the response itself. Separating the slow and the
fast part of the spectrum (the two blocks of an ordered real Schur form decoupled by a Sylvester
equation, Golub & Van Loan, Matrix Computations, 4th ed., sec. 7.6.3) and then balancing the
block-diagonal matrix by a diagonal similarity (Parlett & Reinsch) gives a realisation of the
same transfer function whose ``A`` is conditioned like its spectrum.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sl

__all__ = ["better_conditioned"]

SEPARATION = 1e3    # eigenvalue magnitudes this far apart are decoupled
GAIN = 1e3          # the new realisation is used if cond(A) improves by this factor


def better_conditioned(A, B, C):
    """``(A', B', C')`` = ``(T^-1 A T, T^-1 B, C T)`` with a better conditioned ``A'`` (module
    docstring), or the input unchanged when no similarity of this kind improves cond(A) by
    ``GAIN``. Real matrices; the transfer function is unchanged up to ``cond(T)`` round-off."""
    A, B, C = (np.asarray(x, dtype=float) for x in (A, B, C))
    n = A.shape[0]
    if n < 2:
        return A, B, C
    mag = np.sort(np.abs(np.linalg.eigvals(A)))
    ratios = mag[1:] / np.maximum(mag[:-1], 1e-300)
    T = np.eye(n)
    if ratios.max() > SEPARATION:
        split = float(np.sqrt(mag[np.argmax(ratios)] * mag[np.argmax(ratios) + 1]))
        S, Z, k = sl.schur(A, output="real", sort=lambda re, im: np.hypot(re, im) < split)
        X = sl.solve_sylvester(S[:k, :k], -S[k:, k:], -S[:k, k:])  # S11 X - X S22 = -S12
        decouple = np.eye(n)
        decouple[:k, k:] = X
        T = Z @ decouple
    _, (scale, _) = sl.matrix_balance(np.linalg.solve(T, A @ T), permute=False, separate=True)
    T = T * scale[None, :]
    An = np.linalg.solve(T, A @ T)
    if np.linalg.cond(An) * GAIN > np.linalg.cond(A):
        return A, B, C
    return An, np.linalg.solve(T, B), C @ T
