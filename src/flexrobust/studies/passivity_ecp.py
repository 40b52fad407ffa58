"""002's study on the ECP torsional apparatus: mu*, stability boundaries, tracking, adaptation.

Reproduces 002 sec. 5 with :class:`flexrobust.models.TorsionalApparatus` and
:mod:`flexrobust.design.passivity`:

* for every inertia configuration of 002 Table 2: ``mu*`` from the mass matrices (002 eq. (21)),
  the mass-dominance check and the exact passivity limit; the stability boundary of the linear,
  undamped model under 002's PD on the mu-tip rate (``K_d = 0.605 N m s/rad``,
  ``Lambda = 11.8 1/s``) from the eigenvalues (:func:`pd_stability_boundary`), confirmed by
  sampled-data simulations at 3.536 ms just below and above it (energy of the breaking mode
  decays / grows); the boundary with viscous damping (eigenvalues) and with damping, Coulomb
  friction and encoder quantisation (simulation, bisection on ``mu``); a gain sweep (stable over
  ``gain_factors`` just below the boundary, the modes that destabilise just above) -- 002 Fig. 7
  and Table 2;
* tracking of the periodic quintic 0 -> 180 deg in 1 s and back at ``mu = 0.96``: PD, PD with
  feedforward ``M_t rho_d_dd`` (with and without the elastic reference), the adaptive law from a
  zero estimate, with and without the viscous term, and the same law with the true parameter
  held (the fixed-parameter level), on the ideal and the realistic apparatus (002 Fig. 4-5),
  and the adaptive law on configuration 5 at ``mu = 0.55`` (002 Fig. 6).

Damped boundary (a definition 002 does not give): the smallest ``mu`` at which the energy of the
first flexible mode, started at a tip amplitude of ``excitation_deg``, is larger after
``t_boundary`` seconds than at the start (mean over the last two seconds), with the realistic
friction and damping of :meth:`TorsionalApparatus.realistic` and encoder quantisation, found by
bisection to ``boundary_tol``. With Coulomb friction the answer depends on the amplitude.

``run(**overrides)`` returns a :class:`StudyResult`; the command line
``python -m flexrobust.studies.passivity_ecp [--json] [--out DIR] [--<override> VALUE ...]``
prints the headline numbers and writes the figures (PNG).
"""

from __future__ import annotations

import json
import logging
import sys
import warnings
from dataclasses import asdict, dataclass, field

import numpy as np

from ..design.passivity import (AdaptiveTracking, PassivePD, PassiveTracking, mu_star,
                                pd_closed_loop, pd_sampled_closed_loop, pd_stability_boundary)
from ..errors import InputError, NumericalWarning, SimulationError
from ..models.torsional import TORSIONAL_CONFIGURATIONS, TorsionalApparatus
from ..report.files import jsonable
from ..sim import simulate, trajectories
from ._cli import run_study_command

__all__ = ["DEFAULTS", "ConfigurationResult", "StudyResult", "run", "main"]

logger = logging.getLogger(__name__)

#: Overridable parameters of :func:`run` (SI units).
DEFAULTS: dict = {
    "configurations": None,       # indices into 002 Table 2 (None: all ten)
    "kd": 0.605,                  # N m s/rad, 002 sec. 5
    "lam": 11.8,                  # 1/s, 002 sec. 5
    "confirm_offset": 0.005,      # mu offset of the confirming simulations
    "t_confirm": 20.0,            # s
    "simulate_damped": True,      # bisection with friction + quantisation (slowest part)
    "t_boundary": 15.0,           # s
    "boundary_tol": 0.0025,
    "excitation_deg": 5.0,        # tip amplitude of the initial first-mode oscillation
    "gain_factors": [0.1, 0.316, 1.0, 3.16, 10.0],
    "mu_tracking": 0.96,          # 002 Fig. 4-5
    "mu_tracking_config5": 0.55,  # 002 Fig. 6
    "gamma": 0.0124,              # kg m^2 s^2 (12.4 g m^2 s^2), 002 sec. 5
    "gamma_viscous": 0.1,         # N m s^2, chosen for the same ~0.6 s adaptation time
    "tracking": True,             # run the tracking / adaptation part
    "t_tracking": 12.0,           # s (six periods)
    "substeps": 8,
    "figures": True,
}

