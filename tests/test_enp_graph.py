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


def _serve_enp(tmp_path, *extra):
    """`umis up --serve --config enp.yaml` (its own free domain), until the graph holds."""
    import signal
    env = dict(os.environ)
    for k in ('ROS_DOMAIN_ID', 'UMIS_DOMAIN_ID', 'ROS_STATIC_PEERS', 'ROS_LOCALHOST_ONLY'):
        env.pop(k, None)
    from served_graph import start_served
    p, lines = start_served([sys.executable, '-m', 'umis_control.cli', 'up', '--serve', '--config',
                             ENP, '--move', 'line', '--log-dir', str(tmp_path / 'logs'), *extra], env)
    text = ''.join(lines)
    exports = [l for l in lines if l.strip().startswith('export ROS_DOMAIN_ID=')]
    assert exports, text
    for part in exports[0].split()[1:]:
        k, v = part.split('=')
        env[k] = v
    said = list(lines)

    def end():
        """Ctrl-C to the launcher's group; what it printed (all of it)."""
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGINT)
            try:
                said.append(p.communicate(timeout=90)[0] or '')
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=30)
        return ''.join(said)
    return p, env, end


def _cli(env, *args, timeout=300):
    r = subprocess.run([sys.executable, '-m', 'umis_control.cli', *args, '--config', ENP, '--json'],
                       env=env, capture_output=True, text=True, timeout=timeout)
    return r.returncode, (json.loads(r.stdout.strip().splitlines()[-1]) if r.stdout.strip() else {}), r.stderr


def test_the_operator_commands_drive_the_enp_arm_and_it_holds_under_gravity(tmp_path):
    import time
    p, env, end = _serve_enp(tmp_path)
    try:
        code, status, err = _cli(env, 'status')
        assert code == 0 and status['missing'] == [], (status, err[-2000:])
        code, first, err = _cli(env, 'pose')
        assert code == 0, err[-2000:]
        t0, q0 = first['time'], np.array(first['joints_measured'])
        while True:                     # 2 s of sim time holding (wall time: what lockstep takes)
            code, now, err = _cli(env, 'pose')
            if now['time'] >= t0 + 2.0:
                break
            time.sleep(0.5)
        assert np.abs(np.array(now['joints_measured']) - q0).max() < 1e-3, (first, now)
        code, result, err = _cli(env, 'move', 'line')
        assert code == 0 and result['state'] == 'succeeded', (result, err[-2000:])
        code, stopped, err = _cli(env, 'stop')
        assert code in (0, 1), err[-2000:]     # no move left to stop: said so, nothing moves
    finally:
        said = end()
    assert p.returncode == 0, said[-4000:]


def test_the_enp_line_with_the_exact_model_and_ideal_sensing_stays_on_the_line(tmp_path):
    """The live graph, no friction and ideal sensing (the controller's model is the plant's):
    the tool within 1e-5 m of the planned line (the recording's plant states, mcap_ros2)."""
    env = dict(os.environ)
    for k in ('ROS_DOMAIN_ID', 'UMIS_DOMAIN_ID', 'ROS_STATIC_PEERS'):
        env.pop(k, None)
    record = str(tmp_path / 'exact.mcap')
    proc = subprocess.run([sys.executable, '-m', 'umis_control.cli', 'up', '--config', ENP, '--move',
                           'line', '--no-friction', '--friction-compensation', 'none', '--ideal-sensing', '--record', record,
                           '--log-dir', str(tmp_path / 'logs'), '--json'],
                          env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout)
    d = load_description(ENP)
    model = RobotModel.from_description(d)
    move = d.move('line')
    period = 1.0 / d.control.rate
    trajectory = plan_named_move(model, move, move.start, period)
    t, q = _plant_states(record)
    start = result['start_time']
    during = (t >= start) & (t <= start + trajectory.duration)
    index = np.clip(np.round((t[during] - start) / period).astype(int), 0, len(trajectory) - 1)
    deviation = [np.linalg.norm(tool_pose(model, qk)[:3, 3] - tool_pose(model, trajectory.positions[k])[:3, 3])
                 for qk, k in zip(q[during], index)]
    assert max(deviation) < 1e-5, max(deviation)
