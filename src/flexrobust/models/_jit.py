"""The numba decorator of the models' hot, non-allocating kernels.

Right-hand sides, guards, drive torques and the rigid-body passes run millions of times per
simulated minute. Compiled with numba's default runtime, every array passed between jitted
functions (or viewed by a slice) is reference-counted with atomic increments and decrements;
in these small kernels that bookkeeping took about two thirds of the run time (measured: 160
vs 70 ns for one harmonic-drive right-hand side). The kernels never allocate, so they are
compiled without the runtime (numba's ``_nrt=False`` option) and borrow the arrays of their
caller, which owns them for the duration of the call. numba is pinned below 0.69 in
``pyproject.toml``; the option has been stable since numba 0.40.

Caching (``cache=True``): numba keys a cached function on its own source file only, so after
editing a kernel that others call from another module (the drive kernels of
``harmonic_drive`` inside the robot's right-hand side), delete the ``__pycache__/*.nb[ic]``
files of ``flexrobust/models`` before running; installed copies are not affected.
"""

from __future__ import annotations

import numba as nb

__all__ = ["kernel"]


def kernel(*signature, inline: bool = False):
    """``numba.njit(*signature, cache=True)`` without the reference-counting runtime; for
    functions that never allocate arrays (``inline`` asks numba to inline the function into
    its callers)."""
    options = {"cache": True, "_nrt": False, "fastmath": {"contract"}}
    if inline:
        options["inline"] = "always"
    return nb.njit(*signature, **options)