_PERIOD = 2.0                     # s, the periodic quintic
_DIVERGENCE = 1e6                 # state norm at which a growing run is stopped


@dataclass(frozen=True)
class ConfigurationResult:
    """Results for one inertia configuration (SI units; ``mu`` values dimensionless).

    Attributes
    ----------
    J : list of float
        ``(J1, J2, J3)`` (kg m^2).
    mu_star, mu_star_printed : float
        ``mu*`` from the model's mass matrices and as printed in 002 Table 2.
    mu_exact : float
        Exact passivity limit of the undamped model (modal residues).
    mass_dominance_holds : bool
        Mass-dominance check of 002 sec. 3; ``dominance_ratio`` its measure.
    mu_boundary_linear : float
        Eigenvalue boundary of the linear undamped model under the PD.
    linear_confirmed : bool
        Sampled-data simulations at ``mu_boundary_linear -+ confirm_offset`` decay / grow.
    growth_below, growth_above : float
        Their growth rates of the breaking mode's energy (1/s).
    mu_boundary_viscous : float
        Eigenvalue boundary with the realistic viscous damping only.
    mu_boundary_damped : float
        Simulated boundary with damping, Coulomb friction and quantisation (nan if skipped).
    mu_boundary_measured : float
        002 Table 2.
    shift_damped : float
        ``mu_boundary_damped - mu_star``.
    stable_gain_factors : list of float
        Factors on ``K_d`` for which the loop is stable at ``mu_boundary_linear - 0.01``.
    unstable_modes_above_hz : list of float
        Frequencies (Hz) of the unstable eigenvalues at ``mu_boundary_linear + 0.01``.
    sampled_stable_interval : list of float
        ``[lo, hi]``: the interval of ``mu`` (grid step 0.005) around ``mu_boundary_linear -
        0.01`` on which the sampled loop (3.536 ms, backward-difference rate) of the model with
        the realistic viscous damping is stable (discrete eigenvalues).
    """

    J: list
    mu_star: float
    mu_star_printed: float
    mu_exact: float
    dominance_ratio: float
    mass_dominance_holds: bool
    mu_boundary_linear: float
    linear_confirmed: bool
    growth_below: float
    growth_above: float
    mu_boundary_viscous: float
    mu_boundary_damped: float
    mu_boundary_measured: float
    shift_damped: float
    stable_gain_factors: list
    unstable_modes_above_hz: list
    sampled_stable_interval: list


@dataclass(frozen=True)
class StudyResult:
    """Everything :func:`run` computed.

    Attributes
    ----------
    configurations : tuple of ConfigurationResult
        One per inertia configuration studied.
    ecp : dict
        Nominal instance: natural frequencies (Hz, computed and printed), rigid-mode eigenvalues
        of the PD at ``mu = mu*`` (002 prints -15.7 +- 10.4j).
    tracking : dict
        Peak errors ``rho_mu - rho_d`` and tip errors ``theta_3 - rho_d`` per period (rad),
        adaptation results (final estimates: ``[M_t]`` or ``[M_t, D_v]`` in kg m^2, N m s/rad).
    arrays : dict of ndarray
        Time series behind the figures.
    parameters : dict
        The parameters used (defaults with overrides).
    figures : dict of matplotlib Figure
        ``stability_boundary``, ``tracking``, ``estimates``, ``tracking_config5``.
    """

    configurations: tuple
    ecp: dict
    tracking: dict
    arrays: dict = field(repr=False)
    parameters: dict = field(repr=False)
    figures: dict = field(repr=False)

    def to_json(self) -> dict:
        """The headline numbers as a JSON-serialisable dict."""
        return jsonable({"configurations": [asdict(c) for c in self.configurations],
                          "ecp": self.ecp, "tracking": self.tracking,
                          "parameters": self.parameters})


