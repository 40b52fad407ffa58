"""Fixed-step explicit Runge-Kutta integration of hybrid plants: continuous states, memory
states, guards and reset maps, compiled with numba.

The harmonic-drive models of 000 ch. 2 are hybrid: the flex-spline hysteresis remembers the
load-reversal point ``(q*, tau*)`` (000 eq. (2.6)-(2.7)) and Coulomb friction with stiction
switches between sliding and sticking (000 eq. (2.3), 003 sec. 2). :meth:`Plant.advance` must
handle these switches inside the step, without chattering (SIM_CONTRACT). A plant supplies three
jitted functions with fixed signatures (first-class numba function types, so that this module is
compiled and cached once for all plants):

- ``rhs(x, u, p, dx, w)``: the right-hand side; ``x`` holds ``nc`` continuous states followed
  by memory states (their derivative is ignored);
- ``guard(x0, x, u, p, g, w)``: guard values, ``g[k] >= 0`` while no event ``k`` has happened
  since the start ``x0`` of the current step, ``g[k] < 0`` once it has;
- ``jump(x, k, u, p, w)``: the reset map of event ``k`` (update memory, stop a velocity).

Integration (``advance_batch``): each sub-step is one step of an explicit Runge-Kutta tableau
(by default the 12-stage, 8th-order method of Dormand & Prince, DOP853, whose coefficients are
taken from ``scipy.integrate._ivp.dop853_coefficients``; the classical RK4 and Ralston's
third-order method RK3 are available as cheaper, less accurate options for batches of many
parameter samples, RK3 with three right-hand sides per step instead of four). If a guard turns
negative over the step, the first event is located:

- events of ``kind = 0`` change the right-hand side only through their reset (a sliding
  wave generator reaching zero velocity: until the friction mode is reset, the old Coulomb
  torque continues smoothly), so the step across them is accurate, and so is its dense
  output: the event is the root of the guard along the dense output (DOP853's continuous
  extension of order 7 at the cost of four more right-hand sides; RK4's of order 3 and RK3's
  of order 2 from their stages, at no cost), by regula falsi to 1e-13 of the step, and the
  reset is applied to the state there; the rest of the step is integrated in the new mode.
  An event state in error by O(h^(q+1)) (q the order of the dense output) at a bounded
  number of events per second keeps the global order of the method;
- events of ``kind = 2`` are events of kind 0 whose reset changes memory states only (each
  event its own entries), and changes the right-hand side by O((t - t_e)^2) after the event
  time ``t_e``: the new mode's right-hand side and its time derivative agree with the old
  one's at the event (a hysteresis reversal: the guard is the torsion rate, the new branch
  leaves the reversal point with the old branch's torque, so the two differ by
  O(slope jump x (q - q*)) = O((t - t_e)^2)). A step integrated across such an event with
  the old mode is then off by O(h^3) in the rates; at a bounded number of events per second
  that keeps a global order 3. So methods of order at most ``CROSSING_MAX_ORDER`` (RK3) let
  the step stand and only reset the memory, taken at the event's root on the dense output as
  for kind 0 (half the cost of an event step: no re-integration of the rest of the step),
  when all events of the step are of kind 2; higher orders and steps with other events treat
  them as kind 0. The memory such a reset writes must be stationary at the event (the
  reversal point: the torsion rate is zero there, up to the guard's rate tolerance), so that
  an event time off by dt moves it by O(dt^2) only; these roots are bracketed to
  ``CROSSING_ROOT_TOLERANCE`` of the step;
- events of ``kind = 1`` change the right-hand side by themselves, by a jump (Coulomb
  friction switching) or a kink (a current or voltage limit becoming active, breakaway from
  stiction); they are bracketed by re-integrating from the start of the step to trial times
  (always from the same, clean start, so no step ever integrates across a switch it has
  detected): each trial time is the root of the guard along the cubic Hermite interpolant of
  the current bracket, with a bisection whenever a trial did not halve the bracket, and the
  reset is applied at the end of a bracket shorter than the event-time tolerance ``ttol``,
  so that a switch is never integrated across by more than ``ttol``.

The reset is applied at a state just past the guard (for kind 2 in a step that stands, the
memory it writes there goes into the state at the step's end), so the guards of the new mode
start non-negative. Between events the tableau's order holds; the tests measure it.

References: E. Hairer, S. P. Norsett, G. Wanner, *Solving Ordinary Differential Equations I*,
2nd ed., Springer 1993, sec. II.5 (DOP853) and II.6 (event location); A. Ralston, "Runge-Kutta
methods with minimum error bounds", Math. Comp. 16 (1962) 431-437 (RK3); D. Karnopp, "Computer
simulation of stick-slip friction in mechanical dynamic systems", J. Dyn. Syst. Meas. Control
107 (1985) 100-103 (the stick band).
"""

