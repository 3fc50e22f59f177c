"""The schema of a robot description file: one validation of the whole file at once.

:func:`parse_description` takes parsed YAML and returns the records of
:mod:`umis_control.model.description_records`, or raises :class:`DescriptionError` naming the
file and the key path.
"""
from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from .description_records import (DH, ArmKind, ControlSettings, DHConvention, Drive, Friction,
                                  Joint, JointLimits, Kinematics, Link, LoopBody, LoopStep, Motor,
                                  NamedMove, PassiveLimit, Payload, RobotDescription,
                                  SingularityThresholds, Tool)
from .description_ranges import check_ranges
from .errors import DescriptionError

__all__ = ['SCHEMA_VERSION', 'parse_description']

SCHEMA_VERSION = 1


class _Reader:
    """Takes typed values out of nested mappings, raising errors that name the key path."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, key: str, message: str):
        raise DescriptionError(self.source, key, message)

    def mapping(self, value: Any, key: str, required: set, optional: set = frozenset()) -> dict:
        if not isinstance(value, dict):
            self.fail(key, f'must be a mapping, got {type(value).__name__}')
        for name in sorted(required):
            if name not in value:
                self.fail(_join(key, name), 'missing')
        unknown = sorted(set(value) - set(required) - set(optional), key=str)
        if unknown:
            self.fail(_join(key, str(unknown[0])),
                      f'unknown key (allowed: {", ".join(sorted(set(required) | set(optional)))})')
        return value

    def number(self, value: Any, key: str, *, positive=False, non_negative=False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f'must be a number, got {value!r}')
        try:
            value = float(value)
        except OverflowError:
            value = math.inf
        if not math.isfinite(value):
            self.fail(key, f'must be finite, got {value!r}')
        if positive and value <= 0.0:
            self.fail(key, f'must be positive, got {value!r}')
        if non_negative and value < 0.0:
            self.fail(key, f'must not be negative, got {value!r}')
        return value

    def integer(self, value: Any, key: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
            self.fail(key, f'must be a positive integer, got {value!r}')
        return value

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str) or not value.strip():
            self.fail(key, f'must be a non-empty string, got {value!r}')
        return value

    def boolean(self, value: Any, key: str) -> bool:
        if not isinstance(value, bool):
            self.fail(key, f'must be true or false, got {value!r}')
        return value

    def vector(self, value: Any, key: str, length: int = 3) -> tuple:
        if not isinstance(value, (list, tuple)) or len(value) != length:
            self.fail(key, f'must be a list of {length} numbers, got {value!r}')
        return tuple(self.number(v, f'{key}[{i}]') for i, v in enumerate(value))

    def matrix3(self, value: Any, key: str) -> tuple:
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            self.fail(key, f'must be a 3x3 matrix (3 rows of 3 numbers), got {value!r}')
        return tuple(self.vector(row, f'{key}[{i}]') for i, row in enumerate(value))


def _join(key: str, name: str) -> str:
    return f'{key}.{name}' if key else name


def parse_description(data: Any, source: str = '<memory>') -> RobotDescription:
    """Validate already-parsed YAML data and build the description."""
    r = _Reader(source)
    top = r.mapping(data, '<file>' if not isinstance(data, dict) else '', {'schema_version', 'name', 'gravity', 'joints', 'links', 'tool',
                               'singularity', 'control'},
                    {'description', 'payload', 'assumptions', 'poses', 'moves', 'kinematics',
                     'loop_bodies'})
    if type(top['schema_version']) is not int or top['schema_version'] != SCHEMA_VERSION:
        r.fail('schema_version', f'must be {SCHEMA_VERSION}, got {top["schema_version"]!r}')
    name = r.string(top['name'], 'name')
    description = top.get('description', '')
    if not isinstance(description, str):
        r.fail('description', 'must be a string')
    gravity = r.vector(top['gravity'], 'gravity')

    joints_raw = top['joints']
    if not isinstance(joints_raw, list) or not joints_raw:
        r.fail('joints', 'must be a non-empty list')
    joints = tuple(_parse_joint(r, j, f'joints[{i}]') for i, j in enumerate(joints_raw))
    _check_unique(r, 'joints', [j.name for j in joints])

    links_raw = top['links']
    if not isinstance(links_raw, list):
        r.fail('links', 'must be a list')
    if len(links_raw) != len(joints):
        r.fail('links', f'must have one link per joint ({len(joints)}), got {len(links_raw)}')
    links = tuple(_parse_link(r, l, f'links[{i}]') for i, l in enumerate(links_raw))
    _check_unique(r, 'links', [l.name for l in links])

    t = r.mapping(top['tool'], 'tool', {'name', 'xyz', 'rpy'})
    tool = Tool(_check_name(r, r.string(t['name'], 'tool.name'), 'tool.name'), r.vector(t['xyz'], 'tool.xyz'),
                r.vector(t['rpy'], 'tool.rpy'))
    if tool.name in {l.name for l in links} or tool.name == 'base_link':
        r.fail('tool.name', f'{tool.name!r} is already a link name')

    if 'payload' in top:
        p = r.mapping(top['payload'], 'payload', {'max_continuous', 'max_peak'})
        payload = Payload(r.number(p['max_continuous'], 'payload.max_continuous', non_negative=True),
                          r.number(p['max_peak'], 'payload.max_peak', non_negative=True))
        if payload.max_peak < payload.max_continuous:
            r.fail('payload.max_peak', 'must not be below payload.max_continuous')
    else:
        payload = Payload(0.0, 0.0)

    s = r.mapping(top['singularity'], 'singularity', {'arm_det_min', 'wrist_det_min'})
    singularity = SingularityThresholds(
        r.number(s['arm_det_min'], 'singularity.arm_det_min', positive=True),
        r.number(s['wrist_det_min'], 'singularity.wrist_det_min', positive=True))

    assumptions = top.get('assumptions', {}) or {}
    if not isinstance(assumptions, dict):
        r.fail('assumptions', 'must be a mapping of key path -> reason')
    for key_path, reason in assumptions.items():
        if not isinstance(reason, str) or not reason.strip():
            r.fail(f'assumptions.{key_path}', 'must give the reason as text')
        if not _path_exists(top, str(key_path)):
            r.fail(f'assumptions.{key_path}', 'names a key that is not in the file')

    dof = len(joints)
    control = _parse_control(r, top['control'], dof)
    poses = _parse_poses(r, _absent_is_empty(top, 'poses'), dof)     # '' is not "no poses"
    moves = _parse_moves(r, _absent_is_empty(top, 'moves'), dof, dict(poses))
    kinematics = (_parse_kinematics(r, top['kinematics'], dof) if 'kinematics' in top
                  else Kinematics())
    loop_bodies = _parse_loop_bodies(r, top.get('loop_bodies', []) or [], dof,
                                     {l.name for l in links} | {tool.name})
    check_ranges(top, source)          # magnitudes, once signs, types and relations passed

    return RobotDescription(name=name, description=description, gravity=gravity,
                            joints=joints, links=links, tool=tool, payload=payload,
                            singularity=singularity, assumptions=dict(assumptions),
                            source=source, control=control, poses=poses, moves=moves,
                            kinematics=kinematics, loop_bodies=loop_bodies)


def _choice(r: _Reader, value: Any, key: str, enum):
    try:
        return enum(value)
    except ValueError:
        r.fail(key, f'must be one of {", ".join(enum)}, got {value!r}')


def _parse_kinematics(r: _Reader, raw: Any, dof: int) -> Kinematics:
    """kinematics: the DH convention, the arm's kind, the coupling q_s = G q, passive stops."""
    keys = {'convention', 'kind', 'coupling', 'serial_joints'}
    k = r.mapping(raw, 'kinematics', set(), keys)
    convention = _choice(r, k.get('convention', DHConvention.STANDARD.value),
                         'kinematics.convention', DHConvention)
    kind = _choice(r, k.get('kind', ArmKind.SERIAL.value), 'kinematics.kind', ArmKind)
    coupling = ()
    if 'coupling' in k:
        rows = k['coupling']
        if not isinstance(rows, list) or len(rows) != dof:
            r.fail('kinematics.coupling', f'must be {dof} rows of {dof} numbers (q_s = G q)')
        coupling = tuple(r.vector(row, f'kinematics.coupling[{i}]', dof)
                         for i, row in enumerate(rows))
        if abs(np.linalg.det(np.array(coupling))) < 1e-9:
            r.fail('kinematics.coupling', 'must be invertible (each motor moves the chain)')
    names, passive = (), []
    if 'serial_joints' in k:
        items = k['serial_joints']
        if not isinstance(items, list) or len(items) != dof:
            r.fail('kinematics.serial_joints', f'must list the {dof} coordinates of q_s')
        for i, item in enumerate(items):
            key = f'kinematics.serial_joints[{i}]'
            s = r.mapping(item, key, {'name'}, {'name', 'min', 'max'})
            names += (_check_name(r, r.string(s['name'], f'{key}.name'), f'{key}.name'),)
            if ('min' in s) != ('max' in s):
                r.fail(key, 'a passive stop needs both min and max')
            if 'min' in s:
                lo, hi = r.number(s['min'], f'{key}.min'), r.number(s['max'], f'{key}.max')
                if lo >= hi:
                    r.fail(f'{key}.min', f'must be below max ({lo!r} >= {hi!r})')
                passive.append(PassiveLimit(names[-1], i, lo, hi))
        _check_unique(r, 'kinematics.serial_joints', list(names))
    if kind is ArmKind.PARALLELOGRAM_SHOULDER and convention is not DHConvention.MODIFIED:
        r.fail('kinematics.convention', f'kind {kind.value} is written in modified DH '
               f'(seed 000, eq. 2.5): set convention: {DHConvention.MODIFIED.value}')
    return Kinematics(convention, kind, coupling, names, tuple(passive))


