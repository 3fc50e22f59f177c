"""The joint boards in the plant's process (`umis up --boards-with-plant`, `ros2 run umis
plant_with_boards`), on the live graph: the same data as the boards in their own process, bit
for bit, and the boards still the graph's nodes (their services, diagnostics and status)."""
import json
import os
import subprocess
import sys

import pytest

from test_operator_graph import START, HandStartedGraph, _json

pytestmark = pytest.mark.graph       # starts ROS processes

END_NS = int(round((0.5025 + 4.0 + 0.5) * 1e9))     # the gated start, the move, its settling


def _up(*args, timeout=400):
    r = subprocess.run([sys.executable, '-m', 'umis_control.cli', 'up', '--json', *args],
                       capture_output=True, text=True, timeout=timeout)
    return r.returncode, r.stdout, r.stderr


def _by_stamp(path, topic):
    """{stamp ns: values} of a topic, decoded by Foxglove's mcap_ros2 (not our reader). A stamp
    seen twice must carry the same values (a frame sent again repeats its report)."""
    from mcap_ros2.reader import read_ros2_messages
    out = {}
    for m in read_ros2_messages(path, topics=[topic]):
        s = m.ros_msg
        if hasattr(s, 'header'):
            t = s.header.stamp.sec * 10**9 + s.header.stamp.nanosec
            values = (tuple(s.position), tuple(s.velocity), tuple(s.effort))
        else:                                             # Float64MultiArray: the cycle index
            t = s.layout.data_offset * 2_500_000
            values = tuple(s.data)
        assert out.setdefault(t, values) == values, (topic, t)
        if t > END_NS:
            break
    return {t: v for t, v in out.items() if t <= END_NS}


def test_boards_with_the_plant_record_the_same_data_bit_for_bit(tmp_path):
    runs = {}
    for layout, flags in (('process', ()), ('wired', ('--boards-with-plant',))):
        path = str(tmp_path / f'{layout}.mcap')
        code, out, err = _up('--perturbation', '10', '--perturbation-seed', '3', '--record', path,
                             *flags)
        assert code == 0, err[-3000:]
        result = json.loads(out)
        assert result['state'] == 'succeeded' and result['recorder']['missing'] == 0, result
        runs[layout] = (result, path)
    (a, pa), (b, pb) = runs['process'], runs['wired']
    assert a['tables'] == b['tables']
    for topic in ('/umis/plant/joint_states', '/umis/joint_boards/state', '/umis/effort_command',
                  '/umis/joint_boards/drive', '/umis/plant/encoder_frame'):
        x, y = _by_stamp(pa, topic), _by_stamp(pb, topic)
        assert len(x) == END_NS // 2_500_000 + 1, topic          # every cycle of the run
        assert x == y, topic


class WiredGraph(HandStartedGraph):
    """The hand-started recipe with the boards in the plant's process."""
    RECIPE = (
        ('controller', {}),
        ('trajectory', {}),
        ('plant_with_boards', {'initial_positions': START, 'wait_for_controller': True,
                               'required_publishers': ['/umis/effort_command',
                                                       '/umis/trajectory/reference']}),
    )

    def close(self):
        for name in ['plant_with_boards', 'controller', 'trajectory']:
            self.stop(name)


@pytest.fixture(scope='module')
def wired(tmp_path_factory):
    g = WiredGraph(str(tmp_path_factory.mktemp('wired')))
    try:
        for name, _ in WiredGraph.RECIPE:
            g.start(name)
        yield g
    finally:
        g.close()


def test_hand_started_plant_with_boards_moves_and_its_boards_answer_the_console(wired):
    r = wired.umis('move', 'reference', '--json', '--wait', '180')
    assert r.returncode == 0 and _json(r)['state'] == 'succeeded', r.stdout + r.stderr
    s = _json(wired.umis('status', '--json'))
    assert s['missing'] == [] and s['controller']['mode'] == 'holding', s
    assert all(s['boards'][f'joint_board_{a}']['level'] == 'ok' for a in range(1, 7)), s['boards']
    r = wired.umis('fault', '2', '--json')               # the service of a board in the plant's process
    assert r.returncode == 0 and _json(r)['results']['2']['success'], r.stdout + r.stderr
    s = _json(wired.umis('status', '--json'))
    assert s['boards']['joint_board_2']['level'] == 'error' and s['controller']['mode'] == 'stopped', s
    r = wired.umis('reset', '2', '--json')
    assert r.returncode == 0 and _json(r)['results']['2']['success'], r.stdout + r.stderr
    s = _json(wired.umis('status', '--json'))
    assert s['boards']['joint_board_2']['level'] == 'ok' and s['controller']['mode'] == 'holding', s
    assert 'joint_boards' not in wired.procs and os.path.exists(os.path.join(wired.tmp, 'plant_with_boards.log'))
