"""The hybrid Runge-Kutta integrator on problems with closed-form solutions: the dense output
of each tableau and the location of continuous events on it."""

import numba as nb
import numpy as np
import pytest
from scipy.linalg import expm

from flexrobust.errors import InputError
from flexrobust.models import hybrid_rk as hr

ZETA = 0.1
CENTRE = 0.1


@nb.njit(hr.RHS_SIG)
def _damped_rhs(x, u, p, dx, w):
    dx[0] = x[1]
    dx[1] = -x[0] - 2.0 * ZETA * x[1]


@nb.njit(hr.RHS_SIG)
def _reversing_rhs(x, u, p, dx, w):
    # x'' = -(x - CENTRE s): the centre follows the direction s of the last half swing
    dx[0] = x[1]
    dx[1] = -(x[0] - CENTRE * x[2])
    dx[2] = 0.0


@nb.njit(hr.GUARD_SIG)
def _reversing_guard(x0, x, u, p, g, w):
    g[0] = x[2] * x[1]                       # >= 0 while moving in the direction s


@nb.njit(hr.JUMP_SIG)
def _reversing_jump(x, k, u, p, w):
    x[2] = -x[2]


class _OneGuardPlant(hr.HybridPlant):
    """Two continuous states (x, v), one memory state, one guard of kind ``KIND``, event-time
    tolerance ``TTOL``."""

    input_names = ("u",)
    output_names = ("x",)

    def __init__(self, max_step, method):
        super().__init__(self.KERNELS, np.zeros(1), n_continuous=2, guard_kinds=(self.KIND,),
                         work_shape=(1, 1), max_step=max_step, event_tolerance=self.TTOL,
                         method=method)

    def outputs(self, x, u):
        return x[..., :1]


class _ReversingOscillator(_OneGuardPlant):
    """Swings about +-CENTRE, the sign flipping at every velocity reversal (a continuous
    event of kind 0: the force jumps by 2 CENTRE, like Coulomb friction reversing with the
    velocity): from rest at -1 the turning points are at t = k pi with |x| = 1 + 2 CENTRE k."""

    state_names = ("x", "v", "s")
    KERNELS = hr.make_kernels(_reversing_rhs, _reversing_guard, _reversing_jump)
    KIND = 0
    TTOL = 1e-10         # the plants' default: continuous events do not depend on it


def _exact_reversing(t):
    k = np.floor(t / np.pi)
    amplitude = 1.0 + 2.0 * CENTRE * k + CENTRE
    s = np.where(k % 2 == 0, 1.0, -1.0)
    tau = t - k * np.pi
    return CENTRE * s - s * amplitude * np.cos(tau), s * amplitude * np.sin(tau)


def _dense_error(method, h, theta=0.37):
    A, b, _, _, A_dense, Q = hr.tableau(method)
    x = np.array([1.0, 0.0])
    K = np.zeros((b.size + A_dense.shape[0], 2))
    F = np.zeros((Q.shape[0], 2))
    xs, x1, out = np.zeros(2), np.zeros(2), np.zeros(2)
    u, p, w = np.zeros(1), np.zeros(1), np.zeros((1, 1))
    hr._rk_step(_damped_rhs, x, u, p, h, 2, A, b, K, xs, x1, w, False)
    rows = hr._dense_rows(_damped_rhs, x, u, p, h, 2, A_dense, Q, K, F, xs, w)
    np.testing.assert_allclose(F[0], x1 - x, rtol=1e-13)           # ends at the step
    hr._dense_state(x, F, rows, theta, 2, out)
    Ac = np.array([[0.0, 1.0], [-1.0, -2.0 * ZETA]])
    return np.abs(out - expm(Ac * theta * h) @ x).max()


@pytest.mark.parametrize("method, local_order", [("dop853", 8), ("rk4", 4), ("rk3", 3)])
def test_dense_output_has_the_stated_local_order(method, local_order):
    """Inside one step the dense output errs by O(h^(q+1)) against the exact flow of a damped
    oscillator (q = 7 for the continuous extension of DOP853, 3 for that of RK4, 2 for the
    quadratic of RK3), so that an event state taken from it keeps the global order of the
    method."""
    e1, e2 = _dense_error(method, 0.4), _dense_error(method, 0.2)
    assert e2 < e1
    assert np.log2(e1 / e2) > local_order - 0.5


