"""Frequency grids that resolve lightly damped resonances.

A log-spaced grid of a few hundred points misses the peak of a mode with 0.5 % damping by a
factor of several: the half-power band of such a mode, ``2 zeta wn``, is narrower than the grid
step. :func:`frequency_grid` therefore adds, for every lightly damped pole, a local grid that
spans ``wn (1 +- 8 zeta)`` with a step of ``zeta wn / 4`` (so the -3 dB band holds about eight
points), and always contains the damped peak frequency ``wn sqrt(1 - 2 zeta^2)`` itself.
All frequencies in rad/s.
"""

from __future__ import annotations

from collections.abc import Iterable

import control as ct
import numpy as np

from ..errors import InputError
from .freqresp import as_lti

__all__ = ["frequency_grid", "natural_frequencies"]

_LIGHT_DAMPING = 0.3          # modes below this damping ratio get a local grid
_LOCAL_HALF_WIDTH = 8.0       # local grid spans wn (1 +- 8 zeta)
_LOCAL_POINTS_PER_ZETA = 4.0  # step zeta wn / 4


def natural_frequencies(sys) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies (rad/s) and damping ratios of the poles of ``sys``.

    Discrete poles are mapped to the s-plane by ``s = log(z) / dt``. Poles at the origin give
    ``wn = 0`` and damping ratio 1 by convention.
    """
    sys = as_lti(sys)
    if isinstance(sys, ct.FrequencyResponseData):
        return np.zeros(0), np.zeros(0)
    p = np.asarray(ct.poles(sys), dtype=complex)
    if sys.dt not in (None, 0):
        with np.errstate(divide="ignore"):
            p = np.log(p) / float(sys.dt)
        p = p[np.isfinite(p)]
    wn = np.abs(p)
    zeta = np.where(wn > 0, -p.real / np.where(wn > 0, wn, 1.0), 1.0)
    return wn, zeta


def _as_system_list(systems) -> list:
    if systems is None:
        return []
    if isinstance(systems, Iterable) and not isinstance(systems, (ct.LTI, np.ndarray)):
        return [as_lti(s) for s in systems]
    return [as_lti(systems)]


def _nyquist(systems: list) -> float:
    dts = {float(s.dt) for s in systems if s.dt not in (None, 0, True)}
    return np.pi / min(dts) if dts else np.inf


def _local_grid(wn: float, zeta: float) -> np.ndarray:
    """Points around one lightly damped mode; an undamped mode (|zeta| < 1e-6) gets a grid of
    width 1e-4 that avoids the pole itself."""
    undamped = abs(zeta) < 1e-6
    z = 1e-4 if undamped else abs(zeta)
    step = z * wn / _LOCAL_POINTS_PER_ZETA
    half = _LOCAL_HALF_WIDTH * z * wn
    local = np.arange(wn - half, wn + half + step / 2, step)
    if undamped:
        return local[np.abs(local - wn) > 1e-9 * wn]
    peak = wn * np.sqrt(max(1.0 - 2.0 * z * z, 0.0))
    return np.append(local, [wn, peak])


def _zero_magnitudes(sys) -> np.ndarray:
    """|transmission zeros| of a square system, which widen the grid's range like the poles;
    none for a non-square system, or where SLICOT's zero computation fails (AB08ND was seen
    to reject its own workspace size on the M of a wcgain problem): the poles still set the
    range."""
    if sys.ninputs != sys.noutputs:
        return np.zeros(0)
    try:
        return np.abs(np.asarray(ct.zeros(sys), dtype=complex))
    except (ValueError, np.linalg.LinAlgError):          # slycot's SlycotError is a ValueError
        return np.zeros(0)


def frequency_grid(systems=None, n_points: int = 300, wmin: float | None = None,
                   wmax: float | None = None, refine: bool = True) -> np.ndarray:
    """A frequency grid (rad/s) covering the dynamics of ``systems``.

    Parameters
    ----------
    systems : LTI system, list of systems, or None
        The range defaults to two decades below the slowest and one decade above the fastest
        nonzero pole or zero; FRDs contribute their own frequency range.
    n_points : int
        Points of the log-spaced base grid.
    wmin, wmax : float, optional
        Range in rad/s (both > 0). For discrete systems ``wmax`` is capped at the Nyquist
        frequency ``pi / dt``.
    refine : bool
        Add local grids around every pole with damping ratio below 0.3 (see module docstring).

    Returns
    -------
    ndarray
        Strictly increasing frequencies in rad/s.

    Examples
    --------
    >>> import control as ct
    >>> w = frequency_grid(ct.tf([1], [1, 0.002, 1]))
    >>> bool(abs(w - (1 - 2 * 0.001**2) ** 0.5).min() < 1e-9)   # the peak is on the grid
    True
    """
    if int(n_points) < 2:
        raise InputError(f"n_points must be >= 2; got {n_points}")
    syss = _as_system_list(systems)
    scales = []
    modes = []
    for sys in syss:
        if isinstance(sys, ct.FrequencyResponseData):
            om = sys.omega[sys.omega > 0]
            scales.extend([om.min() * 100, om.max() / 10] if om.size else [])
            continue
        wn, zeta = natural_frequencies(sys)
        mags = np.concatenate([wn, _zero_magnitudes(sys)])
        scales.extend(mags[mags > 0])
        modes.extend(zip(wn, zeta))
    scales = np.asarray(scales, dtype=float)
    lo = wmin if wmin is not None else (scales.min() / 100 if scales.size else 1e-2)
    nyq = _nyquist(syss)
    hi = wmax if wmax is not None else (scales.max() * 10 if scales.size else 1e3)
    hi = min(hi, nyq * (1 - 1e-9)) if np.isfinite(nyq) else hi
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
        raise InputError(f"frequency range must satisfy 0 < wmin < wmax (rad/s); got "
                         f"wmin={lo!r}, wmax={hi!r}")
    grid = [np.logspace(np.log10(lo), np.log10(hi), int(n_points))]
    if refine:
        for wn, zeta in modes:
            if wn <= 0 or zeta >= _LIGHT_DAMPING:
                continue
            grid.append(_local_grid(wn, zeta))
    w = np.concatenate(grid)
    w = w[(w >= lo) & (w <= hi)]
    w = np.unique(w)
    keep = np.concatenate([[True], np.diff(w) > 1e-12 * w[1:]])
    return w[keep]
