"""Tests of mussv with repeated real scalar blocks (the analytic-centre kernel
:mod:`flexrobust.robust.mu_upper_centers`), decision levels (``target``), warm-start bookkeeping,
and wcgain / robstab on a system whose real parameter enters several times.

References: an SDP solver (cvxpy + Clarabel) for the optimal D,G bound, brute force over the
real parameters for mu and for the worst-case gain, and the certificate of the returned scalings.
"""

import warnings

import control as ct
import numpy as np
import pytest

import flexrobust as fr
from flexrobust.robust.mu_lmi import dg_lmi_margin
from flexrobust.robust.mussv import MuScalings, mu_upper_bound
from flexrobust.uncertain import as_block_structure

s = ct.tf("s")


def crandn(rng, *shape):
    return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)


@pytest.mark.parametrize("blk", [[[-2, 0], [-2, 0], [-2, 0]],
                                 [[-3, 0], [-2, 0], [2, 2]],
                                 [[-2, 0], [2, 0], [1, 1], [-1, 0]]])
def test_repeated_real_upper_is_the_optimal_lmi_bound(blk):
    """The SDP solver finds the LMI feasible at upper (1 + 2e-3) and infeasible at
    upper (1 - 2e-3): mussv returns the optimal D,G bound to 2e-3, certified by its scalings."""
    bs = as_block_structure(blk)
    M = crandn(np.random.default_rng(21), 3, *bs.m_shape)
    res = fr.mussv(M, bs)
    assert np.all(res.converged)
    assert np.all(res.scalings.residual(M, res.upper) < 1e-9)
    assert np.all(res.lower <= res.upper)
    for k in range(M.shape[0]):
        assert dg_lmi_margin(M[k], bs, res.upper[k] * (1 + 2e-3)) > 0
        assert dg_lmi_margin(M[k], bs, res.upper[k] * (1 - 2e-3)) < 0


def real_mu_brute_force(M, reps, n_grid=4001):
    """Real mu of a real M for two repeated real scalars d1 I_reps[0], d2 I_reps[1] (reps[1] = 2):
    1 / min max(|d1|, |d2|) over det(I - M diag(d1 I, d2 I)) = 0, scanning d1 and solving the
    quadratic in d2 (det is a polynomial of degree 2 in d2, fitted exactly from 3 values)."""
    n1 = reps[0]
    best = np.inf
    for d1 in np.linspace(-3.0, 3.0, n_grid):
        vals = [np.linalg.det(np.eye(M.shape[0]) - M @ np.diag([d1] * n1 + [d2] * reps[1]))
                for d2 in (-1.0, 0.0, 1.0)]
        c = np.polyfit([-1.0, 0.0, 1.0], vals, 2)
        for r in np.roots(c):
            if abs(r.imag) < 1e-9:
                best = min(best, max(abs(d1), abs(r.real)))
    return 1.0 / best


def test_repeated_real_on_real_matrix_brackets_brute_force():
    """mu from brute force (real matrix, two repeated real scalars; the d1 grid resolves it to
    ~2e-3) lies between the bounds, and the lower bound is attained by a destabilising
    perturbation of norm 1 / lower (so lower <= mu exactly)."""
    rng = np.random.default_rng(22)
    M = rng.standard_normal((4, 4))
    res = fr.mussv(M, [[-2, 0], [-2, 0]])
    mu = real_mu_brute_force(M, (2, 2))
    assert res.upper >= mu * (1 - 1e-9)
    assert res.lower == pytest.approx(mu, rel=2e-3)
    assert res.lower <= res.upper
    assert abs(np.linalg.det(np.eye(4) - M @ res.delta)) < 1e-8
    assert np.linalg.norm(res.delta, 2) * res.lower == pytest.approx(1.0, rel=1e-9)