from __future__ import annotations

import copy
import math
import warnings
from typing import NamedTuple

import numba as nb
import numpy as np
from numba import types
from scipy.integrate._ivp import dop853_coefficients as _dop853

from ..errors import InputError, NumericalWarning
from ..sim.plant import Plant
from ._jit import kernel

__all__ = ["HybridPlant", "HybridKernels", "make_kernels", "RHS_SIG", "GUARD_SIG", "JUMP_SIG",
           "tableau", "advance_batch", "derivatives_batch", "TABLEAUX"]

_vec = types.float64[::1]
_mat = types.float64[:, ::1]
#: signatures the plants compile their functions with (``@numba.njit(RHS_SIG, cache=True)``)
RHS_SIG = types.void(_vec, _vec, _vec, _vec, _mat)
GUARD_SIG = types.void(_vec, _vec, _vec, _vec, _vec, _mat)
JUMP_SIG = types.void(_vec, types.int64, _vec, _vec, _mat)
RHS_TYPE = types.FunctionType(RHS_SIG)
GUARD_TYPE = types.FunctionType(GUARD_SIG)
JUMP_TYPE = types.FunctionType(JUMP_SIG)

_N = _dop853.N_STAGES
_B853 = _dop853.A[_N, :_N]
# DOP853's weights, f(x) and f(x1) as rows over its extended stages (the Hermite rows of Q)
_BX, _E0, _ES = np.r_[_B853, np.zeros(_dop853.N_STAGES_EXTENDED - _N)], *np.eye(
    _dop853.N_STAGES_EXTENDED)[[0, _N]]
TABLEAUX = {
    # name: (A, b, c, order, A_dense, Q): the dense output (see _dense_rows) with the extra
    # stages A_dense (DOP853: f(x1) first) and the rows Q (the cubic Hermite rows in terms of
    # the stages, then DOP853's D; RK4: its continuous extension of order 3)
    "dop853": (np.ascontiguousarray(_dop853.A[:_N, :_N]), np.ascontiguousarray(_B853),
               np.ascontiguousarray(_dop853.C[:_N]), 8,
               np.ascontiguousarray(_dop853.A[_N:]),
               np.ascontiguousarray(np.vstack([_BX, _E0 - _BX, 2.0 * _BX - _ES - _E0,
                                               _dop853.D]))),
    "rk4": (np.array([[0.0, 0.0, 0.0, 0.0], [0.5, 0.0, 0.0, 0.0], [0.0, 0.5, 0.0, 0.0],
                      [0.0, 0.0, 1.0, 0.0]]),
            np.array([1.0, 2.0, 2.0, 1.0]) / 6.0, np.array([0.0, 0.5, 0.5, 1.0]), 4,
            np.zeros((0, 4)),
            np.array([[1.0, 2.0, 2.0, 1.0], [5.0, -2.0, -2.0, -1.0],
                      [-4.0, 4.0, 4.0, -4.0]]) / 6.0),
    # Ralston's third-order method; its dense output is the quadratic through x0 and x1 with
    # the slope f(x0) (order 2)
    "rk3": (np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.75, 0.0]]),
            np.array([2.0, 3.0, 4.0]) / 9.0, np.array([0.0, 0.5, 0.75]), 3,
            np.zeros((0, 3)), np.array([[2.0, 3.0, 4.0], [7.0, -3.0, -4.0]]) / 9.0),
}

