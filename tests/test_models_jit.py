"""The kernel helpers of :mod:`flexrobust.models._jit`."""

import numba as nb
import numpy as np
import pytest

from flexrobust.models._jit import kernel, matrix_view


@kernel()
def _view_sum_and_scale(v, start, rows, cols):
    m = matrix_view(v, start, rows, cols)
    total = 0.0
    for i in range(rows):
        for j in range(cols):
            total += (i + 1) * m[i, j]
    m[rows - 1, cols - 1] *= 2.0                 # a view: writes reach the vector
    return total


@nb.njit
def _view_copy(v, start, rows, cols):
    return matrix_view(v, start, rows, cols).copy()      # with numba's runtime, as a value


def test_matrix_view_is_the_reshaped_slice():
    v = np.arange(20.0)
    expected = v[3:15].reshape(3, 4).copy()
    np.testing.assert_array_equal(_view_copy(v, 3, 3, 4), expected)
    total = _view_sum_and_scale(v, 3, 3, 4)
    assert total == pytest.approx(np.sum(np.arange(1, 4)[:, None] * expected))
    assert v[14] == 28.0 and v[15] == 15.0


def test_matrix_view_needs_whole_number_offsets_and_keeps_read_only():
    with pytest.raises(nb.core.errors.TypingError):
        _view_copy(np.arange(20.0), 1.5, 3, 4)
    frozen = np.arange(20.0)
    frozen.flags.writeable = False
    with pytest.raises(nb.core.errors.TypingError):
        _view_sum_and_scale(frozen, 3, 3, 4)
