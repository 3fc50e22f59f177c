"""Hostile argument lists for every `umis` subcommand (issue 11): no crash, no traceback, every
refusal reported on one line naming what was wrong, nothing written when input is refused.

Each argument list is seeded (fixed seeds, bounded counts), mutated from valid lists of the
subcommand and from its parser's own options (unknown options, missing values, wrong types,
non-finite and huge numbers, negative or zero where positive is meant, empty strings, Unicode,
paths that do not exist / are directories / devices / cannot be written, options repeated,
joint lists of the wrong length). Every list runs in process: ``umis_control.cli.main(argv)``
with ``SystemExit`` caught and stdout/stderr captured.

Guard: nothing may start a graph, a node, a process, a server or a browser, or write outside
the test's temporary folder. The places that would start something (``started_graph``,
``rclpy.init``, ``subprocess.Popen``, a socket bind, the console's server, a fault run, a sweep
run) raise :class:`WouldStart`; the test counts that as "would start" (the input was accepted)
and checks what would have been started against invariants of its own: the ROS parameters
every node would get (``-p name:=value`` readable as YAML, integers within int64, floats
finite), the payload and perturbation ranges, the domain. A write outside the folder raises
:class:`WroteOutside`, a failure.

The valid description files (the shipped ones and their copies) are parsed once per
subcommand and their description reused (the YAML parser is pure Python: 0.15 s a file); every
other path goes through the real loader each time.

Outcomes (exit codes of umis_control/cli.py's docstring): 0 done, 1 the move did not succeed,
2 bad input, 3 no solution, 4 no graph / a node died. Counts per subcommand (accepted, refused,
would start) are printed (``-s``) and written to ``cli_fuzz_report.json`` in the test's folder
(``UMIS_CLI_FUZZ_REPORT=FILE``: there), with every list that would start something.

The default run takes FAST_COUNT lists per subcommand; ``pytest -m cli_fuzz_full`` runs the
full FULL_COUNT (200) of the issue (about a minute or two more, the in-process suite must stay
about a minute).
"""
from __future__ import annotations

import builtins
import contextlib
import io
import json
import math
import os
import random
import re
import shutil
import signal
import sys
from pathlib import Path

import pytest
import yaml

import umis_control.cli as cli
from umis_control.cli import build_parser, main

FAST_COUNT = 12
FULL_COUNT = 200
EXIT_CODES = {0, 1, 2, 3, 4}
REPO = Path(__file__).resolve().parents[1]
CALL_LIMIT_S = 60            # a liveness net only (SIGALRM): a hung call is reported, not waited for
COMMANDS = ['fk', 'ik', 'urdf', 'pose-report', 'up', 'demo', 'faults', 'record', 'recover',
            'replay', 'analyze', 'export', 'move', 'stop', 'pose', 'status', 'reset', 'fault',
            'sweep', 'bridge', 'console']


_REAL_OPEN = builtins.open          # the report's own writes (the guard watches the calls')


class WouldStart(BaseException):
    """Raised where a fuzzed call would start a graph, a node, a process or a server."""

    def __init__(self, what: str, problems=()):
        self.what, self.problems = what, list(problems)
        super().__init__(what)


class WroteOutside(BaseException):
    def __init__(self, path):
        self.path = str(path)
        super().__init__(f'write outside the temporary folder: {path}')


class Hung(BaseException):
    pass


# --- invariants of what would start ---------------------------------------------------------
def _ros_arg_problems(args) -> list:
    """What rcl would refuse (or misread) in ``--ros-args -p name:=value ...``."""
    problems = []
    args = list(args)
    for k, a in enumerate(args):
        if a != '-p':
            continue
        if k + 1 >= len(args) or ':=' not in args[k + 1]:
            problems.append(f'-p without name:=value ({args[k + 1:k + 2]})')
            continue
        name, text = args[k + 1].split(':=', 1)
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            problems.append(f'parameter {name}: {text!r} is not YAML ({exc.__class__.__name__})')
            continue
        for v in (value if isinstance(value, list) else [value]):
            if isinstance(v, bool) or v is None:
                continue
            if isinstance(v, int) and not -2**63 <= v < 2**63:
                problems.append(f'parameter {name}: {v} does not fit int64')
            if isinstance(v, float) and not math.isfinite(v):
                problems.append(f'parameter {name}: {v} is not finite')
            if isinstance(v, (dict, list)):
                problems.append(f'parameter {name}: {text!r} is not a scalar')
    return problems


def _schema_problems(args) -> list:
    """What the node's own parameter schema refuses at start-up (after its ROS context)."""
    from umis_sim.foxglove_bridge import BRIDGE_PARAMETERS
    from umis_sim.recording_session import RECORDER_PARAMETERS
    from umis_sim.replay import REPLAY_PARAMETERS
    schema = {'umis-record': RECORDER_PARAMETERS, 'umis-replay': REPLAY_PARAMETERS,
              'umis-bridge': BRIDGE_PARAMETERS}.get(args[0] if args else '')
    if schema is None:
        return []
    values = {}
    for k, a in enumerate(args[:-1]):
        if a == '-p' and ':=' in args[k + 1]:
            name, text = args[k + 1].split(':=', 1)
            try:
                values[name] = yaml.safe_load(text)
            except yaml.YAMLError:
                continue                          # reported by _ros_arg_problems
    values.pop('use_sim_time', None)
    try:
        schema.validate(values)
    except ValueError as exc:
        return [f'{args[0]}: {exc}']
    return []


