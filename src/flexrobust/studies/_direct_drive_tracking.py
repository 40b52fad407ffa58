"""The tracking experiment of the direct-drive study (001 sec. V, Figs. 11-13) and the PD it is
compared with.

Private helper of :mod:`flexrobust.studies.direct_drive_mu`.

Both controllers act through the computed-torque law along the reference, 001 eq. (2) with
``u`` the feedback action of eq. (8) (no acceleration feedforward unless
``feedforward=True``): ``tau = M_hat(q_r) u + h_hat(q_r, qd_r)``, ``u_i = K_i(z) e_i``,
``e = q_r - q`` (measured angles). Ideally ``qdd = u``, so ``e = S q_r`` (001: "having in
mind the relation S_1 = e_1 / q_r,1"), which is what the spectrum ratio ``|E/Q_r|`` is
compared with: ``1/|W_S|``. The ratio is taken between the spectra of the first differences
of ``e`` and ``q_r`` over the whole record (zero-padded FFT): the reference's rate is a
smooth pulse that starts and ends at zero, so no window is needed, and the common difference
operator cancels in the ratio; frequencies where the reference has less than
``spectrum_floor`` of its peak spectrum are left out (the ratio is noise there).

The best PD per joint, ``K(z) = (Kp + Kd (1 - z^-1)/dt) F(z)`` (the law of
:class:`~flexrobust.models.ComputedTorqueController` without feedforward, optionally with a
first-order roll-off ``F = 1/(s/w_f + 1)`` by Tustin: without it the derivative gain meets the
posture-dependent resonances near 100 Hz of joint 1 and no useful gain keeps every measured
loop well damped), is tuned on the identified data only, the same information the mu design
had: over a grid of natural frequencies ``f_n`` (``pd_frequency_grid_hz``), damping ratios
(``pd_damping_grid``; ``Kp = w_n^2``, ``Kd = 2 zeta w_n``) and roll-off ratios ``w_f / w_n``
(``pd_filter_grid``, ``None`` for none), the gains with the smallest peak tracking error of
the quintic predicted by the sampled linear loop with the nominal model ``P0``, among those
whose sensitivity on every measured FRF stays
below ``ws_peak`` (the same peak the mu design's ``W_S`` allows) and whose nominal loop is
stable.
"""

from __future__ import annotations

import itertools
from typing import NamedTuple

import control as ct
import numpy as np

from ..errors import SynthesisError
from ..lti.discretize import c2d
from ..lti.freqresp import freqresp
from ..models.direct_drive import DirectDriveArm
from ..sim.controller import DiscreteStateSpaceController
from ..sim.simulate import simulate
from ..sim.trajectories import RestToRest
from ._direct_drive_ident import pd_feedback

__all__ = ["TrackingRun", "PDTuning", "track", "tune_pd", "pd_controller", "spectrum_ratio"]


class TrackingRun(NamedTuple):
    """One run of the tracking task.

    Attributes
    ----------
    t : ndarray (N,)
        Sample instants (s).
    reference : ndarray (N, 3)
        ``q_r`` (rad).
    error : ndarray (N, 3)
        ``q_r - q`` with the measured (quantised) angles (rad).
    torque : ndarray (N, 3)
        Commanded drive torques (N m).
    """

    t: np.ndarray
    reference: np.ndarray
    error: np.ndarray
    torque: np.ndarray

    @property
    def error_range(self) -> np.ndarray:
        """``[[min, max]]`` of the error per joint (3, 2)."""
        return np.stack([self.error.min(axis=0), self.error.max(axis=0)], axis=1)


class PDTuning(NamedTuple):
    """The PD of one joint chosen by :func:`tune_pd`.

    Attributes
    ----------
    kp, kd : float
        Gains (1/s^2, 1/s).
    natural_frequency_hz, damping : float
        ``w_n / 2 pi`` and ``zeta``.
    filter_hz : float or None
        Roll-off frequency ``w_f / 2 pi`` (None: a plain PD).
    predicted_error : float
        Peak tracking error of the quintic predicted with ``P0`` (rad).
    sensitivity_peak : float
        Largest ``|S_k|`` over the measured FRFs.
    """

    kp: float
    kd: float
    natural_frequency_hz: float
    damping: float
    filter_hz: float | None
    predicted_error: float
    sensitivity_peak: float


