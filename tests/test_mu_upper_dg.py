"""Tests of the D,G upper-bound kernel's pieces: the derivatives of the smoothed objective
against finite differences, the Hermitian-basis coordinates, the G-corrected dual certificate
against SLICOT AB13MD (the same bound computed by another algorithm)."""

import numpy as np
import pytest

import flexrobust.robust.mu_upper_dg as dg
from flexrobust.robust.mu_layout import (MuLayout, hermitian_basis, hermitian_combination,
                                         hermitian_traces)
from flexrobust.uncertain import as_block_structure


def crandn(rng, *shape):
    return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)


MIXED = [[2, 2], [3, 0], [-1, 0], [-1, 0], [1, 2]]     # full, repeated complex, reals, non-square


def frame_and_phi(layout, M, t, seed=0):
    """A frame away from the optimum (Osborne scalings plus a random G) and phi_t(theta)."""
    rng = np.random.default_rng(seed)
    Dl, Dr, Gh = dg.scalings_from_osborne(layout, M)
    for g in layout.real_groups:
        for b in range(g.n_blocks):
            Gh[:, g.wcols[b], g.zrows[b]] = 0.3 * rng.standard_normal((M.shape[0], 1))
    st = dg.initial_frame(M, Dl, Dr, Gh)
    teff = t / st.lam[:, -1]

    def phi(theta):
        return dg._phi(dg.moved(layout, st, theta).lam, teff)

    return st, teff, phi


@pytest.mark.parametrize("t", [20.0, 3000.0])
def test_derivatives_match_finite_differences(t):
    """Gradient and Hessian of phi_t from one eigendecomposition (only the eigenvectors of
    non-negligible smoothing weight) against central differences of phi_t itself."""
    layout = MuLayout(as_block_structure(MIXED))
    rng = np.random.default_rng(3)
    M = crandn(rng, 3, layout.n, layout.m)
    st, teff, phi = frame_and_phi(layout, M, t)
    grad, gdot, hess, _, _ = dg.derivatives(layout, st.X, st.Gt, st.lam, st.V, teff)
    P, h = layout.n_params, 1e-5
    E = np.eye(P)
    fd_grad = np.stack([(phi(h * E[a][None].repeat(3, 0)) - phi(-h * E[a][None].repeat(3, 0)))
                        / (2 * h) for a in range(P)], axis=1)
    np.testing.assert_allclose(grad, fd_grad, atol=1e-6 * np.abs(grad).max())
    fd_hess = np.empty_like(hess)
    for a in range(P):
        for b in range(P):
            def f(sa, sb):
                return phi((sa * h * E[a] + sb * h * E[b])[None].repeat(3, 0))
            fd_hess[:, a, b] = (f(1, 1) - f(1, -1) - f(-1, 1) + f(-1, -1)) / (4 * h * h)
    np.testing.assert_allclose(hess, fd_hess, atol=2e-4 * np.abs(hess).max())


def test_gradient_derivative_in_t_matches_finite_differences():
    layout = MuLayout(as_block_structure(MIXED))
    M = crandn(np.random.default_rng(4), 2, layout.n, layout.m)
    st, teff, _ = frame_and_phi(layout, M, 50.0)
    _, gdot, _, _, _ = dg.derivatives(layout, st.X, st.Gt, st.lam, st.V, teff)
    d = 1e-4 * teff
    g_plus = dg.derivatives(layout, st.X, st.Gt, st.lam, st.V, teff + d)[0]
    g_minus = dg.derivatives(layout, st.X, st.Gt, st.lam, st.V, teff - d)[0]
    np.testing.assert_allclose(gdot, (g_plus - g_minus) / (2 * d[:, None]),
                               atol=1e-6 * np.abs(gdot).max())


