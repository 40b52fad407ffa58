"""Closed-loop identification experiments of the direct-drive study (001 sec. II, eq. (8)).

Private helper of :mod:`flexrobust.studies.direct_drive_mu`. Every experiment runs the
nonlinear arm (:class:`~flexrobust.models.DirectDriveArm`) in the 1 kHz sampled-data loop with
the two-sample input delay, the encoder quantisation and the torque limits, under the
computed-torque law evaluated along the reference (001 eq. (2), "to reduce the influence of the
noise, M and h are computed along the reference") with the PD of 001 eq. (8) and an excitation
``n`` added to the feedback action ``u``:

* :func:`identify_joint`: joint ``i`` moves at a slow constant speed, the other joints hold a
  static posture, ``n`` on joint ``i`` only; the sensitivity from ``n`` to ``u_i`` and
  ``G = (1/S - 1)/C`` by :func:`flexrobust.ident.closed_loop_frf` (with its reliability mask);
* :func:`coupling_experiment`: all joints static, independent random excitations on all three,
  the 3 x 3 FRF of the computed-torque plant for :func:`flexrobust.ident.coupling_check`.

Excitation of the single-joint experiments: a random-phase multisine with one period of
``period`` seconds (leakage-free with a rectangular window; the first period is discarded as
the transient), made of one :func:`~flexrobust.sim.trajectories.multisine` per half-octave
band. The per-line amplitude rises as ``(f / f_knee) ** slope`` (clipped to
``[floor, 1]``): the relative error of ``G`` from the closed-loop estimate is the noise-to-
signal ratio at the *output* (``dG/G = -(dS/S)/T``, :mod:`flexrobust.ident.closed_loop_frf`),
and the output of a double integrator falls as ``f^-2``, so a flat multisine leaves the
encoder's quantisation noise (~1e-5 rad) dominant above ~100 Hz within the torque limits. The
peak of ``n`` is set so that ``M_hat(posture) n`` uses ``excitation_fraction`` of the torque
left after gravity on every joint.

The moving joint's speed is adjusted so that it advances by a non-integer number
(``k + 0.618``) of encoder steps per excitation period: at a speed with an integer number of
steps per period the quantisation error is itself periodic with the excitation, hence
coherent with it, and biases the averaged estimate by up to 30 % (found while building this
study) while the coherence stays near one.
"""

from __future__ import annotations

import logging
import warnings
from typing import NamedTuple

import control as ct
import numpy as np

from ..errors import InputError, NumericalWarning
from ..ident.closed_loop_frf import closed_loop_frf
from ..ident.frf_estimate import FRFEstimate
from ..models.direct_drive import ComputedTorqueController, DirectDriveArm
from ..sim.simulate import simulate
from ..sim.trajectories import Trajectory, multisine

__all__ = ["IdentificationRun", "identification_postures", "identify_joint",
           "coupling_experiment", "pd_feedback", "pd_gains", "per_joint"]

log = logging.getLogger("flexrobust.studies.direct_drive_mu")

_GOLDEN = 0.6180339887498949      # fractional encoder steps per period (see module docstring)
_HALF_OCTAVE = np.sqrt(2.0)


class IdentificationRun(NamedTuple):
    """One identification experiment.

    Attributes
    ----------
    estimate : FRFEstimate
        The closed-loop estimate of ``G`` (discrete FRD with its reliability mask).
    posture : ndarray (3,)
        Posture at the start of the experiment (rad).
    speed : float
        Speed of the moving joint (rad/s; 0 for the coupling experiment).
    peak_torque : ndarray (3,)
        Largest commanded drive torques (N m).
    saturated_samples : int
        Samples at which a commanded torque exceeded its limit.
    """

    estimate: FRFEstimate
    posture: np.ndarray
    speed: float
    peak_torque: np.ndarray
    saturated_samples: int


class _Ramp(Trajectory):
    """Set-points of 001 sec. II: ``q_r(t) = posture + t * velocity`` (one joint moving at a
    constant speed, the others static)."""

    def __init__(self, posture, velocity):
        self.posture = np.asarray(posture, dtype=float)
        self.velocity = np.asarray(velocity, dtype=float)
        self.shape = (3,)

    def _evaluate(self, t, k):
        if k == 0:
            return self.posture + np.multiply.outer(t, self.velocity)
        if k == 1:
            return np.broadcast_to(self.velocity, (t.size, 3)).copy()
        return np.zeros((t.size, 3))


class _Recorder:
    """The computed-torque controller, recording the feedback action ``u`` (rad/s^2) of every
    sample (the identification input of 001; the simulator records the torques)."""

    def __init__(self, controller: ComputedTorqueController):
        self.controller = controller
        self.u: list = []

    def reset(self):
        self.controller.reset()
        self.u = []

    def step(self, t, y, r):
        tau = self.controller.step(t, y, r)
        self.u.append(self.controller.last_u.copy())
        return tau


