"""`umis up` and `umis demo`: the graph started from a config, a named move, the tables.

``umis up`` starts every node (lockstep by default), waits until the graph holds the arm,
sends one named move, waits for its result, prints a summary and shuts everything down.
``umis demo`` runs the reference move (table 8.1) with computed torque and with the
independent PID baseline on the emulated robot (friction, encoders, velocity filter), then
the seed's simulation comparison of table 9.1 (perturbed masses and inertias, no friction,
ideal sensing, response-time gains against hand-tuned gains), and prints the tables with
the seed's figures beside ours.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import replace
from typing import Optional

import numpy as np

from umis_control.analysis import SEED, max_x_deviation, move_tables
from umis_control.launcher import Graph, GraphError, GraphOptions, started_graph
from umis_control.model import load_description
from umis_control.model.robot import RobotModel

__all__ = ['run_move', 'demo', 'serve']


def run_move(options: GraphOptions, move: str, settle: float = 0.5, hold: float = 0.5,
             env=None) -> dict:
    """Start the graph, run the named move, stop the graph. Returns the run's figures.

    ``env`` None: the graph gets a ROS domain of its own and localhost-only discovery
    (:mod:`umis_msgs_py.isolation`; ``options.domain`` / ``options.network`` override);
    else the processes get ``env`` as it is (the caller isolates, as the tests do)."""
    description = load_description(options.config or None)
    model = RobotModel.from_description(description)
    named = description.move(move)            # KeyError names the known moves
    if options.initial_positions is None and named.start is not None:
        options = replace(options, initial_positions=tuple(named.start))
    wall0 = time.monotonic()
    with started_graph(options, env, record_signals=not options.record) as (graph, monitor, env):
        monitor.wait_for_graph(graph, hold=hold)
        up = time.monotonic() - wall0
        sim0, wall1 = monitor.last_measured_time, time.monotonic()
        accepted = {}

        def note_acceptance(mon, statuses):      # planning ends: the motion's own pace from here
            if not accepted and any(st[1] == 'accepted' for st in statuses):
                accepted.update(sim=mon.last_measured_time, wall=time.monotonic())

        rec = monitor.run_goal(lambda: monitor.send_named(move), move, graph, settle=settle,
                               during=note_acceptance)
        wall2 = time.monotonic()
        rtf_all = (monitor.last_measured_time - sim0) / (wall2 - wall1)
        rtf = ((monitor.last_measured_time - accepted['sim']) / (wall2 - accepted['wall'])
               if accepted and wall2 > accepted['wall'] else rtf_all)
        realtime = None
        if options.mode == 'realtime':
            monitor.spin(1.1)            # the plant's and boards' periodic figures
            realtime = monitor.realtime_figures()
    out = {'move': move, 'state': rec.state, 'reason': rec.reason, 'law': options.law,
           'gains': options.gains, 'start_time': rec.start_time, 'duration': rec.duration,
           'startup_wall_s': round(up, 2), 'real_time_factor': round(rtf, 3),
           'real_time_factor_with_planning': round(rtf_all, 3),
           'logs': graph.log_dir, 'record': rec,
           'ros_domain': int(env.get('ROS_DOMAIN_ID', '0') or 0),
           'discovery_range': env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET'),
           'mode': options.mode}
    if realtime is not None:
        out['realtime'] = realtime
    if options.record:
        out.update(_from_recording(model, options.record, rec, graph.recorder_counts()))
    elif rec.state == 'succeeded':
        tables = move_tables(model, rec.times, rec.q_measured, rec.error, rec.ref_times,
                             rec.tool_desired, rec.start_time, rec.duration)
        out['tables'] = tables.as_dict()
        if rec.q_true is not None:
            out['true_deviation'] = max_x_deviation(model, rec.times, rec.q_true, rec.ref_times,
                                                    rec.tool_desired, rec.start_time, rec.duration)
    return out


def serve(options: GraphOptions, move: str = 'reference', out=print,
          console_port: Optional[int] = None) -> int:
    """`umis up --serve`: start the graph with the arm at ``move``'s start pose, wait until
    the controller holds it, say how to reach it, and keep it holding until Ctrl-C (then every
    process is ended, by PID). Sim time runs freely (no gate): the commands' goals start on
    the next cycles. ``console_port``: also `umis console` on that port, as a child process
    on the graph's domain, ended with it. Returns the exit code (4: a node died)."""
    import sys
    description = load_description(options.config or None)
    named = description.move(move)            # KeyError names the known moves
    options = replace(options, first_goal_at=0.0)
    if options.initial_positions is None and named.start is not None:
        options = replace(options, initial_positions=tuple(named.start))
    with started_graph(options, None, record_signals=False) as (graph, monitor, env):
        monitor.wait_for_graph(graph, hold=0.5)
        domain = env.get('ROS_DOMAIN_ID', '0')
        rng = env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET')
        start = ', '.join(f'{q:.4f}' for q in options.initial_positions or ())
        out(f'[umis] the graph holds the arm at [{start}] ({move}\'s start), {options.mode}; '
            f'ROS domain {domain}, discovery {rng}; logs in {graph.log_dir}'
            + (f'; recording {options.record}' if options.record else ''))
        console = None
        if console_port is not None:
            console = _start_console(env, options.config, console_port, graph.log_dir)
            out(f'[umis] console on http://127.0.0.1:{console_port}/ (its log: '
                f'{os.path.join(graph.log_dir, "console.log")})')
        out(f'[umis] from another terminal:\n'
            f'  export ROS_DOMAIN_ID={domain} ROS_AUTOMATIC_DISCOVERY_RANGE={rng}\n'
            f'  umis status; umis move {move}; umis pose --watch; umis stop\n'
            f'[umis] Ctrl-C stops the graph')
        sys.stdout.flush()
        try:
            while True:
                monitor.spin(0.5)
                graph.check_alive()
                if console is not None and console.poll() is not None:
                    raise GraphError(f'the console exited with code {console.returncode} (see '
                                     f'{os.path.join(graph.log_dir, "console.log")})')
        except KeyboardInterrupt:         # Ctrl-C or SIGTERM (the monitor's handlers)
            out('[umis] stopping the graph ...')
        finally:
            if console is not None:
                Graph._end([console], 10.0)
    out('[umis] every node stopped')
    return 0


