"""Digests of the in-process loop's recordings: a speed change must leave them bit for bit.

    python bench/closed_loop_digest.py --save before.json     # on the code before a change
    python bench/closed_loop_digest.py --check before.json    # after it: exit 1 on a difference

Runs ``umis_sim.closed_loop.run_closed_loop`` on the reference move for the three laws with
and without a 10 % perturbation of the plant, full friction compensation with the
response-time gains, an unknown 14 kg payload (the abort path) and the ideal, frictionless
case; prints the sha256 (16 hex digits) of every recorded array, the modes and the events.
The digests depend on the machine's numpy/BLAS: compare runs on one machine, never against
figures from another.
"""
import argparse
import hashlib
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

from umis_control.model import load_description, load_model  # noqa: E402
from umis_control.trajectory import plan_named_move           # noqa: E402
from umis_sim.closed_loop import run_closed_loop               # noqa: E402
from umis_sim.plant import PlantOptions                        # noqa: E402

ARRAYS = ('times', 'q_true', 'q_measured', 'q_desired', 'effort', 'tool_true', 'tool_desired',
          'tracking')


def cases(start):
    out = {}
    for law in ('computed_torque', 'computed_torque_pid', 'independent_pid'):
        for percent in (0, 10):
            out[f'{law}/perturbation {percent}%'] = dict(law=law, plant_options=PlantOptions(
                initial_positions=start, perturbation_percent=percent, perturbation_seed=1))
    out['computed_torque/full friction, response_time gains'] = dict(
        gains='response_time', friction_compensation='full',
        plant_options=PlantOptions(initial_positions=start))
    out['computed_torque/unknown 14 kg payload'] = dict(
        settle_after=0.6, plant_options=PlantOptions(initial_positions=start, payload_mass=14.0))
    out['computed_torque/ideal sensing, no friction'] = dict(
        friction_compensation='none', ideal_sensing=True,
        plant_options=PlantOptions(friction=False, initial_positions=start))
    return out


def digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument('--save', metavar='FILE')
    g.add_argument('--check', metavar='FILE')
    args = p.parse_args()
    d, model = load_description(), load_model()
    move = d.move('reference')
    trajectory = plan_named_move(model, move, move.start, 1.0 / d.control.rate)
    result = {}
    for name, kw in cases(move.start).items():
        run = run_closed_loop(d, trajectory, **kw)
        h = {}
        for field in ARRAYS:
            a = np.ascontiguousarray(getattr(run, field))
            h[field] = digest(a.tobytes() + str(a.dtype).encode() + str(a.shape).encode())
        h['modes'] = digest(repr([str(m) for m in run.modes]).encode())
        h['events'] = digest(repr(run.events).encode())
        result[name] = h
        print(f'{name}: {len(run.times)} cycles, {len(run.events)} events, effort {h["effort"]}')
    if args.save:
        with open(args.save, 'w') as f:
            json.dump(result, f, indent=1, sort_keys=True)
        print(f'saved {args.save}')
    if args.check:
        with open(args.check) as f:
            want = json.load(f)
        diff = [f'{name}: {k}' for name in sorted(set(want) | set(result))
                for k in sorted(set(want.get(name, {})) | set(result.get(name, {})))
                if want.get(name, {}).get(k) != result.get(name, {}).get(k)]
        if diff:
            print('DIFFERENT from ' + args.check + ':\n  ' + '\n  '.join(diff))
            return 1
        print(f'bit-identical to {args.check} ({len(result)} runs)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
