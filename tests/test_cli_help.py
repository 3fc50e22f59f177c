"""`umis --help`: every option states its default and choices; `umis ik` exit codes; where
`umis up` puts its logs. In process (the help text parsed as a user reads it)."""
import argparse
import json
import math
import os
import re

import numpy as np
import pytest

from umis_control.cli import build_parser, main
from umis_control.model import load_description, load_model, pose_from_xyz_euler, tool_pose

FLAGS = (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse._StoreConstAction,
         argparse._HelpAction, argparse._VersionAction, argparse._CountAction)


def _subparsers():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


def _help_blocks(text: str) -> dict:
    """The help text of each option or positional: {first line's invocation: whole block}."""
    blocks, current = {}, None
    for line in text.splitlines():
        m = re.match(r'^  (\S.*?)(?:\s{2,}|$)', line)
        if m and not line.startswith('   '):
            current = m.group(1)
            blocks[current] = line
        elif current is not None and line.startswith('   '):
            blocks[current] += ' ' + line.strip()
        else:
            current = None
    return {k: re.sub(r'\s+', ' ', v) for k, v in blocks.items()}


def _block_of(blocks: dict, action) -> str:
    key = action.option_strings[-1] if action.option_strings else None
    for invocation, block in blocks.items():
        names = [n.strip().split(' ')[0] for n in invocation.split(',')]
        if key is not None and key in names:
            return block[len('  ' + invocation):].strip()
        if key is None:
            metavar = getattr(action, 'usage_metavar', None) or action.metavar or action.dest
            metavar = ' '.join(metavar) if isinstance(metavar, tuple) else metavar
            if invocation == metavar:
                return block[len('  ' + invocation):].strip()
    raise AssertionError(f'{action.option_strings or action.dest}: not in the help text')


@pytest.mark.parametrize('command', sorted(_subparsers()))
def test_every_option_states_its_default_and_choices(command):
    p = _subparsers()[command]
    blocks = _help_blocks(p.format_help())
    for action in p._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        name = action.option_strings or action.dest
        block = _block_of(blocks, action)                    # the help text after the invocation
        assert block, f'{command} {name}: no help text'
        if action.choices is not None:
            for choice in action.choices:
                assert str(choice) in block or str(choice) in p.format_usage(), \
                    f'{command} {name}: choice {choice} not listed'
        if isinstance(action, FLAGS) or action.required:
            continue
        if action.option_strings or action.nargs in ('?', '*'):
            assert 'default' in block, f'{command} {name}: no default stated: {block!r}'
            if action.default not in (None, '', False) and not isinstance(action.default, list):
                assert f'default: {action.default}' in block or 'default' in block, name


def test_move_lists_the_moves_of_the_config():
    blocks = _help_blocks(_subparsers()['up'].format_help())
    block = next(b for k, b in blocks.items() if k.startswith('--move'))
    moves = [m.name for m in load_description().moves]
    assert len(moves) >= 2
    for name in moves:
        assert name in block, name
    assert 'default: reference' in block


def test_ik_usage_names_the_pose_once():
    usage = re.sub(r'\s+', ' ', _subparsers()['ik'].format_usage())
    assert usage.count('X Y Z PHI THETA PSI') == 1, usage
    assert usage.strip().endswith('X Y Z PHI THETA PSI'), usage
    assert 'X Y Z PHI THETA PSI position (m)' in re.sub(r'\s+', ' ', _subparsers()['ik'].format_help())


# a reachable pose (FK of a configuration) whose 8 IK solutions all break a joint limit
POSE_OUTSIDE_LIMITS = ('0.732', '0.501', '0.903', '-3.093', '0.685', '2.414')


def _inside(description, q) -> bool:
    """Independent of the IK's marks: DH angle = mechanical angle + dh_offset (table 2.2),
    inside [min, max] for some turn."""
    for joint, angle in zip(description.joints, q):
        lim = joint.limits
        mech = angle - lim.dh_offset
        if not any(lim.min - 1e-9 <= mech + 2 * math.pi * k <= lim.max + 1e-9 for k in (-2, -1, 0, 1, 2)):
            return False
    return True