@pytest.mark.parametrize("method, order, step, bound", [("dop853", 8, 0.25, 1e-10),
                                                       ("rk4", 4, 0.025, 5e-7),
                                                       ("rk3", 3, 0.025, 2e-5)])
def test_continuous_events_located_on_the_dense_output_keep_the_order(method, order, step,
                                                                      bound):
    """Three velocity reversals at t = k pi (inside steps, between samples of 0.5): each is
    located, and the error at t = 10 against the closed form falls with the step at the
    method's order."""
    errors = []
    for h in (step, step / 2):
        plant = _ReversingOscillator(h, method)
        x = np.array([-1.0, 0.0, 1.0])
        flips = 0
        for _ in range(20):
            s = x[2]
            x = plant.advance(x, np.zeros(1), 0.5)
            flips += x[2] != s
        assert flips == 3                                      # pi, 2 pi, 3 pi before t = 10
        errors.append(np.abs(x[:2] - np.array(_exact_reversing(10.0))).max())
    assert errors[0] < bound
    assert np.log2(errors[0] / errors[1]) > order - 1.0


THRESHOLDS = (0.336, 0.318)
KICK = 0.2


@nb.njit(hr.RHS_SIG)
def _kicked_rhs(x, u, p, dx, w):
    dx[0] = x[1]
    dx[1] = -x[0]
    dx[2] = 0.0
    dx[3] = 0.0


@nb.njit(hr.GUARD_SIG)
def _kicked_guard(x0, x, u, p, g, w):
    # >= 0 until x falls below threshold k for the first time (memory x[2 + k] = 0)
    g[0] = x[0] - THRESHOLDS[0] if x[2] == 0.0 else 1.0
    g[1] = x[0] - THRESHOLDS[1] if x[3] == 0.0 else 1.0


@nb.njit(hr.JUMP_SIG)
def _kicked_jump(x, k, u, p, w):
    x[2 + k] = 1.0
    x[1] -= KICK


class _KickedOscillator(hr.HybridPlant):
    """x'' = -x from (1, 0), kicked by -KICK in velocity as x falls through each of two close
    thresholds: two continuous events 0.02 s apart, whose times the final state depends on."""

    state_names = ("x", "v", "crossed_0", "crossed_1")
    input_names = ("u",)
    output_names = ("x",)

    def __init__(self, max_step, method):
        super().__init__(hr.make_kernels(_kicked_rhs, _kicked_guard, _kicked_jump), np.zeros(1),
                         n_continuous=2, guard_kinds=(0, 0), work_shape=(1, 1),
                         max_step=max_step, event_tolerance=1e-10, method=method)

    def outputs(self, x, u):
        return x[..., :1]


def _exact_kicked(t):
    """Closed form of :class:`_KickedOscillator`: ``(x, v)`` at ``t`` and the event times."""
    x, v, now, times = 1.0, 0.0, 0.0, []
    for a in THRESHOLDS:
        r, phase = np.hypot(x, v), np.arctan2(-v, x)         # x = r cos(phase + s)
        s = np.arccos(a / r) - phase
        now += s
        x, v = a, -r * np.sin(phase + s) - KICK
        times.append(now)
    r, phase = np.hypot(x, v), np.arctan2(-v, x)
    s = t - now
    return np.array([r * np.cos(phase + s), -r * np.sin(phase + s)]), times


@pytest.mark.parametrize("method, order, step", [("dop853", 8, 0.6), ("rk4", 4, 0.05),
                                                 ("rk3", 3, 0.05)])
