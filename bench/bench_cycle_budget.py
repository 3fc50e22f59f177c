"""Where a lockstep cycle's time goes: microseconds per process per 2.5 ms controller cycle.

    python bench/bench_cycle_budget.py [--runs 3] [--setups reference,bus,bus+recorder,wired,wired+recorder]

The whole graph runs the reference move (as `umis up --move reference` does) with a probe in
every process (bench/cycle_probe/sitecustomize.py: rclpy's publish and every callback timed by
the main thread's CPU clock, nothing else changed). Counters are read when the move starts
executing (planning over) and when it has ended and settled, so the figures are the motion's.
Per process and cycle:

- ``publish``: CPU in ``Publisher.publish`` (serialisation and the DDS write);
- ``receive``: CPU in the executor outside the callbacks (waiting-set work, take, deserialise);
- ``compute``: the rest of the main thread's CPU (callbacks and the process's own loop:
  physics, board logic, the control law, the recorder's writing);
- ``dds threads``: CPU of the process's other threads (Fast DDS's receive/event threads);
- ``wait``: wall time the main thread was not on a CPU (waiting for peers, or for a core).

The sum of every process's CPU per cycle against the wall time per cycle tells whether the
graph is bound by its compute (two cores: at most 2 x the wall time) or by its hand-offs.
Medians over runs; ``lockstep real-time factor`` = 2.5 ms / wall per cycle. The reference is
the per-axis board topics set-up (the reference layout of issue 16), timed in the same runs.
"""
import argparse
import json
import os
import signal
import statistics
import sys
import tempfile
import time
from dataclasses import replace

HERE = os.path.dirname(os.path.abspath(__file__))
PROBE = os.path.join(HERE, 'cycle_probe')
PERIOD = 0.0025

SETUPS = {
    'reference': ('per-axis board topics, no recorder (the reference layout)',
                  lambda tmp, i: dict(extra_board_params={'bus': False})),
    'bus': ('boards on the bus, no recorder', lambda tmp, i: {}),
    'bus+recorder': ('boards on the bus, MCAP recorder on every topic (umis up, the demo)',
                     lambda tmp, i: dict(record=os.path.join(tmp, f'run{i}.mcap'))),
    'wired': ('boards in the plant\'s process (--boards-with-plant), no recorder',
              lambda tmp, i: dict(boards_with_plant=True)),
    'wired+recorder': ('boards in the plant\'s process, MCAP recorder on every topic',
                       lambda tmp, i: dict(boards_with_plant=True,
                                           record=os.path.join(tmp, f'wired{i}.mcap'))),
}


def snapshot(graph, folder):
    """SIGUSR1 to every process of the graph; wait until each has written its row."""
    counts = {}
    for name, p in graph.procs.items():
        path = os.path.join(folder, f'{p.pid}.jsonl')
        counts[name] = _rows(path)
        p.send_signal(signal.SIGUSR1)
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        if all(_rows(os.path.join(folder, f'{p.pid}.jsonl')) > counts[n]
               for n, p in graph.procs.items()):
            break
        time.sleep(0.02)
    return {n: _last(os.path.join(folder, f'{p.pid}.jsonl')) for n, p in graph.procs.items()}


def _rows(path):
    try:
        with open(path) as f:
            return sum(1 for _ in f)
    except OSError:
        return 0


def _last(path):
    try:
        with open(path) as f:
            lines = f.read().splitlines()
        return json.loads(lines[-1]) if lines else None
    except OSError:
        return None


def budget(first, last, cycles):
    """us per cycle for one process, from two snapshots."""
    d = {k: last[k] - first[k] for k in ('publish', 'callbacks', 'spin', 'main_thread_cpu',
                                          'process_cpu', 'wall')}
    receive = max(0.0, d['spin'] - d['callbacks'])
    compute = d['main_thread_cpu'] - d['publish'] - receive
    per = 1e6 / cycles
    return {'publish': d['publish'] * per, 'receive': receive * per, 'compute': compute * per,
            'dds threads': (d['process_cpu'] - d['main_thread_cpu']) * per,
            'wait': (d['wall'] - d['main_thread_cpu']) * per, 'wall': d['wall'] * per}


