"""H-infinity synthesis by the two-Riccati formulas, built on SLICOT (SB10FD, the routine of
SB10AD's central controller).

Glover & Doyle (1988), "State-space formulae for all stabilizing controllers that satisfy an
H-infinity norm bound", Syst. Control Lett. 11:167-172, in the modified form of SLICOT
(SB10PD normalisation, SB10QD Riccati equations, SB10RD controller; Petkov, Gu & Konstantinov),
which also handles D11 != 0 and D22 != 0 (the tests compare with an LMI solution on plants
with both; no loop-shifting is needed). This is the H-infinity step of 000 (two-level design)
and of the D-K iteration of 001. Convention (as in python-control and MATLAB): P has inputs
``[w; u]`` and outputs ``[z; y]``, the last ``ncon`` inputs are the controls u, the last
``nmeas`` outputs the measurements y, and ``u = K y``::

                 +---------+
        w ------>|         |------> z         CL = F_l(P, K) : w -> z
                 |    P    |
          +----->|         |------+
          |  u   +---------+   y  |
          |      +---------+      |
          +------|    K    |<-----+
                 +---------+

What is ours and why. SB10AD's own gamma iteration (JOB=3, used by python-control) bisects in
*absolute* steps from the starting gamma (python-control starts at 1e100: ~360 Riccati pairs)
and then scans downward in steps of 0.1 to zero, accepting any level whose closed loop is
merely stable: on plants with gamma ~ 1e3 it takes seconds, and on random plants it returns
levels the controller does not achieve (unstable closed loops, ||CL|| several times gamma; see
bench/bench_hinfsyn.py). Its single-level mode (JOB=4) was seen to report "gamma too small"
(INFO=6) at levels where SB10FD, on the same data, returns a controller achieving them. So here
each level is tested by one SB10FD call, the closed loop F_l(P, K) formed on arrays, its
poles checked and a Hamiltonian level test ``||CL||_inf < gamma (1 + gamma_tol / 10)``
(:func:`flexrobust.robust.hinfnorm.hinfnorm_below`) - the central controller at an admissible
level always passes it, and the slack keeps rounding near the optimum from failing a level.
The optimum is bracketed geometrically (factor-10 steps, bounded) and bisected geometrically
to a relative tolerance, so the result is certified up to the accuracy of the Riccati
solutions: ``gamma_lower`` failed, ``gamma_level`` passed, and the returned ``gamma`` is
``||CL||_inf`` recomputed on the final closed loop by :func:`flexrobust.hinfnorm` (AB13DD,
confirmed) and checked against ``(1 + gamma_tol) gamma_lower``.

Discrete time: P is mapped to continuous time by the inverse Tustin transform, solved there,
and the controller mapped back (:mod:`flexrobust.lti.discretize`); the bilinear map preserves
stability, the H-infinity norm and the standard assumptions exactly. SB10DD (the discrete
SLICOT routine) was not used: it has no gamma iteration, and on 12 random plants it declared
controllers admissible at levels below the optimum for 4 of them (unstable closed loop or
||CL|| > gamma), so it is no better a level test and would need its own discrete checks.
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import control as ct
import numpy as np

from ..errors import (AssumptionError, DimensionError, InputError, NumericalWarning,
                      SynthesisError)
from ..lti.discretize import as_statespace, c2d, d2c
from .hinfnorm import _below, _stability_margin, hinfnorm
from .interconnections import _lft_arrays, lower_lft

__all__ = ["hinfsyn", "HinfsynResult", "HinfsynInfo", "NoStabilisingControllerError"]

_LEVEL_SLACK = 1e-7        # a given level passes if ||CL|| < gamma (1 + slack)
_SEARCH_SLACK = 0.1        # in the search, ||CL|| < gamma (1 + 0.1 gamma_tol) passes: near the
                           # optimum rounding lifts the central controller's norm a hair above
                           # its level, which is no reason to call the level infeasible
_VERIFY_SLACK = 1e-6       # the verified ||CL|| may exceed the level by this (relative)
_BRACKET_STEP = 10.0       # geometric bracketing factor
_MAX_UP = 16               # levels tried upward: gamma0 * 10^16 at most
_ZERO_FLOOR = 1e-9         # below (first feasible level) * floor the optimum counts as 0
_RANK_TOL = 1e-8           # relative singular-value tolerance for the rank assumptions
_AXIS_TOL = 1e-7           # |Re s| <= tol * max(1, |s|): on the imaginary axis


class NoStabilisingControllerError(AssumptionError, SynthesisError):
    """(A, B2) is not stabilisable or (C2, A) not detectable: no controller stabilises P.
    Both an :class:`AssumptionError` (assumption A1 fails) and a :class:`SynthesisError`."""


class HinfsynInfo(NamedTuple):
    """Diagnostics of :func:`hinfsyn`.

    Attributes
    ----------
    gamma_level : float
        The level the central controller was computed for. Normally ``gamma <=
        gamma_level``; on ill-conditioned near-optimal closed loops gamma may exceed it
        slightly, never beyond ``(1 + gamma_tol) * gamma_lower``.
    gamma_lower : float
        The largest level at which SLICOT's central controller failed the test (0.0 if none
        did, or if the optimum is numerically zero): the optimal gamma lies in
        ``(gamma_lower, gamma]`` up to the accuracy of the Riccati solutions.
    peak_frequency : float
        Frequency (rad/s) of the peak of ``sigma_max(CL)``.
    stability_margin : float
        ``-max Re(pole)`` of the closed loop (discrete: ``1 - max |pole|``); positive.
    rcond : tuple of float
        SB10FD's reciprocal condition numbers at ``gamma_level`` (control and measurement
        transformations, X- and Y-Riccati equations).
    evaluations : int
        Number of levels tried (SB10FD calls).
    method : str
        ``"sb10fd"`` or ``"sb10fd+tustin"`` (discrete plant).
    """

    gamma_level: float
    gamma_lower: float
    peak_frequency: float
    stability_margin: float
    rcond: tuple
    evaluations: int
    method: str


class HinfsynResult(NamedTuple):
    """Result of :func:`hinfsyn`; unpacks like python-control's ``K, CL, gam, rcond``.

    Attributes
    ----------
    K : StateSpace
        The controller, ``u = K y`` (positive feedback convention), same time base as P.
    CL : StateSpace
        The closed loop ``F_l(P, K)`` from w to z.
    gamma : float
        ``||CL||_inf``, recomputed independently (AB13DD) on the closed loop.
    info : HinfsynInfo
        Bracket, condition numbers and counts.
    """

    K: ct.StateSpace
    CL: ct.StateSpace
    gamma: float
    info: HinfsynInfo


class _Parts(NamedTuple):
    """The partitioned continuous-time plant (arrays)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    nmeas: int
    ncon: int

    @property
    def blocks(self):
        nw = self.B.shape[1] - self.ncon
        nz = self.C.shape[0] - self.nmeas
        return (self.B[:, :nw], self.B[:, nw:], self.C[:nz], self.C[nz:], self.D[:nz, :nw],
                self.D[:nz, nw:], self.D[nz:, :nw], self.D[nz:, nw:])