def _start_console(env: dict, config: str, port: int, log_dir: str):
    """`umis console` as a child process on the graph's environment, by PID."""
    import subprocess
    import sys
    cmd = [sys.executable, '-m', 'umis_control.cli', 'console', '--port', str(port)]
    if config:
        cmd += ['--config', config]
    with open(os.path.join(log_dir, 'console.log'), 'w') as log:    # the child keeps its copy
        return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)


def _from_recording(model, path: str, rec, counts: dict) -> dict:
    """The run's tables computed from its MCAP file (the analysis tool's way)."""
    from .analysis.recording import analyze_run, load_run
    out = {'recording': path,
           'recorder': {k: counts.get(k) for k in ('received', 'written', 'files', 'missing',
                                                    'missing_by_topic')}}
    if rec.state != 'succeeded':
        return out
    run = load_run(path)
    moves = [m for m in analyze_run(model, run) if m['goal_id'] == rec.info.get('goal_id')] \
        or analyze_run(model, run)[-1:]
    if not moves or 'tables' not in moves[0]:
        raise GraphError(f'{path}: the recording holds no analysable move '
                         f'({moves[0].get("error", "no move") if moves else "no move"})')
    out['tables'] = moves[0]['tables']
    if 'true_deviation' in moves[0]:
        out['true_deviation'] = moves[0]['true_deviation']
    return out


def _fmt(v, w=8, p=4):
    return f'{v:{w}.{p}f}' if isinstance(v, float) else f'{v:>{w}}'


