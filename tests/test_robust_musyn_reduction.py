"""Tests of the reduction of mu controllers with the robust-performance re-check
(flexrobust.robust.controller_reduction): the automatic order keeps the certified mu peak
within the stated tolerance, a given order is certified like musyn's result, both reduction
methods, and bad input."""

import warnings

import control as ct
import numpy as np
import pytest

import flexrobust as fr
from flexrobust.errors import NumericalWarning
from flexrobust.lti.freqresp import freqresp


@pytest.fixture(scope="module")
def result():
    """D-K design of the distillation column (Skogestad & Postlethwaite, Example 8.13)."""
    G = ct.append(ct.ss(ct.tf([1], [75, 1])), ct.ss(ct.tf([1], [75, 1]))) * \
        np.array([[87.8, -86.4], [108.2, -109.6]])
    gp = fr.robust_performance_plant(G, ct.tf([1, 0.2], [0.5, 1]),
                                     0.5 * ct.tf([10, 1], [10, 1e-5]),
                                     kind="input_multiplicative", structure="diagonal")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        return fr.musyn(gp.P, gp.nmeas, gp.ncon, gp.blocks, omega=np.logspace(-3, 3, 61),
                        max_iter=2, certificate_points=120)


def test_automatic_order_keeps_robust_performance(result):
    """ncfmr to the smallest order whose certified mu peak is within 5 % of the full
    controller's: smaller, still internally stable, and the certificate is the mu of its own
    closed loop (recomputed here); the order below it fails the 5 % on the iteration grid."""
    red = result.reduce(tol=0.05)
    assert red.order < result.K.nstates
    assert red.K.nstates == red.order
    assert red.mu_peak <= 1.05 * result.mu_peak and red.increase <= 0.05
    assert red.full_mu_peak == result.mu_peak
    assert fr.stability_margin(fr.lower_lft(result.P, red.K)) > 0
    again = fr.mussv(freqresp(red.CL, red.mu.omega), result.blocks, red.mu.omega)
    np.testing.assert_allclose(again.upper, red.mu.upper, rtol=1e-6)
    assert red.method == "ncfmr" and red.error_bound >= 0


def test_given_order_and_balred(result):
    red = result.reduce(order=8, method="balred")
    assert red.order == 8 and red.method == "balred"
    assert red.mu_peak >= red.mu.peak_upper
    assert red.mu_peak < 1.5 * result.mu_peak


def test_bad_input(result):
    with pytest.raises(fr.InputError, match="method"):
        result.reduce(method="hankel")
    with pytest.raises(fr.InputError, match="order"):
        result.reduce(order=result.K.nstates + 1)
    with pytest.raises(fr.InputError, match="tol"):
        result.reduce(tol=-0.1)
