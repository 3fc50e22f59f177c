"""The recorder's session without ROS: topics taken or skipped, log times, the messages held
before the first /clock, progress, throttled gap lines, the counts, the report, a failed file."""
import json
import struct

import pytest

from umis_msgs_py import names as topics
from umis_msgs_py.bag import qos as bag_qos
from umis_msgs_py.bag.reader import Recording
from umis_msgs_py.bag.writer import RecordingWriter
from umis_msgs_py.parameters import ParameterError
from umis_sim.recording_session import (CLOCK_ONLY, GAP_LOG_PERIOD, RECORD, RECORDER_PARAMETERS,
                                        RecordingSession, topic_set)

P = 2_500_000                                   # ns: the controller cycle
JS, CLOCK, OTHER = topics.PLANT_JOINT_STATES, topics.CLOCK, '/other'
OFFERED = [bag_qos.profile(1, 10, 1, 2)]        # keep last 10, reliable, volatile


def clock_bytes(ns: int) -> bytes:
    """A rosgraph_msgs/Clock in little-endian CDR."""
    return b'\x00\x01\x00\x00' + struct.pack('<iI', *divmod(ns, 1_000_000_000))


def joint_states(k: int) -> bytes:
    """A sensor_msgs/JointState stamped at cycle k (empty frame id, no joints)."""
    return (b'\x00\x01\x00\x00' + struct.pack('<iI', *divmod(k * P, 1_000_000_000))
            + struct.pack('<I', 1) + b'\x00\x00\x00\x00' + struct.pack('<IIII', 0, 0, 0, 0))


class Harness:
    """A session on a file in tmp_path, the progress it publishes, its log lines and stops, its
    wall and monotonic clocks."""

    def __init__(self, tmp_path, sim=True, writer=None, early_limit=20000, name='run.mcap', **params):
        self.path = str(tmp_path / name)
        self.published, self.lines, self.stops, self.now, self.wall = [], [], [], 0.0, 42
        self.session = RecordingSession(
            RECORDER_PARAMETERS.validate({'output': self.path, **params}), sim,
            on_progress=self.published.append, log=lambda level, text: self.lines.append((level, text)),
            stop=lambda: self.stops.append(True),
            writer=writer(self.path) if writer else None, early_limit=early_limit,
            wall_ns=lambda: self.wall, monotonic=lambda: self.now)

    def add(self, topic=JS, type_name='sensor_msgs/msg/JointState'):
        taken = self.session.add_topic(topic, type_name, OFFERED, ['RIHS01_' + '0' * 64])
        assert taken is not None, self.lines
        return taken.receive

    def messages(self):
        with Recording(self.path) as rec:
            return [(info.topic, log_time, bytes(data)) for info, log_time, _, data in rec.messages()]

    def texts(self, level):
        return [text for lv, text in self.lines if lv == level]


@pytest.fixture
def h(tmp_path):
    return Harness(tmp_path)


# --- parameters ---------------------------------------------------------------------------------
def test_defaults_validate_and_topic_lists():
    p = RECORDER_PARAMETERS.validate({})
    assert (p.compression, p.chunk_size, p.flush_period, p.queue_depth) == ('zstd', 768 * 1024, 0.5, 2000)
    assert topic_set(['']) is None and topic_set(['none']) == frozenset()
    assert topic_set(['', '/a', '/b']) == frozenset({'/a', '/b'})


