"""A sweep's specification (YAML), validated once, expanded into runs; without ROS or Dask.

    name: table_9_1                   # optional: the default output's stem
    move: reference                   # a named move of the description (default: reference)
    fixed:                            # every run's settings (any key of RUN_KEYS)
      friction: false
      ideal_sensing: true
    grid:                             # the cartesian product of these lists
      perturbation_percent: [0, 10, 20, 30, 40, 50]
      perturbation_seed: [1, 2, 3]
      gains: [hand_tuned, response_time]
    sample:                           # or/and: n random points of these ranges (seeded)
      n: 20
      seed: 0
      ranges: {perturbation_percent: [0, 50], payload_mass: [0, 5]}

A run is a plain dict of every key of :data:`RUN_KEYS` (the defaults filled in) plus its
``run_id``: a hash of its settings, stable across machines and sessions, so a rerun skips
the runs already in the table (resumable) and Dask names each task by it.
"""
from __future__ import annotations

import hashlib
import json
import math
import random
from itertools import product

__all__ = ['SpecError', 'RUN_KEYS', 'load_spec', 'parse_spec', 'expand_runs', 'run_id', 'check_runs']


class SpecError(ValueError):
    """A sweep specification is invalid: the message names the file, the key and the value."""


def _choice(*values):
    def check(v):
        return None if v in values else f'expected one of {", ".join(values)}, got {v!r}'
    return check


def _number(low=None, high=None, integer=False):
    def check(v):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
            return f'expected {"an integer" if integer else "a number"}, got {v!r}'
        if not math.isfinite(v):
            return f'expected a finite number, got {v!r}'
        if low is not None and v < low:
            return f'must be >= {low}, got {v!r}'
        if high is not None and v > high:
            return f'must be <= {high}, got {v!r}'
        return None
    return check


def _boolean(v):
    return None if isinstance(v, bool) else f'expected true or false, got {v!r}'


def _text(v):
    return None if isinstance(v, str) else f'expected a string, got {v!r}'


def _phases(v):
    if not isinstance(v, list) or not all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x <= 4
                                          for x in v):
        return f'expected a list of servo-period offsets 0..4 per axis, got {v!r}'
    return None


# every setting a run has: (default, check). The law and gains names are the control
# package's; the checks here only guard the types and ranges a spec can get wrong.
def _run_keys():
    from umis_control.control import FRICTION_COMPENSATIONS, GAINS, LAWS
    return {
        'config': ('', _text),                          # robot description ('' : UMIS)
        'move': ('reference', _text),                   # a named move of the description
        'law': ('computed_torque', _choice(*LAWS)),
        'gains': ('hand_tuned', _choice(*GAINS)),
        'friction_compensation': ('coulomb', _choice(*FRICTION_COMPENSATIONS)),
        'friction': (True, _boolean),                   # plant friction on
        'perturbation_percent': (0.0, _number(0.0, 100.0)),
        'perturbation_seed': (0, _number(0, integer=True)),
        'payload_mass': (0.0, _number(0.0)),            # kg, known to the controller
        'unmodelled_payload_mass': (0.0, _number(0.0)),  # kg only the plant carries
        'ideal_sensing': (False, _boolean),
        'board_phases': ([], _phases),                  # servo periods each board lags ([]: none)
    }


RUN_KEYS = tuple(_run_keys())
SPEC_KEYS = ('name', 'move', 'fixed', 'grid', 'sample', 'mode')