def _parse_loop_bodies(r: _Reader, raw: Any, dof: int, taken: set) -> tuple:
    """loop_bodies: bodies of a closed loop off the chain, each placed by DH-like steps."""
    if not isinstance(raw, list):
        r.fail('loop_bodies', 'must be a list')
    bodies = []
    for i, item in enumerate(raw):
        key = f'loop_bodies[{i}]'
        b = r.mapping(item, key, {'name', 'from_frame', 'steps', 'mass', 'center_of_mass',
                                  'inertia'})
        name = _check_name(r, r.string(b['name'], f'{key}.name'), f'{key}.name')
        if name in taken:
            r.fail(f'{key}.name', f'{name!r} is already a link name')
        taken = taken | {name}
        frame = b['from_frame']
        if type(frame) is not int or not 0 <= frame <= dof:
            r.fail(f'{key}.from_frame', f'must be a DH frame index 0..{dof}, got {frame!r}')
        if not isinstance(b['steps'], list) or not b['steps']:
            r.fail(f'{key}.steps', 'must be a non-empty list of steps')
        steps = []
        for j, step in enumerate(b['steps']):
            sk = f'{key}.steps[{j}]'
            st = r.mapping(step, sk, set(), {'alpha', 'a', 'd', 'theta_offset', 'theta_of_joints'})
            coefficients = (r.vector(st['theta_of_joints'], f'{sk}.theta_of_joints', dof)
                            if 'theta_of_joints' in st else (0.0,) * dof)
            steps.append(LoopStep(*(r.number(st.get(n, 0.0), f'{sk}.{n}')
                                    for n in ('alpha', 'a', 'd', 'theta_offset')), coefficients))
        link = _parse_link(r, {n: b[n] for n in ('name', 'mass', 'center_of_mass', 'inertia')},
                           key)
        bodies.append(LoopBody(name, frame, tuple(steps), link.mass, link.center_of_mass,
                               link.inertia))
    return tuple(bodies)


