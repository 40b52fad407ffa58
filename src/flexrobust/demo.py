"""The bundled example behind ``make demo``: a flexible servo with an unknown payload, from an
uncertain model to controllers with robustness certificates.

Plant (the two-mass idealisation of a flexible joint, 000 ch. 2, and of a flexible link with
payload, 003): motor inertia ``J_m`` driven by the torque ``u``, a shaft of stiffness ``k`` and
damping ``c`` to the load inertia ``J_L``; the load angle is measured (noncollocated). Built as
the physical interconnection (Newton's law for each inertia, the shaft torque
``tau = (c s + k)(theta_m - theta_L)`` closing the loop), so each uncertain parameter enters
once:

    theta_L / u = (c s + k) / (s^2 (J_m J_L s^2 + c (J_m + J_L) s + k (J_m + J_L)))

with ``J_L`` (the payload, +-50 %) and ``k`` (+-30 %) uncertain real parameters. The steps:

1. the uncertain model from ``ureal`` elements and ordinary arithmetic;
2. two controllers for the same weights (``W_S`` on the tracking error, ``W_U`` on the
   control): an H-infinity mixed-sensitivity design for the nominal plant (``hinfsyn``) and a
   mu-synthesis design for the uncertain plant (``musyn``, D,G-K iteration: the parameters are
   real);
3. for each, the robust stability margin over the real parameters (``robstab``: certified on
   frequency intervals, with the smallest destabilising payload and stiffness), the worst-case
   weighted sensitivity (``wcgain``: robust performance) and a Monte Carlo check on sampled
   plants;
4. figures: sampled plants, sensitivities of both designs against ``1/|W_S|``, mu of the loops.

``python -m flexrobust.demo [--out DIR]`` prints the headline numbers and writes ``results.json``
and PNG figures to DIR (default ``demo-output``).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from dataclasses import dataclass

import control as ct
import numpy as np

from .lti.freqresp import freqresp
from .report.files import write_figures, write_json
from .robust.hinfsyn import hinfsyn
from .robust.interconnections import mixsyn_plant
from .robust.musyn import musyn
from .robust.mussv import mussv
from .robust.robstab import robstab
from .robust.wcgain import wcgain
from .uncertain import append, feedback, ureal

__all__ = ["DemoResult", "run", "main"]

log = logging.getLogger(__name__)

J_M = 2.0e-4        # motor + gear inertia, kg m^2
C_SHAFT = 2.0e-3    # shaft damping, N m s/rad
DESIGN_SHIFT = 1e-5  # rad/s: the design models' integrators are shifted by this (see _designs)


@dataclass(frozen=True)
class DemoResult:
    """Numbers, figures and the two controllers of the demo (see the module docstring);
    ``controllers`` maps ``"hinf"`` and ``"mu"`` to the designs of the numbers' sections."""

    numbers: dict
    figures: dict
    controllers: dict


def uncertain_servo(integrator_shift: float = 0.0):
    """The uncertain two-mass servo ``theta_L / u`` (module docstring); ``integrator_shift``
    moves the double integrators to ``-integrator_shift`` (design models only)."""
    s = ct.tf("s")
    J_L = ureal("J_L", 6.0e-4, percent=50)     # payload inertia, kg m^2
    k = ureal("k", 0.8, percent=30)            # shaft stiffness, N m/rad
    integrators = 1 / (s + integrator_shift) ** 2
    motor, load = integrators / J_M, (1 / J_L) * integrators   # theta = tau_net / (J s^2)
    shaft_torque = feedback(C_SHAFT * s + k, motor + load)  # per unit of motor-side angle
    return load * shaft_torque * motor


def weights():
    """Performance weights: ``|S| < 1/|W_S|`` (integral action, 5 rad/s bandwidth, peak < 2)
    and ``|K S| < 1/|W_U|`` (controller roll-off above 20 rad/s, below the shaft resonance
    at 50-100 rad/s, where the payload and stiffness move it)."""
    s = ct.tf("s")
    W_S = (s / 2 + 5.0) / (s + 5.0e-3)
    W_U = 0.02 * (s / 20 + 1) ** 2 / (s / 2000 + 1) ** 2
    return W_S, W_U


