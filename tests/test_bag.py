"""The MCAP core without a graph: definitions, writer, CDR decoder, columns, splits, recover.

Messages are built with the ROS message classes and serialised by rclpy (the same CDR a
raw subscription delivers, for messages that do not end in an empty sequence); files are
read back by our reader and by the two independent readers rosbag2 users rely on.
"""
import os
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from umis_msgs_py.bag import RecordingError, qos
from umis_msgs_py.bag.cdr import Decoder
from umis_msgs_py.bag.reader import Recording
from umis_msgs_py.bag.recover import recover
from umis_msgs_py.bag.schema import SEPARATOR, message_definition, type_hash
from umis_msgs_py.bag.writer import RecordingWriter, split_name

JS = 'sensor_msgs/msg/JointState'
POSE = 'geometry_msgs/msg/PoseStamped'
DIAG = 'diagnostic_msgs/msg/DiagnosticArray'
TRAJ = 'trajectory_msgs/msg/JointTrajectory'
ARRAY = 'std_msgs/msg/Float64MultiArray'


def _joint_state(i, names=('joint_1', 'joint_2', 'joint_3')):
    from sensor_msgs.msg import JointState
    m = JointState(name=list(names))
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(i * 2_500_000, 1_000_000_000)
    m.header.frame_id = 'base_link'
    m.position = [0.1 * i, -0.2 * i, 1.0 + i][:len(names)]
    m.velocity = [1.0, 2.0, 3.0][:len(names)]
    m.effort = [float(i), 0.5, -0.5][:len(names)]
    return m


def _pose(i):
    from geometry_msgs.msg import PoseStamped
    m = PoseStamped()
    m.header.stamp.sec = i
    m.pose.position.x, m.pose.position.y, m.pose.position.z = 0.1 * i, 0.2, 0.3
    m.pose.orientation.w = 1.0
    return m


def _diag(i):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    return DiagnosticArray(status=[DiagnosticStatus(level=b'\x02', name=f'n{i}', message='m',
                                                    values=[KeyValue(key='state', value=f's{i}')])])


def _trajectory(i):
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    p = JointTrajectoryPoint(positions=[1.0, 2.0], velocities=[0.1, 0.2], accelerations=[0.0, 0.5],
                             effort=[1.0, 1.0])
    p.time_from_start.sec = i
    return JointTrajectory(joint_names=['a', 'b'], points=[p, p])


def _array(i):
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    m = Float64MultiArray(data=[float(i), 1.0, 2.0])
    m.layout.dim = [MultiArrayDimension(label='x', size=3, stride=3)]
    m.layout.data_offset = i
    return m


MAKERS = {JS: _joint_state, POSE: _pose, DIAG: _diag, TRAJ: _trajectory, ARRAY: _array}
TOPICS = {'/js': JS, '/pose': POSE, '/diag': DIAG, '/traj': TRAJ, '/array': ARRAY}
OFFERED = {'/diag': qos.profile(1, 20, 1, 1)}          # transient local, depth 20


def _write(path, n=200, **kw):
    w = RecordingWriter(str(path), **kw)
    chans = {}
    for topic, t in TOPICS.items():
        chans[topic] = w.add_channel(topic, t, message_definition(t),
                                     qos.dump_profiles([OFFERED.get(topic, qos.profile(1, 10, 1, 2))]),
                                     type_hash(t))
    sent = {t: [] for t in TOPICS}
    for i in range(n):
        for topic, t in TOPICS.items():
            msg = MAKERS[t](i)
            w.write(chans[topic], i * 2_500_000, i * 2_500_000, serialize_message(msg))
            sent[topic].append(msg)
    files = w.close({'umis_recorder': {'written': n * len(TOPICS)}})
    return files, sent


def test_definition_has_every_nested_type_once_in_rosbag2_form():
    text = message_definition(TRAJ)
    sections = text.split('\n' + SEPARATOR + '\n')
    heads = [s.splitlines()[0] for s in sections[1:]]
    assert sorted(heads) == sorted({'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time',
                                    'MSG: trajectory_msgs/JointTrajectoryPoint',
                                    'MSG: builtin_interfaces/Duration'})
    # the separator always stands on a line of its own (a glued one breaks both readers)
    assert all(line == SEPARATOR for line in text.splitlines() if '=' * 20 in line)
    assert text.count(SEPARATOR) == 4
    assert type_hash(JS).startswith('RIHS01_') and len(type_hash(JS)) == 7 + 64
    with pytest.raises(RecordingError, match='nosuch_msgs/msg/Thing'):
        message_definition('nosuch_msgs/msg/Thing')


