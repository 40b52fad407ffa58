"""Direct-drive RRR arm of 001 with a compliant base mounting and structural flexibility, and
its computed-torque (feedback-linearising) control, 001 eqs. (1)-(4) and (8).

The arm (001 sec. III, Table 1): waist, shoulder and elbow, gearless Dynaserv DM direct drives
with torque limits 60 / 30 / 15 N m, standard DH table ``alpha = [pi/2, 0, 0]``,
``a = [0, 0.200, 0.415] m``, ``d = [0.560, 0.169, 0.090] m``, ``theta_i = q_i``. Its FRFs
(001 Fig. 3) are a double integrator below about 20 Hz, a resonance near 28 Hz from the base
mounting ("insufficient stiffness in mounting the robot base to the floor") and more
resonances at higher frequencies, all varying with the posture of the other joints. This
model produces them with a lumped-flexibility multibody model, a serial chain of nine
revolute joints:

====  ===============  ============================================================
 idx  joint            meaning
====  ===============  ============================================================
  0   ``base_rx``      rocking of the whole robot on its floor mounting about x
  1   ``base_ry``      rocking about y (after ``base_rx``)
  2   ``base_rz``      torsion of the mounting about the vertical axis
  3   ``q1``           waist (actuated)
  4   ``q2``           shoulder (actuated)
  5   ``upper_bend``   out-of-plane bending of the upper arm at its root
  6   ``q3``           elbow (actuated)
  7   ``fore_bend``    out-of-plane bending of the forearm at its root
  8   ``fore_twist``   in-plane compliance of the forearm (elbow shaft) at its root
====  ===============  ============================================================

The elastic joints are linear springs with light damping. Because the arm's inertia about
every elastic axis depends on ``q2`` and ``q3``, so do the resonance and anti-resonance
frequencies seen by each joint: this is what makes the 16 measured FRFs of 001 differ. The
two-sample input delay and the ~1e-5 rad encoder quantisation are simulator settings; their
defaults are attributes (:meth:`DirectDriveArm.simulation_settings`).

Inertial parameters (the paper's reference [10] is not available; values chosen to be
plausible for this arm and documented here): pedestal with the waist stator 60 kg
(torsional inertia 2 kg m^2 about the vertical axis); link 1 (waist rotor, column, shoulder
stator) 15 kg; shoulder rotor hub 3 kg; upper arm with the elbow stator 5 kg (centre of mass
0.10 m from the shoulder); elbow hub with the elbow rotor 1.5 kg; forearm 2.2 kg (centre 0.18 m
from the elbow). The shoulder then needs at most about 17 N m against gravity, and the quintic
task of 001 (pi rad in 1 s) under a computed-torque PD peaks at about 23 / 28 / 9 N m, close to
the 60 / 30 / 15 N m limits ("the full authority of the drives", 001 sec. V), with tracking
errors of 1.3 / 2.4 / 3.3 mrad (the paper's best PD: 2.7 / 2.8 / 7 mrad). Spring constants: mounting
torsion 6.2e4 N m/rad (28 Hz with the 2 kg m^2 base), rocking 8e5 N m/rad (about 35-45 Hz
with posture), bending and shaft compliances 1.2e5, 5.5e4, 6e4 N m/rad (anti-resonances and
resonances between about 100 and 400 Hz, the highest being the elbow rotor, 0.012 kg m^2,
against the forearm);
2 % damping; joint viscous friction 0.3 / 0.15 / 0.05 N m s/rad (Coulomb friction is not
modelled: 001 identifies at constant speed to keep it out of the data).
"""

from __future__ import annotations

from typing import NamedTuple

import control as ct
import numba as nb
import numpy as np

from ..errors import DimensionError, InputError, ModelError
from ._jit import kernel, matrix_view
from .hybrid_rk import GUARD_SIG, JUMP_SIG, RHS_SIG, HybridPlant, make_kernels
from .serial_chain import (CHAIN_COLUMNS, WORK_COLUMNS, SerialChain, chain_dynamics,
                           chain_potential_energy, cholesky_solve)

__all__ = ["DirectDriveArm", "ComputedTorqueController", "DirectDriveSettings"]

DH_001 = np.array([[np.pi / 2, 0.0, 0.0],      # alpha [rad]
                   [0.0, 0.200, 0.415],         # a [m]
                   [0.560, 0.169, 0.090]])      # d [m]