# ---------------------------------------------------------------------------- parameters
def _parameters(overrides: dict) -> dict:
    unknown = sorted(set(overrides) - set(DEFAULTS))
    if unknown:
        raise InputError(f"unknown override(s) {unknown}; known: {sorted(DEFAULTS)}")
    p = {**DEFAULTS, **overrides}
    idx = list(range(len(TORSIONAL_CONFIGURATIONS))) if p["configurations"] is None \
        else list(p["configurations"])
    if not idx or any(not isinstance(i, (int, np.integer)) or not 0 <= i < 10 for i in idx):
        raise InputError(f"configurations must be indices 0..9 into 002 Table 2; got "
                         f"{p['configurations']!r}")
    p["configurations"] = idx
    for name in ("kd", "lam", "t_confirm", "t_boundary", "boundary_tol", "excitation_deg",
                 "gamma", "gamma_viscous", "t_tracking", "confirm_offset"):
        if not (np.isfinite(float(p[name])) and float(p[name]) > 0):
            raise InputError(f"{name} must be positive; got {p[name]!r}")
    if p["t_boundary"] <= 2.0 or p["t_confirm"] <= 2.0:
        raise InputError("t_boundary and t_confirm must exceed 2 s (the final averaging window)")
    return p


# ---------------------------------------------------------------------------- boundaries
def _mode_energy(model, x: np.ndarray, mode: int) -> np.ndarray:
    """Energy ``(eta_dot^2 + w^2 eta^2)/2`` of one (mass-normalised) mode along states ``x``."""
    modes = model.modes()
    proj = modes.shapes[:, mode] @ model.M
    n = model.M.shape[0]
    eta, eta_dot = x[:, :n] @ proj, x[:, n:] @ proj
    return 0.5 * (eta_dot ** 2 + modes.omega[mode] ** 2 * eta ** 2)


def _mode_excitation(model, mode: int, tip_deg: float) -> np.ndarray:
    """Initial state: the mode displaced so that the tip moves ``tip_deg`` degrees."""
    shape = model.modes().shapes[:, mode]
    amp = np.radians(tip_deg) / abs(model.gamma @ shape)[0]
    return np.concatenate([amp * shape, np.zeros_like(shape)])


def _growth(model, plant, mu, p, t_final, *, quantized: bool) -> tuple[float, float]:
    """Run the PD from a first-mode excitation; return (energy ratio end/start, growth rate)."""
    pd = PassivePD(model, mu, p["kd"], p["lam"])
    x0 = _mode_excitation(model, 0, p["excitation_deg"])
    try:
        res = simulate(plant, pd, t_final, plant.sample_period, x0=x0, substeps=p["substeps"],
                       quantization=plant.quantization if quantized else None,
                       divergence_limit=_DIVERGENCE)
    except SimulationError as exc:          # grew beyond any doubt: energy ~ state^2
        return float("inf"), float(2.0 * np.log(_DIVERGENCE / np.linalg.norm(x0)) / exc.time)
    energy = _mode_energy(model, res.x, 0)
    tail = res.t >= res.t[-1] - 2.0
    ratio = float(energy[tail].mean() / energy[0])
    rate = float(np.polyfit(res.t, np.log(np.maximum(energy, 1e-300)), 1)[0])
    return ratio, rate


def _bisect_damped(config, mu_lo: float, p) -> float:
    """Simulated boundary with friction, damping and quantisation (module docstring)."""
    plant = TorsionalApparatus.from_configuration(config, realistic=True)

    def unstable(mu: float) -> bool:
        return _growth(plant, plant, mu, p, p["t_boundary"], quantized=True)[0] > 1.0

    lo, hi = max(mu_lo - 0.02, 0.0), 1.0
    if unstable(lo):
        logger.info("damped boundary below the bracket start %.3f", lo)
        return lo
    if not unstable(hi):
        return 1.0
    while hi - lo > p["boundary_tol"]:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    return 0.5 * (lo + hi)