@pytest.mark.parametrize('name, value, words', [
    ('compression', 'gzip', "parameter compression: expected one of zstd, lz4, none, got 'gzip'"),
    ('chunk_size', 100, 'parameter chunk_size: must be >= 1024'),
    ('flush_period', 0.0, 'parameter flush_period: expected 0 < value <= 1 s, got 0.0'),
    ('flush_period', 1.5, 'parameter flush_period: must be <= 1.0'),
    ('split_size_mb', -1.0, 'parameter split_size_mb: must be >= 0.0'),
    ('split_duration', -1.0, 'parameter split_duration: must be >= 0.0'),
    ('discovery_period', 0.0, 'parameter discovery_period: expected > 0 s, got 0.0'),
    ('queue_depth', 0, 'parameter queue_depth: must be >= 1'),
    ('cycle_period', 0.0, 'parameter cycle_period: expected > 0 s, got 0.0'),
    ('periodic_topics', ['umis/plant/joint_states'], "parameter periodic_topics: 'umis/plant/joint_states' is not"),
    ('progress_topics', ['clock'], "parameter progress_topics: 'clock' is not an absolute topic name"),
    ('topics', ['none'], "parameter topics: 'none' is not an absolute topic name"),
    ('pattern', '(', 'parameter pattern: not a regular expression'),
])
def test_bad_parameter_is_named(name, value, words):
    with pytest.raises(ParameterError, match=words.replace('(', r'\(').replace('[', r'\[')):
        RECORDER_PARAMETERS.validate({name: value})


def test_an_existing_report_is_refused(tmp_path):
    report = tmp_path / 'r.json'
    report.write_text('precious')
    with pytest.raises(ParameterError, match='parameter report: .* exists already'):
        RECORDER_PARAMETERS.validate({'report': str(report)})


# --- topics ---------------------------------------------------------------------------------------
def test_which_topics_are_taken_and_why_not(tmp_path):
    h = Harness(tmp_path, topics=[JS])
    s = h.session
    assert s.consider(JS, ['sensor_msgs/msg/JointState']) == RECORD
    assert s.consider(OTHER, ['std_msgs/msg/String']) is None               # not selected
    assert s.consider(CLOCK, ['rosgraph_msgs/msg/Clock']) == CLOCK_ONLY     # the log time only
    assert s.consider(topics.RECORDER_PROGRESS, ['rosgraph_msgs/msg/Clock']) is None
    h.add()
    s.add_clock(OFFERED)
    assert s.consider(JS, ['sensor_msgs/msg/JointState']) is None           # taken already
    assert s.consider(CLOCK, ['rosgraph_msgs/msg/Clock']) is None
    wall = Harness(tmp_path, sim=False, name='wall.mcap', topics=[JS]).session
    assert wall.consider(CLOCK, ['rosgraph_msgs/msg/Clock']) is None        # wall time: no clock


def test_skipped_topics_are_reported_with_their_reason(h):
    s = h.session
    assert s.consider('/two', ['std_msgs/msg/String', 'std_msgs/msg/Int32']) is None
    assert s.add_topic('/odd', 'nope/msg/Nope', OFFERED) is None
    assert s.consider('/two', ['std_msgs/msg/String']) is None              # skipped for good
    skipped = s.counts()['skipped']
    assert 'published with several types' in skipped['/two']
    assert skipped['/odd'].startswith('type nope/msg/Nope unavailable (')
    assert h.texts('error')[0].startswith('not recording /two: published with several types')
    assert s.finish()[0]['skipped'] == skipped


def test_periodic_and_progress_membership(h):
    js = h.session.add_topic(JS, 'sensor_msgs/msg/JointState', OFFERED)
    drive = h.session.add_topic(topics.BOARDS_DRIVE, 'std_msgs/msg/Float64MultiArray', OFFERED)
    other = h.session.add_topic(OTHER, 'std_msgs/msg/String', OFFERED)
    assert (js.progress, drive.progress, other.progress) == (True, False, False)
    assert js.policy == {'reliability': 'reliable', 'durability': 'volatile'}
    assert sorted(h.session.gaps) == [topics.BOARDS_DRIVE, JS]
    assert h.texts('info') == [f'recording {JS} [sensor_msgs/msg/JointState] (gaps checked, progress)',
                               f'recording {topics.BOARDS_DRIVE} [std_msgs/msg/Float64MultiArray] (gaps checked)',
                               f'recording {OTHER} [std_msgs/msg/String]']