def _generalized_plant(G):
    """``[r; u] -> [W_S e; W_U u; e]`` with ``e = r - G u`` (uncertain when G is)."""
    W_S, W_U = weights()
    fan = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])             # [r; u] -> [r; u; u]
    mix = np.array([[1.0, -1.0, 0.0], [0.0, 0.0, 1.0], [1.0, -1.0, 0.0]])  # -> [e; u; e]
    return append(W_S, W_U, 1.0) * mix * append(1.0, G, 1.0) * fan


def _designs():
    """The H-infinity design (nominal plant) and the mu design (uncertain plant). The double
    integrator violates assumption (A4) of the standard problem (the reference does not excite
    it), so the design models have it shifted by DESIGN_SHIFT (the usual remedy); every
    analysis uses the true plant. The shift must sit well below the lowest corner of the
    weights (5e-3 rad/s): with 1e-3 the mu design stabilises the shifted model but leaves the
    true loop with a pole at +3e-3 rad/s, which robstab reports as nominal instability."""
    G_design = uncertain_servo(DESIGN_SHIFT)
    W_S, W_U = weights()
    P, _, nmeas, ncon = mixsyn_plant(G_design.nominal, W_S, W_U)
    hinf = hinfsyn(P, nmeas, ncon)
    mu = musyn(_generalized_plant(G_design), 1, 1, max_iter=8)
    return hinf, mu


def _analyse(G, K, samples):
    W_S, _ = weights()
    rs = robstab(feedback(G * K, 1))
    wc = wcgain(W_S * feedback(1, G * K))
    omega = np.logspace(-1, 3, 600)
    unstable, worst = 0, 0.0
    for Gk in samples:
        S = ct.feedback(1, Gk * K)
        if np.any(np.real(ct.poles(S)) >= 0):
            unstable += 1
            continue
        worst = max(worst, float(np.abs(freqresp(W_S * S, omega)).max()))
    numbers = {"controller_order": K.nstates,
               "stability_margin": [rs.lower, rs.upper],
               "robustly_stable": rs.is_robustly_stable,
               "critical_frequency": rs.critical_frequency,
               "destabilizing": rs.destabilizing,
               "worst_case_weighted_sensitivity": [wc.lower, wc.upper],
               "worst_case_frequency": wc.critical_frequency,
               "worst_case_parameters": wc.worst_perturbation,
               "samples_unstable": unstable,
               "samples_worst_weighted_sensitivity": worst}
    return numbers, rs


def _figures(G, controllers, robstabs, samples, omega):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    W_S, _ = weights()
    figs = {}
    fig, ax = plt.subplots(figsize=(7, 4))
    for Gk in samples:
        ax.loglog(omega, np.abs(freqresp(Gk, omega)[:, 0, 0]), color="0.7", lw=0.8)
    ax.loglog(omega, np.abs(freqresp(G.nominal, omega)[:, 0, 0]), "k", lw=1.5, label="nominal")
    ax.set(xlabel="frequency (rad/s)", ylabel="|theta_L / u| (rad/(N m))",
           title="Flexible servo: nominal and sampled plants")
    ax.legend()
    figs["plants"] = fig

    fig, axes = plt.subplots(1, len(controllers), figsize=(11, 4), sharey=True)
    for ax, (name, K) in zip(np.atleast_1d(axes), controllers.items()):
        for Gk in samples:
            S = ct.feedback(1, Gk * K)
            ax.loglog(omega, np.abs(freqresp(S, omega)[:, 0, 0]), color="0.7", lw=0.8)
        ax.loglog(omega, 1 / np.abs(freqresp(W_S, omega)[:, 0, 0]), "r--", label="1/|W_S|")
        ax.set(xlabel="frequency (rad/s)", title=f"|S| of the sampled loops: {name}")
        ax.legend()
    np.atleast_1d(axes)[0].set_ylabel("|S|")
    figs["sensitivity"] = fig

    fig, ax = plt.subplots(figsize=(7, 4))
    for name, K in controllers.items():
        lft = feedback(G * K, 1).to_lft()
        M11 = freqresp(lft.M, omega)[:, :lft.nz, :lft.nw]
        ax.semilogx(omega, mussv(M11, lft.blocks, omega).upper, label=f"{name}: mu upper")
        ax.axhline(1 / robstabs[name].lower, ls=":", color=ax.lines[-1].get_color(),
                   label=f"{name}: certified peak (all frequencies)")
    ax.set(xlabel="frequency (rad/s)", ylabel="mu (robust stability)",
           title="mu of the loops over the real parameters")
    ax.legend()
    figs["mu"] = fig
    return figs