@pytest.mark.parametrize("r", [1, 2, 4])
def test_hermitian_coordinates_follow_the_basis(r):
    rng = np.random.default_rng(r)
    A = crandn(rng, 3, r, r)
    A = A + A.conj().swapaxes(1, 2)
    B = hermitian_basis(r)
    np.testing.assert_allclose(hermitian_traces(A), np.einsum("wab,qba->wq", A, B).real,
                               atol=1e-13)
    c = rng.standard_normal((3, r * r))
    np.testing.assert_allclose(hermitian_combination(c, r), np.einsum("wq,qab->wab", c, B),
                               atol=1e-13)


def test_corrected_dual_weights_satisfy_the_g_condition():
    """The corrected weights W' make the G-gradient tr(W' K_p) negligible, stay positive
    semidefinite, and their dual level is below the optimal bound (AB13MD computes it): a
    valid lower bound at any smoothing, which the driver uses as its certificate."""
    slycot = pytest.importorskip("slycot")
    blk = [[2, 2], [3, 3], [-1, 0], [-1, 0]]
    layout = MuLayout(as_block_structure(blk))
    rng = np.random.default_rng(11)
    M = crandn(rng, 40, 7, 7)
    res = dg.dg_upper_bound(layout, M, tol=1e-6)
    st = dg.initial_frame(M, res.Dl, res.Dr, res.Gh)
    teff = 1e5 / st.lam[:, -1]
    w = dg._weights(st.lam, teff)
    Y = st.X @ st.V
    top = st.lam[:, -1]
    S = dg.g_condition_factor(layout, Y, st.V, w, np.abs(st.Gt).max(axis=(1, 2)) + np.sqrt(top),
                              top)
    ok = np.abs(S).max(axis=(1, 2)) > 0
    assert ok.sum() >= 10                       # the correction exists at most optima
    Wc = st.V @ S @ dg.herm(st.V @ S)
    K = np.concatenate([dg.g_pieces(g, Y, st.V) for g in layout.real_groups], axis=1)
    Ws = dg.herm(st.V) @ Wc @ st.V               # W' in the eigenbasis of H
    grad_g = np.einsum("wab,wpba->wp", Ws, K).real
    g_scale = np.abs(st.Gt).max(axis=(1, 2)) + np.sqrt(top)
    # what the residual can move the dual level by, for G within its present size
    assert np.all((np.abs(grad_g).sum(axis=1) * g_scale)[ok] <= dg.G_RESIDUAL * top[ok])
    assert np.linalg.eigvalsh(Wc[ok]).min() >= -1e-12
    level = np.sqrt(dg.dual_level(layout, Y @ S, st.V @ S))
    ref = np.array([slycot.ab13md(Mk, np.array([2, 3, 1, 1]), np.array([2, 2, 1, 1]))[0]
                    for Mk in M])
    assert np.all(level[ok] <= ref[ok] * (1 + 1e-7))


def test_reported_gap_bounds_the_distance_to_ab13md():
    """Mixed structures: a point whose gap is verified is within its gap of AB13MD's bound (an
    unverified gap is only an estimate; the pure-real case has points stuck at non-global
    stationary points, up to 47 % above AB13MD with estimated gaps of 1e-10 to 3e-5)."""
    slycot = pytest.importorskip("slycot")
    cases = [([[2, 2], [3, 3], [-1, 0], [-1, 0]], 7, [2, 3, 1, 1], [2, 2, 1, 1]),
             ([[1, 1], [-1, 0], [-1, 0], [-1, 0]], 4, [1, 1, 1, 1], [2, 1, 1, 1]),
             ([[-1, 0], [-1, 0], [-1, 0]], 3, [1, 1, 1], [1, 1, 1])]
    rng = np.random.default_rng(1)
    for blk, n, nb, it in cases:
        layout = MuLayout(as_block_structure(blk))
        M = crandn(rng, 150, n, n)
        res = dg.dg_upper_bound(layout, M)
        ref = np.array([slycot.ab13md(Mk, np.array(nb), np.array(it))[0] for Mk in M])
        assert res.converged.mean() > 0.95 and res.verified.mean() > 0.5
        c = res.converged & res.verified
        assert np.all(res.upper[c] <= ref[c] * (1 + np.maximum(res.gap[c], 0) + 1e-7) + 1e-12)
