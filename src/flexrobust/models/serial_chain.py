"""Rigid-body dynamics of serial chains of revolute joints: recursive Newton-Euler (RNEA) and the
composite-rigid-body algorithm (CRBA), compiled with numba.

The link dynamics of the flexible-joint robot (000 sec. 2.1.6, ``M(q) qdd + N(q, qd) = tau``) and
of the direct-drive arm (001 eq. (1), ``M(q) qdd + h(q, qd) = tau``) are evaluated thousands of
times per simulated second, inside jitted right-hand sides, where Python-level calls to
Pinocchio (about 2 us each plus the Python overhead around them) would decide the speed. This
module therefore implements the two classical algorithms for the one case needed here, a
serial chain of revolute joints, with fixed-size 3-vector algebra and no allocation:

- RNEA (Luh, Walker & Paul 1980) in body coordinates: a forward pass of angular velocity and
  acceleration and of the acceleration of each body-frame origin, with gravity entered as an
  acceleration ``-g`` of the base; a backward pass of the force and moment each joint transmits.
  The body is described by its mass ``m``, first moment ``h = m c`` and rotational inertia
  ``I_O`` about the body-frame origin, so that ``f = m a_O + alpha x h + omega x (omega x h)``
  and ``n_O = I_O alpha + omega x (I_O omega) + h x a_O``.
- CRBA (Walker & Orin 1982): composite bodies from the tip to the base; column ``i`` of
  ``M`` is the force and moment that a unit rotation rate about joint ``i`` requires from the
  composite body ``i..n``, transmitted to the joints ``k < i``.

Every joint turns about the ``z`` axis of its joint frame; revolute joints about any other
axis (URDF ``axis``, Pinocchio ``RX``/``RY``/``RevoluteUnaligned``) are brought to this form by
a constant change of the body frame (:meth:`SerialChain.from_pinocchio`). Pinocchio stays the
reference: :meth:`SerialChain.to_pinocchio` builds the same chain as a ``pin.Model`` and the
tests check ``crba``, ``nonLinearEffects`` and ``computeGeneralizedGravity`` to 1e-12.

Kernel layout (used by the jitted plant code): ``chain`` is an ``(n, 25)`` array, per joint the
placement rotation ``R0`` (9, row-major), placement translation ``p`` (3), mass (1), first
moment ``h`` (3) and ``I_O`` (9, row-major), all in the frame of the body the joint moves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ..errors import DimensionError, InputError, ModelError
from ._jit import kernel

__all__ = ["SerialChain", "CHAIN_COLUMNS", "chain_dynamics", "chain_work_shape",
           "chain_potential_energy", "cholesky_solve"]

CHAIN_COLUMNS = 25
_R0, _P, _M, _H, _IO = 0, 9, 12, 13, 16
_STANDARD_GRAVITY = 9.81


# ---------------------------------------------------------------------------------------------
# numba kernels
# ---------------------------------------------------------------------------------------------

# columns of the (n, WORK_COLUMNS) scratch array of the kernels
_WR, _WW, _WAL, _WA, _WC, _WZ, _WT = 0, 9, 12, 15, 18, 31, 32
WORK_COLUMNS = 41


def chain_work_shape(n: int) -> tuple[int, int]:
    """Shape of the scratch array :func:`chain_dynamics` needs for ``n`` joints."""
    return (n, WORK_COLUMNS)


@kernel(inline=True)
def _rotate(w, i, x0, x1, x2):
    # y = R_i x, with R_i row-major in w[i, 0:9]
    return (w[i, 0] * x0 + w[i, 1] * x1 + w[i, 2] * x2,
            w[i, 3] * x0 + w[i, 4] * x1 + w[i, 5] * x2,
            w[i, 6] * x0 + w[i, 7] * x1 + w[i, 8] * x2)


@kernel(inline=True)
def _rotate_t(w, i, x0, x1, x2):
    # y = R_i^T x
    return (w[i, 0] * x0 + w[i, 3] * x1 + w[i, 6] * x2,
            w[i, 1] * x0 + w[i, 4] * x1 + w[i, 7] * x2,
            w[i, 2] * x0 + w[i, 5] * x1 + w[i, 8] * x2)


@kernel(inline=True)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@kernel(inline=True)
def _joint_rotations(chain, q, w):
    # R_i = R0_i Rz(q_i): orientation of body i in the frame of body i-1
    for i in range(chain.shape[0]):
        c = np.cos(q[i])
        s = np.sin(q[i])
        for r in range(3):
            a = chain[i, _R0 + 3 * r]
            b = chain[i, _R0 + 3 * r + 1]
            w[i, _WR + 3 * r] = a * c + b * s
            w[i, _WR + 3 * r + 1] = b * c - a * s
            w[i, _WR + 3 * r + 2] = chain[i, _R0 + 3 * r + 2]


@kernel(inline=True)
def _rnea_forward(chain, g, qd, qdd, w):
    """Forward pass of the RNEA with the rotations already in ``w``: omega, alpha and the
    origin acceleration of every body, stored in ``w``."""
    n = chain.shape[0]
    w0 = w1 = w2 = 0.0
    al0 = al1 = al2 = 0.0
    a0, a1, a2 = -g[0], -g[1], -g[2]
    for i in range(n):
        p0, p1, p2 = chain[i, _P], chain[i, _P + 1], chain[i, _P + 2]
        # a_O(i) = R^T (a_O(i-1) + alpha x p + omega x (omega x p))
        c0, c1, c2 = _cross(w0, w1, w2, p0, p1, p2)
        d0, d1, d2 = _cross(w0, w1, w2, c0, c1, c2)
        e0, e1, e2 = _cross(al0, al1, al2, p0, p1, p2)
        a0, a1, a2 = _rotate_t(w, i, a0 + e0 + d0, a1 + e1 + d1, a2 + e2 + d2)
        # omega(i) = R^T omega(i-1) + z qd; alpha(i) = R^T alpha(i-1) + (R^T omega) x z qd + z qdd
        u0, u1, u2 = _rotate_t(w, i, w0, w1, w2)
        b0, b1, b2 = _rotate_t(w, i, al0, al1, al2)
        al0 = b0 + u1 * qd[i]
        al1 = b1 - u0 * qd[i]
        al2 = b2 + qdd[i]
        w0, w1, w2 = u0, u1, u2 + qd[i]
        w[i, _WW], w[i, _WW + 1], w[i, _WW + 2] = w0, w1, w2
        w[i, _WAL], w[i, _WAL + 1], w[i, _WAL + 2] = al0, al1, al2
        w[i, _WA], w[i, _WA + 1], w[i, _WA + 2] = a0, a1, a2


@kernel(inline=True)
def _rnea_backward_step(chain, w, i, f0, f1, f2, m0, m1, m2):
    """One step of the backward pass of the RNEA: the force and moment joint ``i`` transmits,
    from those ``(f, m)`` of joint ``i + 1`` (ignored for the last body); the joint torque is
    the last component of the moment."""
    n = chain.shape[0]
    w0, w1, w2 = w[i, _WW], w[i, _WW + 1], w[i, _WW + 2]
    al0, al1, al2 = w[i, _WAL], w[i, _WAL + 1], w[i, _WAL + 2]
    a0, a1, a2 = w[i, _WA], w[i, _WA + 1], w[i, _WA + 2]
    m = chain[i, _M]
    h0, h1, h2 = chain[i, _H], chain[i, _H + 1], chain[i, _H + 2]
    # force and moment carried over from body i+1, expressed in frame i
    if i + 1 < n:
        F0, F1, F2 = _rotate(w, i + 1, f0, f1, f2)
        G0, G1, G2 = _rotate(w, i + 1, m0, m1, m2)
        pc0, pc1, pc2 = _cross(chain[i + 1, _P], chain[i + 1, _P + 1],
                               chain[i + 1, _P + 2], F0, F1, F2)
        G0 += pc0
        G1 += pc1
        G2 += pc2
    else:
        F0 = F1 = F2 = 0.0
        G0 = G1 = G2 = 0.0
    # f = m a_O + alpha x h + omega x (omega x h)
    c0, c1, c2 = _cross(w0, w1, w2, h0, h1, h2)
    d0, d1, d2 = _cross(w0, w1, w2, c0, c1, c2)
    e0, e1, e2 = _cross(al0, al1, al2, h0, h1, h2)
    f0 = m * a0 + e0 + d0 + F0
    f1 = m * a1 + e1 + d1 + F1
    f2 = m * a2 + e2 + d2 + F2
    # n_O = I_O alpha + omega x (I_O omega) + h x a_O
    Iw0 = chain[i, _IO] * w0 + chain[i, _IO + 1] * w1 + chain[i, _IO + 2] * w2
    Iw1 = chain[i, _IO + 3] * w0 + chain[i, _IO + 4] * w1 + chain[i, _IO + 5] * w2
    Iw2 = chain[i, _IO + 6] * w0 + chain[i, _IO + 7] * w1 + chain[i, _IO + 8] * w2
    k0, k1, k2 = _cross(w0, w1, w2, Iw0, Iw1, Iw2)
    l0, l1, l2 = _cross(h0, h1, h2, a0, a1, a2)
    m0 = (chain[i, _IO] * al0 + chain[i, _IO + 1] * al1 + chain[i, _IO + 2] * al2
          + k0 + l0 + G0)
    m1 = (chain[i, _IO + 3] * al0 + chain[i, _IO + 4] * al1 + chain[i, _IO + 5] * al2
          + k1 + l1 + G1)
    m2 = (chain[i, _IO + 6] * al0 + chain[i, _IO + 7] * al1 + chain[i, _IO + 8] * al2
          + k2 + l2 + G2)
    return f0, f1, f2, m0, m1, m2


@kernel(inline=True)
def _composite_into_parent(chain, w, i):
    """CRBA step: add the composite body ``i`` (mass, first moment and rotational inertia about
    its origin in ``w``) to body ``i - 1``: points ``r = p + R rho``."""
    m = w[i, _WC]
    p0, p1, p2 = chain[i, _P], chain[i, _P + 1], chain[i, _P + 2]
    h0, h1, h2 = _rotate(w, i, w[i, _WC + 1], w[i, _WC + 2], w[i, _WC + 3])
    # T = R I_O R^T, kept in w[i, _WT:_WT + 9]
    for r in range(3):
        t0 = t1 = t2 = 0.0
        for k in range(3):
            t0 += w[i, _WR + 3 * r + k] * w[i, _WC + 4 + 3 * k]
            t1 += w[i, _WR + 3 * r + k] * w[i, _WC + 5 + 3 * k]
            t2 += w[i, _WR + 3 * r + k] * w[i, _WC + 6 + 3 * k]
        w[i, _WT + 3 * r] = t0
        w[i, _WT + 3 * r + 1] = t1
        w[i, _WT + 3 * r + 2] = t2
    pp = p0 * p0 + p1 * p1 + p2 * p2
    ph2 = 2.0 * (p0 * h0 + p1 * h1 + p2 * h2)
    for r in range(3):
        pr = p0 if r == 0 else (p1 if r == 1 else p2)
        hr = h0 if r == 0 else (h1 if r == 1 else h2)
        for c in range(3):
            pc = p0 if c == 0 else (p1 if c == 1 else p2)
            hc = h0 if c == 0 else (h1 if c == 1 else h2)
            s = (w[i, _WT + 3 * r] * w[i, _WR + 3 * c]
                 + w[i, _WT + 3 * r + 1] * w[i, _WR + 3 * c + 1]
                 + w[i, _WT + 3 * r + 2] * w[i, _WR + 3 * c + 2])
            # parallel-axis terms: m(|p|^2 1 - p p^T) + 2(p.h) 1 - p h^T - h p^T
            s -= m * pr * pc + pr * hc + hr * pc
            if r == c:
                s += m * pp + ph2
            w[i - 1, _WC + 4 + 3 * r + c] += s
    w[i - 1, _WC] += m
    w[i - 1, _WC + 1] += m * p0 + h0
    w[i - 1, _WC + 2] += m * p1 + h1
    w[i - 1, _WC + 3] += m * p2 + h2


@kernel(inline=True)
def _crba_columns(chain, w, M):
    """CRBA with the composite bodies in ``w``: column ``i`` of ``M`` is the force and moment
    a unit rotation rate about ``z_i`` requires from the composite body ``i..n``, transmitted
    to the joints ``k < i``."""
    n = chain.shape[0]
    for i in range(n):
        # unit rotation rate about z_i: force z x h, moment I_O z
        f0, f1, f2 = -w[i, _WC + 2], w[i, _WC + 1], 0.0
        m0, m1, m2 = w[i, _WC + 6], w[i, _WC + 9], w[i, _WC + 12]
        M[i, i] = m2
        for k in range(i, 0, -1):
            F0, F1, F2 = _rotate(w, k, f0, f1, f2)
            G0, G1, G2 = _rotate(w, k, m0, m1, m2)
            pc0, pc1, pc2 = _cross(chain[k, _P], chain[k, _P + 1], chain[k, _P + 2], F0, F1, F2)
            f0, f1, f2 = F0, F1, F2
            m0, m1, m2 = G0 + pc0, G1 + pc1, G2 + pc2
            M[k - 1, i] = m2
            M[i, k - 1] = m2


@kernel(inline=True)
def chain_dynamics(chain, g, q, qd, M, h, w):
    """Mass matrix ``M(q)`` and nonlinear effects ``h = C(q, qd) qd + g(q)`` written into
    ``M[:n, :n]`` and ``h[:n]``; ``w`` is scratch of :func:`chain_work_shape` (at least ``n``
    rows). The backward passes of the RNEA and of the CRBA's composite bodies run in one loop,
    so that the processor overlaps their independent dependency chains (measured on the 3-DOF
    arm of ``bench_fjr_sim``: 150 against 131 ns; same arithmetic, same results)."""
    n = chain.shape[0]
    _joint_rotations(chain, q, w)
    zero = w[:, _WZ]
    zero[:] = 0.0
    _rnea_forward(chain, g, qd, zero, w)
    for i in range(n):
        for k in range(13):
            w[i, _WC + k] = chain[i, _M + k]
    f0 = f1 = f2 = m0 = m1 = m2 = 0.0
    for i in range(n - 1, -1, -1):
        if i > 0:
            _composite_into_parent(chain, w, i)
        f0, f1, f2, m0, m1, m2 = _rnea_backward_step(chain, w, i, f0, f1, f2, m0, m1, m2)
        h[i] = m2
    _crba_columns(chain, w, M)


@kernel()
def _inverse_dynamics(chain, g, q, qd, qdd, tau, w):
    _joint_rotations(chain, q, w)
    _rnea_forward(chain, g, qd, qdd, w)
    f0 = f1 = f2 = m0 = m1 = m2 = 0.0
    for i in range(chain.shape[0] - 1, -1, -1):
        f0, f1, f2, m0, m1, m2 = _rnea_backward_step(chain, w, i, f0, f1, f2, m0, m1, m2)
        tau[i] = m2


@nb.njit(cache=True)
def chain_potential_energy(chain, g, q):
    """Gravitational potential ``-sum_i g . (m_i r_i)`` of the chain at ``q`` (base frame)."""
    n = chain.shape[0]
    W = np.eye(3)
    o = np.zeros(3)
    V = 0.0
    for i in range(n):
        c = np.cos(q[i])
        s = np.sin(q[i])
        Ri = np.empty((3, 3))
        for r in range(3):
            a = chain[i, _R0 + 3 * r]
            b = chain[i, _R0 + 3 * r + 1]
            Ri[r, 0] = a * c + b * s
            Ri[r, 1] = b * c - a * s
            Ri[r, 2] = chain[i, _R0 + 3 * r + 2]
        o = o + W @ chain[i, _P:_P + 3]
        W = W @ Ri
        mr = chain[i, _M] * o + W @ chain[i, _H:_H + 3]
        V -= g[0] * mr[0] + g[1] * mr[1] + g[2] * mr[2]
    return V


@kernel(inline=True)
def cholesky_solve(M, b, x):
    """Solve ``M x = b`` for a symmetric positive definite ``M`` (overwritten by its Cholesky
    factor). Returns False when ``M`` is not positive definite (or not finite)."""
    n = M.shape[0]
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s -= M[j, k] * M[j, k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        M[j, j] = d
        for i in range(j + 1, n):
            t = M[i, j]
            for k in range(j):
                t -= M[i, k] * M[j, k]
            M[i, j] = t / d
    for i in range(n):
        t = b[i]
        for k in range(i):
            t -= M[i, k] * x[k]
        x[i] = t / M[i, i]
    for i in range(n - 1, -1, -1):
        t = x[i]
        for k in range(i + 1, n):
            t -= M[k, i] * x[k]
        x[i] = t / M[i, i]
    return True


# ---------------------------------------------------------------------------------------------
# the chain description
# ---------------------------------------------------------------------------------------------

def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _frame_with_z(axis: np.ndarray) -> np.ndarray:
    """A rotation whose third column is the unit vector ``axis``."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _as_vector(value, shape, name):
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise DimensionError(f"{name} must have shape {shape}; got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contains NaN or inf")
    return arr


