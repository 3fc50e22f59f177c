"""Real-time mode: how many `umis up --realtime` runs succeed, and how late their cycles are.

Real time holds the boards' 10 ms watchdog to its real meaning, so it succeeds only where the
graph computes comfortably faster than real time. The reference, timed in the same run and
interleaved with the real-time runs: the lockstep graph's real-time factor (how fast the same
graph computes when nothing paces it).

    .venv/bin/python bench/bench_realtime.py [--runs 10] [--record] [--boards-with-plant]
"""
import argparse
import json
import statistics
import subprocess
import sys


def umis_up(*extra):
    out = subprocess.run([sys.executable, '-m', 'umis_control.cli', 'up', '--json', *extra],
                         capture_output=True, text=True, timeout=600)
    try:
        return json.loads(out.stdout)
    except ValueError:
        return {'state': 'no output', 'reason': out.stderr[-300:]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--runs', type=int, default=10)
    ap.add_argument('--record', action='store_true', help='with the recorder (default: --no-record)')
    ap.add_argument('--boards-with-plant', action='store_true',
                    help="the boards in the plant's process (`umis up --boards-with-plant`)")
    a = ap.parse_args()
    rec = ([] if a.record else ['--no-record']) + (['--boards-with-plant'] if a.boards_with_plant else [])
    realtime, lockstep = [], []
    for i in range(a.runs):
        r = umis_up('--realtime', *rec)
        realtime.append(r)
        f = r.get('realtime') or {}
        print(f"run {i + 1}: {r['state']:10s} late {f.get('late_cycles')} of {f.get('cycles')}, worst "
              f"{f.get('worst_lateness_ms')} ms, slipped {f.get('slipped_ms')} ms, stale-command cycles {f.get('stale_command_cycles')}, "
              f"oldest command {f.get('max_command_age_ms')} ms  {r.get('reason', '')[:80]}", flush=True)
        if i % 3 == 0:
            s = umis_up(*rec)
            lockstep.append(s.get('real_time_factor', float('nan')))
            print(f'  reference: lockstep real-time factor {lockstep[-1]}', flush=True)
    ok = sum(r['state'] == 'succeeded' for r in realtime)
    figures = [r['realtime'] for r in realtime if r.get('realtime')]
    print(f'\nreal time: {ok} of {len(realtime)} succeeded')
    if figures:
        print(f"  late cycles, median {statistics.median(f['late_cycles'] for f in figures)}; "
              f"worst lateness, median {statistics.median(f['worst_lateness_ms'] for f in figures):.2f} ms; "
              f"oldest command, median {statistics.median(f['max_command_age_ms'] for f in figures):.2f} ms "
              '(watchdog 10 ms)')
    print(f'reference: lockstep real-time factor, median {statistics.median(lockstep):.3f} '
          f'({", ".join(f"{x:.3f}" for x in lockstep)})')


if __name__ == '__main__':
    main()