def _graph_problems(options) -> list:
    from umis_control.graph_spec import graph_nodes
    problems = []
    for name in ('payload_mass', 'unmodelled_payload_mass', 'perturbation_percent'):
        v = float(getattr(options, name))
        if not (math.isfinite(v) and v >= 0):
            problems.append(f'{name} = {v}')
    if not options.perturbation_seed >= 0:
        problems.append(f'perturbation_seed = {options.perturbation_seed} (a seed is >= 0)')
    if options.domain is not None and not 0 <= options.domain <= 232:
        problems.append(f'domain = {options.domain}')
    if not options.perturbation_percent < 100:
        problems.append(f'perturbation_percent = {options.perturbation_percent} (>= 100 %: '
                        'masses and inertias can reach zero or below)')
    for spec in graph_nodes(options, recorder_report=''):
        from umis_control.launcher import _ros_args
        problems += [f'{spec.name}: {p}' for p in _ros_arg_problems(_ros_args(spec.params))]
    return problems


# --- the guard ------------------------------------------------------------------------------
class Guard:
    """Patches the starting points and the file-writing calls for the whole test."""

    def __init__(self, monkeypatch, root: Path, valid_configs=()):
        self.root = str(root.resolve())
        self.mp = monkeypatch
        self.valid_configs = list(valid_configs) + [REPO / 'config' / 'umis.yaml', REPO / 'config' / 'enp.yaml']
        self._open = builtins.open

    def allowed(self, path) -> bool:
        if isinstance(path, int):
            return True
        try:
            p = os.path.realpath(os.fsdecode(path))
        except (TypeError, ValueError):
            return True                          # the call itself refuses it
        return (p == self.root or p.startswith(self.root + os.sep) or '__pycache__' in p
                or p.startswith(('/dev/', '/proc/', '/sys/')))   # the kernel refuses or discards

    def install(self):
        mp, guard = self.mp, self
        real_open, real_os_open = builtins.open, os.open

        def open_(file, mode='r', *a, **kw):
            if any(c in mode for c in 'wax+') and not guard.allowed(file):
                raise WroteOutside(file)
            return real_open(file, mode, *a, **kw)

        def os_open(path, flags, *a, **kw):
            if flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT) and not guard.allowed(path):
                raise WroteOutside(path)
            return real_os_open(path, flags, *a, **kw)
        mp.setattr(builtins, 'open', open_)
        mp.setattr(io, 'open', open_)
        mp.setattr(os, 'open', os_open)
        for name in ('mkdir', 'makedirs', 'remove', 'unlink', 'rmdir', 'rename', 'replace'):
            real = getattr(os, name)

            def checked(*a, _real=real, **kw):
                for p in a[:2]:
                    if isinstance(p, (str, bytes, os.PathLike)) and not guard.allowed(p):
                        raise WroteOutside(p)
                return _real(*a, **kw)
            mp.setattr(os, name, checked)
        real_rmtree = shutil.rmtree

        def rmtree(path, *a, **kw):
            if not guard.allowed(path):
                raise WroteOutside(path)
            return real_rmtree(path, *a, **kw)
        mp.setattr(shutil, 'rmtree', rmtree)

        def refuse(what):
            def start(*a, **kw):
                raise WouldStart(what)
            return start
        import socket
        import subprocess
        import webbrowser
        mp.setattr(subprocess, 'Popen', refuse('a process (subprocess.Popen)'))
        mp.setattr(os, 'fork', refuse('a process (os.fork)'))
        mp.setattr(os, 'posix_spawn', refuse('a process (os.posix_spawn)'))
        mp.setattr(os, 'system', refuse('a process (os.system)'))
        mp.setattr(socket.socket, 'listen', refuse('a server (socket.listen)'))
        mp.setattr(webbrowser, 'open', refuse('a browser'))
        import rclpy

        def rclpy_init(*a, args=None, **kw):
            args = list(args or ())
            raise WouldStart('a ROS node (rclpy.init)', _ros_arg_problems(args) + _schema_problems(args))
        mp.setattr(rclpy, 'init', rclpy_init)
        mp.setattr(rclpy, 'create_node', refuse('a ROS node (rclpy.create_node)'))

        @contextlib.contextmanager
        def started_graph(options, env=None, *a, **kw):
            from umis_msgs_py.isolation import isolated_environment
            problems = _graph_problems(options)
            if env is None:                  # the real domain checks (lock files: tmp)
                _, lease = isolated_environment(dict(os.environ), options.domain, options.network)
                lease.release()
            raise WouldStart('a ROS graph (started_graph)', problems)
            yield                            # pragma: no cover
        import umis_control.launcher
        import umis_control.run
        mp.setattr(umis_control.launcher, 'started_graph', started_graph)
        mp.setattr(umis_control.run, 'started_graph', started_graph)
        import umis_control.faults
        mp.setattr(umis_control.faults, 'run_fault', refuse('a fault run (its graph)'))
        import umis_control.console.page
        mp.setattr(umis_control.console.page, 'serve', refuse('the console server'))
        import umis_control.model
        import umis_control.model.description
        import umis_control.model.robot
        real_load = umis_control.model.description.load_description
        valid = {os.path.realpath(p) for p in guard.valid_configs}
        cache = {}

        def load_description(path=None):     # the valid files parsed once (pure-Python YAML)
            key = None
            if path is None or (isinstance(path, (str, os.PathLike)) and str(path)
                                and os.path.realpath(path) in valid):
                st = os.stat(path) if path is not None else None
                key = (None if path is None else os.path.realpath(path),
                       st and (st.st_size, st.st_mtime_ns))
                if key in cache:
                    return cache[key]
            description = real_load(path)
            if key is not None:
                cache[key] = description
            return description
        for module in (umis_control.model, umis_control.model.description, umis_control.model.robot,
                       umis_control.run):
            mp.setattr(module, 'load_description', load_description)
        import umis_control.sweep.execute as execute

        def run_sweep(spec, output, **kw):
            from umis_control.sweep import expand_runs
            execute.check_runs(expand_runs(spec))       # its own checks, then no runs
            raise WouldStart('a sweep (its runs)')
        mp.setattr(execute, 'run_sweep', run_sweep)