def test_ik_exits_3_when_no_solution_is_inside_the_limits(capsys):
    code = main(['ik', *POSE_OUTSIDE_LIMITS, '--json'])
    out, err = capsys.readouterr()
    assert code == 3
    assert 'inside the joint limits' in err
    solutions = json.loads(out)['solutions']                 # listed all the same
    assert len(solutions) == 8
    model, description = load_model(), load_description()
    target = pose_from_xyz_euler(*map(float, POSE_OUTSIDE_LIMITS))
    for s in solutions:
        assert not s['within_limits'] and s['violated_joints']
        assert not _inside(description, s['joints'])
        assert np.allclose(tool_pose(model, np.array(s['joints'])), target, atol=1e-6)
    code = main(['ik', *POSE_OUTSIDE_LIMITS])
    out, err = capsys.readouterr()
    assert code == 3 and out.count('OUTSIDE') == 8


def test_ik_with_a_solution_inside_the_limits_exits_0(capsys):
    from conftest import JOINTS_3_91, POSE_3_90
    code = main(['ik', *map(str, POSE_3_90), '--json'])
    solutions = json.loads(capsys.readouterr()[0])['solutions']
    assert code == 0
    inside = [s for s in solutions if _inside(load_description(), s['joints'])]
    assert inside and np.allclose(inside[0]['joints'], JOINTS_3_91, atol=2e-4)


# ---- where `umis up` puts its logs

def test_log_root_follows_the_ros_variables(tmp_path):
    from umis_control.run import default_log_dir, log_root
    assert log_root({'ROS_LOG_DIR': str(tmp_path / 'a'), 'ROS_HOME': str(tmp_path / 'b')}) == str(tmp_path / 'a')
    assert log_root({'ROS_HOME': str(tmp_path / 'b')}) == str(tmp_path / 'b' / 'log')
    assert log_root({}) == os.path.expanduser('~/.ros/log')
    path = default_log_dir('up', {'ROS_LOG_DIR': str(tmp_path)})
    assert os.path.dirname(path) == str(tmp_path)
    assert re.fullmatch(rf'umis_up_\d{{8}}_\d{{6}}_{os.getpid()}', os.path.basename(path))


@pytest.fixture
def fake_run(monkeypatch):
    """`umis up` without the graph: the options it would start it with."""
    import umis_control.run as run
    seen = {}

    def run_move(options, move):
        seen['options'] = options
        return {'move': move, 'state': 'succeeded', 'reason': '', 'law': options.law,
                'gains': options.gains, 'real_time_factor': 1.0, 'logs': options.log_dir}

    monkeypatch.setattr(run, 'run_move', run_move)
    return seen


def test_up_logs_go_to_a_printed_folder_under_the_ros_log_dir(tmp_path, monkeypatch, capsys, fake_run):
    monkeypatch.setenv('ROS_LOG_DIR', str(tmp_path / 'ros_log'))
    code = main(['up', '--no-record'])
    out, err = capsys.readouterr()
    assert code == 0
    log_dir = fake_run['options'].log_dir
    assert os.path.dirname(log_dir) == str(tmp_path / 'ros_log') and os.path.isdir(log_dir)
    assert f'[umis] logs: {log_dir}' in err                  # at start
    assert f'logs: {log_dir}' in out                         # and in the summary


def test_up_log_dir_option(tmp_path, monkeypatch, capsys, fake_run):
    monkeypatch.setenv('ROS_LOG_DIR', str(tmp_path / 'unused'))
    monkeypatch.chdir(tmp_path)
    assert main(['up', '--no-record', '--log-dir', 'mine']) == 0
    assert fake_run['options'].log_dir == str(tmp_path / 'mine')
    assert f'[umis] logs: {tmp_path / "mine"}' in capsys.readouterr()[1]
    assert not (tmp_path / 'unused').exists()


def test_up_bad_input_makes_no_log_folder(tmp_path, monkeypatch, capsys, fake_run):
    monkeypatch.setenv('ROS_LOG_DIR', str(tmp_path / 'ros_log'))
    existing = tmp_path / 'taken.mcap'
    existing.write_bytes(b'')
    assert main(['up', '--record', str(existing)]) == 2
    assert main(['up', '--move', 'no_such_move']) == 2
    assert not (tmp_path / 'ros_log').exists() and 'options' not in fake_run


