"""The graph under a hostile or buggy client: what 330 malformed messages do (a reproduction).

    python bench/bench_hostile.py [--messages 330] [--seed 11] [--json] [--no-record]

A graph holding the arm at the seed's start pose (lockstep, its own domain, localhost); then
bench/hostile_publisher.py publishes malformed messages (seeded) over every data topic the
nodes subscribe to (reference, goals, board reports, encoder frames, statuses, diagnostics,
recorder progress). Prints: nodes that died, tracebacks in their logs, the arm's largest
motion (plant joint states), whether sim time went on for a second after the fuzz, and the
rejections each node logged. The target of the hostile-input issue: no death, no traceback,
< 5e-3 rad, time goes on. The client is a second publisher on the board reports and the
encoder frame: the trust checks (umis_msgs_py.trust) refuse those topics wholesale and the
graph holds (tests/test_trust_graph.py tests each command topic with plausible forgeries).
"""
import argparse
import contextlib
import glob
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

from umis_control.launcher import GraphOptions, started_graph
from umis_control.model import load_description
from umis_control.monitor import GraphError

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--messages', type=int, default=330)
    p.add_argument('--seed', type=int, default=11)
    p.add_argument('--json', action='store_true', help='the figures as one JSON object (the test reads it)')
    p.add_argument('--no-record', action='store_true',
                   help='no recorder (default: one, so that its progress topic is fuzzed too)')
    a = p.parse_args()
    start = load_description().move('reference').start
    keep = tempfile.mkdtemp(prefix='umis_hostile_') if os.environ.get('KEEP') else None
    with (contextlib.nullcontext(keep) if keep else tempfile.TemporaryDirectory()) as tmp:
        options = GraphOptions(initial_positions=tuple(start), log_dir=os.path.join(tmp, 'logs'),
                               first_goal_at=0.0,
                               record='' if a.no_record else os.path.join(tmp, 'run.mcap'))
        worst, time_went_on, died = 0.0, False, []
        with started_graph(options) as (graph, monitor, env):
            monitor.wait_for_graph(graph, hold=0.5)
            monitor.spin_until(lambda: monitor.last_true is not None, 30.0, graph, 'the plant state')
            q0 = monitor.last_true[1].copy()

            def track():
                nonlocal worst
                if monitor.last_true is not None:
                    worst = max(worst, float(np.abs(monitor.last_true[1] - q0).max()))
                return False
            out = os.path.join(tmp, 'sent.json')
            fuzz = subprocess.Popen([sys.executable, os.path.join(HERE, 'hostile_publisher.py'),
                                     str(a.messages), str(a.seed), out], env=env)
            try:
                monitor.spin_until(lambda: track() or fuzz.poll() is not None, 120.0, None, 'the client')
                t_end = monitor.last_measured_time
                try:
                    monitor.spin_until(lambda: track() or monitor.last_measured_time >= t_end + 1.0,
                                       30.0, None, 'sim time')
                    time_went_on = True
                except GraphError:
                    pass
            finally:
                if fuzz.poll() is None:
                    fuzz.kill()
                fuzz.wait(timeout=10)
            died = [n for n, proc in graph.procs.items() if proc.poll() is not None]
        sent = json.load(open(out))
        logs = {os.path.basename(f): open(f).read() for f in glob.glob(os.path.join(tmp, 'logs', '*.log'))}
        if os.environ.get('KEEP'):
            print(f'logs kept in {tmp}')
    if a.json:
        print(json.dumps({'sent': sent['sent'], 'unmatched': sent['unmatched'], 'died': died,
                          'tracebacks': [n for n, t in logs.items() if 'Traceback' in t],
                          'worst_motion_rad': worst, 'time_went_on': time_went_on,
                          # where sim time stopped or a node died: each log's last lines, to see why
                          'log_tails': {} if time_went_on and not died else {
                              n: [line[:300] for line in t.splitlines()[-12:]] for n, t in sorted(logs.items())},
                          'logged': {n: {'warn': t.count('[WARN]'), 'error': t.count('[ERROR]')}
                                     for n, t in sorted(logs.items())}}))
        return 0
    print(f'hostile client: {sum(sent["sent"].values())} messages over {len(sent["sent"])} topics '
          f'(unmatched: {sent["unmatched"] or "none"})')
    print(f'  nodes that died: {died or "none"}')
    print(f'  logs with a traceback: {[n for n, t in logs.items() if "Traceback" in t] or "none"}')
    print(f'  largest arm motion: {worst:.4g} rad (target < 5e-3)')
    print(f'  sim time went on for 1 s after the fuzz: {time_went_on}')
    for n, t in sorted(logs.items()):
        print(f'  {n}: {t.count("[WARN]")} warnings, {t.count("[ERROR]")} errors logged')


if __name__ == '__main__':
    sys.exit(main())
