"""The robot description file: the shipped UMIS data, and every validation error."""
import copy
import re

import numpy as np
import pytest
import yaml

from umis_control.model import DescriptionError, load_description
from umis_control.model.description import default_description_path, parse_description


@pytest.fixture(scope='module')
def raw():
    return yaml.safe_load(default_description_path().read_text())


def test_umis_description_holds_the_seed_figures():
    d = load_description()
    assert d.dof == 6
    assert [j.dh.d for j in d.joints] == [0.454, 0.0, -0.0385, 0.6755, 0.0, 0.1611]
    assert [j.dh.a for j in d.joints] == [0.0, 0.570, 0.0, 0.0, 0.0, 0.0]
    assert [l.mass for l in d.links] == [21.285, 17.096, 8.629, 4.642, 2.662, 5.049]
    assert [j.limits.effort for j in d.joints] == [783, 783, 424, 117, 119, 80]
    assert [j.drive.ratio for j in d.joints] == [120, 160, 120, 120, 160, 160]
    assert [j.drive.brake for j in d.joints] == [True, True, True, False, False, False]
    assert d.tool.xyz == (0.0, 0.0, 0.11518)
    # table 2.2 with the axis-5 offset: DH limits of axis 5 are 1..179 deg
    assert np.degrees(d.joints[4].limits.dh_min) == pytest.approx(1.0, abs=1e-4)
    assert np.degrees(d.joints[4].limits.dh_max) == pytest.approx(179.0, abs=1e-4)


def test_every_assumption_names_an_existing_key_and_gives_a_reason():
    d = load_description()
    assert len(d.assumptions) >= 5
    for reason in d.assumptions.values():
        assert len(reason) > 20


def _expect(data, key, fragment):
    with pytest.raises(DescriptionError) as info:
        parse_description(data, 'robot.yaml')
    assert info.value.source == 'robot.yaml'
    assert info.value.key == key, str(info.value)
    assert fragment in str(info.value)
    assert str(info.value).startswith(f'robot.yaml: {key}: ')


def test_missing_key(raw):
    data = copy.deepcopy(raw)
    del data['joints'][2]['limits']['max']
    _expect(data, 'joints[2].limits.max', 'missing')


def test_unknown_key(raw):
    data = copy.deepcopy(raw)
    data['links'][0]['colour'] = 'red'
    _expect(data, 'links[0].colour', 'unknown key')


def test_unknown_top_level_key(raw):
    data = copy.deepcopy(raw)
    data['gravitty'] = [0, 0, -9.81]
    _expect(data, 'gravitty', 'unknown key')


def test_wrong_shape_of_centre_of_mass(raw):
    data = copy.deepcopy(raw)
    data['links'][3]['center_of_mass'] = [0.0, 0.1]
    _expect(data, 'links[3].center_of_mass', 'list of 3 numbers')


def test_wrong_shape_of_inertia(raw):
    data = copy.deepcopy(raw)
    data['links'][1]['inertia'] = [[1, 0, 0], [0, 1, 0]]
    _expect(data, 'links[1].inertia', '3x3')


def test_not_a_number(raw):
    data = copy.deepcopy(raw)
    data['joints'][0]['dh']['d'] = 'tall'
    _expect(data, 'joints[0].dh.d', 'must be a number')


def test_non_finite(raw):
    data = copy.deepcopy(raw)
    data['joints'][0]['dh']['a'] = float('nan')
    _expect(data, 'joints[0].dh.a', 'finite')


@pytest.mark.parametrize('mass', [0.0, -1.0])
def test_non_positive_mass(raw, mass):
    data = copy.deepcopy(raw)
    data['links'][5]['mass'] = mass
    _expect(data, 'links[5].mass', 'must be positive')


def test_inertia_not_positive_definite(raw):
    data = copy.deepcopy(raw)
    data['links'][2]['inertia'] = [[0.1, 0, 0], [0, -0.1, 0], [0, 0, 0.1]]
    _expect(data, 'links[2].inertia', 'positive definite')


def test_inertia_violating_triangle_inequality(raw):
    data = copy.deepcopy(raw)
    data['links'][2]['inertia'] = [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.5]]
    _expect(data, 'links[2].inertia', 'triangle inequality')


def test_inertia_not_symmetric(raw):
    data = copy.deepcopy(raw)
    data['links'][0]['inertia'][0][1] = 0.01
    _expect(data, 'links[0].inertia', 'symmetric')


def test_limits_min_not_below_max(raw):
    data = copy.deepcopy(raw)
    data['joints'][3]['limits']['min'] = data['joints'][3]['limits']['max']
    _expect(data, 'joints[3].limits.min', 'must be below max')


def test_effort_ordering(raw):
    data = copy.deepcopy(raw)
    data['joints'][0]['limits']['effort_peak'] = 10.0
    _expect(data, 'joints[0].limits.effort', 'effort_continuous <= effort <= effort_peak')


def test_one_link_per_joint(raw):
    data = copy.deepcopy(raw)
    data['links'].pop()
    _expect(data, 'links', 'one link per joint')


def test_duplicate_joint_name(raw):
    data = copy.deepcopy(raw)
    data['joints'][1]['name'] = 'joint_1'
    _expect(data, 'joints[1].name', 'duplicate')


def test_assumption_naming_a_missing_key(raw):
    data = copy.deepcopy(raw)
    data['assumptions']['joints.joint_9.drive.ratio'] = 'a reason that is long enough'
    _expect(data, 'assumptions.joints.joint_9.drive.ratio', 'not in the file')