def _parse_control(r: _Reader, raw: Any, dof: int) -> ControlSettings:
    keys = {'rate', 'hand_tuned', 'response_time', 'natural_frequency', 'pid_response_time',
            'integral_limit', 'max_data_age', 'tolerances'}
    c = r.mapping(raw, 'control', keys - {'tolerances'}, keys)
    h = r.mapping(c['hand_tuned'], 'control.hand_tuned', {'kp', 'kv'})
    kp = r.vector(h['kp'], 'control.hand_tuned.kp', dof)
    kv = r.vector(h['kv'], 'control.hand_tuned.kv', dof)
    for key, vec in (('kp', kp), ('kv', kv)):
        for i, v in enumerate(vec):
            if v < 0:
                r.fail(f'control.hand_tuned.{key}[{i}]', f'must not be negative, got {v!r}')
    values = {k: r.number(c[k], f'control.{k}', positive=True)
              for k in keys - {'hand_tuned', 'tolerances'} if k in c}
    if 'tolerances' in c:
        values.update(_parse_tolerances(r, c['tolerances'], dof))
    settings = ControlSettings(hand_tuned_kp=kp, hand_tuned_kv=kv, **values)
    if settings.max_data_age < 1.0 / settings.rate:
        r.fail('control.max_data_age', f'must be at least one control period '
               f'({1.0 / settings.rate:g} s), got {settings.max_data_age!r}')
    return settings


