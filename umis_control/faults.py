"""The fault catalogue (`umis faults`): each fault on a fresh graph, its outcome measured.

Every case starts the whole graph (lockstep, its own ROS domain), runs the reference move,
injects its fault 1 s of sim time into the move, watches what the graph does and says, and
checks the outcome the README promises. Per fault it reports the detection time (sim ms from
the injection to the first message naming the cause), the largest joint motion after the
injection (rad, from the plant's true state), the final state (the move's, the controller's,
whether sim time went on) and what the user was told.

Processes are ended by the PID this launcher started them with (SIGKILL: a crash).
"""
from __future__ import annotations

import json
import os
import signal
import time
from dataclasses import dataclass, field, replace
from typing import Callable, Optional

import numpy as np

from umis_msgs_py.liveness import LEASE_DURATION
from umis_msgs_py.runner import spin_once_interruptible

from .launcher import GraphError, GraphOptions, started_graph

__all__ = ['FaultCase', 'CATALOGUE', 'run_fault', 'run_catalogue']

INJECT_AFTER = 1.0          # sim s after the move's start
OBSERVE = 1.5               # sim s watched after the injection (when sim time goes on)
WALL_LIMIT = 40.0           # s: liveness detection takes up to the 8 s lease, plus margin
HOLD_TOLERANCE = 5e-3       # rad: "holds"
INJECT_AT = 0.5 + 0.0025 + INJECT_AFTER   # the gated move starts at 0.5025 s (first_goal_at 0.5)
COUNTS = ('injected_drops', 'injected_duplicates', 'injected_glitches', 'ignored_repeats',
          'rejected_commands')


@dataclass
class FaultCase:
    name: str
    what: str                                   # the fault, in words
    expected: str                               # the promised outcome, in words
    inject: Callable                            # (graph, monitor, ctx) -> None
    check: Callable                             # (outcome) -> list of unmet promises
    options: dict = field(default_factory=dict)  # GraphOptions changes
    cause: str = ''                             # text the first report must contain
    # a fault a service injects: it takes effect when the board takes the request (its first
    # fault report, stamped with its cycle), some sim time after the call under load (CI:
    # more than the detection itself); detection is timed from there
    onset_board: int = 0


def _nothing(graph, monitor, ctx):
    """Faults configured at start (on the bus, from INJECT_AT): nothing to do at run time."""


def _link(**params):
    return {'extra_board_params': dict({'inject_from': INJECT_AT, 'inject_seed': 1}, **params)}


def _kill(name):
    def inject(graph, monitor, ctx):
        p = graph.procs[name]
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=10)
        ctx['dead'].add(name)
    return inject


def _inject_board_fault(axis):
    def inject(graph, monitor, ctx):
        from std_srvs.srv import Trigger
        from umis_msgs_py import topics
        client = monitor.node.create_client(Trigger, topics.board_fault_service(axis))
        if not client.wait_for_service(timeout_sec=10.0):
            raise GraphError(f'{topics.board_fault_service(axis)}: no service')
        future = client.call_async(Trigger.Request())
        end = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < end:
            spin_once_interruptible(monitor.executor, 0.02)
        ctx['service_reply'] = future.result().message if future.done() else 'no reply'
    return inject


def _max_motion(outcome, axes, key='max_motion_after_detection_rad'):
    m = outcome.get(key)
    return max(m[a - 1] for a in axes) if m else float('nan')


def _need(cond, text, problems):
    if not cond:
        problems.append(text)


def _check_board_lost(axis):
    def check(o):
        p = []
        _need(o['move_state'] == 'aborted', f"move ended {o['move_state']!r}, not aborted", p)
        _need(f'joint_board_{axis}' in o['message'] and 'lost' in o['message'],
              f'the message does not name joint_board_{axis} as lost: {o["message"]!r}', p)
        others = [f'joint_board_{a}' for a in range(1, 7) if a != axis]
        _need(not any(b in o['message'] for b in others), f'the message names other boards: {o["message"]!r}', p)
        _need(_max_motion(o, range(1, 7)) < HOLD_TOLERANCE,
              f'the arm moved {_max_motion(o, range(1, 7)):.3g} rad after the fault', p)
        _need(o['sim_time_after'] >= OBSERVE - 0.01, f"sim time crawled: {o['sim_time_after']:.3f} s after", p)
        return p
    return check