class _Sampled:
    """An excitation given by its samples: ``n(t_k)`` = row ``k`` (the controller is called at
    the sample instants ``t_k = k dt``)."""

    def __init__(self, samples: np.ndarray, dt: float):
        self.samples = samples
        self.dt = dt

    def __call__(self, t):
        return self.samples[int(round(t / self.dt))]


def per_joint(value, joint: int):
    """A per-joint study parameter: a list of three values (one per joint), or one value for
    all joints (a pair such as ``[0.5, 300.0]`` is one value)."""
    if isinstance(value, (list, tuple)) and len(value) == 3:
        return value[joint]
    return value


def pd_gains(bandwidth_hz: float, damping: float) -> tuple[float, float]:
    """``(Kp, Kd)`` of the PD of 001 eq. (8) placing the poles of ``s^2 + Kd s + Kp`` at the
    natural frequency ``2 pi bandwidth_hz`` with the given damping ratio."""
    wn = 2.0 * np.pi * float(bandwidth_hz)
    return wn * wn, 2.0 * float(damping) * wn


def pd_feedback(kp: float, kd: float, dt: float) -> ct.TransferFunction:
    """The PD of :class:`~flexrobust.models.ComputedTorqueController` as the discrete
    controller ``C(z) = Kp + Kd (1 - z^-1)/dt`` from the measured angle to ``-u`` (its rate is
    the backward difference of the quantised angle): the ``C`` of 001's
    ``G = (1/S - 1)/C`` (001 writes ``j w Kd + Kp``)."""
    return ct.tf([kp + kd / dt, -kd / dt], [1.0, 0.0], dt)


def identification_postures(levels: int) -> list[np.ndarray]:
    """The static postures of 001 sec. IV: joints 2 and 3 over ``levels`` multiples of
    ``pi/2`` ("[0, 0], [0, pi/2], ..."; 16 for ``levels = 4``), the waist at 0. They serve
    every joint: the dynamics depend on the shoulder and elbow angles only (the base
    mounting is rotationally symmetric, so the waist angle changes nothing), and the joint
    being identified moves slowly away from its value in the posture."""
    grid = np.arange(int(levels)) * np.pi / 2.0
    return [np.array([0.0, a, b]) for a in grid for b in grid]


def _excitation_peak(arm: DirectDriveArm, posture, joint: int, fraction: float) -> float:
    """Peak of ``n`` on ``joint`` such that ``|M_hat_ji n| <= fraction (limit_j - |g_j|)``."""
    M = arm.rigid_model.mass_matrix(posture)
    headroom = arm.torque_limits - np.abs(arm.rigid_model.gravity_torque(posture))
    if np.any(headroom <= 0):
        raise InputError(f"the posture {posture} needs more than the torque limits to hold "
                         "the arm against gravity")
    return float(fraction * np.min(headroom / np.maximum(np.abs(M[:, joint]), 1e-12)))


def _shaped_multisine(p: dict, joint: int, dt: float, seed) -> np.ndarray:
    """One period of the shaped multisine (module docstring), unit peak."""
    period = float(p["period"])
    f_lo, f_hi = (float(f) for f in per_joint(p["excitation_band_hz"], joint))
    edges = [f_lo]
    while edges[-1] < f_hi:
        edges.append(min(edges[-1] * _HALF_OCTAVE, f_hi))
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(period / dt))) * dt
    total = np.zeros(t.size)
    resolution = 1.0 / period
    for lo, hi in zip(edges[:-1], edges[1:]):
        stop = np.ceil(hi / resolution) if hi < f_hi else np.floor(hi / resolution) + 1
        lines = np.arange(max(1.0, np.ceil(lo / resolution)), stop) * resolution
        if lines.size == 0:
            continue
        centre = np.sqrt(lo * hi)
        level = np.clip((centre / p["excitation_knee_hz"]) ** p["excitation_slope"],
                        p["excitation_floor"], 1.0)
        # per-line amplitude `level`: rms = level sqrt(K / 2) for K lines
        band = (2 * np.pi * (lines[0] - 0.5 * resolution),
                2 * np.pi * (lines[-1] + 0.5 * resolution))
        sig = multisine(band, period, dt, seed=rng, rms=level * np.sqrt(lines.size / 2.0))
        total += sig(t)
    return total / np.max(np.abs(total))


def _adjusted_speed(speed: float, period: float, step: float) -> float:
    """The speed nearest to ``speed`` advancing ``k + 0.618`` encoder steps per period."""
    steps = np.floor(speed * period / step)
    return float((steps + _GOLDEN) * step / period)


