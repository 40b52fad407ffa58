"""Stable, minimum-phase fits of a magnitude function of frequency (log-Chebyshev, convex).

One routine serves two uses:

* uncertainty weights (``bound="upper"``): a low-order stable, minimum-phase ``W`` with
  ``|W(jw)| >= m(w)`` at every used frequency and between the grid points (000 eq. (2.17),
  001 eq. (7)), as tight as the order allows;
* D-scalings of D-K iteration (``bound="approx"``): a log-magnitude approximation of a positive
  function ``d(w)`` by a stable, minimum-phase ``D`` with a stable inverse.

Method (our implementation of the classical log-Chebyshev magnitude fit, cf. Boyd &
Vandenberghe, *Convex Optimization*, sec. 6.5.5; Wu, Boyd & Vandenberghe, "FIR filter design via
spectral factorization and convex optimization", 1996; the trace parameterisation of
non-negative trigonometric polynomials, Dumitrescu, *Positive Trigonometric Polynomials and
Signal Processing Applications*, 2007, ch. 2):

1. Frequencies are mapped to the unit circle by the bilinear map ``theta = 2 atan(w / w0)``
   (``w0`` the geometric centre of the data); discrete data are first warped to the continuous
   frequencies of the Tustin map, and the continuous fit is mapped back exactly at the end. The magnitude squared of an order-``n`` rational function is a ratio
   ``B(theta) / A(theta)`` of two non-negative cosine polynomials of degree ``n``; in this basis
   the problem is well conditioned even when the data span many decades.
2. For a fixed ratio bound ``t`` the constraints ``m^2 A <= B <= t m^2 A`` (upper) or
   ``m^2 A / t <= B <= t m^2 A`` (approx) at the data points are linear in the coefficients;
   ``A, B >= eps`` on the *whole* circle is exact as ``p_0 - eps = tr X``,
   ``p_k = 2 sum_i X_(i, i+k)`` with ``X`` positive semidefinite (Fejer-Riesz), so each ``t`` is
   a small semidefinite feasibility problem (cvxpy + Clarabel, compiled once with ``t`` as a
   parameter). A dense grid would let A or B dip between grid points; the interior-point
   solution of the exact problem also keeps degenerate (over-parameterised) fits free of
   near-cancelling pole/zero pairs on the frequency axis. The smallest feasible ``t`` is found
   by bisection (the problem is quasi-convex). Weights ``w_i`` turn the bound into
   ``t ** (1 / w_i)`` (weighted log-Chebyshev). For ``bound="upper"`` a last problem at the
   optimal largest gap ``t`` lowers the mean gap above the data by alternating convex steps on
   ``sum_i B_i / (m_i^2 A_i)`` (numerator with A fixed: linear; denominator with B fixed:
   convex), kept only while they verify and improve. Inside the data span a box (the data
   range widened by 20 dB and by ``t``) prevents spurious peaks in masked bands.
3. Spectral factorisation: the roots of ``A`` and ``B`` as polynomials in ``cos(theta)`` give
   the factor roots inside the unit disk, mapped back to the left half plane. The system is
   assembled from first/second-order sections into a python-control ``StateSpace``.
4. ``bound="upper"``: the bound is checked on the data and between grid points (log-log
   interpolation, several points per interval); the gain is raised by the largest shortfall.

Every solver answer is verified in relative (dB) terms before it is accepted.

Limitation: the interior-point solver works to absolute tolerances, so data spanning more than
about 120 dB (e.g. a deep, lightly damped notch at one edge of the band and a pole pair at the
other) can end with a poor fit; the returned ``error`` says so. Split the band or scale the
data into a smaller dynamic range in such cases. python-control
has no magnitude fit; slycot's ``sb10yd`` fits *complex* data (it needs a phase) and offers no
upper-bound constraint, hence this module.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass

import control as ct
import numpy as np

from ..errors import ConvergenceError, DataError, DimensionError, InputError, NumericalWarning
from .freqresp import as_omega, freqresp

__all__ = ["MagnitudeFit", "fit_magnitude", "fit_magnitude_auto"]

_log = logging.getLogger(__name__)

_EPS = 1e-9                   # A >= eps (its mean is 1), B >= eps * min(m^2) on the whole circle
_VERIFY_TOL_DB = 0.01         # a solver answer counts as feasible only if it verifies to this
_BOX_POINTS = 128             # grid of the in-span box constraint
_BOX_MARGIN_DB = 20.0         # the box is the data range widened by this
_MAX_STEP_PER_ORDER = 0.25    # max theta step between constraint points: pi * this / (n + 1)
_BISECTION_TOL_DB = 0.01      # stop the bisection on t when the bracket is below this
_BETWEEN_POINTS = 41          # interpolated check points per grid interval (upper bound)


@dataclass(frozen=True)
class MagnitudeFit:
    """Result of :func:`fit_magnitude`.

    Attributes
    ----------
    system : control.StateSpace
        Stable, minimum-phase fit (continuous, or discrete with the requested ``dt``).
    error : float
        ``bound="upper"``: largest excess ``20 log10(|W| / m)`` over the used points (dB, >= 0);
        ``bound="approx"``: largest ``|20 log10(|W| / m)|`` over the used points (dB).
    deviation_db : ndarray
        ``20 log10(|W(jw)| / m(w))`` on every frequency of ``omega`` (used or not).
    mean_gap_db : float
        Mean of ``deviation_db`` over the used points (for ``"upper"``: the mean tightness).
    omega, magnitude : ndarray
        The data that were fitted.
    used : ndarray of bool
        Frequencies that entered the fit (``mask`` and positive weight-or-bound).
    order : int
        Order of ``system``.
    bound : str
        ``"upper"`` or ``"approx"``.
    gain_correction_db : float
        Gain added after the dense between-points check (``"upper"`` only; usually ~0).
    """

    system: ct.StateSpace
    error: float
    deviation_db: np.ndarray
    mean_gap_db: float
    omega: np.ndarray
    magnitude: np.ndarray
    used: np.ndarray
    order: int
    bound: str
    gain_correction_db: float


def _validate(omega, magnitude, order, bound, weights, mask, dt):
    w = as_omega(omega)
    m = np.asarray(magnitude, dtype=float).reshape(-1)
    if m.shape != w.shape:
        raise DataError(f"magnitude must have one value per frequency: {m.size} values for "
                        f"{w.size} frequencies")
    if not np.all(np.isfinite(m)):
        raise DataError("magnitude contains NaN or inf; remove those frequencies or mask them")
    if int(order) != order or order < 0:
        raise InputError(f"order must be a non-negative integer; got {order!r}")
    if bound not in ("upper", "approx"):
        raise InputError(f"bound must be 'upper' or 'approx'; got {bound!r}")
    wt = np.ones_like(w) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
    if wt.shape != w.shape or not np.all(np.isfinite(wt)) or np.any(wt < 0):
        raise InputError("weights must be finite, non-negative, one per frequency")
    used = np.ones(w.shape, bool) if mask is None else np.asarray(mask, dtype=bool).reshape(-1)
    if used.shape != w.shape:
        raise DimensionError(f"mask must have one entry per frequency: {used.size} entries for "
                             f"{w.size} frequencies")
    if bound == "approx":
        used = used & (wt > 0)
    if np.any(m[used] <= 0):
        raise DataError("magnitude must be positive at every used frequency (a log fit); mask "
                        "the zero values")
    if dt is not None and (dt <= 0 or np.any(w[used] * dt >= np.pi)):
        raise InputError("for a discrete fit dt must be > 0 and every used frequency below the "
                         "Nyquist frequency pi/dt")
    if np.any(w[used] <= 0):
        raise DataError("magnitude fits need frequencies > 0 (w = 0 maps to the edge of the "
                        "bilinear map); drop or mask w = 0")
    n_used = int(used.sum())
    if n_used < order + 1:
        raise DataError(f"order {order} needs at least {order + 1} used frequencies; only "
                        f"{n_used} are available (lower the order or supply more data)")
    return w, m, int(order), wt, used


def _warp(omega, dt):
    """Discrete frequencies to the continuous ones of the Tustin map ``s = (2/dt)(z-1)/(z+1)``
    (``|W_d(e^{j w dt})| = |W_c(j (2/dt) tan(w dt / 2))|`` exactly), identity for continuous."""
    return omega if dt is None else (2.0 / dt) * np.tan(0.5 * omega * dt)


def _interpolated_points(theta, logm, used, step):
    """Log-magnitude targets on extra points inside every interval between consecutive used
    data points whose angle gap exceeds ``step`` (linear in theta of the log magnitude is the
    log-log interpolation up to the bilinear warp; intervals across unused data are skipped)."""
    idx = np.flatnonzero(used)
    extra_t, extra_l = [], []
    for i, j in zip(idx[:-1], idx[1:]):
        if j != i + 1:
            continue
        gap = theta[j] - theta[i]
        k = int(np.ceil(gap / step))
        if k > 1:
            s = np.arange(1, k) / k
            extra_t.append(theta[i] + s * gap)
            extra_l.append(logm[i] + s * (logm[j] - logm[i]))
    if not extra_t:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(extra_t), np.concatenate(extra_l)


def _trace_parameterisation(p, X, n, eps):
    """``sum_k p_k cos(k theta) - eps >= 0`` for all theta as linear equalities on ``X >= 0``."""
    cons = [p[0] - eps == sum(X[i, i] for i in range(n + 1))]
    for k in range(1, n + 1):
        cons.append(p[k] == 2 * sum(X[i, i + k] for i in range(n + 1 - k)))
    return cons


class _Problem:
    """The convex program of one fit, compiled once: the constraint points (data, and log-log
    interpolated data where the grid is coarse), the ratio limits as parameters (they depend on
    the bisection variable ``t``), the exact positivity of A and B, the in-span box."""

    def __init__(self, theta, m, wt, used, order, bound):
        import cvxpy as cp

        self.n = order
        self.bound = bound
        step = np.pi * _MAX_STEP_PER_ORDER / (order + 1)
        logm = np.log(np.where(used, m, 1.0))
        et, el = _interpolated_points(theta, logm, used, step)
        ew = np.interp(et, theta[used], wt[used]) if et.size else et
        self.theta = np.concatenate([theta[used], et])
        self.m2 = np.exp(2.0 * np.concatenate([logm[used], el]))
        self.w = np.concatenate([wt[used], ew])
        self.scale = float(np.exp(np.mean(np.log(self.m2))))   # B = scale * btilde
        self.m2_min, self.m2_max = float(self.m2.min()), float(self.m2.max())
        # the box: the data range widened by _BOX_MARGIN_DB (a narrow peak between grid points
        # must stay feasible)
        self.box_hi = self.m2_max * 10 ** (_BOX_MARGIN_DB / 10)
        self.box_lo = self.m2_min / 10 ** (_BOX_MARGIN_DB / 10)
        self.C = self.basis(self.theta)
        n1 = order + 1
        self.a, self.bt = cp.Variable(n1), cp.Variable(n1)
        XA = cp.Variable((n1, n1), PSD=True)
        XB = cp.Variable((n1, n1), PSD=True)
        pos = self.w > 0
        self.upper = cp.Parameter(int(pos.sum()), nonneg=True)
        self.lower = cp.Parameter(self.theta.size, nonneg=True)
        self.box = cp.Parameter(2, nonneg=True)
        A = self.C @ self.a
        Bn = cp.multiply(self.scale / self.m2, self.C @ self.bt)   # B / m^2
        box = self.basis(np.linspace(self.theta.min(), self.theta.max(), _BOX_POINTS))
        self.constraints = [
            self.a[0] == 1.0,
            Bn >= cp.multiply(self.lower, A),
            Bn[pos] <= cp.multiply(self.upper, A[pos]),
            box @ self.bt <= self.box[0] * (box @ self.a),
            box @ self.bt >= self.box[1] * (box @ self.a),
            *_trace_parameterisation(self.a, XA, order, _EPS),
            *_trace_parameterisation(self.bt, XB, order, _EPS * self.m2_min / self.scale)]
        self.feasibility = cp.Problem(cp.Minimize(0), self.constraints)
        self._box_basis = box
        self._gram = (XA, XB)

    def basis(self, theta):
        return np.cos(np.outer(theta, np.arange(self.n + 1)))

    def set_bound(self, t: float):
        lower, upper = _bound_factors(self, t)
        self.lower.value = lower
        self.upper.value = upper[self.w > 0]
        self.box.value = np.array([t * self.box_hi, self.box_lo / t]) / self.scale

    def solve(self, problem, t: float):
        """Solve ``problem`` at ratio bound ``t``; the answer ``(a, b)`` only if it verifies."""
        self.set_bound(t)
        if not _clarabel(problem):
            return None
        if problem.status not in ("optimal", "optimal_inaccurate") or self.a.value is None:
            return None
        a, b = np.array(self.a.value), np.array(self.bt.value) * self.scale
        if self.bound == "upper":          # restore the bound if the solver left it slightly
            b = b * 10 ** (max(0.0, -float(np.nanmin(_ratio_db(self, a, b)))) / 10)
        return (a, b) if _verified(self, a, b, t) else None


def _clarabel(problem) -> bool:
    """Solve with Clarabel; False when the solver fails. "Inaccurate" answers are accepted here
    and verified by the caller. Clarabel reports some numerical failures as a Rust panic
    (``pyo3_runtime.PanicException``, a BaseException): only that one is turned into a failure,
    everything else propagates."""
    import cvxpy as cp

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=cp.CLARABEL)
    except cp.SolverError as exc:
        _log.debug("magnitude fit: %s", exc)
        return False
    except BaseException as exc:            # noqa: BLE001 - re-raised unless a solver panic
        if type(exc).__name__ != "PanicException":
            raise
        _log.debug("magnitude fit: Clarabel panicked: %s", exc)
        return False
    return True


def _bound_factors(prob: _Problem, t: float):
    """Per-point ratio limits ``lower_i <= B_i / (m_i^2 A_i) <= upper_i`` (inf: no limit)."""
    with np.errstate(divide="ignore"):
        upper = np.where(prob.w > 0, np.exp(np.minimum(np.log(t) / prob.w, 300.0)), np.inf)
    lower = np.ones_like(upper) if prob.bound == "upper" else 1.0 / upper
    return lower, upper


def _ratio_db(prob: _Problem, a, b):
    """``10 log10(B / (m^2 A))`` on the constraint points (NaN where A or B <= 0)."""
    A, B = prob.C @ a, prob.C @ b
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where((A > 0) & (B > 0), 10.0 * np.log10(B / (prob.m2 * A)), np.nan)


def _verified(prob: _Problem, a, b, t) -> bool:
    """Solver tolerances are absolute; check the ratio constraints in relative (dB) terms and
    the strict positivity of A and B on the whole circle."""
    dev = _ratio_db(prob, a, b)
    lower, upper = _bound_factors(prob, t)
    ok = np.isfinite(dev)
    ok &= dev >= 10.0 * np.log10(lower) - _VERIFY_TOL_DB
    ok &= dev <= 10.0 * np.log10(upper) + _VERIFY_TOL_DB
    if not np.all(ok):
        return False
    return _circle_roots(a, prob.n)[1].size == 0 and _circle_roots(b, prob.n)[1].size == 0


def _dev_max(prob: _Problem, a, b):
    dev = _ratio_db(prob, a, b)
    return float(np.max(prob.w * (np.abs(dev) if prob.bound == "approx" else dev)))


def _constant_fit(prob: _Problem):
    """The order-0 solution (feasible for every order): ``B = max m^2`` (upper) or the
    geometric middle of the data range (approx), ``A = 1``."""
    a, b = np.zeros(prob.n + 1), np.zeros(prob.n + 1)
    a[0] = 1.0
    b[0] = prob.m2_max if prob.bound == "upper" else float(np.sqrt(prob.m2_max * prob.m2_min))
    return a, b


def _bisection(prob: _Problem):
    """Smallest feasible ratio bound ``t`` (the weighted log-Chebyshev optimum) by bisection in
    dB, starting from the constant fit; every accepted point is a verified solution and lowers
    the upper end to its own gap."""
    best = _constant_fit(prob)
    hi_db, lo_db = max(_dev_max(prob, *best), 0.0), 0.0
    while hi_db - lo_db > _BISECTION_TOL_DB:
        mid = 0.5 * (lo_db + hi_db)
        sol = prob.solve(prob.feasibility, 10 ** (mid / 10))
        if sol is None:
            lo_db = mid
        else:
            best, hi_db = sol, min(mid, max(_dev_max(prob, *sol), lo_db))
    return best, 10 ** (hi_db / 10)


def _mean_ratio(prob: _Problem, a, b):
    return float(np.sum(np.where(prob.w > 0, prob.w, 1.0) * 10 ** (_ratio_db(prob, a, b) / 10)))


def _numerator_step(prob: _Problem, a, t):
    """A fixed: minimise ``sum_i w_i B_i / (m_i^2 A_i)`` over B (linear) subject to the bound
    ``B >= m^2 A``, positivity and the box; every row is scaled to be O(1) at the solution."""
    import cvxpy as cp

    A, Ab = prob.C @ a, prob._box_basis @ a
    wt = np.where(prob.w > 0, prob.w, 1.0)
    ratio = cp.multiply(prob.scale / (prob.m2 * A), prob.C @ prob.bt)       # B / (m^2 A)
    box = cp.multiply(prob.scale / Ab, prob._box_basis @ prob.bt)          # B / A on the box
    cons = [ratio >= 1.0, box <= t * prob.box_hi, box >= prob.box_lo / t,
            *_trace_parameterisation(prob.bt, prob._gram[1], prob.n,
                                     _EPS * prob.m2_min / prob.scale)]
    if not _clarabel(cp.Problem(cp.Minimize(wt @ ratio / wt.size), cons)):
        return None
    return None if prob.bt.value is None else np.array(prob.bt.value) * prob.scale


def _denominator_step(prob: _Problem, b, t):
    """B fixed: minimise ``sum_i w_i B_i / (m_i^2 A_i)`` over A (convex in A > 0) subject to the
    bound ``A <= B / m^2``, positivity, ``a_0 = 1`` and the box (rows scaled to O(1))."""
    import cvxpy as cp

    Bm = prob.C @ b / prob.m2
    Bb = prob._box_basis @ b
    wt = np.where(prob.w > 0, prob.w, 1.0)
    inv = cp.multiply(1.0 / Bm, prob.C @ prob.a)                           # (m^2 A) / B
    box = cp.multiply(1.0 / Bb, prob._box_basis @ prob.a)                  # A / B on the box
    cons = [prob.a[0] == 1.0, inv <= 1.0, box >= 1 / (t * prob.box_hi),
            box <= t / prob.box_lo, *_trace_parameterisation(prob.a, prob._gram[0], prob.n, _EPS)]
    if not _clarabel(cp.Problem(cp.Minimize(wt @ cp.inv_pos(inv) / wt.size), cons)):
        return None
    return None if prob.a.value is None else np.array(prob.a.value)


def _tighten_mean(prob: _Problem, a, b, t, rounds=3):
    """Upper bound: lower the mean gap below the log-Chebyshev solution by alternating convex
    steps on ``sum_i w_i B_i / (m_i^2 A_i)`` (numerator with A fixed: linear; denominator with
    B fixed: convex), keeping the bound and the box of the optimal largest gap ``t``; a step is
    kept only if it verifies and lowers the objective (block-coordinate descent)."""
    best = _mean_ratio(prob, a, b)
    for _ in range(rounds):
        improved = False
        for step in ("numerator", "denominator"):
            na, nb = (a, _numerator_step(prob, a, t)) if step == "numerator" else \
                (_denominator_step(prob, b, t), b)
            if na is None or nb is None:
                continue
            nb = nb * 10 ** (max(0.0, -float(np.nanmin(_ratio_db(prob, na, nb)))) / 10)
            if not _verified(prob, na, nb, np.inf):
                continue
            val = _mean_ratio(prob, na, nb)
            if val < best * (1 - 1e-6):
                a, b, best, improved = na, nb, val, True
        if not improved:
            break
    return a, b


def _circle_roots(p, n):
    """Spectral-factor roots of the cosine polynomial ``sum p_k cos(k theta)``: the ``n`` roots
    inside the unit disk of ``z^n P(z)`` (one of each pair ``z, 1/z``, from the roots ``x`` in
    ``cos theta``: ``z + 1/z = 2 x``), padded with roots at ``z = 0`` when the degree is below
    ``n`` (a factor ``z`` has unit modulus on the circle). Also returns the angles where ``P``
    vanishes on the circle (an empty array when it is strictly positive)."""
    p = np.trim_zeros(np.asarray(p, dtype=float), "b")
    x = (np.polynomial.chebyshev.chebroots(p).astype(complex) if p.size > 1
         else np.zeros(0, complex))
    z = x - np.sqrt(x * x - 1.0)
    z = np.where(np.abs(z) > 1.0, 1.0 / z, z)
    on_circle = (np.abs(np.imag(x)) < 1e-9 * (1 + np.abs(x))) & (np.abs(np.real(x)) <= 1.0)
    touch = np.arccos(np.clip(np.real(x[on_circle]), -1.0, 1.0))
    return np.concatenate([z, np.zeros(n - z.size, complex)]), touch


def _pair_conjugates(r):
    """Force exact conjugate symmetry on the roots of a real polynomial."""
    r = np.asarray(r, dtype=complex)
    is_real = np.abs(r.imag) <= 1e-10 * np.maximum(1.0, np.abs(r))
    upper = r[~is_real & (r.imag > 0)]
    return np.concatenate([r[is_real].real, upper, upper.conj()])


def _map_roots(z, w0):
    """Unit-disk roots to the left half plane by ``s = w0 (z - 1) / (z + 1)`` (the factors
    ``1 - s/w0`` of numerator and denominator cancel because both have degree n)."""
    if np.any(np.abs(z + 1.0) < 1e-14):
        raise ConvergenceError("magnitude fit: a spectral factor has a root at z = -1 "
                               "(infinite frequency); lower the order")
    return _pair_conjugates(w0 * (z - 1.0) / (z + 1.0))


def _factor(a, b, n, w0, dt):
    """Zeros and poles of the fit from the spectral factors of B and A; for a discrete fit the
    continuous roots go through the Tustin map ``z = (1 + s dt/2) / (1 - s dt/2)``."""
    za, zb = _circle_roots(a, n)[0], _circle_roots(b, n)[0]
    both = min(int(np.sum(za == 0)), int(np.sum(zb == 0)))      # common padding cancels
    za = np.concatenate([za[za != 0], np.zeros(int(np.sum(za == 0)) - both)])
    zb = np.concatenate([zb[zb != 0], np.zeros(int(np.sum(zb == 0)) - both)])
    zeros, poles = _map_roots(zb, w0), _map_roots(za, w0)
    if dt is None:
        return zeros, poles
    return tuple(_pair_conjugates((1 + r * dt / 2) / (1 - r * dt / 2)) for r in (zeros, poles))


def _groups(roots):
    """Real factors of degree 2 (conjugate pairs, then consecutive real roots) and at most one
    of degree 1, sorted by root modulus."""
    r = _pair_conjugates(roots)
    real = np.sort(r[np.abs(r.imag) == 0].real)
    upper = r[r.imag > 0]
    groups = [np.array([p, np.conj(p)]) for p in upper]
    groups += [real[i:i + 2].astype(complex) for i in range(0, real.size, 2)]
    groups.sort(key=lambda g: (g.size, float(np.max(np.abs(g)))))
    return groups


def _assemble(zeros, poles, omega_ref, target_ref, dt):
    """State space as a series of first/second-order sections (well conditioned when the roots
    span decades); the gain matches ``target_ref`` (geometric mean over ``omega_ref``)."""
    sys = ct.ss([], [], [], [[1.0]], dt) if dt is not None else ct.ss([], [], [], [[1.0]])
    for gz, gp in zip(_groups(zeros), _groups(poles)):
        num, den = np.real(np.poly(gz)), np.real(np.poly(gp))
        part = ct.tf(num, den) if dt is None else ct.tf(num, den, dt)
        sys = ct.series(sys, ct.ss(part))
    mag = np.abs(freqresp(sys, omega_ref)[:, 0, 0])
    gain = float(np.exp(np.mean(np.log(target_ref) - np.log(mag))))
    return ct.ss(sys.A, sys.B, sys.C * gain, sys.D * gain, sys.dt)


def _between_points_check(sys, omega, m, used):
    """Largest shortfall of ``|W|`` below the data on the grid and on log-log interpolated
    points between consecutive used grid points (returns a factor >= 1)."""
    idx = np.flatnonzero(used)
    pts, tgt = [omega[used]], [m[used]]
    s = np.arange(1, _BETWEEN_POINTS + 1) / (_BETWEEN_POINTS + 1)
    for i, j in zip(idx[:-1], idx[1:]):
        if j != i + 1:
            continue
        lw = np.log(omega[i]) + s * (np.log(omega[j]) - np.log(omega[i]))
        pts.append(np.exp(lw))
        tgt.append(np.exp(np.log(m[i]) + s * (np.log(m[j]) - np.log(m[i]))))
    w_all = np.concatenate(pts)
    m_all = np.concatenate(tgt)
    order = np.argsort(w_all)
    w_all, m_all = w_all[order], m_all[order]
    keep = np.concatenate([[True], np.diff(w_all) > 0])
    mag = np.abs(freqresp(sys, w_all[keep])[:, 0, 0])
    return max(1.0, float(np.max(m_all[keep] / mag)))


def fit_magnitude(omega, magnitude, order, *, bound="upper", weights=None, mask=None,
                  dt=None) -> MagnitudeFit:
    """Fit a stable, minimum-phase system of a given order to a magnitude function.

    Parameters
    ----------
    omega : array_like
        Frequencies in rad/s (strictly increasing, > 0; below pi/dt for discrete fits).
    magnitude : array_like
        Positive magnitudes ``m(w)`` (e.g. an uncertainty envelope, or a D-scale).
    order : int
        Order ``n`` of the fit (numerator and denominator degree <= n).
    bound : {"upper", "approx"}
        ``"upper"``: ``|W| >= m`` on every used frequency and between grid points, with the
        smallest possible largest gap, then the smallest mean gap (uncertainty weights).
        ``"approx"``: minimise ``max |log|W| - log m|`` (D-scalings).
    weights : array_like, optional
        Non-negative weights of the log error (weighted log-Chebyshev): the gap at frequency i
        may be ``1 / w_i`` times the common bound. ``w_i = 0``: ``"upper"`` keeps only the bound
        there, ``"approx"`` ignores the point.
    mask : array_like of bool, optional
        ``True`` where the data are used (reliable); ``False`` points are ignored.
    dt : float, optional
        Sample time of a discrete-time fit (the data are warped to the Tustin frequencies, fitted
        in continuous time and mapped back exactly); continuous by default.

    Returns
    -------
    MagnitudeFit

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> w = np.logspace(-1, 3, 200)
    >>> m = np.abs(ct.tf([1, 10], [1, 100])(1j * w))
    >>> fit = fit_magnitude(w, m, 1, bound="approx")
    >>> bool(fit.error < 0.05)
    True
    """
    w, m, n, wt, used = _validate(omega, magnitude, order, bound, weights, mask, dt)
    wc = _warp(w, dt)
    w0 = float(np.sqrt(wc[used].min() * wc[used].max()))
    theta = 2.0 * np.arctan(wc / w0)
    prob = _Problem(theta, m, wt, used, n, bound)
    (a, b), t = _bisection(prob)
    if bound == "upper":
        a, b = _tighten_mean(prob, a, b, t)
    roots = _factor(a, b, n, w0, dt)
    basis = prob.basis(theta[used])
    sys = _assemble(*roots, w[used], np.sqrt((basis @ b) / (basis @ a)), dt)
    correction = 1.0
    if bound == "upper":
        correction = _between_points_check(sys, w, m, used)
        if correction > 1.0:
            sys = ct.ss(sys.A, sys.B, sys.C * correction, sys.D * correction, sys.dt)
    with np.errstate(divide="ignore", invalid="ignore"):
        dev = 20.0 * np.log10(np.abs(freqresp(sys, w)[:, 0, 0]) / np.where(m > 0, m, np.nan))
    du = dev[used]
    err = float(np.max(du) if bound == "upper" else np.max(np.abs(du)))
    return MagnitudeFit(system=sys, error=err, deviation_db=dev, mean_gap_db=float(np.mean(du)),
                        omega=w, magnitude=m, used=used, order=int(sys.nstates), bound=bound,
                        gain_correction_db=float(20 * np.log10(correction)))


def fit_magnitude_auto(omega, magnitude, *, bound="upper", tol_db=1.0, criterion="max",
                       min_order=0, max_order=8, weights=None, mask=None,
                       dt=None) -> MagnitudeFit:
    """:func:`fit_magnitude` with the order increased from ``min_order`` until the fit error
    (``criterion="max"``: :attr:`MagnitudeFit.error`; ``"mean"``: the mean gap for ``"upper"``,
    the mean absolute deviation for ``"approx"``; or a callable ``fit -> dB``) is at most
    ``tol_db``.

    If ``max_order`` is reached first, the fit with the smallest criterion is returned and a
    :class:`~flexrobust.errors.NumericalWarning` says so (an upper bound still holds).
    """
    if not callable(criterion) and criterion not in ("max", "mean"):
        raise InputError(f"criterion must be 'max', 'mean' or a callable; got {criterion!r}")
    if not (0 <= int(min_order) <= int(max_order)):
        raise InputError(f"need 0 <= min_order <= max_order; got {min_order}, {max_order}")
    best, best_val = None, np.inf
    for n in range(int(min_order), int(max_order) + 1):
        fit = fit_magnitude(omega, magnitude, n, bound=bound, weights=weights, mask=mask, dt=dt)
        du = fit.deviation_db[fit.used]
        val = float(criterion(fit)) if callable(criterion) else fit.error if \
            criterion == "max" else float(np.mean(du) if bound == "upper" else np.mean(np.abs(du)))
        _log.info("magnitude fit order %d: error %.3g dB", n, val)
        if val < best_val:
            best, best_val = fit, val
        if val <= tol_db:
            return fit
    warnings.warn(f"magnitude fit: error {best_val:.3g} dB > tol {tol_db:g} dB at the order "
                  f"cap {max_order}; returning the best fit (order {best.order})",
                  NumericalWarning, stacklevel=2)
    return best
