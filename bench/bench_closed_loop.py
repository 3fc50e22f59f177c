"""The in-process loop's cost against pybullet's own stepSimulation of the same plant.

    python bench/bench_closed_loop.py [--runs 5] [--profile]

The loop (umis_sim.closed_loop): the reference move of seed 001 (4 s) with 0.5 s of hold
before and after, six boards (encoders, velocity filter, watchdog), the computed-torque law
with Coulomb compensation, friction in the plant. The reference: the same plant (same URDF,
same time step) stepped by `stepSimulation` alone for the same number of servo periods,
timed in the same run, interleaved. Prints medians of several runs: wall time, real-time
factor, microseconds per servo period, and the ratio loop / stepSimulation (the issue's
target: at most 2). ``--profile``: where one loop's time goes (cProfile, top entries).
"""
import argparse
import cProfile
import os
import pstats
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

from umis_control.model import load_description, load_model  # noqa: E402
from umis_control.trajectory import plan_named_move           # noqa: E402
from umis_sim.closed_loop import run_closed_loop               # noqa: E402
from umis_sim.plant import Plant, PlantOptions                 # noqa: E402


def loop_once(description, trajectory, options):
    t0 = time.perf_counter()
    run = run_closed_loop(description, trajectory, plant_options=options)
    return time.perf_counter() - t0, run


def step_simulation_once(description, options, steps: int) -> float:
    """The same plant, stepSimulation alone: its friction motors set once (target 0, force
    limit the Coulomb torque at rest, as every servo period of the loop sets them), no torque."""
    plant = Plant(description, options)
    try:
        pb, c = plant._pb, plant.client
        target, force = plant._motor_targets(plant._q, plant._qd, plant._no_brakes)
        pb.setJointMotorControlArray(plant.body, plant.joint_indices, pb.VELOCITY_CONTROL,
                                     targetVelocities=target.tolist(), forces=force.tolist(),
                                     physicsClientId=c)
        step = pb.stepSimulation
        t0 = time.perf_counter()
        for _ in range(steps):
            step(physicsClientId=c)
        return time.perf_counter() - t0
    finally:
        plant.close()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--runs', type=int, default=5)
    p.add_argument('--profile', action='store_true')
    args = p.parse_args()
    d = load_description()
    model = load_model()
    move = d.move('reference')
    trajectory = plan_named_move(model, move, move.start, 1.0 / d.control.rate)
    options = PlantOptions(initial_positions=move.start)
    loop_once(d, trajectory, options)                  # warm-up (compiled kernels)
    loops, steps_ref = [], []
    sim_time = steps = None
    for _ in range(args.runs):
        wall, run = loop_once(d, trajectory, options)
        loops.append(wall)
        sim_time = run.times[-1] + 1.0 / d.control.rate
        steps = int(round(sim_time / options.time_step))
        steps_ref.append(step_simulation_once(d, options, steps))
    loop, ref = statistics.median(loops), statistics.median(steps_ref)
    ratios = [a / b for a, b in zip(loops, steps_ref)]
    print(f'machine: {os.cpu_count()} cores; {args.runs} runs, medians')
    print(f'in-process loop, reference move ({sim_time:.3f} s of sim, {steps} servo periods):')
    print(f'  loop            {loop:7.3f} s  {loop / steps * 1e6:6.1f} us/period  '
          f'real-time factor {sim_time / loop:5.2f}x')
    print(f'  stepSimulation  {ref:7.3f} s  {ref / steps * 1e6:6.1f} us/period  '
          f'real-time factor {sim_time / ref:5.2f}x')
    print(f'  ratio loop / stepSimulation: {statistics.median(ratios):.2f} (per run: '
          f'{", ".join(f"{r:.2f}" for r in ratios)}; target <= 2)')
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        loop_once(d, trajectory, options)
        prof.disable()
        pstats.Stats(prof).sort_stats('tottime').print_stats(18)


if __name__ == '__main__':
    main()