def _run(arm, kp, kd, trajectory, excitation, t_final, x0):
    settings = arm.simulation_settings()._asdict()
    ctrl = _Recorder(ComputedTorqueController(arm, [kp] * 3, [kd] * 3, trajectory=trajectory,
                                              excitation=excitation, along_reference=True))
    res = simulate(arm, ctrl, t_final, settings["dt"], x0=x0, **{
        k: v for k, v in settings.items() if k != "dt"})
    tau = np.asarray(res.u)
    saturated = int(np.sum(np.any(np.abs(tau) > arm.torque_limits, axis=1)))
    return np.array(ctrl.u), tau, saturated


def _saturation_warning(saturated: int, what: str) -> None:
    if saturated:
        warnings.warn(f"{what}: the commanded torque exceeded the drive limits at {saturated} "
                      "samples; the saturated samples distort the estimate (lower "
                      "excitation_fraction)", NumericalWarning, stacklevel=3)


def identify_joint(arm: DirectDriveArm, joint: int, posture, p: dict, seed) -> IdentificationRun:
    """001 sec. II for one joint and one posture: ``G_i^k`` from the closed-loop experiment.

    ``p`` holds the study parameters ``period``, ``periods``, ``excitation_*``,
    ``ident_bandwidth_hz``, ``ident_damping``, ``ident_speed``, ``max_std_error``."""
    dt = arm.sample_time
    kp, kd = pd_gains(p["ident_bandwidth_hz"], p["ident_damping"])
    posture = np.asarray(posture, dtype=float)
    one = _shaped_multisine(p, joint, dt, seed)
    one *= _excitation_peak(arm, posture, joint, p["excitation_fraction"])
    n_periods = int(p["periods"]) + 1
    samples = np.zeros((one.size * n_periods, 3))
    samples[:, joint] = np.tile(one, n_periods)
    speed = _adjusted_speed(p["ident_speed"], p["period"], arm.encoder_resolution)
    velocity = np.zeros(3)
    velocity[joint] = speed
    u, tau, saturated = _run(arm, kp, kd, _Ramp(posture, velocity), _Sampled(samples, dt),
                             (samples.shape[0] - 1) * dt, arm.state_at(posture, velocity))
    _saturation_warning(saturated, f"joint {joint + 1} at posture {np.round(posture, 3)}")
    keep = slice(one.size, None)                       # the first period is the transient
    f_lo, f_hi = per_joint(p["excitation_band_hz"], joint)
    est = closed_loop_frf(samples[keep, joint], u[keep, joint], dt, pd_feedback(kp, kd, dt),
                          nperseg=one.size, window="boxcar", overlap=0.0, detrend="constant",
                          band=(2 * np.pi * f_lo, 2 * np.pi * f_hi),
                          max_std_error=p["max_std_error"])
    log.info("identified joint %d at posture %s: %d of %d frequencies reliable", joint + 1,
             np.round(posture, 3), int(est.reliable.sum()), est.reliable.size)
    return IdentificationRun(est, posture, speed, np.max(np.abs(tau), axis=0), saturated)


def coupling_experiment(arm: DirectDriveArm, posture, p: dict, seed) -> IdentificationRun:
    """The 3 x 3 computed-torque plant at a static posture from independent random
    excitations of all joints (001 sec. IV: "FRF's corresponding to the cross-couplings ...
    were measured"), by :func:`flexrobust.ident.closed_loop_frf` with ``C = diag(PD)``."""
    dt = arm.sample_time
    kp, kd = pd_gains(p["ident_bandwidth_hz"], p["ident_damping"])
    posture = np.asarray(posture, dtype=float)
    n = int(round(p["coupling_duration"] / dt))
    rng = np.random.default_rng(seed)
    # Gaussian excitation, peaks of about 3.5 sigma within each joint's share of the headroom
    scale = np.array([_excitation_peak(arm, posture, j, p["excitation_fraction"] / 3.0)
                      for j in range(3)]) / 3.5
    samples = rng.standard_normal((n, 3)) * scale
    u, tau, saturated = _run(arm, kp, kd, _Ramp(posture, np.zeros(3)), _Sampled(samples, dt),
                             (n - 1) * dt, arm.state_at(posture))
    _saturation_warning(saturated, f"coupling experiment at posture {np.round(posture, 3)}")
    C = ct.append(*[ct.ss(pd_feedback(kp, kd, dt))] * 3)
    skip = int(round(1.0 / dt))                        # one second of transient
    nperseg = int(round(p["period"] / dt))
    f_lo, f_hi = (float(np.min(b)) for b in zip(*[per_joint(p["excitation_band_hz"], j)
                                                  for j in range(3)]))
    est = closed_loop_frf(samples[skip:], u[skip:], dt, C, nperseg=nperseg, window="hann",
                          overlap=0.5, band=(2 * np.pi * f_lo, 2 * np.pi * f_hi),
                          max_std_error=p["max_std_error"])
    return IdentificationRun(est, posture, 0.0, np.max(np.abs(tau), axis=0), saturated)
