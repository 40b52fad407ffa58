"""Nominal model, uncertainty weight, performance weights and mu-synthesis of one joint of the
direct-drive study (001 secs. II and IV, eqs. (5)-(16)).

Private helper of :mod:`flexrobust.studies.direct_drive_mu`. The design is done for the
sampled loop (1 kHz) directly: the measured FRFs are discrete (``G_k(e^{jwT})`` from sampled
records, with the zero-order hold and the delay), and a continuous design discretised
afterwards misses them at high frequencies (the Tustin warp and the Pade approximation of the
delay moved the perturbed loops of joint 1 close to instability near 180 Hz while the
continuous certificate said otherwise). :func:`flexrobust.musyn` solves a discrete plant in
its Tustin continuous equivalent and returns the 1 kHz controller, which is the same as
designing the continuous controller on the warped frequency axis ``nu = (2/T) tan(wT/2)`` and
discretising it by Tustin (001: the controller runs at 1 kHz). Steps per joint:

1. nominal FRF ``G0`` of the measured set, mean (001 eq. (9b), the paper's choice) or minimax
   (eq. (9a)) by :func:`flexrobust.ident.nominal_frf`;
2. parametric nominal ``P0 = R(z) z^-d D(z)``: ``D`` is the sampled (ZOH) double integrator
   of 001 eq. (3), imposed; ``R`` (the "low-frequency part": a gain, for joint 1 the base
   anti-resonance / resonance pair near 24 / 28 Hz) and the delay are fitted by
   :func:`flexrobust.ident.parametric_fit` (output error with delay, 001 sec. II) to
   ``G0 / D`` on the reliable frequencies below ``nominal_band_hz``; the estimated delay is
   rounded to whole samples (001: "a time-delay of two sample times") and ``R`` refitted with
   it. For synthesis the poles of ``D`` at ``z = 1`` move to ``z = exp(-eps T)``: the
   standard H-infinity assumptions exclude poles on the stability boundary from the channels
   of the exogenous inputs (:func:`flexrobust.hinfsyn`, assumption A4), the usual remedy (the
   integrators of ``W_S`` sit at ``-eps`` likewise);
3. ``|Delta| = max_k |(G_k - P0)/P0|`` (001 eq. (10)) and a stable, minimum-phase ``W_delta``
   bounding it on the frequencies where every ``G_k`` is reliable (eq. (7)) by
   :func:`flexrobust.ucover` (lowest order within ``weight_tol_db``, at most
   ``weight_max_order``) on the Tustin-warped axis, so that its Tustin discretisation bounds
   the data exactly (:func:`uncertainty_cover`, also for its checks);
4. performance weights (001 Fig. 6), continuous and discretised by Tustin::

       W_S(s) = (1/M_s) ((s + a) / (s + eps))^3 [(s^2 + 2 g z w_r s + w_r^2) /
                                                   (s^2 + 2 z w_r s + w_r^2)]
       W_U(s) = (1/U_max) ((s/w_u + 1) / (s/(rho w_u) + 1))^2

   ``W_S``: below the bandwidth ``w_b`` (where ``|W_S| = 1``, which sets ``a``) the bound
   ``1/|W_S|`` falls as ``w^3``: with the plant's double integrator this asks for integral
   action (001: "integral control is achieved, together with as high as possible reduction of
   the position error at low frequencies"); at high frequencies ``|S| <= M_s``; the optional
   factor in brackets lifts ``|W_S|`` by ``g`` at ``w_r`` (001: "it should enforce attenuation
   of the vibrations at 28 Hz", joint 1). ``W_U`` asks for roll-off of ``U = C S`` above
   ``w_u`` (001 eq. (12));
5. the interconnection of 001 eq. (14) (:func:`flexrobust.robust_performance_plant`, with the
   corrected second column documented there) and mu-synthesis by D-K iteration
   (:func:`flexrobust.musyn`, ``dk_iterations`` iterations, D-scales of order at most
   ``dscale_order``: 2 in 001) on the grid ``design_grid``;
6. the trade-off: the largest bandwidth ``w_b`` in ``bandwidth_range_hz`` whose certified mu
   peak is below ``mu_target`` (geometric bisection in ``bandwidth_steps`` steps). If even the
   lowest bandwidth misses the target, the design at the lowest bandwidth is returned and the
   study reports it (001 eq. (15) is then not met).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import control as ct
import numpy as np

from ..design.ucover import UncertaintyCover, ucover
from ..errors import AssumptionError, InputError, SynthesisError
from ..ident.frf_estimate import FRFEstimate
from ..ident.nominal_frf import NominalFRF, nominal_frf
from ..ident.parametric_fit import TransferFunctionFit, parametric_fit
from ..lti.discretize import c2d
from ..lti.freqresp import frd_from_array, frd_to_array, freqresp
from ..lti.magfit import MagnitudeFit, fit_magnitude
from ..robust.interconnections import robust_performance_plant
from ..robust.musyn import MusynResult, musyn
from ._direct_drive_ident import per_joint

__all__ = ["JointDesign", "design_joint", "performance_weights", "nominal_model", "warped"]

log = logging.getLogger("flexrobust.studies.direct_drive_mu")

_S = ct.tf("s")


@dataclass(frozen=True)
class JointDesign:
    """The design of one joint (module docstring).

    Attributes
    ----------
    joint : int
        0-based joint index.
    nominal : NominalFRF
        ``G0`` of the measured set with its reliability mask.
    fit : TransferFunctionFit
        The fit of ``G0 / D`` with the whole-sample delay: ``R(z)`` and ``delay``.
    delay_estimate : float
        The delay estimated before rounding (s).
    P0 : StateSpace
        The discrete design model ``R(z) z^-d D_eps(z)``.
    cover : UncertaintyCover
        The uncertainty cover of the measured FRFs on the warped axis (``cover.omega`` are the
        frequencies ``nu`` of :func:`warped`; residuals, envelope, reliable band).
    weight_fit : MagnitudeFit
        The continuous fit behind ``W_delta`` (ucover's, or the refit of
        :func:`uncertainty_cover`).
    omega : ndarray
        The measured frequencies (rad/s), one per entry of ``cover.omega``.
    W_delta, W_S, W_U : StateSpace
        The discrete weights of the returned design.
    synthesis : MusynResult
        The mu-synthesis of the returned design (``.mu_peak`` is the certificate,
        ``.K`` the 1 kHz controller, ``u = K e``).
    bandwidth_hz : float
        Bandwidth ``w_b / 2 pi`` of ``W_S`` of the returned design.
    trade_off : tuple of (float, float)
        ``(bandwidth_hz, mu_peak)`` of every synthesis of the search, in order.
    target_met : bool
        ``synthesis.mu_peak < mu_target``.
    """

    joint: int
    nominal: NominalFRF
    fit: TransferFunctionFit
    delay_estimate: float
    P0: ct.StateSpace
    cover: UncertaintyCover
    weight_fit: MagnitudeFit
    omega: np.ndarray
    W_delta: ct.StateSpace
    W_S: ct.StateSpace
    W_U: ct.StateSpace
    synthesis: MusynResult
    bandwidth_hz: float
    trade_off: tuple
    target_met: bool

    @property
    def K(self) -> ct.StateSpace:
        """The discrete controller (sample time of the data)."""
        return self.synthesis.K

    @property
    def mu_peak(self) -> float:
        """Certified mu peak of the design (001 eq. (15))."""
        return self.synthesis.mu_peak


def warped(omega, dt: float) -> np.ndarray:
    """The frequencies ``nu = (2/T) tan(w T/2)`` of the Tustin map: a continuous system
    evaluated at ``j nu`` equals its Tustin discretisation at ``exp(j w T)``."""
    return 2.0 / dt * np.tan(np.asarray(omega, dtype=float) * dt / 2.0)


def _rigid(dt: float, eps: float) -> ct.TransferFunction:
    """The sampled double integrator of 001 eq. (3) with its poles moved to
    ``p = (1 - eps T/2)/(1 + eps T/2)``: ``2 (z + 1) / ((2/T + eps)^2 (z - p)^2)``, the Tustin
    image of ``(1 - sT/2)/(s + eps)^2``; for ``eps = 0`` exactly the ZOH double integrator
    ``T^2 (z + 1) / (2 (z - 1)^2)``. (The ZOH discretisation of ``1/(s + eps)^2`` instead has
    its zero slightly inside ``z = -1``, a zero near ``-4/(eps T^2)`` in the Tustin domain,
    which ruins the conditioning of the synthesis.)"""
    c = 2.0 / dt + eps
    pole = (2.0 / dt - eps) / c
    return ct.tf([2.0 / c ** 2, 2.0 / c ** 2], [1.0, -2.0 * pole, pole * pole], dt)


def nominal_model(estimates: list[FRFEstimate], joint: int, p: dict, dt: float):
    """Steps 1-2 of the module docstring: ``(NominalFRF, fit, delay_estimate, P0)``."""
    nom = nominal_frf(estimates, p["nominal_method"])
    w = nom.omega
    n_poles, n_zeros = (int(v) for v in per_joint(p["nominal_orders"], joint))
    band = 2 * np.pi * float(per_joint(p["nominal_band_hz"], joint))
    D = freqresp(_rigid(dt, 0.0), w)
    data = frd_from_array(frd_to_array(nom.frd) / D, w, dt=dt)
    used = nom.reliable & (w <= band)
    estimate = parametric_fit(data, n_poles, n_zeros, delay="estimate", mask=used,
                              domain="discrete", delay_bounds=(0.0, float(p["delay_max"])))
    samples = int(round(estimate.delay / dt))
    fit = parametric_fit(data, n_poles, n_zeros, delay=samples * dt, mask=used,
                         domain="discrete")
    eps = float(p["integrator_shift"])
    P0 = ct.ss(fit.delayed_system() * _rigid(dt, eps))
    return nom, fit, float(estimate.delay), P0


def _held_envelope(envelope, reliable):
    """The envelope with its values below the lowest reliable frequency replaced by the value
    there (and those frequencies used): ``(magnitude, used)``."""
    first = int(np.flatnonzero(reliable)[0])
    magnitude, used = envelope.copy(), reliable.copy()
    magnitude[:first], used[:first] = envelope[first], True
    return magnitude, used


def _weight_ok(system, nu, reliable, held: float, p: dict) -> bool:
    """Admissible weight: poles and zeros within ``weight_root_factor`` times the highest
    data frequency, and at most ``weight_low_factor`` times the held envelope ``held`` below
    the reliable band (see :func:`uncertainty_cover`)."""
    roots = np.concatenate([ct.poles(system), ct.zeros(system)])
    if roots.size and np.max(np.abs(roots)) > float(p["weight_root_factor"]) * nu[-1]:
        return False
    low = np.geomspace(nu[0] / 100.0, nu[np.flatnonzero(reliable)[0]], 20)
    return bool(np.max(np.abs(freqresp(system, low)[:, 0, 0])) <=
                float(p["weight_low_factor"]) * held)


def uncertainty_cover(P0, estimates: list[FRFEstimate], p: dict, dt: float):
    """Step 3: ``(cover, W_delta, fit)``.

    :func:`flexrobust.ucover` on the warped axis ``nu = (2/T) tan(wT/2)`` (the measured and
    nominal FRFs relabelled there) gives the residuals of 001 eq. (10), their envelope, the
    frequencies where every ``G_k`` is reliable and a continuous weight in ``nu`` whose Tustin
    discretisation bounds the data exactly (``|W(e^{jwT})| = |W_c(j nu)|``). Fitting on the
    physical frequencies and discretising afterwards needs a gain correction of 5x and more
    when the data reach 450 Hz (joint 3), where the warp is a factor 4.

    The weight is checked (:func:`_weight_ok`): (a) below the reliable band (the closed-loop
    bandwidth of the identification, ~3 Hz) the fit is free and may climb (it follows the rise
    of the envelope towards low frequencies: the gravity stiffness the computed torque along
    the reference leaves, ``|Delta| ~ k_g / w^2``); with integral action ``T ~ 1`` there, so
    such a climb alone can use up the mu budget, although the arm is rigid at those
    frequencies and the high loop gain handles the gravity stiffness (001: "W_1^delta does not
    bound the uncertainty in the lower frequency range"); (b) with data ending well below
    Nyquist (300 Hz) some fits placed a pole near ``1e7 rad/s``, which SLICOT's rank tests of
    the synthesis reject. If ucover's weight fails, it is refitted
    (:func:`flexrobust.lti.fit_magnitude`) to the envelope held at its lowest reliable value
    below the reliable band, at ucover's order, then higher, then lower orders, and the first
    admissible fit is used."""
    w = np.asarray(estimates[0].omega)
    nu = warped(w, dt)
    plants = [frd_from_array(e.response, nu) for e in estimates]
    reliable = np.all([e.reliable for e in estimates], axis=0)
    cover = ucover(frd_from_array(freqresp(P0, w), nu), plants, "multiplicative", None,
                   mask=reliable, max_order=int(p["weight_max_order"]),
                   tol_db=float(p["weight_tol_db"]))
    env = frd_to_array(cover.residual)[:, 0, 0].real
    m, used = _held_envelope(env, cover.reliable)
    fit, system = cover.fit, cover.weight
    if not _weight_ok(system, nu, cover.reliable, m[0], p):
        top = int(p["weight_max_order"])
        for order in [*range(cover.order, top + 1), *range(cover.order - 1, 0, -1)]:
            fit = fit_magnitude(nu, m, order, bound="upper", mask=used)
            system = fit.system
            if _weight_ok(system, nu, cover.reliable, m[0], p):
                break
        log.info("W_delta refitted to the held envelope (order %d)", fit.order)
    return cover, ct.ss(c2d(system, dt, "tustin")), fit


def performance_weights(bandwidth_hz: float, joint: int, p: dict, dt: float):
    """``(W_S, W_U)`` of the module docstring for the bandwidth ``bandwidth_hz``,
    discretised by Tustin."""
    wb = 2 * np.pi * float(bandwidth_hz)
    eps, Ms = float(p["integrator_shift"]), float(p["ws_peak"])
    if not Ms > 1.0:
        raise InputError(f"ws_peak (the bound M_s on |S|) must be > 1; got {Ms}")
    a2 = Ms ** (2.0 / 3.0) * (wb * wb + eps * eps) - wb * wb     # |W_S(j w_b)| = 1
    W_S = (1.0 / Ms) * ((_S + np.sqrt(a2)) / (_S + eps)) ** 3
    f_r = per_joint(p["ws_resonance_hz"], joint)
    if f_r is not None:
        wr, zeta = 2 * np.pi * float(f_r), float(p["ws_resonance_damping"])
        gain = float(p["ws_resonance_gain"])
        W_S = W_S * (_S ** 2 + 2 * gain * zeta * wr * _S + wr ** 2) / (
            _S ** 2 + 2 * zeta * wr * _S + wr ** 2)
    wu, rho = 2 * np.pi * float(p["wu_corner_hz"]), float(p["wu_ratio"])
    W_U = (1.0 / float(p["wu_max"])) * ((_S / wu + 1) / (_S / (rho * wu) + 1)) ** 2
    return ct.ss(c2d(W_S, dt, "tustin")), ct.ss(c2d(W_U, dt, "tustin"))


def _synthesize(P0, W_delta, W_S, W_U, p: dict) -> MusynResult:
    """001 eq. (14) and D-K iteration (module docstring, step 5)."""
    gp = robust_performance_plant(P0, W_delta, W_S, W_U)
    lo, hi, n = p["design_grid"]
    order = p["dscale_order"]
    return musyn(gp.P, gp.nmeas, gp.ncon, gp.blocks,
                 omega=np.logspace(np.log10(float(lo)), np.log10(float(hi)), int(n)),
                 max_iter=int(p["dk_iterations"]),
                 **({} if order is None else {"max_order": int(order)}))


def _attempt(P0, W_delta, joint, bandwidth_hz, p, dt, history):
    """One synthesis of the bandwidth search; ``None`` if the synthesis fails."""
    W_S, W_U = performance_weights(bandwidth_hz, joint, p, dt)
    try:
        res = _synthesize(P0, W_delta, W_S, W_U, p)
    except (SynthesisError, AssumptionError) as exc:
        log.info("joint %d, bandwidth %.3g Hz: synthesis failed (%s)", joint + 1,
                 bandwidth_hz, exc)
        history.append((float(bandwidth_hz), float("inf")))
        return None
    history.append((float(bandwidth_hz), float(res.mu_peak)))
    log.info("joint %d, bandwidth %.3g Hz: mu peak %.4g", joint + 1, bandwidth_hz, res.mu_peak)
    return res, W_S, W_U


def _bandwidth_search(P0, W_delta, joint, p, dt):
    """Largest bandwidth with ``mu_peak < mu_target`` (module docstring, step 6):
    ``(attempt, bandwidth_hz, history)``."""
    lo, hi = (float(f) for f in p["bandwidth_range_hz"])
    if not 0 < lo <= hi:
        raise InputError(f"bandwidth_range_hz must satisfy 0 < low <= high; got "
                         f"{p['bandwidth_range_hz']!r}")
    target, history = float(p["mu_target"]), []
    best = _attempt(P0, W_delta, joint, hi, p, dt, history)
    if best is not None and best[0].mu_peak < target:
        return best, hi, history
    low = _attempt(P0, W_delta, joint, lo, p, dt, history)
    if low is None:
        raise SynthesisError(f"joint {joint + 1}: mu-synthesis failed at the lowest bandwidth "
                             f"{lo:g} Hz; relax the weights (ws_peak, wu_max) or lower "
                             "bandwidth_range_hz")
    if low[0].mu_peak >= target:
        return low, lo, history
    best, best_bw = low, lo
    for _ in range(int(p["bandwidth_steps"])):
        mid = float(np.sqrt(lo * hi))
        cand = _attempt(P0, W_delta, joint, mid, p, dt, history)
        if cand is not None and cand[0].mu_peak < target:
            best, best_bw, lo = cand, mid, mid
        else:
            hi = mid
    return best, best_bw, history


def design_joint(estimates: list[FRFEstimate], joint: int, p: dict, dt: float) -> JointDesign:
    """The whole design of one joint (module docstring)."""
    nom, fit, delay_estimate, P0 = nominal_model(estimates, joint, p, dt)
    cover, W_delta, weight_fit = uncertainty_cover(P0, estimates, p, dt)
    log.info("joint %d: W_delta of order %d, mean gap %.2f dB", joint + 1, weight_fit.order,
             weight_fit.mean_gap_db)
    (res, W_S, W_U), bandwidth, history = _bandwidth_search(P0, W_delta, joint, p, dt)
    return JointDesign(joint=joint, nominal=nom, fit=fit, delay_estimate=delay_estimate, P0=P0,
                       cover=cover, weight_fit=weight_fit, omega=np.asarray(estimates[0].omega),
                       W_delta=W_delta,
                       W_S=W_S, W_U=W_U, synthesis=res, bandwidth_hz=float(bandwidth),
                       trade_off=tuple(history),
                       target_met=bool(res.mu_peak < float(p["mu_target"])))
