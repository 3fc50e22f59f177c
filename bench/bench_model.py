"""Benchmark of the robot model: median time per call, pybullet's inverse dynamics as reference.

    python bench/bench_model.py [--runs 7] [--calls 20000]

Prints, per function, the median over runs of the mean time per call (each run times
`calls` calls on random states), and the ratio to pybullet.calculateInverseDynamics timed in
the same run on the URDF generated from the UMIS description. The ENP arm (config/enp.yaml,
seed 000's parallelogram loop) beside it: its compiled tree kernel, its pure numpy reference
(coupled_dynamics, fewer calls), M, J and its closed-form IK.
"""
import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import pybullet

from umis_control.model import (geometric_jacobian, inverse_dynamics, inverse_kinematics,
                                load_model, mass_matrix, tool_pose)
from umis_control.model import DynamicsWorkspace, _kernels
from umis_control.model.coupled_dynamics import coupled_inverse_dynamics
from umis_control.model.description import shipped_description_path
from umis_control.model.urdf import write_urdf


def per_call(fn, args_list, calls):
    n = len(args_list)
    start = time.perf_counter()
    for k in range(calls):
        fn(*args_list[k % n])
    return (time.perf_counter() - start) / calls


def connect_pybullet(model):
    """(client, body): the URDF generated from the model's description, gravity as the model."""
    with tempfile.TemporaryDirectory() as tmp:
        urdf = write_urdf(model.description, Path(tmp) / 'umis.urdf')
        client = pybullet.connect(pybullet.DIRECT)
        body = pybullet.loadURDF(str(urdf), useFixedBase=True,
                                 flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
    pybullet.setGravity(*model.gravity, physicsClientId=client)
    return client, body


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=7)
    parser.add_argument('--calls', type=int, default=20000)
    args = parser.parse_args()

    model = load_model()
    rng = np.random.default_rng(0)
    states = [(rng.uniform(-3, 3, 6), rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6))
              for _ in range(256)]
    poses = [(tool_pose(model, rng.uniform(model.lower_limits, model.upper_limits)),)
             for _ in range(64)]
    client, body = connect_pybullet(model)
    lists = [(q.tolist(), qd.tolist(), qdd.tolist()) for q, qd, qdd in states]
    base_acc = -model.gravity

    cases = {
        'pybullet calculateInverseDynamics (reference)':
            (lambda q, qd, qdd: pybullet.calculateInverseDynamics(body, q, qd, qdd,
                                                                  physicsClientId=client),
             lists, args.calls),
        'inverse_dynamics (validated API)': (lambda q, qd, qdd: inverse_dynamics(model, q, qd, qdd),
                                             states, args.calls),
        'inverse_dynamics kernel (_kernels.rnea)':
            (lambda q, qd, qdd: _kernels.rnea(model.alpha, model.a, model.d, model.mass,
                                              model.center_of_mass, model.inertia, q, qd, qdd,
                                              base_acc), states, args.calls),
        'mass_matrix M(q)': (lambda q, qd, qdd: mass_matrix(model, q), states, args.calls),
        'geometric_jacobian J(q)': (lambda q, qd, qdd: geometric_jacobian(model, q), states,
                                    args.calls),
        'inverse_kinematics (all solutions)': (lambda T: inverse_kinematics(model, T), poses,
                                               max(200, args.calls // 100)),
    }
    enp = load_model(shipped_description_path('enp'))
    enp_states = [(rng.uniform(enp.lower_limits, enp.upper_limits), rng.uniform(-2, 2, 6),
                   rng.uniform(-5, 5, 6)) for _ in range(256)]
    enp_poses = [(tool_pose(enp, q),) for q, _, _ in enp_states[:64]]
    enp_workspace = DynamicsWorkspace(enp)
    cases.update({
        'ENP inverse_dynamics (validated API, compiled)':
            (lambda q, qd, qdd: inverse_dynamics(enp, q, qd, qdd), enp_states, args.calls),
        'ENP DynamicsWorkspace.inverse_dynamics (law)':
            (enp_workspace.inverse_dynamics, enp_states, args.calls),
        'ENP inverse dynamics, pure numpy reference':
            (lambda q, qd, qdd: coupled_inverse_dynamics(enp, q, qd, qdd), enp_states,
             max(50, args.calls // 400)),
        'ENP mass_matrix M(q)': (lambda q, qd, qdd: mass_matrix(enp, q), enp_states, args.calls),
        'ENP geometric_jacobian J(q)': (lambda q, qd, qdd: geometric_jacobian(enp, q),
                                        enp_states, max(200, args.calls // 10)),
        'ENP inverse_kinematics (all solutions)': (lambda T: inverse_kinematics(enp, T),
                                                   enp_poses, max(200, args.calls // 100)),
    })
    for fn, arglist, _ in cases.values():   # compile and warm up
        for a in arglist[:4]:
            fn(*a)
    results = {name: [] for name in cases}
    for _ in range(args.runs):
        for name, (fn, arglist, calls) in cases.items():
            results[name].append(per_call(fn, arglist, calls))
    pybullet.disconnect(client)

    ref = statistics.median(results['pybullet calculateInverseDynamics (reference)'])
    print(f'model benchmark: {args.runs} runs, median of per-call means')
    print(f'{"function":50s} {"median us":>10s} {"min us":>8s} {"x pybullet ID":>14s}')
    for name, times in results.items():
        med = statistics.median(times)
        print(f'{name:50s} {med * 1e6:10.2f} {min(times) * 1e6:8.2f} {med / ref:14.2f}')
    pure = statistics.median(results['ENP inverse dynamics, pure numpy reference'])
    compiled = statistics.median(results['ENP DynamicsWorkspace.inverse_dynamics (law)'])
    print(f'ENP inverse dynamics: compiled {pure / compiled:.0f}x faster than the pure reference')


if __name__ == '__main__':
    main()
