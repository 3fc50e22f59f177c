"""`umis move`, `stop`, `pose`, `status`, `reset`, `fault`: the operator's console against a
running graph (hand-started, `umis up --serve`, a launch file).

They join the graph on ``ROS_DOMAIN_ID`` (``--domain N`` overrides; unset: 0) with the discovery
range of ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (unset: LOCALHOST, as ``umis up`` starts its graphs;
``--network``: SUBNET). Goals go by the goal-request protocol (``/umis/trajectory/goal``,
umis_control.trajectory.goal_request) with a fresh goal id each.

Exit codes: 0 success, 1 the goal was rejected, aborted or stopped (a failed service call),
2 bad input, 4 no graph (the message names the missing node), 130 interrupted.
"""
from __future__ import annotations

import json
import math
import sys
import time

__all__ = ['add_parsers']

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_GRAPH = 4
DEFAULT_WAIT = 10.0                  # s of wall time to find the graph's node
DEFAULT_TIMEOUT = 60.0               # s of wall time for an answer (planning takes seconds)
STATUS_BURST_QUIET = 0.5             # s without a new status: a latched burst has ended
STATUS_DISCOVERY = 8.0               # s more for `umis status` to see every node and its latched status


def _error(message: str, code: int):
    from .cli import CliError
    return CliError(message, code)


def _positive(text: str) -> float:
    import argparse
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f'must be a finite number > 0, got {text!r}')
    return value


def _add_graph(p, wait=True):
    p.add_argument('--domain', type=int, default=None, metavar='N',
                   help='ROS domain of the graph (default: ROS_DOMAIN_ID, else 0)')
    p.add_argument('--network', action='store_true', default=None,
                   help='discovery on the subnet (default: ROS_AUTOMATIC_DISCOVERY_RANGE, else '
                        'LOCALHOST, as umis up starts its graphs)')
    if wait:
        p.add_argument('--wait', type=_positive, default=DEFAULT_WAIT, metavar='S',
                       help=f'wall s to wait for the graph\'s node (default {DEFAULT_WAIT:g})')
    p.add_argument('--config', default=None,
                   help='robot description YAML (default: the shipped config/umis.yaml)')
    p.add_argument('--json', action='store_true', help='print JSON for scripting')


def add_parsers(sub, finite_float):
    p = sub.add_parser('move', help='send a goal to the running graph, wait for its end')
    p.add_argument('name', nargs='?', default=None, metavar='NAME', help='a named move of the config (default: none; give NAME or --joints, --pose, --via)')
    p.add_argument('--joints', nargs='+', type=finite_float, metavar='Q',
                   help='joint goal, DH angles (rad), one per joint')
    p.add_argument('--pose', nargs=6, type=finite_float, metavar=('X', 'Y', 'Z', 'PHI', 'THETA', 'PSI'),
                   help="tool pose goal: m and the seed's Euler X-Y-Z angles (rad), as umis fk prints")
    p.add_argument('--via', metavar='FILE.yaml', help='via points (a YAML list; README: the protocol)')
    p.add_argument('--duration', type=_positive, default=None, metavar='S',
                   help="joint or pose goal: its duration (default: the trajectory node's "
                        "pose_duration, 4 s)")
    p.add_argument('--goal-id', default=None, help='the goal id (default: a fresh one)')
    p.add_argument('--no-wait', action='store_true', help='return once the goal is accepted')
    p.add_argument('--timeout', type=_positive, default=DEFAULT_TIMEOUT, metavar='S',
                   help=f'wall s to wait for the acceptance (default {DEFAULT_TIMEOUT:g})')
    _add_graph(p)
    p.set_defaults(func=cmd_move)

    p = sub.add_parser('stop', help='stop the active move: the arm holds where measured')
    p.add_argument('--timeout', type=_positive, default=DEFAULT_TIMEOUT, metavar='S',
                   help=f'wall s to wait for the move to end (default {DEFAULT_TIMEOUT:g})')
    _add_graph(p)
    p.set_defaults(func=cmd_stop)

    p = sub.add_parser('pose', help='measured and desired tool pose and joints of the running arm')
    p.add_argument('--watch', action='store_true', help='refresh until Ctrl-C')
    p.add_argument('--period', type=_positive, default=0.5, metavar='S',
                   help='--watch: wall s between refreshes (default 0.5)')
    _add_graph(p)
    p.set_defaults(func=cmd_pose)

    p = sub.add_parser('status', help="every node present or missing, the boards' states, the "
                                      'controller, the last goal, sim time, real-time factor')
    p.add_argument('--listen', type=_positive, default=1.5, metavar='S',
                   help='wall s to listen to the graph (default 1.5: the boards report every second)')
    _add_graph(p, wait=False)
    p.set_defaults(func=cmd_status)

    p = sub.add_parser('reset', help="clear a board's fault (std_srvs/Trigger reset), or every board's")
    p.add_argument('axis', nargs='?', type=int, default=None, metavar='AXIS',
                   help='1..dof (default: every board)')
    _add_graph(p)
    p.set_defaults(func=cmd_reset)

    p = sub.add_parser('fault', help="put a board in fault (inject_fault: the drive-fault drill)")
    p.add_argument('axis', type=int, metavar='AXIS', help='1..dof')
    _add_graph(p)
    p.set_defaults(func=cmd_fault)


