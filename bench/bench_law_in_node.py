"""The control law's time per cycle inside the running graph, shared CPU against a real-time class.

    python bench/bench_law_in_node.py [--runs 3]

Issue 16's target: the law's p99 inside the running graph under 200 us. On this 2-core machine
the controller node shares the cores with the plant, the boards, the trajectory node and the
launcher; its law's wall-time tail is the node preempted inside the compute. This bench runs
the whole graph in lockstep (boards on the bus, the launcher's monitor) on the reference move,
interleaved:

- "shared": every process in the default scheduling class (what `umis up` does in lockstep);
- "controller real-time": the controller's process and all its threads in SCHED_RR (priority
  umis_control.graph_spec.REALTIME_PRIORITY, as `umis up --realtime` gives the loop's processes
  and as the real stack runs its control PC on a real-time kernel); nothing else changed.

The controller node logs, at its end, the law's (supervisor + law) time per cycle, median and
p99, in wall time and in its thread's CPU time. Prints the medians over runs of both, with the
real-time factor of each run as the reference that the graph's pace was alike. Needs the right
to set SCHED_RR (root, or CAP_SYS_NICE); without it the second set-up is skipped, said.
"""
import argparse
import os
import re
import statistics
import sys
import time

PATTERN = re.compile(r'control law ([0-9.]+) us median, ([0-9.]+) us p99'
                     r'(?: \(thread CPU ([0-9.]+) us median, ([0-9.]+) us p99\))?')


def run_once(realtime_controller: bool) -> dict:
    from umis_control.graph_spec import REALTIME_PRIORITY
    from umis_control.launcher import GraphOptions, started_graph
    from umis_control.model import load_description
    from umis_msgs_py.isolation import isolated_environment
    move = load_description().move('reference')
    options = GraphOptions(initial_positions=tuple(move.start))
    env, lease = isolated_environment(dict(os.environ))
    try:
        with started_graph(options, env) as (graph, monitor, env):
            if realtime_controller:
                pid = graph.procs['controller'].pid
                for tid in os.listdir(f'/proc/{pid}/task'):   # later threads inherit it
                    os.sched_setscheduler(int(tid), os.SCHED_RR, os.sched_param(REALTIME_PRIORITY))
            monitor.wait_for_graph(graph, hold=0.5)
            sim0, wall0 = monitor.last_measured_time, time.monotonic()
            rec = monitor.run_goal(lambda: monitor.send_named('reference'), 'reference', graph, settle=0.5)
            factor = (monitor.last_measured_time - sim0) / (time.monotonic() - wall0)
            log_dir = graph.log_dir
    finally:
        lease.release()
    if rec.state != 'succeeded':
        raise RuntimeError(f'the reference move ended {rec.state}: {rec.reason}')
    with open(os.path.join(log_dir, 'controller.log')) as f:
        m = PATTERN.search(f.read())
    if m is None:
        raise RuntimeError(f'{log_dir}/controller.log: no law times logged')
    median, p99, cpu_median, cpu_p99 = (float(x) if x else float('nan') for x in m.groups())
    return {'median': median, 'p99': p99, 'cpu_median': cpu_median, 'cpu_p99': cpu_p99,
            'real_time_factor': factor}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--runs', type=int, default=3)
    a = p.parse_args()
    if a.runs < 1:
        p.error('--runs: at least 1')
    setups = ['shared', 'controller real-time']
    try:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(1))   # the right to, tried on itself
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError) as exc:
        print(f'no right to set SCHED_RR ({exc}): the real-time set-up is skipped', file=sys.stderr)
        setups = setups[:1]
    results = {s: [] for s in setups}
    for i in range(a.runs):                        # interleaved: machine noise hits both alike
        for s in setups:
            results[s].append(run_once(s != 'shared'))
            r = results[s][-1]
            print(f'run {i + 1}, {s}: p99 {r["p99"]:.0f} us wall, {r["cpu_p99"]:.0f} us CPU; '
                  f'real-time factor {r["real_time_factor"]:.2f}', file=sys.stderr, flush=True)
    print(f'the law (supervisor + computed torque) per cycle in the controller node, reference move, '
          f'lockstep, boards on the bus; median of {a.runs} runs ({os.cpu_count()} cores); target p99 < 200 us')
    for s in setups:
        rows = results[s]
        med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
        print(f'  {s:22s} median {med["median"]:6.1f} us, p99 {med["p99"]:6.1f} us (wall; runs '
              f'{min(r["p99"] for r in rows):.0f}..{max(r["p99"] for r in rows):.0f}); thread CPU '
              f'median {med["cpu_median"]:6.1f} us, p99 {med["cpu_p99"]:6.1f} us; graph '
              f'{med["real_time_factor"]:.2f} x real time')
    if len(setups) == 2:
        shared = statistics.median(r['p99'] for r in results['shared'])
        rt = statistics.median(r['p99'] for r in results['controller real-time'])
        print(f'  p99 real-time / shared: x{rt / shared:.2f}')


if __name__ == '__main__':
    sys.exit(main())
