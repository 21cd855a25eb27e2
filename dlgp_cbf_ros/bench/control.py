"""Benchmark the safety controllers: CBF-QP (OSQP) and MPC-DCBF (IPOPT) solve times.

Both run closed loop on unicycle kinematics so that warm starts see consecutive problems:

- CBF-QP: the leading point drives at 0.65 m/s toward a goal past a disc obstacle moving across
  the path, with the distance barrier h = |p_L - c| - r (exact grad and dh/dt), alpha = 0.2,
  paper robot limits. Reported: median OSQP time over the steps where the solver ran, and the
  median of the whole ``certify`` call over all steps.
- MPC-DCBF: the published settings (N = 25, T = 0.1 s, 8 ellipse slots) with two static and one
  moving ellipse; median IPOPT time with warm start (the first, cold solve reported apart).

Run: ``PYTHONPATH=. .venv/bin/python -m dlgp_cbf_ros.bench.control``
"""

import argparse
import math
import time

import numpy as np

from dlgp_cbf_ros.control.cbf_qp import CBFQP, RobotLimits
from dlgp_cbf_ros.control.leading_point import leading_point
from dlgp_cbf_ros.control.mpc_dcbf import MPCDCBF, MPCSettings
from dlgp_cbf_ros.control.nominal import GoToGoal

DT = 0.05
L = 0.1


def unicycle_step(pose, v, w, dt):
    """Euler step of the unicycle [m, m, rad]."""
    return pose + dt * np.array([v * math.cos(pose[2]), v * math.sin(pose[2]), w])


def bench_qp(steps):
    """Closed-loop CBF-QP; return (solver times [s], certify times [s], relaxed count)."""
    qp = CBFQP(RobotLimits(0.8, -0.1, 2.84), L, 0.2)
    nominal = GoToGoal(0.65, 0.1, 0.5)
    pose, goal = np.array([0.0, 0.0, 0.0]), np.array([8.0, 0.0])
    centre, velocity, radius = np.array([3.0, -2.0]), np.array([0.0, 0.5]), 0.5
    solver_times, call_times, relaxed = [], [], 0
    for _ in range(steps):
        point = leading_point(pose, L)
        offset = point - centre
        distance = float(np.hypot(*offset))
        grad = offset / distance
        constraint = (distance - radius, grad, float(-grad @ velocity))
        command = nominal.command(point, goal)
        start = time.perf_counter()
        _, status = qp.certify(pose, command.u, constraint)
        call_times.append(time.perf_counter() - start)
        if status.iterations:
            solver_times.append(status.solve_time)
        relaxed += status.status == 'relaxed'
        pose = unicycle_step(pose, status.v, status.w, DT)
        centre = centre + DT * velocity
        if command.reached:
            break
    return np.array(solver_times), np.array(call_times), relaxed


def bench_mpc(steps):
    """Closed-loop MPC-DCBF; return (warm solve times [s], cold time [s], failures)."""
    mpc = MPCDCBF(MPCSettings(max_linear_speed=0.8, max_angular_speed=2.84))
    pose, goal = np.array([0.0, 0.0, 0.0]), np.array([6.0, 0.3])
    tracks = np.array([[2.5, 0.2, 0.4, 0.3, 0.3, 0.0, 0.0, 0.0, 0.0],
                       [4.5, 1.0, 0.5, 0.2, -0.5, 0.0, 0.0, 0.0, 0.0],
                       [4.0, -1.5, 0.3, 0.3, 0.0, 0.0, 0.4, 0.0, 0.0]])
    times, failures = [], 0
    for _ in range(steps):
        (v, w), status = mpc.solve(pose, goal, tracks, path_start=[0.0, 0.0])
        if status.goal_reached:
            break
        times.append(status.solve_time)
        failures += status.status != 'solved'
        pose = unicycle_step(pose, v, w, mpc.settings.time_step)
        tracks[:, :2] += mpc.settings.time_step * tracks[:, 5:7]
    return np.array(times[1:]), times[0], failures


def main(args=None):
    """Run both benchmarks and print a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--qp-steps', type=int, default=400)
    parser.add_argument('--mpc-steps', type=int, default=150)
    options = parser.parse_args(args)
    solver, calls, relaxed = bench_qp(options.qp_steps)
    warm, cold, failures = bench_mpc(options.mpc_steps)
    print('| solver | calls | median [ms] | p95 [ms] | notes |')
    print('|---|---|---|---|---|')
    print(f'| OSQP (CBF-QP, solver ran) | {len(solver)} | {np.median(solver) * 1e3:.3f} | '
          f'{np.percentile(solver, 95) * 1e3:.3f} | {relaxed} relaxed |')
    print(f'| certify() whole call | {len(calls)} | {np.median(calls) * 1e3:.3f} | '
          f'{np.percentile(calls, 95) * 1e3:.3f} | includes the no-solver path |')
    print(f'| IPOPT (MPC-DCBF, warm) | {len(warm)} | {np.median(warm) * 1e3:.1f} | '
          f'{np.percentile(warm, 95) * 1e3:.1f} | cold first solve {cold * 1e3:.1f} ms, '
          f'{failures} failures |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