def print_up(result: dict):
    print(f"move {result['move']}: {result['state']}"
          + (f" ({result['reason']})" if result['reason'] else '')
          + f"; {result['law']}, {result['gains']} gains; real-time factor {result['real_time_factor']}")
    if 'tables' in result:
        t = result['tables']
        print('  max joint error (rad):   ' + ' '.join(_fmt(v, 8, 5) for v in t['max_joint_error']))
        print('  steady-state error (rad):' + ' '.join(_fmt(v, 8, 5) for v in t['steady_state_error']))
        print('  max tool error:          ' + ' '.join(f'{k} {v:.2e}' for k, v in t['max_tool_error'].items()))
        if 'true_deviation' in result:
            print(f"  true tool deviation (plant): max {result['true_deviation']['norm']:.3e} m")
    if result.get('realtime'):
        f = result['realtime']
        print(f"  real time: {f['late_cycles']} late cycles of {f['cycles']} (worst lateness "
              f"{f['worst_lateness_ms']:.2f} ms; sim time slipped {f['slipped_ms']:.1f} ms behind); boards drove {f['stale_command_cycles']} cycles on a "
              f"command not renewed (oldest {f['max_command_age_ms']:.2f} ms; watchdog 10 ms)")
    if result.get('recording'):
        r = result.get('recorder') or {}
        print(f"  recording: {result['recording']} ({r.get('written')} messages written of "
              f"{r.get('received')} received, {r.get('missing')} missing); tables computed from it")
    print(f"  logs: {result['logs']}")


def default_record_dir(prefix: str) -> str:
    return os.path.join('recordings', time.strftime(f'{prefix}_%Y%m%d_%H%M%S'))


def log_root(env=None) -> str:
    """Where ROS puts logs, as rcl does: ``$ROS_LOG_DIR``, else ``$ROS_HOME/log``, else
    ``~/.ros/log``."""
    env = os.environ if env is None else env
    if env.get('ROS_LOG_DIR'):
        return os.path.expanduser(env['ROS_LOG_DIR'])
    return os.path.join(os.path.expanduser(env.get('ROS_HOME') or '~/.ros'), 'log')


def default_log_dir(command: str, env=None) -> str:
    """A run's own log folder in :func:`log_root`: ``umis_<command>_<date>_<time>_<pid>``
    (the pid: two runs started in the same second get two folders)."""
    return os.path.join(log_root(env), time.strftime(f'umis_{command}_%Y%m%d_%H%M%S') + f'_{os.getpid()}')


def default_fidelity(description) -> str:
    """The demo's emulated robot: the description's `as_the_robot` profile if it has one,
    else the ideal emulator ('')."""
    return 'as_the_robot' if any(n == 'as_the_robot' for n, _ in description.fidelity) else ''


def demo(config: str = '', perturbation: float = 10.0, perturbation_seed: int = 1,
         env=None, progress=print, record_dir: str = '', domain=None, network=None,
         log_dir: str = '', fidelity: Optional[str] = None) -> dict:
    """The four runs, each recorded into ``record_dir`` (``''``: not recorded), each run's
    logs in ``log_dir/<run>/`` (``''``: a temporary folder per run). ``fidelity``: the
    profile the two table-10 runs' robot has (None: :func:`default_fidelity`; '': the ideal
    emulator); table 9.1's runs are the seed's simulation (no profile)."""
    if record_dir:
        os.makedirs(record_dir, exist_ok=True)
    if fidelity is None:
        fidelity = default_fidelity(load_description(config or None))
    base = GraphOptions(config=config, domain=domain, network=network)
    runs = {}
    plan = [
        ('computed_torque', replace(base, law='computed_torque', fidelity=fidelity)),
        ('independent_pid', replace(base, law='independent_pid', fidelity=fidelity)),
        ('table_9_1_response_time', replace(base, gains='response_time', friction=False,
                                            friction_compensation='none', ideal_sensing=True,
                                            perturbation_percent=perturbation,
                                            perturbation_seed=perturbation_seed)),
        ('table_9_1_hand_tuned', replace(base, friction=False, friction_compensation='none',
                                         ideal_sensing=True, perturbation_percent=perturbation,
                                         perturbation_seed=perturbation_seed)),
    ]
    recordings = {}
    for label, options in plan:
        if record_dir:
            recordings[label] = os.path.join(record_dir, f'{label}.mcap')
            options = replace(options, record=recordings[label])
        if log_dir:
            options = replace(options, log_dir=os.path.join(log_dir, label))
        progress(f'[demo] {label}: starting the graph ...')
        r = run_move(options, 'reference', env=env)
        if r['state'] != 'succeeded':
            raise GraphError(f'{label}: the reference move {r["state"]}: {r["reason"]} (logs {r["logs"]})')
        progress(f'[demo] {label}: {r["state"]}, real-time factor {r["real_time_factor"]}')
        r.pop('record')
        runs[label] = r
    return {'runs': runs, 'seed': SEED,
            'conditions': {
                'tables_10': (f'emulated robot, profile {fidelity} (config fidelity:)' if fidelity
                              else 'the ideal emulator') + ': plant friction on, 17-bit encoders, '
                             '10-period velocity filter, Coulomb friction compensation (computed torque)',
                'fidelity': fidelity,
                'table_9_1': f'seed simulation: masses and inertias perturbed +-{perturbation:g}% '
                             f'(seed {perturbation_seed}), no friction, ideal sensing'},
            'recording': recordings or None}