def _check_bus_lost(o):
    p = []
    _need(o['move_state'] == 'aborted', f"move ended {o['move_state']!r}, not aborted", p)
    _need('every joint board lost' in o['message'], f'message {o["message"]!r}', p)
    _need(any('every joint board' in m for m in o['plant_messages']),
          f"the plant did not say that sim time stopped: {o['plant_messages']!r}", p)
    _need(_max_motion(o, (1, 2, 3)) < HOLD_TOLERANCE, 'braked axes moved', p)
    return p


def _check_controller_lost(o):
    p = []
    _need(o['move_state'] == 'aborted' and 'controller left the graph' in o['message'],
          f"move {o['move_state']!r}: {o['message']!r}", p)
    watchdog = [d for d in o['board_faults'] if 'controller left the graph' in d[1]]
    _need(len(watchdog) == 6, f"boards whose watchdog named the controller: {len(watchdog)}", p)
    # from the controller's last cycle (its last command), not from the launcher's view of sim
    # time at the kill, which lags the plant by a few cycles on a loaded machine
    last = o['controller_last_cycle']
    _need(last is not None and all(d[0] - last <= 0.010 + 0.005 + 1e-9 for d in watchdog),
          f'a board braked later than its 10 ms watchdog (+2 cycles) after the controller\'s last '
          f'cycle at {last} s: {[round(d[0], 4) for d in watchdog]}', p)
    _need(_max_motion(o, (1, 2, 3)) < HOLD_TOLERANCE, 'braked axes moved', p)
    return p


def _check_trajectory_lost(o):
    p = []
    _need('trajectory node left the graph' in o['controller_says'],
          f"controller said {o['controller_says']!r}", p)
    _need(_max_motion(o, range(1, 7)) < HOLD_TOLERANCE,
          f'the arm moved {_max_motion(o, range(1, 7)):.3g} rad after the fault', p)
    _need(o['sim_time_after'] >= OBSERVE - 0.01, 'sim time stopped', p)
    return p


def _check_plant_lost(o):
    p = []
    _need(o['move_state'] == 'aborted' and 'plant left the graph' in o['message'],
          f"move {o['move_state']!r}: {o['message']!r}", p)
    return p


def _check_recorder_lost(o):
    p = []
    _need(o['move_state'] == 'succeeded', f"move {o['move_state']!r}: the graph must go on", p)
    _need(o['plant_says'] and 'recorder lost' in o['plant_says'], f"plant said {o['plant_says']!r}", p)
    lost = o.get('recording_lost_s')
    _need(lost is not None and lost <= 1.0, f'the recovered file ends {lost} s before the kill', p)
    return p


def _check_board_fault(axis):
    def check(o):
        p = []
        _need(o['move_state'] == 'aborted', f"move ended {o['move_state']!r}", p)
        _need(f'joint_board_{axis} in fault' in o['message'], f"message {o['message']!r}", p)
        others = [f'joint_board_{a}' for a in range(1, 7) if a != axis]
        _need(not any(b in o['message'] for b in others), f'other boards named: {o["message"]!r}', p)
        _need(_max_motion(o, range(1, 7)) < HOLD_TOLERANCE,
              f'the arm moved {_max_motion(o, range(1, 7)):.3g} rad', p)
        return p
    return check


def _total(o, key):
    return sum(c.get(key, 0) for c in o['board_counts'].values())


def _check_light_drops(o):
    p = []
    _need(o['move_state'] == 'succeeded', f"move {o['move_state']!r}: {o['message']!r}", p)
    _need(_total(o, 'injected_drops') > 0, 'no drop was counted in the boards\' diagnostics', p)
    _need(not o['board_faults'], f"a board faulted: {o['board_faults'][:1]}", p)
    return p


def _check_heavy_drops(o):
    p = []
    _need(o['move_state'] == 'aborted', f"move {o['move_state']!r}", p)
    _need('watchdog' in o['message'] and 'lost on the bus' in o['message'],
          f"the message does not say the commands were lost on the bus: {o['message']!r}", p)
    _need(_max_motion(o, (1, 2, 3)) < HOLD_TOLERANCE, 'braked axes moved', p)
    return p


def _check_delay(o):
    p = []
    _need(o['move_state'] in ('succeeded', 'aborted'), f"move {o['move_state']!r}", p)
    _need(not o['board_faults'], f"a board faulted: {o['board_faults'][:1]}", p)
    return p


def _check_duplicates(o):
    p = []
    _need(o['move_state'] == 'succeeded', f"move {o['move_state']!r}: {o['message']!r}", p)
    _need(_total(o, 'injected_duplicates') > 0, 'no duplicate was injected', p)
    # every injected duplicate is ignored (one command per instant); a retransmission (the
    # plant resending a frame on a slow cycle) can add repeats of its own
    _need(_total(o, 'ignored_repeats') >= _total(o, 'injected_duplicates'),
          'every duplicate must be ignored (one command per instant)', p)
    return p