# --- helpers ---------------------------------------------------------------------------------
def _client(args, follow_signals=False):
    from .operator_client import OperatorClient
    if args.domain is not None and not 0 <= args.domain <= 232:
        raise _error(f'--domain {args.domain}: must be in 0..232', EXIT_BAD_INPUT)
    boards = [int(n.rsplit('_', 1)[1]) for n in _expected_nodes(getattr(args, 'config', None))
              if n.startswith('joint_board_')]
    return OperatorClient(args.domain, args.network, follow_signals=follow_signals, board_axes=boards)


def _expected_nodes(config) -> list:
    from .graph_spec import GraphOptions, expected_node_names
    return expected_node_names(GraphOptions(config=config or ''))


def _missing(client, config) -> list:
    present = client.node_names()
    return [n for n in _expected_nodes(config) if n not in present]


def _no_trajectory(client, args) -> Exception:
    from umis_msgs_py.names import GOAL_REQUEST
    missing = _missing(client, args.config)
    more = f'; missing: {", ".join("/umis/" + n for n in missing)}' if missing else ''
    return _error(f'no trajectory node (/umis/trajectory) subscribes to {GOAL_REQUEST} on '
                  f'{client.describe()} within {args.wait:g} s{more} (set ROS_DOMAIN_ID to the '
                  'graph\'s domain: umis up --serve prints it)', EXIT_GRAPH)


def _print(args, result: dict, text: str):
    if args.json:
        print(json.dumps(result))
    else:
        print(text)
    sys.stdout.flush()


def _floats(text):
    try:
        return json.loads(text) if text else None
    except ValueError:
        return None


def build_request(args) -> dict:
    """The request of `umis move`'s arguments (checked here first: bad input exits 2)."""
    from .model.yaml_file import YamlFileError, load_yaml_file
    from .trajectory.goal_request import GOAL_ID_PATTERN, parse_via
    goal_id = args.goal_id
    if goal_id is None:
        from .operator_client import fresh_goal_id
        goal_id = fresh_goal_id()
    elif not GOAL_ID_PATTERN.fullmatch(goal_id):
        raise _error(f'--goal-id {goal_id!r}: expected 1-64 characters of [A-Za-z0-9_.:-]', EXIT_BAD_INPUT)
    given = [k for k, v in (('NAME', args.name), ('--joints', args.joints), ('--pose', args.pose),
                            ('--via', args.via)) if v is not None]
    if len(given) != 1:
        raise _error(f'give exactly one of NAME, --joints, --pose, --via (got '
                     f'{", ".join(given) or "none"})', EXIT_BAD_INPUT)
    if args.duration is not None and given[0] not in ('--joints', '--pose'):
        raise _error('--duration: only with --joints or --pose', EXIT_BAD_INPUT)
    request = {'goal_id': goal_id}
    if args.name is not None:
        request['move'] = args.name
    elif args.joints is not None:
        from .model import load_description
        dof = load_description(args.config).dof
        if len(args.joints) != dof:          # the trajectory node would refuse it: before joining
            raise _error(f'--joints: expected {dof} values (one per joint), got {len(args.joints)}',
                         EXIT_BAD_INPUT)
        request['joints'] = list(args.joints)
    elif args.pose is not None:
        request['pose'] = list(args.pose)
    else:
        try:
            points = load_yaml_file(args.via, 'via-points file')
        except YamlFileError as exc:
            raise _error(str(exc), EXIT_BAD_INPUT) from None
        from .model import load_description
        try:
            parse_via(points, load_description(args.config).dof, where=f'{args.via}: via')
        except ValueError as exc:
            raise _error(str(exc), EXIT_BAD_INPUT) from None
        request['via'] = points
    if args.duration is not None:
        request['duration'] = args.duration
    return request