def run_id(settings: dict) -> str:
    """A stable name of a run's settings (12 hex digits)."""
    text = json.dumps({k: settings[k] for k in sorted(settings) if k != 'run_id'},
                      sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def load_spec(path: str) -> dict:
    from umis_control.model.yaml_file import YamlFileError, load_yaml_file
    try:
        data = load_yaml_file(path, 'sweep spec')
    except YamlFileError as exc:
        raise SpecError(str(exc)) from None
    return parse_spec(data, path)


def _check(where: str, key: str, value, keys: dict):
    if key not in keys:
        raise SpecError(f'{where}: unknown key {key!r} (known: {", ".join(keys)})')
    why = keys[key][1](value)
    if why:
        raise SpecError(f'{where}.{key}: {why}')


def parse_spec(data, where: str = 'spec') -> dict:
    """The spec checked: every key known, every value valid, at least one run."""
    keys = _run_keys()
    if not isinstance(data, dict):
        raise SpecError(f'{where}: expected a mapping with grid and/or sample, got {type(data).__name__}')
    for k in data:
        if k not in SPEC_KEYS:
            raise SpecError(f'{where}: unknown key {k!r} (known: {", ".join(SPEC_KEYS)})')
    fixed = data.get('fixed') or {}
    if not isinstance(fixed, dict):
        raise SpecError(f'{where}.fixed: expected a mapping of settings')
    for k, v in fixed.items():
        _check(f'{where}.fixed', k, v, keys)
    if 'move' in data:
        _check(where, 'move', data['move'], keys)
    grid = data.get('grid') or {}
    if not isinstance(grid, dict):
        raise SpecError(f'{where}.grid: expected a mapping of key: [values]')
    for k, values in grid.items():
        if k not in keys:
            raise SpecError(f'{where}.grid: unknown key {k!r} (known: {", ".join(keys)})')
        if not isinstance(values, list) or not values:
            raise SpecError(f'{where}.grid.{k}: expected a non-empty list of values, got {values!r}')
        for i, v in enumerate(values):
            why = keys[k][1](v)
            if why:
                raise SpecError(f'{where}.grid.{k}[{i}]: {why}')
    sample = data.get('sample')
    if sample is not None:
        if not isinstance(sample, dict) or set(sample) - {'n', 'seed', 'ranges'}:
            raise SpecError(f'{where}.sample: expected n, seed and ranges, got {sample!r}')
        if _number(1, integer=True)(sample.get('n')):
            raise SpecError(f'{where}.sample.n: expected an integer >= 1, got {sample.get("n")!r}')
        ranges = sample.get('ranges') or {}
        if not isinstance(ranges, dict) or not ranges:
            raise SpecError(f'{where}.sample.ranges: expected key: [low, high] for numeric keys')
        for k, r in ranges.items():
            if k not in keys or not isinstance(keys[k][0], (int, float)) or isinstance(keys[k][0], bool):
                raise SpecError(f'{where}.sample.ranges: {k!r} is not a numeric setting')
            if (not isinstance(r, list) or len(r) != 2 or any(_number()(x) for x in r) or r[0] > r[1]):
                raise SpecError(f'{where}.sample.ranges.{k}: expected [low, high], got {r!r}')
            for x in r:
                why = keys[k][1](keys[k][0].__class__(x))
                if why:
                    raise SpecError(f'{where}.sample.ranges.{k}: {why}')
    if not grid and sample is None:
        raise SpecError(f'{where}: empty sweep: give a grid (key: [values]) or a sample')
    mode = data.get('mode', 'in_process')
    if mode not in ('in_process', 'graph'):
        raise SpecError(f"{where}.mode: expected 'in_process' or 'graph', got {mode!r}")
    return {'name': str(data.get('name', 'sweep')), 'move': data.get('move', 'reference'),
            'fixed': dict(fixed), 'grid': dict(grid), 'sample': sample, 'mode': mode}


def expand_runs(spec: dict) -> list:
    """Every run of the spec, in a stable order, ids attached: the grid's points, or with a
    sample, ``n`` random points of its ranges for each grid point. The same settings twice
    appear once."""
    keys = _run_keys()
    base = {k: v[0] for k, v in keys.items()}
    base.update(move=spec['move'], **spec['fixed'])
    combos = [dict(zip(spec['grid'], values)) for values in product(*spec['grid'].values())] \
        if spec['grid'] else [{}]
    points = [dict(base, **c) for c in combos]
    if spec['sample'] is not None:           # n random points of the ranges per grid point
        s = spec['sample']
        rng = random.Random(s.get('seed', 0))
        sampled = []
        for point in points:
            for _ in range(s['n']):
                p = dict(point)
                for k, (lo, hi) in s['ranges'].items():
                    integer = isinstance(keys[k][0], int)
                    p[k] = rng.randint(int(lo), int(hi)) if integer else rng.uniform(float(lo), float(hi))
                sampled.append(p)
        points = sampled
    runs, seen = [], set()
    for p in points:
        for k in ('perturbation_percent', 'payload_mass', 'unmodelled_payload_mass'):
            p[k] = float(p[k])
        p['run_id'] = run_id(p)
        if p['run_id'] not in seen:
            seen.add(p['run_id'])
            runs.append(p)
    return runs


def check_runs(runs: list, where: str = 'spec'):
    """What only the robot descriptions can tell, checked before any run starts: each
    config loads, each move is one of its named moves, board phases fit its axes."""
    from umis_control.model import DescriptionError, load_description
    seen = {}
    for r in runs:
        config = r['config']
        if config not in seen:
            try:
                seen[config] = load_description(config or None)
            except (DescriptionError, OSError) as exc:
                raise SpecError(f'{where}: config {config!r}: {exc}') from None
        d = seen[config]
        try:
            d.move(r['move'])
        except KeyError as exc:
            raise SpecError(f'{where}: move {r["move"]!r}: {exc.args[0] if exc.args else exc}') from None
        if r['board_phases'] and len(r['board_phases']) != d.dof:
            raise SpecError(f'{where}: board_phases {r["board_phases"]}: expected {d.dof} values '
                            f'(one per axis of {config or "umis"})')
