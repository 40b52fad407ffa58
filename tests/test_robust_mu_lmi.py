"""The SDP reference of the D,G bound against closed forms, and its input checks."""

import numpy as np
import pytest

import flexrobust as fr
from flexrobust.robust.mu_lmi import dg_lmi_bound, dg_lmi_margin


def test_one_full_block_gives_sigma_max():
    rng = np.random.default_rng(3)
    M = rng.standard_normal((3, 3)) + 1j * rng.standard_normal((3, 3))
    smax = np.linalg.norm(M, 2)
    assert dg_lmi_bound(M, [[3, 3]], guess=1.3 * smax, rtol=1e-6) == pytest.approx(smax,
                                                                                   rel=1e-4)


def test_textbook_two_scalar_blocks_gives_mu_three():
    """M = [[2, 2], [-1, -1]] with two complex scalars: mu = 3 (the D-scaled bound is exact)."""
    M = np.array([[2.0, 2.0], [-1.0, -1.0]])
    assert dg_lmi_margin(M, [[1, 1], [1, 1]], 3.03) > 0 > dg_lmi_margin(M, [[1, 1], [1, 1]], 2.97)


def test_bad_input_is_named():
    with pytest.raises(fr.FlexRobustError, match="blocks need"):
        dg_lmi_margin(np.eye(3), [[1, 1], [1, 1]], 1.0)
    with pytest.raises(fr.FlexRobustError, match="beta must be positive"):
        dg_lmi_margin(np.eye(2), [[1, 1], [1, 1]], -1.0)
    with pytest.raises(fr.FlexRobustError, match="guess must be positive"):
        dg_lmi_bound(np.eye(2), [[1, 1], [1, 1]], float("nan"))