def test_two_events_inside_one_step(method, order, step):
    """Both kicks fall inside one step, the second in the rest of it after the first: both
    are located on the dense outputs, and the error at t = 3 falls with the step at the
    method's order."""
    exact, times = _exact_kicked(3.0)
    errors = []
    for h in (step, step / 2):                       # steps of 3.0 s / whole numbers
        assert np.floor(times[0] / h) == np.floor(times[1] / h)       # one step holds both
        x = _KickedOscillator(h, method).advance(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(1),
                                                 3.0)
        assert np.all(x[2:] == 1.0)
        errors.append(np.abs(x[:2] - exact).max())
    assert np.log2(errors[0] / errors[1]) > order - 1.0


FORCE = 0.3


@nb.njit(hr.RHS_SIG)
def _relay_rhs(x, u, p, dx, w):
    # x'' = -x - FORCE m: a relay force that jumps when x changes sign (m is the side)
    dx[0] = x[1]
    dx[1] = -x[0] - FORCE * x[2]
    dx[2] = 0.0


@nb.njit(hr.GUARD_SIG)
def _relay_guard(x0, x, u, p, g, w):
    g[0] = x[2] * x[0]                       # >= 0 while x stays on the side m


@nb.njit(hr.JUMP_SIG)
def _relay_jump(x, k, u, p, w):
    x[2] = -x[2]


class _RelayOscillator(_OneGuardPlant):
    """An oscillator under a relay force: the right-hand side jumps at x = 0 (an event of
    kind 1). On the side m the state circles the centre -FORCE m, so from rest at 1 it
    crosses zero at t = arccos(FORCE / 1.3) with speed (1.3^2 - FORCE^2)^(1/2)."""

    state_names = ("x", "v", "m")
    KERNELS = hr.make_kernels(_relay_rhs, _relay_guard, _relay_jump)
    KIND = 1
    TTOL = 1e-13         # the switch is located to it


def _exact_relay(t):
    """Closed form of :class:`_RelayOscillator` from (1, 0, +1): on each side the motion is a
    circle about -FORCE m, entered at x = 0; returns ``(x, v)`` at ``t`` and the number of
    switches before."""
    x, v, m, now, switches = 1.0, 0.0, 1.0, 0.0, 0
    while True:
        c = -FORCE * m
        r = np.hypot(x - c, v)
        phase = np.arctan2(-v, x - c)          # x - c = r cos(phase + s), v = -r sin(...)
        # next crossing of x = 0 (cos(phase + s) = -c / r), not the one the state sits on
        roots = np.array([1.0, -1.0]) * np.arccos(-c / r) - phase
        s = np.min(np.where(roots % (2.0 * np.pi) > 1e-9, roots % (2.0 * np.pi), np.inf))
        if now + s >= t:
            s = t - now
            return np.array([c + r * np.cos(phase + s), -r * np.sin(phase + s)]), switches
        now += s
        x, v, m, switches = 0.0, -r * np.sin(phase + s), -m, switches + 1


@pytest.mark.parametrize("method, order, step", [("dop853", 8, 0.5), ("rk4", 4, 0.025),
                                                 ("rk3", 3, 0.025)])
def test_discontinuous_events_are_bracketed_and_keep_the_order(method, order, step):
    """The relay switches (kind 1) are bracketed to 1e-13 s by re-integration, so the error
    at t = 10 against the closed form falls with the step at the method's order."""
    exact, n_switches = _exact_relay(10.0)
    errors = []
    for h in (step, step / 2):
        plant = _RelayOscillator(h, method)
        x = np.array([1.0, 0.0, 1.0])
        switches = 0
        for _ in range(20):
            m = x[2]
            x = plant.advance(x, np.zeros(1), 0.5)
            switches += x[2] != m
        assert switches == n_switches
        errors.append(np.abs(x[:2] - exact).max())
    assert np.log2(errors[0] / errors[1]) > order - 1.0


STIFFNESS = (1.0, 2.25)     # loading (s = +1) and unloading (s = -1) stiffness of the branch


@nb.njit
def _branch_force(x, x_rev, f_rev, s):
    # F = F* + k_s (x - x*): the branch of direction s from the reversal point (x*, F*)
    return f_rev + (STIFFNESS[0] if s > 0.0 else STIFFNESS[1]) * (x - x_rev)


