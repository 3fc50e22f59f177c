"""A `colcon build` install finds its own data (the description, the seed's figures).

The package is built with colcon from PyPI (the `test` extra: colcon-common-extensions) in a
temporary workspace, with this interpreter; the installed executables are then run from
another directory with only the environment `install/setup.bash` sets (no PYTHONPATH to the
source tree), and must load `install/umis/share/umis/config/umis.yaml`.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.graph          # slow: builds a workspace and starts processes

pytest.importorskip('colcon_core', reason="colcon from PyPI: pip install '.[test]'")

REPO = Path(__file__).resolve().parents[1]
SEED = yaml.safe_load((REPO / 'config' / 'umis_seed_results.yaml').read_text())['section_3_4']


def _clean_env(home: Path) -> dict:
    """What a user's fresh shell has: no PYTHONPATH into the source tree, no ROS set-up."""
    env = {'HOME': str(home), 'PATH': '/usr/bin:/bin', 'LANG': 'C.UTF-8'}
    return env


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    ws = tmp_path_factory.mktemp('colcon_ws')
    (ws / 'src').mkdir()
    (ws / 'src' / 'umis').symlink_to(REPO, target_is_directory=True)
    colcon = Path(sys.executable).parent / 'colcon'
    assert colcon.exists(), f'{colcon}: colcon is not installed beside {sys.executable}'
    env = dict(os.environ)
    env.pop('PYTHONPATH', None)
    build = subprocess.run([str(colcon), 'build', '--event-handlers', 'console_direct-'],
                           cwd=ws, env=env, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    return ws


def _installed(ws: Path, command: str, cwd: Path) -> subprocess.CompletedProcess:
    """Run ``command`` in bash after ``source install/setup.bash``, from ``cwd``."""
    script = f'source {ws}/install/setup.bash && cd {cwd} && {command}'
    return subprocess.run(['bash', '-c', script], env=_clean_env(cwd), capture_output=True,
                          text=True, timeout=300)


def test_the_install_holds_the_data_the_code_reads(workspace):
    share = workspace / 'install' / 'umis' / 'share'
    for relative in ('umis/config/umis.yaml', 'umis/config/enp.yaml',
                     'umis/config/umis_seed_results.yaml', 'umis/sweeps/table_9_1.yaml',
                     'umis/launch/umis.launch.py', 'umis/package.xml',
                     'ament_index/resource_index/packages/umis'):
        assert (share / relative).is_file(), relative
    site = list((workspace / 'install' / 'umis' / 'lib').glob('python3*/site-packages'))
    assert site and (site[0] / 'umis_msgs_py' / 'data' / 'fastdds_liveness.xml').is_file()
    for exe in ('umis', 'plant', 'joint_board', 'joint_boards', 'controller', 'trajectory',
                'recorder', 'replay'):
        assert (workspace / 'install' / 'umis' / 'lib' / 'umis' / exe).is_file(), exe


def test_installed_umis_fk_gives_the_seeds_pose(workspace, tmp_path):
    exe = workspace / 'install' / 'umis' / 'lib' / 'umis' / 'umis'
    joints = ' '.join(map(str, SEED['joints_3_91']))
    r = _installed(workspace, f'{exe} fk {joints} --json', tmp_path)
    assert r.returncode == 0, r.stderr
    pose = json.loads(r.stdout)['tool_pose']
    # (3.91) -> (3.90): the seed prints 3 decimals
    assert [pose[k] for k in ('x', 'y', 'z', 'phi', 'theta', 'psi')] == \
        pytest.approx(SEED['pose_3_90'], abs=6e-4)
    r = _installed(workspace, f'{exe} fk 0 0 0 0 0 0', tmp_path)
    assert r.returncode == 0, r.stderr
    assert 'tool point (m)' in r.stdout


def test_installed_code_loads_the_installed_description(workspace, tmp_path):
    install = workspace / 'install' / 'umis'
    r = _installed(workspace, f'{install}/lib/umis/umis pose-report', tmp_path)
    assert r.returncode == 0, r.stderr
    # the description and the seed's figures (config/umis_seed_results.yaml) from share/umis
    assert f'({install}/share/umis/config/umis.yaml)' in r.stdout
    assert f'{SEED["pose_3_90"][0]:+10.4f}' in r.stdout
    probe = ('import umis_control, umis_control.analysis.tables as t; '
             'from umis_control.model.description import default_description_path as d; '
             'print(umis_control.__file__); print(d()); print(t.seed_results_path())')
    r = _installed(workspace, f'{sys.executable} -c "{probe}"', tmp_path)
    assert r.returncode == 0, r.stderr
    code, description, seed = r.stdout.split()
    assert code.startswith(str(install / 'lib'))             # the installed code, not the source
    assert description == str(install / 'share' / 'umis' / 'config' / 'umis.yaml')
    assert seed == str(install / 'share' / 'umis' / 'config' / 'umis_seed_results.yaml')


def test_installed_umis_up_runs_the_whole_graph(workspace, tmp_path):
    """Every node executable of the install (started by `umis up` as `python -m`, with the
    environment of install/setup.bash) loads the installed description and runs the move."""
    install = workspace / 'install' / 'umis'
    r = _installed(workspace, f'ROS_LOG_DIR={tmp_path}/ros_log {install}/lib/umis/umis up '
                              '--no-record --json', tmp_path)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    result = json.loads(r.stdout)
    assert result['state'] == 'succeeded'
    logs = Path(result['logs'])
    assert logs.parent == tmp_path / 'ros_log'
    assert {'plant.log', 'controller.log', 'trajectory.log'} <= set(p.name for p in logs.iterdir())
    assert not (tmp_path / 'recordings').exists()
