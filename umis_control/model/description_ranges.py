"""Physical ranges of a robot description's values: what a manipulator's file may hold.

The schema (:mod:`description_schema`) checks the file's structure, types, signs and the
relations between values; this table bounds their magnitudes, so that a typo (a mass of 1e308,
a velocity limit of 5e-324, gains of 0, a move of a microsecond) fails at start-up naming the
key, instead of giving a 300-digit coordinate or a division by zero mid-run. The bounds are
wide (an arm from a few grams to tonnes), in SI units, angles in radians.

Patterns are key paths with ``*`` for any list index or mapping key, as the schema's error
messages name them (``joints[2].limits.velocity``).
"""
from __future__ import annotations

import math
import re
from typing import Any, Iterator, Tuple

from .errors import DescriptionError

__all__ = ['RANGES', 'check_ranges']

TURN = 2.0 * math.pi

# pattern -> (low, high, unit and reason); low/high inclusive
RANGES = {
    'gravity[*]': (-100.0, 100.0, 'm/s^2'),
    'joints[*].dh.alpha': (-TURN, TURN, 'rad'),
    'joints[*].dh.a': (-20.0, 20.0, 'm'),
    'joints[*].dh.d': (-20.0, 20.0, 'm'),
    'joints[*].limits.min': (-2 * TURN, 2 * TURN, 'rad'),
    'joints[*].limits.max': (-2 * TURN, 2 * TURN, 'rad'),
    'joints[*].limits.velocity': (1e-3, 100.0, 'rad/s'),
    'joints[*].limits.effort': (1e-3, 1e5, 'N*m'),
    'joints[*].limits.effort_peak': (1e-3, 1e5, 'N*m'),
    'joints[*].limits.effort_continuous': (1e-3, 1e5, 'N*m'),
    'joints[*].drive.ratio': (1e-2, 1e4, 'motor turns per joint turn'),
    'joints[*].drive.encoder_counts_per_rev': (16, 2 ** 32, 'counts per turn'),
    'joints[*].drive.motor.max_torque': (1e-4, 1e4, 'N*m'),
    'joints[*].drive.motor.max_speed': (1e-2, 1e5, 'rad/s'),
    'joints[*].drive.motor.torque_constant': (1e-4, 100.0, 'N*m/A'),
    'joints[*].drive.motor.resistance': (1e-4, 1e4, 'ohm'),
    'joints[*].drive.motor.inductance': (1e-8, 10.0, 'H'),
    'joints[*].drive.motor.pole_pairs': (1, 100, 'pole pairs'),
    'joints[*].friction.viscous_positive': (0.0, 1e5, 'N*m*s/rad'),
    'joints[*].friction.viscous_negative': (0.0, 1e5, 'N*m*s/rad'),
    'links[*].mass': (1e-4, 1e4, 'kg'),
    'links[*].center_of_mass[*]': (-20.0, 20.0, 'm'),
    'links[*].inertia[*][*]': (-1e4, 1e4, 'kg*m^2'),
    'loop_bodies[*].mass': (1e-4, 1e4, 'kg'),
    'loop_bodies[*].center_of_mass[*]': (-20.0, 20.0, 'm'),
    'loop_bodies[*].inertia[*][*]': (-1e4, 1e4, 'kg*m^2'),
    'tool.xyz[*]': (-5.0, 5.0, 'm'),
    'tool.rpy[*]': (-TURN, TURN, 'rad'),
    'payload.max_continuous': (0.0, 1e4, 'kg'),
    'payload.max_peak': (0.0, 1e4, 'kg'),
    'singularity.arm_det_min': (1e-9, 100.0, 'the determinant\'s unit'),
    'singularity.wrist_det_min': (1e-9, 1.0, '|sin| of the wrist angle'),
    'control.rate': (1.0, 1e5, 'Hz'),
    'control.hand_tuned.kp[*]': (1e-3, 1e7, '1/s^2'),
    'control.hand_tuned.kv[*]': (1e-3, 1e4, '1/s'),
    'control.response_time': (1e-3, 100.0, 's'),
    'control.natural_frequency': (1e-2, 1e4, 'rad/s'),
    'control.pid_response_time': (1e-3, 100.0, 's'),
    'control.integral_limit': (0.0, 1e6, 'rad/s^2'),
    'control.max_data_age': (1e-5, 10.0, 's'),
    'control.tolerances.path[*]': (1e-6, TURN, 'rad'),
    'control.tolerances.goal[*]': (1e-6, TURN, 'rad'),
    'control.tolerances.hold[*]': (1e-6, TURN, 'rad'),
    'control.tolerances.goal_time': (0.0, 60.0, 's'),
    'control.tolerances.tool': (1e-6, 2.0, 'm'),
    'poses.*[*]': (-2 * TURN, 2 * TURN, 'rad'),
    'moves.*.times[*]': (1e-3, 3600.0, 's'),
    'moves.*.positions[*][*]': (-2 * TURN, 2 * TURN, 'rad'),
    'moves.*.translations[*][*]': (-20.0, 20.0, 'm'),
    'moves.*.rotations[*][*]': (-TURN, TURN, 'rad'),
    'moves.*.tolerance': (1e-7, 1.0, 'm'),
}


def _compile(pattern: str):
    text = re.escape(pattern).replace(r'\[\*\]', r'\[\d+\]').replace(r'\*', r'[^.\[\]]+')
    return re.compile(f'^{text}$')


_COMPILED = [(_compile(p), p, bounds) for p, bounds in RANGES.items()]


def _leaves(value: Any, key: str = '') -> Iterator[Tuple[str, Any]]:
    if isinstance(value, dict):
        for k, v in value.items():
            if k == 'assumptions':
                continue
            yield from _leaves(v, f'{key}.{k}' if key else str(k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _leaves(v, f'{key}[{i}]')
    else:
        yield key, value


def check_ranges(data: Any, source: str):
    """DescriptionError naming the first number of ``data`` (parsed YAML) outside its range."""
    for key, value in _leaves(data):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue                    # types are the schema's to report
        if isinstance(value, float) and not math.isfinite(value):
            continue                    # "must be finite": the schema's message
        for regex, _, (low, high, unit) in _COMPILED:
            if regex.match(key):
                try:
                    inside = low <= value <= high
                except OverflowError:
                    inside = False
                if not inside:
                    raise DescriptionError(source, key, f'{value!r} is outside the plausible range '
                                                        f'{low:g} .. {high:g} {unit}')
                break