class _ComputedTorqueFeedback:
    """``tau = M_hat(q_r) (u [+ qdd_r]) + h_hat(q_r, qd_r)`` with ``u = K(z) (q_r - q)``,
    ``K = diag(K_1, K_2, K_3)`` discrete (module docstring)."""

    def __init__(self, arm: DirectDriveArm, controllers, trajectory, feedforward: bool):
        self.arm, self.trajectory, self.feedforward = arm, trajectory, bool(feedforward)
        K = ct.append(*[ct.ss(k) for k in controllers])
        self._feedback = DiscreteStateSpaceController(K, arm.sample_time, ny=3, nu=3, nr=3)

    def reset(self):
        self._feedback.reset()

    def step(self, t, y, r):
        q_r, qd_r, qdd_r = (self.trajectory.derivative(t, k) for k in (0, 1, 2))
        u = self._feedback.step(t, y, q_r)
        if self.feedforward:
            u = u + qdd_r
        return self.arm.computed_torque(q_r, qd_r, u)


def track(arm: DirectDriveArm, controllers, trajectory: RestToRest, t_final: float,
          feedforward: bool = False) -> TrackingRun:
    """The nonlinear sampled-data run of the tracking task (delay, quantisation, limits)."""
    settings = arm.simulation_settings()._asdict()
    dt = settings.pop("dt")
    ctrl = _ComputedTorqueFeedback(arm, controllers, trajectory, feedforward)
    res = simulate(arm, ctrl, t_final, dt, x0=arm.state_at(trajectory.q0), **settings)
    ref = trajectory(res.t)
    return TrackingRun(t=np.asarray(res.t), reference=ref,
                       error=ref - np.asarray(res.y_measured), torque=np.asarray(res.u))


def _predicted_error(P0, K, trajectory, joint, t):
    """Peak of ``e = S q_r`` for the sampled loop of ``P0`` with ``K`` (inf if unstable)."""
    S = ct.feedback(ct.ss([], [], [], [[1.0]], P0.dt), ct.ss(P0) * K)
    if np.any(np.abs(ct.poles(S)) >= 1.0):
        return np.inf
    r = trajectory(t)[:, joint]
    return float(np.max(np.abs(ct.forced_response(S, t, r).outputs)))


def pd_controller(kp: float, kd: float, filter_hz, dt: float) -> ct.StateSpace:
    """The discrete PD of the module docstring (``filter_hz=None``: no roll-off)."""
    pd = ct.ss(pd_feedback(kp, kd, dt))
    if filter_hz is None:
        return pd
    wf = 2 * np.pi * float(filter_hz)
    return ct.ss(c2d(ct.tf([wf], [1.0, wf]), dt, "tustin")) * pd


def tune_pd(design, estimates, trajectory: RestToRest, p: dict, dt: float) -> PDTuning:
    """The best PD of one joint (module docstring)."""
    w = np.asarray(estimates[0].omega)
    G = np.array([e.response[:, 0, 0] for e in estimates])
    rel = np.array([e.reliable for e in estimates])
    t = np.arange(int(round(p["tracking_time"] / dt)) + 1) * dt
    f_lo, f_hi, n = p["pd_frequency_grid_hz"]
    best = None
    for fn, zeta, ratio in itertools.product(np.geomspace(float(f_lo), float(f_hi), int(n)),
                                             p["pd_damping_grid"], p["pd_filter_grid"]):
        wn = 2 * np.pi * fn
        kp, kd = wn * wn, 2 * float(zeta) * wn
        f_f = None if ratio is None else float(ratio) * fn
        K = pd_controller(kp, kd, f_f, dt)
        peak = float(np.max(np.where(rel, np.abs(1.0 / (1.0 + G * freqresp(K, w)[:, 0, 0])),
                                     0.0)))
        if peak > float(p["ws_peak"]):
            continue
        err = _predicted_error(design.P0, K, trajectory, design.joint, t)
        if np.isfinite(err) and (best is None or err < best.predicted_error):
            best = PDTuning(kp, kd, float(fn), float(zeta), f_f, err, peak)
    if best is None:
        raise SynthesisError(f"joint {design.joint + 1}: no PD of the grid keeps |S| below "
                             f"ws_peak = {p['ws_peak']} on every measured FRF and stabilises "
                             "P0; lower pd_frequency_grid_hz")
    return best


def spectrum_ratio(run: TrackingRun, joint: int, floor: float):
    """``(omega, |E/Q_r|)`` of one joint (module docstring), on the frequencies where the
    reference's spectrum is at least ``floor`` times its peak."""
    dt = float(run.t[1] - run.t[0])
    n = 1 << int(np.ceil(np.log2(4 * run.t.size)))
    E = np.fft.rfft(np.diff(run.error[:, joint]), n)
    Q = np.fft.rfft(np.diff(run.reference[:, joint]), n)
    omega = 2 * np.pi * np.fft.rfftfreq(n, dt)
    keep = (np.abs(Q) >= floor * np.max(np.abs(Q))) & (omega > 0)
    return omega[keep], np.abs(E[keep] / Q[keep])