def test_demo_logs_go_to_a_printed_folder(tmp_path, monkeypatch, capsys):
    import umis_control.run as run
    seen = {}

    def demo(config, perturbation, seed, progress, record_dir, domain, network, log_dir, fidelity):
        seen['log_dir'], seen['fidelity'] = log_dir, fidelity
        raise run.GraphError('stopped here by the test')

    monkeypatch.setattr(run, 'demo', demo)
    monkeypatch.setenv('ROS_LOG_DIR', str(tmp_path / 'ros_log'))
    assert main(['demo', '--no-record']) == 4
    err = capsys.readouterr()[1]
    assert os.path.dirname(seen['log_dir']) == str(tmp_path / 'ros_log')
    assert os.path.basename(seen['log_dir']).startswith('umis_demo_')
    assert f'[umis] logs: {seen["log_dir"]}' in err
    assert seen['fidelity'] is None               # run.demo's default: the as_the_robot profile
    assert main(['demo', '--no-record', '--ideal']) == 4 and seen['fidelity'] == ''
    assert main(['demo', '--no-record', '--fidelity', 'as_the_robot']) == 4
    assert seen['fidelity'] == 'as_the_robot'
    seen.clear()
    assert main(['demo', '--no-record', '--fidelity', 'nope']) == 2 and not seen
    assert "no profile named 'nope'" in capsys.readouterr()[1]
    assert main(['demo', '--no-record', '--ideal', '--fidelity', 'as_the_robot']) == 2 and not seen


def test_demo_gives_each_run_its_own_log_folder(tmp_path, monkeypatch):
    import umis_control.run as run
    dirs = []

    def run_move(options, move, env=None):
        dirs.append(options.log_dir)
        return {'state': 'succeeded', 'reason': '', 'real_time_factor': 1.0, 'record': None}

    monkeypatch.setattr(run, 'run_move', run_move)
    run.demo(log_dir=str(tmp_path), progress=lambda m: None)
    assert dirs == [str(tmp_path / label) for label in
                    ('computed_torque', 'independent_pid', 'table_9_1_response_time',
                     'table_9_1_hand_tuned')]


def test_demo_runs_tables_10_on_the_profile_and_table_9_1_without(tmp_path, monkeypatch):
    import umis_control.run as run
    seen = {}

    def run_move(options, move, env=None):
        seen[options.law + ('' if options.friction else '_9_1')] = options.fidelity
        return {'state': 'succeeded', 'reason': '', 'real_time_factor': 1.0, 'record': None}

    monkeypatch.setattr(run, 'run_move', run_move)
    out = run.demo(progress=lambda m: None)
    assert seen == {'computed_torque': 'as_the_robot', 'independent_pid': 'as_the_robot',
                    'computed_torque_9_1': ''}
    assert out['conditions']['fidelity'] == 'as_the_robot'
    run.demo(progress=lambda m: None, fidelity='')
    assert seen['computed_torque'] == seen['independent_pid'] == ''


def test_faults_work_dir_is_printed_and_bad_names_make_nothing(tmp_path, monkeypatch, capsys):
    import umis_control.faults as faults
    seen = {}

    def run_catalogue(names, workdir, progress=None):
        seen['workdir'] = workdir
        return []

    monkeypatch.setattr(faults, 'run_catalogue', run_catalogue)
    monkeypatch.setenv('ROS_LOG_DIR', str(tmp_path / 'ros_log'))
    assert main(['faults', 'no_such_fault']) == 2
    assert 'unknown fault' in capsys.readouterr()[1] and not (tmp_path / 'ros_log').exists()
    assert main(['faults']) == 0
    assert os.path.basename(seen['workdir']).startswith('umis_faults_')
    assert os.path.dirname(seen['workdir']) == str(tmp_path / 'ros_log')
    assert f'[umis] logs: {seen["workdir"]}' in capsys.readouterr()[1]