TORQUE_LIMITS_001 = np.array([60.0, 30.0, 15.0])
JOINT_NAMES = ("base_rx", "base_ry", "base_rz", "q1", "q2", "upper_bend", "q3", "fore_bend",
               "fore_twist")
ACTUATED = (3, 4, 6)
ELASTIC = (0, 1, 2, 5, 7, 8)

# default elastic stiffnesses [N m/rad] and damping ratios, per elastic joint
_STIFFNESS = {"base_rx": 8.0e5, "base_ry": 8.0e5, "base_rz": 6.2e4, "upper_bend": 1.2e5,
              "fore_bend": 5.5e4, "fore_twist": 6.0e4}
_DAMPING_RATIO = 0.02
_VISCOUS = (0.3, 0.15, 0.05)


def _bodies(dh):
    """``(joint type, placement (R, p), mass, com, inertia)`` of the nine bodies, in the
    frame of the body each joint moves (module docstring); ``dh`` gives the geometry."""
    alpha, a, d = dh

    def rot_x(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=float)

    eye, zero = np.eye(3), np.zeros(3)
    diag = np.diag
    return [
        ("RX", (eye, zero), 0.0, zero, np.zeros((3, 3))),
        ("RY", (eye, zero), 0.0, zero, np.zeros((3, 3))),
        ("RZ", (eye, zero), 60.0, np.array([0.0, 0.0, 0.30]), diag([2.5, 2.5, 2.0])),
        # waist: DH frame 0 at the floor; link 1 up to the shoulder axis
        ("RZ", (eye, zero), 15.0, np.array([0.0, -0.05, 0.45]), diag([0.30, 0.30, 0.15])),
        # shoulder: X_1 = Tz(d1) Tx(a1) Rx(alpha1)
        ("RZ", (rot_x(alpha[0]), np.array([a[0], 0.0, d[0]])), 3.0,
         np.array([0.0, 0.0, 0.08]), diag([0.010, 0.010, 0.015])),
        # upper arm root on the shoulder axis at d2, bending about y
        ("RY", (eye, np.array([0.0, 0.0, d[1]])), 5.0, np.array([0.10, 0.0, 0.0]),
         diag([0.010, 0.040, 0.040])),
        # elbow at a2 along the upper arm; X_2 rotation Rx(alpha2)
        ("RZ", (rot_x(alpha[1]), np.array([a[1], 0.0, 0.0])), 1.5,
         np.array([0.0, 0.0, 0.04]), diag([0.008, 0.008, 0.012])),
        # forearm root on the elbow axis at d3: out-of-plane bending, then in-plane
        ("RY", (eye, np.array([0.0, 0.0, d[2]])), 0.0, zero, np.zeros((3, 3))),
        ("RZ", (eye, zero), 2.2, np.array([0.18, 0.0, 0.0]), diag([0.003, 0.035, 0.035])),
    ]


def _pinocchio_arm(dh, gravity):
    import pinocchio as pin

    model = pin.Model()
    joint_models = {"RX": pin.JointModelRX, "RY": pin.JointModelRY, "RZ": pin.JointModelRZ}
    parent = 0
    for name, (kind, (R, p), m, c, I) in zip(JOINT_NAMES, _bodies(dh)):
        parent = model.addJoint(parent, joint_models[kind](), pin.SE3(R, p), name)
        model.addJointFrame(parent)
        model.appendBodyToJoint(parent, pin.Inertia(m, c, I), pin.SE3.Identity())
    model.gravity = pin.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
    return model


class DirectDriveSettings(NamedTuple):
    """Simulator settings of the 001 experiment (keyword arguments of
    :func:`flexrobust.sim.simulate`).

    Attributes
    ----------
    dt : float
        Controller sample period [s] (1 kHz).
    input_delay : int
        Input delay in samples (two).
    quantization : ndarray (3,)
        Encoder quantisation step of each joint [rad].
    saturation : ndarray (3,)
        Torque limits [N m].
    """

    dt: float
    input_delay: int
    quantization: np.ndarray
    saturation: np.ndarray