# at most this many event iterations in one sub-step before the step is accepted as it is
MAX_EVENT_ITERATIONS = 1000
#: events located on a dense output: bracket of the root, as a fraction of the step. A looser
#: bracket, e.g. the event-time tolerance, saves a sixth of the guard evaluations of the bench
#: batch but puts an error |delta f| * bracket into the state where a reset changes the
#: right-hand side, which stops the convergence in the step
ROOT_TOLERANCE = 1e-13
#: the same for events of kind 2 in a step that stands: their reset does not change the
#: right-hand side at first order, and the torsion rate is zero at a reversal, so an event
#: time off by dt puts only |q''| dt^2 / 2 into the reversal point: formally O(h^2) for a
#: bracket in fractions of the step h, but with the constant 1e-12; for a 1 ms step at
#: torsion accelerations of order 100 rad/s^2, below 1e-16 rad
CROSSING_ROOT_TOLERANCE = 1e-6
#: methods of at most this order let steps across events of kind 2 stand (module docstring)
CROSSING_MAX_ORDER = 3


def tableau(name: str):
    """``(A, b, c, order, A_dense, Q)`` of a Runge-Kutta method by name (``"dop853"``,
    ``"rk4"`` or ``"rk3"``); the last two define its dense output (:func:`_dense_rows`)."""
    if name not in TABLEAUX:
        raise InputError(f"unknown integration method {name!r}; choose one of "
                         f"{sorted(TABLEAUX)}")
    return TABLEAUX[name]


@kernel(inline=True)
def _rk_step(rhs, x, u, p, h, nc, A, b, K, xs, out, w, k0_ready):
    """One explicit RK step of length ``h`` from ``x`` into ``out``; ``K[0]`` must hold
    ``f(x)`` when ``k0_ready``. Memory states (index >= nc) are copied."""
    nx = x.size
    s = b.size
    if not k0_ready:
        rhs(x, u, p, K[0], w)
    for m in range(nc, nx):
        xs[m] = x[m]
    for i in range(1, s):
        for m in range(nc):
            xs[m] = x[m]
        for j in range(i):
            a = A[i, j]
            if a != 0.0:
                ha = h * a
                for m in range(nc):
                    xs[m] += ha * K[j, m]
        rhs(xs, u, p, K[i], w)
    for m in range(nx):
        out[m] = x[m]
    for i in range(s):
        hb = h * b[i]
        if hb != 0.0:
            for m in range(nc):
                out[m] += hb * K[i, m]


@kernel(inline=True)
def _hermite_rows(x0, f0, x1, f1, h, nc, F):
    """Rows ``F`` (:func:`_dense_state`) of the cubic Hermite interpolant of the interval
    ``[x0, x1]`` of length ``h`` with end slopes ``f0``, ``f1``."""
    for m in range(nc):
        dx = x1[m] - x0[m]
        F[0, m] = dx
        F[1, m] = h * f0[m] - dx
        F[2, m] = 2.0 * dx - h * (f1[m] + f0[m])


@kernel(inline=True)
def _dense_rows(rhs, x, u, p, h, nc, A_dense, Q, K, F, xs, w):
    """Rows ``F = h Q K`` (:func:`_dense_state`) of the dense output of the step from ``x`` of
    length ``h`` whose stages ``K[:s]`` :func:`_rk_step` left, after the extra stages
    ``K[s + e] = f(x + h sum_j A_dense[e, j] K[j])`` (``len(A_dense)`` right-hand sides).
    DOP853: ``f(x1)``, three more stages and the continuous extension of order 7 (Hairer,
    Norsett & Wanner sec. II.6; the coefficients of ``scipy.integrate._ivp.dop853_coefficients``,
    whose first three rows are those of the cubic Hermite interpolant). RK4: no extra stage;
    its continuous extension of order 3, ``b_1 = t - 3t^2/2 + 2t^3/3``,
    ``b_2 = b_3 = t^2 - 2t^3/3``, ``b_4 = -t^2/2 + 2t^3/3`` in these rows; its O(h^4) error at
    the few events per second keeps the method's global order 4. RK3: the quadratic through
    ``x`` and ``x1`` with the slope ``f(x)``, ``b_i(t) = t^2 b_i + t (1 - t) [i = 1]``, of
    order 2 (any stages: its conditions are ``sum b_i = 1``, ``sum b_i c_i = 1/2`` and
    ``c_1 = 0``); its O(h^3) error keeps the global order 3. Returns the number of rows."""
    s = K.shape[0] - A_dense.shape[0]
    for m in range(nc, x.size):
        xs[m] = x[m]
    for e in range(A_dense.shape[0]):
        for m in range(nc):
            acc = 0.0
            for j in range(s + e):
                acc += A_dense[e, j] * K[j, m]
            xs[m] = x[m] + h * acc
        rhs(xs, u, p, K[s + e], w)
    for i in range(Q.shape[0]):
        for m in range(nc):
            acc = 0.0
            for j in range(K.shape[0]):
                acc += Q[i, j] * K[j, m]
            F[i, m] = h * acc
    return Q.shape[0]