def _parse_tolerances(r: _Reader, raw: Any, dof: int) -> dict:
    """control.tolerances: when a move counts as succeeded (joint_trajectory_controller's
    path and goal tolerances, plus the tool's deviation and the hold's drift)."""
    t = r.mapping(raw, 'control.tolerances', {'path', 'goal', 'goal_time', 'tool', 'hold'},
                  {'path', 'goal', 'goal_time', 'tool', 'hold'})
    out = {}
    for key, field_name in (('path', 'path_tolerance'), ('goal', 'goal_tolerance'),
                            ('hold', 'hold_tolerance')):
        vec = r.vector(t[key], f'control.tolerances.{key}', dof)
        for i, v in enumerate(vec):
            if not 0 < v <= 3.2:
                r.fail(f'control.tolerances.{key}[{i}]', f'must be in (0, 3.2] rad, got {v!r}')
        out[field_name] = vec
    out['goal_time'] = r.number(t['goal_time'], 'control.tolerances.goal_time', non_negative=True)
    out['tool_tolerance'] = r.number(t['tool'], 'control.tolerances.tool', positive=True)
    if out['goal_time'] > 60 or out['tool_tolerance'] > 2.0:
        r.fail('control.tolerances', 'goal_time must be <= 60 s and tool <= 2 m')
    return out


def _absent_is_empty(top: dict, key: str):
    value = top.get(key)
    return {} if value is None else value


def _parse_poses(r: _Reader, raw: Any, dof: int) -> tuple:
    if not isinstance(raw, dict):
        r.fail('poses', 'must be a mapping of name -> joint angles (rad)')
    return tuple((_check_name(r, str(name), f'poses.{name}'), r.vector(q, f'poses.{name}', dof))
                 for name, q in raw.items())