# ---------------------------------------------------------------------------------------------
# kernels. Parameter vector: [n, chain (n x 25), gravity (3), input index (n; -1 elastic),
# stiffness (n), damping (n)]; work (2n + 3, max(WORK_COLUMNS, n)) as in flexible_joint
# ---------------------------------------------------------------------------------------------
@kernel(inline=True)
def _arm_layout(p):
    n = int(p[0])
    c0 = 1
    g0 = c0 + CHAIN_COLUMNS * n
    i0 = g0 + 3
    return n, c0, g0, i0, i0 + n, i0 + 2 * n


@kernel(RHS_SIG)
def _arm_rhs(x, u, p, dx, w):
    n, c0, g0, i0, k0, b0 = _arm_layout(p)
    chain = matrix_view(p, c0, n, CHAIN_COLUMNS)
    M = w[n:2 * n]
    h = w[2 * n]
    rhs = w[2 * n + 1]
    sol = w[2 * n + 2]
    chain_dynamics(chain, p[g0:i0], x[0:n], x[n:2 * n], M, h, w[0:n])
    for i in range(n):
        k = int(p[i0 + i])
        tau = u[k] if k >= 0 else 0.0
        rhs[i] = tau - p[k0 + i] * x[i] - p[b0 + i] * x[n + i] - h[i]
        dx[i] = x[n + i]
    ok = cholesky_solve(M, rhs, sol)
    for i in range(n):
        dx[n + i] = sol[i] if ok else np.nan


@kernel(GUARD_SIG)
def _arm_guard(x0, x, u, p, g, w):
    pass


@kernel(JUMP_SIG)
def _arm_jump(x, k, u, p, w):
    pass


_ARM_KERNELS = make_kernels(_arm_rhs, _arm_guard, _arm_jump)


@nb.njit(cache=True)
def _arm_energy(X, P, E):
    for b in range(X.shape[0]):
        p = P[b] if P.shape[0] > 1 else P[0]
        x = X[b]
        n, c0, g0, i0, k0, b0 = _arm_layout(p)
        chain = matrix_view(p, c0, n, CHAIN_COLUMNS)
        M = np.empty((n, n))
        h = np.empty(n)
        chain_dynamics(chain, p[g0:i0], x[0:n], x[n:2 * n], M, h, np.empty((n, WORK_COLUMNS)))
        dq = x[n:2 * n]
        e = 0.5 * dq @ (M @ dq) + chain_potential_energy(chain, p[g0:i0], x[0:n])
        for i in range(n):
            e += 0.5 * p[k0 + i] * x[i] ** 2
        E[b] = e


