"""Tests of the D/G scalings of mu-synthesis: the certified level against mussv's own
certificate, the equivalence of the scaled form, the realisation of the D- and D,G-scaled
plants (the derivation in the module docstring, checked numerically on F_l(P_DG, K)), the
inner G factors, and the automatic-order fit."""

import warnings

import control as ct
import numpy as np
import pytest

import flexrobust as fr
from flexrobust.errors import NumericalWarning
from flexrobust.lti.freqresp import freqresp
from flexrobust.robust.dscale_fit import (ScaledPlant, _g_factor, certified_level,
                                          fit_scalings, scaled_bound, scaling_targets)
from flexrobust.robust.analytic_completion_fit import PoleResidueFit
from flexrobust.uncertain import as_block_structure


def block_data(structure, scalings):
    """Scalar d and y = g / d^2 per block from mussv's scalings (1x1 scalar blocks)."""
    d, y = [], []
    for b, dk, gk in zip(structure, scalings.d, scalings.g):
        dk = np.asarray(dk)
        dk = dk if b.kind == "full" else np.abs(dk[:, 0, 0])
        d.append(dk)
        y.append(None if gk is None else np.real(np.asarray(gk)[:, 0, 0]) / dk ** 2)
    return d, y


@pytest.fixture(scope="module")
def mixed_data():
    rng = np.random.default_rng(3)
    structure = as_block_structure([[-1, 0], [1, 1], [-1, 0], [2, 2]])
    T = rng.standard_normal((6, 6))
    A = T @ np.diag([-0.3, -1.0, -2.0, -5.0, -0.7, -3.0]) @ np.linalg.inv(T)
    N = ct.ss(A, rng.standard_normal((6, 5)), rng.standard_normal((5, 6)),
              0.3 * rng.standard_normal((5, 5)))
    w = np.logspace(-2, 2, 30)
    Nw = freqresp(N, w)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        mu = fr.mussv(Nw, structure, w, lower=False)
    return structure, w, Nw, mu


def test_certified_level_is_mussvs_certificate(mixed_data):
    """At mussv's own scalings the certified level is mussv's upper bound (same LMI, written
    in the scaled coordinates; round-off only, up to 1e-8 relative where a real block is
    switched off by a D of 1e-6 and a G of 1e10)."""
    structure, w, Nw, mu = mixed_data
    d, y = block_data(structure, mu.scalings)
    np.testing.assert_allclose(certified_level(Nw, structure, d, y), mu.upper, rtol=1e-6)


def test_targets_at_a_level_above_the_whole_grid_keep_mussvs_scalings(mixed_data):
    """A level far above mu on the whole grid (in D-K iteration: the closed loop's mu at
    s = 0, outside the grid, sets it) leaves no relevant frequency to clean the scalings
    from: mussv's D scalings are the targets, and they certify the grid's peak."""
    structure, w, Nw, mu = mixed_data
    level = 5.0 * mu.peak_upper
    targets = scaling_targets(Nw, w, structure, mu, level)
    d, _ = block_data(structure, mu.scalings)
    for dk, target in zip(d[:-1], targets.d[:-1]):
        np.testing.assert_allclose(target, dk / d[-1], rtol=1e-12)
    assert np.all(targets.rho <= (1.0 + 1e-3) / 5.0)          # mussv: upper bounds to 1e-4


def test_scaled_form_is_equivalent_at_the_threshold(mixed_data):
    """sigma_max((X - jY)(I + Y^2)^-1/2) <= 1 iff the certified level <= beta, and it equals
    1 exactly at beta = certified level (Young, Newlin & Doyle's scaled form)."""
    structure, w, Nw, mu = mixed_data
    rng = np.random.default_rng(0)
    d, y = block_data(structure, mu.scalings)
    d = [dk * np.exp(0.3 * rng.standard_normal(w.size)) for dk in d]
    y = [None if yk is None else yk + rng.standard_normal(w.size) for yk in y]
    level = certified_level(Nw, structure, d, y)
    np.testing.assert_allclose(scaled_bound(Nw, structure, d, y, level), 1.0, rtol=1e-9)
    for beta in (0.7 * np.max(level), np.median(level), 1.3 * np.max(level)):
        assert np.array_equal(scaled_bound(Nw, structure, d, y, beta) <= 1.0 + 1e-12,
                              level <= beta * (1.0 + 1e-12))


def test_g_factor_is_inner_and_absorbs_jy():
    """[M; N] from the normalised coprime factors of Phi = (F(s) - F(-s)) / beta: stable,
    |M|^2 + |N|^2 = 1 and N / M = j 2 Im F / beta on the axis."""
    F = PoleResidueFit(np.array([-1.0 + 0j, -0.3 + 2.0j]), np.array([0.8, 1.5, -0.4]))
    beta = 0.7
    A, B, C, D = _g_factor(F, beta)
    col = ct.ss(A, B, C, D)
    assert np.max(np.linalg.eigvals(A).real) < 0
    w = np.logspace(-2, 2, 50)
    MN = freqresp(col, w)[:, :, 0]
    np.testing.assert_allclose(np.abs(MN[:, 0]) ** 2 + np.abs(MN[:, 1]) ** 2, 1.0, atol=1e-9)
    np.testing.assert_allclose(MN[:, 1] / MN[:, 0], 2j * F.response(w).imag / beta,
                               rtol=1e-7, atol=1e-9)


