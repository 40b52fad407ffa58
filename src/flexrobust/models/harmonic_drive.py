"""Harmonic-drive (HD) flexible joint: motor-amplifier, wave generator, flex-spline with
nonlinear stiffness, soft windup and load-history hysteresis, circular spline (000 ch. 2).

Subsystems (000 sec. 2.1, Fig. 2.1), with ``q_m`` the motor / wave-generator angle:

- motor-amplifier (000 sec. 2.1.1): ``tau_m = k_t i_m``; the amplifier turns the command ``u``
  [V] into ``k_a u``, clipped at the current limit ``I_s`` and by the supply voltage against
  the back EMF: ``r_m i_m + k_b dq_m`` must stay within ``+-V_s``, i.e.
  ``(-V_s - k_b dq_m)/r_m <= i_m <= (V_s - k_b dq_m)/r_m``. The thesis states the motoring bound
  ``(V_s - k_b dq_m)/r_m``; the braking bound follows from the same voltage limit;
- wave generator (000 eq. (2.3)): ``J_wg ddq_m = tau_m - tau_w - B_v dq_m - tau_fc`` with
  Coulomb + viscous bearing friction and stiction; the friction law is
  :func:`flexrobust.sim.friction.karnopp_friction`;
- flex-spline (000 eqs. (2.4)-(2.7)): ``tau_s(q) = a1 q^3 + a2 q + K_sw(q)`` of the torsion
  ``q``; the soft-windup correction is modelled by the saddle-shaped
  ``K_sw(q) = -k_sw q exp(-(q/a_sw)^2)`` (the OCR lost eq. (2.5); this form lowers the stiffness
  near zero torsion to ``a2 - k_sw``, the quasi-backlash of the text, and vanishes for
  ``|q| >> a_sw``). The hysteresis is Coulomb-like friction ``B_f`` plus a weighted hyperbolic
  term (eq. (2.6)): after the last load reversal at ``(q*, tau*)``, moving in direction ``s``,
  ``tau_h = tau_s(q) + F* + (s B_f - F*) tanh(gamma s (q - q*))``, ``F* = tau* - tau_s(q*)``.
  It stays within ``tau_s - B_f <= tau_h <= tau_s + B_f`` (eq. (2.7)), its slope right after a
  full reversal is ``tau_s' + 2 gamma B_f`` (``gamma`` sets the loading-to-unloading
  transition) and it depends on the load history through ``(q*, tau*)``, which are states;
- circular spline and kinematic constraint (000 eqs. (2.8)-(2.12)):
  ``q_wg = (N+1) q_c - N q_f``, ``tau_f = N tau_w``, ``tau_c = (N+1) tau_w``. The link sits on
  the flex-spline (circular spline on the housing, ratio ``N``, the usual robot arrangement) or
  on the circular spline (flex-spline cup on the housing, ratio ``N+1``); the flex-spline
  compliance sits between its tooth engagement and its fixed or driven end. With ``r`` the
  resulting ratio, the torsion is ``q = (q_m - r q_l)/N``, the motor sees ``tau_w = tau_h/N``
  and the link ``(r/N) tau_h`` (``tau_f`` or ``tau_c``). Link angles are counted in the motor's
  sense (for the flex-spline output opposite to the flex-spline reference direction of (2.10));
- optional link-side torque sensor: a linear spring ``k_sensor`` between the HD output flange
  (inertia ``flange_inertia``) and the link or the ground; the IRIS sensor is ten times stiffer
  than the HD (000 sec. 4.1).

Modes: ``"restrained"`` (link fixed to the ground, the thesis' torque experiments, 000 sec.
2.2.2 and 4.1) and ``"free"`` (link inertia ``link_inertia`` with viscous ``link_damping``).

Memory (ordinary states, switched only by located events of
:mod:`flexrobust.models.hybrid_rk`, so that the right-hand side is smooth within every step):
the reversal point ``q_rev``, ``tau_rev`` and branch direction ``dir`` of the hysteresis; the
friction mode ``friction`` (-1 / +1 sliding backwards / forwards, 0 stuck: a stuck motor is
locked until its load exceeds the breakaway torque, a sliding one sticks or slides back when
its velocity reaches zero, no chattering); the amplifier mode ``amplifier`` (0 the current
follows the command, +-1 it is limited by ``+-V_s`` against the back EMF).

Default numbers (100:1 HD with a ~1 N m motor; IRIS test joint of 000 sec. 4.1 where legible):

=====================  ===============  ===================================================
parameter              value            source
=====================  ===============  ===================================================
``N``                  100              000 sec. 4.1: 100:1 speed reduction
``k_t``                0.373 N m/A      000 sec. 4.1: RBE-01202 motor "up to 1.12 N m" at
                                        the 3 A current range of 000 sec. 2.2.1
``I_s``                3 A              000 sec. 2.2.1: current commands cover 0-3 A
``k_a``                0.3 A/V          amplifier typical: +-10 V command for +-3 A
``k_b``                0.373 V s/rad    equal to ``k_t`` in SI units
``r_m``, ``V_s``       2 Ohm, 40 V      manufacturer-typical for this motor class
``J_wg``               3.3e-5 kg m^2    rotor ~1.4e-5 (typical) + wave generator 1.93e-5
                                        (HD catalogue, size 20)
``B_v``                1e-4 N m s/rad   HD catalogue no-load running torque, size 20
``tau_fc``, static     0.03, 0.04 N m   HD catalogue starting torque, size 20, ratio 100
``a1``, ``a2``         8.86e8, 1.42e4   least-squares fit (max error 0.8 N m on 0-40 N m)
                                        of the catalogue curve K1/K2/K3 = 1.3/1.8/2.3e4 N m/rad
                                        (T1 = 7, T2 = 25 N m) of a size-20, 100:1 HD whose
                                        rated 40 N m, average 49 N m and peak torques match
                                        000 sec. 4.1
``k_sw``, ``a_sw``     2e3 N m/rad,     chosen: the stiffness near zero drops to 1.22e4, the
                       5e-4 rad         catalogue K1 (about 1.3e4) over its range of
                                        +-7 N m, i.e. about +-5e-4 rad (1.7 arcmin)
``B_f``                2.0 N m          catalogue hysteresis loss of about 1 arcmin at the
                                        tangent stiffness (000 Fig. 2.3 not legible)
``gamma``              3500 1/rad       chosen: reversal slope ``2 gamma B_f`` of about the
                                        linear stiffness (transition over about 1 arcmin)
``k_sensor``           none (rigid)     000 sec. 4.1 gives ten times the HD stiffness when
                                        the sensor is modelled (``1.42e5 N m/rad``)
=====================  ===============  ===================================================
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import NamedTuple

import control as ct
import numba as nb
import numpy as np

from ..errors import InputError, ModelError
from ..sim.friction import karnopp_friction, stick_velocity_zone
from ._jit import kernel
from .hybrid_rk import GUARD_SIG, JUMP_SIG, RHS_SIG, HybridPlant, make_kernels

__all__ = ["HarmonicDriveParameters", "HarmonicDriveJoint", "PortTorques", "DriveJacobian",
           "drive_jacobian",
           "hysteresis_loop", "flexspline_torque", "stiffness_torque"]

# ---------------------------------------------------------------------------------------------
# the drive block: one joint's drive as a flat parameter vector (used by the robot as well)
# ---------------------------------------------------------------------------------------------
(D_KIND, D_N, D_RATIO, D_JM, D_BM, D_FC, D_FS, D_VTOL, D_KA, D_IS, D_VS, D_KB, D_RM, D_KT,
 D_A2, D_A1, D_KSW, D_ASW, D_BF, D_GAMMA, D_DAMP) = range(21)
DRIVE_LEN = 21
KIND_TORQUE, KIND_AMPLIFIER = 0.0, 1.0

#: memory of one drive: reversal point, branch direction, friction mode, amplifier mode
MEMORY_NAMES = ("q_rev", "tau_rev", "dir", "friction", "amplifier")
DRIVE_MEMORY = len(MEMORY_NAMES)
#: friction modes: sliding backwards / stuck / sliding forwards; amplifier modes: current
#: limited by -V_s / free / limited by +V_s against the back EMF
STUCK, FREE = 0.0, 0.0
#: torsion-rate tolerance of the hysteresis reversal guard [rad/s]
REVERSAL_RATE_TOL = 1e-10
#: a motor velocity within this time of Coulomb-level deceleration from zero counts as a zero
#: crossing at a friction event [s] (an event lands a hair past its root; a larger mismatch
#: between the friction mode and the velocity is a mode to resynchronise)
ZERO_CROSSING_TIME = 1e-6
#: the friction law: Coulomb sliding friction and stiction (stuck: locked while the load is
#: within breakaway) are evaluated with :func:`flexrobust.sim.friction.karnopp_friction`; the
#: sliding direction and the stuck state are discrete modes switched by located events, so the
#: stick band of fixed-step Karnopp integration is not needed
_LOCKED = np.inf


@kernel(inline=True)
def _tau_s(q, a1, a2, k_sw, a_sw):
    # 000 eq. (2.4) with the soft-windup correction K_sw(q) = -k_sw q exp(-(q/a_sw)^2)
    z = q / a_sw
    return a1 * q * q * q + a2 * q - k_sw * q * np.exp(-z * z)


@kernel()
def _stiffness_slope(q, a1, a2, k_sw, a_sw):
    z = q / a_sw
    return 3.0 * a1 * q * q + a2 - k_sw * np.exp(-z * z) * (1.0 - 2.0 * z * z)


@kernel()
def stiffness_energy(q, a1, a2, k_sw, a_sw):
    # integral of the torque-torsion curve from 0 to q
    z = q / a_sw
    return 0.25 * a1 * q ** 4 + 0.5 * a2 * q * q + 0.5 * k_sw * a_sw * a_sw * (np.exp(-z * z) - 1.0)


@kernel(inline=True)
def _tau_h(q, q_rev, tau_rev, s, a1, a2, k_sw, a_sw, B_f, gamma):
    # 000 eqs. (2.6)-(2.7): branch of direction s since the reversal point (q_rev, tau_rev)
    ts = _tau_s(q, a1, a2, k_sw, a_sw)
    if B_f == 0.0:
        return ts
    f_rev = tau_rev - _tau_s(q_rev, a1, a2, k_sw, a_sw)
    return ts + f_rev + (s * B_f - f_rev) * np.tanh(gamma * s * (q - q_rev))


@kernel()
def _hysteresis_partials(q, q_rev, tau_rev, s, a1, a2, k_sw, a_sw, B_f, gamma):
    """``(d tau_h/dq, d tau_h/dq_rev, d tau_h/dtau_rev)``."""
    slope = _stiffness_slope(q, a1, a2, k_sw, a_sw)
    if B_f == 0.0:
        return slope, 0.0, 0.0
    f_rev = tau_rev - _tau_s(q_rev, a1, a2, k_sw, a_sw)
    t = np.tanh(gamma * s * (q - q_rev))
    dt = gamma * s * (1.0 - t * t)
    d_frev = 1.0 - t
    d_qrev = -_stiffness_slope(q_rev, a1, a2, k_sw, a_sw) * d_frev - (s * B_f - f_rev) * dt
    return slope + (s * B_f - f_rev) * dt, d_qrev, d_frev


@kernel(inline=True)
def _current_command(u, blk):
    # 000 sec. 2.1.1: amplifier gain and current limit (constant while u is held)
    return min(max(blk[D_KA] * u, -blk[D_IS]), blk[D_IS])


@kernel(inline=True)
def _voltage_rooms(u, dq_m, blk):
    """Room of the commanded current below the upper and above the lower supply-voltage
    limit ``(+-V_s - k_b dq_m)/r_m`` (000 sec. 2.1.1)."""
    c = _current_command(u, blk)
    hi = (blk[D_VS] - blk[D_KB] * dq_m) / blk[D_RM]
    lo = (-blk[D_VS] - blk[D_KB] * dq_m) / blk[D_RM]
    return hi - c, c - lo


@kernel()
def amplifier_regime(u, dq_m, blk):
    """The amplifier mode the state is in: +1 / -1 when the current is limited by ``+-V_s``
    against the back EMF, 0 when it follows the command."""
    room_hi, room_lo = _voltage_rooms(u, dq_m, blk)
    if room_hi < 0.0:
        return 1.0
    if room_lo < 0.0:
        return -1.0
    return FREE


@kernel(inline=True)
def _amplifier_current(u, dq_m, blk, mode):
    if mode > 0.0:
        return (blk[D_VS] - blk[D_KB] * dq_m) / blk[D_RM]
    if mode < 0.0:
        return (-blk[D_VS] - blk[D_KB] * dq_m) / blk[D_RM]
    return _current_command(u, blk)


@kernel(inline=True)
def drive_torques(blk, q_l, q_m, dq_l, dq_m, u, mem):
    """One drive (000 sec. 2.1) with memory ``mem = (q_rev, tau_rev, dir, friction mode,
    amplifier mode)``: ``(tau_link, tau_applied, tau_f, q, dq)``: torque on the link,
    non-friction torque on the motor (motor torque minus the reaction ``tau_f / N``),
    flex-spline torque, torsion and torsion rate."""
    N = blk[D_N]
    r = blk[D_RATIO]
    q = (q_m - r * q_l) / N
    dq = (dq_m - r * dq_l) / N
    tf = _tau_h(q, mem[0], mem[1], mem[2], blk[D_A1], blk[D_A2], blk[D_KSW], blk[D_ASW],
                blk[D_BF], blk[D_GAMMA]) + blk[D_DAMP] * dq
    if blk[D_KIND] == KIND_AMPLIFIER:
        tm = blk[D_KT] * _amplifier_current(u, dq_m, blk, mem[4])
    else:
        tm = u
    return (r / N) * tf, tm - tf / N, tf, q, dq


@kernel(inline=True)
def has_friction(blk):
    return blk[D_FC] > 0.0 or blk[D_FS] > 0.0


@kernel(inline=True)
def motor_acceleration(blk, applied, dq_m, mode):
    """Wave-generator acceleration (000 eq. (2.3)): Coulomb friction in the direction of the
    friction mode plus viscous friction, or locked when stuck."""
    if not has_friction(blk):
        return (applied - blk[D_BM] * dq_m) / blk[D_JM]
    if mode == STUCK:
        return (applied + karnopp_friction(0.0, applied, blk[D_FC], _LOCKED, 0.0, 0.0)) / blk[D_JM]
    coulomb = karnopp_friction(mode, applied, blk[D_FC], blk[D_FS], 0.0, 0.0)
    return (applied + coulomb - blk[D_BM] * dq_m) / blk[D_JM]


@kernel(inline=True)
def drive_guards(blk, now, u, mem):
    """The three guards of one drive, ``>= 0`` until (0) the torsion reverses against the
    hysteresis branch, (1) a sliding motor's velocity reaches zero or a stuck motor's load
    exceeds breakaway, (2) the supply-voltage limit becomes active or inactive. ``now`` is
    ``(q_l, q_m, dq_l, dq_m)``. Each mode's right-hand side continues smoothly past its guard
    (events of kind 0 in :mod:`~flexrobust.models.hybrid_rk`); the reversal is of kind 2: at
    zero torsion rate the new branch leaves the reversal point with the old branch's torque
    (000 eq. (2.6) at ``q = q*``), so the two branches differ by O((t - t_e)^2) after it. The
    torques (the flex-spline curve) are evaluated only for a stuck motor, whose guard is its
    load."""
    dq = (now[3] - blk[D_RATIO] * now[2]) / blk[D_N]
    g_rev = mem[2] * dq + REVERSAL_RATE_TOL if blk[D_BF] > 0.0 else 1.0
    g_fric = 1.0
    if has_friction(blk):
        if mem[3] == STUCK:
            applied = drive_torques(blk, now[0], now[1], now[2], now[3], u, mem)[1]
            g_fric = blk[D_FS] - abs(applied)
        else:
            g_fric = mem[3] * now[3]
    g_amp = 1.0
    if blk[D_KIND] == KIND_AMPLIFIER:
        room_hi, room_lo = _voltage_rooms(u, now[3], blk)
        if mem[4] > 0.0:
            g_amp = -room_hi
        elif mem[4] < 0.0:
            g_amp = -room_lo
        else:
            g_amp = min(room_hi, room_lo)
    return g_rev, g_fric, g_amp


#: kinds (:mod:`~flexrobust.models.hybrid_rk`) of the three guards of a drive (drive_guards)
DRIVE_GUARD_KINDS = (2, 0, 0)


@kernel()
def reversal_jump(blk, q, mem):
    """New memory ``(q*, tau*, s)`` at a load reversal at torsion ``q``."""
    tau = _tau_h(q, mem[0], mem[1], mem[2], blk[D_A1], blk[D_A2], blk[D_KSW], blk[D_ASW],
                 blk[D_BF], blk[D_GAMMA])
    return q, tau, -mem[2]


@kernel()
def friction_jump(blk, applied, dq_m, mode):
    """``(dq_m, mode)`` after a friction event: a stuck motor whose load exceeds breakaway
    slides in the direction of the load; a sliding motor whose velocity reached zero sticks
    when the load is within breakaway and else slides back; a mode out of step with a clearly
    non-zero velocity (an initial state) is resynchronised."""
    if mode == STUCK:
        return dq_m, (1.0 if applied > 0.0 else -1.0)
    if abs(dq_m) > blk[D_VTOL]:
        return dq_m, (1.0 if dq_m > 0.0 else -1.0)
    if abs(applied) <= blk[D_FS]:
        return 0.0, STUCK
    return 0.0, (1.0 if applied > 0.0 else -1.0)


@kernel()
def amplifier_jump(u, dq_m, blk, mode):
    """Amplifier mode after its guard: a limited current becomes free again; a free one
    becomes limited by the bound it crossed."""
    if mode != FREE:
        return FREE
    room_hi, room_lo = _voltage_rooms(u, dq_m, blk)
    return 1.0 if room_hi < room_lo else -1.0


@kernel()
def drive_jump(blk, k, now, u, mem):
    """Reset of guard ``k`` of :func:`drive_guards`: new ``(dq_m, memory)``."""
    q_rev, tau_rev, s, fmode, amode = mem
    dq_m = now[3]
    if k == 0:
        q = (now[1] - blk[D_RATIO] * now[0]) / blk[D_N]
        q_rev, tau_rev, s = reversal_jump(blk, q, mem)
    elif k == 1:
        applied = drive_torques(blk, now[0], now[1], now[2], now[3], u, mem)[1]
        dq_m, fmode = friction_jump(blk, applied, dq_m, fmode)
    else:
        amode = amplifier_jump(u, dq_m, blk, amode)
    return dq_m, (q_rev, tau_rev, s, fmode, amode)


def initial_memory(friction: bool) -> np.ndarray:
    """Memory of a drive at rest: virgin hysteresis (loading towards positive torsion), stuck
    (when it has friction), amplifier free."""
    return np.array([0.0, 0.0, 1.0, STUCK if friction else 1.0, FREE])


# array versions (numpy ufuncs) of the scalar kernels, for outputs, energies and plots
_F5 = ["float64(float64, float64, float64, float64, float64)"]
stiffness_torque = nb.vectorize(_F5, cache=True)(_tau_s.py_func)
stiffness_torque.__doc__ = """``tau_s(q) = a1 q^3 + a2 q + K_sw(q)`` of 000 eq. (2.4) (numpy ufunc
of ``(q, a1, a2, k_sw, a_sw)``) [N m]."""
_stiffness_slope_u = nb.vectorize(_F5, cache=True)(_stiffness_slope.py_func)
_stiffness_energy_u = nb.vectorize(_F5, cache=True)(stiffness_energy.py_func)
flexspline_torque = nb.vectorize(["float64(" + ", ".join(["float64"] * 10) + ")"],
                                 cache=True)(_tau_h.py_func)
flexspline_torque.__doc__ = """Flex-spline torque with hysteresis (000 eqs. (2.4)-(2.7)), numpy
ufunc of ``(q, q_rev, tau_rev, s, a1, a2, k_sw, a_sw, B_f, gamma)``: the branch of direction ``s``
(+1 towards positive torsion, -1 towards negative) since the reversal point
``(q_rev, tau_rev)`` [N m]."""


# ---------------------------------------------------------------------------------------------
# parameters
# ---------------------------------------------------------------------------------------------
_OUTPUTS = ("flexspline", "circular")


@dataclass(frozen=True)
class HarmonicDriveParameters:
    """Physical parameters of one harmonic-drive joint (SI units; defaults in the module
    docstring). ``output`` is ``"flexspline"`` (circular spline on the housing, ratio ``N``) or
    ``"circular"`` (flex-spline on the housing, ratio ``N + 1``)."""

    N: float = 100.0
    output: str = "flexspline"
    k_t: float = 0.373
    k_a: float = 0.3
    I_s: float = 3.0
    V_s: float = 40.0
    k_b: float = 0.373
    r_m: float = 2.0
    J_wg: float = 3.3e-5
    B_v: float = 1.0e-4
    tau_fc: float = 0.03
    tau_static: float = 0.04
    a1: float = 8.86e8
    a2: float = 1.42e4
    k_sw: float = 2.0e3
    a_sw: float = 5.0e-4
    B_f: float = 2.0
    gamma: float = 3500.0
    damping: float = 0.0
    rated_torque: float = 40.0

    def __post_init__(self):
        positive = ("N", "k_t", "k_a", "I_s", "V_s", "r_m", "J_wg", "a2", "a_sw",
                    "rated_torque")
        non_negative = ("k_b", "B_v", "tau_fc", "tau_static", "a1", "k_sw", "B_f", "gamma",
                        "damping")
        for name in positive + non_negative:
            value = getattr(self, name)
            if not np.isfinite(value):
                raise ModelError(f"harmonic drive parameter {name} = {value!r} is not finite")
            if name in positive and not value > 0.0:
                raise ModelError(f"harmonic drive parameter {name} = {value!r} must be > 0")
            if name in non_negative and value < 0.0:
                raise ModelError(f"harmonic drive parameter {name} = {value!r} must be >= 0")
        if self.output not in _OUTPUTS:
            raise ModelError(f"output must be one of {_OUTPUTS}; got {self.output!r}")
        if self.k_sw >= self.a2:
            raise ModelError(f"soft-windup depth k_sw = {self.k_sw:g} must be below the linear "
                             f"stiffness a2 = {self.a2:g} (the torque-torsion curve must be "
                             "increasing)")
        if self.tau_static < self.tau_fc:
            raise ModelError(f"static friction {self.tau_static:g} N m must be >= the Coulomb "
                             f"level {self.tau_fc:g} N m")
        if self.B_f > 0.0 and self.gamma <= 0.0:
            raise ModelError("hysteresis B_f > 0 needs a transition factor gamma > 0")

    @property
    def ratio(self) -> float:
        """Reduction from motor to link: ``N`` (flex-spline output) or ``N + 1``."""
        return self.N if self.output == "flexspline" else self.N + 1.0

    def replace(self, **changes) -> "HarmonicDriveParameters":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def stiffness(self, q) -> np.ndarray:
        """``tau_s(q)`` of 000 eq. (2.4) [N m]."""
        return stiffness_torque(q, self.a1, self.a2, self.k_sw, self.a_sw)

    def tangent_stiffness(self, q) -> np.ndarray:
        """``d tau_s / dq`` [N m/rad]."""
        return _stiffness_slope_u(q, self.a1, self.a2, self.k_sw, self.a_sw)

    def torsion_at(self, tau: float) -> float:
        """Torsion at which ``tau_s`` equals ``tau`` (Newton on the monotone curve) [rad]."""
        q = tau / self.a2
        for _ in range(100):
            step = (float(self.stiffness(q)) - tau) / float(self.tangent_stiffness(q))
            q -= step
            if abs(step) <= 1e-15 * max(1.0, abs(q)):
                break
        return q

    def max_tangent_stiffness(self) -> float:
        """Largest tangent stiffness up to the rated torque, including the hysteresis slope
        after a full reversal [N m/rad] (sets the default integration step)."""
        q = self.torsion_at(self.rated_torque)
        return float(self.tangent_stiffness(q)) + 2.0 * self.gamma * self.B_f

    def drive_block(self) -> np.ndarray:
        """The flat kernel vector of this drive (layout ``D_*`` of this module)."""
        blk = np.zeros(DRIVE_LEN)
        blk[D_KIND] = KIND_AMPLIFIER
        blk[D_N], blk[D_RATIO] = self.N, self.ratio
        blk[D_JM], blk[D_BM] = self.J_wg, self.B_v
        blk[D_FC], blk[D_FS] = self.tau_fc, self.tau_static
        # velocity tolerance of a zero crossing: what breakaway torque changes in 1 us
        blk[D_VTOL] = stick_velocity_zone(max(self.tau_fc, self.tau_static, 1e-12), self.J_wg,
                                          ZERO_CROSSING_TIME)
        blk[D_KA], blk[D_IS], blk[D_VS] = self.k_a, self.I_s, self.V_s
        blk[D_KB], blk[D_RM], blk[D_KT] = self.k_b, self.r_m, self.k_t
        blk[D_A2], blk[D_A1], blk[D_KSW], blk[D_ASW] = self.a2, self.a1, self.k_sw, self.a_sw
        blk[D_BF], blk[D_GAMMA], blk[D_DAMP] = self.B_f, self.gamma, self.damping
        return blk


def hysteresis_loop(parameters: HarmonicDriveParameters, q, *, q_rev: float = 0.0,
                    tau_rev: float = 0.0, direction: float = 1.0) -> np.ndarray:
    """Flex-spline torque along a quasi-static torsion path ``q`` (000 eq. (2.6), Fig. 2.4):
    the reversal point is updated wherever the path changes direction, so the result depends
    on the load history. Starts from the memory ``(q_rev, tau_rev, direction)`` (the virgin
    state by default).

    Examples
    --------
    >>> p = HarmonicDriveParameters()
    >>> q = np.concatenate([np.linspace(0, 2e-3, 50), np.linspace(2e-3, -2e-3, 100)])
    >>> tau = hysteresis_loop(p, q)
    >>> bool(tau[49] > p.stiffness(2e-3))      # loading branch above the spring curve
    True
    """
    q = np.asarray(q, dtype=float)
    if q.ndim != 1 or q.size == 0 or not np.all(np.isfinite(q)):
        raise InputError("q must be a non-empty 1-D array of finite torsion angles [rad]")
    if direction not in (1.0, -1.0):
        raise InputError(f"direction must be +1 or -1; got {direction!r}")
    blk = parameters.drive_block()
    out = np.empty(q.size)
    s, qr, tr = float(direction), float(q_rev), float(tau_rev)
    prev = q[0]
    for k, qk in enumerate(q):
        if (qk - prev) * s < 0.0:
            qr, tr, s = reversal_jump(blk, prev, (qr, tr, s, STUCK, FREE))
        out[k] = flexspline_torque(qk, qr, tr, s, parameters.a1, parameters.a2,
                                   parameters.k_sw, parameters.a_sw, parameters.B_f,
                                   parameters.gamma)
        prev = qk
    return out


# ---------------------------------------------------------------------------------------------
# the single-joint plant
# ---------------------------------------------------------------------------------------------
# parameter vector of the joint kernels: drive block, then the output side
(J_FREE, J_SENSOR, J_KS, J_CS, J_JO, J_JL, J_BL) = range(DRIVE_LEN, DRIVE_LEN + 7)
_JOINT_LEN = DRIVE_LEN + 7


@kernel()
def _joint_unpack(x, p):
    """``(q_o, q_l, dq_o, dq_l, nc)``: output-flange and link coordinates of the joint state
    (zero where the mode has none) and the number of continuous states."""
    free = p[J_FREE] != 0.0
    sensor = p[J_SENSOR] != 0.0
    npos = 1 + int(free) + int(sensor)
    q_o = q_l = dq_o = dq_l = 0.0
    k = 1
    if sensor:
        q_o, dq_o = x[k], x[npos + k]
        k += 1
    if free:
        q_l, dq_l = x[k], x[npos + k]
        if not sensor:
            q_o, dq_o = q_l, dq_l
    return q_o, q_l, dq_o, dq_l, 2 * npos


@kernel(inline=True)
def _joint_memory(x, nc):
    return x[nc], x[nc + 1], x[nc + 2], x[nc + 3], x[nc + 4]


@kernel(RHS_SIG)
def _joint_rhs(x, u, p, dx, w):
    q_o, q_l, dq_o, dq_l, nc = _joint_unpack(x, p)
    npos = nc // 2
    mem = _joint_memory(x, nc)
    t_link, applied, _, _, _ = drive_torques(p, q_o, x[0], dq_o, x[npos], u[0], mem)
    for k in range(npos):
        dx[k] = x[npos + k]
    dx[npos] = motor_acceleration(p, applied, x[npos], mem[3])
    k = 1
    if p[J_SENSOR] != 0.0:
        # the flange between the flex-spline and the sensor spring (to the link or the ground)
        t_sensor = p[J_KS] * (q_o - q_l) + p[J_CS] * (dq_o - dq_l)
        dx[npos + k] = (t_link - t_sensor) / p[J_JO]
        k += 1
        t_link = t_sensor
    if p[J_FREE] != 0.0:
        dx[npos + k] = (t_link - p[J_BL] * dq_l) / p[J_JL]
    for m in range(nc, x.size):
        dx[m] = 0.0


@kernel(GUARD_SIG)
def _joint_guard(x0, x, u, p, g, w):
    q_o, _, dq_o, _, nc = _joint_unpack(x, p)
    npos = nc // 2
    g[0], g[1], g[2] = drive_guards(p, (q_o, x[0], dq_o, x[npos]), u[0], _joint_memory(x, nc))


@kernel(JUMP_SIG)
def _joint_jump(x, k, u, p, w):
    q_o, _, dq_o, _, nc = _joint_unpack(x, p)
    npos = nc // 2
    x[npos], mem = drive_jump(p, k, (q_o, x[0], dq_o, x[npos]), u[0], _joint_memory(x, nc))
    x[nc], x[nc + 1], x[nc + 2], x[nc + 3], x[nc + 4] = mem


_JOINT_KERNELS = make_kernels(_joint_rhs, _joint_guard, _joint_jump)


class PortTorques(NamedTuple):
    """Torques at the three ports of the HD (000 eqs. (2.11)-(2.12)) [N m].

    Attributes
    ----------
    tau_w : wave generator (the load the motor sees), ``tau_f / N``.
    tau_f : flex-spline, ``N tau_w``.
    tau_c : circular spline, ``(N + 1) tau_w``.
    """

    tau_w: np.ndarray
    tau_f: np.ndarray
    tau_c: np.ndarray


_MODES = ("restrained", "free")


class HarmonicDriveJoint(HybridPlant):
    """One harmonic-drive joint as a plant (000 ch. 2; module docstring).

    Parameters
    ----------
    parameters : HarmonicDriveParameters, optional
        Drive parameters; keyword ``overrides`` change single fields
        (``HarmonicDriveJoint(B_f=0.0)``).
    mode : {"restrained", "free"}
        Link fixed to the ground (000 sec. 4.1) or free with ``link_inertia``.
    link_inertia : float
        Link inertia about the joint axis [kg m^2] (free mode).
    link_damping : float
        Viscous friction of the output bearing [N m s/rad].
    sensor_stiffness : float, optional
        Link-side torque-sensor stiffness [N m/rad]; ``None`` for a rigid sensor.
    sensor_damping : float
        Viscous damping of the sensor spring [N m s/rad].
    flange_inertia : float
        Inertia of the output flange between flex-spline and sensor [kg m^2].
    max_step, event_tolerance, method
        Integration settings (:class:`~flexrobust.models.hybrid_rk.HybridPlant`).

    States: ``q_m`` [rad] (motor), ``q_o`` (flange, with a sensor), ``q_l`` (link, free mode),
    their rates, then the memory ``q_rev`` [rad], ``tau_rev`` [N m], ``dir``, ``friction`` and
    ``amplifier`` (module docstring). Input: amplifier command ``u`` [V]. Outputs: ``tau_j``
    (joint torque at the link side: the sensor torque, or the flex-spline output torque),
    ``q_m``, ``dq_m`` and in free mode ``q_l``, ``dq_l``.

    Examples
    --------
    >>> hd = HarmonicDriveJoint()
    >>> res = hd.simulate(0.2, 5.0, 1e-3)               # 5 V -> 1.5 A, restrained output
    >>> tau = float(res.signal("tau_j")[-1])             # N (k_t i - friction), motor stuck
    >>> bool(100 * (0.373 * 1.5 - 0.04) <= tau <= 100 * (0.373 * 1.5 + 0.04)), round(tau, 1)
    (True, 52.6)
    """

    input_names = ("u",)

    def __init__(self, parameters: HarmonicDriveParameters | None = None, *,
                 mode: str = "restrained", link_inertia: float = 0.5,
                 link_damping: float = 0.0, sensor_stiffness: float | None = None,
                 sensor_damping: float = 0.0, flange_inertia: float = 2.0e-4,
                 max_step: float | None = None, event_tolerance: float = 1e-10,
                 method: str = "dop853", **overrides):
        params = HarmonicDriveParameters() if parameters is None else parameters
        if overrides:
            params = params.replace(**overrides)
        if mode not in _MODES:
            raise ModelError(f"mode must be one of {_MODES}; got {mode!r}")
        _check_positive(link_inertia=link_inertia, flange_inertia=flange_inertia)
        _check_non_negative(link_damping=link_damping, sensor_damping=sensor_damping)
        if sensor_stiffness is not None:
            _check_positive(sensor_stiffness=sensor_stiffness)
        self.parameters = params
        self.mode = mode
        self.link_inertia = float(link_inertia)
        self.link_damping = float(link_damping)
        self.sensor_stiffness = None if sensor_stiffness is None else float(sensor_stiffness)
        self.sensor_damping = float(sensor_damping)
        self.flange_inertia = float(flange_inertia)
        self._set_names()
        p = np.zeros(_JOINT_LEN)
        p[:DRIVE_LEN] = params.drive_block()
        p[J_FREE] = float(mode == "free")
        p[J_SENSOR] = float(sensor_stiffness is not None)
        p[J_KS] = 0.0 if sensor_stiffness is None else sensor_stiffness
        p[J_CS], p[J_JO] = sensor_damping, flange_inertia
        p[J_JL], p[J_BL] = link_inertia, link_damping
        super().__init__(_JOINT_KERNELS, p,
                         n_continuous=2 * self._npos, guard_kinds=DRIVE_GUARD_KINDS,
                         work_shape=(1, 1),
                         max_step=self._default_step() if max_step is None else max_step,
                         event_tolerance=event_tolerance, method=method)

    # ----- layout -------------------------------------------------------------------------
    def _set_names(self):
        pos = ["q_m"]
        if self.sensor_stiffness is not None:
            pos.append("q_o")
        if self.mode == "free":
            pos.append("q_l")
        self._npos = len(pos)
        self.state_names = tuple(pos + ["d" + n for n in pos] + list(MEMORY_NAMES))
        outs = ["tau_j", "q_m", "dq_m"] + (["q_l", "dq_l"] if self.mode == "free" else [])
        self.output_names = tuple(outs)

    def _default_step(self) -> float:
        """``0.4 / w_max`` (at most 1 ms), ``w_max`` the fastest undamped mode at the largest
        tangent stiffness up to the rated torque (DOP853 keeps the energy error of such a mode
        below 1e-7 over 10 s at this step)."""
        K, M = self._stiffness_and_mass(self.parameters.max_tangent_stiffness())
        w2 = np.linalg.eigvals(np.linalg.solve(M, K)).real
        return float(min(1e-3, 0.4 / np.sqrt(max(w2.max(), 1e-12))))

    def _stiffness_and_mass(self, k_hd: float):
        """Stiffness and mass matrices of the positions ``q_m, (q_o), (q_l)`` for an HD of
        tangent stiffness ``k_hd`` (torsion ``(q_m - r q_o)/N``)."""
        prm = self.parameters
        n = self._npos
        T = np.zeros((1, n))
        T[0, 0] = 1.0 / prm.N
        if n > 1:
            T[0, 1] = -prm.ratio / prm.N
        K = k_hd * T.T @ T
        masses = [prm.J_wg]
        if self.sensor_stiffness is not None:
            masses.append(self.flange_inertia)
            ks = self.sensor_stiffness
            K[1, 1] += ks
            if self.mode == "free":
                K[1, 2] -= ks
                K[2, 1] -= ks
                K[2, 2] += ks
        if self.mode == "free":
            masses.append(self.link_inertia)
        return K, np.diag(masses)

    def initial_state(self) -> np.ndarray:
        """At rest, untwisted, virgin hysteresis memory (loading towards positive torsion),
        motor stuck (with friction), amplifier free."""
        x = np.zeros(self.nx)
        x[2 * self._npos:] = initial_memory(self.parameters.tau_static > 0.0)
        return x

    # ----- signals ------------------------------------------------------------------------
    def _coordinates(self, x):
        x = np.asarray(x, dtype=float)
        n = self._npos
        q_m, dq_m = x[..., 0], x[..., n]
        zero = np.zeros_like(q_m)
        q_o = x[..., 1] if self.sensor_stiffness is not None else zero
        dq_o = x[..., n + 1] if self.sensor_stiffness is not None else zero
        q_l = x[..., n - 1] if self.mode == "free" else zero
        dq_l = x[..., 2 * n - 1] if self.mode == "free" else zero
        if self.sensor_stiffness is None:
            q_o, dq_o = q_l, dq_l
        return q_m, q_o, q_l, dq_m, dq_o, dq_l, x[..., 2 * n:]

    def torsion(self, x) -> np.ndarray:
        """Flex-spline torsion ``(q_m - r q_o)/N`` [rad]."""
        q_m, q_o = self._coordinates(x)[:2]
        return (q_m - self.parameters.ratio * q_o) / self.parameters.N

    def flexspline_torque(self, x) -> np.ndarray:
        """Flex-spline torque ``tau_h`` with hysteresis (and damping) [N m]."""
        prm = self.parameters
        q_m, q_o, _, dq_m, dq_o, _, mem = self._coordinates(x)
        q = (q_m - prm.ratio * q_o) / prm.N
        dq = (dq_m - prm.ratio * dq_o) / prm.N
        return (flexspline_torque(q, mem[..., 0], mem[..., 1], mem[..., 2], prm.a1, prm.a2,
                                  prm.k_sw, prm.a_sw, prm.B_f, prm.gamma) + prm.damping * dq)

    def port_torques(self, x) -> PortTorques:
        """Torques at wave generator, flex-spline and circular spline (000 (2.11)-(2.12))."""
        tau_f = self.flexspline_torque(x)
        tau_w = tau_f / self.parameters.N
        return PortTorques(tau_w, self.parameters.N * tau_w, (self.parameters.N + 1.0) * tau_w)

    def port_angles(self, x):
        """``(q_wg, q_c, q_f)``: wave-generator, circular-spline and flex-spline (engagement)
        angles in the sign convention of 000 eq. (2.10), ``q_wg = (N+1) q_c - N q_f``."""
        prm = self.parameters
        q_m, q_o = self._coordinates(x)[:2]
        if prm.output == "flexspline":
            # circular spline on the housing; the link turns with -q_f (motor sense)
            return q_m, np.zeros_like(q_m), -q_m / prm.N
        return q_m, q_o, ((prm.N + 1.0) * q_o - q_m) / prm.N

    def joint_torque(self, x) -> np.ndarray:
        """Link-side joint torque: sensor torque, or flex-spline output torque [N m]."""
        if self.sensor_stiffness is not None:
            _, q_o, q_l, _, dq_o, dq_l, _ = self._coordinates(x)
            return self.sensor_stiffness * (q_o - q_l) + self.sensor_damping * (dq_o - dq_l)
        return self.parameters.ratio / self.parameters.N * self.flexspline_torque(x)

    def motor_current(self, x, u) -> np.ndarray:
        """Amplifier output current ``i_m`` [A] (000 sec. 2.1.1): the command clipped at the
        current limit and by the supply voltage against the back EMF."""
        dq_m = self._coordinates(x)[3]
        blk = self._params[0]
        u = np.broadcast_to(np.asarray(u, dtype=float)[..., 0], np.shape(dq_m))
        return np.vectorize(lambda a, b: _amplifier_current(
            a, b, blk, amplifier_regime(a, b, blk)))(u, dq_m)

    def outputs(self, x, u) -> np.ndarray:
        q_m, _, q_l, dq_m, _, dq_l, _ = self._coordinates(x)
        cols = [self.joint_torque(x), q_m, dq_m]
        if self.mode == "free":
            cols += [q_l, dq_l]
        return np.stack(cols, axis=-1)

    def energy(self, x) -> np.ndarray:
        """Kinetic energy plus the elastic energy of the flex-spline curve (without the
        hysteresis term) and of the sensor [J]; conserved when friction, damping, hysteresis
        and the input are zero."""
        prm = self.parameters
        q_m, q_o, q_l, dq_m, dq_o, dq_l, _ = self._coordinates(x)
        E = 0.5 * prm.J_wg * dq_m ** 2
        q = (q_m - prm.ratio * q_o) / prm.N
        E = E + _stiffness_energy_u(q, prm.a1, prm.a2, prm.k_sw, prm.a_sw)
        if self.sensor_stiffness is not None:
            E = E + 0.5 * self.flange_inertia * dq_o ** 2
            E = E + 0.5 * self.sensor_stiffness * (q_o - q_l) ** 2
        if self.mode == "free":
            E = E + 0.5 * self.link_inertia * dq_l ** 2
        return E

    # ----- linearisation ------------------------------------------------------------------
    def linearize(self, x_op=None, u_op=None, *, stiction: bool = True) -> ct.StateSpace:
        """Analytic Jacobian linearisation about ``(x_op, u_op)``.

        The hysteresis enters with the slope of the branch the memory selects (a small signal
        that reverses the load sees a different slope; the Jacobian is one-sided there). A
        stuck motor (zero velocity, load within breakaway) is locked when ``stiction`` is
        True, as in :meth:`advance`; ``stiction=False`` drops Coulomb friction and stiction
        (the nominal motor ``1/(J s + B)`` of 000 sec. 2.5.1). Memory states have zero rows.
        """
        x0, u0 = self._operating_point(x_op, u_op)
        A, B, C = self._jacobians(x0, u0, stiction)
        D = np.zeros((self.ny, self.nu))
        return ct.ss(A, B, C, D, inputs=list(self.input_names),
                     outputs=list(self.output_names), states=list(self.state_names))

    def _jacobians(self, x0, u0, stiction):
        n = self._npos
        q_m, q_o, q_l, dq_m, dq_o, dq_l, mem = self._coordinates(x0)
        jac = drive_jacobian(self._params[0], q_o, q_m, dq_o, dq_m, u0[0], tuple(mem),
                             stiction)
        # state index of each local variable (q_l, q_m, dq_l, dq_m, q_rev, tau_rev)
        index = [1 if n > 1 else -1, 0, n + 1 if n > 1 else -1, n, 2 * n, 2 * n + 1]
        A = np.zeros((self.nx, self.nx))
        B = np.zeros((self.nx, 1))
        A[:n, n:2 * n] = np.eye(n)
        grad_link = np.zeros(self.nx)
        for k, i in enumerate(index):
            if i >= 0:
                A[n, i] += jac.motor[k]
                grad_link[i] += jac.link[k]
        B[n, 0] = jac.motor[6]
        self._output_side_rows(A, grad_link)
        C = np.zeros((self.ny, self.nx))
        C[0] = self._sensor_gradient() if self.sensor_stiffness is not None else grad_link
        C[1, 0], C[2, n] = 1.0, 1.0
        if self.mode == "free":
            C[3, n - 1], C[4, 2 * n - 1] = 1.0, 1.0
        return A, B, C

    def _sensor_gradient(self):
        n = self._npos
        grad = np.zeros(self.nx)
        grad[1], grad[n + 1] = self.sensor_stiffness, self.sensor_damping
        if self.mode == "free":
            grad[2], grad[n + 2] = -self.sensor_stiffness, -self.sensor_damping
        return grad

    def _output_side_rows(self, A, grad_link):
        n, k = self._npos, 1
        if self.sensor_stiffness is not None:
            grad_s = self._sensor_gradient()
            A[n + 1] = (grad_link - grad_s) / self.flange_inertia
            k += 1
            grad_link = grad_s
        if self.mode == "free":
            A[n + k] = grad_link / self.link_inertia
            A[n + k, 2 * n - 1] -= self.link_damping / self.link_inertia


class DriveJacobian(NamedTuple):
    """Partial derivatives of one drive with respect to its local variables
    ``(q_l, q_m, dq_l, dq_m, q_rev, tau_rev, u)``.

    Attributes
    ----------
    link : ndarray (7,)
        Of the torque on the link.
    motor : ndarray (7,)
        Of the motor acceleration (zero when the motor is locked by stiction).
    """

    link: np.ndarray
    motor: np.ndarray


def drive_jacobian(blk, q_l, q_m, dq_l, dq_m, u, mem, stiction) -> DriveJacobian:
    """Analytic partial derivatives of :func:`drive_torques` and :func:`motor_acceleration`
    in the modes of the memory ``mem``.

    Coulomb friction has zero slope while sliding; a stuck motor is locked when ``stiction``
    (as the integrator holds it); ``stiction=False`` keeps only the viscous friction (the
    nominal motor of 000 sec. 2.5.1). The amplifier enters with its mode's slope: the command
    gain (zero beyond the current limit) or the back-EMF slope ``-k_b/r_m`` when the supply
    voltage limits the current."""
    N, r = blk[D_N], blk[D_RATIO]
    q = (q_m - r * q_l) / N
    dtf_dq, dtf_dqr, dtf_dtr = _hysteresis_partials(q, mem[0], mem[1], mem[2], blk[D_A1],
                                                    blk[D_A2], blk[D_KSW], blk[D_ASW],
                                                    blk[D_BF], blk[D_GAMMA])
    d = blk[D_DAMP]
    grad_tf = np.array([-r / N * dtf_dq, dtf_dq / N, -r / N * d, d / N, dtf_dqr, dtf_dtr, 0.0])
    grad_app = -grad_tf / N
    if blk[D_KIND] == KIND_AMPLIFIER:
        if mem[4] != FREE:
            grad_app[3] -= blk[D_KT] * blk[D_KB] / blk[D_RM]
        elif abs(blk[D_KA] * u) < blk[D_IS]:
            grad_app[6] += blk[D_KT] * blk[D_KA]
    else:
        grad_app[6] += 1.0
    if stiction and has_friction(blk) and mem[3] == STUCK:
        return DriveJacobian(r / N * grad_tf, np.zeros(7))      # stuck: locked
    motor = grad_app / blk[D_JM]
    motor[3] -= blk[D_BM] / blk[D_JM]
    return DriveJacobian(r / N * grad_tf, motor)


def _check_positive(**values):
    for name, value in values.items():
        if not (np.isfinite(value) and value > 0.0):
            raise ModelError(f"{name} = {value!r} must be a finite number > 0")


def _check_non_negative(**values):
    for name, value in values.items():
        if not (np.isfinite(value) and value >= 0.0):
            raise ModelError(f"{name} = {value!r} must be a finite number >= 0")
