"""`umis up` on the live graph: the nodes' logs land in the folder it prints at start."""
import os
import re
import subprocess
import sys

import pytest

pytestmark = pytest.mark.graph       # starts ROS processes (own domain, localhost only)


def test_up_writes_every_nodes_log_into_the_printed_folder(tmp_path):
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / 'ros_log'))
    for k in ('ROS_DOMAIN_ID', 'UMIS_DOMAIN_ID'):
        env.pop(k, None)
    r = subprocess.run([sys.executable, '-m', 'umis_control.cli', 'up', '--no-record'], env=env, cwd=tmp_path, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    printed = re.search(r'^\[umis\] logs: (.+)$', r.stderr, re.M)
    assert printed, r.stderr
    log_dir = printed.group(1)
    assert os.path.dirname(log_dir) == str(tmp_path / 'ros_log')
    assert f'logs: {log_dir}' in r.stdout                    # the summary names it again
    logs = sorted(os.listdir(log_dir))
    for node in ('plant', 'controller', 'trajectory'):
        assert f'{node}.log' in logs, logs
    assert any(name.startswith('joint_board') for name in logs), logs
    assert not list(tmp_path.glob('umis_run_*')) and not (tmp_path / 'recordings').exists()