class DirectDriveArm(HybridPlant):
    """The direct-drive RRR arm of 001 with base and structural flexibility (module
    docstring).

    Parameters
    ----------
    stiffness : dict, optional
        Spring constants of elastic joints to change, by name [N m/rad].
    damping_ratio : float
        Modal damping ratio of each elastic joint (``c = 2 zeta sqrt(k J)`` with ``J`` the
        inertia about that joint's axis in the nominal posture).
    viscous : array_like (3,)
        Joint viscous friction of the drives [N m s/rad].
    gravity : array_like (3,)
        Gravity in the base frame [m/s^2].
    max_step, method
        Integration settings (:class:`~flexrobust.models.hybrid_rk.HybridPlant`).

    Attributes
    ----------
    dh : ndarray (3, 3)
        DH table of 001 Table 1, rows ``alpha`` [rad], ``a`` [m], ``d`` [m].
    torque_limits : ndarray (3,)
        60, 30, 15 N m.
    sample_time, input_delay, encoder_resolution
        1 ms, 2 samples, 1e-5 rad (001 sec. III).
    rigid_model : SerialChain
        The rigid 3-DOF arm (elastic joints locked) used by the computed-torque law.

    States: the nine joint angles in chain order, then their rates. Inputs: drive torques
    ``tau1..tau3`` [N m]. Outputs: encoder angles ``q1..q3`` [rad].

    Examples
    --------
    >>> arm = DirectDriveArm()
    >>> arm.dh[1]                      # a [m]
    array([0.   , 0.2  , 0.415])
    """

    input_names = ("tau1", "tau2", "tau3")
    output_names = ("q1", "q2", "q3")

    def __init__(self, *, stiffness: dict | None = None, damping_ratio: float = _DAMPING_RATIO,
                 viscous=_VISCOUS, gravity=(0.0, 0.0, -9.81), max_step: float | None = None,
                 method: str = "dop853"):
        import pinocchio as pin

        self.dh = DH_001.copy()
        self.torque_limits = TORQUE_LIMITS_001.copy()
        self.sample_time = 1e-3
        self.input_delay = 2
        self.encoder_resolution = 1e-5
        k = _elastic_stiffness(stiffness)
        visc = np.asarray(viscous, dtype=float)
        if visc.shape != (3,) or not np.all(np.isfinite(visc)) or np.any(visc < 0):
            raise ModelError(f"viscous must be three finite values >= 0; got {viscous!r}")
        if not (np.isfinite(damping_ratio) and damping_ratio >= 0):
            raise ModelError(f"damping_ratio must be >= 0; got {damping_ratio!r}")
        self._pin_model = _pinocchio_arm(self.dh, gravity)
        self.chain = SerialChain.from_pinocchio(self._pin_model)
        locked = [self._pin_model.getJointId(JOINT_NAMES[i]) for i in ELASTIC]
        rigid = pin.buildReducedModel(self._pin_model, locked, pin.neutral(self._pin_model))
        self.rigid_model = SerialChain.from_pinocchio(rigid)
        n = self.chain.n
        self.stiffness = k
        self.damping = self._damping(k, damping_ratio, visc)
        index = -np.ones(n)
        index[list(ACTUATED)] = [0, 1, 2]
        self.state_names = tuple(JOINT_NAMES) + tuple("d" + j for j in JOINT_NAMES)
        p = np.concatenate([[n], self.chain.packed().ravel(), self.chain.gravity, index, k,
                            self.damping])
        super().__init__(_ARM_KERNELS, p, n_continuous=2 * n, guard_kinds=np.zeros(0, int),
                         work_shape=(2 * n + 3, max(WORK_COLUMNS, n)),
                         max_step=1e-3 if max_step is None else max_step,
                         event_tolerance=1e-10, method=method)
        if max_step is None:
            self.max_step = self._default_step()

    def _damping(self, k, zeta, viscous):
        """Joint damping vector: ``2 zeta sqrt(k J_ii)`` for elastic joints (``J_ii`` from the
        mass matrix in the nominal posture), viscous friction for the drives."""
        M = self.chain.mass_matrix(np.zeros(self.chain.n))
        c = 2.0 * zeta * np.sqrt(k * np.diag(M))
        c[list(ACTUATED)] = viscous
        return c

    def _default_step(self) -> float:
        M = self.chain.mass_matrix(np.zeros(self.chain.n))
        w2 = np.linalg.eigvals(np.linalg.solve(M, np.diag(self.stiffness))).real
        return float(min(1e-3, 0.4 / np.sqrt(max(w2.max(), 1e-12))))

    # ----- settings, signals ------------------------------------------------------------
    def simulation_settings(self) -> DirectDriveSettings:
        """The 001 loop settings for :func:`flexrobust.sim.simulate`
        (``simulate(arm, ctrl, T, **arm.simulation_settings()._asdict())``)."""
        return DirectDriveSettings(self.sample_time, self.input_delay,
                                   np.full(3, self.encoder_resolution), self.torque_limits)

    def outputs(self, x, u) -> np.ndarray:
        return np.asarray(x, dtype=float)[..., list(ACTUATED)]

    def energy(self, x) -> np.ndarray:
        """Kinetic, elastic and gravitational energy [J]."""
        x = np.asarray(x, dtype=float)
        X = np.ascontiguousarray(x.reshape(-1, self.nx))
        E = np.empty(X.shape[0])
        _arm_energy(X, self._params, E)
        return E.reshape(x.shape[:-1])

    def state_at(self, posture, velocity=None) -> np.ndarray:
        """State with the drives at ``posture`` (3,), elastic joints at their static
        deflection under gravity, and drive rates ``velocity`` (zero by default)."""
        x = self.equilibrium(posture)[0]
        if velocity is not None:
            x[self.chain.n + np.array(ACTUATED)] = _three(velocity, "velocity")
        return x

    def equilibrium(self, posture):
        """Static equilibrium at the drive angles ``posture``: ``(x, tau)`` with the elastic
        deflections solving ``K e = -g_e(q, e)`` and the drive torques holding gravity."""
        q_a = _three(posture, "posture")
        n = self.chain.n
        q = np.zeros(n)
        q[list(ACTUATED)] = q_a
        el = list(ELASTIC)
        for _ in range(50):
            g = self.chain.gravity_torque(q)
            new = -g[el] / self.stiffness[el]
            done = np.max(np.abs(new - q[el])) <= 1e-14
            q[el] = new
            if done:
                break
        x = np.zeros(self.nx)
        x[:n] = q
        return x, self.chain.gravity_torque(q)[list(ACTUATED)]

    # ----- computed torque, 001 eq. (2) ----------------------------------------------------
    def computed_torque(self, q, qd, u) -> np.ndarray:
        """``tau = M_hat(q) u + h_hat(q, qd)`` with the rigid model (and the drives' viscous
        friction), 001 eq. (2); batched over leading axes of ``(..., 3)`` arrays."""
        q, qd, u = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (q, qd, u)))
        if q.shape[-1:] != (3,):
            raise DimensionError(f"q, qd and u must have shape (..., 3); got {q.shape}")
        flat = [a.reshape(-1, 3) for a in (q, qd, u)]
        out = np.empty_like(flat[0])
        visc = self.damping[list(ACTUATED)]
        for k in range(out.shape[0]):
            out[k] = self.rigid_model.inverse_dynamics(flat[0][k], flat[1][k], flat[2][k])
        return (out + visc * flat[1]).reshape(q.shape)

    # ----- linearisation ------------------------------------------------------------------
    def linearize(self, x_op=None, u_op=None, *, posture=None,
                  computed_torque: bool = False) -> ct.StateSpace:
        """Analytic linearisation (Pinocchio's derivatives of the articulated-body algorithm).

        Parameters
        ----------
        x_op, u_op : array_like, optional
            Operating point (state, torques); by default the equilibrium at ``posture``
            (or at the zero posture).
        posture : array_like (3,), optional
            Drive angles of a static operating point (:meth:`equilibrium`).
        computed_torque : bool
            Linearise the arm under the law ``tau = M_hat(q) u + h_hat(q, qd)`` evaluated at
            the arm's own angles and rates: the input is then ``u`` [rad/s^2], and the result
            is the plant ``P(s)`` of 001 eq. (4) (without the input delay).
        """
        if posture is not None and x_op is not None:
            raise InputError("give either x_op or posture, not both")
        if x_op is None:
            x_op, tau_eq = self.equilibrium(np.zeros(3) if posture is None else posture)
            u_op = tau_eq if u_op is None else u_op
        x0, u0 = self._operating_point(x_op, u_op)
        A, B = self._torque_jacobians(x0, u0)
        if computed_torque:
            A, B = self._under_computed_torque(A, B, x0, u0)
        C = np.zeros((3, self.nx))
        C[[0, 1, 2], list(ACTUATED)] = 1.0
        inputs = ["u1", "u2", "u3"] if computed_torque else list(self.input_names)
        return ct.ss(A, B, C, np.zeros((3, 3)), inputs=inputs,
                     outputs=list(self.output_names), states=list(self.state_names))

    def _torque_jacobians(self, x0, u0):
        import pinocchio as pin

        n = self.chain.n
        q, v = x0[:n], x0[n:]
        tau = -self.stiffness * q - self.damping * v
        tau[list(ACTUATED)] += u0
        model = self.chain.to_pinocchio()
        data = model.createData()
        pin.computeABADerivatives(model, data, q, v, tau)
        Minv = np.triu(data.Minv) + np.triu(data.Minv, 1).T
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = data.ddq_dq - Minv @ np.diag(self.stiffness)
        A[n:, n:] = data.ddq_dv - Minv @ np.diag(self.damping)
        B = Minv[:, list(ACTUATED)]
        return A, np.vstack([np.zeros((n, 3)), B])

    def _under_computed_torque(self, A, B, x0, u0):
        """Chain rule through ``tau = M_hat(q_a) u + h_hat(q_a, dq_a)``."""
        import pinocchio as pin

        n = self.chain.n
        act = list(ACTUATED)
        q_a, v_a = x0[act], x0[n + np.array(act)]
        model = self.rigid_model.to_pinocchio()
        data = model.createData()
        # u_op = M_hat^-1 (tau_op - h_hat): the acceleration input that gives the torque
        M = pin.crba(model, data, q_a)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(model, data, q_a, v_a) + self.damping[act] * v_a
        a = np.linalg.solve(M, u0 - h)
        dtau_dq, dtau_dv, _ = pin.computeRNEADerivatives(model, data, q_a, v_a, a)
        A = A.copy()
        A[:, act] += B @ dtau_dq
        A[:, n + np.array(act)] += B @ (dtau_dv + np.diag(self.damping[act]))
        return A, B @ M

    def plant_frf(self, omega, posture, *, delay: bool = True) -> np.ndarray:
        """Frequency response ``P(j w)`` (nw, 3, 3) from ``u`` to ``q`` under computed torque
        at ``posture`` (001 eq. (4)), with the input delay of ``input_delay`` samples."""
        from ..lti.freqresp import as_omega, freqresp

        w = as_omega(omega)
        P = freqresp(self.linearize(posture=posture, computed_torque=True), w)
        if delay:
            P = P * np.exp(-1j * w * self.input_delay * self.sample_time)[:, None, None]
        return P


