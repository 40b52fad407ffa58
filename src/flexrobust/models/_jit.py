"""The numba decorator of the models' hot, non-allocating kernels.

Right-hand sides, guards, drive torques and the rigid-body passes run millions of times per
simulated minute. Compiled with numba's default runtime, every array passed between jitted
functions (or viewed by a slice) is reference-counted with atomic increments and decrements;
in these small kernels that bookkeeping took about two thirds of the run time (measured: 160
vs 70 ns for one harmonic-drive right-hand side). The kernels never allocate, so they are
compiled without the runtime (numba's ``_nrt=False`` option) and borrow the arrays of their
caller, which owns them for the duration of the call. numba is pinned below 0.69 in
``pyproject.toml``; the option has been stable since numba 0.40.

Inlining (``inline=True``, numba IR level): each jitted function is compiled on its own, and a
call passes every array argument as its expanded descriptor (seven to nine machine words), so
a call with a dozen arrays costs tens of nanoseconds, as much as the arithmetic of a small
helper. The helpers of the integrator's sub-step, of the rigid-body passes and of the drive
torques and guards are therefore inlined into their callers. Measured on the 256-member batch of
``bench/bench_fjr_sim.py`` (RK3, a sample without events): 1270 ns per member and step before,
885 ns after; the results are bitwise the same (the arithmetic is not reordered). The plants'
own ``rhs``, ``guard`` and ``jump`` stay separate functions: the integrator calls them through
function pointers, compiled once for all plants.

Caching (``cache=True``): numba keys a cached function on its own source file only, so after
editing a kernel that others call from another module (the drive kernels of
``harmonic_drive`` inside the robot's right-hand side), delete the ``__pycache__/*.nb[ic]``
files of ``flexrobust/models`` before running; installed copies are not affected.
"""

from __future__ import annotations

import numba as nb
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

__all__ = ["kernel", "matrix_view"]


def kernel(*signature, inline: bool = False):
    """``numba.njit(*signature, cache=True)`` without the reference-counting runtime; for
    functions that never allocate arrays (``inline`` asks numba to inline the function into
    its callers)."""
    options = {"cache": True, "_nrt": False, "fastmath": {"contract"}}
    if inline:
        options["inline"] = "always"
    return nb.njit(*signature, **options)


@intrinsic
def matrix_view(typingctx, vector, start, n_rows, n_cols):
    """``vector[start:start + n_rows * n_cols].reshape((n_rows, n_cols))`` of a C-contiguous
    1-D array as a C-contiguous view, built directly. numba's ``reshape`` calls a C helper
    that handles any strides; for the (3, 25) chain block of a parameter vector it cost 21 of
    the 375 ns of the flexible-joint robot's right-hand side, this view 1.5 ns. Like numba's
    indexing, it does not check bounds: the caller's layout guarantees them."""
    if not (isinstance(vector, types.Array) and vector.ndim == 1 and vector.layout == "C"
            and all(isinstance(arg, types.Integer) for arg in (start, n_rows, n_cols))):
        return None
    matrix = vector.copy(ndim=2, layout="C")            # keeps the read-only flag
    signature = matrix(vector, start, n_rows, n_cols)

    def codegen(context, builder, sig, args):
        source = make_array(sig.args[0])(context, builder, args[0])
        view = make_array(matrix)(context, builder)
        intp = context.get_value_type(types.intp)
        first, rows, cols = (context.cast(builder, value, ty, types.intp)
                             for value, ty in zip(args[1:], sig.args[1:]))
        itemsize = context.get_constant(types.intp, context.get_abi_sizeof(
            context.get_data_type(vector.dtype)))
        populate_array(view, data=builder.gep(source.data, [first]),
                       shape=cgutils.pack_array(builder, [rows, cols], ty=intp),
                       strides=cgutils.pack_array(builder, [builder.mul(cols, itemsize),
                                                            itemsize], ty=intp),
                       itemsize=itemsize, meminfo=source.meminfo, parent=source.parent)
        result = view._getvalue()
        if context.enable_nrt:
            context.nrt.incref(builder, matrix, result)
        return result

    return signature, codegen
