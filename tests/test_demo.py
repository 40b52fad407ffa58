"""The bundled example of ``make demo``: its story must hold (the nominal H-infinity design is
not robust, the mu design is) and its claims must be checkable."""

import json
import warnings
from pathlib import Path

import control as ct
import numpy as np
import pytest

from flexrobust import demo
from flexrobust.errors import NumericalWarning
from flexrobust.lti.freqresp import freqresp


@pytest.fixture(scope="module")
def run_with_warnings():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", NumericalWarning)
        res = demo.run(samples=12, figures=False)
    return res, [w for w in caught if issubclass(w.category, NumericalWarning)]


@pytest.fixture(scope="module")
def result(run_with_warnings):
    return run_with_warnings[0]


def test_only_the_demos_own_calls_warn(run_with_warnings):
    """musyn's K-steps and peak search keep their numerical warnings to themselves (they
    use neither the H-infinity lower bound nor loose bounds below the peak); what reaches the
    user is about the results it reports: here the nominal design's uncertified optimum."""
    _, caught = run_with_warnings
    assert {Path(w.filename).name for w in caught} <= {"demo.py"}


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
