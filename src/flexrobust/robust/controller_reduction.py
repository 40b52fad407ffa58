"""Controller order reduction with the robust-performance mu re-checked (000, 001: the mu
controllers have the order of the D-scaled plant and are reduced before implementation).

The reduction itself is :func:`flexrobust.ncfmr` (normalised coprime factors; the default,
since mu controllers often have integral action) or :func:`flexrobust.balred` (balanced
truncation of the stable part). Neither error bound says what happens to mu, so every
candidate is judged by the mu upper bound of ``F_l(P, K_r)``: first on the iteration grid (a
cheap screen, with internal stability checked on the poles), then the chosen controller's
certificate is recomputed like :func:`flexrobust.musyn`'s. Without a given order the smallest
order whose certified peak is at most ``(1 + tol)`` times the full controller's is returned.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import control as ct
import numpy as np

from ..errors import InputError, NumericalWarning, SynthesisError
from ..lti.freqresp import freqresp
from .hinfnorm import stability_margin
from .interconnections import lower_lft
from .mussv import MuResult, mussv
from .reduction import balred, ncfmr

__all__ = ["ReducedController", "reduce_controller"]

_METHODS = {"ncfmr": ncfmr, "balred": balred}


@dataclass(frozen=True)
class ReducedController:
    """A reduced mu controller with its re-checked certificate.

    Attributes
    ----------
    K : StateSpace
        The reduced controller.
    CL : StateSpace
        ``F_l(P, K)``.
    order : int
        States of ``K``.
    mu_peak : float
        Certified mu peak of ``CL`` (dense grid, refined peaks, infinite frequency).
    mu : MuResult
        The certificate's bounds.
    full_mu_peak : float
        Certified mu peak of the full-order controller.
    method : str
        ``"ncfmr"`` or ``"balred"``.
    error_bound : float
        The reduction's a-priori bound (see :class:`flexrobust.robust.reduction.ReductionResult`).
    """

    K: ct.StateSpace
    CL: ct.StateSpace
    order: int
    mu_peak: float
    mu: MuResult = field(repr=False)
    full_mu_peak: float
    method: str
    error_bound: float

    @property
    def increase(self) -> float:
        """Relative increase of the certified mu peak, ``mu_peak / full_mu_peak - 1``."""
        return self.mu_peak / self.full_mu_peak - 1.0


def _screen(result, K) -> float:
    """mu peak of F_l(P, K) on the iteration grid (inf if not internally stable)."""
    CL = lower_lft(result.P, K)
    if stability_margin(CL) <= 0.0:
        return np.inf
    w = result.omega
    if result.P.dt not in (None, 0):
        dt = float(result.P.dt)
        w = 2.0 / dt * np.arctan(w * dt / 2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        return mussv(freqresp(CL, w), result.blocks, w, lower=False).peak_upper


def _reduced(result, order: int, method: str):
    try:
        return _METHODS[method](result.K, order)
    except (SynthesisError, InputError):     # e.g. order below balred's unstable part
        return None


def reduce_controller(result, order: int | None = None, *, method: str = "ncfmr",
                      tol: float = 0.05) -> ReducedController:
    """Reduce the controller of a :class:`flexrobust.robust.musyn.MusynResult` and re-check
    robust performance.

    Parameters
    ----------
    result : MusynResult
    order : int, optional
        The reduced order. Default: the smallest order whose mu peak (screened on the
        iteration grid, then certified) is at most ``(1 + tol) * result.mu_peak``.
    method : {"ncfmr", "balred"}
    tol : float
        Admissible relative increase of the mu peak (used without ``order``).

    Raises
    ------
    SynthesisError
        No order below the full one keeps robust performance within ``tol`` (or the given
        order does not stabilise the plant).
    """
    from .musyn import _certificate      # the certificate is musyn's, computed the same way

    if method not in _METHODS:
        raise InputError(f"method must be one of {tuple(_METHODS)}; got {method!r}")
    if not (isinstance(tol, (int, float)) and 0.0 <= tol < 1.0):
        raise InputError(f"tol must be a number in [0, 1); got {tol!r}")
    n = result.K.nstates
    if order is not None and (isinstance(order, bool) or not isinstance(order, (int, np.integer))
                              or not 0 <= order <= n):
        raise InputError(f"order must be an integer in [0, {n}] (the controller's order); "
                         f"got {order!r}")
    limit = (1.0 + tol) * result.mu_peak
    candidates = [order] if order is not None else range(0, n)
    for r in candidates:
        red = _reduced(result, int(r), method)
        if red is None or (order is None and _screen(result, red.sys) > limit):
            continue
        CL = lower_lft(result.P, red.sys)
        if stability_margin(CL) <= 0.0:
            if order is not None:
                raise SynthesisError(f"the controller reduced to order {order} by {method} "
                                     "does not stabilise the plant; use a higher order")
            continue
        mu, peak = _certificate(CL, result.blocks, result.omega, 300)
        if order is not None or peak <= limit:
            return ReducedController(red.sys, CL, red.order, peak, mu, result.mu_peak, method,
                                     red.error_bound)
    raise SynthesisError(f"no controller order below {n} keeps the certified mu peak within "
                         f"{tol:g} of {result.mu_peak:.4g} ({method}); raise tol or try the "
                         "other method")
