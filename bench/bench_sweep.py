"""Sweep throughput: runs per minute serially, on a local Dask cluster of 1 and of 2 workers.

    python bench/bench_sweep.py [--runs 8] [--repeats 2]

The sweep: ``--runs`` in-process runs of the reference move (table 9.1's settings, seeds
varied), each set-up timed ``--repeats`` times, interleaved (the machine's speed drifts), into
fresh tables. Prints the medians: runs per minute, the speed-up of 2 workers over 1, and the
cluster's overhead per run against the serial loop in the same process (start-up included:
the cluster's start, the workers' imports and compiled-kernel loads).
"""
import argparse
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

from umis_control.sweep import parse_spec           # noqa: E402
from umis_control.sweep.execute import run_sweep    # noqa: E402


def spec(n: int) -> dict:
    return parse_spec({'name': 'bench', 'fixed': {'friction': False, 'friction_compensation': 'none',
                                                  'ideal_sensing': True, 'perturbation_percent': 10.0},
                       'grid': {'perturbation_seed': list(range(1, n + 1))}})


def timed(n: int, tmp: str, label: str, **how) -> float:
    out = os.path.join(tmp, f'{label}_{time.monotonic_ns()}.csv')
    t0 = time.perf_counter()
    result = run_sweep(spec(n), out, progress=None, **how)
    wall = time.perf_counter() - t0
    assert result['ran'] == n and result['errors'] == 0, result
    return wall


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--runs', type=int, default=8)
    p.add_argument('--repeats', type=int, default=2)
    a = p.parse_args()
    setups = {'serial (this process)': dict(serial=True), 'local cluster, 1 worker': dict(workers=1),
              'local cluster, 2 workers': dict(workers=2)}
    walls = {k: [] for k in setups}
    with tempfile.TemporaryDirectory() as tmp:
        timed(1, tmp, 'warm', serial=True)          # compiled kernels loaded once here
        for _ in range(a.repeats):
            for label, how in setups.items():
                walls[label].append(timed(a.runs, tmp, label.split()[0], **how))
    med = {k: statistics.median(v) for k, v in walls.items()}
    print(f'machine: {os.cpu_count()} cores; {a.runs} runs per sweep, {a.repeats} repeats, medians')
    for label, wall in med.items():
        print(f'  {label:26s} {wall:7.2f} s  {a.runs / wall * 60:6.1f} runs/min  '
              f'({", ".join(f"{w:.2f}" for w in walls[label])})')
    one, two, serial = med['local cluster, 1 worker'], med['local cluster, 2 workers'], med['serial (this process)']
    print(f'  speed-up of 2 workers over 1: x{one / two:.2f}; over the serial loop: x{serial / two:.2f}')
    print(f'  cluster overhead per run (1 worker against serial, start-up included): '
          f'{(one - serial) / a.runs * 1e3:.0f} ms')


if __name__ == '__main__':
    main()