def _describe(request: dict) -> str:
    for key in ('move', 'joints', 'pose'):
        if key in request:
            return f'{key} {request[key]}'
    return f'via, {len(request["via"])} points' if 'via' in request else 'stop'


def _result_text(r: dict) -> str:
    line = f"goal {r['goal_id']} ({r['what']}): {r['state']}"
    if r.get('reason'):
        line += f": {r['reason']}"
    if r.get('duration') is not None:
        line += f"; a {r['duration']:g} s move from t = {r['start_time']:.4f} s of sim time"
    lines = [line]
    if r.get('max_joint_error'):
        lines.append('  max joint error (rad): ' + ' '.join(f'{v:.3e}' for v in r['max_joint_error']))
    if r.get('max_tool_deviation') is not None:
        lines.append(f"  max tool deviation (m): {r['max_tool_deviation']:.3e}")
    return '\n'.join(lines)


def _goal_result(client, goal_id: str, request: dict) -> dict:
    statuses = client.goal_statuses(goal_id)
    out = {'goal_id': goal_id, 'what': _describe(request), 'request': request, 'state': 'sent',
           'reason': '', 'start_time': None, 'duration': None, 'max_joint_error': None,
           'max_tool_deviation': None, 'statuses': [v.get('state') for v in statuses],
           'ros_domain': client.domain}
    for v in statuses:
        state = v.get('state')
        if state == 'accepted':
            out['start_time'] = float(v.get('start_time', 'nan'))
            out['duration'] = float(v.get('duration', 'nan'))
        if state in ('accepted', 'executing', 'succeeded', 'aborted', 'stopped', 'rejected'):
            out['state'], out['reason'] = state, v.get('reason', '')
        if v.get('max_joint_error'):
            out['max_joint_error'] = _floats(v['max_joint_error'])
        if v.get('max_tool_deviation'):
            out['max_tool_deviation'] = float(v['max_tool_deviation'])
    return out


# --- move ------------------------------------------------------------------------------------
def send_and_follow(client, request: dict, timeout: float, no_wait: bool) -> dict:
    """Send ``request``, wait for its acceptance (at most ``timeout`` s) then, unless
    ``no_wait``, for its end. The result dict; ``state`` 'lost' if the trajectory node left."""
    goal_id = request['goal_id']
    sent = time.monotonic()
    client.send(request)
    gone = []

    def answered():
        if client.goal_state(goal_id, ('accepted', 'rejected')) is not None:
            return True
        if not client.trajectory_listens():
            gone.append(True)
            return True
        return False
    client.spin_until(answered, timeout)
    first = client.goal_state(goal_id, ('accepted', 'rejected'))
    if first is not None:
        client.release(goal_id)          # answered: a trajectory node started later must not get it
    result = None
    if first is None:
        result = _goal_result(client, goal_id, request)
        result['state'] = 'lost' if gone else 'timeout'
        result['reason'] = ('the trajectory node left the graph' if gone else
                            f'no answer within {timeout:g} s')
    elif first.get('state') == 'accepted' and not no_wait:
        ends = ('succeeded', 'aborted', 'stopped')
        client.spin_until(lambda: client.goal_state(goal_id, ends) is not None
                          or not client.trajectory_listens(), None)
        if client.goal_state(goal_id, ends) is None:
            result = _goal_result(client, goal_id, request)
            result['state'], result['reason'] = 'lost', 'the trajectory node left the graph mid-move'
    if result is None:
        result = _goal_result(client, goal_id, request)
    accepted = client.status_times(goal_id, 'accepted') or client.status_times(goal_id, 'rejected')
    result['answer_wall_s'] = round(accepted - sent, 4) if accepted is not None else None
    return result