def _percent(value) -> str:
    """A relative error in %, or n/a for a joint that does not move (no division by 0)."""
    return f'{value:10.2f}' if value == value else f"{'n/a':>10s}"


def print_demo(result: dict):
    runs, seed = result['runs'], result['seed']
    ct, pid = runs['computed_torque']['tables'], runs['independent_pid']['tables']
    s1 = seed['table_10_1']
    axes = range(len(ct['initial']))
    print('Reference move (table 8.1): tool 20 cm along -X in 4 s, orientation kept')
    print(f"Conditions: {result['conditions']['tables_10']}\n")
    print('Table 10.1  steady-state joint error, computed torque (ours | seed)')
    print('  axis  q0 (rad)  qf (rad)  dq (rad)  e_ss ours (rad) e_ss seed (rad)  rel% ours  rel% seed')
    for i in axes:
        print(f"  {i + 1:4d} {ct['initial'][i]:9.4f} {ct['final_desired'][i]:9.4f} {ct['variation'][i]:9.4f}"
              f"  {ct['steady_state_error'][i]:15.5f} {s1['steady_state_error'][i]:15.4f}"
              f"  {_percent(ct['relative_error_percent'][i])} {_percent(s1['relative_error_percent'][i])}")
    print('\nTable 10.3  maximum joint tracking error (rad)')
    print('  axis   CT ours (rad) CT seed (rad) PID ours (rad) PID seed (rad)')
    for i in axes:
        print(f"  {i + 1:4d}  {ct['max_joint_error'][i]:13.5f} {seed['table_10_3']['computed_torque'][i]:13.4f}"
              f"  {pid['max_joint_error'][i]:13.5f} {seed['table_10_3']['independent_pid'][i]:13.4f}")
    print('\nTable 10.4  maximum tool tracking error (Euler X-Y-Z differences and the rotation angle '
          'between the frames in rad, position in m)')
    print('  coord          CT ours    CT seed   PID ours   PID seed')
    for k, unit in (('phi', 'rad'), ('theta', 'rad'), ('psi', 'rad'), ('x', 'm'), ('y', 'm'), ('z', 'm')):
        print(f"  {k + ' (' + unit + ')':12s} {ct['max_tool_error'][k]:9.5f} {seed['table_10_4']['computed_torque'][k]:10.4f}"
              f" {pid['max_tool_error'][k]:10.5f} {seed['table_10_4']['independent_pid'][k]:10.4f}")
    print(f"  {'angle (rad)':12s} {ct.get('max_rotation_error', float('nan')):9.5f} {'n/a':>10s}"
          f" {pid.get('max_rotation_error', float('nan')):10.5f} {'n/a':>10s}"
          '   (the seed gives Euler angles only)')
    tr = runs['table_9_1_response_time']['true_deviation']['x']
    hd = runs['table_9_1_hand_tuned']['true_deviation']['x']
    print(f"\nTable 9.1  maximum X deviation of the tool ({result['conditions']['table_9_1']})")
    print('  gains                       ours (m)    seed (m)')
    print(f"  response time Tr = 0.2 s   {tr:10.3e}  {seed['table_9_1']['response_time']:10.3e}")
    print(f"  hand-tuned (9.6), (9.7)    {hd:10.3e}  {seed['table_9_1']['hand_tuned']:10.3e}")
    print(f"  ratio response/hand        {tr / hd:10.2f}  {seed['table_9_1']['response_time'] / seed['table_9_1']['hand_tuned']:10.2f}")
    rtfs = [r['real_time_factor'] for r in runs.values()]
    print(f"\nReal-time factor of the graph (lockstep): {min(rtfs):.2f}..{max(rtfs):.2f}")
    if result.get('recording'):
        print('Recordings (the tables above are computed from them; `umis analyze FILE` reprints them):')
        for label, path in result['recording'].items():
            print(f'  {label:26s} {path}')