@kernel(inline=True)
def _dense_state(x0, F, n_rows, theta, nc, out):
    """The dense output ``x0 + theta F_0 + theta (1 - theta) (F_1 + theta (F_2 + (1 - theta)
    (F_3 + ...)))`` of its first ``n_rows`` rows at ``theta`` in [0, 1] (memory from ``x0``)."""
    for m in range(x0.size):
        out[m] = x0[m]
    for m in range(nc):
        y = 0.0
        for i in range(n_rows - 1, -1, -1):
            y += F[i, m]
            y *= theta if i % 2 == 0 else 1.0 - theta
        out[m] = x0[m] + y


@kernel(inline=True)
def _guard_fraction(guard, xstart, x0, F, n_rows, nc, u, p, k, glo, ghi, tol, gs, xs, w):
    """Fraction ``theta`` in (0, 1] of an interval from ``x0`` at which guard ``k``, ``glo``
    at its start and ``ghi < 0`` at its end, crosses zero along the dense output ``F``
    (``n_rows`` rows, :func:`_dense_state`), by regula falsi with the Illinois modification
    until the bracket is shorter than ``tol``; ``xstart`` is the start of the step (the
    guards' reference). The guard is negative at the returned fraction."""
    lo, hi = 0.0, 1.0
    side = 0
    for _ in range(40):
        if glo - ghi <= 0.0 or hi - lo < tol:
            break
        th = hi - ghi * (hi - lo) / (ghi - glo)
        if not (lo < th < hi):
            th = 0.5 * (lo + hi)
        # at least 0.4 tol from either end: once the secant has converged to the root,
        # the next trial lands on its other side and closes the bracket
        th = min(max(th, lo + 0.4 * tol), hi - 0.4 * tol)
        _dense_state(x0, F, n_rows, th, nc, xs)
        guard(xstart, xs, u, p, gs, w)
        if gs[k] < 0.0:
            hi, ghi = th, gs[k]
            if side == -1:
                glo *= 0.5
            side = -1
        else:
            lo, glo = th, gs[k]
            if side == 1:
                ghi *= 0.5
            side = 1
    return hi


@kernel()
def _event_fraction(guard, xstart, x0, F, n_rows, nc, u, p, g0, g1, gs, xs, w):
    """Earliest fraction in (0, 1] of an interval from ``x0`` at which a violated guard
    crosses zero (:func:`_guard_fraction` to ``ROOT_TOLERANCE``); ``g0``, ``g1`` are the
    guards at the ends."""
    best = 1.0
    for k in range(g1.size):
        if g1[k] < 0.0:
            best = min(best, _guard_fraction(guard, xstart, x0, F, n_rows, nc, u, p, k, g0[k],
                                             g1[k], ROOT_TOLERANCE, gs, xs, w))
    return best


@kernel(inline=True)
def _first_violated(g, kind, want_kind):
    # index of the most negative guard (of the given kind, or any kind when want_kind < 0)
    k_best = -1
    v_best = 0.0
    for k in range(g.size):
        if g[k] < 0.0 and (want_kind < 0 or kind[k] == want_kind) and g[k] < v_best:
            k_best = k
            v_best = g[k]
    return k_best


@kernel(inline=True)
def _copy(src, dst):
    for m in range(src.size):
        dst[m] = src[m]