def _gain_sweep(model, mu_b: float, p) -> tuple[list, list]:
    stable = []
    below, above = max(mu_b - 0.01, 0.0), min(mu_b + 0.01, 1.0)
    for factor in p["gain_factors"]:
        eig = np.linalg.eigvals(pd_closed_loop(model, below, factor * p["kd"], p["lam"]).A)
        if eig.real.max() < 0:
            stable.append(float(factor))
    eig = np.linalg.eigvals(pd_closed_loop(model, above, p["kd"], p["lam"]).A)
    freqs = sorted({round(abs(z.imag) / (2 * np.pi), 4) for z in eig if z.real > 0})
    return stable, freqs


def _sampled_interval(model, mu_b: float, p) -> list:
    mus = np.round(np.arange(0.0, 1.0 + 1e-9, 0.005), 3)
    stable = np.array([np.abs(np.linalg.eigvals(pd_sampled_closed_loop(
        model, m, p["kd"], p["lam"], model.sample_period).A)).max() < 1.0 for m in mus])
    k = int(np.argmin(np.abs(mus - (mu_b - 0.01))))
    if not stable[k]:
        return [float("nan"), float("nan")]
    lo, hi = k, k
    while lo > 0 and stable[lo - 1]:
        lo -= 1
    while hi < mus.size - 1 and stable[hi + 1]:
        hi += 1
    return [float(mus[lo]), float(mus[hi])]


def _configuration(config, p) -> ConfigurationResult:
    model = TorsionalApparatus.from_configuration(config)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)   # reported in the result instead
        ms = mu_star(model)
    lin = pd_stability_boundary(model, p["kd"], p["lam"])
    below = _growth(model, model, lin.mu - p["confirm_offset"], p, p["t_confirm"],
                    quantized=False)
    above = _growth(model, model, min(lin.mu + p["confirm_offset"], 1.0), p, p["t_confirm"],
                    quantized=False)
    viscous = TorsionalApparatus.from_configuration(config, realistic=True)
    mu_visc = pd_stability_boundary(viscous, p["kd"], p["lam"]).mu
    damped = _bisect_damped(config, lin.mu, p) if p["simulate_damped"] else float("nan")
    stable, freqs = _gain_sweep(model, lin.mu, p)
    sampled = _sampled_interval(viscous, lin.mu, p)
    logger.info("J = %s: mu* %.4f, linear %.4f, viscous %.4f, damped %.4f", config.J,
                ms.mu_star, lin.mu, mu_visc, damped)
    return ConfigurationResult(
        J=list(config.J), mu_star=ms.mu_star, mu_star_printed=config.mu_star,
        mu_exact=ms.mu_exact, dominance_ratio=ms.dominance_ratio,
        mass_dominance_holds=ms.mass_dominance_holds, mu_boundary_linear=lin.mu,
        linear_confirmed=bool(below[0] < 1.0 < above[0]), growth_below=below[1],
        growth_above=above[1], mu_boundary_viscous=mu_visc, mu_boundary_damped=damped,
        mu_boundary_measured=config.mu_boundary_measured, shift_damped=damped - ms.mu_star,
        stable_gain_factors=stable, unstable_modes_above_hz=freqs,
        sampled_stable_interval=sampled)


# ---------------------------------------------------------------------------- tracking
class _Tabulated:
    """A trajectory tabulated once on the sample grid (derivatives 0..2), so that the
    controllers' per-sample look-ups cost an index instead of a polynomial evaluation; other
    times fall back to the trajectory itself."""

    def __init__(self, trajectory, dt: float, t_final: float):
        self._traj, self._dt = trajectory, dt
        grid = np.arange(int(np.floor(t_final / dt * (1 + 1e-12))) + 1) * dt
        self._grid = grid
        self._table = [trajectory.derivative(grid, k) for k in range(3)]

    def __call__(self, t):
        return self.derivative(t, 0)

    def derivative(self, t, k: int = 1):
        if np.ndim(t) == 0 and k < 3:
            i = int(round(float(t) / self._dt))
            if 0 <= i < self._grid.size and self._grid[i] == t:
                return self._table[k][i]
        return self._traj.derivative(t, k)