def run_once(options, folder):
    from umis_control.launcher import started_graph
    from umis_control.model import load_description
    from umis_msgs_py.isolation import isolated_environment
    description = load_description(options.config or None)
    move = description.move('reference')
    options = replace(options, initial_positions=tuple(move.start))
    env, lease = isolated_environment(dict(os.environ))
    env['UMIS_CYCLE_PROBE'] = folder
    env['PYTHONPATH'] = os.pathsep.join([PROBE] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    marks = {}
    try:
        with started_graph(options, env, record_signals=not options.record) as (graph, monitor, env):
            monitor.wait_for_graph(graph, hold=0.5)

            def at_start(mon, statuses):
                if 'start' not in marks and any(st[1] == 'executing' for st in statuses):
                    marks['start'] = (mon.last_measured_time, snapshot(graph, folder),
                                      time.process_time(), time.monotonic())
            rec = monitor.run_goal(lambda: monitor.send_named('reference'), 'reference', graph,
                                   settle=0.5, during=at_start)
            marks['end'] = (monitor.last_measured_time, snapshot(graph, folder),
                            time.process_time(), time.monotonic())
    finally:
        lease.release()
    if rec.state != 'succeeded' or 'start' not in marks:
        raise RuntimeError(f'the reference move ended {rec.state}: {rec.reason}')
    (sim0, snap0, cpu0, wall0), (sim1, snap1, cpu1, wall1) = marks['start'], marks['end']
    cycles = (sim1 - sim0) / PERIOD
    rows = {name: budget(snap0[name], snap1[name], cycles) for name in snap0
            if snap0[name] and snap1[name]}
    rows['launcher (monitor)'] = {'compute': (cpu1 - cpu0) * 1e6 / cycles,
                                  'wall': (wall1 - wall0) * 1e6 / cycles}
    return rows, (wall1 - wall0) * 1e6 / cycles


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--runs', type=int, default=3)
    p.add_argument('--setups', default='reference,bus,bus+recorder,wired,wired+recorder',
                   help=f'comma-separated, of: {", ".join(SETUPS)} (default: all)')
    a = p.parse_args()
    from umis_control.launcher import GraphOptions
    chosen = [s.strip() for s in a.setups.split(',') if s.strip()]
    unknown = [s for s in chosen if s not in SETUPS]
    if unknown:
        p.error(f'--setups: unknown {unknown}; known: {list(SETUPS)}')
    results = {s: [] for s in chosen}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.runs):             # interleaved: machine noise hits every set-up alike
            for s in chosen:
                folder = tempfile.mkdtemp(dir=tmp)
                results[s].append(run_once(GraphOptions(**SETUPS[s][1](tmp, i)), folder))
    columns = ('publish', 'receive', 'compute', 'dds threads', 'wait')
    print(f'cycle budget: reference move, lockstep, us per 2.5 ms controller cycle, '
          f'median of {a.runs} runs (from "executing" to the end + 0.5 s settle)')
    reference_wall = statistics.median(w for _, w in results[chosen[0]])
    for s in chosen:
        runs = results[s]
        wall = statistics.median(w for _, w in runs)
        print(f'\n  {SETUPS[s][0]}: wall {wall:.0f} us per cycle, real-time factor '
              f'{PERIOD * 1e6 / wall:.2f} (x{reference_wall / wall:.2f} the {chosen[0]} set-up)')
        print(f'    {"process":22s}' + ''.join(f'{c:>12s}' for c in columns) + f'{"cpu total":>12s}')
        names = sorted({n for rows, _ in runs for n in rows}, key=lambda n: (n.startswith('launcher'), n))
        total_cpu = []
        for n in names:
            cells = {c: statistics.median(rows[n].get(c, 0.0) for rows, _ in runs if n in rows)
                     for c in columns}
            cpu = sum(cells[c] for c in columns if c != 'wait')
            total_cpu.append(cpu)
            line = ''.join(f'{cells[c]:12.0f}' if (c in ('compute',) or not n.startswith('launcher'))
                           else f'{"":>12s}' for c in columns)
            print(f'    {n:22s}{line}{cpu:12.0f}')
        cpu = sum(total_cpu)
        print(f'    all processes: {cpu:.0f} us of CPU per cycle = {cpu / wall:.2f} cores busy '
              f'on average (this machine: {os.cpu_count()}); 3x real time needs the cycle in '
              f'{PERIOD * 1e6 / 3:.0f} us of wall')


if __name__ == '__main__':
    sys.exit(main())
