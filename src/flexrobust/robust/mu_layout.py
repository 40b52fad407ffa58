"""Index bookkeeping of the mu kernels: which rows and columns of M each block owns, and the
real parameters of its D and G scalings.

Conventions (those of :mod:`flexrobust.uncertain.blocks`): block ``k`` has ``Delta_k`` of size
``r_k x c_k``; it reads the ``c_k`` rows ``zrows_k`` of ``M`` (the signals ``z_k``) and drives the
``r_k`` columns ``wcols_k`` (the signals ``w_k``). Scalings commute with ``Delta``
(Packard & Doyle 1993, Automatica 29(1), sec. 6): a full block has ``D_k = d_k I`` (one real
parameter), a repeated scalar block of size ``r`` a Hermitian ``r x r`` ``D_k`` (``r**2`` real
parameters, the basis of :func:`hermitian_basis`). A repeated real scalar block also carries a
Hermitian ``G_k`` (``r**2`` parameters), the G scaling of Fan, Tits & Doyle (1991).

Blocks of equal kind and size form a *group*, so that the kernels handle them with one batched
matrix product instead of a Python loop over blocks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..uncertain.blocks import BlockStructure

__all__ = ["MuGroup", "MuLayout", "hermitian_basis", "hermitian_combination", "hermitian_traces"]


def hermitian_basis(r: int) -> np.ndarray:
    """Real basis of the Hermitian ``r x r`` matrices, shape ``(r**2, r, r)``: the ``r``
    diagonal units, then ``E_pq + E_qp`` and ``1j (E_pq - E_qp)`` for ``p < q``."""
    out = np.zeros((r * r, r, r), dtype=complex)
    i = 0
    for p in range(r):
        out[i, p, p] = 1.0
        i += 1
    for p in range(r):
        for q in range(p + 1, r):
            out[i, p, q] = out[i, q, p] = 1.0
            out[i + 1, p, q], out[i + 1, q, p] = 1j, -1j
            i += 2
    return out


def hermitian_traces(A: np.ndarray) -> np.ndarray:
    """``tr(B_q A)`` for every element ``B_q`` of :func:`hermitian_basis` and Hermitian ``A``
    (stacked ``(..., r, r)`` -> ``(..., r**2)``): the diagonal, then ``2 Re A_pq`` and
    ``2 Im A_pq`` for ``p < q``."""
    r = A.shape[-1]
    p, q = np.triu_indices(r, 1)
    upper = A[..., p, q]
    pairs = np.stack([2.0 * upper.real, 2.0 * upper.imag], axis=-1).reshape(*A.shape[:-2], -1)
    return np.concatenate([np.diagonal(A, axis1=-2, axis2=-1).real, pairs], axis=-1)


def hermitian_combination(c: np.ndarray, r: int) -> np.ndarray:
    """``sum_q c_q B_q`` over :func:`hermitian_basis` (``(..., r**2)`` -> ``(..., r, r)``)."""
    out = np.zeros(c.shape[:-1] + (r, r), complex)
    i = np.arange(r)
    out[..., i, i] = c[..., :r]
    p, q = np.triu_indices(r, 1)
    z = c[..., r::2] + 1j * c[..., r + 1::2]
    out[..., p, q] = z
    out[..., q, p] = z.conj()
    return out


@dataclass(frozen=True)
class MuGroup:
    """Blocks of one kind and size.

    Attributes
    ----------
    kind : {"full", "complex", "real"}
    rows, cols : int
        Size of each ``Delta_k`` (``rows x cols``).
    blocks : ndarray of int
        Indices of the blocks in the structure.
    zrows : ndarray, shape (nb, cols)
        Rows of M read by each block.
    wcols : ndarray, shape (nb, rows)
        Columns of M driven by each block.
    basis_z, basis_w : ndarray, shape (p, cols, cols) and (p, rows, rows)
        Parameter basis of the D scaling on the z side and the w side (``p = 1`` and identities
        for a full block; the Hermitian basis for a scalar block, equal on both sides).
    d_offset : int
        Index of the first D parameter of the group (parameters run block by block).
    g_offset : int or None
        Index of the first G parameter (real groups only).
    """

    kind: str
    rows: int
    cols: int
    blocks: np.ndarray
    zrows: np.ndarray
    wcols: np.ndarray
    basis_z: np.ndarray
    basis_w: np.ndarray
    d_offset: int
    g_offset: int | None

    @property
    def n_blocks(self) -> int:
        return int(self.blocks.size)

    @property
    def n_params(self) -> int:
        """D parameters per block."""
        return int(self.basis_w.shape[0])


class MuLayout:
    """Groups, parameter counts and index arrays for one block structure."""

    def __init__(self, structure: BlockStructure):
        self.structure = structure
        self.n, self.m = structure.m_shape
        zsl, wsl = structure.m_row_slices(), structure.m_col_slices()
        keys: dict[tuple, list[int]] = {}
        for k, b in enumerate(structure):
            keys.setdefault((b.kind, b.rows, b.cols), []).append(k)
        groups, d_off = [], 0
        for (kind, r, c), idx in keys.items():
            basis_w = np.eye(r, dtype=complex)[None] if kind == "full" else hermitian_basis(r)
            basis_z = np.eye(c, dtype=complex)[None] if kind == "full" else basis_w
            groups.append(dict(kind=kind, rows=r, cols=c, blocks=np.array(idx),
                               zrows=np.array([np.arange(zsl[k].start, zsl[k].stop) for k in idx]),
                               wcols=np.array([np.arange(wsl[k].start, wsl[k].stop) for k in idx]),
                               basis_z=basis_z, basis_w=basis_w, d_offset=d_off))
            d_off += len(idx) * basis_w.shape[0]
        self.n_d = d_off
        g_off = d_off
        self.groups: list[MuGroup] = []
        for g in groups:
            offset = None
            if g["kind"] == "real":
                offset = g_off
                g_off += g["blocks"].size * g["basis_w"].shape[0]
            self.groups.append(MuGroup(g_offset=offset, **g))
        self.n_g = g_off - d_off
        self.n_params = g_off
        self.zsl, self.wsl = zsl, wsl

    @property
    def mixed(self) -> bool:
        """True when the structure has real blocks (the D,G bound applies)."""
        return self.n_g > 0

    @property
    def diagonal(self) -> bool:
        """True when every scaling is diagonal (full blocks and scalar blocks of size one)."""
        return all(g.kind == "full" or g.rows == 1 for g in self.groups)

    @property
    def real_groups(self) -> list[MuGroup]:
        return [g for g in self.groups if g.kind == "real"]