@nb.njit(hr.RHS_SIG)
def _branch_rhs(x, u, p, dx, w):
    # x'' = -F: a spring whose branch starts at the reversal point (x*, F*) = (x[2], x[3])
    # with the stiffness of its direction s = x[4]; w counts the calls
    dx[0] = x[1]
    dx[1] = -_branch_force(x[0], x[2], x[3], x[4])
    dx[2] = dx[3] = dx[4] = 0.0
    w[0, 0] += 1.0


@nb.njit(hr.GUARD_SIG)
def _branch_guard(x0, x, u, p, g, w):
    g[0] = x[4] * x[1]                       # >= 0 while moving in the direction s


@nb.njit(hr.JUMP_SIG)
def _branch_jump(x, k, u, p, w):
    # the new branch starts where the old one is: the force is continuous, its slope is not
    x[2], x[3], x[4] = x[0], _branch_force(x[0], x[2], x[3], x[4]), -x[4]


class _BranchOscillator(_OneGuardPlant):
    """A mass on a spring with a hysteresis-like memory: at every velocity reversal a new
    branch of the other stiffness starts at the reversal point. The force is continuous there
    and the velocity zero, so the new right-hand side differs from the old one by
    O((t - t_e)^2) (an event of kind 2, like the harmonic drive's load reversal)."""

    state_names = ("x", "v", "x_rev", "f_rev", "s")
    KERNELS = hr.make_kernels(_branch_rhs, _branch_guard, _branch_jump)
    KIND = 2
    TTOL = 1e-10


START = np.array([-1.0, 0.0, -1.0, -1.0, 1.0])      # at rest at -1, pulled towards +


def _exact_branch(t):
    """Closed form of :class:`_BranchOscillator` from START: each half swing of direction s
    is half a period pi / sqrt(k_s) about the centre x* - F*/k_s and ends at x* - 2 F*/k_s
    with the force -F*; returns ``(x, v)`` at ``t`` and the number of reversals before."""
    x_rev, f_rev, s, now, reversals = -1.0, -1.0, 0, 0.0, 0
    while True:
        k = STIFFNESS[s]
        omega, centre = np.sqrt(k), x_rev - f_rev / k
        if now + np.pi / omega >= t:
            tau = t - now
            return np.array([centre + (x_rev - centre) * np.cos(omega * tau),
                             -(x_rev - centre) * omega * np.sin(omega * tau)]), reversals
        now += np.pi / omega
        x_rev, f_rev, s, reversals = 2.0 * centre - x_rev, -f_rev, 1 - s, reversals + 1


def _run_branch(plant, t_final=10.0, dt=0.5):
    x, reversals = START.copy(), 0
    plant._work[0, 0] = 0.0
    for _ in range(int(round(t_final / dt))):
        s = x[-1]
        x = plant.advance(x, np.zeros(1), dt)
        reversals += x[-1] != s
    return x, reversals, plant._work[0, 0]


@pytest.mark.parametrize("method, order, step, bound", [("dop853", 8, 0.5, 1e-7),
                                                       ("rk4", 4, 0.025, 1e-7),
                                                       ("rk3", 3, 0.025, 2e-5)])
def test_steps_across_events_of_kind_2_keep_the_order(method, order, step, bound):
    """RK3 lets the steps across the reversals stand (no re-integration: three right-hand
    sides per step, events included); the error at t = 10 against the closed form still
    falls at its order 3. Higher orders re-integrate the rest of those steps and keep theirs."""
    exact, n_reversals = _exact_branch(10.0)
    assert n_reversals == 3                       # at pi, 5 pi / 3, 8 pi / 3
    errors = []
    for h in (step, step / 2):
        plant = _BranchOscillator(h, method)
        x, reversals, calls = _run_branch(plant)
        assert reversals == n_reversals
        steps = round(10.0 / h)
        stages = hr.tableau(method)[1].size
        if method == "rk3":
            assert calls == stages * steps
        else:
            assert calls > stages * steps + n_reversals          # the rests of event steps
        errors.append(np.abs(x[:2] - exact).max())
    assert errors[0] < bound
    assert np.log2(errors[0] / errors[1]) > order - 1.0


