"""Inverse kinematics and goal acceptance (plan + check) against their targets and pybullet.

    python bench/bench_planning.py [--runs 9] [--calls 2000]

Prints medians over runs, every case timed in each run, interleaved, with pybullet's
calculateInverseDynamics on the URDF of the same description as the machine's reference:

- IK, all solutions with their marks: the compiled solver (``inverse_kinematics``) and the
  pure-Python one it replaced (``inverse_kinematics_reference``), us per call on random
  reachable poses; target 50 us.
- Acceptance of the reference Cartesian move (table 8.1: 20 cm in 4 s, IK at each of the
  1601 samples) and of the reference joint move (config/umis.yaml, ``reference_joint``):
  ``plan_named_move`` then ``check_trajectory``, ms per goal; targets 50 ms and one control
  period. Also the Cartesian move's sampling by the per-sample Python loop it replaced
  (``joint_samples_reference``), the "before" of the same run.
"""
import argparse
import os
import statistics
import sys
import time

import numpy as np
import pybullet

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))
sys.path.insert(0, os.path.dirname(__file__))

from bench_model import connect_pybullet, per_call                        # noqa: E402
from umis_control.model import inverse_kinematics, load_model, tool_pose  # noqa: E402
from umis_control.model._ik_reference import inverse_kinematics_reference  # noqa: E402
from umis_control.trajectory import check_trajectory, plan_named_move     # noqa: E402
from umis_control.trajectory.cartesian import (CartesianPath,             # noqa: E402
                                               joint_samples_reference)

IK_TARGET_US = 50.0
CARTESIAN_TARGET_MS = 50.0


def accept(model, move, period):
    """One goal's acceptance: plan, then check (s)."""
    t0 = time.perf_counter()
    check_trajectory(model, plan_named_move(model, move, move.start, period))
    return time.perf_counter() - t0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=9)
    parser.add_argument('--calls', type=int, default=2000, help='IK calls per run')
    args = parser.parse_args()

    model = load_model()
    d = model.description
    period = 1.0 / d.control.rate
    rng = np.random.default_rng(0)
    poses = [(tool_pose(model, rng.uniform(model.lower_limits, model.upper_limits)),)
             for _ in range(64)]
    states = [(rng.uniform(-3, 3, 6).tolist(), rng.uniform(-2, 2, 6).tolist(),
               rng.uniform(-5, 5, 6).tolist()) for _ in range(256)]
    client, body = connect_pybullet(model)
    cartesian, joint = d.move('reference'), d.move('reference_joint')
    T0 = tool_pose(model, cartesian.start)
    T1 = T0.copy()
    T1[:3, 3] += cartesian.targets[0]
    line = CartesianPath([T0, T1], [0.0, cartesian.times[0]])

    per_call_cases = {   # name: (function, arguments, calls per run), us per call
        'pybullet calculateInverseDynamics (reference)':
            (lambda q, qd, qdd: pybullet.calculateInverseDynamics(body, q, qd, qdd,
                                                                  physicsClientId=client),
             states, 10 * args.calls),
        'IK all solutions, compiled': (lambda T: inverse_kinematics(model, T), poses, args.calls),
        'IK all solutions, pure Python reference':
            (lambda T: inverse_kinematics_reference(model, T), poses, max(50, args.calls // 20)),
    }
    goal_cases = {       # name: function, ms per call
        'accept the reference Cartesian move': lambda: accept(model, cartesian, period),
        'accept the reference joint move': lambda: accept(model, joint, period),
        'Cartesian sampling, per-sample Python (before)':
            lambda: _timed(joint_samples_reference, model, line, cartesian.start, period),
    }
    for fn, arglist, _ in per_call_cases.values():      # compile, load caches, warm up
        for a in arglist[:4]:
            fn(*a)
    for fn in goal_cases.values():
        fn()
    results = {name: [] for name in list(per_call_cases) + list(goal_cases)}
    for _ in range(args.runs):
        for name, (fn, arglist, calls) in per_call_cases.items():
            results[name].append(per_call(fn, arglist, calls))
        for name, fn in goal_cases.items():
            results[name].append(fn())
    pybullet.disconnect(client)

    ref = statistics.median(results['pybullet calculateInverseDynamics (reference)'])
    targets = {'IK all solutions, compiled': IK_TARGET_US * 1e-6,
               'accept the reference Cartesian move': CARTESIAN_TARGET_MS * 1e-3,
               'accept the reference joint move': period}
    print(f'planning benchmark: {args.runs} runs, medians; control period {period * 1e3:g} ms')
    print(f'{"case":48s} {"median":>10s} {"min":>10s} {"x pybullet ID":>14s} {"target":>10s}')
    for name, times in results.items():
        med, unit, scale = statistics.median(times), 'us', 1e6
        if name in goal_cases:
            unit, scale = 'ms', 1e3
        target = targets.get(name)
        verdict = '' if target is None else (f'< {target * scale:g} {unit} '
                                             + ('met' if med < target else 'MISSED'))
        print(f'{name:48s} {med * scale:7.2f} {unit} {min(times) * scale:7.2f} {unit} '
              f'{med / ref:14.1f} {verdict:>10s}')


def _timed(fn, *args):
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


if __name__ == '__main__':
    main()
