"""Verification of the direct-drive design (001 sec. V, Figs. 9-10) and the linear MIMO
stability check of the three loops together.

Private helper of :mod:`flexrobust.studies.direct_drive_mu`.

* :func:`verify_joint`: with the 1 kHz controller ``C(e^{jwT})`` and every measured
  ``G_k(e^{jwT})`` (the sampled-data loop at the sample instants, exactly), the closed-loop
  functions ``S_k = 1/(1 + G_k C)``, ``T_k = 1 - S_k``, ``U_k = C S_k`` on the reliable
  frequencies of ``G_k``, against ``1/|W_delta|`` (001 eq. (13), robust stability),
  ``1/|W_S|`` (eq. (11)) and ``1/|W_U|`` (eq. (12)); robust performance for plant ``k`` is
  ``sqrt(|W_S S_k|^2 + |W_U U_k|^2) < 1`` (the full 1 x 2 performance block of eq. (16) closed
  by the 1 x 2 channel ``w -> [z_S; z_U]``). The nominal curves use the design model ``P0``.
  Note: robust stability proper is ``|W_delta T0| < 1`` for the nominal ``T0`` (implied by
  ``mu < 1``); 001 Fig. 9 plots the perturbed ``T_k`` against ``1/|W_delta|``, which is not
  implied by it where ``|Delta_k| > 1`` (``T_k ~ (1 + Delta_k) T0`` there) and is reported as
  the 001 check, not as a stability verdict (stability of every posture is
  :func:`mimo_stability`).
* :func:`experiment_model`: what the identification experiment of joint ``i`` measures on
  the model: the diagonal element of the same sampled plant with the other two joints under
  the identification PD, ``G_ii - G_io (I + C G_oo)^-1 C G_oi``; the reference against which
  the identified FRFs are checked (the couplings through the other loops reach tens of per
  cent at the base rocking resonance near 40 Hz, so the open-loop ``G_ii`` is not it).
* :func:`mimo_stability`: the three controllers together on the arm linearised at each posture
  under the computed-torque law along the reference (``tau = M_hat(q_r) u + h_hat(q_r, 0)``:
  torque Jacobians of the arm with ``B M_hat``; this keeps the gravity stiffness that the law
  does not compensate), sampled with a zero-order hold at 1 kHz with the two-sample input
  delay: the spectral radius of the closed loop (< 1: stable). This is the check the
  SISO design of 001 leaves to the experiment (the cross couplings are not part of it).
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from ..lti.discretize import c2d
from ..lti.freqresp import freqresp
from ..models.direct_drive import DirectDriveArm

__all__ = ["JointVerification", "verify_joint", "mimo_stability", "along_reference_plant",
           "experiment_model"]


@dataclass(frozen=True)
class JointVerification:
    """Closed-loop functions of one joint on every measured FRF (module docstring).

    Attributes
    ----------
    omega : ndarray (nw,)
        Frequencies of the measured FRFs (rad/s).
    reliable : ndarray (K, nw) of bool
        Reliability mask of each measured FRF.
    S, T, U : ndarray (K, nw) complex
        Closed-loop functions with the discrete controller on each measured FRF.
    S0, T0, U0 : ndarray (nw,) complex
        The same for the design model ``P0``.
    bound_S, bound_T, bound_U : ndarray (nw,)
        ``1/|W_S|``, ``1/|W_delta|``, ``1/|W_U|``.
    worst_WS_S, worst_Wdelta_T, worst_WU_U, worst_robust_performance : ndarray (K,)
        Per measured FRF, the largest ``|W_S S_k|``, ``|W_delta T_k|``, ``|W_U U_k|`` and
        ``sqrt(|W_S S_k|^2 + |W_U U_k|^2)`` over its reliable frequencies.
    """

    omega: np.ndarray
    reliable: np.ndarray
    S: np.ndarray
    T: np.ndarray
    U: np.ndarray
    S0: np.ndarray
    T0: np.ndarray
    U0: np.ndarray
    bound_S: np.ndarray
    bound_T: np.ndarray
    bound_U: np.ndarray
    worst_WS_S: np.ndarray
    worst_Wdelta_T: np.ndarray
    worst_WU_U: np.ndarray
    worst_robust_performance: np.ndarray

    @property
    def T_within_bound(self) -> np.ndarray:
        """Per measured FRF: ``|T_k| < 1/|W_delta|`` on its reliable frequencies (001 Fig. 9,
        eq. (13) applied to the perturbed loops; see the module docstring)."""
        return self.worst_Wdelta_T < 1.0

    @property
    def worst_Wdelta_T0(self) -> float:
        """``max |W_delta T0|`` on the grid: the robust stability margin of the design model
        (001 eq. (13), < 1 for robust stability)."""
        return float(np.max(np.abs(self.T0) / self.bound_T))

    @property
    def robust_performance(self) -> np.ndarray:
        """Per measured FRF: the performance bounds (11)-(12) hold jointly."""
        return self.worst_robust_performance < 1.0


def _loop(G, C):
    S = 1.0 / (1.0 + G * C)
    return S, 1.0 - S, C * S


def _worst(x, mask):
    return np.max(np.where(mask, x, 0.0), axis=-1)


def verify_joint(design, estimates) -> JointVerification:
    """Closed-loop functions of ``design`` (a :class:`JointDesign`) on the measured FRFs
    ``estimates`` (module docstring)."""
    w = np.asarray(estimates[0].omega)
    G = np.array([e.response[:, 0, 0] for e in estimates])
    rel = np.array([e.reliable for e in estimates])
    C = freqresp(design.K, w)[:, 0, 0]
    S, T, U = _loop(G, C)
    S0, T0, U0 = _loop(freqresp(design.P0, w)[:, 0, 0], C)
    wd, ws, wu = (np.abs(freqresp(W, w)[:, 0, 0]) for W in
                  (design.W_delta, design.W_S, design.W_U))
    rp = np.sqrt(np.abs(ws * S) ** 2 + np.abs(wu * U) ** 2)
    return JointVerification(omega=w, reliable=rel, S=S, T=T, U=U, S0=S0, T0=T0, U0=U0,
                             bound_S=1.0 / ws, bound_T=1.0 / wd, bound_U=1.0 / wu,
                             worst_WS_S=_worst(np.abs(ws * S), rel),
                             worst_Wdelta_T=_worst(np.abs(wd * T), rel),
                             worst_WU_U=_worst(np.abs(wu * U), rel),
                             worst_robust_performance=_worst(rp, rel))


def along_reference_plant(arm: DirectDriveArm, posture) -> ct.StateSpace:
    """Continuous linearisation at a static ``posture`` of the arm under
    ``tau = M_hat(q_r) u + h_hat(q_r, 0)`` with ``q_r = posture``: inputs ``u`` (rad/s^2),
    outputs the joint angles; without the input delay."""
    lin = arm.linearize(posture=posture)
    M = arm.rigid_model.mass_matrix(np.asarray(posture, dtype=float))
    return ct.ss(lin.A, lin.B @ M, lin.C, np.zeros((3, 3)))


def _delayed_sampled(arm: DirectDriveArm, posture) -> ct.StateSpace:
    Pd = c2d(along_reference_plant(arm, posture), arm.sample_time, "zoh")
    delay = ct.ss(ct.tf([1.0], [1.0] + [0.0] * arm.input_delay, arm.sample_time))
    return Pd * ct.append(delay, delay, delay)


def mimo_stability(arm: DirectDriveArm, controllers, postures) -> np.ndarray:
    """Spectral radius of the sampled MIMO loop (module docstring) at each posture, with the
    three discrete SISO controllers ``controllers`` (``u_i = K_i e_i``)."""
    K = ct.append(*[ct.ss(k) for k in controllers])
    radii = []
    for posture in postures:
        CL = ct.feedback(_delayed_sampled(arm, posture), K)
        radii.append(float(np.max(np.abs(np.linalg.eigvals(CL.A)))))
    return np.array(radii)


def experiment_model(arm: DirectDriveArm, posture, joint: int, pd, omega) -> np.ndarray:
    """The model's FRF of joint ``joint`` as the closed-loop experiment sees it (module
    docstring), on ``omega`` (rad/s); ``pd`` is the discrete PD of the other joints."""
    P = freqresp(_delayed_sampled(arm, posture), omega)
    C = freqresp(pd, omega)[:, 0, 0]
    o = [k for k in range(3) if k != joint]
    Poo = P[:, o][:, :, o]
    inner = np.linalg.solve(np.eye(2) + C[:, None, None] * Poo,
                            C[:, None, None] * P[:, o][:, :, [joint]])
    return P[:, joint, joint] - (P[:, [joint]][:, :, o] @ inner)[:, 0, 0]
