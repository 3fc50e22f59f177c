"""Which imperfection of the emulated robot makes which axis's error (issue 15).

    python bench/explain_fidelity.py [--profile as_the_robot] [--config FILE] [--no-ablation]

Runs the seed's reference move (table 8.1) in process (umis_sim.closed_loop: plant, six
boards, the controller's cycle in the graph's order, lockstep: the same figures every run)
with computed torque and with the independent-PID baseline, on the ideal emulator and on
the description's profile (config/umis.yaml, fidelity:), and prints tables 10.1, 10.3 and
10.4 beside the seed's robot (config/umis_seed_results.yaml) with the ratio ours / seed.
Then the ablation: the profile with each effect switched off in turn. The tables are
Markdown (the README's come from here).
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from umis_control.analysis.tables import SEED                  # noqa: E402
from umis_control.model import load_description                  # noqa: E402
from umis_sim.fidelity import EFFECTS, Imperfections, apply, profile, run_move   # noqa: E402

LAWS = ('computed_torque', 'independent_pid')
SHORT = {'computed_torque': 'CT', 'independent_pid': 'PID'}
XYZ = ('x', 'y', 'z')


def _quiet_run(description, imperfections, law):
    """A run with pybullet's URDF warnings (C-level, on fds 1 and 2) kept off the terminal."""
    sys.stdout.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(os.devnull, 'w') as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            run, tables, _ = run_move(description, imperfections, law)
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)
    bad = [e for _, e in run.events if str(e).startswith(('aborted', 'stopped'))]
    return tables, (bad[0] if bad else '')


def within(ours, seed) -> bool:
    return 0.5 <= abs(ours) / abs(seed) <= 2.0


def count_within(tables: dict) -> tuple:
    """(joint figures within 2x of 12, tool X/Y/Z figures within 2x of 6)."""
    joints = tool = 0
    for law in LAWS:
        t, s = tables[law], SEED['table_10_3'][law]
        joints += sum(within(a, b) for a, b in zip(t['max_joint_error'], s))
        tool += sum(within(t['max_tool_error'][k], SEED['table_10_4'][law][k]) for k in XYZ)
    return joints, tool


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--config', default='')
    p.add_argument('--profile', default='as_the_robot')
    p.add_argument('--no-ablation', action='store_true')
    a = p.parse_args(argv)
    d = load_description(a.config or None)
    try:
        im = profile(d, a.profile)
    except ValueError as exc:
        print(f'explain_fidelity: {exc}', file=sys.stderr)
        return 2
    drawn = apply(d, im).drawn
    print(f'Profile `{a.profile}` of {d.source}:')
    for k, v in im.__dict__.items():
        if v != getattr(Imperfections(), k):
            print(f'  {k} = {v}')
    print(f"  drawn: board phases (servo periods) {drawn['board_phases']}, torque factors "
          f"{[round(x, 4) for x in drawn['torque_factors']]}\n")

    runs = {}
    for label, imp in (('ideal', Imperfections()), ('profile', im)):
        runs[label] = {}
        for law in LAWS:
            tables, bad = _quiet_run(d, imp, law)
            if bad:
                print(f'  {label} {law}: {bad}')
            runs[label][law] = tables
    ideal, prof = runs['ideal'], runs['profile']

    s1 = SEED['table_10_1']['steady_state_error']
    print('Table 10.1: steady-state joint error, computed torque (rad; held out: not used to '
          'choose the profile)\n')
    print('| axis | ideal | profile | seed | profile / seed |')
    print('|---|---|---|---|---|')
    n_ss = 0
    for i, s in enumerate(s1):
        o = prof['computed_torque']['steady_state_error'][i]
        n_ss += within(o, s)
        print(f"| {i + 1} | {ideal['computed_torque']['steady_state_error'][i]:.5f} | {o:.5f} | "
              f"{s:.4f} | {o / s:.2f} |")
    print(f'\n{n_ss} of 6 within a factor 2 of the seed\'s.\n')

    print('Table 10.3: maximum joint tracking error (rad)\n')
    print('| axis | CT ideal | CT profile | CT seed | ratio | PID ideal | PID profile | PID seed | ratio |')
    print('|---|---|---|---|---|---|---|---|---|')
    for i in range(d.dof):
        row = [f'{i + 1}']
        for law in LAWS:
            s = SEED['table_10_3'][law][i]
            o = prof[law]['max_joint_error'][i]
            row += [f"{ideal[law]['max_joint_error'][i]:.5f}", f'{o:.5f}', f'{s:.4f}', f'{o / s:.2f}']
        print('| ' + ' | '.join(row) + ' |')
    print('\nTable 10.4: maximum tool tracking error (Euler X-Y-Z angles rad, position m)\n')
    print('| coordinate | CT ideal | CT profile | CT seed | ratio | PID ideal | PID profile | PID seed | ratio |')
    print('|---|---|---|---|---|---|---|---|---|')
    for k in ('phi', 'theta', 'psi') + XYZ:
        row = [k]
        for law in LAWS:
            s = SEED['table_10_4'][law][k]
            o = prof[law]['max_tool_error'][k]
            row += [f"{ideal[law]['max_tool_error'][k]:.5f}", f'{o:.5f}', f'{s:.4f}', f'{o / s:.2f}']
        print('| ' + ' | '.join(row) + ' |')
    row = ['angle (rad, the rotation between the frames)']       # not in the seed (Euler only)
    for law in LAWS:
        row += [f"{ideal[law]['max_rotation_error']:.5f}", f"{prof[law]['max_rotation_error']:.5f}", 'n/a', '']
    print('| ' + ' | '.join(row) + ' |')
    j0, t0 = count_within(ideal)
    j1, t1 = count_within(prof)
    print(f'\nWithin a factor 2 of the seed: ideal {j0} of 12 joint and {t0} of 6 tool X/Y/Z '
          f'figures; profile {j1} of 12 and {t1} of 6.\n')

    if a.no_ablation:
        return 0
    print('Ablation: the profile with one effect off (max joint error, mrad; within: figures '
          'within 2x of the seed, 12 joint + 6 tool X/Y/Z)\n')
    head = ' | '.join(f'CT {i}' for i in range(1, 7)) + ' | ' + ' | '.join(f'PID {i}' for i in range(1, 7))
    print(f'| effect off | {head} | within |')
    print('|---|' + '---|' * 13)

    def row(label, tables):
        vals = [f'{1e3 * v:.1f}' for law in LAWS for v in tables[law]['max_joint_error']]
        j, t = count_within(tables)
        print(f'| {label} | ' + ' | '.join(vals) + f' | {j}+{t} |')
    seed = {law: {'max_joint_error': SEED['table_10_3'][law],
                  'max_tool_error': SEED['table_10_4'][law]} for law in LAWS}
    row('(seed: the robot)', seed)
    row('none (the profile)', prof)
    for effect in EFFECTS:
        off = im.without(effect)
        if off == im:
            continue
        tables = {}
        for law in LAWS:
            tables[law], bad = _quiet_run(d, off, law)
            if bad:
                print(f'  ({effect} off, {law}: {bad})')
        row(effect, tables)
    row('all (the ideal emulator)', ideal)
    return 0


if __name__ == '__main__':
    sys.exit(main())
