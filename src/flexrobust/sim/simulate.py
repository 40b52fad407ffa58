"""Sampled-data closed-loop simulation: a continuous plant under a discrete controller.

At every sample instant ``t_k = k dt`` (``k = 0 .. N-1``, ``N = floor(t_final/dt) + 1``)::

    measurement:  y_k = h(x_k, u_held) -> output delay (whole samples) -> quantisation
                  -> + Gaussian noise                                       = y_measured_k
    controller:   u_k = step(t_k, y_measured_k, r_k)
    actuation:    u_k -> saturation -> input delay (whole samples)          = u_applied_k
    plant:        x_(k+1) = advance^substeps(x_k, u_applied_k + d_k, dt/substeps)   (ZOH)

This is the loop of the documents' experiments: 001 (1 kHz, two-sample input delay, encoder
quantisation ~1e-5 rad, torque limits 60/30/15 N m), 002 (3.536 ms sampling, encoder counts),
003 (1 ms, +-10 V voltage saturation). Before the first sample the delay lines hold the input 0
and the initial output ``h(x_0, 0)`` (the plant at rest); ``u_held`` is the plant input of the
previous period (0 at ``k = 0``), so the measurement is causal also for plants whose output
depends on the input. Quantisation rounds to the nearest multiple of the step (mid-tread).

Integration between samples is the plant's own fixed-step :meth:`Plant.advance` (RK4 by default;
plants with friction or hysteresis handle the discontinuities inside it), ``substeps`` steps per
sample. Divergence (a non-finite state, or a state norm above ``divergence_limit``) stops the
run with a :class:`~flexrobust.errors.SimulationError` that gives the time, the batch member and
the state; the exception carries them as attributes ``time``, ``state``, ``index``.

Speed: the sample loop allocates nothing per sample beyond what the plant and the controller
return; the records and the references are allocated or computed once (large records as
memory maps, see ``_record_array``), the noise in blocks of samples. Its overhead
is measured in ``bench/bench_sim_overhead.py``. Batched runs (``x0`` with leading batch axes)
advance all members in the same calls, so the overhead is shared.
"""

from __future__ import annotations

import math
import mmap
from typing import NamedTuple

import numpy as np

from ..errors import DimensionError, InputError, SimulationError
from .controller import as_controller
from .plant import Plant
from .result import SimulationResult
from .signals import sample_signal, sample_times

__all__ = ["simulate"]


def _whole_samples(value, name: str) -> int:
    """A delay given in samples; non-integer or negative delays are refused."""
    if (isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating))
            or not np.isfinite(value)):
        raise InputError(f"{name} must be a whole number of samples; got {value!r}")
    if value < 0 or float(value) != math.floor(value):
        raise InputError(f"{name} must be a whole, non-negative number of samples (delays that "
                         f"are not whole samples need a Pade or Thiran model of the plant); "
                         f"got {value!r}")
    return int(value)


def _positive_int(value, name: str) -> int:
    if (isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating))
            or int(value) != value or value < 1):
        raise InputError(f"{name} must be a positive integer; got {value!r}")
    return int(value)


def _per_channel(value, n: int, name: str, *, strictly_positive: bool,
                 allow_inf: bool = False) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1 or arr.size not in (1, n):
        raise DimensionError(f"{name} must be a number or one value per channel ({n}); got "
                             f"shape {arr.shape}")
    arr = np.broadcast_to(arr, (n,)).copy()
    low_ok = arr > 0.0 if strictly_positive else arr >= 0.0
    admissible = np.isfinite(arr) | (allow_inf & (arr == np.inf))
    if not (np.all(admissible) and np.all(low_ok)):
        kind = "positive" if strictly_positive else "non-negative"
        kind += " (np.inf for no limit)" if allow_inf else " and finite"
        raise InputError(f"{name} must be {kind} per channel; got {value!r}")
    return arr