def run(*, samples: int = 40, seed: int = 1, figures: bool = True) -> DemoResult:
    """Run the demo (module docstring)."""
    t0 = time.perf_counter()
    G = uncertain_servo()
    hinf, mu = _designs()
    sampled = G.sample(samples, seed=seed)
    controllers = {"H-infinity (nominal)": hinf.K, "mu-synthesis (D,G-K)": mu.K}
    results, robstabs = {}, {}
    for (name, K), key in zip(controllers.items(), ("hinf", "mu")):
        results[key], robstabs[name] = _analyse(G, K, sampled)
    results["hinf"]["nominal_gamma"] = hinf.gamma
    results["mu"]["mu_peak_robust_performance"] = mu.mu_peak
    results["mu"]["iterations"] = len(mu.history) - 1
    results["mu"]["best_iteration"] = max(h.index for h in mu.history if h.accepted)
    results["mu"]["stop_reason"] = mu.stop_reason
    numbers = {
        "plant_elements": {name: {"nominal": el.nominal, "range": list(el.range)}
                           for name, el in G.elements.items()},
        "lft_blocks": G.to_lft().blocks.to_matlab().tolist(),
        **results,
        "samples": samples,
        "seconds": time.perf_counter() - t0,
    }
    omega = np.logspace(-1, 3, 600)
    figs = _figures(G, controllers, robstabs, sampled[:20], omega) if figures else {}
    return DemoResult(numbers, figs, {"hinf": hinf.K, "mu": mu.K})


def _fmt(values: dict) -> str:
    return ", ".join(f"{k} = {v:.4g}" for k, v in values.items()) or "none found"


def _print(numbers: dict) -> None:
    els = ", ".join(f"{n} in [{v['range'][0]:.3g}, {v['range'][1]:.3g}]"
                    for n, v in numbers["plant_elements"].items())
    print(f"uncertain elements: {els}; LFT blocks (MATLAB blk) {numbers['lft_blocks']}")
    rows = [("controller order", lambda r: f"{r['controller_order']}"),
            ("robust stability margin [certified, found]",
             lambda r: "[{:.3f}, {:.3f}]".format(*r["stability_margin"])),
            ("  robustly stable (margin > 1)", lambda r: f"{r['robustly_stable']}"),
            ("  smallest destabilising values", lambda r: _fmt(r["destabilizing"])),
            ("worst-case |W_S S| [found, bound]",
             lambda r: "[{:.3f}, {:.3g}]".format(*r["worst_case_weighted_sensitivity"])),
            ("  at parameters", lambda r: _fmt(r["worst_case_parameters"])),
            (f"samples unstable (of {numbers['samples']})", lambda r: f"{r['samples_unstable']}"),
            ("samples: worst |W_S S|", lambda r: f"{r['samples_worst_weighted_sensitivity']:.3f}")]
    width = max(len(r[0]) for r in rows)
    print(f"{'':<{width}}  {'H-infinity (nominal)':<32}  mu-synthesis (D,G-K)")
    for label, fmt in rows:
        print(f"{label:<{width}}  {fmt(numbers['hinf']):<32}  {fmt(numbers['mu'])}")
    print(f"{'nominal gamma / robust-performance mu':<{width}}  "
          f"{numbers['hinf']['nominal_gamma']:<32.4f}  "
          f"{numbers['mu']['mu_peak_robust_performance']:.4f}")
    mu = numbers["mu"]
    print(f"mu-synthesis: {mu['iterations']} D,G-K iterations, best controller from iteration "
          f"{mu['best_iteration']} (0 = the H-infinity start, D = I); stopped: "
          f"{mu['stop_reason']}")
    print(f"run time {numbers['seconds']:.1f} s")


def main(argv=None) -> int:
    """Command line of ``make demo``."""
    parser = argparse.ArgumentParser(prog="python -m flexrobust.demo", description=__doc__
                                     .splitlines()[0])
    parser.add_argument("--out", default="demo-output", help="output folder")
    parser.add_argument("--samples", type=int, default=40, help="Monte Carlo samples")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    result = run(samples=args.samples)
    _print(result.numbers)
    write_json(result.numbers, f"{args.out}/results.json")
    for path in write_figures(result.figures, args.out):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