def _trajectory(p):
    out = trajectories.quintic(0.0, np.pi, 1.0)            # 0 -> 180 deg in 1 s, 002 sec. 5
    back = trajectories.quintic(np.pi, 0.0, 1.0)
    return _Tabulated(trajectories.periodic(out, back), TorsionalApparatus.sample_period,
                      p["t_tracking"])


def _track(plant, controller, p) -> dict:
    traj = controller.trajectory
    res = simulate(plant, controller, p["t_tracking"], plant.sample_period, reference=traj,
                   substeps=p["substeps"], quantization=plant.quantization)
    mu = controller.mu
    rho = (1.0 - mu) * res.y[:, 0] + mu * res.y[:, 1]
    err = rho - res.r[:, 0]
    tip = res.y[:, 1] - res.r[:, 0]
    periods = np.floor(res.t / _PERIOD).astype(int)
    full = [k for k in range(periods.max() + 1) if np.sum(periods == k) > 10]
    out = {"t": res.t, "error": err, "tip_error": tip,
           "peak_error_per_period": [float(np.abs(err[periods == k]).max()) for k in full],
           "peak_tip_error_per_period": [float(np.abs(tip[periods == k]).max()) for k in full]}
    if isinstance(controller, AdaptiveTracking):
        out["estimate"] = controller.history[1]
    return out


def _periods_to_level(peaks: list, level: float, factor: float = 1.25) -> int:
    """First period index from which every peak error stays below ``factor * level``."""
    for k in range(len(peaks)):
        if all(pk <= factor * level for pk in peaks[k:]):
            return k
    return -1


def _tracking_runs(p) -> dict:
    config = TORSIONAL_CONFIGURATIONS[0]
    ideal = TorsionalApparatus.from_configuration(config)
    real = TorsionalApparatus.from_configuration(config, realistic=True)
    traj, mu = _trajectory(p), p["mu_tracking"]
    gains = (ideal, mu, p["kd"], p["lam"])
    gam_v = [p["gamma"], p["gamma_viscous"]]
    runs = {}
    for name, plant in (("ideal", ideal), ("realistic", real)):
        runs[name] = {
            "pd": _track(plant, PassivePD(*gains, trajectory=traj), p),
            "pd_feedforward": _track(plant, PassiveTracking(
                *gains, trajectory=traj, elastic_reference=False), p),
            "pd_feedforward_elastic": _track(plant, PassiveTracking(
                *gains, trajectory=traj), p),
            "adaptive": _track(plant, AdaptiveTracking(
                *gains, trajectory=traj, gamma=p["gamma"]), p),
            "fixed_parameter": _track(plant, AdaptiveTracking(
                *gains, trajectory=traj, a0=ideal.mass_partition().M_t[0], adapt=False), p),
            "adaptive_viscous": _track(plant, AdaptiveTracking(
                *gains, trajectory=traj, gamma=gam_v, viscous=True), p),
        }
    c5 = TorsionalApparatus.from_configuration(TORSIONAL_CONFIGURATIONS[4], realistic=True)
    runs["config5"] = {"adaptive": _track(c5, AdaptiveTracking(
        c5, p["mu_tracking_config5"], p["kd"], p["lam"], trajectory=traj, gamma=p["gamma"]),
        p)}
    return runs


def _tracking_summary(runs: dict, p) -> dict:
    m_t = TorsionalApparatus.from_configuration(TORSIONAL_CONFIGURATIONS[0]).mass_partition()
    true_m = float(m_t.M_t[0, 0])
    summary = {"mu": p["mu_tracking"], "true_inertia": true_m}
    for plant_name in ("ideal", "realistic"):
        r = runs[plant_name]
        fixed = r["fixed_parameter"]["peak_error_per_period"][-1]
        entry = {name: {"peak_error_last_period": run["peak_error_per_period"][-1],
                        "peak_tip_error_last_period": run["peak_tip_error_per_period"][-1],
                        "peak_error_per_period": run["peak_error_per_period"]}
                 for name, run in r.items()}
        for name in ("adaptive", "adaptive_viscous"):
            est = r[name]["estimate"]
            last = r[name]["t"] >= r[name]["t"][-1] - _PERIOD
            entry[name]["final_estimate"] = est[last].mean(axis=0).tolist()
            entry[name]["inertia_error_relative"] = float(est[last, 0].mean() / true_m - 1.0)
            entry[name]["periods_to_fixed_level"] = _periods_to_level(
                r[name]["peak_error_per_period"], fixed)
        summary[plant_name] = entry
    c5 = runs["config5"]["adaptive"]
    m5 = TorsionalApparatus.from_configuration(TORSIONAL_CONFIGURATIONS[4]).mass_partition()
    summary["config5"] = {"mu": p["mu_tracking_config5"],
                          "true_inertia": float(m5.M_t[0, 0]),
                          "final_estimate": float(c5["estimate"][-1, 0]),
                          "peak_error_last_period": c5["peak_error_per_period"][-1]}
    return summary