def cmd_move(args) -> int:
    request = build_request(args)
    client = _client(args)
    try:
        if not client.wait_for_trajectory(args.wait):
            raise _no_trajectory(client, args)
        try:
            result = send_and_follow(client, request, args.timeout, args.no_wait)
        except KeyboardInterrupt:
            print(f"umis move: interrupted; goal {request['goal_id']} goes on if it was accepted "
                  '(umis stop stops it)', file=sys.stderr)
            return 130
        if result['state'] in ('rejected',) and 'not running yet' in result['reason']:
            missing = _missing(client, args.config)
            if missing:
                result['reason'] += f' (missing: {", ".join("/umis/" + n for n in missing)})'
    finally:
        client.close()
    _print(args, result, _result_text(result))
    if result['state'] in ('lost', 'timeout'):
        if not args.json:
            print(f"umis move: {result['reason']}", file=sys.stderr)
        return EXIT_GRAPH
    if result['state'] == 'succeeded' or (args.no_wait and result['state'] in ('accepted', 'executing')):
        return 0
    return EXIT_FAILED


# --- stop ------------------------------------------------------------------------------------
def cmd_stop(args) -> int:
    from .operator_client import fresh_goal_id
    client = _client(args)
    try:
        if not client.wait_for_trajectory(args.wait):
            raise _no_trajectory(client, args)
        stop_id = fresh_goal_id('stop')
        client.send({'goal_id': stop_id, 'stop': True})
        if not client.spin_until(lambda: client.goal_state(stop_id, ('succeeded', 'rejected'))
                                 is not None, args.timeout):
            raise _error(f'no answer to the stop request {stop_id} within {args.timeout:g} s', EXIT_GRAPH)
        answer = client.goal_state(stop_id, ('succeeded', 'rejected'))
        client.release(stop_id)
        stopped = answer.get('stopped_goal', '')
        result = {'goal_id': stop_id, 'state': answer.get('state'), 'reason': answer.get('reason', ''),
                  'stopped_goal': stopped, 'ros_domain': client.domain,
                  'stop_time': float(answer['stop_time']) if answer.get('stop_time') else None}
        if stopped:
            ends = ('succeeded', 'aborted', 'stopped')
            client.spin_until(lambda: client.goal_state(stopped, ends) is not None, args.timeout)
            end = client.goal_state(stopped, ends)
            result['stopped_goal_state'] = end.get('state') if end else 'unknown'
            result['stopped_goal_reason'] = end.get('reason', '') if end else ''

        def halted():                    # the controller's own report of the halt: where it holds
            return next((e for e in reversed(client.controller_events) if stopped
                         and e.get('goal_id') == stopped and e.get('event_kind') == 'halted'), None)
        client.spin_until(lambda: halted() is not None if stopped else bool(client.controller_status), 3.0)
        hold = halted() or client.controller_status
        result['hold_position'] = _floats(hold.get('hold_position', ''))
    finally:
        client.close()
    text = f"stop {stop_id}: {result['reason']}"
    if result.get('stopped_goal'):
        text += f"\n  goal {stopped}: {result['stopped_goal_state']}: {result['stopped_goal_reason']}"
    if result.get('hold_position'):
        text += '\n  holding at (rad): ' + ' '.join(f'{v:.5f}' for v in result['hold_position'])
    _print(args, result, text)
    return 0 if result['state'] == 'succeeded' else EXIT_FAILED


# --- pose ------------------------------------------------------------------------------------
def read_pose(client, model) -> dict:
    """Measured and desired joints and tool pose, from the newest instant the controller's
    joint states, tracking error and tool pose all have."""
    import numpy as np
    from .model import pose_to_xyz_euler, tool_pose
    t = client.topics

    def by_stamp(topic):
        return {t.stamp_to_ns(m.header.stamp): m for m in client.signals.get(topic, ())}
    measured, error, tool = (by_stamp(x) for x in (t.CONTROLLER_JOINT_STATES, t.CONTROLLER_TRACKING_ERROR,
                                                   t.CONTROLLER_TOOL_POSE))
    reference = by_stamp(t.REFERENCE_TOOL_POSE)
    common = set(measured) & set(error) & set(tool)
    out = {'mode': client.controller_status.get('mode', '')}
    if not common:
        return out
    k = max(common)
    m = measured[k]
    out['time'] = k * 1e-9
    out['joints_measured'] = list(m.position)
    out['effort'] = list(m.effort)
    out['joints_desired'] = [q + e for q, e in zip(m.position, error[k].position)]     # e = q_d - q
    T = t.pose_to_matrix(tool[k].pose.position, tool[k].pose.orientation)
    out['tool_measured'] = dict(pose_to_xyz_euler(T)._asdict())
    if k in reference:                    # a move is streaming: the trajectory node's desired pose
        r = reference[k].pose
        out['tool_desired'] = dict(pose_to_xyz_euler(t.pose_to_matrix(r.position, r.orientation))._asdict())
        out['tool_desired_source'] = t.REFERENCE_TOOL_POSE
    else:                                 # holding: nothing streams; the FK of the hold
        out['tool_desired'] = dict(pose_to_xyz_euler(tool_pose(model, np.array(out['joints_desired'])))._asdict())
        out['tool_desired_source'] = 'forward kinematics of the desired joints (no move streaming)'
    return out