def _saturation_bounds(saturation, nu: int):
    """``(lower, upper)`` arrays from symmetric limits ``(nu,)`` or explicit ``(2, nu)``."""
    arr = np.asarray(saturation, dtype=float)
    if arr.ndim == 2:
        if arr.shape != (2, nu):
            raise DimensionError(f"asymmetric saturation must have shape (2, nu) = (2, {nu}) "
                                 f"(rows lower, upper); got {arr.shape}")
        lower, upper = arr[0].copy(), arr[1].copy()
        if np.any(np.isnan(arr)) or not np.all(lower < upper):
            raise InputError(f"saturation needs lower < upper per input; got {saturation!r}")
        return lower, upper
    upper = _per_channel(arr, nu, "saturation limit (symmetric; for asymmetric bounds pass an "
                         "array (2, nu) of lower and upper bounds)", strictly_positive=True,
                         allow_inf=True)
    return -upper, upper


class _Measurement:
    """Quantisation and noise of the measurement path (pre-computed parameters)."""

    #: samples of noise drawn at once (drawing in blocks gives the same stream as one draw)
    noise_block = 1024

    def __init__(self, quantization, noise_std, seed, shape, ny):
        self.step = None
        if quantization is not None:
            step = _per_channel(quantization, ny, "quantization step", strictly_positive=False)
            if np.any(step > 0.0):
                self.step = step
                self.inverse = np.divide(1.0, step, out=np.zeros(ny), where=step > 0.0)
                self.all_quantised = bool(np.all(step > 0.0))
                self.quantised = step > 0.0
        self.noise_std = None
        if noise_std is not None:
            std = _per_channel(noise_std, ny, "noise_std", strictly_positive=False)
            if np.any(std > 0.0):
                self.noise_std = std
                self._rng = np.random.default_rng(seed)
                self._block_shape = (self.noise_block,) + shape

    def draw_noise(self) -> np.ndarray:
        """The next block of measurement noise, ``(noise_block,) + batch + (ny,)``."""
        return self._rng.standard_normal(self._block_shape) * self.noise_std

    def quantise(self, y):
        levels = y * self.inverse
        np.rint(levels, out=levels)
        levels *= self.step
        return levels if self.all_quantised else np.where(self.quantised, levels, y)


