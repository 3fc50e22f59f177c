"""Where the in-process loop's time goes, part by part, against stepSimulation in the same run.

    python bench/closed_loop_parts.py [--runs 5]

The loop of bench/bench_closed_loop.py (reference move, six boards, friction, computed torque),
its parts timed by wrapping them (perf_counter, not cProfile: a profiler inflates the small
calls): the plant's cycle (Plant.step_cycle: pybullet's stepSimulation and the Python around
it), the boards (umis_sim.board_core.BoardBankCycle frame and command), the controller's cycle
(ControllerCycle.take_reference and take_reports), the rest of the loop's body (the glue).
Each part is printed in seconds and as a multiple of stepSimulation alone for the same number of
servo periods, timed in the same run: the issue's budget is 2 for the whole loop, of which
stepSimulation itself is 1. Medians over the runs (the run with the median total ratio).

On a loaded machine the two runs (loop, then stepSimulation alone) see different loads; the
last column is steadier: each part over the time of the loop's own stepSimulation calls (timed
inside the loop, at the same moments; the wrappers add about 1 us per servo period to the loop).
"""
import pybullet                                                # noqa: E402
import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))
sys.path.insert(0, os.path.dirname(__file__))

from umis_control.control.cycle import ControllerCycle         # noqa: E402
from umis_control.model import load_description, load_model   # noqa: E402
from umis_control.trajectory import plan_named_move           # noqa: E402
from umis_sim import closed_loop                               # noqa: E402
from umis_sim.board_core import BoardBankCycle                 # noqa: E402
from umis_sim.plant import Plant, PlantOptions                 # noqa: E402
from bench_closed_loop import step_simulation_once             # noqa: E402

PARTS = ((Plant, 'step_cycle', 'plant (step_cycle, stepSimulation included)'),
         (BoardBankCycle, 'frame', 'boards: frame'),
         (BoardBankCycle, 'command', 'boards: command'),
         (ControllerCycle, 'take_reference', 'controller: take_reference'),
         (ControllerCycle, 'take_reports', 'controller: take_reports (the law)'))


def timed(spent):
    step = pybullet.stepSimulation

    def step_timed(*a, **k):
        t0 = time.perf_counter()
        try:
            return step(*a, **k)
        finally:
            spent['step'] = spent.get('step', 0.0) + time.perf_counter() - t0
    pybullet.stepSimulation = step_timed
    originals = [(pybullet, 'stepSimulation', step)]
    for owner, name, label in PARTS:
        f = getattr(owner, name)
        originals.append((owner, name, f))

        def wrapper(*a, _f=f, _label=label, **k):
            t0 = time.perf_counter()
            try:
                return _f(*a, **k)
            finally:
                spent[_label] = spent.get(_label, 0.0) + time.perf_counter() - t0
        setattr(owner, name, wrapper)
    return originals


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--runs', type=int, default=5)
    args = p.parse_args()
    d = load_description()
    model = load_model()
    move = d.move('reference')
    trajectory = plan_named_move(model, move, move.start, 1.0 / d.control.rate)
    options = PlantOptions(initial_positions=move.start)
    closed_loop.run_closed_loop(d, trajectory, plant_options=options)      # warm-up
    results = []
    for _ in range(args.runs):
        spent = {}
        originals = timed(spent)
        try:
            t0 = time.perf_counter()
            run = closed_loop.run_closed_loop(d, trajectory, plant_options=options)
            total = time.perf_counter() - t0
        finally:
            for owner, name, f in originals:
                setattr(owner, name, f)
        steps = int(round((run.times[-1] + 1.0 / d.control.rate) / options.time_step))
        results.append((total, step_simulation_once(d, options, steps), spent, steps))
    results.sort(key=lambda r: r[0] / r[2]['step'])
    total, ref, spent, steps = results[len(results) // 2]
    inner = spent['step']
    to_alone = ', '.join(f'{r[0] / r[1]:.2f}' for r in results)
    to_inner = ', '.join(f'{r[0] / r[2]["step"]:.2f}' for r in results)
    print(f'machine: {os.cpu_count()} cores; {args.runs} runs, the median one (total ratios: to '
          f'stepSimulation alone {to_alone}; to the loop\'s own stepSimulation {to_inner})')
    print(f'{"part":46s} {"s":>7s} {"us/period":>10s} {"x stepSim":>10s} {"x in-loop":>10s}')
    rows = [(label, spent.get(label, 0.0)) for _, _, label in PARTS]
    rows.insert(1, ('  of which stepSimulation', inner))
    rows.append(('the rest (the loop body, records, tool points)',
                 total - sum(v for label, v in rows if not label.startswith(' '))))
    rows.append(('total', total))
    for label, v in rows:
        print(f'{label:46s} {v:7.3f} {v / steps * 1e6:10.1f} {v / ref:10.2f} {v / inner:10.2f}')
    print(f'{"stepSimulation alone (the reference)":46s} {ref:7.3f} {ref / steps * 1e6:10.1f} '
          f'{1.0:10.2f} {ref / inner:10.2f}')


if __name__ == '__main__':
    main()