def test_written_file_reads_back_in_both_independent_readers(tmp_path):
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader
    path = tmp_path / 'run.mcap'
    _, sent = _write(path)
    got = {t: [] for t in TOPICS}
    for m in read_ros2_messages(str(path)):
        got[m.channel.topic].append(m.ros_msg)
    assert {t: len(v) for t, v in got.items()} == {t: 200 for t in TOPICS}
    assert [list(m.position) for m in got['/js']] == [list(m.position) for m in sent['/js']]
    assert [m.status[0].values[0].value for m in got['/diag']] == [f's{i}' for i in range(200)]
    with AnyReader([Path(path)]) as reader:
        counts, qos_by_topic = {}, {}
        for con, _, raw in reader.messages():
            msg = reader.deserialize(raw, con.msgtype)
            counts[con.topic] = counts.get(con.topic, 0) + 1
            qos_by_topic[con.topic] = con.ext.offered_qos_profiles
            if con.topic == '/traj':
                assert list(msg.points[1].accelerations) == [0.0, 0.5]
        assert counts == {t: 200 for t in TOPICS}
        assert qos_by_topic['/diag'][0].durability.name == 'TRANSIENT_LOCAL'
        assert qos_by_topic['/diag'][0].depth == 20
        assert {c.msgtype for c in reader.connections} == set(TOPICS.values())
    with Recording(str(path)) as rec:
        assert rec.profile == 'ros2'
        assert all(info.type_hash == type_hash(info.type_name) for info in rec.topics.values())
        assert rec.metadata['umis_recorder'] == {'written': '1000'}


def test_decoder_agrees_with_rclpy_on_every_type(tmp_path):
    for t, make in MAKERS.items():
        dec = Decoder(t, message_definition(t))
        for i in (0, 7):
            msg = make(i)
            ours = dec.decode(serialize_message(msg))
            theirs = deserialize_message(serialize_message(msg), type(msg))
            if t == JS:
                assert ours['name'] == list(theirs.name)
                assert np.array_equal(ours['position'], theirs.position)
                assert ours['header']['frame_id'] == theirs.header.frame_id
            elif t == POSE:
                assert ours['pose']['position']['x'] == theirs.pose.position.x
                assert ours['header']['stamp']['sec'] == theirs.header.stamp.sec
            elif t == DIAG:
                assert ours['status'][0]['level'] == 2
                assert ours['status'][0]['values'][0] == {'key': 'state', 'value': f's{i}'}
            elif t == TRAJ:
                assert ours['joint_names'] == ['a', 'b']
                assert np.array_equal(ours['points'][1]['accelerations'], theirs.points[1].accelerations)
                assert ours['points'][0]['time_from_start']['sec'] == i
            else:
                assert ours['layout']['data_offset'] == i
                assert np.array_equal(ours['data'], theirs.data)


def test_columns_equal_one_by_one_decoding_with_changing_layout(tmp_path):
    path = tmp_path / 'cols.mcap'
    w = RecordingWriter(str(path), chunk_size=4096)       # many chunks
    ch = w.add_channel('/js', JS, message_definition(JS), qos.dump_profiles([qos.profile(1, 10, 1, 2)]))
    sent = []
    for i in range(500):
        names = ('joint_1', 'joint_2', 'joint_3') if i % 7 else ('j1', 'j2', 'j3')   # other layout
        if i % 50 == 0:
            names = ('a', 'b')                                                          # other length
        msg = _joint_state(i, names)
        sent.append(msg)
        w.write(ch, 1000 * i, 1000 * i, serialize_message(msg))
    w.close()
    with Recording(str(path)) as rec:
        assert len(rec.summary.chunk_indexes) > 10
        with pytest.raises(RecordingError, match='changes size'):
            rec.columns(['/js'])
    # same-size messages with another string layout decode one by one, into the same columns
    path2 = tmp_path / 'cols2.mcap'
    w = RecordingWriter(str(path2), chunk_size=4096)
    ch = w.add_channel('/js', JS, message_definition(JS), '')
    for i in range(300):
        names = ('joint_1', 'joint_2', 'joint_3') if i % 7 else ('jx', 'joint_22', 'joint_3')
        w.write(ch, 1000 * i, 1000 * i, serialize_message(_joint_state(i, names)))
    w.close()
    with Recording(str(path2)) as rec:
        cols = rec.columns(['/js'])['/js']
    expect = np.array([_joint_state(i).position for i in range(300)])
    assert np.array_equal(cols['position'], expect)
    assert np.array_equal(cols['log_time'], 1000 * np.arange(300))
    assert np.array_equal(cols['header.stamp.nanosec'], [(i * 2_500_000) % 10**9 for i in range(300)])