def test_a_periodic_topic_without_a_stamp_is_named_unchecked(tmp_path):
    h = Harness(tmp_path, periodic_topics=[OTHER], progress_topics=[OTHER])
    h.add(OTHER, 'std_msgs/msg/String')
    assert 'carries no stamp nor cycle index' in h.session.counts()['unchecked'][OTHER]
    assert any('left out of the progress' in t for t in h.texts('warn'))


# --- log times and the messages before the first /clock ---------------------------------------------
def test_early_messages_get_the_first_clocks_time(h):
    receive = h.add()
    clock = h.session.add_clock(OFFERED).receive
    for k in range(3):
        receive(joint_states(k))
    assert h.session.counters[JS].written == 0
    clock(clock_bytes(7 * P))
    receive(joint_states(3))
    clock(clock_bytes(8 * P))
    receive(joint_states(4))
    counts, lines = h.session.finish()
    assert [t for _, t, _ in h.messages()] == [7 * P] * 4 + [8 * P]
    assert [d for _, _, d in h.messages()] == [joint_states(k) for k in range(5)]
    assert counts['topics'][JS] == {**counts['topics'][JS], 'received': 5, 'written': 5}
    assert len(lines) == 1                                  # no note: the clock came


def test_beyond_the_early_limit_they_are_written_at_time_zero_and_said(tmp_path):
    h = Harness(tmp_path, early_limit=4)
    receive = h.add()
    for k in range(6):
        receive(joint_states(k))
    assert h.texts('warn') == ['4 messages and no /clock yet: writing them at log time 0']
    assert h.session.counters[JS].written == 4               # two still held
    counts, lines = h.session.finish()
    assert lines[0].startswith('recorder: no /clock ever came; 2 messages written at log time 0')
    assert (counts['received'], counts['written']) == (6, 6)  # nothing lost
    assert [t for _, t, _ in h.messages()] == [0] * 6


def test_the_recorded_clock_sets_the_time_of_its_own_message(h):
    clock = h.add(CLOCK, 'rosgraph_msgs/msg/Clock')
    receive = h.add()
    receive(joint_states(0))
    clock(clock_bytes(3 * P))
    h.session.finish()
    assert [(topic, t) for topic, t, _ in h.messages()] == [(JS, 3 * P), (CLOCK, 3 * P)]


def test_wall_time_is_the_log_time_without_sim_time(tmp_path):
    h = Harness(tmp_path, sim=False)
    receive = h.add()
    receive(joint_states(0))
    h.wall = 99
    receive(joint_states(1))
    h.session.finish()
    assert [t for _, t, _ in h.messages()] == [42, 99]


# --- progress -------------------------------------------------------------------------------------
def test_progress_waits_for_every_present_topic(h):
    clock = h.add(CLOCK, 'rosgraph_msgs/msg/Clock')
    js = h.add()
    for k in range(4):
        clock(clock_bytes(k * P))
    assert h.published == []                                  # /umis/plant/joint_states: nothing yet
    js(joint_states(0))
    js(joint_states(1))
    assert h.published == [0, P]
    clock(clock_bytes(4 * P))
    assert h.published == [0, P]                              # the laggard is the joint states
    js(joint_states(2))
    h.session.poll({CLOCK: True, JS: True})
    assert h.published == [0, P, 2 * P]
    h.session.poll({CLOCK: True, JS: False})                  # they left: the clock alone
    assert h.published[-1] == 4 * P
    clock(clock_bytes(5 * P))
    assert h.published[-1] == 5 * P
    assert h.session.counts()['progress'] == {'topics': [CLOCK, JS], 'last': 5 * P / 1e9}