def _mixed_plant():
    """A second-order plant with uncertain stiffness and damping and a tracking loop."""
    k = fr.ureal("k", 1.0, percent=40)
    c = fr.ureal("c", 0.4, percent=50)
    s = ct.tf("s")
    G = 1 / (s ** 2 + c * s + k)
    one = ct.ss([], [], [], [[1.0]])
    Y = fr.uncertain.append(one, G, one) * np.array([[1, 0], [0, 1], [0, 1]], float)
    Pu = fr.uncertain.append(ct.ss(ct.tf([0.5, 0.3], [1, 0.003])), ct.ss([], [], [], [[0.1]]),
                             one) * np.array([[1, -1, 0], [0, 0, 1], [1, -1, 0]], float) * Y
    lftd = Pu.to_lft()
    structure = as_block_structure([*lftd.blocks, fr.Block("full", 1, 2)])
    return lftd.M, structure


@pytest.mark.parametrize("mixed", [False, True])
def test_scaled_plant_realises_the_scaled_bound(mixed):
    """F_l(P_D(beta), K) (D-K) and F_l(P_DG(beta), K) (D,G-K) have, at every frequency, the
    singular value that the scaled bound of the fitted scalings predicts: the realisation
    (D scalings in series, the inner G column with shared states, the -N_G feed-through)
    matches the derivation, at two levels."""
    P, structure = _mixed_plant()
    if not mixed:
        structure = as_block_structure([[1, 1], [1, 1], [1, 2]])
    K, CL, _, _ = fr.hinfsyn(P, 1, 1)
    w = np.logspace(-2, 2, 60)
    Nw = freqresp(CL, w)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        mu = fr.mussv(Nw, structure, w, lower=False)
    targets = scaling_targets(Nw, w, structure, mu, mu.peak_upper)
    fit = fit_scalings(Nw, structure, targets, max_order=3, max_g_order=2, tol=0.01)
    plant = ScaledPlant(P, 1, 1, structure, fit)
    for beta in (mu.peak_upper, 1.5 * mu.peak_upper):
        sv = np.linalg.svd(freqresp(fr.lower_lft(plant.at(beta), K), w), compute_uv=False)
        rho = scaled_bound(Nw, structure, fit.magnitudes(w), fit.g_values(w), beta)
        np.testing.assert_allclose(sv[:, 0], rho, rtol=1e-7, atol=1e-9)
    # the fitted scalings in mussv's form certify the same level with mussv's residual
    level = certified_level(Nw, structure, fit.magnitudes(w), fit.g_values(w))
    residual = fit.scalings(structure, w).residual(Nw, level)
    np.testing.assert_allclose(residual, 0.0, atol=1e-8)


def test_automatic_order_meets_the_tolerance():
    """On a D-K problem (the distillation column of Skogestad & Postlethwaite, sec. 8.12.4)
    the fitted scalings reproduce the target bound to 2 % at an order within the cap, and a
    higher tolerance never needs a higher order."""
    G = ct.append(ct.ss(ct.tf([1], [75, 1])), ct.ss(ct.tf([1], [75, 1]))) * \
        np.array([[87.8, -86.4], [108.2, -109.6]])
    gp = fr.robust_performance_plant(G, ct.tf([1, 0.2], [0.5, 1]),
                                     0.5 * ct.tf([10, 1], [10, 1e-5]),
                                     kind="input_multiplicative", structure="diagonal")
    K, CL, _, _ = fr.hinfsyn(gp.P, gp.nmeas, gp.ncon)
    w = np.logspace(-3, 3, 61)
    Nw = freqresp(CL, w)
    mu = fr.mussv(Nw, gp.blocks, w, lower=False)
    targets = scaling_targets(Nw, w, gp.blocks, mu, mu.peak_upper)
    np.testing.assert_allclose(targets.rho, mu.upper / mu.peak_upper, rtol=1e-6)
    tight = fit_scalings(Nw, gp.blocks, targets, max_order=6, max_g_order=0, tol=0.02)
    loose = fit_scalings(Nw, gp.blocks, targets, max_order=6, max_g_order=0, tol=0.1)
    assert tight.error <= 0.02 and max(tight.orders) <= 6 and tight.orders[-1] == 0
    assert loose.error <= 0.1 and max(loose.orders) <= max(tight.orders)
    assert np.all(tight.rho >= targets.rho * (1 - 1e-6))       # the optimum is the target