@kernel()
def _locate(rhs, guard, x, u, p, H, nc, kind, ttol, A, b, A_dense, Q, K, F, xb, g1, xl, fl, fh,
            xe, xs, gl, ge, gs, w):
    """Locate the first event of the step ``x -> xb`` (length ``H``, guards ``g1``).

    Continuous events only (kinds 0 and 2: the old right-hand side continues smoothly past
    them, so the step is accurate across them): the event is the root of its guard along the
    step's dense output (:func:`_dense_rows`), whose state there is accurate to the method's
    order; no re-integration. A discontinuous event (kind 1): bracketing by re-integration
    from ``x`` to trial times from the Hermite interpolant of the bracket, with bisection
    whenever a trial did not halve the bracket (as its far end integrated across the switch),
    until the bracket is shorter than ``ttol`` or a trial ends past a continuous event only.
    On return ``xb`` holds the state at the end of the bracket (just past the event) and ``g1``
    its guards; returns ``(t_event, guard index)``. ``gl`` holds the guards at ``x`` on
    entry."""
    if _first_violated(g1, kind, 1) < 0:
        n_rows = _dense_rows(rhs, x, u, p, H, nc, A_dense, Q, K, F, xs, w)
        theta = _event_fraction(guard, x, x, F, n_rows, nc, u, p, gl, g1, gs, xs, w)
        if theta < 1.0:
            _dense_state(x, F, n_rows, theta, nc, xb)
            guard(x, xb, u, p, g1, w)
        return theta * H, _first_violated(g1, kind, -1)
    lo, hi = 0.0, H
    _copy(x, xl)
    _copy(K[0], fl)
    rhs(xb, u, p, fh, w)
    k = _first_violated(g1, kind, -1)
    previous = 4.0 * H
    for _ in range(64):
        width = hi - lo
        if width <= ttol:
            break
        discontinuous = _first_violated(g1, kind, 1) >= 0
        if discontinuous and width > 0.5 * previous:
            tau = 0.5 * (lo + hi)
        else:
            # both ends are accurate for a continuous event: the interpolant's root is close;
            # aim a hair past it so that the trial lands beyond the event
            _hermite_rows(xl, fl, xb, fh, width, nc, F)
            theta = _event_fraction(guard, x, xl, F, 3, nc, u, p, gl, g1, gs, xs, w)
            tau = lo + width * (theta + (0.0 if discontinuous else 1e-9))
        tau = min(max(tau, lo + 0.25 * ttol), hi - 0.25 * ttol)
        previous = width
        _rk_step(rhs, x, u, p, tau, nc, A, b, K, xs, xe, w, True)
        guard(x, xe, u, p, ge, w)
        if _first_violated(ge, kind, -1) >= 0:
            hi = tau
            _copy(xe, xb)
            _copy(ge, g1)
            k = _first_violated(ge, kind, -1)
            if _first_violated(ge, kind, 1) < 0:
                break
            rhs(xb, u, p, fh, w)
        else:
            lo = tau
            _copy(xe, xl)
            _copy(ge, gl)
            rhs(xl, u, p, fl, w)
    return hi, k


@kernel(inline=True)
def _only_kind(g, kind, want_kind):
    # True when every violated guard is of the given kind
    for k in range(g.size):
        if g[k] < 0.0 and kind[k] != want_kind:
            return False
    return True


@kernel()
def _reset_across(rhs, guard, jump, x, u, p, H, nc, A_dense, Q, K, F, xb, g1, gl, gs, xs, xe,
                  w):
    """Events of kind 2 only in the step ``x -> xb`` (length ``H``, guards ``g1``): the step
    stands, and each event's reset is applied to its memory, taken at the event's own root
    along the dense output. A reset of kind 2 changes memory states only (the continuous
    state is ``xb``'s), and only those of its own event, so several events of one step are
    reset independently of each other. ``gl`` holds the guards at ``x``."""
    n_rows = _dense_rows(rhs, x, u, p, H, nc, A_dense, Q, K, F, xs, w)
    for k in range(g1.size):
        if g1[k] >= 0.0:
            continue
        theta = _guard_fraction(guard, x, x, F, n_rows, nc, u, p, k, gl[k], g1[k],
                                CROSSING_ROOT_TOLERANCE, gs, xs, w)
        _dense_state(x, F, n_rows, theta, nc, xe)
        jump(xe, k, u, p, w)
        for m in range(nc, x.size):
            if xe[m] != x[m]:
                xb[m] = xe[m]