def _three(value, name):
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise DimensionError(f"{name} must be three finite joint values; got {value!r}")
    return arr


def _elastic_stiffness(changes):
    k = np.zeros(len(JOINT_NAMES))
    values = dict(_STIFFNESS)
    for name, value in (changes or {}).items():
        if name not in values:
            raise ModelError(f"unknown elastic joint {name!r}; the elastic joints are "
                             f"{sorted(values)}")
        values[name] = value
    for name, value in values.items():
        if not (np.isfinite(value) and value > 0.0):
            raise ModelError(f"stiffness of {name!r} = {value!r} must be > 0")
        k[JOINT_NAMES.index(name)] = value
    return k


class ComputedTorqueController:
    """The feedback-linearising control of 001, eqs. (2) and (8), as a controller for
    :func:`flexrobust.sim.simulate`:
    ``u = qdd_r + K_p (q_r - q) + K_d (qd_r - qd) + n``, ``tau = M_hat u + h_hat``.

    Parameters
    ----------
    arm : DirectDriveArm
        Provides the rigid model ``M_hat``, ``h_hat``.
    kp, kd : array_like (3,)
        Position and velocity gains [1/s^2, 1/s].
    trajectory : object, optional
        Reference with ``__call__(t)`` and ``derivative(t, k)`` (``flexrobust.sim.trajectories``);
        without it the reference ``r`` of the simulator is used with zero rate and acceleration.
    excitation : callable, optional
        ``n(t) -> (3,)`` added to ``u`` (random excitation of one joint, 001 sec. II).
    along_reference : bool
        Evaluate ``M_hat`` and ``h_hat`` along the reference (001: to keep encoder noise out of
        the identification) instead of at the measured angles.

    The joint rates are backward differences of the measured (quantised) angles.
    """

    def __init__(self, arm: DirectDriveArm, kp, kd, *, trajectory=None, excitation=None,
                 along_reference: bool = True):
        self.arm = arm
        self.kp, self.kd = _three(kp, "kp"), _three(kd, "kd")
        self.trajectory, self.excitation = trajectory, excitation
        self.along_reference = bool(along_reference)
        self.reset()

    def reset(self):
        self._q_prev = None
        self._t_prev = None
        self.last_u = np.zeros(3)

    def _reference(self, t, r):
        if self.trajectory is None:
            return np.asarray(r, dtype=float)[:3], np.zeros(3), np.zeros(3)
        return tuple(np.asarray(self.trajectory.derivative(t, k), dtype=float).reshape(3)
                     for k in (0, 1, 2))

    def step(self, t, y, r):
        q = np.asarray(y, dtype=float)
        if q.shape != (3,):
            raise DimensionError(f"ComputedTorqueController handles one arm; got y of shape "
                                 f"{q.shape}")
        q_r, qd_r, qdd_r = self._reference(t, r)
        qd = np.zeros(3) if self._q_prev is None else (q - self._q_prev) / (t - self._t_prev)
        self._q_prev, self._t_prev = q.copy(), t
        u = qdd_r + self.kp * (q_r - q) + self.kd * (qd_r - qd)
        if self.excitation is not None:
            u = u + np.asarray(self.excitation(t), dtype=float)
        self.last_u = u
        if self.along_reference:
            return self.arm.computed_torque(q_r, qd_r, u)
        return self.arm.computed_torque(q, qd, u)
