"""Speed of the flexible-joint robot simulation (issue 4, "Numbers to reach").

A 3-DOF arm (``flexrobust/data/hd_arm_3dof.urdf``) with full harmonic-drive nonlinearities at
every joint (amplifier current and voltage limits, wave-generator Coulomb/viscous friction with
stiction, cubic stiffness with soft windup, hysteresis with load-reversal memory) under a 1 kHz
joint PD with gravity feedforward, tracking sinusoids that reverse the load of every joint.

Printed, measured in this run:

1. single run, 10 s simulated through ``flexrobust.sim.simulate``: wall time and the factor
   over real time (target >= 20);
2. the same model integrated with ``scipy.integrate.solve_ivp`` (RK45, one call per sample with
   the input held, the hybrid switches as terminal events that apply the same reset maps) at
   the accuracy of our run: the loosest tolerance of a ladder whose error against a reference
   solution is not larger than ours; both over the same horizon; the ratio (target >= 20);
3. batched runs: ``B`` parameter samples (drive stiffness, hysteresis and friction varied)
   advanced together, plant-seconds per wall-clock second (target >= 500), with the default
   DOP853 integrator, with DOP853, RK4 and RK3 at one step per sample, and their accuracy
   (over the first 0.1 s as above, and over 1 s: RK4's and RK3's early errors grow alike
   through the sensitivity of stick-slip, to about 1e-4 rad). RK3 lets its steps across
   hysteresis reversals stand (events of kind 2 in :mod:`flexrobust.models.hybrid_rk`).

The reference solution is our integrator with a step four times smaller and a 1e-12 s
event tolerance. Errors are the largest deviation of the link angles [rad] over the first
0.1 s (stick-slip makes the closed loop sensitive: any two fine solutions drift apart slowly
after a borderline stick decision, so accuracy is compared before that). Wall times are the
best of three runs (two for the batches): the load of a shared machine only ever adds time.
Run: ``python bench/bench_fjr_sim.py`` (about one to two minutes; one core).
"""

from __future__ import annotations

import time
from importlib.resources import files

import numpy as np
from scipy.integrate import solve_ivp

import flexrobust as fr
from flexrobust.models import FlexibleJointRobot, HarmonicDriveParameters
from flexrobust.models.flexible_joint import _robot_guard, _robot_jump, _robot_rhs

URDF = files("flexrobust") / "data" / "hd_arm_3dof.urdf"
DT = 1e-3
KP, KD = 300.0, 10.0          # link-side PD gains [N m/rad], [N m s/rad]
GUARD_OFFSET = 1e-11          # solve_ivp events fire at guard = -1e-11
REPEATS = 3                   # timings: best of this many runs


def reference_signal(t, robot):
    """Link references (sinusoids with load reversals) and the gravity feedforward."""
    q = np.stack([0.3 * np.sin(2 * np.pi * 0.4 * t),
                  0.4 + 0.25 * np.sin(2 * np.pi * 0.45 * t),
                  -0.6 + 0.3 * np.sin(2 * np.pi * 0.5 * t)], axis=1)
    g = np.array([robot.chain.gravity_torque(qk) for qk in q])
    return np.hstack([q, g])


def make_pd(robot):
    """Joint PD on the motor encoders with gravity feedforward, in amplifier volts."""
    d = robot.drives[0]
    ratio = d.ratio
    volts_per_nm = 1.0 / (ratio * d.k_t * d.k_a)

    def pd(t, y, r):
        tau = KP * (r[..., :3] - y[..., 3:6] / ratio) - KD * y[..., 9:12] / ratio + r[..., 3:6]
        return tau * volts_per_nm
    return pd


def run(robot, t_final, reference, x0):
    start = time.perf_counter()
    res = fr.sim.simulate(robot, make_pd(robot), t_final, DT, reference=reference, x0=x0)
    return res, time.perf_counter() - start


def best_run(robot, t_final, reference, x0, repeats=REPEATS):
    """:func:`run` ``repeats`` times; the result and the shortest wall time (the shared
    machine's load only ever adds time)."""
    runs = [run(robot, t_final, reference, x0) for _ in range(repeats)]
    return runs[0][0], min(wall for _, wall in runs)