@dataclass(frozen=True)
class SerialChain:
    """A serial chain of ``n`` revolute joints, each turning about the ``z`` axis of its joint
    frame (see the module docstring).

    Attributes
    ----------
    rotations : (n, 3, 3) ndarray
        Orientation of joint frame ``i`` (at ``q_i = 0``) in the frame of body ``i-1`` (body
        ``-1`` is the base).
    translations : (n, 3) ndarray
        Origin of joint frame ``i`` in the frame of body ``i-1`` [m].
    masses : (n,) ndarray
        Link masses [kg].
    coms : (n, 3) ndarray
        Centres of mass in the body frame [m].
    inertias : (n, 3, 3) ndarray
        Rotational inertias about the centre of mass, body frame [kg m^2].
    gravity : (3,) ndarray
        Gravity acceleration in the base frame [m/s^2].
    names : tuple of str
        Joint names.
    """

    rotations: np.ndarray
    translations: np.ndarray
    masses: np.ndarray
    coms: np.ndarray
    inertias: np.ndarray
    gravity: np.ndarray
    names: tuple[str, ...]

    def __post_init__(self):
        n = len(self.names)
        if n == 0:
            raise ModelError("a serial chain needs at least one joint")
        _as_vector(self.rotations, (n, 3, 3), "rotations")
        _as_vector(self.translations, (n, 3), "translations")
        _as_vector(self.coms, (n, 3), "coms")
        _as_vector(self.gravity, (3,), "gravity")
        masses = _as_vector(self.masses, (n,), "masses")
        inertias = _as_vector(self.inertias, (n, 3, 3), "inertias")
        for i in range(n):
            if masses[i] < 0:
                raise ModelError(f"mass of link {self.names[i]!r} is {masses[i]:g} kg; masses "
                                 "must be >= 0")
            I = inertias[i]
            if not np.allclose(I, I.T, atol=1e-12 * max(1.0, np.abs(I).max())):
                raise ModelError(f"inertia of link {self.names[i]!r} is not symmetric")
            ev = np.linalg.eigvalsh(I)
            tol = 1e-12 * max(1.0, abs(ev).max())
            if ev[0] < -tol or ev[0] + ev[1] < ev[2] - tol:
                raise ModelError(f"inertia of link {self.names[i]!r} (principal moments "
                                 f"{ev}) is not physical: moments must be >= 0 and satisfy "
                                 "the triangle inequality")

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.names)

    # ----- constructors -----------------------------------------------------------------
    @classmethod
    def from_dh(cls, dh, masses, inertias, coms=None, *, theta_offset=None, gravity=None,
                names=None) -> "SerialChain":
        """Chain from a standard (distal) Denavit-Hartenberg table.

        Link ``i`` moves with ``T_i = Rz(q_i + theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` (001
        Table 1 uses this convention).

        Parameters
        ----------
        dh : (3, n) array_like
            Rows ``alpha`` [rad], ``a`` [m], ``d`` [m].
        masses : (n,) array_like
            Link masses [kg].
        inertias : (n, 3, 3) or (n, 3) array_like
            Inertia about the centre of mass in DH frame ``i`` (full matrices, or principal
            moments along the frame axes) [kg m^2].
        coms : (n, 3) array_like, optional
            Centres of mass in DH frame ``i`` (the frame at the distal end of link ``i``, as in
            the usual DH parameter tables) [m]; by default the middle of the segment from the
            origin of frame ``i-1`` to that of frame ``i``.
        theta_offset : (n,) array_like, optional
            Constant joint-angle offsets ``theta_i`` [rad]; default zero.
        gravity : (3,) array_like, optional
            Gravity in the base frame; default ``(0, 0, -9.81)``.
        names : sequence of str, optional
            Joint names; default ``joint1 .. jointn``.
        """
        alpha, a, d = _dh_rows(dh)
        n = alpha.size
        masses = _as_vector(masses, (n,), "masses")
        if coms is None:
            # frame i-1's origin seen from frame i is -Rx(alpha)^T (a, 0, d)
            coms = -0.5 * np.column_stack([a, d * np.sin(alpha), d * np.cos(alpha)])
        coms = _as_vector(coms, (n, 3), "coms")
        inertias = np.asarray(inertias, dtype=float)
        if inertias.shape == (n, 3):
            inertias = np.stack([np.diag(v) for v in inertias])
        inertias = _as_vector(inertias, (n, 3, 3), "inertias")
        offset = np.zeros(n) if theta_offset is None else _as_vector(theta_offset, (n,),
                                                                        "theta_offset")
        rotations = np.empty((n, 3, 3))
        translations = np.zeros((n, 3))
        body_coms = np.empty((n, 3))
        body_inertias = np.empty((n, 3, 3))
        prev_R, prev_p = np.eye(3), np.zeros(3)
        for i in range(n):
            # joint i sits at DH frame i-1 = body(i-1) * X_{i-1}
            rotations[i] = prev_R @ _rot_z(offset[i])
            translations[i] = prev_p
            # X_i = Tz(d) Tx(a) Rx(alpha): DH frame i in body i
            X_R = _rot_x(alpha[i])
            X_p = np.array([a[i], 0.0, d[i]])
            body_coms[i] = X_R @ coms[i] + X_p
            body_inertias[i] = X_R @ inertias[i] @ X_R.T
            prev_R, prev_p = X_R, X_p
        names = tuple(names) if names is not None else tuple(f"joint{i + 1}" for i in range(n))
        g = np.array([0.0, 0.0, -_STANDARD_GRAVITY]) if gravity is None else gravity
        return cls(rotations, translations, masses, body_coms, body_inertias,
                   np.asarray(g, dtype=float), names)

    @classmethod
    def from_pinocchio(cls, model) -> "SerialChain":
        """Chain from a Pinocchio model whose joints form one serial chain of revolute joints
        (``RX``, ``RY``, ``RZ``, ``RevoluteUnaligned`` or the unbounded ``RUBX/Y/Z``)."""
        n = model.njoints - 1
        if n < 1:
            raise ModelError("the Pinocchio model has no joints")
        axes = []
        for j in range(1, n + 1):
            if model.parents[j] != j - 1:
                raise ModelError(f"joint {model.names[j]!r} is not attached to the previous "
                                 "joint: only serial chains are supported (lock the branches "
                                 "with the joints= argument)")
            axes.append(_revolute_axis(model.joints[j], model.names[j]))
        align = [_frame_with_z(ax) for ax in axes]
        rotations = np.empty((n, 3, 3))
        translations = np.empty((n, 3))
        masses = np.empty(n)
        coms = np.empty((n, 3))
        inertias = np.empty((n, 3, 3))
        prev_align = np.eye(3)
        for k, j in enumerate(range(1, n + 1)):
            placement = model.jointPlacements[j]
            A = align[k]
            rotations[k] = prev_align.T @ placement.rotation @ A
            translations[k] = prev_align.T @ placement.translation
            inertia = model.inertias[j]
            masses[k] = inertia.mass
            coms[k] = A.T @ inertia.lever
            inertias[k] = A.T @ inertia.inertia @ A
            prev_align = A
        g = np.array(model.gravity.linear, dtype=float)
        names = tuple(model.names[j] for j in range(1, n + 1))
        return cls(rotations, translations, masses, coms, inertias, g, names)

    def to_pinocchio(self):
        """The same chain as a ``pin.Model`` (joints ``RZ``), the reference for tests and
        for Pinocchio's analytic derivatives."""
        import pinocchio as pin

        model = pin.Model()
        parent = 0
        for i in range(self.n):
            placement = pin.SE3(self.rotations[i], self.translations[i])
            parent = model.addJoint(parent, pin.JointModelRZ(), placement, self.names[i])
            model.addJointFrame(parent)
            inertia = pin.Inertia(float(self.masses[i]), self.coms[i], self.inertias[i])
            model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
        model.gravity = pin.Motion(np.asarray(self.gravity, dtype=float), np.zeros(3))
        return model

    # ----- packed form for the kernels ----------------------------------------------------
    def packed(self) -> np.ndarray:
        """The ``(n, 25)`` kernel array (see the module docstring)."""
        out = np.empty((self.n, CHAIN_COLUMNS))
        for i in range(self.n):
            m, c, Ic = self.masses[i], self.coms[i], self.inertias[i]
            out[i, _R0:_R0 + 9] = self.rotations[i].ravel()
            out[i, _P:_P + 3] = self.translations[i]
            out[i, _M] = m
            out[i, _H:_H + 3] = m * c
            out[i, _IO:_IO + 9] = (Ic + m * (c @ c * np.eye(3) - np.outer(c, c))).ravel()
        return out

    # ----- numpy API -----------------------------------------------------------------------
    def _check_q(self, q, name="q"):
        return np.ascontiguousarray(_as_vector(q, (self.n,), name))

    def dynamics(self, q, qd):
        """``(M(q), h(q, qd))`` with ``h = C(q, qd) qd + g(q)`` (joint torques)."""
        q, qd = self._check_q(q), self._check_q(qd, "qd")
        M = np.empty((self.n, self.n))
        h = np.empty(self.n)
        chain_dynamics(self.packed(), self.gravity, q, qd, M, h,
                       np.empty(chain_work_shape(self.n)))
        return M, h

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia matrix ``M(q)`` [kg m^2]."""
        return self.dynamics(q, np.zeros(self.n))[0]

    def nonlinear_effects(self, q, qd) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques ``C(q, qd) qd + g(q)`` [N m]."""
        return self.dynamics(q, qd)[1]

    def gravity_torque(self, q) -> np.ndarray:
        """Gravity torques ``g(q)`` [N m]."""
        return self.dynamics(q, np.zeros(self.n))[1]

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """``tau = M(q) qdd + C(q, qd) qd + g(q)`` by RNEA [N m]."""
        q, qd, qdd = self._check_q(q), self._check_q(qd, "qd"), self._check_q(qdd, "qdd")
        tau = np.empty(self.n)
        _inverse_dynamics(self.packed(), self.gravity, q, qd, qdd, tau,
                          np.empty(chain_work_shape(self.n)))
        return tau

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """``qdd = M(q)^-1 (tau - h(q, qd))``."""
        M, h = self.dynamics(q, qd)
        return np.linalg.solve(M, self._check_q(tau, "tau") - h)

    def kinetic_energy(self, q, qd) -> float:
        """``qd^T M(q) qd / 2`` [J]."""
        qd = self._check_q(qd, "qd")
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

    def potential_energy(self, q) -> float:
        """Gravitational potential energy relative to the base origin [J]."""
        return float(chain_potential_energy(self.packed(), self.gravity, self._check_q(q)))


def _dh_rows(dh):
    arr = np.asarray(dh, dtype=float)
    if arr.ndim != 2 or arr.shape[0] != 3 or arr.shape[1] < 1:
        raise DimensionError("a DH table must be an array of shape (3, n) with rows alpha "
                             f"[rad], a [m], d [m] (one column per joint); got shape "
                             f"{arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError("the DH table contains NaN or inf")
    return arr[0], arr[1], arr[2]


def _revolute_axis(joint, name) -> np.ndarray:
    kind = joint.shortname()
    fixed_axes = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
                  "JointModelRZ": (0.0, 0.0, 1.0), "JointModelRUBX": (1.0, 0.0, 0.0),
                  "JointModelRUBY": (0.0, 1.0, 0.0), "JointModelRUBZ": (0.0, 0.0, 1.0)}
    if kind in fixed_axes:
        return np.array(fixed_axes[kind])
    if kind == "JointModelRevoluteUnaligned":
        return np.array(joint.extract().axis, dtype=float)
    raise ModelError(f"joint {name!r} is of type {kind}; only revolute joints are supported")
