"""Tests of wcgain against closed forms, with the worst perturbation substituted back."""

import control as ct
import numpy as np
import pytest

import flexrobust as fr

s = ct.tf("s")


def test_additive_unmodelled_dynamics_closed_form():
    """G = P + W Delta: the worst gain at each frequency is |P| + |W| (align the phases)."""
    d = fr.ultidyn("d", (1, 1))
    P = 1 / (s**2 + 0.6 * s + 1)
    W = 0.2 / (s + 1)
    G = P + W * d
    r = fr.wcgain(G)
    w = np.logspace(-2, 2, 20001)
    expect = (np.abs(fr.freqresp(P, w)) + np.abs(fr.freqresp(W, w))).max()
    assert r.lower == pytest.approx(expect, rel=1e-4)
    assert r.upper == pytest.approx(expect, rel=1e-3)
    assert r.lower <= r.upper
    worst = G.substitute(**r.worst_perturbation)
    gain = np.abs(fr.freqresp(worst, [r.critical_frequency])).max()
    assert gain == pytest.approx(r.lower, rel=1e-6)


def test_complex_and_real_parameters_where_slicot_cannot_give_the_zeros():
    """The automatic grid of this loop's M once asked SLICOT (AB08ND) for its zeros, which
    rejected its own workspace size and stopped wcgain; the grid now does without them. The
    worst perturbation reproduces the lower bound, and no sampled plant beats the upper."""
    a = fr.ureal("a", 4.8, range=(1.6, 8.0))
    b = fr.ureal("b", 1.17, plusminus=0.5)
    g = fr.ucomplex("g", 2.9, radius=0.84)
    T = fr.feedback(g * 5 / (s**2 + a * s + b), 1)
    r = fr.wcgain(T)
    assert 0 < r.lower <= r.upper <= r.lower * 1.01
    gain = np.abs(T.freqresp([r.critical_frequency], **r.worst_perturbation)).max()
    assert gain == pytest.approx(r.lower, rel=1e-6)
    w = np.logspace(-2, 3, 2000)
    for values in T.sample_values(20, seed=1):
        assert np.abs(T.freqresp(w, **values)).max() <= r.upper * (1 + 1e-9)


def test_real_parameter_worst_case_at_dc():
    """1 / (s + k), k in [1, 2]: the worst gain is 1 at w = 0 with k = 1."""
    k = fr.ureal("k", 1.5, range=(1.0, 2.0))
    r = fr.wcgain(1 / (s + k))
    assert r.lower == pytest.approx(1.0, rel=1e-6)
    assert r.upper == pytest.approx(1.0, rel=1e-3)
    assert r.critical_frequency == pytest.approx(0.0, abs=1e-9)
    assert r.worst_perturbation["k"] == pytest.approx(1.0, rel=1e-9)


def test_not_robustly_stable_gives_infinite_upper_bound():
    d = fr.ultidyn("d", (1, 1))
    T = fr.feedback(2 / (s + 1) * (1 + d), 1)     # |W T| = 2/3 ... then Delta = -1 makes 0 gain
    T2 = fr.feedback(2 / (s + 1) * (1 + 2 * d), 1)  # margin 0.75 < 1
    assert np.isfinite(fr.wcgain(T).upper)
    assert fr.wcgain(T2).upper == np.inf


def test_unstable_nominal_rejected():
    k = fr.ureal("k", 1.0, percent=10)
    with pytest.raises(fr.AssumptionError, match="unstable"):
        fr.wcgain(k / (s - 1))