class _Level(NamedTuple):
    """A level that passed: the central controller (arrays) at gamma."""

    gamma: float
    K: tuple
    rcond: tuple


def hinfsyn(P, nmeas: int, ncon: int, *, gamma: float | None = None, gamma_tol: float = 1e-4,
            gamma_bracket: tuple[float, float] | None = None,
            check_assumptions: bool = True) -> HinfsynResult:
    """H-infinity (sub)optimal output-feedback controller for the generalised plant P.

    Parameters
    ----------
    P : StateSpace or TransferFunction
        Generalised plant, inputs ``[w; u]``, outputs ``[z; y]`` (continuous, or discrete
        with a numeric sample time).
    nmeas, ncon : int
        Number of measurements y (last outputs) and controls u (last inputs).
    gamma : float, optional
        Sub-optimal design at this level (no search; ``gamma_tol`` and ``gamma_bracket``
        are then unused). Raises :class:`SynthesisError` if no admissible controller
        achieves it.
    gamma_tol : float
        Relative tolerance of the optimum: the result satisfies
        ``gamma <= (1 + gamma_tol) * gamma_lower`` with ``gamma_lower`` shown infeasible,
        hence ``gamma <= (1 + gamma_tol) * gamma_opt``.
    gamma_bracket : (float, float), optional
        Warm start ``(lo, hi)`` (e.g. the previous D-K iteration's
        ``(info.gamma_lower, info.gamma_level)``): the search starts at ``hi`` and ``lo``
        and widens by factors of 10 when they turn out not to bracket the optimum.
    check_assumptions : bool
        Test the standard assumptions (A1)-(A4) first, to fail with a message naming the
        assumption and its usual remedy. Without, a violated assumption surfaces as SLICOT's
        rank error or as a :class:`SynthesisError` (no admissible level); skipping saves
        little (a few ms on a 46-state plant) and suits repeated calls on plants known to be
        fine (D-K iterations).

    Returns
    -------
    HinfsynResult
        ``(K, CL, gamma, info)``.

    Raises
    ------
    DimensionError
        Wrong nmeas/ncon for P.
    AssumptionError
        A standard assumption fails (D12/D21 rank, imaginary-axis zeros of P12/P21); the
        message names it and the usual remedy.
    NoStabilisingControllerError
        (A, B2) not stabilisable or (C2, A) not detectable (a SynthesisError too).
    SynthesisError
        No admissible controller at the given ``gamma``, or numerical failure.

    Examples
    --------
    >>> import control as ct
    >>> P = ct.ss(-1, [[1, 1]], [[1], [1]], [[0, 1], [1, 0]])
    >>> K, CL, gamma, info = hinfsyn(P, 1, 1)
    >>> round(gamma, 3), info.stability_margin > 0
    (0.0, True)
    """
    P = as_statespace(P, name="P")
    nmeas, ncon = _check_partition(P, nmeas, ncon)
    gamma_tol = _check_positive(gamma_tol, "gamma_tol", upper=1.0)
    dt = _time_base(P)
    Pc = d2c(P) if dt else P
    parts = _Parts(*(np.asarray(m, dtype=float) for m in (Pc.A, Pc.B, Pc.C, Pc.D)),
                   nmeas, ncon)
    if check_assumptions:
        _check_assumptions(parts, dt)
    slack = _LEVEL_SLACK if gamma is not None else max(_LEVEL_SLACK, _SEARCH_SLACK * gamma_tol)
    test = _LevelTest(_with_a_state(parts), check_assumptions, slack)
    if gamma is not None:
        candidates, lower = [_suboptimal(test, _check_positive(gamma, "gamma"))], 0.0
        promised = 0.0
    else:
        # bisect to (1 + tol') with (1 + tol')(1 + slack) = 1 + gamma_tol
        candidates, lower = _optimal(test, (1.0 + gamma_tol) / (1.0 + slack) - 1.0,
                                     gamma_bracket)
        # a numerically zero optimum (lower = 0) is resolved to 1e-6 of the first level passed
        promised = (1.0 + gamma_tol) * lower if lower > 0 else \
            candidates[-1].gamma * _ZERO_FLOOR * 1e3
    return _finish(P, dt, candidates, lower, promised, test)


