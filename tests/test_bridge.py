"""The Foxglove bridge's ROS-free part, in-process: topic -> channel mapping, log times, and
the foxglove-sdk server seen through a Foxglove WebSocket protocol client."""
import socket
import time

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from foxglove_ws_client import ClientThread
from umis_control.cli import main as umis_main
from umis_msgs_py import names as N
from umis_msgs_py.bag.schema import message_definition
from umis_sim.foxglove_bridge import (BridgeError, FoxgloveBridge, LogClock, channel_spec,
                                      check_topic_names, graph_topic_names)


def _joint_state(ns, k):
    from sensor_msgs.msg import JointState
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    m.header.frame_id = 'base_link'
    m.name = [f'joint_{i}' for i in range(1, 7)]
    m.position = [0.1 * k + i for i in range(6)]
    m.velocity = [-0.01 * k] * 6
    m.effort = [float(k)] * 6
    return m


def _clock(ns):
    from rosgraph_msgs.msg import Clock
    m = Clock()
    m.clock.sec, m.clock.nanosec = divmod(ns, 1_000_000_000)
    return serialize_message(m)


def test_channel_spec_is_the_full_ros2msg_definition_with_cdr():
    spec = channel_spec(N.CONTROLLER_JOINT_STATES, 'sensor_msgs/msg/JointState')
    assert (spec.schema_name, spec.schema_encoding, spec.message_encoding) == \
        ('sensor_msgs/msg/JointState', 'ros2msg', 'cdr')
    assert spec.schema == message_definition('sensor_msgs/msg/JointState')
    # the dependencies are in the text, after rosbag2's separator line
    assert '\n' + '=' * 80 + '\nMSG: std_msgs/Header\n' in spec.schema
    assert 'MSG: builtin_interfaces/Time' in spec.schema
    assert spec.stamped and spec.time_source == 'header stamp'
    assert channel_spec(N.CLOCK, 'rosgraph_msgs/msg/Clock').stamped          # Time first
    drive = channel_spec(N.BOARDS_DRIVE, 'std_msgs/msg/Float64MultiArray')
    assert not drive.stamped and drive.time_source == 'latest /clock'
    assert not channel_spec(N.NAMED_GOAL, 'std_msgs/msg/String').stamped


def test_unknown_type_names_the_topic_and_type():
    with pytest.raises(BridgeError, match=r'topic /x: message type nope_msgs/msg/Thing'):
        channel_spec('/x', 'nope_msgs/msg/Thing')
    with pytest.raises(BridgeError, match='/x'):
        channel_spec('/x', 'not a type')


def test_topic_names_are_checked():
    assert check_topic_names([N.CLOCK, '/umis/joint_board_3/state', N.CLOCK]) == \
        [N.CLOCK, '/umis/joint_board_3/state']
    assert N.CONTROLLER_TOOL_POSE in graph_topic_names() and N.BOARDS_DRIVE in graph_topic_names()
    with pytest.raises(BridgeError, match=r'topic /umis/controler/joint_states: unknown.*'
                                          r'did you mean /umis/controller/joint_states'):
        check_topic_names(['/umis/controler/joint_states'])
    with pytest.raises(BridgeError, match="'umis/plant/joint_states': not an absolute"):
        check_topic_names(['umis/plant/joint_states'])
    assert check_topic_names(['/other/topic'], present={'/other/topic'}) == ['/other/topic']


def test_log_time_is_the_stamp_else_the_latest_clock_else_wall():
    clock = LogClock(wall=lambda: 42)
    stamped = channel_spec(N.CONTROLLER_JOINT_STATES, 'sensor_msgs/msg/JointState')
    unstamped = channel_spec(N.BOARDS_DRIVE, 'std_msgs/msg/Float64MultiArray')
    from std_msgs.msg import Float64MultiArray
    drive = serialize_message(Float64MultiArray(data=[1.0, 2.0]))
    assert clock.log_time(unstamped, drive) == 42                 # no /clock yet: wall
    assert clock.on_clock(_clock(7_502_500_000)) == 7_502_500_000
    assert clock.log_time(unstamped, drive) == 7_502_500_000
    data = serialize_message(_joint_state(1_234_567_891, 3))
    assert clock.log_time(stamped, data) == 1_234_567_891         # not the clock's