# --- gaps -----------------------------------------------------------------------------------------
def test_gap_lines_are_throttled_and_the_rest_comes_later(h):
    js = h.add()
    for k in (0, 1, 3):                                       # 2 missing: said at once
        js(joint_states(k))
    assert len(h.texts('error')) == 1
    assert f'{JS}: 1 (sim 0.0050..0.0050 s); 1 missing so far (queue_depth 2000' in h.texts('error')[0]
    h.now = GAP_LOG_PERIOD / 2
    for k in (6, 9):                                          # 4, 5 and 7, 8: held back
        js(joint_states(k))
    h.session.poll({JS: True})
    assert len(h.texts('error')) == 1
    h.now = GAP_LOG_PERIOD * 1.1
    h.session.poll({JS: True})
    assert len(h.texts('error')) == 2
    assert f'{JS}: 4 (sim 0.0100..0.0200 s); 5 missing so far' in h.texts('error')[1]
    counts, lines = h.session.finish()
    assert counts['missing'] == 5 and counts['missing_by_topic'] == {JS: 5}
    assert lines[-1].endswith(f'; MISSING 5 messages (gaps in the cycle stamps: lost data) on {JS} (5 in 3 gaps)')


# --- the end --------------------------------------------------------------------------------------
def test_counts_report_metadata_and_exit_line(tmp_path):
    report = tmp_path / 'counts.json'
    h = Harness(tmp_path, report=str(report))
    clock, js = h.add(CLOCK, 'rosgraph_msgs/msg/Clock'), h.add()
    other = h.add(OTHER, 'std_msgs/msg/String')
    for k in range(5):
        clock(clock_bytes(k * P))
        js(joint_states(k))
    other(b'\x00\x01\x00\x00' + struct.pack('<I', 1) + b'\x00')
    counts, lines = h.session.finish()
    assert json.loads(report.read_text()) == counts
    assert {t: (c['received'], c['written']) for t, c in counts['topics'].items()} == {
        CLOCK: (5, 5), JS: (5, 5), OTHER: (1, 1)}
    assert (counts['received'], counts['written'], counts['missing'], counts['files']) == (11, 11, 0, [h.path])
    assert 'failed' not in counts and counts['periodic'] == [CLOCK, JS]
    assert lines == [f'recorder: received 11, written 11, on 3 topics into {h.path}; '
                     'no gaps on the 2 periodic topics']
    with Recording(h.path) as rec:
        meta = rec.metadata['umis_recorder']
    assert (meta['received'], meta['written'], meta['missing'], meta['cycle_period']) == ('11', '11', '0', '0.0025')
    assert json.loads(meta['topics']) == counts['topics']
    assert json.loads(meta['periodic']) == [CLOCK, JS] and json.loads(meta['missing_by_topic']) == {}


class FullDisk(RecordingWriter):
    """A writer whose disk is full at the fourth message (and has room again after it)."""

    def write(self, info, log_time, publish_time, data, sequence=0):
        self.calls = getattr(self, 'calls', 0) + 1
        if self.calls == 4:
            raise OSError(28, 'No space left on device')
        super().write(info, log_time, publish_time, data, sequence)


def test_a_writer_error_stops_the_recording_once_and_is_reported(tmp_path):
    h = Harness(tmp_path, writer=FullDisk)
    clock, js = h.session.add_clock(OFFERED).receive, h.add()
    clock(clock_bytes(0))
    for k in range(6):
        js(joint_states(k))
    assert h.stops == [True]                                  # the node shuts down, once
    assert h.texts('error') == ['recording stopped: [Errno 28] No space left on device']
    counts, lines = h.session.finish()
    assert counts['failed'] == '[Errno 28] No space left on device'
    assert (counts['received'], counts['written']) == (6, 3)  # the rest received, not written
    assert h.session.writer.calls == 4                        # not even tried after the failure
    assert lines[-1].startswith('recorder: received 6, written 3, on 1 topics')
    assert [d for _, _, d in h.messages()] == [joint_states(k) for k in range(3)]   # a valid file
