"""`umis up --config config/enp.yaml --move NAME` on the whole graph (boards, controller with
computed torque on the ENP model, trajectory node, the plant with its loop closed, recorder):
the move succeeds, and the recording's plant joint states (read with Foxglove's mcap_ros2, not
our reader) follow the move, the loop's passive angle inside its stop."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from umis_control.control.supervisor import Tolerances
from umis_control.model import load_description, tool_pose
from umis_control.model.coupled_chain import serial_coordinates
from umis_control.model.robot import RobotModel
from umis_control.trajectory import plan_named_move

pytestmark = pytest.mark.graph       # starts ROS processes

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENP = os.path.join(ROOT, 'config', 'enp.yaml')


def _plant_states(path):
    from mcap_ros2.reader import read_ros2_messages
    t, q = [], []
    for m in read_ros2_messages(path, topics=['/umis/plant/joint_states']):
        s = m.ros_msg
        t.append(s.header.stamp.sec + s.header.stamp.nanosec * 1e-9)
        q.append(tuple(s.position))
    return np.array(t), np.array(q)


def _umis_up(move: str, record: str, log_dir: str):
    """`umis up` as a user runs it: its own free domain, localhost-only discovery."""
    env = dict(os.environ)
    for k in ('ROS_DOMAIN_ID', 'UMIS_DOMAIN_ID', 'ROS_STATIC_PEERS'):
        env.pop(k, None)
    proc = subprocess.run([sys.executable, '-m', 'umis_control.cli', 'up', '--config', ENP,
                           '--move', move, '--record', record, '--log-dir', log_dir, '--json'],
                          env=env, capture_output=True, text=True, timeout=600)
    return proc.returncode, proc.stdout, proc.stderr


@pytest.mark.parametrize('name', ['line', 'joint_sweep'])
def test_umis_up_runs_an_enp_move_on_the_whole_graph(tmp_path, name):
    record = str(tmp_path / f'{name}.mcap')
    code, out, err = _umis_up(name, record, str(tmp_path / 'logs'))
    assert code == 0, err[-3000:]
    result = json.loads(out)
    assert result['state'] == 'succeeded' and result['law'] == 'computed_torque', result
    assert result['recorder']['missing'] == 0

    d = load_description(ENP)
    model = RobotModel.from_description(d)
    move = d.move(name)
    period = 1.0 / d.control.rate
    trajectory = plan_named_move(model, move, move.start, period)
    tolerances = Tolerances.from_settings(d.control)
    t, q = _plant_states(record)
    assert np.allclose(q[0], move.start, atol=1e-9)                  # where `up` put the plant
    # during the move: the plant's joints on the planned samples (measured 1.2e-3 rad on the
    # line's axis 6, as the in-process loop)
    start = result['start_time']
    during = (t >= start) & (t <= start + trajectory.duration)
    index = np.clip(np.round((t[during] - start) / period).astype(int), 0, len(trajectory) - 1)
    error = np.abs(q[during] - trajectory.positions[index])
    assert np.all(error.max(axis=0) < tolerances.path / 10), error.max(axis=0)
    # the end: on the target (measured 5e-5 rad)
    final = q[-1]
    assert np.all(np.abs(final - trajectory.positions[-1]) < tolerances.goal / 10)
    if name == 'joint_sweep':
        assert np.allclose(final, move.targets[-1], atol=tolerances.goal[0] / 10)
    else:                       # the tool where the line ends
        moved = tool_pose(model, final)[:3, 3] - tool_pose(model, np.array(move.start))[:3, 3]
        assert np.allclose(moved, move.targets[-1], atol=1e-3)
    # the parallelogram's passive elbow, alpha = theta_3 - theta_2, inside its stop throughout
    alpha = serial_coordinates(model, q.T)[2]
    stop = d.kinematics.passive_limits[0]
    assert stop.min < alpha.min() and alpha.max() < stop.max
    assert np.all(q >= model.lower_limits) and np.all(q <= model.upper_limits)
    # the launcher's tables (from the recording) say the same
    assert max(result['tables']['max_joint_error']) < tolerances.path[0] / 10
    assert result['true_deviation']['norm'] < 1e-3
