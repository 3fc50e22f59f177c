"""Controller compute time per cycle and the real-time factor of the whole graph.

    python bench/bench_control.py [--runs 3]

1. In process: the supervisor + computed-torque law (and the independent PID) over the
   reference move, time per 400 Hz cycle, median and p99 of several runs; pybullet's
   inverse dynamics call as the reference in the same run.
2. The whole graph in lockstep (plant, six boards in one process, controller, trajectory):
   real-time factor of the reference move, median of runs, for three set-ups:
   - per-axis board topics, the launcher's monitor recording 4 topics (the reference:
     the set-up of the previous release);
   - the boards' combined frames (joint_boards/state, joint_boards/drive), same monitor;
   - combined frames and the MCAP recorder on every topic (what `umis up` and the demo run).
   The figure is the motion's (from the goal's acceptance to the end); the one counting the
   planning of the goal (about 0.6 s of wall time, during which lockstep sim time waits for
   the trajectory node) is printed beside it. And the controller node's own per-cycle
   compute time from its log, in wall time and in the node thread's CPU time (their difference
   is the time the node was preempted inside the law's compute).
"""
import argparse
import os
import re
import statistics
import sys
import tempfile
import time

import numpy as np

from umis_control.control import ReferenceSample, Supervisor, build_law
from umis_control.launcher import GraphOptions
from umis_control.model import load_description, load_model
from umis_control.model.urdf import write_urdf
from umis_control.run import run_move
from umis_control.trajectory import plan_named_move


def law_times(model, traj, law):
    sup = Supervisor(build_law(model, law, 'hand_tuned', traj.period, q_start=traj.positions[0]))
    out = []
    q = traj.positions[0]
    sup.cycle(0.0, q, np.zeros(6))
    for k in range(len(traj)):
        ref = ReferenceSample(k * traj.period, traj.positions[k], traj.velocities[k],
                              traj.accelerations[k], traj.duration, 'b')
        q_meas = traj.positions[k] + 1e-4
        t0 = time.perf_counter()
        sup.cycle(k * traj.period, q_meas, traj.velocities[k], ref)
        out.append(time.perf_counter() - t0)
    return np.array(out) * 1e6


def pybullet_reference(model, n=2000):
    import pybullet as pb
    with tempfile.TemporaryDirectory() as tmp:
        path = write_urdf(model.description, os.path.join(tmp, 'u.urdf'))
        c = pb.connect(pb.DIRECT)
        b = pb.loadURDF(str(path), useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        q = [0.1] * 6
        t0 = time.perf_counter()
        for _ in range(n):
            pb.calculateInverseDynamics(b, q, [0.0] * 6, [0.0] * 6, physicsClientId=c)
        dt = (time.perf_counter() - t0) / n * 1e6
        pb.disconnect(c)
    return dt


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--runs', type=int, default=3)
    a = p.parse_args()
    d, model = load_description(), load_model()
    move = d.move('reference')
    traj = plan_named_move(model, move, move.start, 1.0 / d.control.rate)
    print(f'controller benchmark: reference move, {len(traj)} cycles, {a.runs} runs')
    ref = statistics.median(pybullet_reference(model) for _ in range(a.runs))
    for law in ('computed_torque', 'independent_pid'):
        runs = [law_times(model, traj, law) for _ in range(a.runs)]
        med = statistics.median(float(np.median(r)) for r in runs)
        p99 = statistics.median(float(np.percentile(r, 99)) for r in runs)
        print(f'  {law:18s} per cycle: median {med:6.1f} us, p99 {p99:6.1f} us '
              f'(x{med / ref:.1f} pybullet inverse dynamics {ref:.2f} us; target < 100 us)')
    node_times = []
    setups = [('per-axis board topics, monitor (reference)', lambda tmp, i: GraphOptions(extra_board_params={'bus': False})),
              ('combined board frames, monitor', lambda tmp, i: GraphOptions()),
              ('combined board frames, MCAP recorder', lambda tmp, i: GraphOptions(record=os.path.join(tmp, f'r{i}.mcap')))]
    medians, planning = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.runs):                 # interleaved: machine noise hits every set-up alike
            for label, make in setups:
                r = run_move(make(tmp, i), 'reference')
                medians.setdefault(label, []).append(r['real_time_factor'])
                planning.setdefault(label, []).append(r['real_time_factor_with_planning'])
                try:
                    with open(os.path.join(r['logs'], 'controller.log')) as f:
                        m = re.search(r'control law ([0-9.]+) us median, ([0-9.]+) us p99'
                                      r'(?: \(thread CPU ([0-9.]+) us median, ([0-9.]+) us p99\))?', f.read())
                    if m:
                        node_times.append(tuple(float(x) if x else float('nan') for x in m.groups()))
                except OSError:
                    pass
    ref_rtf = statistics.median(medians[setups[0][0]])
    for label, _ in setups:
        rtfs = medians[label]
        med = statistics.median(rtfs)
        print(f'  whole graph, lockstep, reference move, {label}: real-time factor median {med:.3f} '
              f'({min(rtfs):.3f}..{max(rtfs):.3f}), x{med / ref_rtf:.2f} the reference; '
              f'{statistics.median(planning[label]):.3f} counting the goal\'s planning (sim time waits for it)')
    if node_times:
        print(f'  controller node, law + supervisor per cycle: median {statistics.median(t[0] for t in node_times):.1f} us, '
              f'p99 {statistics.median(t[1] for t in node_times):.1f} us (wall); the node thread\'s CPU time '
              f'of the same: median {statistics.median(t[2] for t in node_times):.1f} us, '
              f'p99 {statistics.median(t[3] for t in node_times):.1f} us (the difference: time preempted)')


if __name__ == '__main__':
    sys.exit(main())