@kernel()
def _substep(rhs, guard, jump, x, u, p, hs, nc, kind, ttol, A, b, A_dense, Q, cross, K, F, bufs,
             g, w):
    """Advance ``x`` in place by ``hs`` with event handling; returns False when the event
    budget ran out (the sub-step is then completed without further events). With ``cross``,
    a step whose events are all of kind 2 stands (:func:`_reset_across`); else they are
    located like events of kind 0. ``K`` (stages of the step and of its dense output, nx),
    ``F`` (rows of the dense output, nx), ``bufs`` (6, nx) and ``g`` (4, ng) are scratch."""
    xb, xl, fl, fh, xe, xs = bufs[0], bufs[1], bufs[2], bufs[3], bufs[4], bufs[5]
    g1, gl, ge, gs = g[0], g[1], g[2], g[3]
    # memory inconsistent with the motion at the start (e.g. a given initial state): reset now
    guard(x, x, u, p, gl, w)
    reset = False
    for k in range(gl.size):
        if gl[k] < 0.0:
            jump(x, k, u, p, w)
            reset = True
    if reset:
        guard(x, x, u, p, gl, w)
    rem = hs
    for _ in range(MAX_EVENT_ITERATIONS):
        if rem <= 0.0:
            return True
        _rk_step(rhs, x, u, p, rem, nc, A, b, K, xs, xb, w, False)
        guard(x, xb, u, p, g1, w)
        if _first_violated(g1, kind, -1) < 0:
            _copy(xb, x)
            return True
        if cross and _only_kind(g1, kind, 2):
            _reset_across(rhs, guard, jump, x, u, p, rem, nc, A_dense, Q, K, F, xb, g1, gl, gs,
                          xs, xe, w)
            _copy(xb, x)
            return True
        tau, k = _locate(rhs, guard, x, u, p, rem, nc, kind, ttol, A, b, A_dense, Q, K, F, xb,
                         g1, xl, fl, fh, xe, xs, gl, ge, gs, w)
        _copy(xb, x)
        jump(x, k, u, p, w)
        rem -= tau
        if rem > 0.0:
            guard(x, x, u, p, gl, w)
    if rem > 0.0:
        _rk_step(rhs, x, u, p, rem, nc, A, b, K, xs, xb, w, False)
        _copy(xb, x)
    return False


@nb.njit(types.int64(RHS_TYPE, GUARD_TYPE, JUMP_TYPE, _mat, _mat, _mat, types.float64,
                     types.int64, types.int64, types.int64[::1], types.float64, _mat, _vec, _mat,
                     _mat, types.boolean, _mat), cache=True)
def advance_batch(rhs, guard, jump, X, U, P, h, n_sub, nc, kind, ttol, A, b, A_dense, Q, cross,
                  W):
    """Advance every row of ``X`` (B, nx) in place by ``h`` in ``n_sub`` equal sub-steps with
    the inputs ``U`` (B or 1, nu) held and parameters ``P`` (B or 1, np); ``A``, ``b``,
    ``A_dense``, ``Q`` as in :func:`tableau`; ``cross``: steps across events of kind 2 stand
    (:func:`_substep`). Returns the number of sub-steps whose event budget ran out."""
    B, nx = X.shape
    ng = kind.size
    K = np.empty((b.size + A_dense.shape[0], nx))
    F = np.empty((max(3, Q.shape[0]), nx))
    bufs = np.empty((6, nx))
    g = np.empty((4, ng))
    x = np.empty(nx)
    hs = h / n_sub
    failures = 0
    for i in range(B):
        u = U[i] if U.shape[0] > 1 else U[0]
        p = P[i] if P.shape[0] > 1 else P[0]
        for m in range(nx):
            x[m] = X[i, m]
        for _ in range(n_sub):
            if not _substep(rhs, guard, jump, x, u, p, hs, nc, kind, ttol, A, b, A_dense, Q,
                            cross, K, F, bufs, g, W):
                failures += 1
        for m in range(nx):
            X[i, m] = x[m]
    return failures


@nb.njit(types.void(RHS_TYPE, _mat, _mat, _mat, _mat, _mat), cache=True)
def derivatives_batch(rhs, X, U, P, W, DX):
    """``DX[i] = f(X[i], U[i], P[i])`` for every row (inputs and parameters broadcast)."""
    for i in range(X.shape[0]):
        u = U[i] if U.shape[0] > 1 else U[0]
        p = P[i] if P.shape[0] > 1 else P[0]
        rhs(X[i], u, p, DX[i], W)


