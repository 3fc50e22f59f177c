"""One run of a sweep: its settings in, one flat row of figures out (tables 9.1, 10.1-10.4).

In process (default): the in-process loop (umis_sim.closed_loop: the plant, the six boards,
the controller's cycle, stepped in the graph's order; bit for bit the lockstep graph). With
``graph``: the whole ROS graph started for the run on a ROS domain of its own
(umis_control.run.run_move), so workers on one machine never share a domain.

The function is importable by name (``umis_control.sweep.runner.run_one``): a Dask worker
needs only the package installed.
"""
from __future__ import annotations

import os
import socket
import time

import numpy as np

__all__ = ['run_one', 'FIGURE_COLUMNS', 'TOOL_AXES']

TOOL_AXES = ('phi', 'theta', 'psi', 'x', 'y', 'z')


def _joint_columns(prefix: str, dof: int = 6):
    return [f'{prefix}_{i}' for i in range(1, dof + 1)]


FIGURE_COLUMNS = (['state', 'reason', 'max_x_deviation', 'max_deviation_norm']
                  + _joint_columns('steady_state_error') + _joint_columns('relative_error_percent')
                  + _joint_columns('max_joint_error')
                  + [f'tool_steady_state_error_{a}' for a in TOOL_AXES]
                  + [f'max_tool_error_{a}' for a in TOOL_AXES]
                  + ['rotation_steady_state_error', 'max_rotation_error'])


def _flatten(tables: dict, deviation: dict) -> dict:
    row = {'max_x_deviation': float(deviation['x']), 'max_deviation_norm': float(deviation['norm'])}
    for key in ('steady_state_error', 'relative_error_percent', 'max_joint_error'):
        for i, v in enumerate(tables[key], start=1):
            row[f'{key}_{i}'] = float(v)
    for key in ('tool_steady_state_error', 'max_tool_error'):
        for a in TOOL_AXES:
            row[f'{key}_{a}'] = float(tables[key][a])
    for key in ('rotation_steady_state_error', 'max_rotation_error'):
        row[key] = float(tables.get(key, float('nan')))
    return row


def _in_process(run: dict) -> dict:
    from umis_control.analysis import move_tables
    from umis_control.model import RobotModel, load_description
    from umis_control.model.payload import with_payload
    from umis_control.trajectory import plan_named_move
    from umis_sim.closed_loop import run_closed_loop
    from umis_sim.plant import PlantOptions
    description = load_description(run['config'] or None)
    model = RobotModel.from_description(with_payload(description, run['payload_mass']))
    move = description.move(run['move'])
    start = move.start if move.start is not None else 0.5 * (model.lower_limits + model.upper_limits)
    trajectory = plan_named_move(model, move, start, 1.0 / description.control.rate)
    options = PlantOptions(friction=run['friction'],
                           payload_mass=run['payload_mass'] + run['unmodelled_payload_mass'],
                           perturbation_percent=run['perturbation_percent'],
                           perturbation_seed=run['perturbation_seed'],
                           initial_positions=tuple(start))
    r = run_closed_loop(description, trajectory, plant_options=options, law=run['law'],
                        gains=run['gains'], friction_compensation=run['friction_compensation'],
                        ideal_sensing=run['ideal_sensing'], controller_payload=run['payload_mass'],
                        phase_offsets=run['board_phases'] or None)
    bad = [e for _, e in r.events if str(e).startswith(('aborted', 'stopped'))]
    state, reason = ('aborted', bad[0]) if bad else ('succeeded', '')
    ref_times = r.times[r.tracking]
    dev = (r.tool_true - r.tool_desired)[r.tracking]
    deviation = {'x': np.max(np.abs(dev[:, 0])), 'norm': np.max(np.linalg.norm(dev, axis=1))}
    tables = move_tables(model, r.times, r.q_measured, r.q_desired - r.q_measured, ref_times,
                         trajectory.tool_poses, float(ref_times[0]), trajectory.duration).as_dict()
    return {'state': state, 'reason': reason, **_flatten(tables, deviation)}


def _graph(run: dict) -> dict:
    from umis_control.graph_spec import GraphOptions
    from umis_control.run import run_move
    if any(run['board_phases']):
        raise ValueError('board_phases: not available with --graph (every board of a graph '
                         'takes the same parameters); run in process')
    options = GraphOptions(config=run['config'], law=run['law'], gains=run['gains'],
                           friction_compensation=run['friction_compensation'],
                           friction=run['friction'], payload_mass=run['payload_mass'],
                           unmodelled_payload_mass=run['unmodelled_payload_mass'],
                           perturbation_percent=run['perturbation_percent'],
                           perturbation_seed=run['perturbation_seed'],
                           ideal_sensing=run['ideal_sensing'])
    out = run_move(options, run['move'])
    row = {'state': out['state'], 'reason': out.get('reason') or ''}
    if 'tables' in out and 'true_deviation' in out:
        row.update(_flatten(out['tables'], out['true_deviation']))
    return row


def run_one(run: dict, graph: bool = False) -> dict:
    """The row of one run: its settings, its figures (NaN where the run has none: a move
    that did not succeed in a graph), where and how long it ran."""
    t0 = time.perf_counter()
    figures = _graph(run) if graph else _in_process(run)
    row = {k: v for k, v in run.items() if k != 'board_phases'}
    row['board_phases'] = ','.join(map(str, run['board_phases']))
    row['mode'] = 'graph' if graph else 'in_process'
    for column in FIGURE_COLUMNS:
        row[column] = figures.get(column, '' if column in ('state', 'reason') else float('nan'))
    row['wall_s'] = round(time.perf_counter() - t0, 3)
    row['host'] = f'{socket.gethostname()}:{os.getpid()}'
    return row