class ScipyRobot(fr.sim.Plant):
    """The same hybrid model integrated by ``solve_ivp`` (RK45) sample by sample."""

    def __init__(self, robot, rtol, atol):
        self.robot, self.rtol, self.atol = robot, rtol, atol
        self.drives = robot.drives
        self.state_names, self.input_names = robot.state_names, robot.input_names
        self.output_names = robot.output_names
        self.p, self.w = robot._params[0], robot._work.copy()
        self.nc = robot.n_continuous
        self.g = np.empty(robot._kinds.size)

    def derivatives(self, x, u):
        return self.robot.derivatives(x, u)

    def outputs(self, x, u):
        return self.robot.outputs(x, u)

    def advance(self, x, u, h):
        x = np.array(x, dtype=float)
        u = np.ascontiguousarray(u, dtype=float)
        t = 0.0
        for _ in range(10000):
            if t >= h:
                return x
            # modes out of step with the state at the segment start (a new input): reset
            _robot_guard(x, x, u, self.p, self.g, self.w)
            for k in np.flatnonzero(self.g < 0.0):
                _robot_jump(x, int(k), u, self.p, self.w)
            x0 = x.copy()
            mem = x[self.nc:]

            def full(y):
                return np.concatenate([y, mem])

            def fun(_, y):
                dx = np.empty(x.size)
                _robot_rhs(full(y), u, self.p, dx, self.w)
                return dx[:self.nc]

            def event(_, y):
                # root slightly past the guard (as our own event location): solve_ivp's root
                # may otherwise sit on the near side, where the reset does not apply
                _robot_guard(x0, full(y), u, self.p, self.g, self.w)
                return self.g.min() + GUARD_OFFSET
            event.terminal, event.direction = True, -1
            sol = solve_ivp(fun, (t, h), x[:self.nc], method="RK45", rtol=self.rtol,
                            atol=self.atol, events=event)
            x = full(sol.y[:, -1].copy())
            t = sol.t[-1]
            if sol.status == 1:
                _robot_guard(x0, x, u, self.p, self.g, self.w)
                _robot_jump(x, int(np.argmin(self.g)), u, self.p, self.w)
        raise RuntimeError("solve_ivp made no progress through the events of one sample")


def link_error(a, b, n=None):
    """Largest deviation of the link angles of two runs over their first ``n`` samples."""
    return float(np.max(np.abs(a.x[:n, :3] - b.x[:n, :3])))


def single_run_section(robot, x0):
    t10 = np.arange(0.0, 10.0 + DT / 2, DT)
    ref10 = reference_signal(t10, robot)
    run(robot, 0.01, ref10[:11], x0)                        # compile once per process
    res, wall = best_run(robot, 10.0, ref10, x0)
    print(f"1. single run, 10 s simulated: {wall:.3f} s wall, {10.0 / wall:.1f}x faster than "
          f"real time (step {robot.max_step * 1e3:.3f} ms, DOP853; tracking error "
          f"{np.max(np.abs(res.y[:, :3] - ref10[:, :3])):.3g} rad)")
    return 10.0 / wall


def scipy_section(robot, x0, horizon, accuracy_horizon):
    """Accuracy against the reference over ``accuracy_horizon`` (stick-slip makes the
    closed loop sensitive: any two fine solutions drift apart slowly after a borderline
    stick decision, so errors are compared before that), timing over ``horizon``."""
    t = np.arange(0.0, horizon + DT / 2, DT)
    ref = reference_signal(t, robot)
    n_acc = int(round(accuracy_horizon / DT)) + 1
    exact = FlexibleJointRobot.from_urdf(URDF, max_step=robot.max_step / 4,
                                         event_tolerance=1e-12)
    truth = run(exact, accuracy_horizon, ref[:n_acc], x0)[0]
    err_ours = link_error(run(robot, accuracy_horizon, ref[:n_acc], x0)[0], truth)
    chosen, err_scipy = None, None
    for rtol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12):
        res = run(ScipyRobot(robot, rtol, rtol * 1e-3), accuracy_horizon, ref[:n_acc], x0)[0]
        chosen, err_scipy = rtol, link_error(res, truth)
        if err_scipy <= err_ours:
            break
    _, wall_ours = best_run(robot, horizon, ref, x0)
    _, wall_scipy = best_run(ScipyRobot(robot, chosen, chosen * 1e-3), horizon, ref, x0)
    print(f"2. same model with solve_ivp (RK45, rtol {chosen:g}, atol {chosen * 1e-3:g}): "
          f"link-angle error over the first {accuracy_horizon:g} s vs the reference: ours "
          f"{err_ours:.1e} rad, solve_ivp {err_scipy:.1e} rad; wall time over {horizon:g} s: "
          f"solve_ivp {wall_scipy:.2f} s, ours {wall_ours:.3f} s: "
          f"{wall_scipy / wall_ours:.1f}x")
    return wall_scipy / wall_ours