def _parse_moves(r: _Reader, raw: Any, dof: int, poses: dict) -> tuple:
    if not isinstance(raw, dict):
        r.fail('moves', 'must be a mapping of name -> move')
    moves = []
    for name, m in raw.items():
        key = f'moves.{name}'
        _check_name(r, str(name), key)
        m = r.mapping(m, key, {'type', 'times'},
                      {'start', 'positions', 'poses', 'translations', 'method', 'tolerance'})
        kind = m['type']
        if kind not in ('joint', 'cartesian'):
            r.fail(f'{key}.type', f"must be 'joint' or 'cartesian', got {kind!r}")
        start = None
        if 'start' in m:
            s = m['start']
            if isinstance(s, str):
                if s not in poses:
                    r.fail(f'{key}.start', f'names no pose of `poses` ({s!r})')
                start = poses[s]
            else:
                start = r.vector(s, f'{key}.start', dof)
        if not isinstance(m['times'], list) or not m['times']:
            r.fail(f'{key}.times', 'must be a non-empty list of times (s from the start)')
        times = tuple(r.number(t, f'{key}.times[{i}]', positive=True) for i, t in enumerate(m['times']))
        if any(b <= a for a, b in zip(times, times[1:])):
            r.fail(f'{key}.times', f'must be strictly increasing, got {list(times)}')
        allowed = {'joint': ('positions',), 'cartesian': ('poses', 'translations')}[kind]
        given = [k for k in ('positions', 'poses', 'translations') if k in m]
        if len(given) != 1 or given[0] not in allowed:
            r.fail(key, f"a {kind} move needs exactly one of {', '.join(allowed)}, got "
                   f"{', '.join(given) or 'none'}")
        field = given[0]
        length = {'positions': dof, 'poses': 6, 'translations': 3}[field]
        items = m[field]
        if not isinstance(items, list) or len(items) != len(times):
            r.fail(f'{key}.{field}', f'must be a list of {len(times)} entries, one per time')
        targets = tuple(r.vector(v, f'{key}.{field}[{i}]', length) for i, v in enumerate(items))
        method = m.get('method', 'ik')
        if method not in ('ik', 'bounded_deviation'):
            r.fail(f'{key}.method', f"must be 'ik' or 'bounded_deviation', got {method!r}")
        tolerance = r.number(m.get('tolerance', 1e-4), f'{key}.tolerance', positive=True)
        moves.append(NamedMove(str(name), kind, start, targets, field == 'translations',
                               times, method, tolerance))
    return tuple(moves)


_NAME = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*$')
_RESERVED = re.compile(r'^(base_link|axis_[0-9]+(_fixed)?|.*_fixed)$')


def _check_name(r: _Reader, name: str, key: str) -> str:
    if not _NAME.match(name):
        r.fail(key, f'{name!r} is not a valid name (letters, digits, _; not starting with a digit)')
    if _RESERVED.match(name):
        r.fail(key, f'{name!r} is reserved for a frame of the generated URDF')
    return name


def _check_unique(r: _Reader, key: str, names: list):
    seen = set()
    for i, n in enumerate(names):
        if n in seen:
            r.fail(f'{key}[{i}].name', f'duplicate name {n!r}')
        seen.add(n)