def test_negative_friction(raw):
    data = copy.deepcopy(raw)
    data['joints'][4]['friction']['viscous_negative'] = -1.0
    _expect(data, 'joints[4].friction.viscous_negative', 'must not be negative')


def test_brake_must_be_boolean(raw):
    data = copy.deepcopy(raw)
    data['joints'][0]['drive']['brake'] = 'yes'
    _expect(data, 'joints[0].drive.brake', 'true or false')


def test_file_errors_name_the_file(tmp_path):
    missing = tmp_path / 'nope.yaml'
    with pytest.raises(DescriptionError, match=re.escape(f'{missing}: <file>: cannot be read')):
        load_description(missing)
    broken = tmp_path / 'broken.yaml'
    broken.write_text('joints: [\n')
    with pytest.raises(DescriptionError, match='is not valid YAML'):
        load_description(broken)
    empty = tmp_path / 'empty.yaml'
    empty.write_text('')
    with pytest.raises(DescriptionError, match='must be a mapping'):
        load_description(empty)


def test_a_modified_file_loads_from_disk(tmp_path, raw):
    data = copy.deepcopy(raw)
    data['links'][5]['mass'] = 6.0
    path = tmp_path / 'heavier.yaml'
    path.write_text(yaml.safe_dump(data))
    assert load_description(path).links[5].mass == 6.0


@pytest.mark.parametrize('where, name, fragment', [
    (('links', 2), 'base_link', 'reserved'),
    (('links', 2), 'axis_3', 'reserved'),
    (('joints', 0), 'joint_1_fixed', 'reserved'),
    (('joints', 0), 'joint "1"', 'not a valid name'),
])
def test_names_that_would_break_the_urdf(raw, where, name, fragment):
    data = copy.deepcopy(raw)
    data[where[0]][where[1]]['name'] = name
    _expect(data, f'{where[0]}[{where[1]}].name', fragment)


def test_limits_in_degrees_by_mistake(raw):
    data = copy.deepcopy(raw)
    data['joints'][0]['limits'].update(min=-78, max=258)
    _expect(data, 'joints[0].limits.max', 'not degrees')


def test_schema_version_must_be_the_integer(raw):
    data = copy.deepcopy(raw)
    data['schema_version'] = 2
    _expect(data, 'schema_version', 'must be 1')


def test_the_control_section_and_its_figures_are_required(raw):     # no robot figures in code
    def without(*path):
        data = copy.deepcopy(raw)
        node = data
        for part in path[:-1]:
            node = node[part]
        del node[path[-1]]
        prefix = '.'.join(path)
        data['assumptions'] = {k: v for k, v in data['assumptions'].items()
                               if not k.startswith(prefix)}
        return data
    _expect(without('control'), 'control', 'missing')
    for key in ('response_time', 'natural_frequency', 'pid_response_time', 'integral_limit',
                'max_data_age', 'rate', 'hand_tuned'):
        _expect(without('control', key), f'control.{key}', 'missing')


def test_the_seed_results_file_holds_the_reference_figures():       # 001 tables 9.1, 10.3
    from umis_control.analysis import SEED, load_seed_results
    assert SEED == load_seed_results()
    assert SEED['table_9_1'] == {'response_time': 1.07e-3, 'hand_tuned': 1.19e-4}
    assert SEED['table_10_3']['computed_torque'][3] == 0.0245
    assert SEED['table_10_1']['initial'] == [2.9677, 2.0966, -1.0120, -0.2599, 2.6127, 1.7645]


# --- a file handed to us by anyone: read within bounds -------------------------------------
@pytest.mark.parametrize('content, words', [
    ('a: ' + '[' * 2000 + ']' * 2000 + '\n', 'nested more than 64 levels deep'),
    ('name: x\nname: y\n', "key 'name' is given twice (lines 1 and 2)"),
    ('a: [1, 2\n', 'is not valid YAML'),
    (b'\xff\xfe bad', 'is not UTF-8 text'),
    ('x' * (1 << 20 + 1), 'more than 1048576'),
])
def test_a_hostile_description_file_is_refused_with_the_reason(tmp_path, content, words):
    path = tmp_path / 'bad.yaml'
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    with pytest.raises(DescriptionError, match=re.escape(words)):
        load_description(path)


def test_a_device_or_a_directory_is_not_read(tmp_path):
    for path, words in (('/dev/zero', 'is not a regular file'), (tmp_path, 'is not a regular file'),
                        (tmp_path / 'none.yaml', 'cannot be read')):
        with pytest.raises(DescriptionError, match=words):
            load_description(path)


def test_a_duplicate_key_deep_in_the_shipped_file_is_found(tmp_path):
    text = default_description_path().read_text()
    assert load_description(default_description_path())       # the shipped file: no duplicate
    doubled = text.replace('joints:', 'joints:', 1) + '\njoints: []\n'
    path = tmp_path / 'umis.yaml'
    path.write_text(doubled)
    with pytest.raises(DescriptionError, match="key 'joints' is given twice"):
        load_description(path)


def test_merge_keys_may_be_overridden_but_not_repeated(tmp_path):
    from umis_control.model.yaml_file import YamlFileError, load_yaml_file
    path = tmp_path / 'merge.yaml'
    path.write_text('base: &b {x: 1, y: 2}\nother:\n  <<: *b\n  y: 3\n')
    assert load_yaml_file(path) == {'base': {'x': 1, 'y': 2}, 'other': {'x': 1, 'y': 3}}
    path.write_text('base: &b {x: 1}\nother:\n  <<: *b\n  y: 3\n  y: 4\n')
    with pytest.raises(YamlFileError, match="key 'y' is given twice"):
        load_yaml_file(path)