def _check_positive(value, name: str, upper: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        raise InputError(f"{name} must be a positive number; got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and 0.0 < value < upper):
        raise InputError(f"{name} must lie in (0, {upper:g}); got {value!r}")
    return value


def _check_partition(P: ct.StateSpace, nmeas, ncon) -> tuple[int, int]:
    for name, v in (("nmeas", nmeas), ("ncon", ncon)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise DimensionError(f"{name} must be a positive integer; got {v!r}")
    if ncon >= P.ninputs:
        raise DimensionError(f"ncon = {ncon} but P has only {P.ninputs} inputs: P needs the "
                             "exogenous inputs w first and then the ncon controls u "
                             "(ncon < number of inputs)")
    if nmeas >= P.noutputs:
        raise DimensionError(f"nmeas = {nmeas} but P has only {P.noutputs} outputs: P needs "
                             "the performance outputs z first and then the nmeas measurements "
                             "y (nmeas < number of outputs)")
    return int(nmeas), int(ncon)


def _time_base(P: ct.StateSpace) -> float:
    if P.dt is True:
        raise InputError("P is discrete with an unspecified sample time (dt=True); give dt in s")
    return 0.0 if P.dt in (None, 0) else float(P.dt)


def _with_a_state(parts: _Parts) -> _Parts:
    """SLICOT returns without computing anything for a static plant: add one decoupled
    stable state (uncontrollable and unobservable, so the problem is unchanged)."""
    if parts.A.shape[0]:
        return parts
    m, p = parts.B.shape[1], parts.C.shape[0]
    return parts._replace(A=-np.eye(1), B=np.zeros((1, m)), C=np.zeros((p, 1)))


# --- standard assumptions ---------------------------------------------------------------------

def _check_assumptions(parts: _Parts, dt: float) -> None:
    """(A2) rank of D12 / D21, (A1) stabilisability / detectability, (A3)/(A4) no
    imaginary-axis zeros of P12 / P21 (Glover & Doyle 1988; SB10AD's assumptions)."""
    A = parts.A
    B1, B2, C1, C2, _, D12, D21, _ = parts.blocks
    _check_rank_a2(D12, D21)
    _check_stabilisable(A, B2, C2, dt)
    _check_axis_zeros(A, B2, C1, D12, dt, "A3")
    _check_axis_zeros(A.T, C2.T, B1.T, D21.T, dt, "A4")


def _rank(M: np.ndarray) -> int:
    if M.size == 0:
        return 0
    s = np.linalg.svd(M, compute_uv=False)
    return int(np.sum(s > _RANK_TOL * max(1.0, s[0])))


def _check_rank_a2(D12: np.ndarray, D21: np.ndarray) -> None:
    """(A2): D12 full column rank, D21 full row rank."""
    (nz, ncon), (nmeas, nw) = D12.shape, D21.shape
    cases = (("D12", D12, ncon, f"from the {ncon} control input(s) u to the {nz} performance "
              "output(s) z", "some control direction is not penalised at high frequency",
              "add a (small) constant control weight W_U so that every u appears directly in "
              "z"),
             ("D21", D21, nmeas, f"from the {nw} exogenous input(s) w to the {nmeas} "
              "measurement(s) y", "some measurement is noise-free at high frequency",
              "add a (small) sensor-noise weight, an exogenous input entering every "
              "measurement"))
    for name, M, need, what, why, remedy in cases:
        r = _rank(M)
        if r < need:
            raise AssumptionError(f"assumption (A2) fails: {name} (feedthrough {what}) has "
                                  f"rank {r} < {need}, so {why} (the problem is singular). "
                                  f"Usual remedy: {remedy}.")


def _describe(points: np.ndarray, dt: float) -> str:
    """Points of the s-plane (continuous equivalent) in the user's terms (z for discrete)."""
    name, pts = "s", np.asarray(points, dtype=complex)
    if dt:
        name, c = "z", 2.0 / dt
        pts = (c + pts) / (c - pts)
    out = []
    for p in pts:
        re = 0.0 if abs(p.real) <= 1e-9 * max(1.0, abs(p)) else p.real
        out.append(f"{name} = {re:.4g}" + (f"{p.imag:+.4g}j" if abs(p.imag) > 1e-12 else ""))
    return ", ".join(out)


def _hidden_modes(A: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Unstable or marginal eigenvalues of A not seen by C (PBH test). The test runs on the
    unstable invariant subspace only (ordered real Schur form, unstable block first), so fast
    stable modes (e.g. a weight pole at -1e5) do not set the scale of the rank decision."""
    import scipy.linalg as sla

    if A.shape[0] == 0:
        return np.zeros(0, dtype=complex)
    T, Z, k = sla.schur(A, output="real",
                        sort=lambda re, im: re > -_AXIS_TOL * max(1.0, math.hypot(re, im)))
    if k == 0:
        return np.zeros(0, dtype=complex)
    Au, Cu = T[:k, :k], C @ Z[:, :k]
    scale = max(1.0, np.linalg.norm(np.vstack([Au, Cu]), 2))
    return np.array([lam for lam in np.linalg.eigvals(Au)
                     if np.linalg.svd(np.vstack([Au - lam * np.eye(k), Cu]),
                                      compute_uv=False)[-1] <= _RANK_TOL * scale])


def _check_stabilisable(A: np.ndarray, B: np.ndarray, C: np.ndarray, dt: float) -> None:
    """(A1): (A, B2) stabilisable and (C2, A) detectable."""
    bad = _hidden_modes(A.T, B.T)
    if bad.size:
        raise NoStabilisingControllerError(
            f"assumption (A1) fails: (A, B2) is not stabilisable - the unstable or marginal "
            f"mode(s) at {_describe(bad, dt)} cannot be influenced by the control inputs u, so "
            "no controller can stabilise P. Usual cause: an unstable or integrating weight on "
            "an exogenous signal, or a plant mode not reached by u. Remedy: make every weight "
            "stable (move poles at s = 0 slightly into the left half-plane) or actuate the "
            "mode.")
    bad = _hidden_modes(A, C)
    if bad.size:
        raise NoStabilisingControllerError(
            f"assumption (A1) fails: (C2, A) is not detectable - the unstable or marginal "
            f"mode(s) at {_describe(bad, dt)} are not seen by the measurements y, so no "
            "controller can stabilise P. Usual cause: an integrator or unstable pole in a "
            "performance weight (e.g. W_S = 1/s), whose state the controller never measures. "
            "Remedy: make every weight stable (move such poles slightly into the left "
            "half-plane, 1/s -> 1/(s + 1e-4)), or measure the mode.")


def _invariant_zeros(A, B, C, D) -> np.ndarray:
    """Invariant zeros of (A, B, C, D), also non-square (SLICOT AB08ND)."""
    import scipy.linalg as sla
    from slycot import ab08nd

    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if n == 0:
        return np.zeros(0, dtype=complex)
    out = ab08nd(n, m, p, A, B, C, D)
    nu, Af, Bf = out[0], out[8], out[9]
    if nu == 0:
        return np.zeros(0, dtype=complex)
    z = sla.eigvals(Af[:nu, :nu], Bf[:nu, :nu])
    return z[np.isfinite(z)]


def _check_axis_zeros(A, B, C, D, dt: float, which: str) -> None:
    z = _invariant_zeros(A, B, C, D)
    on_axis = z[np.abs(z.real) <= _AXIS_TOL * np.maximum(1.0, np.abs(z))]
    if on_axis.size == 0:
        return
    where = _describe(on_axis, dt)
    if which == "A3":
        raise AssumptionError(
            "assumption (A3) fails: P12 (u -> z) has an invariant zero on the stability "
            f"boundary at {where}: [A - jwI, B2; C1, D12] loses column rank. Usual causes: a "
            "plant zero on the imaginary axis (e.g. a differentiator) or an undamped mode that "
            "z does not see. Remedy: move the zero/pole slightly into the stable region, or add "
            "a performance weight that sees that mode.")
    raise AssumptionError(
        "assumption (A4) fails: P21 (w -> y) has an invariant zero on the stability boundary "
        f"at {where}: [A - jwI, B1; C2, D21] loses row rank. Usual cause: an integrator or "
        "undamped mode of the plant that no exogenous input excites (e.g. mixed sensitivity "
        "with an integrating plant and only a reference input). Remedy: shift the pole "
        "slightly (1/s -> 1/(s + 1e-4)) or add an input-disturbance weight.")


# --- levels -----------------------------------------------------------------------------------

_SLICOT_ASSUMPTIONS = {
    1: "assumption (A3) fails at w = 0 ([A, B2; C1, D12] loses column rank): P12 has a zero "
       "at s = 0; move it slightly into the left half-plane",
    2: "assumption (A4) fails at w = 0 ([A, B1; C2, D21] loses row rank): P21 has a zero at "
       "s = 0 (often an unexcited plant integrator); shift it or add an input disturbance",
    3: "assumption (A2) fails: D12 is rank deficient (SLICOT tolerance); add a control weight",
    4: "assumption (A2) fails: D21 is rank deficient (SLICOT tolerance); add a sensor-noise "
       "weight",
}
_SLICOT_NUMERICAL = {5: "an SVD did not converge"}


class _LevelTest:
    """Tests levels of one plant (``test(gamma) -> _Level | None``) and counts the calls."""

    def __init__(self, parts: _Parts, checked: bool, slack: float):
        self.parts = parts
        self.checked = checked
        self.slack = slack
        self.count = 0

    def __call__(self, gamma: float) -> _Level | None:
        self.count += 1
        return _try_level(self.parts, gamma, self.slack)


def _try_level(parts: _Parts, gamma: float, slack: float) -> _Level | None:
    """SB10FD's central controller at gamma, checked: None unless the closed loop is stable
    and ||CL||_inf < gamma (1 + slack)."""
    from slycot import sb10fd
    from slycot.exceptions import SlycotArithmeticError

    A, B, C, D = parts.A, parts.B, parts.C, parts.D
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    try:
        Ak, Bk, Ck, Dk, rcond = sb10fd(n, m, p, parts.ncon, parts.nmeas, gamma, A, B, C, D)
    except SlycotArithmeticError as exc:
        if exc.info in _SLICOT_ASSUMPTIONS:
            raise AssumptionError(_SLICOT_ASSUMPTIONS[exc.info]) from exc
        if exc.info in _SLICOT_NUMERICAL:
            raise SynthesisError(f"SLICOT SB10FD failed: {_SLICOT_NUMERICAL[exc.info]}; "
                                 "rescale the plant's signals") from exc
        return None                          # 6-9: not admissible at this level
    CL = _lft_arrays((A, B, C, D), (Ak, Bk, Ck, Dk))
    if CL is None or not _below(*CL, gamma * (1.0 + slack)):   # _below: stable too
        return None
    return _Level(gamma, (Ak, Bk, Ck, Dk), tuple(float(r) for r in rcond))


def _suboptimal(test, gamma: float) -> _Level:
    level = test(gamma)
    if level is None:
        raise SynthesisError(
            f"no admissible stabilising controller achieves ||CL||_inf < gamma = {gamma:g}: "
            "gamma is below the optimum (or the problem is numerically ill-posed). Call "
            "hinfsyn(P, nmeas, ncon) without gamma to find the optimal level.")
    return level


def _optimal(test, gamma_tol: float, bracket) -> tuple[list[_Level], float]:
    """Geometric bracketing then geometric bisection. Returns the passed levels (best first)
    and the largest failed level (0.0 if the optimum is numerically zero)."""
    lo_hint, hi_hint = _check_bracket(bracket)
    passed: list[_Level] = []
    lo = _first_pass(test, hi_hint, passed)
    if lo is None:
        lo = _first_fail(test, lo_hint, passed)
    while lo > 0.0 and passed[-1].gamma > (1.0 + gamma_tol) * lo:
        mid = math.sqrt(lo * passed[-1].gamma)
        level = test(mid)
        if level is None:
            lo = mid
        else:
            passed.append(level)
    return passed[::-1], lo


def _check_bracket(bracket) -> tuple[float, float]:
    if bracket is None:
        return 0.1, 1.0
    try:
        lo, hi = (float(b) for b in bracket)
    except (TypeError, ValueError) as exc:
        raise InputError(f"gamma_bracket must be a pair (lo, hi) of numbers; got {bracket!r}") \
            from exc
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise InputError(f"gamma_bracket must satisfy 0 <= lo < hi < inf; got {bracket!r}")
    return (lo if lo > 0 else hi / _BRACKET_STEP), hi


def _first_pass(test, start: float, passed: list) -> float | None:
    """Walk up from start by factors of 10 until a level passes (appended to ``passed``);
    returns the last failed level, None if ``start`` itself passed."""
    failed, gamma = None, start
    for _ in range(_MAX_UP + 1):
        level = test(gamma)
        if level is not None:
            passed.append(level)
            return failed
        failed, gamma = gamma, gamma * _BRACKET_STEP
    why = ("although the standard assumptions hold: the plant is numerically ill-posed (badly "
           "scaled signals or nearly violated assumptions). Scale inputs and outputs to "
           "comparable magnitudes." if test.checked else
           "(the standard assumptions were not checked: run with check_assumptions=True to "
           "find out which one fails).")
    raise SynthesisError(f"no level up to gamma = {failed:.3g} gives an admissible "
                         f"stabilising controller {why}")


def _first_fail(test, start: float, passed: list) -> float:
    """Walk down from start by factors of 10 until a level fails; 0.0 below the zero floor."""
    floor = passed[0].gamma * _ZERO_FLOOR
    gamma = start
    while gamma > floor:
        level = test(gamma)
        if level is None:
            return gamma
        passed.append(level)
        gamma = level.gamma / _BRACKET_STEP
    return 0.0


# --- result -----------------------------------------------------------------------------------

def _controller(level: _Level, P: ct.StateSpace, dt: float) -> ct.StateSpace:
    """The controller in P's time base; static for a static plant (the state added by
    :func:`_with_a_state` is decoupled, the central controller's copy of it too)."""
    Ak, Bk, Ck, Dk = level.K
    if P.nstates == 0:
        return ct.ss(np.zeros((0, 0)), np.zeros((0, Bk.shape[1])), np.zeros((Ck.shape[0], 0)),
                     Dk, dt if dt else 0)
    K = ct.ss(Ak, Bk, Ck, Dk)
    return c2d(K, dt, "tustin") if dt else K


def _finish(P: ct.StateSpace, dt: float, candidates: list[_Level], lower: float,
            promised: float, test: _LevelTest) -> HinfsynResult:
    """Verify the best passed level independently: ||CL||_inf must not exceed its level or,
    if larger, the promised ``(1 + gamma_tol) gamma_lower`` (a near-optimal closed loop can
    be too ill-conditioned for the level test to resolve 1e-5). Otherwise fall back, with a
    warning, to the next passed level."""
    ncon = candidates[0].K[2].shape[0]
    nmeas = candidates[0].K[1].shape[1]
    failures = []
    for level in candidates:
        K = _name_controller(_controller(level, P, dt), P, nmeas, ncon)
        CL = lower_lft(P, K)
        margin = _stability_margin(np.asarray(CL.A), CL.dt)
        norm = hinfnorm(CL) if margin > 0 else None
        allowed = level.gamma * (1.0 + max(_VERIFY_SLACK, test.slack))
        if norm is not None and norm.gain <= max(allowed, promised):
            if failures:
                warnings.warn(f"the controller at gamma = {failures[0]:.6g} failed the "
                              "independent closed-loop check; returned the one at gamma = "
                              f"{level.gamma:.6g}", NumericalWarning, stacklevel=3)
            info = HinfsynInfo(level.gamma, _valid_lower(lower, norm.gain), norm.peak_frequency,
                               margin, level.rcond, test.count,
                               "sb10fd+tustin" if dt else "sb10fd")
            return HinfsynResult(K, CL, norm.gain, info)
        failures.append(level.gamma)
    raise SynthesisError(
        f"every controller SLICOT returned (levels {', '.join(f'{g:.4g}' for g in failures)}) "
        "failed the independent check (closed loop unstable or ||CL||_inf above its level): "
        "the problem is numerically ill-conditioned. Scale the plant's signals, or relax the "
        "design (larger weights on control and noise).")


def _valid_lower(lower: float, achieved: float) -> float:
    """A failed level above the achieved norm is no lower bound (SLICOT failed there for
    numerical reasons: a numerically zero optimum, or ill-conditioned Riccati equations near
    the optimum, e.g. with plant poles close to the imaginary axis): report none."""
    if lower < achieved:
        return lower
    warnings.warn(f"levels up to {lower:.3g} failed numerically although the controller achieves "
                  f"{achieved:.3g}: SLICOT's tests are unreliable near this optimum (numerically "
                  "zero, or plant poles close to the imaginary axis); the controller is verified, "
                  "but no lower bound on the optimum is reported (gamma_lower = 0)",
                  NumericalWarning, stacklevel=4)
    return 0.0


def _name_controller(K: ct.StateSpace, P: ct.StateSpace, nmeas: int,
                     ncon: int) -> ct.StateSpace:
    return ct.ss(K.A, K.B, K.C, K.D, K.dt, inputs=list(P.output_labels[-nmeas:]),
                 outputs=list(P.input_labels[-ncon:]), name="K")