def _parse_joint(r: _Reader, raw: Any, key: str) -> Joint:
    j = r.mapping(raw, key, {'name', 'dh', 'limits', 'drive', 'friction'})
    name = _check_name(r, r.string(j['name'], f'{key}.name'), f'{key}.name')
    dh_raw = r.mapping(j['dh'], f'{key}.dh', {'alpha', 'a', 'd'})
    dh = DH(**{k: r.number(dh_raw[k], f'{key}.dh.{k}') for k in ('alpha', 'a', 'd')})

    lk = f'{key}.limits'
    lim = r.mapping(j['limits'], lk, {'min', 'max', 'dh_offset', 'velocity', 'effort',
                                      'effort_peak', 'effort_continuous'})
    limits = JointLimits(
        min=r.number(lim['min'], f'{lk}.min'), max=r.number(lim['max'], f'{lk}.max'),
        dh_offset=r.number(lim['dh_offset'], f'{lk}.dh_offset'),
        velocity=r.number(lim['velocity'], f'{lk}.velocity', positive=True),
        effort=r.number(lim['effort'], f'{lk}.effort', positive=True),
        effort_peak=r.number(lim['effort_peak'], f'{lk}.effort_peak', positive=True),
        effort_continuous=r.number(lim['effort_continuous'], f'{lk}.effort_continuous',
                                   positive=True))
    if limits.min >= limits.max:
        r.fail(f'{lk}.min', f'must be below max ({limits.min!r} >= {limits.max!r})')
    if limits.max - limits.min > 2.0 * math.pi + 1e-9:
        r.fail(f'{lk}.max', f'range {limits.max - limits.min:.4g} rad exceeds one turn '
                            '(limits are in radians, not degrees)')
    if abs(limits.dh_offset) > math.pi:
        r.fail(f'{lk}.dh_offset', f'must be within +-pi rad, got {limits.dh_offset!r}')
    if not limits.effort_continuous <= limits.effort <= limits.effort_peak:
        r.fail(f'{lk}.effort', 'must satisfy effort_continuous <= effort <= effort_peak')

    dk = f'{key}.drive'
    d = r.mapping(j['drive'], dk, {'ratio', 'reducer', 'brake', 'encoder_counts_per_rev'},
                  {'motor'})
    motor = None
    if d.get('motor') is not None:
        mk = f'{dk}.motor'
        m = r.mapping(d['motor'], mk, {'max_torque', 'max_speed', 'torque_constant',
                                       'resistance', 'inductance', 'pole_pairs'})
        motor = Motor(**{k: r.number(m[k], f'{mk}.{k}', positive=True)
                         for k in ('max_torque', 'max_speed', 'torque_constant',
                                   'resistance', 'inductance')},
                      pole_pairs=r.integer(m['pole_pairs'], f'{mk}.pole_pairs'))
    drive = Drive(ratio=r.number(d['ratio'], f'{dk}.ratio', positive=True),
                  reducer=r.string(d['reducer'], f'{dk}.reducer'),
                  brake=r.boolean(d['brake'], f'{dk}.brake'),
                  encoder_counts_per_rev=r.integer(d['encoder_counts_per_rev'],
                                                   f'{dk}.encoder_counts_per_rev'),
                  motor=motor)

    fk = f'{key}.friction'
    names = ('coulomb_positive', 'coulomb_negative', 'viscous_positive', 'viscous_negative')
    f = r.mapping(j['friction'], fk, set(names))
    friction = Friction(**{k: r.number(f[k], f'{fk}.{k}', non_negative=True) for k in names})
    for k in ('coulomb_positive', 'coulomb_negative'):     # the drive could not move the joint
        if getattr(friction, k) >= limits.effort_peak:
            r.fail(f'{fk}.{k}', f'{getattr(friction, k)!r} N*m is not below the joint\'s peak '
                                f'torque effort_peak {limits.effort_peak!r} N*m')
    return Joint(name, dh, limits, drive, friction)


def _parse_link(r: _Reader, raw: Any, key: str) -> Link:
    l = r.mapping(raw, key, {'name', 'mass', 'center_of_mass', 'inertia'})
    name = _check_name(r, r.string(l['name'], f'{key}.name'), f'{key}.name')
    mass = r.number(l['mass'], f'{key}.mass', positive=True)
    com = r.vector(l['center_of_mass'], f'{key}.center_of_mass')
    inertia = r.matrix3(l['inertia'], f'{key}.inertia')
    _check_inertia(r, np.array(inertia), f'{key}.inertia')
    return Link(name, mass, com, inertia)


def _check_inertia(r: _Reader, inertia: np.ndarray, key: str):
    scale = max(float(np.abs(inertia).max()), 1e-300)
    if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-12 * scale):
        r.fail(key, 'must be symmetric')
    principal = np.linalg.eigvalsh(inertia)
    if principal[0] <= 0.0:
        r.fail(key, f'must be positive definite (principal moments {principal.tolist()})')
    a, b, c = principal
    if a + b < c * (1.0 - 1e-12):
        r.fail(key, f'violates the triangle inequality: principal moments {a:.6g} + {b:.6g} '
                    f'< {c:.6g}')


def _path_exists(data: Any, key_path: str) -> bool:
    """True if a dotted path exists; list items are addressed by name, index or '*'."""
    nodes = [data]
    for part in key_path.split('.'):
        nxt = []
        for node in nodes:
            if isinstance(node, dict) and part in node:
                nxt.append(node[part])
            elif isinstance(node, list):
                if part == '*':
                    nxt.extend(node)
                elif part.isdigit() and int(part) < len(node):
                    nxt.append(node[int(part)])
                else:
                    nxt.extend(item for item in node
                               if isinstance(item, dict) and item.get('name') == part)
        if not nxt:
            return False
        nodes = nxt
    return True
