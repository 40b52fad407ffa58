"""D-K iteration (Doyle 1985): alternate an H-infinity K-step on the D-scaled plant with a
D-step (mu analysis of the closed loop and a rational fit of its scalings).

Doyle, "Structured uncertainty in control system design", Proc. 24th IEEE CDC, 1985; the
mu-synthesis of 001 (sec. III, "mu-synthesis by D-K iteration, 2nd-order D-scales, 5
iterations") and of 000 (the torque loop ``K_mu``). Steps, as in the literature:

0. K-step with ``D = I``: ``K_0 = hinfsyn(P)``.
1. D-step: ``mu`` upper bound of ``F_l(P, K)`` on the frequency grid with its scalings
   (:func:`flexrobust.mussv`, warm-started from the rational scalings of the K-step: where
   the optimal scalings are not unique - typically with real blocks - the new ones then stay
   near smooth ones and the next fit sees consistent data; the first D-step with real blocks
   is re-solved from the scalings at its peak for the same reason).
2. Fit: stable, minimum-phase ``D_k(s)`` (and for D,G-K the G factors) of automatically chosen
   order (:mod:`.dscale_fit`).
3. K-step on the scaled plant: :func:`dk_step` here (minimise ``||D F_l(P, K) D^-1||``), or
   the D,G-K step of :mod:`.dgk_iteration` (smallest level of the mixed scaled problem).
4. Accept the new controller only if its mu peak is lower than the best so far (so the kept mu
   never increases); the next D-step starts from the best controller.

Our additions, each a plain rule: without real blocks the D targets are over-relaxed
(``overrelax``, see :func:`.dscale_fit.scaling_targets`; with real blocks it would break the
pairing of D and G and only costs rejected steps), and after a rejected step the next one is
a plain D-K step (no over-relaxation) from the best controller - with real blocks a D-K step
of the structure relaxed to complex (:func:`_fallback_step`), since the mixed scalings are far
from unique and a second D,G-K step from the same data would be the same; the fit orders are
searched upward from one below the previous iteration's. Iterations stop when the target is
reached, after ``max_iter`` iterations, when a plain D-K step from the best controller is
rejected (the next one would be the same), or when the best peak improved by less than ``mu_tol`` (relative) over the
last ``patience`` iterations.
Progress is logged (``logging.INFO``) after every iteration.
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from dataclasses import dataclass
from typing import Callable, NamedTuple

import control as ct
import numpy as np

from ..errors import AssumptionError, NumericalWarning, SynthesisError
from ..lti.freqresp import freqresp
from ..uncertain.blocks import Block, BlockStructure
from .dscale_fit import ScaledPlant, ScalingFit, fit_scalings, scaling_targets
from .hinfnorm import stability_margin
from .hinfsyn import hinfsyn
from .interconnections import lower_lft
from .mussv import MuResult, mussv

__all__ = ["MusynIteration", "IterationOptions", "IterationProblem", "iterate", "dk_step",
           "dc_gain", "relaxed_structure"]

log = logging.getLogger("flexrobust.robust.musyn")

_BRACKET_WIDTH = 0.95       # hinfsyn warm-start bracket: (0.95 hi, hi)
_BRACKET_MARGIN = 1.01      # hi = previous controller's fitted scaled peak * margin
_CHECK_DENSITY = 4          # check grid of the fits: this many times the iteration grid


@dataclass(frozen=True)
class MusynIteration:
    """One entry of the iteration history.

    Attributes
    ----------
    index : int
        0 for the initial H-infinity design (``D = I``), then 1, 2, ...
    mu_peak : float
        Peak of the mu upper bound of ``F_l(P, K)`` on the iteration grid (``inf`` if the
        closed loop is not stable or the K-step failed).
    gamma : float
        Level of the K-step: ``||F_l(P_scaled, K)||_inf`` (D-K; iteration 0: the unscaled
        plant) or the smallest admissible ``beta`` (D,G-K).
    orders : tuple of int
        D fit order per block (empty for iteration 0).
    g_orders : tuple of int
        G fit order per real block (empty without real blocks).
    fit_error : float
        Largest excess of the level the fitted scalings certify over the target scalings,
        relative to the mu peak (NaN for iteration 0; see :mod:`.dscale_fit`).
    controller_order : int
        States of K (0 if the K-step failed).
    stable : bool
        ``F_l(P, K)`` internally stable (checked on its poles after every K-step).
    accepted : bool
        The mu peak improved on the best so far (this controller became the best).
    overrelax : float
        Over-relaxation factor of the D targets used for this iteration.
    step : str
        ``"dk"`` (D scalings only; with real blocks: the fallback step, real blocks relaxed
        to complex for the scalings) or ``"dgk"`` (D,G-K step); ``"hinf"`` for iteration 0.
    seconds : float
        Wall time of the iteration.
    """

    index: int
    mu_peak: float
    gamma: float
    orders: tuple
    g_orders: tuple
    fit_error: float
    controller_order: int
    stable: bool
    accepted: bool
    overrelax: float
    step: str
    seconds: float


class IterationProblem(NamedTuple):
    """The generalised plant, its partition and structure, and the iteration grid."""

    P: ct.StateSpace
    nmeas: int
    ncon: int
    structure: BlockStructure
    omega: np.ndarray


@dataclass(frozen=True)
class IterationOptions:
    """Options of :func:`iterate` (documented in :func:`flexrobust.musyn`)."""

    max_iter: int
    max_order: int
    max_g_order: int
    fit_tol: float
    mu_tol: float
    patience: int
    target: float
    gamma_tol: float
    overrelax: float


@dataclass(frozen=True)
class Candidate:
    """A controller with its closed loop and D-step data."""

    K: ct.StateSpace
    CL: ct.StateSpace
    Nw: np.ndarray
    mu: MuResult | None
    mu_peak: float
    gamma: float
    stable: bool
    fit: ScalingFit | None


KStep = Callable[[ScaledPlant, Candidate, ScalingFit, IterationProblem, IterationOptions],
                 tuple]


def _evaluate(problem: IterationProblem, K, gamma: float, fit, init) -> Candidate:
    """Closed loop, internal stability and the D-step mu on the grid."""
    CL = lower_lft(problem.P, K)
    stable = stability_margin(CL) > 0.0
    if not stable:
        return Candidate(K, CL, None, None, math.inf, gamma, False, fit)
    Nw = freqresp(CL, problem.omega)
    with warnings.catch_warnings():
        # iteration values only steer the search; the certificate is recomputed (musyn)
        warnings.simplefilter("ignore", NumericalWarning)
        mu = mussv(Nw, problem.structure, problem.omega, lower=False, init=init)
        dc = mussv(dc_gain(CL), problem.structure, lower=False).upper
    return Candidate(K, CL, Nw, mu, max(mu.peak_upper, float(dc)), gamma, True, fit)


def dc_gain(sys: ct.StateSpace) -> np.ndarray:
    """``N(0) = D - C A^-1 B`` of a stable continuous-time system: mu is checked at w = 0
    as well, since a K-step can place slow closed-loop poles (near shifted plant
    integrators) whose peak lies below any finite grid."""
    A, B, C, D = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D))
    if A.shape[0] == 0:
        return D.astype(complex)
    return (D - C @ np.linalg.solve(A, B)).astype(complex)


def dk_step(plant: ScaledPlant, best: Candidate, fit: ScalingFit, problem: IterationProblem,
            options: IterationOptions):
    """D-K K-step: ``min_K ||D_l F_l(P, K) D_r^-1||_inf`` on the D-scaled plant, warm-started
    at the previous controller's fitted scaled peak. Returns ``(K, gamma)``."""
    hi = best.mu_peak * max(fit.peak, 1.0) * _BRACKET_MARGIN
    return _k_step(plant.at(1.0), problem, gamma_tol=options.gamma_tol,
                   gamma_bracket=(_BRACKET_WIDTH * hi, hi), check_assumptions=False)


