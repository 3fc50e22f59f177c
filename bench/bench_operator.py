"""The operator's latency: from `umis move` (the command started) to the goal's acceptance and
to its first reference sample on the graph, on a served graph (as `umis up --serve` starts it).

Per run, a small joint goal (0.25 s, axis 4 by 0.02 rad, back and forth) is sent by
`umis move --joints ... --no-wait --json` in a fresh process; this script's own node, on the
graph, notes the wall time at which the goal's `accepted` status and its first sample on
`/umis/trajectory/reference` arrive. Also printed: the command's own figure from its publish to
the acceptance (`answer_wall_s`, without its start-up). The reference, interleaved in the same
run: `umis fk` of the start pose, the same command's start-up with no graph to talk to.

    .venv/bin/python bench/bench_operator.py [--runs 8] [--realtime]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time

START = [2.9677, 2.0966, -1.0120, -0.2599, 2.6127, 1.7645]
NEAR = START[:3] + [START[3] + 0.02] + START[4:]


def percentile(values, p):
    v = sorted(values)
    k = (len(v) - 1) * p / 100.0
    lo, hi = int(k), min(int(k) + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (k - lo)


def summary(label, values):
    return (f'{label:38s} median {statistics.median(values):7.3f} s   p95 {percentile(values, 95):7.3f} s'
            f'   ({", ".join(f"{x:.2f}" for x in values)})')


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--runs', type=int, default=8)
    ap.add_argument('--realtime', action='store_true', help='the graph paced by the wall clock')
    a = ap.parse_args()
    from diagnostic_msgs.msg import DiagnosticArray
    from trajectory_msgs.msg import JointTrajectory
    from umis_control.launcher import GraphOptions, started_graph
    from umis_msgs_py import topics
    options = GraphOptions(first_goal_at=0.0, initial_positions=tuple(START),
                           mode='realtime' if a.realtime else 'lockstep')
    umis = [sys.executable, '-m', 'umis_control.cli']
    to_accept, to_sample, answer, reference = [], [], [], []
    with started_graph(options, None, record_signals=False) as (graph, monitor, env):
        monitor.wait_for_graph(graph, hold=0.5)
        accepted, samples = {}, {}

        def on_status(msg):
            for st in msg.status:
                v = {kv.key: kv.value for kv in st.values}
                if v.get('state') == 'accepted':
                    accepted[v.get('goal_id')] = (time.monotonic(), int(v['start_ns']))

        def on_reference(msg):
            if msg.points:
                samples.setdefault(topics.stamp_to_ns(msg.header.stamp), time.monotonic())
        monitor.node.create_subscription(DiagnosticArray, topics.TRAJECTORY_STATUS, on_status, topics.STATUS_QOS)
        monitor.node.create_subscription(JointTrajectory, topics.REFERENCE, on_reference, topics.REFERENCE_QOS)
        monitor.spin(1.0)
        for i in range(a.runs):
            target = NEAR if i % 2 == 0 else START
            goal_id = f'bench-{os.getpid()}-{i}'
            t0 = time.monotonic()
            p = subprocess.Popen(umis + ['move', '--joints', *map(str, target), '--duration', '0.25',
                                         '--no-wait', '--json', '--goal-id', goal_id],
                                 env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            while p.poll() is None:
                monitor.spin(0.01)
            out, err = p.communicate()
            deadline = time.monotonic() + 30
            while (goal_id not in accepted or accepted[goal_id][1] not in samples) and time.monotonic() < deadline:
                monitor.spin(0.01)
            result = json.loads(out.strip().splitlines()[-1]) if out.strip() else {'state': err[-200:]}
            if goal_id not in accepted or accepted[goal_id][1] not in samples:
                print(f'run {i + 1}: no acceptance or no sample ({result.get("state")})', flush=True)
                continue
            t_acc, start_ns = accepted[goal_id]
            to_accept.append(t_acc - t0)
            to_sample.append(samples[start_ns] - t0)
            answer.append(result.get('answer_wall_s') or float('nan'))
            monitor.spin(0.5)                               # the 0.25 s move ends
            t1 = time.monotonic()
            subprocess.run(umis + ['fk', *map(str, START)], env=env, capture_output=True, timeout=300)
            reference.append(time.monotonic() - t1)
            print(f'run {i + 1}: accepted {to_accept[-1]:.3f} s, first sample {to_sample[-1]:.3f} s after '
                  f'the command started (publish -> accepted {answer[-1]:.3f} s); umis fk {reference[-1]:.3f} s',
                  flush=True)
    if not to_accept:
        print('no run completed')
        return 1
    print()
    print(summary('umis move -> accepted', to_accept))
    print(summary('umis move -> first reference sample', to_sample))
    print(summary('publish -> accepted (the command\'s own)', answer))
    print(summary('reference: umis fk (start-up, no graph)', reference))
    print(f'ratio, median: move -> accepted / umis fk = '
          f'{statistics.median(to_accept) / statistics.median(reference):.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
