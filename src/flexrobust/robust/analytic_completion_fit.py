"""Fast stable rational fits of D and G scalings: analytic completion of the data, then
Sanathanan-Koerner least squares on the bilinear circle.

D-K iteration (Doyle 1985) needs, at every iteration and for every block, a stable,
minimum-phase ``D(s)`` (with a stable inverse) whose magnitude follows the pointwise optimal
scaling ``d(w)``; D,G-K iteration (Young 1996) needs in addition, for every real block, a
stable ``F(s)`` whose imaginary part on the axis follows a given odd function ``y(w)`` (the
G scaling, see :mod:`.dscale_fit`). Both only constrain part of a complex frequency response;
the missing part is recovered because the fitted function is analytic in the right
half-plane:

* **D (magnitude).** A stable minimum-phase ``D`` has ``log D`` analytic in Re s > 0, so its
  phase follows from its log-magnitude by Bode's gain-phase relation (Bode 1945, ch. 14):
  with ``u = ln(w / w0)``,

      phase(w0) = (1/pi) int dL/du  ln coth(|u| / 2) du,    L = ln d.

  For ``L`` piecewise linear in ``u`` between the data points (and constant outside the data
  range) the integral is exact: ``int_0^a ln coth(u/2) du = pi^2/4 - 2 chi_2(e^-a)`` with
  Legendre's chi function ``chi_2(x) = Li_2(x) - Li_2(x^2)/4`` (``scipy.special.spence``).
* **G (imaginary part).** ``Im F(jw) = y(w)`` fixes a stable ``F`` up to a real constant
  (Kramers-Kronig). On the unit circle of the bilinear map ``s = w0 (z - 1)/(z + 1)``
  (``w = w0 tan(theta/2)``) a stable ``F`` is a power series in ``z^-1`` whose imaginary part is
  the sine series ``-sum f_k sin(k theta)``: one FFT of the odd extension of ``y`` gives the
  ``f_k`` and hence ``F`` on the circle (``y`` decays linearly in ``w`` below the data and as
  ``1/w`` above it, as a real-rational odd function must).

The completed complex data are fitted by Sanathanan-Koerner iterations
(:func:`flexrobust.ident.sanathanan_koerner.sanathanan_koerner`) in the variable
``x = z = exp(j theta)``: on the unit circle the monomial basis stays well conditioned however
many decades the data span (the bilinear map with ``w0`` at the geometric centre puts every
decade on a comparable arc). The roots are then made admissible without changing the fitted
magnitude: a root ``r`` outside the unit disk is reflected to ``1/conj(r)``, which scales
``|e^{j theta} - r|`` by the constant ``|r|`` (absorbed in the gain). Roots are mapped to the
s-plane and kept within one decade of the data range and at damping ratio >= 0.02 (a D scaling
with a pole or zero near the axis would put an almost undamped mode into the controller).
The G fit keeps only the poles and solves a last linear least-squares problem for the
residues on the imaginary part itself (exact objective), realised in real modal form.

Why this and not :func:`flexrobust.lti.magfit.fit_magnitude` (an exact log-Chebyshev SDP): a
D-K iteration fits every block at several orders in every iteration; the SDP takes 70-300 ms
per fit on a 61-point grid (cvxpy + Clarabel), this method 1-3 ms
(``bench/bench_musyn.py`` prints both). The SDP minimises the largest dB error; this method a
weighted least-squares error, which is what the iteration's order selection then judges in
terms of the scaled mu bound (:mod:`.dscale_fit`).
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.special as sps

from ..errors import DataError
from ..ident.sanathanan_koerner import sanathanan_koerner
from ..lti.magfit import _assemble

__all__ = ["MinimumPhaseFit", "PoleResidueFit", "fit_minimum_phase", "fit_imaginary_part",
           "minimum_phase_response", "imaginary_completion", "root_band"]

ZETA_MIN = 0.02          # smallest damping ratio of a fitted root
RANGE_MARGIN = 10.0      # roots stay within [w_min / margin, w_max * margin] in modulus
_NFFT = 2 ** 16          # points on the bilinear circle for the imaginary-part completion
_SK_ITER = 12            # Sanathanan-Koerner iterations (the fit is judged downstream)


@dataclass(frozen=True)
class MinimumPhaseFit:
    """A stable, minimum-phase, biproper SISO fit ``gain * prod(s - z) / prod(s - p)``.

    Attributes
    ----------
    zeros, poles : ndarray (complex)
        Equal numbers of roots, all in the open left half-plane (conjugate-closed).
    gain : float
        Positive gain.
    """

    zeros: np.ndarray
    poles: np.ndarray
    gain: float

    @property
    def order(self) -> int:
        return int(self.poles.size)

    def response(self, omega) -> np.ndarray:
        """Frequency response on ``omega`` (rad/s), shape ``(nw,)``."""
        jw = 1j * np.asarray(omega, float)[:, None]
        return self.gain * np.prod(jw - self.zeros[None, :], axis=1) / np.prod(
            jw - self.poles[None, :], axis=1)

    def system(self) -> ct.StateSpace:
        """State-space realisation as a series of first/second-order sections."""
        if self.order == 0:
            return ct.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[self.gain]])
        w_ref = np.array([float(np.median(np.abs(self.poles)))])
        return _assemble(self.zeros, self.poles, w_ref, np.abs(self.response(w_ref)), None)


@dataclass(frozen=True)
class PoleResidueFit:
    """A stable, strictly proper SISO fit in real modal form.

    ``F(s) = sum_i c_i / (s - p_i)`` over the real poles and
    ``(c_1 (s - sigma) - c_2 w) / ((s - sigma)^2 + w^2)`` over each pair ``sigma +- j w``.

    Attributes
    ----------
    poles : ndarray (complex)
        Real poles first, then one pole ``sigma + j w`` (``w > 0``) per conjugate pair; all in
        the open left half-plane.
    coefficients : ndarray
        One real coefficient per real pole, two per pair (same order).
    """

    poles: np.ndarray
    coefficients: np.ndarray

    @property
    def order(self) -> int:
        return int(self.poles.size + np.sum(self.poles.imag > 0))

    def basis(self, omega) -> np.ndarray:
        """The modal basis functions at ``s = j omega``, shape ``(nw, order)``."""
        s = 1j * np.asarray(omega, float)[:, None]
        cols = []
        for p in self.poles:
            if p.imag == 0:
                cols.append(1.0 / (s - p.real))
            else:
                den = (s - p.real) ** 2 + p.imag ** 2
                cols += [(s - p.real) / den, -p.imag / den]
        return np.hstack(cols) if cols else np.zeros((s.shape[0], 0), complex)

    def response(self, omega) -> np.ndarray:
        """Frequency response on ``omega`` (rad/s), shape ``(nw,)``."""
        return self.basis(omega) @ self.coefficients

    def system(self) -> ct.StateSpace:
        """Real modal (block-diagonal) realisation."""
        n = self.order
        A, B, C = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
        i = 0
        for p in self.poles:
            if p.imag == 0:
                A[i, i], B[i, 0] = p.real, 1.0
                C[0, i] = self.coefficients[i]
                i += 1
            else:
                A[i:i + 2, i:i + 2] = [[p.real, p.imag], [-p.imag, p.real]]
                B[i, 0] = 1.0
                C[0, i:i + 2] = self.coefficients[i:i + 2]
                i += 2
        return ct.ss(A, B, C, np.zeros((1, 1)))


# ---------------------------------------------------------------------------------------------
# analytic completion
# ---------------------------------------------------------------------------------------------

def _odd_primitive(u):
    """``sign(u) int_0^|u| ln coth(t/2) dt`` = ``sign(u) (pi^2/4 - 2 chi_2(e^-|u|))``."""
    x = np.exp(-np.abs(u))
    chi2 = sps.spence(1.0 - x) - sps.spence(1.0 - x * x) / 4.0
    return np.sign(u) * (np.pi ** 2 / 4.0 - 2.0 * chi2)


def minimum_phase_response(omega, magnitude) -> np.ndarray:
    """The minimum-phase frequency response with the given magnitude (Bode's gain-phase
    relation, exact for log-magnitude piecewise linear in log-frequency between the points and
    constant outside them); shape ``(nw,)``."""
    w = np.asarray(omega, float)
    L = np.log(np.asarray(magnitude, float))
    lw = np.log(w)
    slope = np.diff(L) / np.diff(lw)                       # dL/du on each segment
    u = lw[None, :] - lw[:, None]                         # u_j - u_i: row = evaluation point
    P = _odd_primitive(u)
    phase = (P[:, 1:] - P[:, :-1]) @ slope / np.pi
    return np.exp(L + 1j * phase)


def imaginary_completion(omega, imag, w0: float) -> np.ndarray:
    """A stable function's response ``F(jw)`` with ``Im F = imag`` on ``omega`` (and
    ``F(j0) = 0`` as real constant), by the sine series on the bilinear circle centred at
    ``w0``."""
    w = np.asarray(omega, float)
    y = np.asarray(imag, float)
    th = 2.0 * np.pi * np.arange(_NFFT // 2 + 1) / _NFFT
    with np.errstate(divide="ignore"):
        wg = w0 * np.tan(th / 2.0)
    wg[-1] = np.inf
    grid = np.interp(np.log(np.clip(wg, w[0], w[-1])), np.log(w), y)
    below, above = wg < w[0], (wg > w[-1]) & np.isfinite(wg)
    grid[below] = y[0] * wg[below] / w[0]
    grid[above] = y[-1] * w[-1] / wg[above]
    grid[-1] = 0.0
    v = np.concatenate([grid, -grid[1:-1][::-1]])         # odd extension over the circle
    f = 2.0 * np.fft.fft(v).imag / _NFFT                   # F = sum f_k e^{-jk theta}
    f[0] = 0.0
    f[_NFFT // 2:] = 0.0
    F = np.fft.fft(f)[:_NFFT // 2 + 1]
    t = 2.0 * np.arctan(w / w0)
    return np.interp(t, th, F.real) + 1j * y


# ---------------------------------------------------------------------------------------------
# least squares on the circle and admissible roots
# ---------------------------------------------------------------------------------------------

def _centre(omega) -> float:
    return float(np.sqrt(omega[0] * omega[-1]))


def _sk_roots(omega, data, weights, order: int, w0: float):
    """Zeros and poles (z-plane) of the Sanathanan-Koerner fit of ``data`` in
    ``x = exp(j theta)``, ``theta = 2 atan(w / w0)``."""
    x = np.exp(2j * np.arctan(omega / w0))
    fit = sanathanan_koerner(x, data, weights, order, order, max_iter=_SK_ITER, tol=1e-6)
    num = np.trim_zeros(fit.num, "b")
    zeros = np.roots(num[::-1]) if num.size > 1 else np.zeros(0, complex)
    zeros = np.concatenate([zeros, -np.ones(order - zeros.size)])   # degree drop: s = inf
    return zeros, np.roots(fit.den[::-1])


def root_band(omega, band=None) -> tuple[float, float]:
    """The moduli admissible for fitted roots: within ``RANGE_MARGIN`` of the data range,
    intersected with ``band`` (if given)."""
    lo, hi = omega[0] / RANGE_MARGIN, omega[-1] * RANGE_MARGIN
    if band is not None:
        lo, hi = max(lo, float(band[0])), min(hi, float(band[1]))
    return lo, max(hi, lo)


def _admissible(z, omega, w0: float, band=None) -> np.ndarray:
    """z-plane roots reflected into the unit disk, mapped to the s-plane and kept within
    :func:`root_band` and at damping >= ``ZETA_MIN``."""
    z = np.asarray(z, complex)
    z = np.where(np.abs(z) > 1.0, 1.0 / np.conj(z), z)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = w0 * (z - 1.0) / (z + 1.0)
    finite = np.isfinite(s)
    lo, hi = root_band(omega, band)
    mag = np.clip(np.where(finite, np.abs(s), hi), lo, hi)
    real = ~finite | (np.abs(np.where(finite, s, 0).imag) <= 1e-9 * np.where(finite, mag, 1.0))
    ang = np.abs(np.angle(np.where(finite, s, -1.0)))
    ang = np.sign(np.where(finite, s, 0).imag) * np.maximum(ang, np.pi / 2 + np.arcsin(ZETA_MIN))
    return np.where(real, -mag + 0j, mag * np.exp(1j * ang))


def _check(omega, values, weights, what):
    w = np.asarray(omega, float)
    v = np.asarray(values, float)
    wt = np.asarray(weights, float)
    if w.ndim != 1 or w.size < 2 or np.any(np.diff(w) <= 0) or w[0] <= 0:
        raise DataError("scaling fits need at least two increasing frequencies > 0")
    if v.shape != w.shape or wt.shape != w.shape:
        raise DataError(f"{what} and weights need one value per frequency ({w.size})")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(wt)) and np.all(wt >= 0)):
        raise DataError(f"{what} and weights must be finite, weights non-negative")
    return w, v, wt


def fit_minimum_phase(omega, magnitude, order: int, weights, *,
                      completed=None, band=None) -> MinimumPhaseFit:
    """Stable, minimum-phase, biproper fit of order ``order`` to a positive magnitude.

    Parameters
    ----------
    omega : ndarray
        Increasing frequencies (rad/s), > 0.
    magnitude : ndarray
        Positive values ``d(w)``.
    order : int
        Number of poles (= zeros).
    weights : ndarray
        Non-negative weights of the relative error.
    completed : ndarray, optional
        :func:`minimum_phase_response` of the data (reused across orders).
    band : (float, float), optional
        Range of the roots' moduli (rad/s; intersected with :func:`root_band` of the data).
    """
    w, d, wt = _check(omega, magnitude, weights, "magnitude")
    if np.any(d <= 0):
        raise DataError("a D-scaling magnitude must be positive")
    H = minimum_phase_response(w, d) if completed is None else completed
    if order == 0:
        return MinimumPhaseFit(np.zeros(0, complex), np.zeros(0, complex),
                               float(np.exp(np.average(np.log(d), weights=wt + 1e-300))))
    w0 = _centre(w)
    zz, zp = _sk_roots(w, H, wt / np.abs(H), order, w0)
    zeros, poles = _admissible(zz, w, w0, band), _admissible(zp, w, w0, band)
    raw = MinimumPhaseFit(zeros, poles, 1.0).response(w)
    gain = float(np.exp(np.average(np.log(d) - np.log(np.abs(raw)), weights=wt + 1e-300)))
    return MinimumPhaseFit(zeros, poles, gain)


def fit_imaginary_part(omega, imag, order: int, weights, *, completed=None,
                       band=None) -> PoleResidueFit:
    """Stable, strictly proper fit ``F`` of order ``order`` with ``Im F(jw) ~ imag(w)``
    (weighted least squares); ``order = 0`` gives ``F = 0``.

    ``completed`` is :func:`imaginary_completion` of the data (reused across orders);
    ``band`` the range of the poles' moduli as in :func:`fit_minimum_phase`.
    """
    w, y, wt = _check(omega, imag, weights, "imaginary part")
    if order == 0 or not np.any(y):
        return PoleResidueFit(np.zeros(0, complex), np.zeros(0))
    w0 = float(w[int(np.argmax(np.abs(y) * wt))])
    F = imaginary_completion(w, y, w0) if completed is None else completed
    _, zp = _sk_roots(w, F, wt, order, w0)
    poles = _admissible(zp, w, w0, band)
    poles = np.concatenate([np.sort(poles[poles.imag == 0].real).astype(complex),
                            np.sort_complex(poles[poles.imag > 0])])
    fit = PoleResidueFit(poles, np.zeros(0))
    B = fit.basis(w).imag * wt[:, None]
    coef = np.linalg.lstsq(B, y * wt, rcond=None)[0]
    return PoleResidueFit(poles, coef)
