"""n-DOF flexible-joint robot: rigid links driven through harmonic drives or linear springs
(000 sec. 2.1.6; Spong's model when the joints are linear springs).

Model (000 sec. 2.1.6, Spong 1987): link side ``M(q) ddq + C(q, dq) dq + g(q) = tau_j - B_l dq``,
actuator side ``J_m ddq_m = tau_m - tau_j / r - friction`` per joint, where ``tau_j`` is the
joint torque of the drive between the motor angle ``q_m`` and the link angle ``q``:

- harmonic drive (:class:`~flexrobust.models.harmonic_drive.HarmonicDriveParameters`):
  flex-spline torque ``tau_h`` of the torsion ``(q_m - r q)/N`` with nonlinear stiffness, soft
  windup and hysteresis memory, motor-amplifier with current and voltage limits, Coulomb and
  viscous wave-generator friction with stiction; input: amplifier command [V];
- linear spring (:class:`LinearSpringDrive`): ``tau_j = k (q_m / r - q) + d (dq_m / r - dq)``,
  input: motor torque [N m]. Without friction and with a linear spring the HD joint reduces to
  this model (000 sec. 2.1.6); the tests check it.

As in Spong's model the rotors' kinetic energy is that of their own spin (rotor masses belong to
the links). ``M``, ``C dq + g`` come from :mod:`flexrobust.models.serial_chain` (numba RNEA and
CRBA, checked against Pinocchio); the robot is built from a URDF through Pinocchio
(:meth:`FlexibleJointRobot.from_urdf`) or from a DH table (:meth:`FlexibleJointRobot.from_dh`),
and :meth:`FlexibleJointRobot.linearize` uses Pinocchio's analytic derivatives of the
articulated-body algorithm (``computeABADerivatives``) for the link side.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import control as ct
import numba as nb
import numpy as np

from ..errors import DimensionError, InputError, ModelError
from ._jit import kernel, matrix_view
from .harmonic_drive import (D_A1, D_A2, D_ASW, D_JM, D_KIND, D_KSW, D_N, D_RATIO,
                             DRIVE_GUARD_KINDS, DRIVE_LEN, DRIVE_MEMORY, FREE, KIND_TORQUE,
                             MEMORY_NAMES, HarmonicDriveJoint, HarmonicDriveParameters,
                             drive_guards, drive_jacobian, drive_jump, drive_torques,
                             initial_memory, motor_acceleration, stiffness_energy)
from .hybrid_rk import GUARD_SIG, JUMP_SIG, RHS_SIG, HybridPlant, make_kernels
from .serial_chain import (CHAIN_COLUMNS, WORK_COLUMNS, SerialChain, chain_dynamics,
                           chain_potential_energy, cholesky_solve)

__all__ = ["FlexibleJointRobot", "LinearSpringDrive"]


@dataclass(frozen=True)
class LinearSpringDrive:
    """A joint of Spong's model: a linear spring between the motor (behind a gear of ratio
    ``gear_ratio``) and the link.

    Attributes
    ----------
    stiffness : float
        Joint stiffness ``k`` at the link side [N m/rad].
    rotor_inertia : float
        Rotor inertia ``J_m`` at the motor side [kg m^2].
    gear_ratio : float
        Reduction ``r`` from motor to link.
    damping : float
        Viscous damping of the spring at the link side [N m s/rad].
    motor_viscous : float
        Viscous friction of the rotor [N m s/rad].
    """

    stiffness: float
    rotor_inertia: float
    gear_ratio: float = 100.0
    damping: float = 0.0
    motor_viscous: float = 0.0

    def __post_init__(self):
        for name in ("stiffness", "rotor_inertia", "gear_ratio"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ModelError(f"LinearSpringDrive.{name} = {value!r} must be > 0")
        for name in ("damping", "motor_viscous"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ModelError(f"LinearSpringDrive.{name} = {value!r} must be >= 0")

    @property
    def ratio(self) -> float:
        return self.gear_ratio

    def max_tangent_stiffness(self) -> float:
        return self.stiffness

    def drive_block(self) -> np.ndarray:
        """Kernel vector: an HD block with ``N = r``, a linear curve, no friction and torque
        input (module docstring of :mod:`~flexrobust.models.harmonic_drive`)."""
        blk = HarmonicDriveParameters(N=self.gear_ratio, a1=0.0, a2=self.stiffness, k_sw=0.0,
                                      B_f=0.0, gamma=0.0, tau_fc=0.0, tau_static=0.0,
                                      J_wg=self.rotor_inertia, B_v=self.motor_viscous,
                                      damping=self.damping).drive_block()
        blk[D_KIND] = KIND_TORQUE
        return blk


def _as_drive(drive):
    if isinstance(drive, HarmonicDriveJoint):
        return drive.parameters
    if isinstance(drive, (HarmonicDriveParameters, LinearSpringDrive)):
        return drive
    raise InputError(f"a joint drive must be a HarmonicDriveJoint, HarmonicDriveParameters or "
                     f"LinearSpringDrive; got {type(drive).__name__}")


# ---------------------------------------------------------------------------------------------
# kernels. Parameter vector: [n, has_memory, chain (n x 25), gravity (3), drives (n x 21),
# link damping (n)]; work array (2n + 3, max(WORK_COLUMNS, n)): rows 0..n-1 chain scratch,
# rows n..2n-1 M (first n columns), then h, rhs, solution (C-contiguous views)
# ---------------------------------------------------------------------------------------------
@kernel(inline=True)
def _layout(p):
    n = int(p[0])
    c0 = 2
    g0 = c0 + CHAIN_COLUMNS * n
    d0 = g0 + 3
    b0 = d0 + DRIVE_LEN * n
    return n, c0, g0, d0, b0


@kernel(inline=True)
def _memory(x, p, n, i):
    # (q_rev, tau_rev, dir, friction mode, amplifier mode) of drive i
    if p[1] != 0.0:
        return x[4 * n + i], x[5 * n + i], x[6 * n + i], x[7 * n + i], x[8 * n + i]
    return 0.0, 0.0, 1.0, 1.0, FREE


@kernel(RHS_SIG)
def _robot_rhs(x, u, p, dx, w):
    n, c0, g0, d0, b0 = _layout(p)
    chain = matrix_view(p, c0, n, CHAIN_COLUMNS)
    M = w[n:2 * n]
    h = w[2 * n]
    rhs = w[2 * n + 1]
    sol = w[2 * n + 2]
    chain_dynamics(chain, p[g0:d0], x[0:n], x[2 * n:3 * n], M, h, w[0:n])
    for i in range(n):
        blk = p[d0 + DRIVE_LEN * i:d0 + DRIVE_LEN * (i + 1)]
        mem = _memory(x, p, n, i)
        t_link, applied, _, _, _ = drive_torques(blk, x[i], x[n + i], x[2 * n + i],
                                                 x[3 * n + i], u[i], mem)
        rhs[i] = t_link - h[i] - p[b0 + i] * x[2 * n + i]
        dx[3 * n + i] = motor_acceleration(blk, applied, x[3 * n + i], mem[3])
        dx[i] = x[2 * n + i]
        dx[n + i] = x[3 * n + i]
    if cholesky_solve(M, rhs, sol):
        for i in range(n):
            dx[2 * n + i] = sol[i]
    else:
        for i in range(n):
            dx[2 * n + i] = np.nan
    for m in range(4 * n, x.size):
        dx[m] = 0.0


@kernel(GUARD_SIG)
def _robot_guard(x0, x, u, p, g, w):
    n, c0, g0, d0, b0 = _layout(p)
    for i in range(n):
        blk = p[d0 + DRIVE_LEN * i:d0 + DRIVE_LEN * (i + 1)]
        g[i], g[n + i], g[2 * n + i] = drive_guards(
            blk, (x[i], x[n + i], x[2 * n + i], x[3 * n + i]), u[i], _memory(x, p, n, i))


@kernel(JUMP_SIG)
def _robot_jump(x, k, u, p, w):
    n, c0, g0, d0, b0 = _layout(p)
    i = k % n
    blk = p[d0 + DRIVE_LEN * i:d0 + DRIVE_LEN * (i + 1)]
    now = (x[i], x[n + i], x[2 * n + i], x[3 * n + i])
    x[3 * n + i], mem = drive_jump(blk, k // n, now, u[i], _memory(x, p, n, i))
    for m in range(DRIVE_MEMORY):
        x[(4 + m) * n + i] = mem[m]


_ROBOT_KERNELS = make_kernels(_robot_rhs, _robot_guard, _robot_jump)


@kernel()
def _robot_outputs(X, P, Y):
    """Outputs ``Y`` (B, 5n): the 4n positions and rates, then the joint torques at the link
    side, of the states ``X`` (B, nx)."""
    for b in range(X.shape[0]):
        p = P[b] if P.shape[0] > 1 else P[0]
        x = X[b]
        n, c0, g0, d0, b0 = _layout(p)
        for m in range(4 * n):
            Y[b, m] = x[m]
        for i in range(n):
            blk = p[d0 + DRIVE_LEN * i:d0 + DRIVE_LEN * (i + 1)]
            Y[b, 4 * n + i] = drive_torques(blk, x[i], x[n + i], x[2 * n + i], x[3 * n + i],
                                            0.0, _memory(x, p, n, i))[0]


@nb.njit(cache=True)
def _robot_energy(X, P, E):
    """Stored energy ``E`` (B,) of the states ``X`` (module docstring of the class)."""
    n = int(P[0, 0])
    w = np.empty((n, WORK_COLUMNS))
    M = np.empty((n, n))
    h = np.empty(n)
    for b in range(X.shape[0]):
        p = P[b] if P.shape[0] > 1 else P[0]
        x = X[b]
        n, c0, g0, d0, b0 = _layout(p)
        chain = matrix_view(p, c0, n, CHAIN_COLUMNS)
        chain_dynamics(chain, p[g0:d0], x[0:n], x[2 * n:3 * n], M, h, w)
        dq = x[2 * n:3 * n]
        e = 0.5 * dq @ (M @ dq) + chain_potential_energy(chain, p[g0:d0], x[0:n])
        for i in range(n):
            blk = p[d0 + DRIVE_LEN * i:d0 + DRIVE_LEN * (i + 1)]
            q = (x[n + i] - blk[D_RATIO] * x[i]) / blk[D_N]
            e += 0.5 * blk[D_JM] * x[3 * n + i] ** 2
            e += stiffness_energy(q, blk[D_A1], blk[D_A2], blk[D_KSW], blk[D_ASW])
        E[b] = e


class FlexibleJointRobot(HybridPlant):
    """n-DOF flexible-joint robot (module docstring).

    Parameters
    ----------
    chain : SerialChain
        The rigid links.
    drives : sequence
        One drive per joint: :class:`HarmonicDriveJoint` (its parameters are used),
        :class:`HarmonicDriveParameters` or :class:`LinearSpringDrive`.
    link_damping : array_like (n,), optional
        Viscous friction of the link bearings [N m s/rad]; default zero.
    max_step, event_tolerance, method
        Integration settings (:class:`~flexrobust.models.hybrid_rk.HybridPlant`); by default
        the step is ``0.4 / w_max`` (at most 1 ms) with ``w_max`` the fastest undamped mode at
        the largest drive stiffness up to the rated torque, in the initial posture.

    States (per joint, in blocks): link angles ``q``, motor angles ``q_m``, their rates, then
    (with harmonic drives) the memory ``q_rev``, ``tau_rev``, ``dir``, ``friction``,
    ``amplifier`` (:mod:`~flexrobust.models.harmonic_drive`). Inputs
    ``u``: amplifier commands [V] (harmonic drives) or motor torques [N m] (springs). Outputs:
    ``q``, ``q_m``, ``dq``, ``dq_m`` and the joint torques ``tau``.
    """

    def __init__(self, chain: SerialChain, drives, *, link_damping=None,
                 max_step: float | None = None, event_tolerance: float = 1e-10,
                 method: str = "dop853"):
        if not isinstance(chain, SerialChain):
            raise InputError(f"chain must be a SerialChain; got {type(chain).__name__}")
        drives = [_as_drive(d) for d in drives]
        n = chain.n
        if len(drives) != n:
            raise DimensionError(f"the robot has {n} joints but {len(drives)} drives were given")
        damping = np.zeros(n) if link_damping is None else np.asarray(link_damping, float)
        if damping.shape != (n,) or not np.all(np.isfinite(damping)) or np.any(damping < 0):
            raise ModelError(f"link_damping must be {n} finite values >= 0; got {link_damping!r}")
        self.chain, self.drives = chain, tuple(drives)
        self.link_damping = damping
        self.has_memory = any(isinstance(d, HarmonicDriveParameters) for d in drives)
        self._set_names()
        p = np.concatenate([[n, float(self.has_memory)], chain.packed().ravel(), chain.gravity,
                            np.concatenate([d.drive_block() for d in drives]), damping])
        super().__init__(_ROBOT_KERNELS, p, n_continuous=4 * n,
                         guard_kinds=np.repeat(DRIVE_GUARD_KINDS, n),
                         work_shape=(2 * n + 3, max(WORK_COLUMNS, n)),
                         max_step=1e-3 if max_step is None else max_step,
                         event_tolerance=event_tolerance, method=method)
        if max_step is None:
            self.max_step = self._default_step()

    # ----- construction -------------------------------------------------------------------
    @classmethod
    def from_dh(cls, dh, masses, inertias, coms=None, joints=None, *, theta_offset=None,
                gravity=None, names=None, **options) -> "FlexibleJointRobot":
        """Robot from a standard DH table (rows ``alpha, a, d``; see
        :meth:`SerialChain.from_dh` for the inertial arguments).

        ``joints`` is one drive for all joints, a sequence of one drive per joint, or ``None``
        (the default :class:`HarmonicDriveParameters` at every joint). ``options`` go to the
        constructor (``link_damping``, ``max_step``, ...).

        Examples
        --------
        >>> robot = FlexibleJointRobot.from_dh([[0.0], [0.5], [0.0]], [2.0],
        ...                                    [[0.01, 0.05, 0.05]],
        ...                                    joints=LinearSpringDrive(1e4, 3e-5))
        >>> robot.nx, robot.input_names
        (4, ('u_joint1',))
        """
        chain = SerialChain.from_dh(dh, masses, inertias, coms, theta_offset=theta_offset,
                                    gravity=gravity, names=names)
        return cls(chain, _drives_for(joints, chain.n), **options)

    @classmethod
    def from_urdf(cls, path, joints=None, *, gravity=None, **options) -> "FlexibleJointRobot":
        """Robot from a URDF file through Pinocchio.

        ``joints`` selects and drives the joints: ``None`` (every joint of the URDF, which
        must form one serial chain of revolute joints, each with the default harmonic drive),
        one drive for all, a sequence of drives (one per joint, in chain order), a sequence of
        joint names (default drives; all other joints are locked at zero, Pinocchio's
        ``buildReducedModel``) or a mapping ``{joint name: drive}``.
        """
        model = _load_urdf(path)
        names = [model.names[j] for j in range(1, model.njoints)]
        selected, drives = _select_joints(joints, names)
        if selected is not None:
            model = _reduced_model(model, names, selected)
        chain = SerialChain.from_pinocchio(model)
        if gravity is not None:
            chain = _with_gravity(chain, gravity)
        return cls(chain, _drives_for(drives, chain.n), **options)

    def _set_names(self):
        names = self.chain.names
        blocks = [f"q_{m}" for m in names], [f"q_m_{m}" for m in names]
        rates = [f"dq_{m}" for m in names], [f"dq_m_{m}" for m in names]
        states = blocks[0] + blocks[1] + rates[0] + rates[1]
        if self.has_memory:
            states += [f"{field}_{m}" for field in MEMORY_NAMES for m in names]
        self.state_names = tuple(states)
        self.input_names = tuple(f"u_{m}" for m in names)
        self.output_names = tuple(blocks[0] + blocks[1] + rates[0] + rates[1]
                                  + [f"tau_{m}" for m in names])

    def _default_step(self) -> float:
        n = self.chain.n
        k = np.array([d.max_tangent_stiffness() for d in self.drives])
        N = np.array([d.N if isinstance(d, HarmonicDriveParameters) else d.gear_ratio
                      for d in self.drives])
        r = np.array([d.ratio for d in self.drives])
        # torsion (q_m - r q)/N: stiffness matrix of (q, q_m)
        T = np.hstack([np.diag(-r / N), np.diag(1.0 / N)])
        K = T.T @ np.diag(k) @ T
        M = np.zeros((2 * n, 2 * n))
        M[:n, :n] = self.chain.mass_matrix(self.initial_state()[:n])
        M[n:, n:] = np.diag([self._params[0][self._drive_offset(i) + D_JM] for i in range(n)])
        w2 = np.linalg.eigvals(np.linalg.solve(M, K)).real
        return float(min(1e-3, 0.4 / np.sqrt(max(w2.max(), 1e-12))))

    def _drive_offset(self, i: int) -> int:
        return 5 + CHAIN_COLUMNS * self.chain.n + DRIVE_LEN * i

    @property
    def n_joints(self) -> int:
        return self.chain.n

    def initial_state(self) -> np.ndarray:
        """Links and motors at zero, at rest, virgin hysteresis memory, motors stuck (with
        friction), amplifiers free."""
        x = np.zeros(self.nx)
        n = self.chain.n
        if self.has_memory:
            for i, d in enumerate(self.drives):
                friction = isinstance(d, HarmonicDriveParameters) and d.tau_static > 0.0
                x[4 * n + i::n] = initial_memory(friction)
        return x

    def pinocchio_model(self):
        """The links as a Pinocchio model (the reference of the numba dynamics)."""
        return self.chain.to_pinocchio()

    # ----- equilibrium, signals -----------------------------------------------------------
    def equilibrium(self, q):
        """Static equilibrium with the links at ``q`` under gravity: ``(x, u)`` with the drives
        twisted to carry the gravity torques, the motors at rest and the inputs that hold them
        (hysteresis memory chosen so that the flex-spline torque lies on the spring curve)."""
        n = self.chain.n
        q = np.asarray(q, dtype=float)
        if q.shape != (n,):
            raise DimensionError(f"q must have shape ({n},); got {q.shape}")
        g = self.chain.gravity_torque(q)
        x = self.initial_state()
        u = np.empty(n)
        x[:n] = q
        for i, d in enumerate(self.drives):
            N = d.N if isinstance(d, HarmonicDriveParameters) else d.gear_ratio
            tau_f = g[i] * N / d.ratio
            if isinstance(d, HarmonicDriveParameters):
                torsion = d.torsion_at(tau_f)
                x[4 * n + i], x[5 * n + i] = torsion, tau_f
                current = tau_f / N / d.k_t
                if abs(current) > d.I_s:
                    raise ModelError(f"joint {self.chain.names[i]!r} cannot hold the posture: "
                                     f"it needs {abs(current):.3g} A > I_s = {d.I_s:g} A")
                u[i] = current / d.k_a
            else:
                torsion = tau_f / d.stiffness
                u[i] = tau_f / N
            x[n + i] = N * torsion + d.ratio * q[i]
        return x, u

    def _batch_rows(self, x):
        x = np.asarray(x, dtype=float)
        X = np.ascontiguousarray(x.reshape(-1, self.nx))
        if self.n_samples > 1 and X.shape[0] != self.n_samples:
            raise InputError(f"this plant holds {self.n_samples} parameter samples; give states "
                             f"with a leading batch axis of that length, got {x.shape}")
        return x, X

    def joint_torques(self, x) -> np.ndarray:
        """Joint torques at the link side [N m], shape ``(..., n)``."""
        return self.outputs(x, None)[..., 4 * self.chain.n:]

    def outputs(self, x, u) -> np.ndarray:
        x, X = self._batch_rows(x)
        Y = np.empty((X.shape[0], self.ny))
        _robot_outputs(X, self._params, Y)
        return Y.reshape(x.shape[:-1] + (self.ny,))

    def energy(self, x) -> np.ndarray:
        """Kinetic energy of links and rotors, elastic energy of the drive curves (without
        hysteresis) and gravitational potential [J]."""
        x, X = self._batch_rows(x)
        E = np.empty(X.shape[0])
        _robot_energy(X, self._params, E)
        return E.reshape(x.shape[:-1])

    # ----- linearisation ------------------------------------------------------------------
    def linearize(self, x_op=None, u_op=None, *, stiction: bool = True) -> ct.StateSpace:
        """Analytic linearisation about ``(x_op, u_op)``: Pinocchio's derivatives of the
        articulated-body algorithm for the links, analytic drive derivatives
        (:func:`~flexrobust.models.harmonic_drive.drive_jacobian`; ``stiction`` as there).
        Memory states have zero rows."""
        import pinocchio as pin

        x0, u0 = self._operating_point(x_op, u_op)
        n = self.chain.n
        A = np.zeros((self.nx, self.nx))
        B = np.zeros((self.nx, n))
        A[:2 * n, 2 * n:4 * n] = np.eye(2 * n)
        grad_tau = np.zeros((n, self.nx))
        tau = np.empty(n)
        for i in range(n):
            jac, t_link = self._drive_rows(x0, u0, i, stiction)
            cols = self._local_columns(i)
            for k, c in enumerate(cols):
                if c >= 0:
                    A[3 * n + i, c] += jac.motor[k]
                    grad_tau[i, c] += jac.link[k]
            B[3 * n + i, i] = jac.motor[6]
            tau[i] = t_link
        grad_tau[:, 2 * n:3 * n] -= np.diag(self.link_damping)
        tau -= self.link_damping * x0[2 * n:3 * n]
        model = self.pinocchio_model()
        data = model.createData()
        pin.computeABADerivatives(model, data, x0[:n], x0[2 * n:3 * n], tau)
        Minv = np.triu(data.Minv) + np.triu(data.Minv, 1).T
        A[2 * n:3 * n] = Minv @ grad_tau
        A[2 * n:3 * n, :n] += data.ddq_dq
        A[2 * n:3 * n, 2 * n:3 * n] += data.ddq_dv
        C = np.zeros((self.ny, self.nx))
        C[:4 * n, :4 * n] = np.eye(4 * n)
        C[4 * n:] = grad_tau + np.hstack([np.zeros((n, 2 * n)), np.diag(self.link_damping),
                                          np.zeros((n, self.nx - 3 * n))])
        return ct.ss(A, B, C, np.zeros((self.ny, n)), inputs=list(self.input_names),
                     outputs=list(self.output_names), states=list(self.state_names))

    def _local_columns(self, i):
        n = self.chain.n
        mem = [4 * n + i, 5 * n + i] if self.has_memory else [-1, -1]
        return [i, n + i, 2 * n + i, 3 * n + i] + mem

    def _drive_rows(self, x0, u0, i, stiction):
        n = self.chain.n
        blk = self._params[0][self._drive_offset(i):self._drive_offset(i) + DRIVE_LEN]
        mem = (tuple(x0[4 * n + i::n]) if self.has_memory else (0.0, 0.0, 1.0, 1.0, FREE))
        args = (blk, x0[i], x0[n + i], x0[2 * n + i], x0[3 * n + i], u0[i], mem)
        return drive_jacobian(*args, stiction), drive_torques(*args)[0]


def _drives_for(joints, n):
    if joints is None:
        return [HarmonicDriveParameters() for _ in range(n)]
    if isinstance(joints, (HarmonicDriveJoint, HarmonicDriveParameters, LinearSpringDrive)):
        return [joints] * n
    if isinstance(joints, Sequence) and not isinstance(joints, str):
        if len(joints) != n:
            raise DimensionError(f"give one drive per joint: the robot has {n} joints, "
                                 f"{len(joints)} drives were given")
        return list(joints)
    raise InputError(f"joints must be a drive, a sequence of drives or None; got "
                     f"{type(joints).__name__}")


def _load_urdf(path):
    import pinocchio as pin

    path = Path(path)
    if not path.is_file():
        raise ModelError(f"URDF file {str(path)!r} does not exist")
    try:
        return pin.buildModelFromUrdf(str(path))
    except (ValueError, RuntimeError, OSError) as err:
        raise ModelError(f"Pinocchio could not load the URDF {str(path)!r}: {err}") from err


def _select_joints(joints, names):
    """``(selected joint names or None, drives or None)`` from the ``joints`` argument."""
    if isinstance(joints, Mapping):
        selected = list(joints)
        drives = [joints[k] for k in selected]
    elif (isinstance(joints, Sequence) and not isinstance(joints, str) and joints
          and all(isinstance(j, str) for j in joints)):
        selected, drives = list(joints), None
    else:
        return None, joints
    unknown = [j for j in selected if j not in names]
    if unknown:
        raise ModelError(f"the URDF has no joint(s) {unknown}; its joints are {names}")
    return selected, drives


def _reduced_model(model, names, selected):
    import pinocchio as pin

    lock = [model.getJointId(j) for j in names if j not in selected]
    order = [j for j in names if j in selected]
    if order != list(selected):
        raise ModelError(f"list the joints in chain order {order}; got {list(selected)}")
    return pin.buildReducedModel(model, lock, pin.neutral(model))


def _with_gravity(chain, gravity):
    g = np.asarray(gravity, dtype=float)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise DimensionError(f"gravity must be a finite 3-vector; got {gravity!r}")
    return SerialChain(chain.rotations, chain.translations, chain.masses, chain.coms,
                       chain.inertias, g, chain.names)

