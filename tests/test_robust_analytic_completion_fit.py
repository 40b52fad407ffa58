"""Tests of the fast scaling fits (analytic completion + Sanathanan-Koerner on the bilinear
circle): the completions against systems whose phase / real part is known in closed form,
recovery of known systems, admissibility of every fit (property test), and bad data."""

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexrobust.errors import DataError
from flexrobust.lti.freqresp import freqresp
from flexrobust.robust.analytic_completion_fit import (RANGE_MARGIN, ZETA_MIN,
                                                       fit_imaginary_part, fit_minimum_phase,
                                                       imaginary_completion,
                                                       minimum_phase_response)


def response(sys, w):
    return freqresp(sys, w)[:, 0, 0]


def test_bode_phase_of_a_minimum_phase_system():
    """Bode's gain-phase relation: the phase of a stable minimum-phase system follows from its
    magnitude. Exact for log-magnitude piecewise linear in log-frequency, so on 400 points over
    8 decades the error is the discretisation error only (below 0.01 deg here)."""
    G = ct.tf([1, 0.5], [1, 20]) * ct.tf([1, 3], [1, 0.01])
    w = np.logspace(-4, 4, 400)
    H = response(G, w)
    rebuilt = minimum_phase_response(w, np.abs(H))
    np.testing.assert_allclose(np.abs(rebuilt), np.abs(H), rtol=1e-12)
    assert np.max(np.abs(np.angle(rebuilt / H))) < np.deg2rad(0.01)


def test_integrator_slope_gives_minus_90_degrees():
    """Closed form: a magnitude 1/w over the whole axis (extended flat outside the data, so
    only far inside the data range) has phase -pi/2."""
    w = np.logspace(-6, 6, 241)
    ph = np.angle(minimum_phase_response(w, 1.0 / w))
    mid = (w > 1e-2) & (w < 1e2)
    np.testing.assert_allclose(ph[mid], -np.pi / 2, atol=2e-3)


def test_imaginary_completion_recovers_the_real_part():
    """Kramers-Kronig: Im F fixes a stable F up to a real constant."""
    F = ct.tf([2, 0], [1, 0.4, 4]) + ct.tf([1], [1, 1])
    w = np.logspace(-2, 2, 300)
    Fw = response(F, w)
    Fc = imaginary_completion(w, Fw.imag, 2.0)
    np.testing.assert_array_equal(Fc.imag, Fw.imag)
    offset = np.median(Fc.real - Fw.real)
    assert np.max(np.abs(Fc.real - Fw.real - offset)) < 2e-2 * np.max(np.abs(Fw))


@pytest.mark.parametrize("order", [1, 2, 3])
def test_fit_recovers_a_minimum_phase_magnitude(order):
    """A magnitude of order n is fitted at order n to < 0.05 dB (least squares on exact data:
    the residual is only the completion's discretisation error, ~0.2 deg of phase at 33
    points per decade)."""
    parts = [ct.tf([1, 0.05], [1, 1.0]), ct.tf([1, 3.0, 25.0], [1, 6.0, 9.0]),
             ct.tf([1, 200.0], [1, 20.0])]
    G = parts[0]
    for p in parts[1:order]:
        G = G * p
    w = np.logspace(-3, 3, 200)
    d = np.abs(response(G, w))
    fit = fit_minimum_phase(w, d, G.den[0][0].size - 1, np.ones(w.size))
    err_db = 20 * np.log10(np.abs(fit.response(w)) / d)
    assert np.max(np.abs(err_db)) < 0.05
    sysw = response(fit.system(), w)
    np.testing.assert_allclose(sysw, fit.response(w), rtol=1e-8)


def test_fit_recovers_the_imaginary_part():
    F = ct.tf([2, 0], [1, 0.4, 4]) + ct.tf([1], [1, 1])
    w = np.logspace(-2, 2, 200)
    Fw = response(F, w)
    fit = fit_imaginary_part(w, Fw.imag, 3, np.ones(w.size))
    assert np.max(np.abs(fit.response(w).imag - Fw.imag)) < 0.02 * np.max(np.abs(Fw.imag))
    assert np.all(fit.poles.real < 0)
    np.testing.assert_allclose(response(fit.system(), w), fit.response(w), rtol=1e-9,
                               atol=1e-12)
    assert fit_imaginary_part(w, Fw.imag, 0, np.ones(w.size)).order == 0


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 5), st.lists(st.floats(-3, 3), min_size=6, max_size=6),
       st.integers(0, 10_000))
def test_every_fit_is_admissible(order, knots, seed):
    """Property: whatever the data, the D fit is stable, minimum phase and biproper, its roots
    stay within the data range widened by RANGE_MARGIN and damped at least ZETA_MIN, and its
    realisation has the promised response."""
    rng = np.random.default_rng(seed)
    w = np.logspace(-2, 2, 40)
    logd = np.interp(np.log(w), np.linspace(np.log(w[0]), np.log(w[-1]), 6), knots)
    d = np.exp(logd + 0.3 * rng.standard_normal(w.size))
    fit = fit_minimum_phase(w, d, order, rng.uniform(0.01, 1.0, w.size))
    roots = np.concatenate([fit.zeros, fit.poles])
    assert fit.zeros.size == fit.poles.size <= order and fit.gain > 0
    if roots.size:
        assert np.all(-roots.real >= ZETA_MIN * np.abs(roots) * (1 - 1e-9))
        assert np.all(np.abs(roots) <= w[-1] * RANGE_MARGIN * (1 + 1e-9))
        assert np.all(np.abs(roots) >= w[0] / RANGE_MARGIN * (1 - 1e-9))
    sys = fit.system()
    assert sys.nstates == fit.order
    np.testing.assert_allclose(response(sys, w), fit.response(w), rtol=1e-7)


def test_bad_data():
    w = np.logspace(-1, 1, 10)
    with pytest.raises(DataError, match="positive"):
        fit_minimum_phase(w, -np.ones(10), 1, np.ones(10))
    with pytest.raises(DataError, match="increasing"):
        fit_minimum_phase(w[::-1], np.ones(10), 1, np.ones(10))
    with pytest.raises(DataError, match="one value per frequency"):
        fit_imaginary_part(w, np.ones(9), 1, np.ones(10))
    with pytest.raises(DataError, match="finite"):
        fit_minimum_phase(w, np.full(10, np.nan), 1, np.ones(10))
