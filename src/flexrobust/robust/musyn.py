"""mu-synthesis: ``musyn(P, nmeas, ncon, blocks)`` by D-K iteration (complex blocks) or
D,G-K iteration (mixed real/complex blocks), with a recomputed certificate.

The design step of 000 (torque loop ``K_mu``, mu peak 0.8 against 1.3 for the H-infinity
design) and 001 (sec. III: robust performance iff ``sup_w mu(H(jw)) < 1``, eqs. (14)-(16);
"mu-synthesis by D-K iteration"). Signal convention (as :func:`flexrobust.hinfsyn` and
:mod:`.interconnections`): P has inputs ``[q; w; u]`` and outputs ``[p; z; y]`` -- the
uncertainty channels first, then performance, then controls and measurements; ``blocks`` lists
the uncertainty blocks in channel order and (for robust performance) one full complex
performance block ``n_w x n_z`` last. ``mu < 1`` on the whole structure is robust
performance.

Orchestration (each step in its own module):

1. :func:`.dk_iteration.iterate` -- the loop, the stopping rules and the history;
2. :mod:`.dscale_fit` -- per-frequency scalings, their stable rational fits of automatically
   chosen order and the scaled plant (the D,G-K derivation is there);
3. K-step: :func:`.dk_iteration.dk_step` (complex) or :func:`.dgk_iteration.dgk_step`
   (real blocks);
4. the certificate (here): the mu upper bound of the final closed loop recomputed from
   scratch on a dense grid (the closed loop's own :func:`~flexrobust.lti.grids.frequency_grid`,
   which resolves its lightly damped modes, merged with the iteration grid), its peaks refined
   locally, and the values at zero and infinite frequency (D feedthrough);
5. :mod:`.controller_reduction` -- reduction with the mu re-check (:meth:`MusynResult.reduce`).

Discrete-time plants are solved in their Tustin continuous equivalent (which preserves
stability, norms and mu on the warped frequency axis) and the controller is mapped back.
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass, field

import control as ct
import numpy as np

from ..errors import DimensionError, InputError, NumericalWarning
from ..lti.discretize import as_statespace, c2d, d2c
from ..lti.freqresp import as_omega, freqresp
from ..lti.grids import frequency_grid, natural_frequencies
from ..uncertain.blocks import Block, BlockStructure, as_block_structure
from ..uncertain.system import UncertainSystem
from .controller_reduction import ReducedController, reduce_controller
from .dgk_iteration import dgk_step
from .dk_iteration import (IterationOptions, IterationProblem, MusynIteration, dk_step,
                           dc_gain, iterate, relaxed_structure)
from .frequency_sweep import Sweep, refine_peaks
from .hinfsyn import _check_partition
from .interconnections import lower_lft
from .mussv import MuResult, mussv

__all__ = ["musyn", "MusynResult", "MusynIteration"]

log = logging.getLogger("flexrobust.robust.musyn")

_METHODS = ("auto", "dk", "dgk")
_GRID_POINTS = 100          # default iteration grid (plus refinement at light modes)
_ORIGIN = 1e-8              # modes below this fraction of the fastest count as at s = 0


@dataclass(frozen=True)
class MusynResult:
    """Result of :func:`musyn`.

    Attributes
    ----------
    K : StateSpace
        The controller, ``u = K y`` (positive feedback, as :func:`flexrobust.hinfsyn`), in P's
        time base.
    CL : StateSpace
        ``F_l(P, K)`` from ``[q; w]`` to ``[p; z]``.
    mu_peak : float
        The certificate: peak of the mu upper bound of ``CL`` on the dense grid, its local
        refinement, zero and infinite frequency (computed independently of the iteration).
        ``mu_peak < 1``: robust performance (and stability) for the normalised uncertainty.
    mu : MuResult
        The certificate's bounds on the dense grid (upper and lower bound, scalings).
    history : tuple of MusynIteration
        Every iteration (accepted or not).
    blocks : BlockStructure
        The structure analysed (uncertainty blocks, then the performance block).
    omega : ndarray
        The iteration grid (rad/s).
    method : str
        ``"dk"`` or ``"dgk"``.
    stop_reason : str
        Why the iteration stopped.
    P : StateSpace
        The generalised plant (for an uncertain system: its LFT).
    nmeas, ncon : int
    """

    K: ct.StateSpace
    CL: ct.StateSpace
    mu_peak: float
    mu: MuResult = field(repr=False)
    history: tuple = field(repr=False)
    blocks: BlockStructure
    omega: np.ndarray = field(repr=False)
    method: str
    stop_reason: str
    P: ct.StateSpace = field(repr=False)
    nmeas: int
    ncon: int

    @property
    def best_iteration(self) -> MusynIteration:
        """The history entry of the returned controller."""
        return [it for it in self.history if it.accepted][-1]

    @property
    def gamma(self) -> float:
        """Level of the K-step of the returned controller (see :class:`MusynIteration`)."""
        return self.best_iteration.gamma

    def reduce(self, order: int | None = None, *, method: str = "ncfmr",
               tol: float = 0.05) -> ReducedController:
        """Reduce the controller (``order``, or the smallest order whose certified mu peak
        stays within ``(1 + tol)`` of :attr:`mu_peak`) and re-check robust performance; see
        :func:`flexrobust.robust.controller_reduction.reduce_controller`."""
        return reduce_controller(self, order, method=method, tol=tol)

    def discretize(self, dt: float, method: str = "tustin", prewarp=None) -> ct.StateSpace:
        """The controller discretised with sample time ``dt`` (:func:`flexrobust.c2d`:
        Tustin, optionally prewarped, or ZOH), as 000 implements its controllers."""
        if self.K.dt not in (None, 0):
            raise InputError(f"the controller is already discrete (dt = {self.K.dt})")
        return c2d(self.K, dt, method, prewarp)


# ---------------------------------------------------------------------------------------------
# input handling
# ---------------------------------------------------------------------------------------------

def _from_uncertain(usys: UncertainSystem, nmeas, ncon, blocks):
    """(P, blocks) of an uncertain plant: its LFT and its blocks plus one full performance
    block from the external inputs (without u) to the external outputs (without y)."""
    if not usys.elements:
        raise InputError("the uncertain system has no uncertain elements; use hinfsyn for a "
                         "plant without uncertainty")
    for name, v, n, what in (("nmeas", nmeas, usys.noutputs, "outputs"),
                             ("ncon", ncon, usys.ninputs, "inputs")):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v < n:
            raise DimensionError(f"{name} = {v!r} but the uncertain plant has {n} {what}: it "
                                 f"needs performance {what} before the {name} last ones "
                                 f"(1 <= {name} < {n})")
    lftd = usys.to_lft()
    n_w, n_z = usys.ninputs - ncon, usys.noutputs - nmeas
    structure = BlockStructure([*lftd.blocks, Block("full", n_w, n_z)])
    if blocks is not None and tuple(as_block_structure(blocks)) != tuple(structure):
        raise InputError(f"blocks {as_block_structure(blocks).to_matlab().tolist()} do not "
                         f"match the uncertain plant's structure "
                         f"{structure.to_matlab().tolist()} (its elements, then the "
                         "performance block); leave blocks out for an uncertain plant")
    return lftd.M, structure


def _plant_and_blocks(P, nmeas, ncon, blocks):
    if isinstance(P, UncertainSystem):
        P, structure = _from_uncertain(P, nmeas, ncon, blocks)
    else:
        if blocks is None:
            raise InputError("blocks are required for a generalised plant: the uncertainty "
                             "blocks in channel order, then the performance block (e.g. "
                             "[[1, 1], [1, 1], [2, 2]])")
        P = as_statespace(P, name="P")
        structure = as_block_structure(blocks)
    nmeas, ncon = _check_partition(P, nmeas, ncon)
    need = (P.noutputs - nmeas, P.ninputs - ncon)
    if structure.m_shape != need:
        raise DimensionError(
            f"the block structure {structure.to_matlab().tolist()} needs a closed loop with "
            f"{structure.m_shape[0]} outputs and {structure.m_shape[1]} inputs (sums of block "
            f"columns and rows), but P without its {nmeas} measurement(s) and {ncon} "
            f"control(s) has {need[0]} outputs [p; z] and {need[1]} inputs [q; w]; list one "
            "block per uncertainty channel group plus the performance block")
    return P, structure, nmeas, ncon


def _check_int(name, v, lo):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
        raise InputError(f"{name} must be an integer >= {lo}; got {v!r}")
    return int(v)


def _check_real(name, v, lo, hi, *, closed_lo=False):
    ok = isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) and \
        math.isfinite(v) and (lo <= v if closed_lo else lo < v) and v < hi
    if not ok:
        raise InputError(f"{name} must be a number in {'[' if closed_lo else '('}{lo:g}, "
                         f"{hi:g}); got {v!r}")
    return float(v)


def _options(max_iter, max_order, max_g_order, fit_tol, mu_tol, patience, target, gamma_tol,
             overrelax) -> IterationOptions:
    return IterationOptions(
        max_iter=_check_int("max_iter", max_iter, 0),
        max_order=_check_int("max_order", max_order, 0),
        max_g_order=_check_int("max_g_order", max_g_order, 0),
        fit_tol=_check_real("fit_tol", fit_tol, 0.0, 1.0),
        mu_tol=_check_real("mu_tol", mu_tol, 0.0, 1.0, closed_lo=True),
        patience=_check_int("patience", patience, 1),
        target=_check_real("target", target, 0.0, math.inf, closed_lo=True),
        gamma_tol=_check_real("gamma_tol", gamma_tol, 0.0, 0.1),
        overrelax=_check_real("overrelax", overrelax, 0.0, 4.0, closed_lo=True))


def _iteration_structure(structure: BlockStructure, method: str) -> BlockStructure:
    """With ``method="dk"`` real blocks are treated as complex (classical D-K)."""
    return structure if method == "dgk" else relaxed_structure(structure)


def _default_grid(P: ct.StateSpace) -> np.ndarray:
    """frequency_grid of P over two decades below its slowest and one above its fastest
    mode; poles numerically at the origin (rigid-body modes, below 1e-8 of the fastest) do
    not set the range."""
    wn, _ = natural_frequencies(P)
    wn = wn[wn > _ORIGIN * (np.max(wn) if wn.size else 0.0)]
    if wn.size == 0:
        return frequency_grid(P, n_points=_GRID_POINTS)
    return frequency_grid(P, n_points=_GRID_POINTS, wmin=float(wn.min()) / 100.0,
                          wmax=float(wn.max()) * 10.0)


def _grid(P: ct.StateSpace, omega, dt: float) -> np.ndarray:
    """The iteration grid in the continuous (Tustin) frequencies of the working plant."""
    w = _default_grid(P) if omega is None else as_omega(omega)
    if np.any(w <= 0):
        raise InputError("omega must contain positive frequencies only (rad/s)")
    if dt:
        if np.any(w * dt >= np.pi):
            raise InputError(f"omega must lie below the Nyquist frequency pi/dt = "
                             f"{np.pi / dt:g} rad/s of the discrete plant")
        w = 2.0 / dt * np.tan(w * dt / 2.0)
    return w


# ---------------------------------------------------------------------------------------------
# certificate
# ---------------------------------------------------------------------------------------------

def _certificate(CL: ct.StateSpace, structure: BlockStructure, omega: np.ndarray,
                 points: int) -> tuple[MuResult, float]:
    """mu of the final closed loop on a dense grid from scratch, peaks refined, plus the
    values at zero and infinite frequency; returns (MuResult on the merged grid, certified peak)."""
    dt = 0.0 if CL.dt in (None, 0) else float(CL.dt)
    base = frequency_grid(CL, n_points=points, wmin=float(omega[0]) / 10.0,
                          wmax=float(omega[-1]) * 10.0 if not dt else None)
    if dt:
        omega = 2.0 / dt * np.arctan(omega * dt / 2.0)     # back to discrete frequencies
    grid = np.unique(np.concatenate([base, omega[omega < (np.pi / dt if dt else np.inf)]]))

    def evaluate(w):
        # locates the peaks only: the certificate below solves every point again, and warns
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NumericalWarning)
            return {"upper": np.atleast_1d(mussv(freqresp(CL, w), structure, w,
                                                 lower=False).upper)}

    sweep = refine_peaks(evaluate, Sweep(grid, evaluate(grid)), ("upper",), n_peaks=3)
    mu = mussv(freqresp(CL, sweep.omega), structure, sweep.omega)
    peak = mu.peak_upper
    if not dt:
        peak = max(peak, float(mussv(dc_gain(CL), structure, lower=False).upper))
        if np.any(np.asarray(CL.D)):
            peak = max(peak, float(mussv(np.asarray(CL.D, dtype=complex), structure,
                                         lower=False).upper))
    return mu, float(peak)


# ---------------------------------------------------------------------------------------------
# public entry point
# ---------------------------------------------------------------------------------------------

def musyn(P, nmeas: int, ncon: int, blocks=None, omega=None, *, method: str = "auto",
          max_iter: int = 10, max_order: int = 5, max_g_order: int = 4, fit_tol: float = 0.01,
          mu_tol: float = 1e-3, patience: int = 2, target: float = 0.0,
          gamma_tol: float = 1e-3, overrelax: float = 1.0,
          certificate_points: int = 300) -> MusynResult:
    """mu-synthesis by D-K iteration (complex blocks) or D,G-K iteration (real blocks).

    Parameters
    ----------
    P : StateSpace, TransferFunction or UncertainSystem
        Generalised plant with inputs ``[q; w; u]`` and outputs ``[p; z; y]`` (uncertainty
        channels, performance, controls/measurements), continuous or discrete; or an
        uncertain plant with inputs ``[w; u]`` and outputs ``[z; y]``, whose structure is
        its uncertainty blocks plus one full performance block ``n_w x n_z``.
    nmeas, ncon : int
        Number of measurements y (last outputs) and controls u (last inputs).
    blocks : block description, optional
        The structure (MATLAB style ``[[1, 1], [-1, 0], [2, 3]]`` or a BlockStructure):
        uncertainty blocks in channel order, then the performance block. Required for a
        generalised plant; derived for an uncertain plant.
    omega : array_like, optional
        Iteration grid (rad/s); default: :func:`~flexrobust.lti.grids.frequency_grid` of P
        with 100 points (refined at lightly damped modes).
    method : {"auto", "dk", "dgk"}
        ``"dk"``: D-K iteration, real blocks treated as complex in the iteration (the
        certificate is computed for the true structure); ``"dgk"``: D,G-K iteration;
        ``"auto"``: D,G-K if the structure has real blocks.
    max_iter : int
        Iterations after the initial H-infinity design.
    max_order, max_g_order : int
        Caps on the fit orders of the D and G scalings (chosen automatically per iteration:
        the smallest order whose scalings certify, at every frequency, a level within
        ``fit_tol`` of the one the per-frequency scalings certify).
    fit_tol : float
        Admissible fit error, relative to the current mu peak.
    mu_tol, patience : float, int
        Stop when the best mu peak improved by less than ``mu_tol`` (relative) over the last
        ``patience`` iterations.
    target : float
        Stop as soon as the mu peak is at most this (0: never).
    gamma_tol : float
        Relative tolerance of every K-step (H-infinity level or D,G-K level).
    overrelax : float
        Over-relaxation of the D targets without real blocks (0 switches it off; after a
        rejected step the next one is a plain D-K step).
    certificate_points : int
        Base points of the dense certificate grid.

    Returns
    -------
    MusynResult
        ``.K``, ``.CL``, ``.mu_peak`` (the certificate), ``.mu``, ``.history``, ...

    Raises
    ------
    DimensionError
        Wrong nmeas/ncon, or blocks that do not match P's uncertainty and performance
        channels (the message gives both sizes).
    AssumptionError
        A standard H-infinity assumption fails for P (the message names it and the remedy);
        :class:`~flexrobust.robust.hinfsyn.NoStabilisingControllerError` when no controller
        stabilises P (e.g. an unstable weight on an exogenous signal).
    InputError
        Bad options, an improper plant, an uncertain plant without uncertainty.

    Examples
    --------
    >>> import control as ct, flexrobust as fr
    >>> G = ct.tf([1], [1, 1])
    >>> gp = fr.robust_performance_plant(G, 0.2, ct.tf([0.5, 1], [1, 0.01]), 0.1)
    >>> res = fr.musyn(gp.P, gp.nmeas, gp.ncon, gp.blocks, max_iter=2)
    >>> res.mu_peak < res.history[0].mu_peak + 1e-9
    True
    """
    if method not in _METHODS:
        raise InputError(f"method must be one of {_METHODS}; got {method!r}")
    options = _options(max_iter, max_order, max_g_order, fit_tol, mu_tol, patience, target,
                       gamma_tol, overrelax)
    points = _check_int("certificate_points", certificate_points, 10)
    P, structure, nmeas, ncon = _plant_and_blocks(P, nmeas, ncon, blocks)
    dt = 0.0 if P.dt in (None, 0) else float(P.dt)
    Pc = d2c(P) if dt else P
    kind = ("dgk" if structure.has_real else "dk") if method == "auto" else method
    problem = IterationProblem(Pc, nmeas, ncon, _iteration_structure(structure, kind),
                               _grid(Pc, omega, dt))
    best, history, reason = iterate(problem, options, dgk_step if kind == "dgk" and
                                    structure.has_real else dk_step)
    K = c2d(best.K, dt, "tustin") if dt else best.K
    CL = lower_lft(P, K)
    mu, peak = _certificate(CL, structure, problem.omega, points)
    log.info("musyn: certified mu peak %.5g (iteration grid: %.5g)", peak, best.mu_peak)
    return MusynResult(K, CL, peak, mu, history, structure, problem.omega, kind, reason, P,
                       nmeas, ncon)