def _initial_state(plant: Plant, x0) -> np.ndarray:
    x = np.array(plant.initial_state() if x0 is None else x0, dtype=float)
    if x.ndim == 0 or x.shape[-1] != plant.nx:
        raise DimensionError(f"x0 must have shape (..., nx) with nx = {plant.nx} "
                             f"({', '.join(plant.state_names)}); got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise InputError("x0 contains NaN or inf; give a finite initial state")
    return x


def _divergence(t, x_before, x_after, u, limit) -> SimulationError:
    batch = x_after.shape[:-1]
    flat = x_after.reshape(-1, x_after.shape[-1])
    bad = ~(np.all(np.isfinite(flat), axis=1) & (np.linalg.norm(flat, axis=1) < limit))
    i = int(np.flatnonzero(bad)[0]) if bad.any() else 0
    index = np.unravel_index(i, batch) if batch else ()
    where = f" (batch member {tuple(int(j) for j in index)})" if batch else ""
    before = x_before.reshape(flat.shape)[i]
    u_i = np.broadcast_to(u, batch + u.shape[-1:]).reshape(-1, u.shape[-1])[i] if u.size else u
    err = SimulationError(
        f"the simulation diverged at t = {t:.6g} s{where}: state {flat[i]} (non-finite or norm "
        f"above {limit:g}); state one sample earlier {before}, plant input {u_i}. Reduce the "
        "step (substeps), check the controller gains and the plant parameters")
    err.time, err.state, err.index = t, flat[i].copy(), index
    return err


#: records of at least this many bytes are anonymous memory maps (numpy's threshold for its
#: huge-page advice, 4 MiB)
_MAPPED_RECORD_BYTES = 1 << 22


def _record_array(shape) -> np.ndarray:
    """An uninitialised float array for the records of a run.

    numpy advises the kernel to back allocations of 4 MiB and more by transparent huge pages
    (``madvise(MADV_HUGEPAGE)``); under Linux's default huge-page defragmentation setting
    (``madvise``) the first write to such memory may stall on memory compaction. The records are
    written once, sample by sample, where huge pages bring nothing, so large ones are private
    anonymous memory maps without that advice. Measured with the 256-member batch of
    ``bench/bench_fjr_sim.py`` (five records, 130 kB per sample): 305 us per sample with numpy's
    allocation against 55 us, a quarter of that run's wall time. The pages are populated when
    mapped (``MAP_POPULATE``) rather than faulted in one by one by the first write to each:
    for the same batch (RK3, 2 s, 254 MB of records) 0.10 s up front instead of 0.13 s of
    faults inside the loop (cProfile, the loop's own time fell from 0.159 to 0.026 s)."""
    nbytes = 8 * math.prod(shape)
    if nbytes < _MAPPED_RECORD_BYTES or not hasattr(mmap, "MAP_ANONYMOUS"):
        return np.empty(shape)
    buffer = mmap.mmap(-1, nbytes, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS
                           | getattr(mmap, "MAP_POPULATE", 0))
    return np.frombuffer(buffer, dtype=float).reshape(shape)


class _LoopConfig(NamedTuple):
    """Validated options of one run."""

    substeps: int
    input_delay: int
    output_delay: int
    record_every: int
    lower: np.ndarray | None
    upper: np.ndarray | None
    measurement: _Measurement
    divergence_limit: float


def _check_first_sample(y, u, batch, ny, nu):
    if np.shape(y) != batch + (ny,):
        raise DimensionError(f"plant.outputs returned shape {np.shape(y)}; expected "
                             f"{batch + (ny,)} (batch + (ny,))")
    shape = np.shape(u)
    fits = shape[-1:] == (nu,) or (shape == () and nu == 1)
    if not fits or np.broadcast_shapes(shape, batch + (nu,)) != batch + (nu,):
        raise DimensionError(f"the controller returned shape {shape}; expected (nu,) = ({nu},) "
                             f"or {batch + (nu,)} (batch + (nu,)), or a number when nu == 1")


def _run(plant, ctrl, t, dt, x, r, d, cfg):
    """The sample loop; returns the records ``(x, y, y_measured, u, u_applied)``.

    Deliberately one function (longer than the house limit): every name used per sample is a
    local variable, which is what keeps the per-sample overhead small."""
    n, every, batch = t.size, cfg.record_every, x.shape[:-1]
    nx, ny, nu = plant.nx, plant.ny, plant.nu
    n_rec = (n - 1) // every + 1
    X = _record_array((n_rec,) + batch + (nx,))
    Y, YM = _record_array((n_rec,) + batch + (ny,)), _record_array((n_rec,) + batch + (ny,))
    U, UA = _record_array((n_rec,) + batch + (nu,)), _record_array((n_rec,) + batch + (nu,))
    outputs, advance, step = plant.outputs, plant.advance, ctrl.step
    substeps, h, limit2 = cfg.substeps, dt / cfg.substeps, cfg.divergence_limit ** 2
    lower, upper = cfg.lower, cfg.upper
    u_cmd = np.zeros(batch + (nu,))
    u_sat = u_cmd if lower is None else np.zeros(batch + (nu,))
    u_held = np.zeros(batch + (nu,))                  # plant input of the previous period
    dy, du = cfg.output_delay + 1, cfg.input_delay + 1  # delay-line lengths
    y_line = np.empty((dy,) + batch + (ny,))
    y_line[...] = outputs(x, u_held)                  # at rest before t = 0
    u_line = np.zeros((du,) + batch + (nu,))
    quantise = cfg.measurement.quantise if cfg.measurement.step is not None else None
    noisy = cfg.measurement.noise_std is not None
    draw_noise, block = cfg.measurement.draw_noise, cfg.measurement.noise_block
    copy_needed = dy > 1 and quantise is None and not noisy
    ctrl.reset()
    last = n - 1
    for k, tk in enumerate(t.tolist()):
        y_true = outputs(x, u_held)
        y = y_true
        if dy > 1:
            y_line[k % dy] = y_true
            y = y_line[(k + 1) % dy]
        if quantise is not None:
            y = quantise(y)
        if noisy:
            i = k % block
            if i == 0:
                noise = draw_noise()
            y = y + noise[i]
        if copy_needed:
            y = y.copy()
        u = step(tk, y, r[k])
        if k == 0:
            _check_first_sample(y_true, u, batch, ny, nu)
        u_cmd[...] = u
        if lower is not None:
            np.minimum(u_cmd, upper, out=u_sat)
            np.maximum(u_sat, lower, out=u_sat)
        if du > 1:
            u_line[k % du] = u_sat
            u_app = u_line[(k + 1) % du]
        else:
            u_app = u_sat
        if k % every == 0:
            j = k // every
            X[j], Y[j], YM[j], U[j], UA[j] = x, y_true, y, u_cmd, u_app
        u_held = u_app if d is None else u_app + d[k]
        if k == last:
            break
        x_prev = x
        for _ in range(substeps):
            x = advance(x, u_held, h)
        if k == 0 and np.shape(x) != batch + (nx,):
            raise DimensionError(f"plant.advance returned shape {np.shape(x)}; expected "
                                 f"{batch + (nx,)} (batch + (nx,))")
        x_flat = x.ravel()
        if not x_flat.dot(x_flat) < limit2:
            raise _divergence(tk + dt, x_prev, np.asarray(x), u_held, cfg.divergence_limit)
    return X, Y, YM, U, UA


def _result(plant, t, r, d, every, dt, records) -> SimulationResult:
    X, Y, YM, U, UA = records
    d_rec = None if d is None else d[::every].copy()
    if plant.direct_feedthrough:
        # output at t_k with the input applied from t_k on (the loop measured with the held one)
        u_in = UA if d_rec is None else UA + d_rec.reshape(
            (d_rec.shape[0],) + (1,) * (UA.ndim - 2) + d_rec.shape[1:])
        Y = np.asarray(plant.outputs(X, u_in), dtype=float)
    return SimulationResult(t=t[::every].copy(), x=X, y=Y, y_measured=YM, u=U, u_applied=UA,
                            r=r[::every].copy(), d=d_rec, dt=dt * every,
                            state_names=tuple(plant.state_names),
                            input_names=tuple(plant.input_names),
                            output_names=tuple(plant.output_names))


def simulate(plant: Plant, controller, t_final: float, dt: float, *, reference=None, x0=None,
             substeps: int = 1, input_delay: int = 0, output_delay: int = 0,
             quantization=None, saturation=None, noise_std=None, seed=None, disturbance=None,
             record_every: int = 1, divergence_limit: float = 1e10) -> SimulationResult:
    """Closed-loop simulation of ``plant`` under a discrete ``controller`` (module docstring).

    Parameters
    ----------
    plant : Plant
        The continuous plant; advanced by ``plant.advance(x, u, dt / substeps)``.
    controller : object, callable or control.StateSpace
        ``step(t, y_measured, r) -> u`` object (``reset()`` is called first), a callable
        ``f(t, y_measured, r)``, or a discrete python-control system (its input is ``r - y`` or
        ``[r; y]``; see :mod:`flexrobust.sim.controller`). ``y_measured`` has shape
        ``batch + (ny,)`` and ``r`` shape ``(nr,)``; the simulator never modifies them after
        the call, so a controller may keep them. ``u`` has shape ``(nu,)`` or
        ``batch + (nu,)`` (a number when ``nu == 1``); it is copied, so the controller may
        reuse its output array.
    t_final, dt : float
        Final time and controller sample period (s).
    reference : float, array, trajectory or callable, optional
        Reference at the samples (see :func:`flexrobust.sim.signals.sample_signal`); its
        channels ``nr`` are those of the signal (a number is repeated on ``ny`` channels);
        zeros of ``ny`` channels when omitted.
    x0 : array_like (..., nx), optional
        Initial state; leading axes are batch axes. ``plant.initial_state()`` when omitted.
    substeps : int
        Fixed integration steps per sample.
    input_delay, output_delay : int
        Delays in whole samples (001: ``input_delay=2`` at 1 kHz).
    quantization : float or array (ny,), optional
        Quantisation step per output (0 leaves that output unquantised).
    saturation : float, array (nu,) or array (2, nu), optional
        Symmetric limits per input, or rows of lower and upper bounds. The commanded input is
        recorded in ``u``, the saturated and delayed one in ``u_applied``.
    noise_std : float or array (ny,), optional
        Standard deviation of white Gaussian measurement noise per output; the noise of sample
        ``k`` is row ``k`` of ``default_rng(seed).standard_normal((N,) + batch + (ny,)) * std``.
    seed : int or numpy.random.Generator, optional
        Seed of the noise.
    disturbance : float, array, trajectory or callable, optional
        Input disturbance (``nu`` channels, sampled and held) added at the plant input.
    record_every : int
        Record every ``record_every``-th sample; the loop still runs at ``dt``. The records take
        ``N / record_every * nb * (nx + 2 ny + 2 nu)`` floats for a batch of ``nb``, so long
        batched runs want a larger value.
    divergence_limit : float
        Largest admissible norm of the (whole, batched) state.

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError, DimensionError
        Bad arguments (non-whole delays, NaN in a reference, wrong shapes).
    SimulationError
        The state became non-finite or exceeded ``divergence_limit``.

    Examples
    --------
    >>> import control as ct
    >>> from flexrobust.sim.linear import LinearPlant
    >>> plant = LinearPlant(ct.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[0]]))  # 1/s^2
    >>> K = ct.c2d(ct.tf([40.0, 400.0], [0.01, 1.0]), 1e-3, "tustin")    # lead, Tustin (000)
    >>> res = simulate(plant, K, 3.0, 1e-3, reference=1.0, saturation=50.0)
    >>> round(float(res.y[-1, 0]), 3), bool(np.all(np.abs(res.u_applied) <= 50.0))
    (1.0, True)
    """
    if not isinstance(plant, Plant):
        raise InputError(f"plant must be a flexrobust.sim.Plant; got {type(plant).__name__}")
    t = sample_times(t_final, dt)
    dt = float(dt)
    x = _initial_state(plant, x0)
    batch = x.shape[:-1]
    ny, nu = plant.ny, plant.nu
    r = sample_signal(0.0 if reference is None else reference, t, ny, "reference",
                      infer_channels=True)
    d = None if disturbance is None else sample_signal(disturbance, t, nu, "disturbance")
    lower, upper = (None, None) if saturation is None else _saturation_bounds(saturation, nu)
    config = _LoopConfig(
        substeps=_positive_int(substeps, "substeps"),
        input_delay=_whole_samples(input_delay, "input_delay"),
        output_delay=_whole_samples(output_delay, "output_delay"),
        record_every=_positive_int(record_every, "record_every"),
        lower=lower, upper=upper,
        measurement=_Measurement(quantization, noise_std, seed, batch + (ny,), ny),
        divergence_limit=float(divergence_limit))
    ctrl = as_controller(controller, dt, ny=ny, nu=nu, nr=r.shape[1], batch_shape=batch)
    records = _run(plant, ctrl, t, dt, x, r, d, config)
    return _result(plant, t, r, d, config.record_every, dt, records)
