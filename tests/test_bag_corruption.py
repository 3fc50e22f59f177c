"""Corrupted recordings: the reader reports the damage or reads exactly what was written.

A fixed-seed fuzz over two small recordings (zstd and uncompressed chunks): bytes flipped,
blocks zeroed anywhere, and blocks zeroed inside the message indexes (the case of a 4 KB
zeroed index that analysed with a ninth of the samples missing and exit 0). Each corrupted
copy is opened and read through both paths (the index-driven columns, and iteration through
the mcap library); the outcome must be a RecordingError naming the file, or data identical
to the intact file's. Never another exception, never a subset or other bytes in silence.
"""
import numpy as np
import pytest

from umis_msgs_py.bag import Recording, RecordingError, RecordingWriter, qos
from umis_msgs_py.bag.recover import recover
from umis_msgs_py.bag.schema import message_definition

JOINT_STATE = 'sensor_msgs/msg/JointState'
STRING = 'std_msgs/msg/String'
QOS = qos.dump_profiles([qos.profile(1, 10, 1, 2)])
CORRUPTIONS_PER_FILE = 150


def _write(path, compression):
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    rng = np.random.default_rng(7)
    with RecordingWriter(str(path), compression=compression, chunk_size=8192) as w:
        states = w.add_channel('/umis/plant/joint_states', JOINT_STATE,
                               message_definition(JOINT_STATE), QOS)
        status = w.add_channel('/status', STRING, message_definition(STRING), QOS)
        for k in range(600):
            t = 2_500_000 * k
            msg = JointState(name=[f'joint_{i}' for i in range(1, 7)])
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
            msg.position = rng.normal(size=6).tolist()
            msg.velocity = rng.normal(size=6).tolist()
            w.write(states, t, t, serialize_message(msg))
            if k % 50 == 0:
                w.write(status, t, t, serialize_message(String(data=f'status {k}')))


def _read(path):
    """Everything the analysis reads: the columns of the state topic, the decoded statuses."""
    with Recording(str(path)) as rec:
        columns = rec.columns(['/umis/plant/joint_states'])['/umis/plant/joint_states']
        statuses = rec.decoded('/status')
    return columns, [(t, m['data']) for t, m in statuses]


def _same(a, b):
    cols_a, st_a = a
    cols_b, st_b = b
    return (st_a == st_b and set(cols_a) == set(cols_b)
            and all(np.array_equal(cols_a[k], cols_b[k]) for k in cols_a))


def _index_ranges(path):
    with Recording(str(path)) as rec:
        ranges = []
        for c in rec.summary.chunk_indexes:
            start = c.chunk_start_offset + c.chunk_length
            ranges.append((start, start + c.message_index_length))
    return ranges


@pytest.mark.parametrize('compression', ['zstd', 'none'])
def test_corrupted_copies_are_refused_or_read_exactly(tmp_path, compression):
    intact = tmp_path / 'intact.mcap'
    _write(intact, compression)
    reference = _read(intact)
    assert len(reference[0]['log_time']) == 600 and len(reference[1]) == 12
    data = intact.read_bytes()
    indexes = _index_ranges(intact)
    assert len(indexes) > 3                     # several chunks, each with its indexes
    rng = np.random.default_rng(20091 if compression == 'zstd' else 20092)
    outcomes = {'refused': 0, 'identical': 0}
    for i in range(CORRUPTIONS_PER_FILE):
        bad = bytearray(data)
        kind = i % 3
        if kind == 0:                                           # one byte flipped anywhere
            at = int(rng.integers(0, len(bad)))
            bad[at] ^= int(rng.integers(1, 256))
        elif kind == 1:                                         # a block zeroed anywhere
            at = int(rng.integers(0, len(bad)))
            bad[at:at + int(rng.integers(1, 4097))] = b'\0' * len(bad[at:at + 4096])
            bad = bad[:len(data)]
        else:                                                   # a block zeroed in an index
            lo, hi = indexes[int(rng.integers(0, len(indexes)))]
            at = int(rng.integers(lo, hi))
            n = int(rng.integers(1, hi - at + 1))
            bad[at:at + n] = b'\0' * n
        if bytes(bad) == data:
            continue
        path = tmp_path / f'bad{i}.mcap'
        path.write_bytes(bytes(bad))
        try:
            got = _read(path)
        except RecordingError as exc:
            assert str(path) in str(exc), exc
            outcomes['refused'] += 1
            if kind == 2:               # the data is intact: `umis recover` gets all of it back
                out = tmp_path / f'bad{i}.recovered.mcap'
                report = recover(str(path), str(out))
                assert _same(_read(out), reference), (i, report)
                out.unlink()
        else:
            assert _same(got, reference), f'corruption {i} (kind {kind}) read other data silently'
            outcomes['identical'] += 1
        path.unlink()
    assert outcomes['refused'] > CORRUPTIONS_PER_FILE // 3      # the damage is seen, not skipped


def test_a_zeroed_message_index_is_reported_with_the_way_out(tmp_path):
    path = tmp_path / 'run.mcap'
    _write(path, 'zstd')
    lo, hi = _index_ranges(path)[1]
    bad = bytearray(path.read_bytes())
    bad[lo + 16:hi] = b'\0' * (hi - lo - 16)      # the entries of the chunk's first index
    path.write_bytes(bytes(bad))
    with pytest.raises(RecordingError, match=r'message index .* is damaged|umis recover'):
        _read(path)
    reference = tmp_path / 'reference.mcap'
    _write(reference, 'zstd')
    report = recover(str(path), str(tmp_path / 'out.mcap'))
    assert report.messages == 612 and not report.skipped      # through the chunk index: all of it
    assert _same(_read(tmp_path / 'out.mcap'), _read(reference))