class HybridKernels(NamedTuple):
    """The compiled entry points of one hybrid plant type (:func:`make_kernels`)."""

    advance: object
    derivatives: object


def make_kernels(rhs, guard, jump) -> HybridKernels:
    """Entry points that call :func:`advance_batch` and :func:`derivatives_batch` with the
    plant's functions bound at compile time. Passing numba functions from Python costs tens of
    microseconds per call; bound inside a small jitted wrapper they cost nothing. The
    wrappers hold function pointers, which numba cannot cache, so they are compiled once per
    process (a fraction of a second: the integrator itself is cached)."""

    @nb.njit
    def advance(X, U, P, h, n_sub, nc, kind, ttol, A, b, A_dense, Q, cross, W):
        return advance_batch(rhs, guard, jump, X, U, P, h, n_sub, nc, kind, ttol, A, b, A_dense,
                             Q, cross, W)

    @nb.njit
    def derivatives(X, U, P, W, DX):
        derivatives_batch(rhs, X, U, P, W, DX)

    return HybridKernels(advance, derivatives)


class HybridPlant(Plant):
    """Base class of the plants integrated by :func:`advance_batch`.

    Subclasses pass their jitted ``rhs``, ``guard`` and ``jump`` and their parameter vector;
    this class provides batched :meth:`derivatives` and :meth:`advance` and parameter
    batches (:meth:`stack`).

    Parameters
    ----------
    kernels : HybridKernels
        The compiled hybrid system (:func:`make_kernels` of its ``rhs``, ``guard``, ``jump``).
    params : array_like (np,) or (B, np)
        Parameter vector (one row per parameter sample).
    n_continuous : int
        Number of continuous states (the first entries of the state).
    guard_kinds : sequence of int
        0 (continuous event), 2 (continuous event whose reset changes the right-hand side at
        second order in time only, and writes only memory states of its own) or 1
        (discontinuous event) per guard (module docstring).
    work_shape : tuple of int
        Shape of the scratch array passed to the jitted functions.
    max_step : float
        Largest integration step [s]; :meth:`advance` splits longer steps.
    event_tolerance : float
        Event-time tolerance [s]: brackets of events of kind 1 are narrowed to it, and no
        trial step of their location is shorter than a quarter of it (events of kinds 0 and 2
        are located on the dense output, to 1e-13 of the step, or to 1e-6 for kind 2 in a
        step that stands).
    method : str
        Runge-Kutta tableau, ``"dop853"`` (order 8, default), ``"rk4"`` or ``"rk3"``
        (Ralston's, three right-hand sides per step).
    """

    def __init__(self, kernels, params, *, n_continuous, guard_kinds, work_shape,
                 max_step, event_tolerance, method):
        for name, value in (("max_step", max_step), ("event_tolerance", event_tolerance)):
            if not (np.isfinite(value) and value > 0.0):
                raise InputError(f"{name} must be a finite number of seconds > 0; got "
                                 f"{value!r}")
        self._tableau = tableau(method)
        self.method = method
        self._kernels = kernels
        self._params = np.ascontiguousarray(np.atleast_2d(np.asarray(params, dtype=float)))
        self.n_continuous = int(n_continuous)
        self._kinds = np.asarray(guard_kinds, dtype=np.int64)
        if not np.isin(self._kinds, (0, 1, 2)).all():
            raise InputError(f"guard kinds must be 0, 1 or 2 (hybrid_rk module docstring); got "
                             f"{list(guard_kinds)}")
        self._work = np.zeros(work_shape)
        self.max_step = float(max_step)
        self.event_tolerance = float(event_tolerance)

    @property
    def n_samples(self) -> int:
        """Number of parameter samples (1 for a single plant)."""
        return self._params.shape[0]

    @property
    def order(self) -> int:
        """Order of the integration method between events."""
        return self._tableau[3]

    @classmethod
    def stack(cls, plants):
        """One plant whose parameters are those of ``plants`` (same structure), advanced
        together: states then have a leading batch axis of ``len(plants)``.

        Examples
        --------
        >>> from flexrobust.models import HarmonicDriveJoint
        >>> batch = HarmonicDriveJoint.stack([HarmonicDriveJoint(B_f=b) for b in (1.0, 2.0)])
        >>> batch.n_samples, batch.advance(np.tile(batch.initial_state(), (2, 1)),
        ...                                np.ones((2, 1)), 1e-3).shape
        (2, (2, 7))
        """
        plants = list(plants)
        if not plants:
            raise InputError("stack needs at least one plant")
        first = plants[0]
        for other in plants[1:]:
            if (type(other) is not type(first) or other.state_names != first.state_names
                    or other._params.shape[1] != first._params.shape[1]):
                raise InputError("stack needs plants of the same type and structure (same "
                                 "states, joints and modes); "
                                 f"{type(other).__name__} {other.state_names} differs from "
                                 f"{type(first).__name__} {first.state_names}")
            if other.n_samples != 1:
                raise InputError("stack single plants, not batches")
        batch = copy.copy(first)
        batch._params = np.ascontiguousarray(np.vstack([p._params for p in plants]))
        batch._work = first._work.copy()
        batch.max_step = min(p.max_step for p in plants)
        batch._members = tuple(plants)
        return batch

    def _rows(self, x, u):
        """``(X (B, nx), U (B or 1, nu), batch shape)``: fresh C-contiguous copies."""
        x = np.asarray(x, dtype=float)
        batch = x.shape[:-1]
        if x.ndim == 0 or x.shape[-1] != self.nx:
            raise InputError(f"x must have shape (..., {self.nx}) ({', '.join(self.state_names)})"
                             f"; got {x.shape}")
        X = x.reshape(-1, self.nx).copy()
        if self.n_samples > 1 and X.shape[0] != self.n_samples:
            raise InputError(f"this plant holds {self.n_samples} parameter samples; the state "
                             f"must have a leading batch axis of that length, got {x.shape}")
        u = np.asarray(u, dtype=float)
        if u.size == self.nu and u.ndim <= 1:
            return X, u.reshape(1, self.nu).copy(), batch
        if u.shape[-1:] != (self.nu,):
            raise InputError(f"u must have shape (..., {self.nu}); got {u.shape}")
        if u.shape[:-1] != batch:
            u = np.broadcast_to(u, batch + (self.nu,))
        return X, u.reshape(-1, self.nu).copy(), batch

    def derivatives(self, x, u) -> np.ndarray:
        X, U, batch = self._rows(x, u)
        DX = np.empty_like(X)
        self._kernels.derivatives(X, U, self._params, self._work, DX)
        return DX.reshape(batch + (self.nx,))

    def advance(self, x, u, h) -> np.ndarray:
        """One sample of length ``h`` with ``u`` held: ``ceil(h / max_step)`` equal steps of
        the tableau, events located inside (module docstring). Returns a new array."""
        X, U, batch = self._rows(x, u)
        n_sub = max(1, math.ceil(h / self.max_step - 1e-9))
        tab = self._tableau
        failures = self._kernels.advance(X, U, self._params, float(h), n_sub,
                                         self.n_continuous, self._kinds, self.event_tolerance,
                                         tab[0], tab[1], tab[4], tab[5],
                                         self.order <= CROSSING_MAX_ORDER, self._work)
        if failures:
            warnings.warn(f"{failures} integration step(s) of {type(self).__name__} needed more "
                          f"than {MAX_EVENT_ITERATIONS} event iterations and were completed "
                          "without further event handling; reduce max_step",
                          NumericalWarning, stacklevel=2)
        return X.reshape(batch + (self.nx,))

    def _operating_point(self, x_op, u_op):
        if self.n_samples != 1:
            raise InputError("linearize a single plant, not a batch of parameter samples")
        x0 = self.initial_state() if x_op is None else np.asarray(x_op, dtype=float)
        u0 = np.zeros(self.nu) if u_op is None else np.asarray(u_op, dtype=float)
        if x0.shape != (self.nx,) or u0.shape != (self.nu,):
            raise InputError(f"operating point must have x of shape ({self.nx},) and u of "
                             f"shape ({self.nu},); got {x0.shape} and {u0.shape}")
        if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(u0))):
            raise InputError("the operating point contains NaN or inf")
        return x0, u0