# ---------------------------------------------------------------------------- ECP facts
def _ecp_facts(p) -> dict:
    ecp = TorsionalApparatus.from_configuration(TORSIONAL_CONFIGURATIONS[0])
    ms = ecp.mu_star()
    eig = np.linalg.eigvals(pd_closed_loop(ecp, ms, p["kd"], p["lam"]).A)
    m_t = ecp.mass_partition().M_t[0, 0]
    rigid = np.roots([m_t, p["kd"], p["kd"] * p["lam"]])        # M_t s^2 + K_d s + K_d Lambda
    near = [complex(eig[np.argmin(np.abs(eig - z))]) for z in rigid]
    return {"natural_frequencies_hz": (ecp.natural_frequencies() / (2 * np.pi)).tolist(),
            "natural_frequencies_printed_hz": [8.3, 113.0],
            "j2_for_113_hz": (2.8 + 2.7) / (2 * np.pi * 113.0) ** 2,
            "rigid_eigenvalues_at_mu_star": [[z.real, abs(z.imag)] for z in near[:1]],
            "rigid_eigenvalues_printed": [[-15.7, 10.4]],
            "sample_period": ecp.sample_period,
            "encoder_resolution": ecp.encoder_resolution}


# ---------------------------------------------------------------------------- figures
def _figures(configs, runs, p) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = {}
    fig, ax = plt.subplots(figsize=(6, 5))
    ax.plot([0, 1], [0, 1], "k-", label="theory: boundary = mu*")
    xs = [c.mu_star for c in configs]
    ax.plot(xs, [c.mu_boundary_linear for c in configs], "o", mfc="none",
            label="linear undamped (eigenvalues + simulation)")
    ax.plot(xs, [c.mu_boundary_viscous for c in configs], "s", mfc="none",
            label="viscous damping (eigenvalues)")
    ax.plot(xs, [c.mu_boundary_damped for c in configs], "^", label="friction + damping (sim.)")
    ax.plot(xs, [c.mu_boundary_measured for c in configs], "kx", label="measured (002 Table 2)")
    ax.set(xlabel="M_nc / (M_nc + M_co)", ylabel="mu at the stability boundary",
           xlim=(0, 1), ylim=(0, 1.05), title="Stability boundary (002 Fig. 7)")
    ax.legend(fontsize=8, loc="upper left")
    figs["stability_boundary"] = fig
    if not runs:
        return figs
    figs["tracking"] = _tracking_figure(plt, runs)
    figs["estimates"] = _estimate_figure(plt, runs)
    figs["tracking_config5"] = _config5_figure(plt, runs["config5"]["adaptive"], p)
    return figs