def _pose_text(p: dict) -> str:
    def pose(d):
        return ('x {x:.5f} y {y:.5f} z {z:.5f} m   phi {phi:.5f} theta {theta:.5f} psi {psi:.5f} rad'
                .format(**d) if d else '-')

    def joints(q):
        return ' '.join(f'{v:.5f}' for v in q) if q else '-'
    return (f"t = {p.get('time', float('nan')):.4f} s (sim), controller {p.get('mode') or '?'}\n"
            f"  tool measured: {pose(p.get('tool_measured'))}\n"
            f"  tool desired:  {pose(p.get('tool_desired'))}\n"
            f"  joints measured (rad): {joints(p.get('joints_measured'))}\n"
            f"  joints desired (rad):  {joints(p.get('joints_desired'))}")


def cmd_pose(args) -> int:
    from .model import load_model
    model = load_model(args.config)
    client = _client(args, follow_signals=True)
    topic = client.topics.CONTROLLER_TOOL_POSE
    try:
        if not client.spin_until(lambda: topic in client.signals and client.controller_status, args.wait):
            missing = _missing(client, args.config)
            raise _error(f'nothing on {topic} within {args.wait:g} s on {client.describe()}'
                         + (f'; missing: {", ".join("/umis/" + n for n in missing)}' if missing
                            else ' (is sim time running?)'), EXIT_GRAPH)
        end = time.monotonic() + args.wait
        p = read_pose(client, model)
        while 'time' not in p and time.monotonic() < end:     # one instant on all three topics
            client.spin(0.2)
            p = read_pose(client, model)
        while True:
            if args.watch and not args.json and sys.stdout.isatty():
                print('\033[2J\033[H', end='')
            _print(args, p, _pose_text(p))
            if not args.watch:
                return 0
            try:
                client.spin(args.period)
            except KeyboardInterrupt:
                return 0
            p = read_pose(client, model)
    finally:
        client.close()


# --- status ----------------------------------------------------------------------------------
def read_status(client, config) -> dict:
    present = client.node_names()
    expected = _expected_nodes(config)
    missing = [n for n in expected if n not in present]
    boards = {}
    for name, (level, message, _) in sorted(client.board_status.items()):
        if name.startswith('umis/joint_board_'):
            boards[name.split('/')[1]] = {'level': ['ok', 'warn', 'error', 'stale'][min(level, 3)],
                                          'message': message}
    last_goal = None
    for _, v in reversed(client.statuses):
        if v.get('goal_id'):
            last_goal = {'goal_id': v['goal_id'], 'state': v.get('state', ''), 'reason': v.get('reason', '')}
            break
    clock = client.clock
    sim_time = clock[-1][1] if clock else None
    rtf = None
    if len(clock) >= 2 and clock[-1][0] > clock[0][0]:
        rtf = (clock[-1][1] - clock[0][1]) / (clock[-1][0] - clock[0][0])
    c = client.controller_status
    return {'ros_domain': client.domain, 'discovery': client.discovery,
            'nodes': {n: n in present for n in expected},
            'other_nodes': sorted(present - set(expected)),
            'missing': missing, 'boards': boards,
            'controller': {'mode': c.get('mode'), 'event': c.get('event'), 'goal_id': c.get('goal_id'),
                           'reason': c.get('reason')} if c else None,
            'last_goal': last_goal, 'sim_time': sim_time,
            'real_time_factor': round(rtf, 3) if rtf is not None else None}


