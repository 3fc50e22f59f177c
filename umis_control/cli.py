"""The `umis` command line: one entry point, one subcommand per job.

Exit codes: 0 success, 1 the move did not succeed (rejected, aborted), 2 bad input
(arguments, description file, a recording that cannot be used), 3 no solution (a pose out of reach or outside the joint
limits), 4 the graph did not start or a node died.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np

from .model import (DescriptionError, KinematicsError, inverse_kinematics, load_model,
                    pose_from_xyz_euler, pose_to_xyz_euler, tool_pose)
from .model.urdf import write_urdf, urdf_string
from .control import FRICTION_COMPENSATIONS, GAINS, LAWS

EXIT_BAD_INPUT = 2
EXIT_NO_SOLUTION = 3
EXIT_GRAPH = 4          # the graph did not start or a node died

class CliError(Exception):
    def __init__(self, message: str, code: int = EXIT_BAD_INPUT):
        self.code = code
        super().__init__(message)


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'not a finite number: {text!r}')
    return value


def _add_common(p: argparse.ArgumentParser):
    p.add_argument('--config', default=None,
                   help='robot description YAML (default: the shipped config/umis.yaml)')
    p.add_argument('--json', action='store_true', help='print JSON for scripting')


def _add_isolation(p: argparse.ArgumentParser):
    p.add_argument('--domain', type=int, default=None, metavar='N',
                   help='ROS domain of the graph (default: UMIS_DOMAIN_ID, else the first free one '
                        'of 100..199, printed)')
    p.add_argument('--network', action='store_true', default=None,
                   help='discovery on the whole subnet (default: localhost only; or UMIS_NETWORK=1)')


_FLAGS = (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse._StoreConstAction,
          argparse._HelpAction, argparse._VersionAction, argparse._CountAction)


def _default_moves() -> str:
    """The named moves of the shipped description, for `--move`'s help."""
    try:
        from .model import load_description
        return ', '.join(m.name for m in load_description().moves)
    except Exception as exc:        # help must print even without a description
        return f'the description\'s named moves (cannot list them: {exc})'


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Every option's help states its default (unless it says it already, or the option is a
    flag) and, when a metavar hides them, its choices; ``{moves}`` lists the shipped moves."""

    # A positional's names in usage and help: ``action.usage_metavar`` (a tuple: argparse < 3.13
    # fails with a TypeError naming a missing positional whose metavar is a tuple, so the
    # errors name its dest)
    def _metavar_formatter(self, action, default_metavar):
        names = getattr(action, 'usage_metavar', None)
        if names:
            return lambda size: names
        return super()._metavar_formatter(action, default_metavar)

    def _format_action_invocation(self, action):
        names = getattr(action, 'usage_metavar', None)
        if not action.option_strings and names:
            return ' '.join(names)
        return super()._format_action_invocation(action)

    def _get_help_string(self, action):
        text = action.help or ''
        if '{moves}' in text:
            text = text.replace('{moves}', _default_moves().replace('%', '%%'))
        if action.choices is not None and action.metavar is not None:
            text += ' (one of: ' + ', '.join(map(str, action.choices)).replace('%', '%%') + ')'
        value = action.default
        if isinstance(value, (list, tuple)):
            value = ' '.join(map(str, value))
        if ((action.option_strings or action.nargs in ('?', '*'))
                and not isinstance(action, _FLAGS) and not action.required
                and 'default' not in text and value is not argparse.SUPPRESS):
            shown = 'none' if value in (None, '') else value
            text += f' (default: {shown})'.replace('%', '%%')
        return text


def _pose_dict(pose) -> dict:
    return dict(pose._asdict())


def cmd_fk(args) -> int:
    model = load_model(args.config)
    q = np.array(args.q)
    if args.degrees:
        q = np.radians(q)
    if len(q) != model.dof:
        raise CliError(f'fk: expected {model.dof} joint values, got {len(q)}')
    pose = pose_to_xyz_euler(tool_pose(model, q))
    if args.json:
        print(json.dumps({'joints': q.tolist(), 'tool_pose': _pose_dict(pose)}))
    else:
        print('tool point (m):   x = {:.6f}  y = {:.6f}  z = {:.6f}'.format(*pose[:3]))
        print('Euler X-Y-Z (rad): phi = {:.6f}  theta = {:.6f}  psi = {:.6f}'.format(*pose[3:]))
    return 0


def _solution_dict(model, s) -> dict:
    return {'joints': s.q.tolist(), 'within_limits': s.within_limits,
            'violated_joints': list(s.violated_joints), 'arm_singular': s.arm_singular,
            'wrist_singular': s.wrist_singular, 'det_j11': s.arm_measure,
            'det_j22': s.wrist_measure, 'position_error': s.position_error,
            'orientation_error': s.orientation_error}


def cmd_ik(args) -> int:
    model = load_model(args.config)
    x, y, z, phi, theta, psi = args.pose
    if args.degrees:
        phi, theta, psi = np.radians([phi, theta, psi])
    solutions = inverse_kinematics(model, pose_from_xyz_euler(x, y, z, phi, theta, psi))
    if args.json:
        print(json.dumps({'pose': dict(x=x, y=y, z=z, phi=phi, theta=theta, psi=psi),
                          'solutions': [_solution_dict(model, s) for s in solutions]}))
    else:
        print(f'{len(solutions)} solution(s), inside the limits first (rad):')
        for k, s in enumerate(solutions, 1):
            flags = 'inside ' if s.within_limits else 'OUTSIDE'
            notes = []
            if s.violated_joints:
                notes.append('limits: ' + ', '.join(s.violated_joints))
            if s.wrist_singular:
                notes.append('wrist singular')
            if s.arm_singular:
                notes.append('arm singular')
            print(f'  {k}. [{", ".join(f"{v:8.4f}" for v in s.q)}]  {flags}  '
                  + '; '.join(notes))
    if not any(s.within_limits for s in solutions):      # listed all the same, for the record
        print(f'umis ik: no solution: none of the {len(solutions)} solution(s) is inside the '
              'joint limits', file=sys.stderr)
        return EXIT_NO_SOLUTION
    return 0


def cmd_urdf(args) -> int:
    model = load_model(args.config)
    if args.output == '-':
        if args.json:
            raise CliError("--json and -o -: the URDF itself goes to stdout; give one of them")
        sys.stdout.write(urdf_string(model.description, args.payload))
        return 0
    if os.path.exists(args.output) and not args.force:
        raise CliError(f'{args.output} exists already, not overwriting (--force to replace it)')
    path = write_urdf(model.description, args.output, args.payload)
    if args.json:
        print(json.dumps({'urdf': str(path)}))
    else:
        print(f'wrote {path}')
    return 0


def reference_report(model) -> dict:
    """The model's answers for the seed's reference pose (section 3.4, tables 8.1, 10.1; the
    figures from config/umis_seed_results.yaml)."""
    from umis_control.analysis import load_seed_results
    seed = load_seed_results()
    pose_3_90, joints_3_91 = seed['section_3_4']['pose_3_90'], np.array(seed['section_3_4']['joints_3_91'])
    fk = pose_to_xyz_euler(tool_pose(model, joints_3_91))
    fk_end = pose_to_xyz_euler(tool_pose(model, np.array(seed['table_10_1']['final'])))
    solutions = inverse_kinematics(model, pose_from_xyz_euler(*pose_3_90))
    best = min(solutions, key=lambda s: float(np.max(np.abs(s.q - joints_3_91))))
    return {
        'fk_of_3_91': {'ours': _pose_dict(fk), 'seed_3_90': dict(zip(fk._fields, pose_3_90))},
        'fk_of_table_10_1': {'ours': _pose_dict(fk_end),
                             'seed_table_8_1': dict(zip(fk._fields, seed['table_8_1']['end_pose']))},
        'ik_of_3_90': {'solutions': [_solution_dict(model, s) for s in solutions],
                       'seed_3_91': joints_3_91.tolist(),
                       'closest_to_seed': best.q.tolist(),
                       'max_difference_to_seed': float(np.max(np.abs(best.q - joints_3_91)))},
    }


def cmd_demo(args) -> int:
    model = load_model(args.config)
    report = reference_report(model)
    if args.json:
        print(json.dumps(report))
        return 0
    names = ('x', 'y', 'z', 'phi', 'theta', 'psi')
    print(f'UMIS model ({model.description.source}): the seed\'s reference pose, section 3.4')
    for title, key, seed_key in (('FK of joints (3.91)', 'fk_of_3_91', 'seed_3_90'),
                                 ('FK of end joints (table 10.1)', 'fk_of_table_10_1',
                                  'seed_table_8_1')):
        print(f'\n{title}          ours       seed')
        for n in names:
            print(f'  {n:>5} {report[key]["ours"][n]:+10.4f} {report[key][seed_key][n]:+10.4f}')
    ik = report['ik_of_3_90']
    print(f'\nIK of pose (3.90): {len(ik["solutions"])} solutions (inside limits first)')
    for s in ik['solutions']:
        mark = 'inside ' if s['within_limits'] else 'outside'
        print('  [' + ', '.join(f'{v:+.4f}' for v in s['joints']) + f']  {mark}')
    print('  seed (3.91): [' + ', '.join(f'{v:+.4f}' for v in ik['seed_3_91']) + ']'
          f'  max difference {ik["max_difference_to_seed"]:.1e} rad')
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='umis', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')

    p = sub.add_parser('fk', help='tool pose (XYZ and the seed\'s Euler X-Y-Z) of joint values')
    p.add_argument('q', nargs='+', type=_finite_float, metavar='Q', help='joint values (rad)')
    p.add_argument('--degrees', action='store_true', help='joint values in degrees')
    _add_common(p)
    p.set_defaults(func=cmd_fk)

    p = sub.add_parser('ik', help='every inverse-kinematics solution of a tool pose')
    p.add_argument('pose', nargs=6, type=_finite_float,
                   help='position (m) and Euler X-Y-Z angles (rad); exit 3 if no solution is '
                        'inside the joint limits (they are listed all the same)'
                   ).usage_metavar = ('X', 'Y', 'Z', 'PHI', 'THETA', 'PSI')
    p.add_argument('--degrees', action='store_true', help='angles in degrees')
    _add_common(p)
    p.set_defaults(func=cmd_ik)

    p = sub.add_parser('urdf', help='write the URDF generated from the description')
    p.add_argument('-o', '--output', default='umis.urdf', help="output file, '-' for stdout")
    p.add_argument('--payload', type=_finite_float, default=0.0, help='payload at the tool (kg)')
    p.add_argument('--force', action='store_true', help='replace an existing output file')
    _add_common(p)
    p.set_defaults(func=cmd_urdf)

    p = sub.add_parser('pose-report', help="the model's answers for the seed's reference pose")
    _add_common(p)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser('up', help='start the whole graph, run a named move, shut down')
    p.add_argument('--move', default='reference', metavar='NAME',
                   help='a named move of the config (the shipped one has: {moves}; default: reference)')
    p.add_argument('--law', default='computed_torque', choices=LAWS,
                   help='the control law: computed torque (7.2), with an integral term (7.4), '
                        'or the independent per-axis PID baseline (10.4.3)')
    p.add_argument('--gains', default='hand_tuned', choices=GAINS,
                   help='the gain set: hand-tuned (9.6)-(9.7), by natural frequency (7.3.1.1), '
                        'by response time Tr (9.4)-(9.5)')
    p.add_argument('--friction-compensation', default='coulomb', choices=FRICTION_COMPENSATIONS,
                   help='friction the computed-torque law compensates')
    p.add_argument('--realtime', action='store_true', help='wall-clock paced instead of lockstep')
    p.add_argument('--no-friction', action='store_true', help='plant without joint friction')
    p.add_argument('--ideal-sensing', action='store_true', help='boards pass the true state')
    p.add_argument('--perturbation', type=_finite_float, default=0.0, help='+-%% on link masses/inertias')
    p.add_argument('--perturbation-seed', type=int, default=0, help='seed of the perturbation draw')
    p.add_argument('--payload', type=_finite_float, default=0.0,
                   help='kg at the tool: the plant carries it, the controller and the planner know it')
    p.add_argument('--unknown-payload', type=_finite_float, default=0.0, metavar='KG',
                   help='kg more at the tool that only the plant knows of (robustness studies)')
    boards = p.add_mutually_exclusive_group()
    boards.add_argument('--separate-boards', action='store_true', help='one process per board')
    boards.add_argument('--boards-with-plant', action='store_true',
                        help='the joint boards in the plant\'s process, wired to it (the frame and '
                             'drives are calls, still published); the same data, faster')
    p.add_argument('--log-dir', default='', metavar='DIR',
                   help='where the nodes\' logs go, one file per node (default: '
                        'umis_up_<date>_<time>_<pid>/ in $ROS_LOG_DIR, else $ROS_HOME/log, else '
                        '~/.ros/log; printed at start)')
    p.add_argument('--record', default='', metavar='FILE',
                   help='MCAP file of the run (default: recordings/up_<date>_<time>.mcap)')
    p.add_argument('--no-record', action='store_true', help='run without the recorder')
    p.add_argument('--serve', action='store_true',
                   help='start the graph with the arm at --move\'s start pose and hold it until '
                        'Ctrl-C, for umis move/stop/pose/status (no recorder unless --record)')
    p.add_argument('--console', nargs='?', type=int, const=8080, default=None, metavar='PORT',
                   help='with --serve (implied): also the live console on http://127.0.0.1:PORT/ '
                        '(default: none; PORT defaults to 8080)')
    _add_isolation(p)
    _add_common(p)
    p.set_defaults(func=cmd_up)

    p = sub.add_parser('demo', help='the main job: the reference move, computed torque vs '
                                    'PID, the seed\'s tables 10.1, 10.3, 10.4 and 9.1')
    p.add_argument('--robot', default=None, metavar='NAME',
                   help='a shipped description, config/NAME.yaml (umis, enp); one without the '
                        'seed-001 reference move (enp) gets the tracking demo of its named moves '
                        '(default: none, the --config file or the shipped UMIS one)')
    p.add_argument('--fidelity', default=None, metavar='PROFILE',
                   help='tables 10.x: the emulated robot\'s imperfections, a profile of the '
                        'config\'s fidelity: section (default: as_the_robot if it has one)')
    p.add_argument('--ideal', action='store_true',
                   help='tables 10.x on the ideal emulator (no profile; as --fidelity \'\')')
    p.add_argument('--perturbation', type=_finite_float, default=10.0,
                   help='table 9.1: +-%% on link masses and inertias (default 10)')
    p.add_argument('--perturbation-seed', type=int, default=1, help='seed of the perturbation draw')
    p.add_argument('--record-dir', default='',
                   help='where the four runs\' MCAP files go (default: recordings/demo_<date>_<time>)')
    p.add_argument('--no-record', action='store_true',
                   help='no recorder: the launcher computes the tables from what it received')
    p.add_argument('--log-dir', default='', metavar='DIR',
                   help='where the nodes\' logs go, a folder per run (default: '
                        'umis_demo_<date>_<time>_<pid>/ in $ROS_LOG_DIR, else $ROS_HOME/log, else '
                        '~/.ros/log; printed at start)')
    _add_isolation(p)
    _add_common(p)
    p.set_defaults(func=cmd_demo_graph)

    p = sub.add_parser('faults', help='the fault catalogue: each fault on a fresh graph, its '
                                      'detection time, arm motion, final state and message')
    p.add_argument('names', nargs='*', metavar='FAULT', help='faults to run (default: all)')
    p.add_argument('--list', action='store_true', help='list the catalogue and exit')
    p.add_argument('--work-dir', default='', metavar='DIR',
                   help="where the runs' logs and recordings go (default: umis_faults_<date>_<time>_<pid>/ "
                        "in $ROS_LOG_DIR, else $ROS_HOME/log, else ~/.ros/log; printed at start)")
    _add_common(p)
    p.set_defaults(func=cmd_faults)

    from .cli_recording import add_parsers
    add_parsers(sub, _finite_float)
    from .cli_operator import add_parsers as add_operator_parsers
    add_operator_parsers(sub, _finite_float)
    from .cli_sweep import add_parser as add_sweep_parser
    add_sweep_parser(sub)
    from .cli_bridge import add_parser as add_bridge_parser
    add_bridge_parser(sub)
    from .cli_console import add_parser as add_console_parser
    add_console_parser(sub, _finite_float)
    for p in [parser, *sub.choices.values()]:     # every subcommand states its defaults
        p.formatter_class = DefaultsHelpFormatter
    return parser


def _check_config(args):
    from .model import load_description
    load_description(args.config)          # bad config: fails here, before any process starts


def _log_dir(args, command: str, option: str = 'log_dir') -> str:
    """The run's log folder (--log-dir, else one of its own under the ROS log folder), made
    and announced on stderr before anything starts."""
    from .run import default_log_dir
    path = os.path.abspath(getattr(args, option) or default_log_dir(command))
    os.makedirs(path, exist_ok=True)
    print(f'[umis] logs: {path}', file=sys.stderr, flush=True)
    return path


def _check_domain(args):
    from umis_msgs_py.isolation import MAX_DOMAIN
    if args.domain is not None and not 0 <= args.domain <= MAX_DOMAIN:     # before any log folder
        raise CliError(f'--domain {args.domain}: must be in 0..{MAX_DOMAIN}')


def _check_seed(args):
    if not 0 <= args.perturbation_seed < 2**63:       # a ROS integer parameter of the plant
        raise CliError(f'--perturbation-seed {args.perturbation_seed}: must be in 0..2^63-1')


def cmd_up(args) -> int:
    from .launcher import GraphOptions
    from .run import print_up, run_move, to_json
    from .model import load_description
    description = load_description(args.config)    # bad config: fails here, before any process starts
    _check_domain(args)
    _check_seed(args)
    try:
        description.move(args.move)
    except KeyError as exc:
        raise CliError(str(exc).strip('"')) from None
    from .model.payload import with_payload
    try:                                   # a bad payload fails here, before any process starts
        with_payload(description, args.payload + args.unknown_payload)
        if args.payload < 0 or args.unknown_payload < 0:
            raise ValueError('payload_mass: must be >= 0 kg')
    except ValueError as exc:
        raise CliError(f'--payload/--unknown-payload: {exc}') from None
    from .model.perturbation import perturb_description
    try:                                   # the plant's own check, before any process starts
        perturb_description(description, args.perturbation, args.perturbation_seed)
    except ValueError as exc:
        raise CliError(f'--perturbation: {exc}') from None
    options = GraphOptions(config=args.config or '', law=args.law, gains=args.gains,
                           friction_compensation=args.friction_compensation,
                           mode='realtime' if args.realtime else 'lockstep',
                           friction=not args.no_friction, ideal_sensing=args.ideal_sensing,
                           perturbation_percent=args.perturbation,
                           perturbation_seed=args.perturbation_seed, payload_mass=args.payload,
                           unmodelled_payload_mass=args.unknown_payload,
                           separate_boards=args.separate_boards,
                           boards_with_plant=args.boards_with_plant,
                           domain=args.domain, network=args.network)
    if args.console is not None and not 0 < args.console < 65536:
        raise CliError(f'--console: a port 1..65535, got {args.console}')
    if args.serve or args.console is not None:
        from .run import serve
        if args.record:
            import os
            if os.path.exists(args.record):
                raise CliError(f'--record {args.record}: exists already (nothing was overwritten)')
            options.record = args.record
        options.log_dir = _log_dir(args, 'up')      # stated, as a run's (not a temporary folder)
        return serve(options, args.move, console_port=args.console)
    if not args.no_record:
        import os
        from .run import default_record_dir
        path = args.record or default_record_dir('up') + '.mcap'
        if os.path.exists(path):
            raise CliError(f'--record {path}: exists already (nothing was overwritten)')
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        options.record = path
    options.log_dir = _log_dir(args, 'up')
    result = run_move(options, args.move)
    result.pop('record', None)
    if args.json:
        print(to_json(result))
    else:
        print_up(result)
    return 0 if result['state'] == 'succeeded' else 1


def cmd_faults(args) -> int:
    from .faults import CATALOGUE, print_catalogue, run_catalogue
    from .run import to_json
    _check_config(args)
    if args.list:
        if args.json:
            print(json.dumps([{'name': c.name, 'what': c.what, 'promised': c.expected} for c in CATALOGUE]))
            return 0
        for c in CATALOGUE:
            print(f'{c.name:22s} {c.what}\n{"":22s}   promised: {c.expected}')
        return 0
    unknown = sorted(set(args.names) - {c.name for c in CATALOGUE})
    if unknown:                            # before anything is made
        raise CliError(f'unknown fault {unknown[0]!r}; the catalogue: '
                       f'{", ".join(c.name for c in CATALOGUE)}')
    try:
        results = run_catalogue(args.names, _log_dir(args, 'faults', 'work_dir'),
                                progress=lambda m: print(m, file=sys.stderr, flush=True))
    except KeyError as exc:
        raise CliError(str(exc).strip('"')) from None
    if args.json:
        print(to_json(results))
    else:
        print_catalogue(results)
    return 0 if all(r['ok'] for r in results) else 1


def _robot_config(args):
    """--robot NAME: the shipped config/NAME.yaml, instead of --config."""
    if args.robot is None:
        return
    from .model.description import shipped_description_path
    if args.config:
        raise CliError('--robot and --config: give one of them')
    path = shipped_description_path(args.robot)
    if not path.is_file():
        shipped = sorted(p.stem for p in path.parent.glob('*.yaml')
                         if not p.stem.endswith('_seed_results'))
        raise CliError(f'--robot {args.robot}: no shipped description {path.name} '
                       f'(shipped: {", ".join(shipped)})')
    args.config = str(path)


def cmd_demo_graph(args) -> int:
    from .run import demo, demo_moves, print_demo, print_demo_moves, to_json
    _robot_config(args)
    _check_config(args)
    _check_domain(args)
    _check_seed(args)
    from .model import load_description
    description = load_description(args.config)
    if not any(m.name == 'reference' for m in description.moves):     # no seed-001 tables
        progress = (lambda m: print(m, file=sys.stderr)) if args.json else print
        record_dir = ''
        if not args.no_record:
            import os
            from .run import default_record_dir
            record_dir = args.record_dir or default_record_dir(f'demo_{description.name}')
            if os.path.exists(record_dir) and not os.path.isdir(record_dir):
                raise CliError(f'--record-dir {record_dir}: not a folder (nothing was written)')
            if os.path.isdir(record_dir) and any(n.endswith('.mcap') for n in os.listdir(record_dir)):
                raise CliError(f'--record-dir {record_dir}: holds recordings already (nothing was overwritten)')
        result = demo_moves(args.config, progress=progress, record_dir=record_dir,
                            domain=args.domain, network=args.network)
        if args.json:
            print(to_json(result))
        else:
            print_demo_moves(result)
        return 0 if all(r['state'] == 'succeeded' for r in result['runs']) else 1
    if not 0 <= args.perturbation < 100:
        raise CliError(f'--perturbation: must be in [0, 100) %, got {args.perturbation}')
    if args.ideal and args.fidelity:
        raise CliError('--ideal and --fidelity: choose one (--ideal: no profile)')
    fidelity = '' if args.ideal else args.fidelity
    if fidelity:
        from umis_sim.fidelity import profile
        try:
            profile(description, fidelity)
        except ValueError as exc:
            raise CliError(f'--fidelity {fidelity}: {exc}') from None
    progress = (lambda m: print(m, file=sys.stderr)) if args.json else print
    record_dir = ''
    if not args.no_record:
        import os
        from .run import default_record_dir
        record_dir = args.record_dir or default_record_dir('demo')
        if os.path.exists(record_dir) and not os.path.isdir(record_dir):
            raise CliError(f'--record-dir {record_dir}: not a folder (nothing was written)')
        taken = [n for n in ('computed_torque', 'independent_pid', 'table_9_1_response_time',
                             'table_9_1_hand_tuned') if os.path.exists(os.path.join(record_dir, n + '.mcap'))]
        if taken:
            raise CliError(f'--record-dir {record_dir}: holds {taken[0]}.mcap already (nothing was overwritten)')
    result = demo(args.config or '', args.perturbation, args.perturbation_seed, progress=progress,
                  record_dir=record_dir, domain=args.domain, network=args.network,
                  log_dir=_log_dir(args, 'demo'), fidelity=fidelity)
    if args.json:
        print(to_json(result))
    else:
        print_demo(result)
    return 0


class _ResultsOnStdout:
    """Stdout carries the command's result only (``--json``: one JSON document a script parses).
    Native libraries print on file descriptor 1 behind Python's back: Fast DDS's log (under
    load: "RTPS_TRANSPORT_SHM Error ... Failed init_port", CI once saw it ahead of the JSON),
    pybullet's banner. While the command runs, descriptor 1 is the terminal's stderr and
    ``sys.stdout`` writes to a private copy of the real stdout; both are put back after.
    In-process callers whose ``sys.stdout`` is not descriptor 1 (pytest's capsys) are left alone."""

    def __enter__(self):
        self.saved = None
        try:
            if sys.stdout is not sys.__stdout__ or sys.stdout.fileno() != 1:
                return self
        except (AttributeError, ValueError, OSError):      # no real descriptor behind it
            return self
        sys.stdout.flush()
        self.saved = (sys.stdout, os.dup(1))
        results = os.fdopen(os.dup(1), 'w', encoding=sys.stdout.encoding, errors=sys.stdout.errors,
                            buffering=1 if sys.stdout.line_buffering else -1)
        os.dup2(2, 1)
        sys.stdout = results
        return self

    def __exit__(self, *exc):
        if self.saved is not None:
            stdout, fd = self.saved
            sys.stdout.flush()
            sys.stdout.close()
            os.dup2(fd, 1)
            os.close(fd)
            sys.stdout = stdout
        return False


# the commands that start nodes of their own (the others only join a running graph)
GRAPH_STARTING_COMMANDS = ('up', 'demo', 'faults', 'sweep', 'replay', 'record', 'console', 'bridge')


def main(argv=None) -> int:
    with _ResultsOnStdout():
        return _main(argv)


def _main(argv=None) -> int:
    from umis_msgs_py.bag import RecordingError
    from umis_msgs_py.isolation import IsolationError
    from .launcher import GraphError
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:          # named by the subcommand, quoted when blank or unprintable ('', ' 2')
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        sub.choices[args.command].error('unrecognized arguments: ' + ' '.join(
            a if a.isprintable() and a.strip() == a and a else repr(a) for a in extra))
    try:
        return args.func(args)
    except CliError as exc:
        print(f'umis {args.command}: error: {exc}', file=sys.stderr)
        return exc.code
    except KinematicsError as exc:
        print(f'umis {args.command}: no solution: {exc}', file=sys.stderr)
        return EXIT_NO_SOLUTION
    except (GraphError, IsolationError) as exc:
        print(f'umis {args.command}: graph error: {exc}', file=sys.stderr)
        return EXIT_GRAPH
    except RecordingError as exc:
        print(f'umis {args.command}: error: {exc}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except (DescriptionError, ValueError, OSError) as exc:
        print(f'umis {args.command}: error: {exc}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        started = args.command in GRAPH_STARTING_COMMANDS
        print(f'umis {args.command}: interrupted' + ('; every node started was stopped' if started
                                                    else ''), file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