def _tracking_figure(plt, runs):
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    labels = {"pd": "PD (M_t = 0)", "pd_feedforward": "PD + feedforward (M_t known)",
              "adaptive": "adaptive (no viscous term)", "adaptive_viscous": "adaptive (viscous)"}
    for ax, plant_name in zip(axes, ("ideal", "realistic")):
        for name, label in labels.items():
            run = runs[plant_name][name]
            ax.plot(run["t"], np.degrees(run["error"]), lw=0.8, label=label)
        ax.set(ylabel="rho_mu - rho_d (deg)", title=f"{plant_name} apparatus (002 Fig. 4)")
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def _estimate_figure(plt, runs):
    fig, ax = plt.subplots(figsize=(7, 4))
    true_m = TorsionalApparatus.from_configuration(TORSIONAL_CONFIGURATIONS[0]).mass_partition()
    for plant_name, style in (("ideal", "--"), ("realistic", "-")):
        for name in ("adaptive", "adaptive_viscous"):
            run = runs[plant_name][name]
            ax.plot(run["t"], 1e3 * run["estimate"][:, 0], style, lw=0.9,
                    label=f"{plant_name}, {name.replace('_', ' ')}")
    ax.axhline(1e3 * true_m.M_t[0, 0], color="k", lw=0.8, label="true value")
    ax.set(xlabel="time (s)", ylabel="M_t estimate (g m^2)",
           title="Parameter estimates (002 Fig. 5)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _config5_figure(plt, run, p):
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    axes[0].plot(run["t"], np.degrees(run["error"]), lw=0.8)
    axes[0].set(xlabel="time (s)", ylabel="rho_mu - rho_d (deg)",
                title=f"configuration 5, mu = {p['mu_tracking_config5']}")
    m5 = TorsionalApparatus.from_configuration(TORSIONAL_CONFIGURATIONS[4]).mass_partition()
    axes[1].plot(run["t"], 1e3 * run["estimate"][:, 0], lw=0.9, label="adaptive")
    axes[1].axhline(1e3 * m5.M_t[0, 0], color="k", lw=0.8, label="true value")
    axes[1].set(xlabel="time (s)", ylabel="M_t (g m^2)", title="002 Fig. 6 analogue")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------- run / CLI
def run(**overrides) -> StudyResult:
    """Run the study (module docstring) with :data:`DEFAULTS` updated by ``overrides``.

    Examples
    --------
    >>> res = run(configurations=[0], simulate_damped=False, t_confirm=4.0, t_tracking=4.0,
    ...           figures=False)                                   # doctest: +SKIP
    >>> round(res.configurations[0].mu_boundary_linear, 3)         # doctest: +SKIP
    0.973
    """
    p = _parameters(overrides)
    configs = tuple(_configuration(TORSIONAL_CONFIGURATIONS[i], p) for i in p["configurations"])
    runs = _tracking_runs(p) if p["tracking"] else {}
    arrays = {f"{plant}_{name}_{key}": np.asarray(value)
              for plant, group in runs.items() for name, run_ in group.items()
              for key, value in run_.items() if not key.startswith("peak")}
    figures = _figures(configs, runs, p) if p["figures"] else {}
    return StudyResult(configurations=configs, ecp=_ecp_facts(p),
                       tracking=_tracking_summary(runs, p) if runs else {}, arrays=arrays,
                       parameters=jsonable(p), figures=figures)


def _table(result: StudyResult) -> str:
    rows = ["   J1      J2      J3  (g m^2) |  mu*   mu*_002  linear  viscous  damped  "
            "measured  shift"]
    for c in result.configurations:
        j = [1e3 * x for x in c.J]
        rows.append(f"{j[0]:7.3f} {j[1]:7.3f} {j[2]:7.3f}       | {c.mu_star:.3f}  "
                    f"{c.mu_star_printed:.3f}   {c.mu_boundary_linear:.4f}  "
                    f"{c.mu_boundary_viscous:.4f}   {c.mu_boundary_damped:.4f}  "
                    f"{c.mu_boundary_measured:.3f}   {c.shift_damped:+.4f}")
    return "\n".join(rows)


def _summary(result: StudyResult) -> str:
    return _table(result) + "\n" + json.dumps(jsonable({"ecp": result.ecp}), indent=1)


def main(argv=None) -> int:
    """Command line entry point (module docstring)."""
    return run_study_command(argv, prog="python -m flexrobust.studies.passivity_ecp",
                             description=__doc__.splitlines()[0], defaults=DEFAULTS, run=run,
                             summary=_summary, prefix="passivity_ecp_", dpi=120)


if __name__ == "__main__":
    sys.exit(main())