def test_split_by_duration_and_by_size(tmp_path):
    files, _ = _write(tmp_path / 'd.mcap', n=400, split_duration=0.25)   # 1 s of log time
    assert files == [split_name(str(tmp_path / 'd.mcap'), i) for i in range(4)]
    total = 0
    for f in files:
        with Recording(f) as rec:
            assert set(rec.topics) == set(TOPICS)
            assert rec.duration < 0.25
            total += rec.message_count
    assert total == 400 * len(TOPICS)
    files, _ = _write(tmp_path / 's.mcap', n=2000, split_size=40_000, chunk_size=8192)
    assert len(files) >= 3
    assert sum(Recording(f).message_count for f in files) == 2000 * len(TOPICS)


def test_writer_refuses_to_overwrite(tmp_path):
    p = tmp_path / 'x.mcap'
    p.write_bytes(b'keep me')
    with pytest.raises(RecordingError, match='exists already'):
        RecordingWriter(str(p))
    assert p.read_bytes() == b'keep me'


def test_not_mcap_and_truncated_files_are_refused_with_the_reason(tmp_path):
    text = tmp_path / 'notes.mcap'
    text.write_text('hello')
    with pytest.raises(RecordingError, match='not an MCAP file'):
        Recording(str(text))
    with pytest.raises(RecordingError, match='no such file'):
        Recording(str(tmp_path / 'missing.mcap'))
    path = tmp_path / 'full.mcap'
    _write(path, n=300, chunk_size=16384)
    data = path.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:int(len(data) * 0.6)])
    with pytest.raises(RecordingError, match='truncated.*umis recover'):
        Recording(str(cut))


def test_recover_saves_every_complete_chunk_and_never_overwrites(tmp_path):
    path = tmp_path / 'full.mcap'
    _write(path, n=300, chunk_size=16384)
    data = path.read_bytes()
    with Recording(str(path)) as rec:
        chunks = sorted(rec.summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    # cut in the middle of the 4th chunk: the first three survive
    c = chunks[3]
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:c.chunk_start_offset + c.chunk_length // 2])
    before = cut.read_bytes()
    report = recover(str(cut))
    assert cut.read_bytes() == before
    assert report.output == str(tmp_path / 'cut.recovered.mcap')
    with Recording(report.output) as rec:
        assert rec.message_count == report.messages > 0
        assert set(rec.topics) == set(TOPICS)
        assert rec.topics['/diag'].qos[0]['durability'] == 'transient_local'
    # at least the first three chunks' messages (the 4th chunk's are lost with it)
    with Recording(str(path)) as full:
        first_three = sum(1 for _ in full.messages(end_ns=chunks[3].message_start_time))
    assert report.messages >= first_three
    assert report.messages < 300 * len(TOPICS)
    with pytest.raises(RecordingError, match='exists already'):
        recover(str(cut))
    assert os.path.getsize(report.output) > 0


def test_split_refuses_existing_parts(tmp_path):
    (tmp_path / 'run_3.mcap').write_bytes(b'old part')
    with pytest.raises(RecordingError, match='run_3.mcap: a split part exists'):
        RecordingWriter(str(tmp_path / 'run.mcap'), split_duration=1.0)
    assert (tmp_path / 'run_3.mcap').read_bytes() == b'old part'


def test_damaged_chunks_give_a_recording_error_not_a_crash(tmp_path):
    import random
    path = tmp_path / 'good.mcap'
    _write(path, n=200, chunk_size=8192)
    data = bytearray(path.read_bytes())
    with Recording(str(path)) as rec:
        chunks = sorted(rec.summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    rng = random.Random(5)
    outcomes = {'error': 0, 'read': 0}
    for k in range(60):
        c = chunks[k % len(chunks)]
        bad = bytearray(data)
        pos = rng.randrange(c.chunk_start_offset, c.chunk_start_offset + c.chunk_length + c.message_index_length)
        bad[pos] ^= 0xFF
        damaged = tmp_path / f'bad{k}.mcap'
        damaged.write_bytes(bytes(bad))
        try:
            with Recording(str(damaged)) as rec:
                rec.columns(['/js', '/pose'])
            outcomes['read'] += 1            # a flip in padding or in an unread field
        except RecordingError as exc:
            assert str(damaged) in str(exc)
            outcomes['error'] += 1
    assert outcomes["error"] > 15          # most flips are caught; none escapes as another error


def test_replay_window_is_rounded_to_the_nanosecond(tmp_path):
    from umis_sim.replay import plan_replay
    path = tmp_path / 'w.mcap'
    _write(path, n=2000)                                 # 5 s of log time
    with Recording(str(path)) as rec:
        plan = plan_replay(rec, ['/js'], 1.0, 2.01, 1.0)
        assert plan.end_ns - rec.start_ns == 2_010_000_000
        assert plan.start_ns - rec.start_ns == 1_000_000_000
