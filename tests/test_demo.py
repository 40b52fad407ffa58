"""The bundled example of ``make demo``: its story must hold (the nominal H-infinity design is
not robust, the mu design is) and its claims must be checkable."""

import json

import control as ct
import numpy as np
import pytest

from flexrobust import demo
from flexrobust.lti.freqresp import freqresp


@pytest.fixture(scope="module")
def result():
    return demo.run(samples=12, figures=False)


def test_nominal_design_is_not_robust_and_mu_design_is(result):
    hinf, mu = result.numbers["hinf"], result.numbers["mu"]
    assert hinf["stability_margin"][0] <= hinf["stability_margin"][1] < 1.0
    assert not hinf["robustly_stable"]
    assert 1.0 < mu["stability_margin"][0] <= mu["stability_margin"][1]
    assert mu["worst_case_weighted_sensitivity"][1] < 1.0
    # no sampled plant beats the certified worst case
    assert mu["samples_unstable"] == 0
    assert mu["samples_worst_weighted_sensitivity"] <= mu["worst_case_weighted_sensitivity"][1]


def test_destabilising_values_of_the_nominal_design_put_a_pole_on_the_axis(result):
    values = result.numbers["hinf"]["destabilizing"]
    G = demo.uncertain_servo().substitute(**values)
    poles = ct.poles(ct.feedback(G * result.controllers["hinf"], 1))
    assert np.min(np.abs(poles.real) / np.maximum(1.0, np.abs(poles))) < 1e-6


def test_worst_case_parameters_reproduce_the_worst_gain(result):
    mu = result.numbers["mu"]
    G = demo.uncertain_servo().substitute(**mu["worst_case_parameters"])
    W_S, _ = demo.weights()
    w = mu["worst_case_frequency"]
    gain = abs(freqresp(W_S * ct.feedback(1, G * result.controllers["mu"]),
                        np.array([w]))[0, 0, 0])
    assert gain == pytest.approx(mu["worst_case_weighted_sensitivity"][0], rel=1e-6)


def test_main_writes_results_and_figures(tmp_path, capsys):
    assert demo.main(["--out", str(tmp_path), "--samples", "4"]) == 0
    numbers = json.loads((tmp_path / "results.json").read_text())
    assert numbers["lft_blocks"] == [[-1, 0], [-1, 0]]
    assert {p.name for p in tmp_path.iterdir()} == {"results.json", "plants.png",
                                                     "sensitivity.png", "mu.png"}
    assert "robust stability margin" in capsys.readouterr().out