def _check_glitch(o):
    p = []
    _need(o['move_state'] == 'succeeded', f"move {o['move_state']!r}: {o['message']!r}", p)
    counts = o['implausible_samples']
    _need(bool(counts) and sum(json.loads(counts)) >= 1, f'the controller rejected no sample ({counts!r})', p)
    err = o['max_tracking_error_rad']
    _need(err is not None and err[3] < 0.05, f'joint 4 tracking error {err and err[3]:.3g} rad after the glitch', p)
    return p


CATALOGUE = [
    FaultCase('board_killed', 'joint_board_2 process killed (SIGKILL), one process per board',
              'the move aborts naming joint_board_2 lost; its joint is braked; the others hold; '
              'sim time goes on', _kill('joint_board_2'), _check_board_lost(2),
              {'separate_boards': True}, 'joint_board_2'),
    FaultCase('bus_killed', 'joint_boards (the bus, all six boards) killed (SIGKILL)',
              'the move aborts: every joint board lost; axes 1-3 braked; the plant stops sim time '
              'and says why', _kill('joint_boards'), _check_bus_lost, {}, 'joint board'),
    FaultCase('controller_killed', 'controller killed (SIGKILL)',
              "every board's watchdog brakes within 10 ms of sim time naming the controller; the move "
              'aborts: the controller left the graph', _kill('controller'), _check_controller_lost,
              {}, 'controller'),
    FaultCase('trajectory_killed', 'trajectory node killed (SIGKILL) mid-move',
              'the controller stops the move (reference stream lost) and holds; sim time goes on',
              _kill('trajectory'), _check_trajectory_lost, {}, 'trajectory'),
    FaultCase('plant_killed', 'plant killed (SIGKILL)',
              'the move aborts: the plant left the graph, sim time stopped', _kill('plant'),
              _check_plant_lost, {}, 'plant'),
    FaultCase('recorder_killed', 'recorder killed (SIGKILL)',
              'the plant goes on without it (reported); the move succeeds; umis recover saves the '
              'file to within 1 s of the kill', _kill('recorder'), _check_recorder_lost,
              {'record': '<tmp>'}, 'recorder'),
    FaultCase('board_fault_injected', 'joint_board_3 drive fault (inject_fault service)',
              'the move aborts naming joint_board_3 in fault; the arm holds', _inject_board_fault(3),
              _check_board_fault(3), {}, 'joint_board_3', onset_board=3),
    FaultCase('bus_drops', '5% of the commands lost on the bus (seeded), from 1 s into the move',
              'the watchdog (4 cycles) rides through; the move succeeds; the drops are counted in '
              "the boards' diagnostics", _nothing, _check_light_drops, _link(inject_drop_rate=0.05), ''),
    FaultCase('bus_drops_heavy', '60% of the commands lost on the bus (seeded)',
              "a board's watchdog trips naming the lost commands; the move aborts; axes 1-3 braked",
              _nothing, _check_heavy_drops, _link(inject_drop_rate=0.6), 'watchdog'),
    FaultCase('bus_delay', 'commands reach the boards 2 cycles late (5 ms more latency)',
              'no board faults; the move ends succeeded or aborted on its tolerances (never silently)',
              _nothing, _check_delay, _link(inject_delay_cycles=2), ''),
    FaultCase('bus_duplicates', '20% of the commands delivered twice',
              'every repeat is ignored (one command per instant, counted); the move succeeds',
              _nothing, _check_duplicates, _link(inject_duplicate_rate=0.2), ''),
    FaultCase('encoder_glitch', "one sample of joint 4's encoder off by 2000 counts (0.096 rad)",
              'the controller rejects the implausible sample (counted), the move succeeds, joint 4 '
              'does not jump', _nothing, _check_glitch,
              _link(inject_glitch_time=INJECT_AT, inject_glitch_counts=2000, inject_axes=[4]), ''),
]


def _first_after(events, t0, predicate):
    for t, text in events:
        if t >= t0 - 1e-9 and predicate(text):
            return t, text
    return None


