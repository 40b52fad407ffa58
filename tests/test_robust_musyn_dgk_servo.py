"""D,G-K iteration (Young 1996) on the demo's two-mass servo with two non-repeated real
parameters (load inertia, shaft stiffness): the structure where mussv's optimal D,G scalings
are far from unique (an H-infinity design leaves mu flat over the resonance band) and the
least-squares fits of the targets are poor, so the rational scalings are refined on the bound
(:mod:`flexrobust.robust.dscale_refine`). The design must improve clearly on the H-infinity
start, and its certificate must hold for sampled parameters (main loop theorem)."""

import warnings

import control as ct
import numpy as np
import pytest

import flexrobust as fr
from flexrobust import demo
from flexrobust.errors import NumericalWarning
from flexrobust.uncertain import feedback, ureal


def two_mass_servo():
    """Generalised plant ``[r; u] -> [W_S e; W_U u; e]`` of the demo servo (design model:
    double integrators shifted to -1e-5), the inertias entering as divisions."""
    s = ct.tf("s")
    J_L = ureal("J_L", 6.0e-4, percent=50)
    k = ureal("k", 0.8, percent=30)
    integ = 1 / (s + 1e-5) ** 2
    motor, load = integ / demo.J_M, integ / J_L
    G = load * feedback(demo.C_SHAFT * s + k, motor + load) * motor
    return demo._generalized_plant(G)


@pytest.fixture(scope="module")
def servo_result():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        return fr.musyn(two_mass_servo(), 1, 1, max_iter=3, method="dgk")


def test_dgk_improves_clearly_on_the_hinf_start(servo_result):
    """Before the refinement on the bound and the D-K fallback the first D,G-K step was
    rejected (fit error 3.85) and the iteration stopped at the H-infinity design (mu 1.63);
    three steps now bring the certified peak below 0.75 of it."""
    res = servo_result
    assert [b.kind for b in res.blocks] == ["real", "real", "full"]
    assert res.history[0].mu_peak == pytest.approx(1.63, rel=0.02)
    assert res.mu_peak < 0.75 * res.history[0].mu_peak
    accepted = [it.mu_peak for it in res.history if it.accepted]
    assert all(b < a for a, b in zip(accepted, accepted[1:]))


def test_certificate_holds_for_sampled_parameters(servo_result):
    """For normalised parameters within ``min(1, 1/mu_peak)`` of the nominal (50 uniform
    samples and the vertices) the closed loop is stable with ``||F_l(P, K)||_inf <=
    mu_peak`` (main loop theorem; the mixed bound is tight here - a vertex attains it - so
    the comparison allows hinfnorm's relative tolerance)."""
    res = servo_result
    usys = two_mass_servo()
    radius = min(1.0, 1.0 / res.mu_peak)
    rng = np.random.default_rng(3)
    deltas = [(a, b) for a in (-1, 1) for b in (-1, 1)] + \
        [tuple(rng.uniform(-1, 1, 2)) for _ in range(50)]
    for dj, dk in deltas:
        CL = fr.lower_lft(usys.substitute_normalized(J_L=radius * dj, k=radius * dk), res.K)
        assert fr.stability_margin(CL) > 0
        assert fr.hinfnorm(CL).gain <= res.mu_peak * (1 + 1e-6)