def test_kind_2_crossing_is_as_accurate_as_re_integration():
    """At RK3's order the step across a reversal errs no more than the re-integrated one:
    the same oscillator with its reversals declared of kind 0 ends within a factor of two."""

    class Reintegrated(_BranchOscillator):
        KIND = 0

    exact = _exact_branch(10.0)[0]
    crossed = np.abs(_run_branch(_BranchOscillator(0.025, "rk3"))[0][:2] - exact).max()
    reintegrated, _, calls = _run_branch(Reintegrated(0.025, "rk3"))
    assert calls > 3 * 400
    assert crossed < 2.0 * np.abs(reintegrated[:2] - exact).max()


@nb.njit(hr.RHS_SIG)
def _two_branch_rhs(x, u, p, dx, w):
    # two independent copies of _branch_rhs: states (x, v) of copy j at 2j, 2j + 1, its memory
    # (x*, F*, s) at 4 + 3j ...
    for j in range(2):
        m = 4 + 3 * j
        dx[2 * j] = x[2 * j + 1]
        dx[2 * j + 1] = -_branch_force(x[2 * j], x[m], x[m + 1], x[m + 2])
        dx[m] = dx[m + 1] = dx[m + 2] = 0.0


@nb.njit(hr.GUARD_SIG)
def _two_branch_guard(x0, x, u, p, g, w):
    for j in range(2):
        g[j] = x[4 + 3 * j + 2] * x[2 * j + 1]


@nb.njit(hr.JUMP_SIG)
def _two_branch_jump(x, k, u, p, w):
    m = 4 + 3 * k
    force = _branch_force(x[2 * k], x[m], x[m + 1], x[m + 2])
    x[m], x[m + 1], x[m + 2] = x[2 * k], force, -x[m + 2]


class _TwoBranchOscillators(hr.HybridPlant):
    """Two uncoupled copies of :class:`_BranchOscillator`, whose reversals fall into the same
    steps when they start alike."""

    state_names = ("x0", "v0", "x1", "v1", "x_rev0", "f_rev0", "s0", "x_rev1", "f_rev1", "s1")
    input_names = ("u",)
    output_names = ("x0", "x1")

    def __init__(self, max_step):
        super().__init__(hr.make_kernels(_two_branch_rhs, _two_branch_guard, _two_branch_jump),
                         np.zeros(1), n_continuous=4, guard_kinds=(2, 2), work_shape=(1, 1),
                         max_step=max_step, event_tolerance=1e-10, method="rk3")

    def outputs(self, x, u):
        return x[..., [0, 2]]


def test_several_events_of_kind_2_in_one_step_are_reset_independently():
    """Copy 1 starts with a small velocity, so that its reversals fall 0.8 ms before those of
    copy 0 (at rest), inside the same steps: each reset is taken at its own root and keeps the
    other copy's memory, and each copy ends as the single oscillator from its start does."""
    start1 = START.copy()
    start1[1] = 8e-4               # as if it had left its turning point 0.8 ms earlier
    h = 0.025
    singles = []
    for start in (START, start1):
        x, flips = start.copy(), []
        single = _BranchOscillator(h, "rk3")
        for k in range(400):
            s = x[-1]
            x = single.advance(x, np.zeros(1), h)
            if x[-1] != s:
                flips.append(k)
        singles.append((x, flips))
    assert singles[0][1] == singles[1][1] and len(singles[0][1]) == 3    # the same steps
    x = np.r_[START[:2], start1[:2], START[2:], start1[2:]]
    plant = _TwoBranchOscillators(h)
    for _ in range(400):
        x = plant.advance(x, np.zeros(1), h)
    np.testing.assert_allclose(x[[0, 1, 4, 5, 6]], singles[0][0], rtol=0, atol=1e-13)
    np.testing.assert_allclose(x[[2, 3, 7, 8, 9]], singles[1][0], rtol=0, atol=1e-13)


def test_guard_kinds_other_than_0_1_2_are_rejected():
    class Kind3(_BranchOscillator):
        KIND = 3

    with pytest.raises(InputError, match="guard kinds must be 0, 1 or 2"):
        Kind3(0.1, "rk3")