def run_fault(case: FaultCase, workdir: str, env: Optional[dict] = None, progress=None) -> dict:
    """Run one case on a fresh graph; the outcome (figures, messages, unmet promises)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from umis_msgs_py import topics
    from .model import load_description
    start = load_description().move('reference').start
    options = GraphOptions(initial_positions=tuple(start), log_dir=os.path.join(workdir, case.name))
    extra = dict(case.options)
    if extra.get('record') == '<tmp>':
        extra['record'] = os.path.join(workdir, f'{case.name}.mcap')
    options = replace(options, **extra)
    ctx = {'dead': set(), 'board_values': {}}
    diags = []            # (sim s, name, level, message)
    wall0 = time.monotonic()
    with started_graph(options, env, f'faults_{case.name}') as (graph, monitor, env):

        def on_diag(msg):
            for st in msg.status:
                diags.append((topics.stamp_to_ns(msg.header.stamp) * 1e-9, st.name,
                              topics.level_of(st), st.message))
                if st.name.startswith('umis/joint_board_'):
                    ctx['board_values'][st.name] = {kv.key: kv.value for kv in st.values}
        monitor.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag,
                                         topics.DIAGNOSTICS_QOS)
        monitor.wait_for_graph(graph, timeout=90)
        monitor.recording = True
        first_status = len(monitor.statuses)
        monitor.send_named('reference')

        def accepted():
            return [v for _, s, _, v in monitor.statuses[first_status:] if s == 'accepted']
        monitor.spin_until(lambda: bool(accepted()), 60, graph, 'the move to be accepted')
        move_start = float(accepted()[0]['start_time'])
        monitor.spin_until(lambda: monitor.last_true is not None
                           and monitor.last_true[0] >= move_start + INJECT_AFTER, 60, graph,
                           'the move to run for 1 s')
        inject_sim = monitor.last_true[0]
        inject_wall = time.monotonic()
        case.inject(graph, monitor, ctx)
        if progress:
            progress(f'[faults] {case.name}: injected at t = {inject_sim:.4f} s')
        # watch: until the move has ended and OBSERVE s of sim time passed, or the wall limit
        def alive_others():
            for name, p in graph.procs.items():
                if name not in ctx['dead'] and p.poll() is not None:
                    raise GraphError(f'{name} exited with code {p.returncode}: {graph.log_tail(name)}')
        last_sim_change = time.monotonic()
        last_sim = monitor.last_true[0]
        while time.monotonic() - inject_wall < WALL_LIMIT:
            spin_once_interruptible(monitor.executor, 0.02)
            alive_others()
            now = monitor.last_true[0]
            if now != last_sim:
                last_sim, last_sim_change = now, time.monotonic()
            ended = any(s in ('succeeded', 'aborted') for _, s, _, _ in monitor.statuses[first_status:])
            told = ended or any(e for e in monitor.controller_events if e[0] >= inject_sim - 1e-9
                                and e[1].startswith('stopped'))
            if told and now >= inject_sim + OBSERVE:
                break
            if told and time.monotonic() - last_sim_change > LEASE_DURATION + 4.0:   # sim time has stopped
                # (longer than the participants' lease: a peer's death may take that long to be seen)
                break
        monitor.spin(0.5)
        monitor.recording = False
    return _outcome(case, monitor, diags, ctx, inject_sim, first_status, options, wall0)


def _outcome(case, monitor, diags, ctx, inject_sim, first_status, options, wall0) -> dict:
    statuses = monitor.statuses[first_status:]
    final = [(t, s, r) for t, s, r, _ in statuses if s in ('succeeded', 'aborted')]
    move_state, message = (final[0][1], final[0][2]) if final else ('executing', '')
    stops = [(t, e) for t, e, _ in monitor.controller_events if e.startswith('stopped') and t >= inject_sim - 1e-9]
    controller_says = stops[0][1] if stops else ''
    if not message:
        message = controller_says
    plant = [(t, m) for t, name, lv, m in diags if name == 'umis/plant' and lv >= 2]
    plant_says = plant[0][1] if plant else ''
    board_faults = [(t, m) for t, name, lv, m in diags if name.startswith('umis/joint_board_')
                    and lv >= 2 and t >= inject_sim - 1e-9]
    reports = [(t, m) for t, _, _, m in
               sorted([(t, 'c', 0, e) for t, e in stops] +
                      [(t, 's', 0, r) for t, s, r, _ in statuses if s == 'aborted'] +
                      [(t, 'p', 0, m) for t, m in plant] + [(t, 'b', 0, m) for t, m in board_faults])]
    named = _first_after(reports, inject_sim, lambda text: case.cause in text) if case.cause else None
    onset = inject_sim
    if case.onset_board:
        own = [t for t, name, lv, _ in diags if name == f'umis/joint_board_{case.onset_board}'
               and lv >= 2 and t >= inject_sim - 1e-9]
        onset = min(own) if own else inject_sim
    true = monitor.data['true']
    times = sorted(t for t in true if t * 1e-9 >= inject_sim - 1e-9)
    motion = motion_after_detection = None
    if times:
        q = np.array([true[t][0] for t in times])
        motion = np.max(np.abs(q - q[0]), axis=0).tolist()
        if named:
            after = np.array([t * 1e-9 >= named[0] - 1e-9 for t in times])
            if after.any():
                qa = q[after]
                motion_after_detection = np.max(np.abs(qa - qa[0]), axis=0).tolist()
    out = {
        'fault': case.name, 'what': case.what, 'expected': case.expected,
        'inject_sim': round(inject_sim, 4),
        'onset_sim': round(onset, 4),                  # the fault took effect (a service: later)
        'detection_ms': round((named[0] - onset) * 1e3, 2) if named else None,
        'max_motion_rad': motion,                       # from the injection on
        'max_motion_after_detection_rad': motion_after_detection,
        'stopped_by': 'controller' if stops else '',
        'move_state': move_state, 'message': message, 'controller_says': controller_says,
        'plant_says': plant_says, 'plant_messages': sorted({m for _, m in plant}),
        'board_faults': board_faults,
        'board_counts': {name: {k: int(v[k]) for k in COUNTS if k in v}
                         for name, v in sorted(ctx['board_values'].items())},
        'implausible_samples': monitor.controller_status.get('implausible_samples', ''),
        'max_tracking_error_rad': _max_tracking_error(monitor, inject_sim),
        'sim_time_after': round((times[-1] * 1e-9 - inject_sim) if times else 0.0, 4),
        'controller_last_cycle': (round(max(monitor.data['measured']) * 1e-9, 4)
                                  if monitor.data['measured'] else None),
        'wall_s': round(time.monotonic() - wall0, 1),
    }
    if options.record:
        out['recording_lost_s'] = _recovered_gap(options.record, inject_sim)
    out['problems'] = case.check(out)
    out['ok'] = not out['problems']
    return out


def _max_tracking_error(monitor, t0):
    err = monitor.data['error']
    rows = [err[t][0] for t in err if t * 1e-9 >= t0 - 1e-9]
    return np.max(np.abs(np.array(rows)), axis=0).tolist() if rows else None


def _recovered_gap(path: str, kill_sim: float):
    """Sim seconds between the kill and the last /clock of the recovered file."""
    from umis_msgs_py.bag import RecordingError
    from umis_msgs_py.bag.recover import recover
    try:
        report = recover(path, path + '.recovered.mcap')
        return round(kill_sim - report.end_ns * 1e-9, 4)
    except (RecordingError, OSError) as exc:
        return f'unrecoverable: {exc}'


def run_catalogue(names=None, workdir: str = '', progress=None) -> list:
    import tempfile
    workdir = workdir or tempfile.mkdtemp(prefix='umis_faults_')
    chosen = [c for c in CATALOGUE if not names or c.name in names]
    unknown = set(names or ()) - {c.name for c in CATALOGUE}
    if unknown:
        raise KeyError(f'unknown fault {sorted(unknown)[0]!r}; the catalogue: '
                       f'{", ".join(c.name for c in CATALOGUE)}')
    results = []
    for case in chosen:
        if progress:
            progress(f'[faults] {case.name}: {case.what}')
        results.append(run_fault(case, workdir, progress=progress))
    return results


def _counts_text(r) -> str:
    parts = [f'{k.replace("_", " ")} {sum(c.get(k, 0) for c in r["board_counts"].values())}'
             for k in COUNTS[:4] if any(c.get(k) for c in r['board_counts'].values())]
    if r.get('implausible_samples') and sum(json.loads(r['implausible_samples'])):
        parts.append(f"implausible samples rejected {r['implausible_samples']}")
    return '; '.join(parts) + ' (boards\' diagnostics, controller status)' if parts else ''


def print_catalogue(results: list):
    print(f"{'fault':22s} {'detected (sim ms)':>17s} {'max motion (rad)':>16s}  {'final':28s} told")
    for r in results:
        det = '-' if r['detection_ms'] is None else f"{r['detection_ms']:.1f}"
        mot = '-' if not r['max_motion_rad'] else f"{max(r['max_motion_rad']):.2e}"
        state = r['move_state'] if r['move_state'] != 'executing' or not r['stopped_by'] \
            else 'stopped by the controller'
        final = f"{state}, sim +{r['sim_time_after']:.2f} s"
        told = r['message'] or r['plant_says'] or _counts_text(r)
        print(f"{r['fault']:22s} {det:>17s} {mot:>16s}  {final:28s} {told}")
        for p in r['problems']:
            print(f'    NOT AS PROMISED: {p}')