def _status_text(s: dict) -> str:
    lines = [f"ROS domain {s['ros_domain']} (discovery {s['discovery']})"]
    lines.append('nodes: ' + '  '.join(f"{n} {'up' if up else 'MISSING'}" for n, up in s['nodes'].items()))
    if s['other_nodes']:
        lines.append('  also: ' + ', '.join(s['other_nodes']))
    for name, b in s['boards'].items():
        lines.append(f"  {name}: {b['level']}" + (f" ({b['message']})" if b['message'] else ''))
    c = s['controller']
    lines.append(f"controller: {c['mode']}" + (f", last event {c['event']}" if c.get('event') else '')
                 if c else 'controller: no status')
    g = s['last_goal']
    lines.append(f"last goal: {g['goal_id']} {g['state']}" + (f": {g['reason']}" if g['reason'] else '')
                 if g else 'last goal: none')
    lines.append(f"sim time: {s['sim_time']:.4f} s, real-time factor {s['real_time_factor']}"
                 if s['sim_time'] is not None else 'sim time: no /clock (stopped or no plant)')
    if s['missing']:
        lines.append('MISSING: ' + ', '.join('/umis/' + n for n in s['missing']))
    return '\n'.join(lines)


def _statuses_in(client) -> bool:
    """The latched statuses of the nodes on the graph have come (each comes once its
    publisher has matched this client, which on a loaded machine can follow the node's
    discovery by a few seconds): the controller's, and every present board's."""
    present = client.node_names()
    if 'controller' in present and not client.controller_status:
        return False
    return all(f'umis/{n}' in client.board_status for n in present if n.startswith('joint_board_'))


def cmd_status(args) -> int:
    client = _client(args)
    try:
        client.spin(args.listen)
        # a new participant learns of the others over a few announcements: a node not seen yet
        # gets a few more seconds before it is called missing
        client.spin_until(lambda: not _missing(client, args.config) and _statuses_in(client),
                          STATUS_DISCOVERY)
        # a latched history comes as a burst, oldest first: its end, before the state is read
        # (CI once showed every board's first status, "started", over board 5's fault)
        client.spin_until(lambda: time.monotonic() - client.status_arrival > STATUS_BURST_QUIET,
                          STATUS_DISCOVERY)
        s = read_status(client, args.config)
    finally:
        client.close()
    _print(args, s, _status_text(s))
    return EXIT_GRAPH if s['missing'] else 0


# --- reset, fault ----------------------------------------------------------------------------
def _axes(args, one: bool) -> list:
    from .model import load_description
    dof = load_description(args.config).dof
    if args.axis is None:
        return list(range(1, dof + 1))
    if not 1 <= args.axis <= dof:
        raise _error(f'AXIS {args.axis}: expected 1..{dof}', EXIT_BAD_INPUT)
    return [args.axis]


def _trigger(args, service_of, verb: str) -> int:
    axes = _axes(args, verb == 'fault')
    client = _client(args)
    results = {}
    try:
        answers = client.trigger([service_of(axis) for axis in axes], args.wait)
        for axis in axes:
            service = service_of(axis)
            answer = answers[service]
            results[axis] = ({'service': service, 'found': False} if answer is None else
                             {'service': service, 'found': True, 'answered': answer[0] is not None,
                              'success': bool(answer[0]), 'message': answer[1]})
    finally:
        client.close()
    lines = []
    for axis, r in results.items():
        lines.append(f"joint_board_{axis}: " + (
            f"no service {r['service']} within {args.wait:g} s" if not r['found'] else
            f"{r['service']}: {r['message']}" if not r['answered'] else
            f"{'ok' if r['success'] else 'refused'}: {r['message']}"))
    _print(args, {'ros_domain': client.domain, 'results': results}, '\n'.join(lines))
    if not all(r['found'] and r['answered'] for r in results.values()):
        return EXIT_GRAPH
    # a reset of a board that is not in fault changes nothing: not a failure
    done = [r['success'] or (verb == 'reset' and 'not in fault' in r['message']) for r in results.values()]
    return 0 if all(done) else EXIT_FAILED


def cmd_reset(args) -> int:
    from umis_msgs_py.names import board_reset_service
    return _trigger(args, board_reset_service, 'reset')


def cmd_fault(args) -> int:
    from umis_msgs_py.names import board_fault_service
    return _trigger(args, board_fault_service, 'fault')
