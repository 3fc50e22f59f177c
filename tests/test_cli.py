"""The `umis` command: fk, ik, urdf and the demo, with JSON output and exit codes."""
import json
import subprocess
import sys

import pytest

from conftest import JOINTS_3_91, POSE_3_90
from umis_control.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_fk_json(capsys):
    code, out, _ = run(capsys, 'fk', *map(str, JOINTS_3_91), '--json')
    assert code == 0
    pose = json.loads(out)['tool_pose']
    assert [pose[k] for k in 'xyz'] == pytest.approx(POSE_3_90[:3], abs=1e-4)


def test_fk_degrees(capsys):
    import numpy as np
    code, out, _ = run(capsys, 'fk', *map(str, np.degrees(JOINTS_3_91)), '--degrees', '--json')
    assert code == 0
    assert json.loads(out)['tool_pose']['x'] == pytest.approx(POSE_3_90[0], abs=1e-4)


def test_ik_lists_every_solution_marked(capsys):
    code, out, _ = run(capsys, 'ik', *map(str, POSE_3_90), '--json')
    assert code == 0
    solutions = json.loads(out)['solutions']
    assert len(solutions) == 8
    assert [s['within_limits'] for s in solutions].count(True) == 1
    assert solutions[0]['joints'] == pytest.approx(list(JOINTS_3_91), abs=2e-4)
    code, out, _ = run(capsys, 'ik', *map(str, POSE_3_90))
    assert 'inside' in out and 'OUTSIDE' in out and 'limits: joint_' in out


def test_unreachable_pose_exits_3(capsys):
    code, _, err = run(capsys, 'ik', '3', '0', '0.5', '0', '0', '0')
    assert code == 3
    assert 'out of reach' in err


@pytest.mark.parametrize('argv, fragment', [
    (['fk', '1', '2', '3'], 'expected 6 joint values'),
    (['fk', '--config', '/nonexistent.yaml', '0', '0', '0', '0', '0', '0'], '/nonexistent.yaml'),
])
def test_bad_input_exits_2_with_a_message(capsys, argv, fragment):
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert fragment in err


def test_argument_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as info:
        main(['fk', '0', '0', '0', 'nan', '0', '0'])
    assert info.value.code == 2
    assert 'not a finite number' in capsys.readouterr().err


def test_bad_config_is_reported_with_file_and_key(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    from umis_control.model.description import default_description_path
    bad.write_text(default_description_path().read_text().replace('mass: 21.285', 'mass: -21.285'))
    code, _, err = run(capsys, 'fk', '--config', str(bad), *['0'] * 6)
    assert code == 2
    assert f'{bad}: links[0].mass: must be positive' in err


def test_urdf_written_and_loadable(tmp_path, capsys):
    import pybullet
    target = tmp_path / 'umis.urdf'
    code, out, _ = run(capsys, 'urdf', '-o', str(target), '--json')
    assert code == 0 and json.loads(out)['urdf'] == str(target)
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(target), useFixedBase=True, physicsClientId=client)
        assert pybullet.getNumJoints(body, physicsClientId=client) == 13
    finally:
        pybullet.disconnect(client)


def test_urdf_never_overwrites_a_file_unless_forced(tmp_path, capsys):
    precious = tmp_path / 'run.mcap'
    precious.write_bytes(b'a recording')
    code, _, err = run(capsys, 'urdf', '-o', str(precious))
    assert code == 2 and 'exists already, not overwriting' in err
    assert precious.read_bytes() == b'a recording'
    code, _, _ = run(capsys, 'urdf', '-o', str(precious), '--force')
    assert code == 0 and precious.read_bytes().startswith(b'<?xml')


def test_demo_json(capsys):
    code, out, _ = run(capsys, 'pose-report', '--json')
    assert code == 0
    report = json.loads(out)
    assert report['ik_of_3_90']['max_difference_to_seed'] < 2e-4


def test_console_script_runs():
    """The installed entry point, as a user types it."""
    out = subprocess.run([sys.executable, '-m', 'umis_control.cli', 'fk', *map(str, JOINTS_3_91)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert 'x = -0.589' in out.stdout


NOISY_NATIVE_LIBRARY = """
import os, sys
from umis_control import cli
command = cli._main
def noisy(argv):      # as Fast DDS's log does under load: a line on descriptor 1, behind Python
    os.write(1, b'RTPS_TRANSPORT_SHM Error: Failed init_port (native)\\n')
    code = command(argv)
    os.write(1, b'native line after the result\\n')
    return code
cli._main = noisy
sys.exit(cli.main(sys.argv[1:]))
"""


def test_json_on_stdout_is_the_result_alone_whatever_native_libraries_print():
    """CI once saw Fast DDS's SHM error ahead of `umis up --json`'s document: native output
    goes to stderr, stdout holds the result (a script's json.loads of it works)."""
    out = subprocess.run([sys.executable, '-c', NOISY_NATIVE_LIBRARY, 'fk', *map(str, JOINTS_3_91),
                          '--json'], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)['tool_pose']['x'] == pytest.approx(POSE_3_90[0], abs=1e-4)
    assert 'Failed init_port (native)' in out.stderr and 'native line after the result' in out.stderr


def test_up_refuses_an_unknown_move_before_starting_anything(capsys):
    code, _, err = run(capsys, 'up', '--move', 'no_such_move')
    assert code == 2 and 'no move named' in err and 'reference' in err