def _k_step(P, problem: IterationProblem, **options):
    """``(K, gamma)`` of ``hinfsyn(P, ...)`` without its numerical warnings: a K-step uses the
    controller and its norm only, never the lower bound of the optimum (which SLICOT's
    failures near an ill-conditioned optimum leave uncertified), and the controller is judged
    by the mu of its closed loop, which musyn certifies at the end."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        K, _, gamma, _ = hinfsyn(P, problem.nmeas, problem.ncon, **options)
    return K, gamma


def _record(index, cand: Candidate, fit, accepted, alpha, step, t0) -> MusynIteration:
    return MusynIteration(
        index=index, mu_peak=float(cand.mu_peak), gamma=float(cand.gamma),
        orders=() if fit is None else fit.orders, g_orders=() if fit is None else fit.g_orders,
        fit_error=math.nan if fit is None else float(fit.error),
        controller_order=int(cand.K.nstates) if cand.K is not None else 0,
        stable=bool(cand.stable), accepted=bool(accepted), overrelax=float(alpha), step=step,
        seconds=time.perf_counter() - t0)


def _log(rec: MusynIteration, best: float) -> None:
    log.info("musyn iteration %d (%s): mu peak %.5g (%s, best %.5g), gamma %.5g, D orders "
             "%s%s, fit error %.3g, controller order %d, %.2f s", rec.index, rec.step,
             rec.mu_peak,
             "accepted" if rec.accepted else "rejected", best, rec.gamma, list(rec.orders),
             f", G orders {list(rec.g_orders)}" if rec.g_orders else "", rec.fit_error,
             rec.controller_order, rec.seconds)


def _initial(problem: IterationProblem, options: IterationOptions) -> Candidate:
    """K-step with D = I (the standard assumptions are checked here, with their messages)."""
    K, gamma = _k_step(problem.P, problem, gamma_tol=options.gamma_tol)
    cand = _evaluate(problem, K, gamma, None, None)
    if not cand.stable:
        raise SynthesisError("the initial H-infinity controller does not stabilise P "
                             "internally (numerically ill-conditioned plant); scale its "
                             "signals")
    if not problem.structure.has_real:
        return cand
    # mixed structures: the optimal D,G scalings are far from unique; re-solve from the
    # scalings at the peak everywhere, so that the first fit sees consistent data
    peak = cand.mu.scalings.select(int(np.argmax(cand.mu.upper)))
    return _evaluate(problem, K, gamma, None, peak)


def _check_grid(omega: np.ndarray) -> np.ndarray:
    """Where the fitted scalings are checked besides the grid: a decade beyond it on either
    side, four times as dense."""
    return np.geomspace(omega[0] / 10.0, omega[-1] * 10.0, _CHECK_DENSITY * omega.size)


def _step(problem, options, kstep: KStep, best: Candidate, alpha: float):
    """One D-step + K-step from the best controller; returns (candidate, fit)."""
    targets = scaling_targets(best.Nw, problem.omega, problem.structure, best.mu,
                              best.mu_peak, previous=best.fit, overrelax=alpha)
    start = max(max(best.fit.orders) - 1, 0) if best.fit is not None and \
        not problem.structure.has_real else 0
    wc = _check_grid(problem.omega)
    fit = fit_scalings(best.Nw, problem.structure, targets, max_order=options.max_order,
                       max_g_order=options.max_g_order, tol=options.fit_tol,
                       min_order=min(start, options.max_order),
                       check=(wc, freqresp(best.CL, wc)))
    plant = ScaledPlant(problem.P, problem.nmeas, problem.ncon, problem.structure, fit)
    try:
        K, gamma = kstep(plant, best, fit, problem, options)
    except (SynthesisError, AssumptionError) as exc:
        # SLICOT's own rank tests can fail on a badly scaled D-scaled plant even though the
        # unscaled plant passed them in iteration 0: reject this iteration, keep the best
        log.info("musyn: K-step failed (%s); the iteration is rejected", exc)
        return Candidate(None, None, None, None, math.inf, math.nan, False, fit), fit
    return _evaluate(problem, K, gamma, fit, fit.scalings(problem.structure, problem.omega)), fit


def relaxed_structure(structure: BlockStructure) -> BlockStructure:
    """The structure with every real block treated as complex (classical D-K)."""
    return BlockStructure([Block("complex", b.rows, b.cols) if b.kind == "real" else b
                           for b in structure])


def _fallback_step(problem: IterationProblem, options: IterationOptions, best: Candidate):
    """The D-K step (Doyle 1985) from the best controller of a mixed structure: its
    scalings are those of the structure with the real blocks relaxed to complex (``G = 0``,
    still valid for the real structure), the K-step :func:`dk_step`; the new controller is
    judged on the true structure. Used once after a rejected D,G-K step: the complex
    relaxation's optimal scalings are unique and smooth where the mixed ones are not, so
    its fit often succeeds where the D,G fit did not."""
    relaxed = problem._replace(structure=relaxed_structure(problem.structure))
    start = _evaluate(relaxed, best.K, best.gamma, best.fit,
                      None if best.fit is None else
                      best.fit.scalings(relaxed.structure, problem.omega))
    if not start.stable:
        return start, None
    cand, fit = _step(relaxed, options, dk_step, start, 0.0)
    if cand.K is None or not cand.stable:
        return cand, fit
    return _evaluate(problem, cand.K, cand.gamma, fit,
                     fit.scalings(problem.structure, problem.omega)), fit


def _stop_reason(bests: list, options: IterationOptions, index: int,
                 last: MusynIteration) -> str | None:
    if not last.accepted and last.overrelax == 0.0 and last.step == "dk":
        return "a plain D-K step from the best controller did not improve it"
    if bests[-1] <= options.target:
        return f"target {options.target:g} reached"
    if index >= options.max_iter:
        return f"max_iter = {options.max_iter} iterations done"
    if len(bests) > options.patience and \
            bests[-1] > bests[-1 - options.patience] * (1.0 - options.mu_tol):
        return (f"mu improved by less than mu_tol = {options.mu_tol:g} over "
                f"{options.patience} iterations")
    return None


def iterate(problem: IterationProblem, options: IterationOptions, kstep: KStep):
    """Run the iteration. Returns ``(best candidate, history, stop reason)``."""
    t0 = time.perf_counter()
    best = _initial(problem, options)
    history = [_record(0, best, None, True, 0.0, "hinf", t0)]
    _log(history[-1], best.mu_peak)
    bests, alpha = [best.mu_peak], options.overrelax
    mixed = problem.structure.has_real
    index = 0
    while (reason := _stop_reason(bests, options, index, history[-1])) is None:
        index += 1
        t0 = time.perf_counter()
        used = alpha if best.fit is not None and not mixed else 0.0
        if mixed and not history[-1].accepted:
            cand, fit = _fallback_step(problem, options, best)
            step = "dk"
        else:
            cand, fit = _step(problem, options, kstep, best, used)
            step = "dgk" if mixed else "dk"
        accepted = cand.stable and cand.mu_peak < best.mu_peak
        best = cand if accepted else best
        alpha = options.overrelax if accepted else 0.0
        history.append(_record(index, cand, fit, accepted, used, step, t0))
        bests.append(best.mu_peak)
        _log(history[-1], best.mu_peak)
    log.info("musyn: stopped (%s); best mu peak %.5g on the iteration grid", reason,
             best.mu_peak)
    return best, tuple(history), reason
