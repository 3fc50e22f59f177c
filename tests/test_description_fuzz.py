"""Config mutations: a description file with one value changed is refused naming the key, or
loads into a model that computes finite figures. Plus the cases the hostile-input issue found
accepted (1e308 masses, 5e-324 limits and times, zero gains, ``moves: ''``)."""
import copy

import numpy as np
import pytest
import yaml

from umis_control.model import DescriptionError
from umis_control.model.description import parse_description
from umis_control.model.description import default_description_path

DEFAULT_DESCRIPTION = str(default_description_path())
from umis_control.model.dynamics import inverse_dynamics
from umis_control.model.kinematics import forward_kinematics
from umis_control.model.robot import RobotModel

MUTATIONS = 500


with open(DEFAULT_DESCRIPTION) as _f:
    _SHIPPED = yaml.safe_load(_f)


def _shipped():
    return copy.deepcopy(_SHIPPED)


def _numeric_leaves(value, key=''):
    if isinstance(value, dict):
        for k, v in value.items():
            if k != 'assumptions':
                yield from _numeric_leaves(v, f'{key}.{k}' if key else str(k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _numeric_leaves(v, f'{key}[{i}]')
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield key


def _set(data, key, value):
    parts = [p for p in key.replace('[', '.[').split('.') if p]
    node = data
    for p in parts[:-1]:
        node = node[int(p[1:-1])] if p.startswith('[') else node[p]
    last = parts[-1]
    if last.startswith('['):
        node[int(last[1:-1])] = value
    else:
        node[last] = value


def _load(tmp_path, data, name='mutated.yaml'):
    """As load_description after the file's bounded read (tests/test_description.py reads files)."""
    return parse_description(data, name)


def _figures_are_finite(description):
    model = RobotModel.from_description(description)
    q = np.clip(np.array(description.poses[0][1]), model.lower_limits, model.upper_limits)
    T = forward_kinematics(model, q)[-1]
    tau = inverse_dynamics(model, q, np.full(model.dof, 0.1), np.full(model.dof, 0.1))
    return bool(np.isfinite(T).all() and np.abs(T[:3, 3]).max() < 200.0 and np.isfinite(tau).all())


def test_mutated_values_are_refused_naming_the_key_or_load_into_finite_figures(tmp_path):
    shipped = _shipped()
    keys = list(_numeric_leaves(shipped))
    assert len(keys) > 150
    rng = np.random.default_rng(20091)
    factors = [1e308, 1e30, 1e6, -1.0, 0.0, 1e-6, 5e-324, 10.0, 0.1, 1.01]
    refused = accepted = 0
    for i in range(MUTATIONS):
        data = _shipped()
        key = keys[int(rng.integers(len(keys)))]
        factor = factors[int(rng.integers(len(factors)))]
        node = data
        parts = [p for p in key.replace('[', '.[').split('.') if p]
        for p in parts:
            node = node[int(p[1:-1])] if p.startswith('[') else node[p]
        original = node
        value = factor if factor in (5e-324, 0.0) else original * factor
        if isinstance(original, int) and abs(value) < 2 ** 62:
            value = int(value)
        _set(data, key, value)
        try:
            description = _load(tmp_path, data)
        except DescriptionError as exc:
            refused += 1
            assert 'mutated.yaml' in str(exc) and exc.key, (key, value, exc)
            continue
        accepted += 1
        assert _figures_are_finite(description), (key, value)
    assert refused > MUTATIONS // 4 and accepted > MUTATIONS // 10, (refused, accepted)


@pytest.mark.parametrize('key, value, named', [
    ('links[2].mass', 1e308, 'links[2].mass'),
    ('joints[0].limits.velocity', 5e-324, 'joints[0].limits.velocity'),
    ('moves.reference.times[0]', 5e-324, 'moves.reference.times[0]'),
    ('control.hand_tuned.kp[0]', 0.0, 'control.hand_tuned.kp'),
    ('control.hand_tuned.kv[3]', 0.0, 'control.hand_tuned.kv'),
    ('tool.xyz[2]', 1e308, 'tool.xyz[2]'),
    ('joints[1].drive.ratio', 1e300, 'joints[1].drive.ratio'),
    ('joints[5].friction.coulomb_positive', 500.0, 'joints[5].friction.coulomb_positive'),
    ('moves', '', 'moves'),
])
def test_values_the_fuzz_found_accepted_are_refused(tmp_path, key, value, named):
    data = _shipped()
    _set(data, key, value)
    with pytest.raises(DescriptionError) as info:
        _load(tmp_path, data)
    assert named in str(info.value)


def test_the_shipped_descriptions_are_inside_every_range():
    from umis_control.model.description_ranges import check_ranges
    for path in (DEFAULT_DESCRIPTION, DEFAULT_DESCRIPTION.replace('umis.yaml', 'enp.yaml')):
        with open(path) as f:
            check_ranges(yaml.safe_load(f), path)
