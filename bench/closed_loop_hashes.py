"""Fingerprints of in-process closed-loop runs: a guard for speed work that must not change a bit.

    python bench/closed_loop_hashes.py            # print the sha256 of every recorded array
    python bench/closed_loop_hashes.py --save F   # ... and write them to F (JSON)
    python bench/closed_loop_hashes.py --check F  # compare with F; exit 1 on any difference

Runs umis_sim.closed_loop.run_closed_loop on the reference move for the computed-torque law and
the independent PID, with and without a 10 % perturbation of the plant, and a few variants that
exercise the boards' other paths (ideal sensing, lagging boards, a drive with a current loop
and a torque factor), and the ENP arm (its closed-chain plant). Each run's recorded arrays
(times, q_true, q_measured, q_desired, effort, tool_true, tool_desired, tracking), its modes
and events are hashed (sha256 of the raw bytes, or of their repr).
tests/data/closed_loop_hashes.json holds those of this machine before the boards' compiled core
(numpy, BLAS and pybullet builds may change the last bits elsewhere: regenerate them there from
a commit known good, then change the code and --check).
"""
import argparse
import hashlib
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

from umis_control.model import load_description, load_model  # noqa: E402
from umis_control.model.robot import RobotModel               # noqa: E402
from umis_control.trajectory import plan_named_move           # noqa: E402
from umis_sim.closed_loop import run_closed_loop               # noqa: E402
from umis_sim.plant import PlantOptions                        # noqa: E402

ARRAYS = ('times', 'q_true', 'q_measured', 'q_desired', 'effort', 'tool_true', 'tool_desired',
          'tracking')


def fingerprint(run) -> dict:
    out = {}
    for name in ARRAYS:
        a = getattr(run, name)
        out[name] = hashlib.sha256(a.tobytes() + repr((a.dtype.str, a.shape)).encode()).hexdigest()
    out['modes'] = hashlib.sha256(repr(run.modes).encode()).hexdigest()
    out['events'] = hashlib.sha256(repr(run.events).encode()).hexdigest()
    return out


def cases():
    d = load_description()
    model = load_model()
    move = d.move('reference')
    traj = plan_named_move(model, move, move.start, 1.0 / d.control.rate)
    for law in ('computed_torque', 'independent_pid'):
        for pct in (0, 10):
            opts = PlantOptions(initial_positions=move.start, perturbation_percent=pct,
                                perturbation_seed=1)
            yield f'{law}/perturbation{pct}', d, traj, dict(plant_options=opts, law=law)
    opts = PlantOptions(initial_positions=move.start)
    yield 'computed_torque/ideal_sensing', d, traj, dict(plant_options=opts, ideal_sensing=True)
    yield 'computed_torque/phase_offsets', d, traj, dict(plant_options=opts,
                                                         phase_offsets=[0, 1, 2, 3, 4, 1])
    yield 'computed_torque/drive_lag', d, traj, dict(
        plant_options=opts, board_settings=[dict(torque_factor=0.9 + 0.04 * i,
                                                 current_loop_bandwidth=(300.0 if i % 2 else 0.0))
                                            for i in range(d.dof)])
    enp = load_description('config/enp.yaml')
    enp_model = RobotModel.from_description(enp)
    m = enp.move('joint_sweep')
    yield 'enp/joint_sweep', enp, plan_named_move(enp_model, m, m.start, 1.0 / enp.control.rate), \
        dict(plant_options=PlantOptions(initial_positions=m.start))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--save')
    p.add_argument('--check')
    args = p.parse_args()
    result = {}
    for name, d, traj, kwargs in cases():
        result[name] = fingerprint(run_closed_loop(d, traj, **kwargs))
        print(name, hashlib.sha256(json.dumps(result[name], sort_keys=True).encode()).hexdigest()[:16])
    if args.save:
        with open(args.save, 'w') as f:
            json.dump(result, f, indent=1, sort_keys=True)
    if args.check:
        with open(args.check) as f:
            expected = json.load(f)
        bad = [f'{case}.{key}' for case in expected for key in expected[case]
               if result.get(case, {}).get(key) != expected[case][key]]
        if bad:
            print('DIFFERENT:', ', '.join(bad))
            return 1
        print('identical: every array of every case')
    return 0


if __name__ == '__main__':
    sys.exit(main())