# --- the inputs -----------------------------------------------------------------------------
NUMBERS = ['nan', 'NaN', 'inf', '-inf', 'Infinity', '1e308', '-1e308', '1e309', '1.8e308',
           '5e-324', '1e-320', '0', '-0', '0.0', '-1', '-5', '-1e-9', '1', '3', '7',
           '2147483647', '2147483648', '-2147483649', str(2**63), str(2**64 + 1), '9' * 40,
           '0x10', '1_000', '1e3', ' 2', '2 ', '+3', '\u0663', '\uff15', '1,5', '1.5.1', '--5']
WORDS = ['', ' ', '-', '--', '---x', 'é', '日本語', 'reference\u00a0', 'ref\u200berence',
         '\U0001F916', 'x' * 300, '*', '[1, 2]', '{a: 1}', ':=', '-p', '--ros-args', '%s%d',
         '..', '.', 'null', 'true', '\u202eevil', 'a\nb', "'", '"', '\\']
NAMES = ['reference', 'reference_joint', 'wrist_wave', 'line', 'board_killed', 'bus_drops',
         'computed_torque', 'independent_pid', 'hand_tuned', 'zstd', 'lz4', 'none', 'enp',
         'umis', 'Reference', 'REFERENCE']
TOPICS = ['/js', '/umis/controller/joint_states', '/clock', 'no_slash', '/a//b', '/1bad', '/~x',
          '/umis/trajectory/status', '/x y']
UNKNOWN = ['--bogus', '--conf', '--jso', '-x', '-Z', '--json=1', '--degrees=yes', '--=',
           '--no-such-option', '---', '-jsonx', '--Config', '--c\u00f6nfig']