def test_cli_rejects_a_relative_topic_and_a_bad_port(capsys):
    assert umis_main(['bridge', '--topics', 'umis/plant/joint_states']) == 2
    assert "'umis/plant/joint_states': not an absolute topic name" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        umis_main(['bridge', '--port', '70000'])
    assert exc.value.code == 2
    assert 'port 70000: must be in 0..65535' in capsys.readouterr().err


def test_busy_port_is_a_clear_error():
    s = socket.socket()
    s.bind(('127.0.0.1', 0))
    s.listen()
    try:
        port = s.getsockname()[1]
        with pytest.raises(BridgeError, match=f'port {port} on 127.0.0.1: already in use'):
            FoxgloveBridge(port=port)
    finally:
        s.close()


def test_server_advertises_and_streams_what_it_was_given():
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    events = []
    bridge = FoxgloveBridge(port=0, name='umis-test', on_change=lambda *e: events.append(e))
    try:
        js = channel_spec(N.CONTROLLER_JOINT_STATES, 'sensor_msgs/msg/JointState')
        drive = channel_spec(N.BOARDS_DRIVE, 'std_msgs/msg/Float64MultiArray')
        bridge.add(js)
        bridge.add(drive)
        assert bridge.forward(N.CONTROLLER_JOINT_STATES, b'\x00\x01\x00\x00') is None   # nobody
        client = ClientThread(bridge.url, [N.CONTROLLER_JOINT_STATES, N.BOARDS_DRIVE], 10.0)
        client.wait_subscribed(10.0)
        expected = {N.CONTROLLER_JOINT_STATES: 1, N.BOARDS_DRIVE: 1}
        deadline = time.monotonic() + 10      # the server takes the subscriptions one by one
        while bridge.subscriptions() != expected and time.monotonic() < deadline:
            time.sleep(0.02)
        assert bridge.subscriptions() == expected
        assert bridge.client_count() == 1
        sent = [_joint_state(1_000_000_000 + 2_500_000 * k, k) for k in range(20)]
        for k, m in enumerate(sent):
            bridge.on_clock(_clock(1_000_000_000 + 2_500_000 * k))
            assert bridge.forward(N.CONTROLLER_JOINT_STATES, serialize_message(m)) == \
                1_000_000_000 + 2_500_000 * k
            bridge.forward(N.BOARDS_DRIVE, serialize_message(Float64MultiArray(data=[float(k)])))
        deadline = time.monotonic() + 10
        while (len(client.session.samples[N.BOARDS_DRIVE]) < 20
               and time.monotonic() < deadline):
            time.sleep(0.02)
        session = client.stop()
    finally:
        bridge.stop()
    assert session.subprotocol == 'foxglove.sdk.v1'
    assert session.server_info['name'] == 'umis-test' and 'time' in session.server_info['capabilities']
    ch = session.channels[N.CONTROLLER_JOINT_STATES]
    assert (ch['encoding'], ch['schemaName'], ch['schemaEncoding']) == \
        ('cdr', 'sensor_msgs/msg/JointState', 'ros2msg')
    assert ch['schema'] == message_definition('sensor_msgs/msg/JointState')
    got = session.samples[N.CONTROLLER_JOINT_STATES]
    assert len(got) == 20
    for (log_time, payload), m in zip(got, sent):
        d = deserialize_message(payload, JointState)
        assert log_time == m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        assert (list(d.position), list(d.velocity), list(d.effort), list(d.name)) == \
            (list(m.position), list(m.velocity), list(m.effort), list(m.name))
    drives = session.samples[N.BOARDS_DRIVE]
    assert [deserialize_message(p, Float64MultiArray).data[0] for _, p in drives] == \
        [float(k) for k in range(20)]
    assert [t for t, _ in drives] == [1_000_000_000 + 2_500_000 * k for k in range(20)]
    # the server time follows /clock, at most every 10 ms of sim time
    assert session.times and session.times[0] == 1_000_000_000
    assert all(b - a >= 10_000_000 for a, b in zip(session.times, session.times[1:]))
    assert ('subscribed', N.CONTROLLER_JOINT_STATES, 1) in events