def test_target_decides_and_keeps_a_certificate():
    """With a decision level a point stops once its bound is below the level (then the
    scalings certify it) or the optimum is estimated above it (then the bound is not below the
    optimum); both count as converged."""
    bs = as_block_structure([[-3, 0], [-2, 0], [2, 2]])
    M = crandn(np.random.default_rng(23), 6, *bs.m_shape)
    full = fr.mussv(M, bs, lower=False)
    level = full.upper * np.array([1.2, 1.05, 1.01, 0.99, 0.9, 0.5])
    dec = fr.mussv(M, bs, lower=False, target=level)
    assert np.all(dec.converged)
    assert np.all(dec.scalings.residual(M, dec.upper) < 1e-9)
    above = level > full.upper
    assert np.all(dec.upper[above] < level[above])
    assert np.all(dec.upper[~above] >= full.upper[~above] * (1 - 2e-4))
    np.testing.assert_array_equal(mu_upper_bound(M, bs, target=level) < level, above)
    with pytest.raises(fr.InputError, match="target"):
        fr.mussv(M, bs, target=-1.0)
    with pytest.raises(fr.InputError, match="target"):
        fr.mussv(M, bs, target=[1.0, 2.0])


def test_scalings_replaced_and_concatenated():
    bs = as_block_structure([[-2, 0], [1, 1]])
    M = crandn(np.random.default_rng(24), 5, *bs.m_shape)
    sc = fr.mussv(M, bs, lower=False).scalings
    parts = MuScalings.concatenate([sc.select(slice(0, 2)), sc.select(slice(2, 5))])
    np.testing.assert_allclose(parts.left(), sc.left())
    np.testing.assert_allclose(parts.ghat(), sc.ghat())
    other = fr.mussv(M[[1, 3]] * 2.0, bs, lower=False).scalings
    rep = sc.replaced([1, 3], other)
    np.testing.assert_allclose(rep.left()[[1, 3]], other.left())
    np.testing.assert_allclose(rep.left()[[0, 2, 4]], sc.left()[[0, 2, 4]])
    with pytest.raises(fr.FlexRobustError, match="same structure"):
        sc.replaced([0], fr.mussv(M[:1], [[2, 0], [1, 1]], lower=False).scalings)
    with pytest.raises(fr.FlexRobustError, match="one structure"):
        MuScalings.concatenate([])


def _resonator(k):
    """k / (s^2 + 0.2 k s + k^2)-type loop in which k enters three times."""
    return fr.feedback(k / (s ** 2 + 0.2 * k * s + k * k), 0.5)


def _peak_gain(kv, w):
    num = kv
    den = -w ** 2 + 0.2j * kv * w + kv * kv
    G = num / den
    return np.abs(G / (1 + 0.5 * G)).max()


def test_wcgain_and_robstab_with_a_repeated_real_parameter():
    """k enters three times (a repeated real block of the LFT): wcgain's bounds bracket the
    brute-force worst case over k and match it to the bisection resolution; robstab finds the
    margin 2.5 (k = 2 - 2.5 * 0.8 = 0 puts a double pole at s = 0) and certifies 99 % of it."""
    k = fr.ureal("k", 2.0, percent=40)
    T = _resonator(k)
    blocks = T.to_lft().blocks
    assert any(b.kind == "real" and b.rows > 1 for b in blocks)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fr.NumericalWarning)
        wc = fr.wcgain(T)
        rs = fr.robstab(T)
    w = np.linspace(0.0, 6.0, 6001)
    brute = max(_peak_gain(kv, w) for kv in np.linspace(1.2, 2.8, 801))
    assert wc.lower <= brute * (1 + 1e-6)
    assert wc.upper >= brute * (1 - 1e-6)
    assert wc.upper == pytest.approx(brute, rel=2e-4)
    assert wc.lower == pytest.approx(brute, rel=2e-4)
    gain = np.abs(fr.freqresp(T.substitute(**wc.worst_perturbation),
                              [wc.critical_frequency])).max()
    assert gain == pytest.approx(wc.lower, rel=1e-6)
    assert rs.upper == pytest.approx(2.5, rel=1e-6)
    assert 0.99 * rs.upper <= rs.lower <= rs.upper
