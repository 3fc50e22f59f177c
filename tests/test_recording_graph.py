"""Recordings of the live graph: complete, readable by ROS tools, crash-safe, replayable,
and the analysis tables equal to what the recorded signals say."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import ros_test_env
from umis_control.cli import main as umis_main
from umis_control.launcher import Graph, GraphOptions, Monitor
from umis_control.model import forward_kinematics, load_description, load_model
from umis_msgs_py import names as topics
from umis_msgs_py.bag.reader import Recording
from umis_msgs_py.bag.schema import type_hash

pytestmark = pytest.mark.graph       # starts ROS processes

START = load_description().move('reference').start
BIN = os.path.dirname(sys.executable)
PERIOD_NS = 2_500_000


@pytest.fixture(scope='module')
def ros_env():
    env = ros_test_env()
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    yield env
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture(scope='module')
def recorded_run(ros_env, tmp_path_factory):
    """The reference move on the graph with the recorder, and what the monitor received."""
    path = str(tmp_path_factory.mktemp('rec') / 'reference.mcap')
    graph = Graph(GraphOptions(initial_positions=START, record=path), ros_env)
    graph.start()
    monitor = None
    try:
        monitor = Monitor('test_monitor')
        monitor.wait_for_graph(graph, timeout=90)
        rec = monitor.run_goal(lambda: monitor.send_named('reference'), 'reference', graph, settle=0.3)
    finally:
        if monitor is not None:
            monitor.close()
        graph.stop()
    assert rec.state == 'succeeded', rec.reason
    return {'path': path, 'record': rec, 'counts': graph.recorder_counts()}


def _stamp(m):
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


def test_both_ros_readers_decode_every_message(recorded_run):
    from pathlib import Path

    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader
    path = recorded_run['path']
    with Recording(path) as rec:
        expected = {t: i.message_count for t, i in rec.topics.items()}
        total = rec.message_count
    assert total == recorded_run['counts']['written'] == recorded_run['counts']['received'] > 20000
    counts = {}
    for m in read_ros2_messages(path):
        assert m.ros_msg is not None
        counts[m.channel.topic] = counts.get(m.channel.topic, 0) + 1
    assert counts == {t: n for t, n in expected.items() if n}
    counts = {}
    with AnyReader([Path(path)]) as reader:
        for con, _, raw in reader.messages():
            reader.deserialize(raw, con.msgtype)
            counts[con.topic] = counts.get(con.topic, 0) + 1
    assert counts == {t: n for t, n in expected.items() if n}


def test_nothing_dropped_and_equal_to_what_was_published(recorded_run):
    from mcap_ros2.reader import read_ros2_messages
    by_topic = {}
    for m in read_ros2_messages(recorded_run['path'], topics=[
            topics.CONTROLLER_JOINT_STATES, topics.CONTROLLER_TRACKING_ERROR, topics.PLANT_JOINT_STATES,
            topics.BOARDS_STATE, topics.EFFORT_COMMAND]):
        by_topic.setdefault(m.channel.topic, {})[_stamp(m.ros_msg)] = m.ros_msg
    for topic, msgs in by_topic.items():
        stamps = np.array(sorted(msgs))
        # one message per controller cycle, none missing from the first to the last
        assert np.all(np.diff(stamps) == PERIOD_NS), topic
    rec = recorded_run['record']
    measured = by_topic[topics.CONTROLLER_JOINT_STATES]
    error = by_topic[topics.CONTROLLER_TRACKING_ERROR]
    true = by_topic[topics.PLANT_JOINT_STATES]
    for k, t in enumerate(np.round(rec.times * 1e9).astype(np.int64)):
        assert np.array_equal(measured[t].position, rec.q_measured[k])
        assert np.array_equal(measured[t].effort, rec.effort[k])
        assert np.array_equal(error[t].position, rec.error[k])
        assert np.array_equal(true[t].position, rec.q_true[k])
    assert len(rec.times) > 1600


def test_channels_carry_the_publishers_qos_and_type_hashes(recorded_run):
    with Recording(recorded_run['path']) as rec:
        for topic, info in rec.topics.items():
            if info.message_count == 0:
                continue
            assert info.qos, topic
            assert all(len(p) == 9 for p in info.qos)
            assert info.type_hash == type_hash(info.type_name), topic
        # DDS discovery carries reliability and durability, not the history depth (0, as rosbag2)
        status = rec.topics[topics.CONTROLLER_STATUS].qos[0]
        assert (status['durability'], status['reliability']) == ('transient_local', 'reliable')
        observed = rec.topics[topics.CONTROLLER_JOINT_STATES].qos[0]
        assert (observed['durability'], observed['reliability']) == ('volatile', 'reliable')
        assert rec.profile == 'ros2'
        # log time is sim time: the recording spans the run's sim seconds, not the epoch
        assert rec.start_ns < 10**9 and 4.0 < rec.duration < 30.0


def test_analysis_tables_equal_values_computed_from_the_recorded_signals(recorded_run, capsys):
    from mcap_ros2.reader import read_ros2_messages
    assert umis_main(['analyze', recorded_run['path'], '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    move = out['moves'][0]
    assert move['state'] == 'succeeded'
    t0, t1 = move['start_time'], move['start_time'] + move['duration']
    err, meas, ref = {}, {}, {}
    for m in read_ros2_messages(recorded_run['path'], topics=[
            topics.CONTROLLER_TRACKING_ERROR, topics.CONTROLLER_JOINT_STATES, topics.REFERENCE_TOOL_POSE]):
        target = {topics.CONTROLLER_TRACKING_ERROR: err, topics.CONTROLLER_JOINT_STATES: meas,
                  topics.REFERENCE_TOOL_POSE: ref}[m.channel.topic]
        target[_stamp(m.ros_msg) * 1e-9] = m.ros_msg
    inside = sorted(t for t in err if t0 - 1e-9 <= t <= t1 + 1e-9)
    e = np.array([err[t].position for t in inside])
    last = max(err)
    tables = move['tables']
    assert np.allclose(tables['max_joint_error'], np.abs(e).max(axis=0), rtol=0, atol=1e-15)   # table 10.3
    assert np.allclose(tables['steady_state_error'], err[last].position, atol=1e-15)           # table 10.1
    q0 = np.array(meas[inside[0]].position) + np.array(err[inside[0]].position)
    assert np.allclose(tables['initial'], q0, atol=1e-12)
    model = load_model()
    dev = np.array([forward_kinematics(model, np.array(meas[t].position))[-1][:3, 3]
                    - [ref[t].pose.position.x, ref[t].pose.position.y, ref[t].pose.position.z]
                    for t in inside if t in ref])
    for j, c in enumerate('xyz'):                                                              # table 10.4
        assert tables['max_tool_error'][c] == pytest.approx(np.abs(dev[:, j]).max(), rel=1e-9, abs=1e-12)
    assert tables['max_joint_error'][5] > tables['max_joint_error'][0] > 0


def test_plots_export_and_comparison(recorded_run, tmp_path, capsys):
    plots = tmp_path / 'plots'
    assert umis_main(['analyze', recorded_run['path'], '--plots', str(plots)]) == 0
    names = sorted(os.listdir(plots))
    assert names == sorted([f'axis_{i}.png' for i in range(1, 7)] +
                           ['path_3d.png', 'tool_orientation.png', 'tool_position.png'])
    for n in names:
        data = (plots / n).read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 10_000
    before = (plots / 'axis_1.png').read_bytes()
    assert umis_main(['analyze', recorded_run['path'], '--plots', str(plots)]) == 2
    assert 'holds PNG files already' in capsys.readouterr().err
    assert (plots / 'axis_1.png').read_bytes() == before
    csv_path = tmp_path / 'signals.csv'
    assert umis_main(['export', recorded_run['path'], '-o', str(csv_path),
                      '--signals', 'position,error,true_position']) == 0
    rows = np.genfromtxt(csv_path, delimiter=',', names=True)
    rec = recorded_run['record']
    sel = np.isin(np.round(rows['time'] * 1e9).astype(np.int64), np.round(rec.times * 1e9).astype(np.int64))
    assert sel.sum() == len(rec.times)
    assert np.allclose(rows['position_joint_4'][sel], rec.q_measured[:, 3], rtol=1e-8, atol=1e-12)
    assert np.allclose(rows['true_position_joint_2'][sel], rec.q_true[:, 1], rtol=1e-8, atol=1e-12)
    capsys.readouterr()
    assert umis_main(['analyze', recorded_run['path'], recorded_run['path'], '--labels', 'CT', 'again']) == 0
    out = capsys.readouterr().out
    assert 'Comparison, first analysable move of each: CT | again' in out
    assert 'Table 10.2 steady-state tool error' in out


def test_replay_republishes_a_window_on_sim_time_with_the_recorded_qos(recorded_run, ros_env, tmp_path):
    out = str(tmp_path / 'replayed.mcap')
    picked = [topics.CONTROLLER_JOINT_STATES, topics.TRAJECTORY_STATUS]
    with Recording(recorded_run['path']) as src:          # a window around the move's start
        accepted = [t for t, m in src.decoded(topics.TRAJECTORY_STATUS)
                    if m['status'][0]['values'][0]['value'] == 'accepted'][0]
        start = max(0.0, (accepted - src.start_ns) * 1e-9 - 0.5)
    end = start + 2.5
    log = open(tmp_path / 'log.txt', 'w')
    recorder = subprocess.Popen([os.path.join(BIN, 'umis'), 'record', '-o', out, '--topics',
                                 topics.CLOCK, *picked], env=ros_env, stdout=log, stderr=subprocess.STDOUT)
    try:
        time.sleep(1.0)
        replay = subprocess.run([os.path.join(BIN, 'umis'), 'replay', recorded_run['path'], '--rate', '4',
                                 '--topics', *picked, '--start', f'{start:.4f}', '--end', f'{end:.4f}', '--wait-subscribers', '--delay', '2.0'],
                                env=ros_env, capture_output=True, text=True, timeout=120)
        assert replay.returncode == 0, replay.stderr
        time.sleep(0.5)
    finally:
        recorder.send_signal(signal.SIGTERM)          # SIGTERM finishes the file too
        try:
            recorder.wait(timeout=20)
        except subprocess.TimeoutExpired:
            recorder.kill()
            recorder.wait()
        log.close()
    assert recorder.returncode == 0, (tmp_path / 'log.txt').read_text()[-2000:]
    with Recording(recorded_run['path']) as src:
        t0 = src.start_ns + int(float(f'{start:.4f}') * 1e9)
        t1 = src.start_ns + int(float(f'{end:.4f}') * 1e9)
        src_dec = src.decoder(topics.CONTROLLER_JOINT_STATES)
        original = sorted((t, tuple(src_dec.decode(d)['position']))
                          for _, t, _, d in src.messages([topics.CONTROLLER_JOINT_STATES], t0, t1 + 1))
        n_status = sum(1 for _ in src.messages([topics.TRAJECTORY_STATUS], t0, t1 + 1))
    assert 'published' in replay.stderr and 'topics' in replay.stderr
    with Recording(out) as got:
        assert got.topics[topics.CONTROLLER_JOINT_STATES].message_count == len(original) > 500
        assert got.topics[topics.TRAJECTORY_STATUS].message_count == n_status >= 1
        assert got.topics[topics.TRAJECTORY_STATUS].qos[0]['durability'] == 'transient_local'
        dec = got.decoder(topics.CONTROLLER_JOINT_STATES)
        replayed = sorted((t, tuple(dec.decode(d)['position']))
                          for _, t, _, d in got.messages([topics.CONTROLLER_JOINT_STATES]))
        # replayed on the recording's sim time (/clock from the log times): same times, same content
        assert replayed == original
        assert got.start_ns >= t0 - PERIOD_NS and got.end_ns <= t1


def test_sigkill_loses_at_most_the_last_second_and_recover_saves_the_rest(ros_env, tmp_path, capsys, monkeypatch):
    # last in the file and on a domain of its own: a SIGKILLed participant may leave Fast DDS
    # shared-memory ports behind, which must not disturb the discovery of later tests
    env = ros_test_env()
    monkeypatch.setenv('ROS_DOMAIN_ID', env['ROS_DOMAIN_ID'])        # the monitor, in this process
    path = str(tmp_path / 'killed.mcap')
    graph = Graph(GraphOptions(initial_positions=START, record=path), env)
    monitor = None
    with capsys.disabled():            # the executor's faulthandler needs the real stderr
        graph.start()
        try:
            monitor = Monitor('test_monitor_kill', record_signals=False)
            monitor.wait_for_graph(graph, timeout=90)
            monitor.send_named('reference')
            t_goal = monitor.last_measured_time
            monitor.spin_until(lambda: monitor.last_measured_time >= t_goal + 2.5, 60, graph, 'sim time')
            kill_sim_time = monitor.last_measured_time
            graph.procs['recorder'].send_signal(signal.SIGKILL)
            graph.procs['recorder'].wait(timeout=10)
            monitor.spin(0.3)
        finally:
            if monitor is not None:
                monitor.close()
            graph.stop()
    assert umis_main(['analyze', path]) == 2
    assert 'umis recover' in capsys.readouterr().err
    assert umis_main(['recover', path, '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    assert report['messages'] > 5000 and not report['complete']
    with Recording(report['output']) as rec:
        assert rec.message_count == report['messages']
        last_clock = max(t for _, t, _, _ in rec.messages([topics.CLOCK]))
        assert last_clock * 1e-9 >= kill_sim_time - 1.0          # at most the last second lost
        assert topics.CONTROLLER_JOINT_STATES in rec.topics
    # the recovered file is a run like any other: the analysis reads it
    assert umis_main(['analyze', report['output'], '--json']) == 0
    moves = json.loads(capsys.readouterr().out)['moves']
    assert moves[0]['state'] == 'running'