def batched_section(n_samples, horizon):
    rng = np.random.default_rng(0)
    t = np.arange(0.0, horizon + DT / 2, DT)
    robots = []
    for _ in range(n_samples):
        hd = HarmonicDriveParameters(a2=1.42e4 * rng.uniform(0.8, 1.2),
                                     B_f=2.0 * rng.uniform(0.5, 1.5),
                                     tau_fc=0.03 * rng.uniform(0.5, 1.3))
        robots.append(FlexibleJointRobot.from_urdf(URDF, joints=hd))
    ref = reference_signal(t, robots[0])
    x0 = np.stack([r.equilibrium(ref[0, :3])[0] for r in robots])
    # accuracy of the first member over 1 s and over its first 0.1 s, against one reference
    n_long, n_short = int(round(1.0 / DT)) + 1, int(round(0.1 / DT)) + 1
    exact = FlexibleJointRobot.from_urdf(URDF, joints=robots[0].drives[0],
                                         max_step=robots[0].max_step / 4, event_tolerance=1e-12)
    truth = run(exact, 1.0, ref[:n_long], x0[0])[0]
    rows = []
    for label, options in (("DOP853 (default step)", {}),
                           ("DOP853, one step per sample", {"max_step": DT}),
                           ("RK4, one step per sample", {"method": "rk4", "max_step": DT}),
                           ("RK3, one step per sample", {"method": "rk3", "max_step": DT})):
        batch = FlexibleJointRobot.stack([FlexibleJointRobot.from_urdf(
            URDF, joints=r.drives[0], **options) for r in robots])
        run(batch, 0.005, ref[:6], x0)
        res, wall = best_run(batch, horizon, ref, x0, repeats=2)
        single = FlexibleJointRobot.from_urdf(URDF, joints=robots[0].drives[0], **options)
        ours = run(single, 1.0, ref[:n_long], x0[0])[0]
        errors = (link_error(ours, truth, n_short), link_error(ours, truth))
        rows.append((label, n_samples * horizon / wall, wall, errors))
    print(f"3. batched, {n_samples} parameter samples x {horizon:g} s:")
    for label, rate, wall, (err, err_long) in rows:
        print(f"   {label:26s} {rate:8.0f} plant-s per wall-s ({wall:.2f} s wall), "
              f"link-angle error over 0.1 s {err:.1e} rad, over 1 s {err_long:.1e} rad")
    return rows


def main():
    robot = FlexibleJointRobot.from_urdf(URDF)
    x0 = robot.equilibrium(reference_signal(np.zeros(1), robot)[0, :3])[0]
    print(f"flexible-joint robot benchmark: {robot.chain.n} HD joints, {robot.nx} states, "
          f"1 kHz PD")
    realtime = single_run_section(robot, x0)
    ratio = scipy_section(robot, x0, 1.0, 0.1)
    rows = batched_section(256, 2.0)
    print("\n| measure | value | target |\n|---|---|---|")
    print(f"| single run / real time | {realtime:.1f}x | >= 20x |")
    print(f"| single run / solve_ivp RK45 (same accuracy) | {ratio:.1f}x | >= 20x |")
    for label, rate, _, _ in rows:
        print(f"| batched, {label} | {rate:.0f} plant-s/s | >= 500 |")


if __name__ == "__main__":
    main()
