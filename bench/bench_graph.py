"""Real-time factor of the emulated hardware: plant + 6 boards + a 400 Hz command source.

    python bench/bench_graph.py [--runs 3] [--sim 4.0]

Lockstep: sim seconds per wall second, boards in one process and in six processes (median
of runs). Real time: the plant paced by the wall clock, ratio of late cycles. The command
source is the test controller answering every set of board reports with G(q).
"""
import argparse
import os
import statistics
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'tests'))
from graph_harness import run_graph  # noqa: E402


def rtf(data, skip=0.2):
    rows = [p for p in data['plant'] if p[0] >= skip]
    return (rows[-1][0] - rows[0][0]) / (rows[-1][4] - rows[0][4])


def late_ratio(data, period=0.0025):
    """Cycles whose state reached a subscriber more than one period behind the wall clock."""
    rows = data['plant']
    t0, w0 = rows[0][0], rows[0][4]
    late = sum(1 for r in rows if (r[4] - w0) - (r[0] - t0) > period)
    return late / len(rows)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--runs', type=int, default=3)
    p.add_argument('--sim', type=float, default=4.0)
    a = p.parse_args()
    ctl = ['--gravity-feedback']
    results = {}
    for label, kw in [('lockstep, boards in one process', {}),
                      ('lockstep, boards in six processes', {'separate_boards': True}),
                      ('lockstep, one process, command latency 0', {'boards': {'command_latency_cycles': 0}})]:
        results[label] = [rtf(run_graph(until=a.sim, controller=ctl, timeout=120, **kw))
                          for _ in range(a.runs)]
    late = [late_ratio(run_graph(until=a.sim, controller=ctl, plant={'mode': 'realtime'},
                                 boards={'mode': 'realtime'}, timeout=120))
            for _ in range(a.runs)]
    print(f'graph benchmark: {a.sim} s sim, {a.runs} runs (median; min..max)')
    for label, v in results.items():
        print(f'  real-time factor, {label:42s} {statistics.median(v):6.3f}  ({min(v):.3f}..{max(v):.3f})')
    print(f'  real-time mode, late-cycle ratio{"":28s} {statistics.median(late):6.3f}  '
          f'({min(late):.3f}..{max(late):.3f})')


if __name__ == '__main__':
    main()