def to_json(result: dict) -> str:
    def default(o):
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, (np.floating, np.integer)):
            return o.item()
        return str(o)
    return json.dumps(result, indent=2, default=default)


def demo_moves(config: str, env=None, progress=print, record_dir: str = '', domain=None,
               network=None) -> dict:
    """The tracking demo of a description without the seed-001 tables (no `reference` move):
    each named move on the emulated robot (plant friction, encoders, boards, computed torque
    with Coulomb compensation), then each Cartesian move with the exact model and ideal
    sensing (no friction, none compensated), each on a fresh graph, recorded into
    ``record_dir`` (``''``: not recorded)."""
    description = load_description(config or None)
    if not description.moves:
        raise ValueError(f'{description.source}: moves: none to run (the demo runs the named moves)')
    if record_dir:
        os.makedirs(record_dir, exist_ok=True)
    base = GraphOptions(config=config, domain=domain, network=network)
    plan = [(m.name, 'emulated', base) for m in description.moves]
    plan += [(m.name, 'exact', replace(base, friction=False, friction_compensation='none',
                                         ideal_sensing=True))
             for m in description.moves if m.kind == 'cartesian']
    runs, recordings = [], {}
    for move, conditions, options in plan:
        label = f'{move}_{conditions}'
        if record_dir:
            recordings[label] = os.path.join(record_dir, f'{label}.mcap')
            options = replace(options, record=recordings[label])
        progress(f'[demo] {label}: starting the graph ...')
        r = run_move(options, move, env=env)
        progress(f'[demo] {label}: {r["state"]}, real-time factor {r["real_time_factor"]}')
        r.pop('record')
        runs.append({'label': label, 'move': move, 'conditions': conditions, **r})
    return {'robot': description.name, 'source': description.source, 'runs': runs,
            'conditions': {
                'emulated': 'plant friction on, encoders and the boards\' velocity filter, '
                            'Coulomb friction compensation (computed torque)',
                'exact': 'exact model, ideal sensing, no friction (none compensated)'},
            'recording': recordings or None}


def print_demo_moves(result: dict):
    print(f"{result['robot']} ({result['source']}): its named moves, computed torque")
    for k, v in result['conditions'].items():
        print(f'  {k:9s} {v}')
    for r in result['runs']:
        print(f"\n{r['label']}: {r['state']}" + (f" ({r['reason']})" if r['reason'] else '')
              + f", real-time factor {r['real_time_factor']}")
        if 'tables' not in r:
            continue
        t = r['tables']
        print('  axis                    ' + ' '.join(f'{i + 1:>9d}' for i in range(len(t['max_joint_error']))))
        print('  max joint error (rad)   ' + ' '.join(f'{v:9.2e}' for v in t['max_joint_error']))
        print('  steady-state error (rad)' + ' '.join(f'{v:9.2e}' for v in t['steady_state_error']))
        print('  max tool error          ' + '  '.join(f'{k} {v:.2e}' for k, v in t['max_tool_error'].items()))
        if 'true_deviation' in r:
            print(f"  tool off the planned path (plant): max {r['true_deviation']['norm']:.3e} m")
    if result.get('recording'):
        print('\nRecordings (`umis analyze FILE` reprints their tables):')
        for label, path in result['recording'].items():
            print(f'  {label:26s} {path}')
