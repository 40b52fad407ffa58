"""The K-step of D,G-K iteration (Young 1996) for mixed real/complex structures.

P. M. Young, "Controller design with real parametric uncertainty", Int. J. Control 65(3),
1996, 469-509: the D-step computes the mixed mu bound with D and G scalings; the K-step finds
the controller minimising the level ``beta`` of the scaled problem

    || (D_l F_l(P, K) D_r^-1 / beta - jY) (I + Y^2)^-1/2 ||_inf <= 1,    Y = G / beta

(``G`` scaled by ``D``; :mod:`.dscale_fit` derives its realisation ``P_DG(beta)`` with stable
factors). ``beta`` enters nonlinearly (through ``Y``), so the step is a search on ``beta``: each
level is one H-infinity feasibility test at gamma = 1 (SLICOT SB10FD's central controller and
the closed-loop check of :mod:`.hinfsyn`); feasibility is monotone in ``beta`` (the mixed LMI
``N^H P_l N + j(Ghat N - N^H Ghat^H) <= beta^2 P_r`` only gets easier), so the smallest
feasible level is bracketed geometrically from the previous controller's fitted level and
bisected to ``gamma_tol`` (relative). The controller at that level comes from
:func:`flexrobust.hinfsyn` with ``gamma=1`` (verified closed loop).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SynthesisError
from .dk_iteration import Candidate, IterationOptions, IterationProblem
from .dscale_fit import ScaledPlant, ScalingFit
from .hinfsyn import _LEVEL_SLACK, _Parts, _try_level, hinfsyn

__all__ = ["dgk_step"]

_STEP = 1.25          # bracketing factor on beta
_MAX_STEPS = 12       # bracketing steps in either direction
_MARGIN = 1.01        # first trial: the previous controller's fitted level times this


def _feasible(plant: ScaledPlant, beta: float, nmeas: int, ncon: int) -> bool:
    """An admissible controller with ``||F_l(P_DG(beta), K)||_inf < 1`` exists."""
    Ps = plant.at(beta)
    parts = _Parts(*(np.asarray(m, dtype=float) for m in (Ps.A, Ps.B, Ps.C, Ps.D)), nmeas,
                   ncon)
    return _try_level(parts, 1.0, _LEVEL_SLACK) is not None


def _bracket(test, start: float) -> tuple[float, float]:
    """(infeasible lo, feasible hi) around the optimal level, from ``start``."""
    hi = start
    for _ in range(_MAX_STEPS):
        if test(hi):
            break
        hi *= _STEP
    else:
        raise SynthesisError(f"no admissible controller for the D,G-scaled problem up to "
                             f"beta = {hi:.4g}; the scalings are probably poorly fitted")
    lo = hi / _STEP
    for _ in range(_MAX_STEPS):
        if not test(lo):
            return lo, hi
        hi, lo = lo, lo / _STEP
    return 0.0, hi


def dgk_step(plant: ScaledPlant, best: Candidate, fit: ScalingFit, problem: IterationProblem,
             options: IterationOptions):
    """D,G-K K-step: the smallest ``beta`` (to ``gamma_tol``) with an admissible controller
    for ``P_DG(beta)`` and that controller. Returns ``(K, beta)``."""
    def test(beta):
        return _feasible(plant, beta, problem.nmeas, problem.ncon)

    start = best.mu_peak * max(fit.peak, 1.0) * _MARGIN
    lo, hi = _bracket(test, start)
    while lo > 0 and hi > (1.0 + options.gamma_tol) * lo:
        mid = math.sqrt(lo * hi)
        if test(mid):
            hi = mid
        else:
            lo = mid
    K, _, _, _ = hinfsyn(plant.at(hi), problem.nmeas, problem.ncon, gamma=1.0,
                         check_assumptions=False)
    return K, hi