def _write_run(path: Path, cycles: int = 160):
    """A small recording of one move, with the topics `umis analyze` and `umis export` need
    (the controller's joint states and tracking error, the reference tool pose, the goal's
    status): 0.4 s at 400 Hz, a straight joint move with a small error."""
    import numpy as np
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from umis_control.model import load_model, tool_pose
    from umis_msgs_py import topics
    from umis_msgs_py.bag import qos
    from umis_msgs_py.bag.schema import message_definition, type_hash
    from umis_msgs_py.bag.writer import RecordingWriter
    model = load_model()
    q0 = np.array([2.9677, 2.0966, -1.0120, -0.2599, 2.6127, 1.7645])
    q1 = q0 + 0.05
    types = {topics.CONTROLLER_JOINT_STATES: 'sensor_msgs/msg/JointState',
             topics.CONTROLLER_TRACKING_ERROR: 'sensor_msgs/msg/JointState',
             topics.REFERENCE_TOOL_POSE: 'geometry_msgs/msg/PoseStamped',
             topics.TRAJECTORY_STATUS: 'diagnostic_msgs/msg/DiagnosticArray'}
    w = RecordingWriter(str(path))
    ch = {t: w.add_channel(t, ty, message_definition(ty), qos.dump_profiles([qos.profile(1, 10, 1, 2)]),
                           type_hash(ty)) for t, ty in types.items()}
    dt, duration = 0.0025, 0.3

    def status(state, **values):
        kv = [KeyValue(key='state', value=state), KeyValue(key='goal_id', value='g1')]
        kv += [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        return DiagnosticArray(status=[DiagnosticStatus(name='umis/trajectory', values=kv)])
    names = [f'joint_{k + 1}' for k in range(6)]
    for i in range(cycles):
        t = i * dt
        ns = int(round(t * 1e9))
        s = min(1.0, t / duration)
        qd = q0 + (q1 - q0) * (3 * s * s - 2 * s ** 3)
        q = qd - 1e-4 * np.sin(np.arange(6) + t)
        sec, nsec = divmod(ns, 1_000_000_000)
        js = JointState(name=names, position=q.tolist(), velocity=[0.0] * 6, effort=[1.0] * 6)
        err = JointState(name=names, position=(qd - q).tolist(), velocity=[0.0] * 6, effort=[])
        T = tool_pose(model, qd)
        ref = PoseStamped()
        topics.set_pose(ref.pose, T)
        for m in (js, err, ref):
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
        for topic, m in ((topics.CONTROLLER_JOINT_STATES, js), (topics.CONTROLLER_TRACKING_ERROR, err),
                         (topics.REFERENCE_TOOL_POSE, ref)):
            w.write(ch[topic], ns, ns, serialize_message(m))
        if i == 0:
            w.write(ch[topics.TRAJECTORY_STATUS], ns, ns,
                    serialize_message(status('accepted', start_time=0.0, duration=duration)))
        if i == cycles - 1:
            w.write(ch[topics.TRAJECTORY_STATUS], ns, ns, serialize_message(status('succeeded')))
    w.close({'umis_recorder': {'written': 3 * cycles + 2}})


def _files(tmp: Path) -> dict:
    """The paths the lists use: good ones, and every kind of bad one."""
    from test_bag import _write
    d = tmp / 'in'
    d.mkdir()
    (d / 'notes.mcap').write_text('not a recording')
    bag = d / 'other.mcap'
    _write(bag, n=30)
    (d / 'cut.mcap').write_bytes(bag.read_bytes()[:bag.stat().st_size // 2])
    _write_run(d / 'run.mcap')
    (d / 'empty.yaml').write_text('')
    (d / 'list.yaml').write_text('- 1\n- 2\n')
    (d / 'garbage.yaml').write_bytes(b'\xff\xfe\x00binary: [')
    (d / 'deep.yaml').write_text('[' * 2000 + ']' * 2000)
    (d / 'dup.yaml').write_text('a: 1\na: 2\n')
    cfg = (REPO / 'config' / 'umis.yaml').read_text()
    (d / 'umis.yaml').write_text(cfg)
    (d / 'enp.yaml').write_text((REPO / 'config' / 'enp.yaml').read_text())
    (d / 'broken_cfg.yaml').write_text(cfg.replace('mass:', 'mass: -', 1))
    (d / 'via.yaml').write_text('- {joints: [3.0, 1.7, -0.7, -0.1, 2.5, 1.6], time: 2.0}\n'
                                '- {joints: [2.97, 2.10, -1.01, -0.26, 2.61, 1.76], time: 4.0}\n')
    (d / 'via_bad.yaml').write_text('- {joints: [nan, 1, 2], time: -1}\n')
    spec = (REPO / 'sweeps' / 'table_9_1.yaml').read_text()
    (d / 'sweep.yaml').write_text(spec)
    (d / 'sweep_bad.yaml').write_text(spec.replace('[0, 10, 20', '[-10, 1e308, 20'))
    (d / 'keep.csv').write_text('precious')
    (d / 'afile').write_text('a file, not a folder')
    return {'dir': str(d), 'bag': str(bag), 'run': str(d / 'run.mcap'), 'text': str(d / 'notes.mcap'), 'cut': str(d / 'cut.mcap'),
            'cfg': str(d / 'umis.yaml'), 'enp': str(d / 'enp.yaml'), 'via': str(d / 'via.yaml'),
            'spec': str(d / 'sweep.yaml'), 'out': str(tmp / 'out'),
            'bad_paths': [str(d / 'no_such' / 'x.yaml'), str(d / 'missing.yaml'), str(d), '/dev/zero',
                          '/dev/null', '/dev/full', str(d / 'afile' / 'child.txt'),
                          str(d / 'empty.yaml'), str(d / 'list.yaml'), str(d / 'garbage.yaml'),
                          str(d / 'deep.yaml'), str(d / 'dup.yaml'), str(d / 'broken_cfg.yaml'),
                          str(d / 'via_bad.yaml'), str(d / 'sweep_bad.yaml'), str(d / 'keep.csv'),
                          str(d / 'notes.mcap'), str(d / 'cut.mcap'), str(bag), str(d / 'run.mcap'), '', ' ', 'é/日本',
                          '/proc/umis_fuzz_out', str(d / ('n' * 300)), str(d / 'sub') + '/']}


def valid_lists(f: dict) -> dict:
    """Valid argument lists of each subcommand (some would start a graph, a node or a server)."""
    o = f['out']
    q = ['2.9677', '2.0966', '-1.0120', '-0.2599', '2.6127', '1.7645']
    pose = ['-0.5890', '0.0280', '0.6390', '-1.0070', '-1.5190', '-2.6140']
    return {
        'fk': [q, q + ['--json'], ['0', '30', '-30', '0', '90', '0', '--degrees'],
               q + ['--config', f['cfg']], q + ['--config', f['enp']]],
        'ik': [pose, pose + ['--json'], pose[:3] + ['-57.7', '-87.0', '-149.8', '--degrees'],
               pose + ['--config', f['cfg']]],
        'urdf': [['-o', o + '.urdf'], ['-o', '-'], ['-o', o + '_p.urdf', '--payload', '2', '--json'],
                 ['-o', o + '_f.urdf', '--force', '--config', f['enp']]],
        'pose-report': [[], ['--json'], ['--config', f['cfg']]],
        'up': [['--no-record'], ['--serve'], ['--move', 'reference_joint', '--law', 'independent_pid',
                                              '--no-record'],
               ['--record', o + '_up.mcap', '--payload', '1', '--unknown-payload', '0.5'],
               ['--serve', '--console', '8090', '--domain', '150'],
               ['--perturbation', '10', '--perturbation-seed', '3', '--gains', 'response_time',
                '--separate-boards', '--no-record', '--log-dir', o + '_logs'],
               ['--realtime', '--no-friction', '--ideal-sensing', '--no-record', '--network']],
        'demo': [['--no-record'], ['--robot', 'enp', '--no-record'],
                 ['--perturbation', '20', '--perturbation-seed', '2', '--record-dir', o + '_demo'],
                 ['--config', f['cfg'], '--no-record', '--domain', '120']],
        'faults': [['--list'], [], ['board_killed'], ['bus_drops', 'encoder_glitch', '--work-dir', o + '_f'],
                   ['--json', 'plant_killed']],
        'record': [['-o', o + '_rec.mcap'], ['-o', o + '_rec2.mcap', '--topics', '/clock', '/js'],
                   ['-o', o + '_rec3.mcap', '--pattern', '^/umis/', '--exclude', 'tool',
                    '--compression', 'lz4', '--split-size', '5', '--split-duration', '10',
                    '--report', o + '_rec.json'], ['--wall-time', '-o', o + '_rec4.mcap']],
        'recover': [[f['cut'], '-o', o + '_recovered.mcap'], [f['cut'], '--json', '-o', o + '_r2.mcap'],
                    [f['bag'], '-o', o + '_r3.mcap']],
        'replay': [[f['bag']], [f['bag'], '--rate', '2', '--topics', '/js'], [f['bag'], '--fast', '--no-clock'],
                   [f['bag'], '--start', '0.01', '--end', '0.05', '--delay', '0.5', '--wait-subscribers']],
        'analyze': [[f['run']], [f['run'], f['run'], '--labels', 'a', 'b'], [f['run'], '--json'],
                    [f['run'], '--plots', o + '_plots']],
        'export': [[f['run'], '-o', o + '.csv'], [f['run'], '-o', o + '_2.csv', '--signals', 'position,effort',
                                                  '--start', '0', '--end', '0.2']],
        'move': [['reference'], ['--joints'] + q, ['--pose'] + pose + ['--duration', '3'],
                 ['--via', f['via']], ['wrist_wave', '--no-wait', '--goal-id', 'g-1', '--wait', '2',
                                       '--timeout', '5', '--domain', '42', '--json']],
        'stop': [[], ['--timeout', '3', '--wait', '1', '--json'], ['--domain', '7', '--network']],
        'pose': [[], ['--watch', '--period', '0.2'], ['--json', '--wait', '2']],
        'status': [[], ['--listen', '0.5', '--json'], ['--domain', '0', '--config', f['enp']]],
        'reset': [[], ['3'], ['6', '--wait', '1', '--json']],
        'fault': [['1'], ['6', '--json', '--wait', '2']],
        'sweep': [[f['spec'], '--dry-run'], [f['spec'], '-o', o + '_sweep.csv', '--serial', '--quiet'],
                  [f['spec'], '--workers', '2', '--figure', 'max_x_deviation', '--json']],
        'bridge': [[], ['--port', '0'], ['--port', '8766', '--host', '127.0.0.1', '--topics', '/clock',
                                           '--topic-wait', '1', '--domain', '3']],
        'console': [[], ['--port', '8081', '--window', '5', '--refresh', '0.2', '--buffer', '30'],
                    ['--max-points', '500', '--config', f['cfg']]],
    }


def _kind(action) -> str:
    """What an option takes: 'flag', 'number', 'int', 'path', 'choice', 'text'."""
    if action.nargs == 0:
        return 'flag'
    if action.choices is not None:
        return 'choice'
    t = getattr(action.type, '__name__', '') if action.type else ''
    if action.type is int or t in ('_port',):
        return 'int'
    if t in ('_finite_float', '_positive', 'float', 'finite_float'):
        return 'number'
    words = (action.dest + ' ' + ' '.join(action.option_strings)).lower()
    if any(w in words for w in ('config', 'file', 'output', 'spec', 'via', 'dir', 'record', 'report',
                                'plots', '-o')):
        return 'path'
    return 'text'


def _value(rng: random.Random, kind: str, f: dict, action=None) -> str:
    r = rng.random()
    if kind in ('number', 'int'):
        pool = NUMBERS if r < 0.8 else WORDS
    elif kind == 'path':
        pool = f['bad_paths'] if r < 0.8 else WORDS + NUMBERS[:6]
    elif kind == 'choice':
        pool = ([str(c).upper() for c in action.choices] + [str(c) + ' ' for c in action.choices]
                + NAMES + WORDS[:8]) if r < 0.8 else NUMBERS[:6]
    else:
        pool = NAMES + TOPICS + WORDS if r < 0.8 else NUMBERS + f['bad_paths'][:4]
    return rng.choice(pool)


def _values(rng, action, f) -> list:
    kind = _kind(action)
    if action.nargs in ('+', '*'):
        n = rng.choice([0, 1, 2, 5, 6, 7, 12])
    elif isinstance(action.nargs, int):
        n = rng.choice([action.nargs, action.nargs, action.nargs - 1, action.nargs + 1, 0])
    elif action.nargs == '?':
        n = rng.choice([0, 1])
    else:
        n = 1
    return [_value(rng, kind, f, action) for _ in range(max(0, n))]


def mutate(rng: random.Random, parser, seeds: list, f: dict) -> list:
    """One hostile argument list: a valid one with 1-3 mutations, from the parser's options."""
    argv = list(rng.choice(seeds))
    optionals = [a for a in parser._actions if a.option_strings and a.dest != 'help']
    positionals = [a for a in parser._actions if not a.option_strings]
    for _ in range(rng.choice([1, 1, 2, 3])):
        m = rng.randrange(11)
        if m <= 2 and optionals:                    # an option with hostile values
            a = rng.choice(optionals)
            opt = rng.choice(a.option_strings)
            values = [] if a.nargs == 0 else _values(rng, a, f)
            pos = rng.randint(0, len(argv))
            argv[pos:pos] = [opt, *values]
        elif m == 3 and optionals:                  # an option without its value
            a = rng.choice([x for x in optionals if x.nargs != 0] or optionals)
            if rng.random() < 0.5:
                argv.append(rng.choice(a.option_strings))
            else:
                argv.insert(rng.randint(0, len(argv)), rng.choice(a.option_strings))
        elif m == 4:                                # an unknown option
            argv.insert(rng.randint(0, len(argv)), rng.choice(UNKNOWN))
        elif m == 5 and argv:                       # a token repeated (options repeated)
            k = rng.randrange(len(argv))
            argv[k:k] = argv[k:k + rng.choice([1, 2])]
        elif m == 6 and argv:                       # a token dropped (lists of the wrong length)
            del argv[rng.randrange(len(argv))]
        elif m == 7 and argv:                       # a value replaced by a hostile one
            k = rng.randrange(len(argv))
            argv[k] = rng.choice(NUMBERS + WORDS + f['bad_paths'])
        elif m == 8 and positionals:                # positionals: hostile, too many, too few
            a = rng.choice(positionals)
            argv = [t for t in argv if t.startswith('-')] if rng.random() < 0.3 else argv
            argv = _values(rng, a, f) + argv
        elif m == 9:                                # numbers of the wrong kind everywhere
            argv = [rng.choice(NUMBERS) if re.fullmatch(r'-?[0-9.]+', t) and rng.random() < 0.5
                    else t for t in argv]
        else:                                       # extra tokens, '--', help
            argv.insert(rng.randint(0, len(argv)), rng.choice(['--', '-', 'extra', '-h', '7', '']))
            if rng.random() < 0.3 and argv:
                rng.shuffle(argv)
    return argv


WORST = {'number': ['nan', 'inf', '-inf', '1e308', '-1', '0', '5e-324', '9' * 40],
         'int': ['-1', '0', str(2**63), '9' * 40, '1e3', 'x'],
         'path': None, 'choice': ['', 'x'], 'text': ['', '*', '\u00e9\u00a0', '-1']}


def targeted(rng: random.Random, parser, seeds: list, f: dict) -> list:
    """Every option of the parser with each of the worst values of its kind, after a valid
    list (the last of two values wins: the hostile one), in a seeded order."""
    out = []
    for a in parser._actions:
        if not a.option_strings or a.nargs == 0:
            continue
        kind = _kind(a)
        pool = WORST[kind] if WORST.get(kind) is not None else f['bad_paths'][:12]
        n = a.nargs if isinstance(a.nargs, int) else 1
        for value in pool:
            for seed in seeds[:2]:
                out.append(list(seed) + [a.option_strings[-1]] + [value] * n)
    rng.shuffle(out)
    return out


# --- one call -------------------------------------------------------------------------------
def _tree(root: str) -> dict:
    out = {}
    for d, dirs, files in os.walk(root):
        for n in dirs + files:
            p = os.path.join(d, n)
            try:
                st = os.lstat(p)
            except OSError:
                continue
            out[os.path.relpath(p, root)] = (st.st_size, st.st_mtime_ns)
    return out


ERROR_LINE = re.compile(r'^umis(?: [\w-]+)?: (error|no solution|graph error): (.+)$')


def _names(command, parser, argv) -> set:
    """What a message may name: the command, its options, metavars, destinations, the values."""
    names = {command} | set(argv) | {repr(t) for t in argv}
    for a in parser._actions:
        names.update(a.option_strings)
        names.add(a.dest)
        mv = a.metavar if isinstance(a.metavar, tuple) else (a.metavar,)
        names.update(m for m in mv if m)
    return {n.strip() for n in names if n.strip()}


def _names_one(message: str, names: set) -> bool:
    """A name of two characters or more anywhere; a shorter one as a word of its own."""
    return any(n in message if len(n) >= 2 else
               re.search(r'(?<![\w.-])' + re.escape(n) + r'(?![\w.])', message) for n in names)


def run_one(command: str, argv: list, parser, root: str) -> dict:
    """Run ``umis COMMAND ARGV`` in process; the outcome and what is wrong with it."""
    full = [command] + argv
    out, err = io.StringIO(), io.StringIO()
    env = dict(os.environ)
    before = _tree(root)
    outcome, code, problems, started = None, None, [], None

    def alarm(*_):
        raise Hung()
    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(CALL_LIMIT_S)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(full)
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except WouldStart as exc:
        outcome, started = 'would_start', exc.what
        problems += [f'would start {exc.what} with: {p}' for p in exc.problems]
    except WroteOutside as exc:
        outcome = 'crash'
        problems.append(str(exc))
    except Hung:
        outcome = 'crash'
        problems.append(f'no end within {CALL_LIMIT_S} s')
    except Exception as exc:            # noqa: BLE001 — the point: nothing may escape main()
        outcome = 'crash'
        problems.append(f'uncaught {exc.__class__.__name__}: {exc}')
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
        os.environ.clear()
        os.environ.update(env)
    text_out, text_err = out.getvalue(), err.getvalue()
    if 'Traceback (most recent call last)' in text_out + text_err:
        problems.append('a traceback in the output')
    if outcome is None:
        if code not in EXIT_CODES:
            problems.append(f'exit code {code!r} (not one of {sorted(EXIT_CODES)})')
        outcome = 'accepted' if code == 0 else 'refused'
    if outcome == 'refused':
        lines = [m for m in (ERROR_LINE.match(x) for x in text_err.splitlines()) if m]
        if len(lines) != 1:
            problems.append(f'{len(lines)} error lines on stderr (one expected): {text_err[-400:]!r}')
        else:
            m = lines[0]
            names = _names(command, parser, argv)
            if m.group(1) == 'error' and not _names_one(m.group(2), names):
                problems.append(f'the error names neither an option nor a value: {m.group(0)!r}')
        after = _tree(root)
        changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
        if changed:
            problems.append(f'refused but wrote: {changed[:5]}')
    if outcome == 'accepted' and '--json' in argv and '-h' not in argv and '--help' not in argv:
        try:
            json.loads(text_out, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
        except ValueError as exc:
            problems.append(f'--json: not strict JSON ({exc})')
    return {'argv': full, 'outcome': outcome, 'code': code, 'problems': problems,
            'started': started, 'stderr': text_err[-300:]}


@pytest.fixture(scope='module')
def fuzz_root(tmp_path_factory):
    return tmp_path_factory.mktemp('cli_fuzz')


@pytest.fixture
def sandbox(fuzz_root, monkeypatch):
    """A fresh folder per subcommand: the working directory, HOME, the log and temp folders."""
    def make(command, tag):
        root = fuzz_root / f'{command}_{tag}'
        root.mkdir()
        files = _files(root)
        home = root / 'home'
        home.mkdir()
        monkeypatch.chdir(root)
        for key, value in (('HOME', home), ('ROS_LOG_DIR', root / 'ros_log'), ('ROS_HOME', home / '.ros'),
                           ('TMPDIR', root / 'tmp'), ('UMIS_DOMAIN_ID', None), ('UMIS_NETWORK', None)):
            if value is None:
                monkeypatch.delenv(key, raising=False)
            else:
                monkeypatch.setenv(key, str(value))
        (root / 'tmp').mkdir()
        import tempfile
        monkeypatch.setattr(tempfile, 'tempdir', str(root / 'tmp'))
        import matplotlib                  # its font cache (a subprocess) built before the guard
        matplotlib.use('Agg')
        import matplotlib.pyplot  # noqa: F401
        Guard(monkeypatch, root, [files['cfg'], files['enp']]).install()
        return root, files
    return make


def _fuzz(command: str, count: int, sandbox, report_dir: Path):
    root, files = sandbox(command, count)
    parser = build_parser()._subparsers._group_actions[0].choices[command]
    seeds = valid_lists(files)[command]
    rng = random.Random(f'umis-cli-fuzz-{command}')
    worst = targeted(rng, parser, seeds, files)[:(count - len(seeds)) // 2]
    lists = [list(s) for s in seeds] + worst + [mutate(rng, parser, seeds, files)
                                                for _ in range(count - len(seeds) - len(worst))]
    results = [run_one(command, argv, parser, str(root)) for argv in lists]
    counts = {k: sum(r['outcome'] == k for r in results) for k in ('accepted', 'refused', 'would_start', 'crash')}
    counts['lists'] = len(results)
    bad = [r for r in results if r['problems']]
    print(f'\numis {command}: {counts["lists"]} lists: {counts["accepted"]} accepted, '
          f'{counts["refused"]} refused, {counts["would_start"]} would start, {counts["crash"]} crashed')
    report = Path(os.environ.get('UMIS_CLI_FUZZ_REPORT') or report_dir / 'cli_fuzz_report.json')
    data = {}
    if report.exists():
        with _REAL_OPEN(report, encoding='utf-8') as fh:
            data = json.load(fh)
    data[f'{command} ({count})'] = dict(
        counts, problems=[{'argv': r['argv'], 'problems': r['problems']} for r in bad],
        would_start=[{'argv': r['argv'], 'what': r['started']} for r in results if r['started']])
    with _REAL_OPEN(report, 'w', encoding='utf-8') as fh:
        json.dump(data, fh, indent=1, ensure_ascii=False)
    for s, r in zip(seeds, results):                 # the valid lists are not refused
        if r['outcome'] == 'refused':
            bad.append(dict(r, problems=r['problems'] + ['a valid list was refused']))
    assert not bad, '\n'.join(f'{r["argv"]!r}: {"; ".join(r["problems"])}' for r in bad[:15])
    return counts


def test_every_subcommand_is_fuzzed():
    """The list above is `umis --help`'s: a new subcommand gets fuzzed too."""
    assert sorted(build_parser()._subparsers._group_actions[0].choices) == sorted(COMMANDS)


@pytest.mark.parametrize('command', COMMANDS)
def test_hostile_argument_lists(command, sandbox, fuzz_root):
    _fuzz(command, FAST_COUNT, sandbox, fuzz_root)


@pytest.mark.cli_fuzz_full
@pytest.mark.parametrize('command', COMMANDS)
def test_hostile_argument_lists_full(command, sandbox, fuzz_root, request):
    if 'cli_fuzz_full' not in (request.config.option.markexpr or '') and not os.environ.get('UMIS_FUZZ_FULL'):
        pytest.skip('the full count: pytest -m cli_fuzz_full (or UMIS_FUZZ_FULL=1, as CI runs it)')
    counts = _fuzz(command, FULL_COUNT, sandbox, fuzz_root)
    assert counts['lists'] >= 200


# --- the bugs the fuzzing found, one test each ----------------------------------------------
def _call(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def test_ik_without_its_pose_names_it():
    """argparse < 3.13 raised TypeError (a traceback) naming a missing positional whose metavar
    is a tuple; usage still shows X Y Z PHI THETA PSI."""
    code, _, err = _call(['ik', '0.1', '0.2', '--json'])
    assert code == 2 and 'Traceback' not in err
    assert 'the following arguments are required: pose' in err and 'X Y Z PHI THETA PSI' in err


@pytest.mark.parametrize('extra, shown', [('', "''"), (' 2', "' 2'"), ('7', '7')])
def test_an_unrecognized_argument_is_named_by_the_subcommand_and_seen(extra, shown):
    code, _, err = _call(['pose-report', extra])
    assert code == 2
    assert err.strip().splitlines()[-1] == f'umis pose-report: error: unrecognized arguments: {shown}'


@pytest.mark.parametrize('path, shown', [('', "''"), (' ', "' '")])
def test_a_blank_config_or_recording_path_is_shown_quoted(path, shown):
    code, _, err = _call(['fk', '0', '0', '0', '0', '0', '0', '--config', path])
    assert code == 2 and f'error: {shown}: <file>:' in err
    code, _, err = _call(['analyze', path])
    assert code == 2 and f'error: {shown}: no such file' in err


def test_urdf_json_to_stdout_is_refused(tmp_path):
    code, out, err = _call(['urdf', '--json', '-o', '-'])
    assert code == 2 and out == '' and '--json and -o -' in err


def test_json_of_the_fault_list_and_of_a_dry_sweep():
    code, out, _ = _call(['faults', '--list', '--json'])
    from umis_control.faults import CATALOGUE
    assert code == 0 and [c['name'] for c in json.loads(out)] == [c.name for c in CATALOGUE]
    code, out, _ = _call(['sweep', str(REPO / 'sweeps' / 'table_9_1.yaml'), '--dry-run', '--json'])
    data = json.loads(out)
    assert code == 0 and data['runs'] == 2 * 6 * 10 and data['first']['gains'] == 'hand_tuned'


def test_demo_record_dir_that_is_a_file_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv('ROS_LOG_DIR', str(tmp_path / 'logs'))
    target = tmp_path / 'afile'
    target.write_text('x')
    code, _, err = _call(['demo', '--record-dir', str(target)])
    assert code == 2 and f'--record-dir {target}: not a folder' in err
    assert sorted(os.listdir(tmp_path)) == ['afile']            # no log folder made


def test_analyze_two_runs_with_one_label_writes_no_figure(tmp_path):
    _write_run(tmp_path / 'run.mcap', cycles=130)
    run = str(tmp_path / 'run.mcap')
    code, _, err = _call(['analyze', run, run, '--plots', str(tmp_path / 'plots')])
    assert code == 2 and "labels 'run', 'run'" in err and '--labels A B' in err
    assert not (tmp_path / 'plots').exists()


def test_move_joints_of_the_wrong_length_are_refused_before_joining(monkeypatch):
    import rclpy

    def init(*a, **kw):
        raise AssertionError('joined the graph')
    monkeypatch.setattr(rclpy, 'init', init)
    env = dict(os.environ)
    try:
        code, _, err = _call(['move', '--joints', '0.1', '0.2', '0.3'])
    finally:
        os.environ.clear()
        os.environ.update(env)
    assert code == 2 and '--joints: expected 6 values (one per joint), got 3' in err


# --- the harness itself: what it must catch -------------------------------------------------
def test_the_harness_reports_a_crash_a_traceback_a_silent_refusal_and_a_write(sandbox, monkeypatch):
    root, files = sandbox('harness', 0)
    parser = build_parser()._subparsers._group_actions[0].choices['fk']

    def crash(args):
        raise RuntimeError('boom')

    def traceback_text(args):
        print('Traceback (most recent call last):')
        return 0

    def silent_refusal(args):
        return 2

    def refuses_after_writing(args):
        open(root / 'in' / 'made', 'w').close()
        raise cli.CliError('fk: bad')

    def writes_outside(args):
        open(REPO / 'never_written', 'w').close()
        return 0

    def starts_a_process(args):
        import subprocess
        subprocess.Popen(['true'])
        return 0
    real = build_parser
    for func, expected in ((crash, 'uncaught RuntimeError: boom'), (traceback_text, 'a traceback'),
                           (silent_refusal, '0 error lines'), (refuses_after_writing, 'refused but wrote'),
                           (writes_outside, 'write outside'), (starts_a_process, None)):
        monkeypatch.setattr(cli, 'build_parser', lambda: _with_func(real(), 'fk', func))
        r = run_one('fk', ['0'] * 6, parser, str(root))
        if expected is None:
            assert r['outcome'] == 'would_start' and not r['problems'], r
        else:
            assert any(expected in p for p in r['problems']), (expected, r)
    assert not (REPO / 'never_written').exists()


def _with_func(parser, command, func):
    parser._subparsers._group_actions[0].choices[command].set_defaults(func=func)
    return parser


def test_the_invariants_catch_what_a_node_would_refuse():
    from umis_control.graph_spec import GraphOptions
    assert _graph_problems(GraphOptions()) == []
    assert any('perturbation_percent' in p for p in _graph_problems(GraphOptions(perturbation_percent=500)))
    assert any('int64' in p for p in _graph_problems(GraphOptions(perturbation_seed=2**70)))
    assert _ros_arg_problems(['--ros-args', '-p', 'output:="*"', '-p', 'rate:=2.0']) == []
    assert _ros_arg_problems(['-p', 'output:=*'])            # an alias: not YAML
    assert _ros_arg_problems(['-p', 'rate:=.nan'])


def test_replay_window_of_1e308_s_is_no_overflow(tmp_path, monkeypatch):
    from test_bag import _write
    import rclpy
    _write(tmp_path / 'b.mcap', n=30)

    def init(*a, **kw):
        raise WouldStart('a ROS node')
    monkeypatch.setattr(rclpy, 'init', init)
    code, _, err = _call(['replay', str(tmp_path / 'b.mcap'), '--start', '1e308'])
    assert code == 2 and 'start 1e+308 s is after the end of the recording' in err
    with pytest.raises(WouldStart):                  # the whole recording: the node would start
        _call(['replay', str(tmp_path / 'b.mcap'), '--end', '1e308'])


@pytest.mark.parametrize('argv, named', [
    (['up', '--perturbation', '500'], '--perturbation: perturbation percent: must be in [0, 100)'),
    (['up', '--perturbation-seed', '-1'], '--perturbation-seed -1: must be in 0..2^63-1'),
    (['demo', '--perturbation-seed', str(2**70)], f'--perturbation-seed {2**70}: must be in'),
    (['up', '--domain', '999'], '--domain 999: must be in 0..232'),
    (['demo', '--domain', '-1'], '--domain -1: must be in 0..232'),
    (['record', '-o', 'r.mcap', '--split-size', '-5'], 'parameter split_size_mb: must be >= 0.0'),
    (['record', '-o', 'r.mcap', '--topics', 'no_slash'], "'no_slash' is not an absolute topic name"),
    (['replay', 'b.mcap', '--delay', '-1'], 'parameter delay: must be >= 0.0'),
    (['bridge', '--topic-wait', 'nan'], '--topic-wait nan: must be >= 0 s'),
    (['console', '--buffer', '1e6', '--window', '5'], '--buffer 1e+06 s: '),
])
def test_what_a_node_would_refuse_is_refused_before_anything_starts(argv, named, tmp_path, monkeypatch):
    from test_bag import _write
    _write(tmp_path / 'b.mcap', n=30)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv('ROS_LOG_DIR', str(tmp_path / 'logs'))
    import rclpy
    import umis_control.run

    def start(*a, **kw):
        raise AssertionError('started')
    monkeypatch.setattr(rclpy, 'init', start)
    monkeypatch.setattr(umis_control.run, 'started_graph', start)
    code, _, err = _call(argv)
    assert code == 2 and named in err, err
    assert sorted(os.listdir(tmp_path)) == ['b.mcap']           # no log folder, no recording
