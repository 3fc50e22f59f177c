"""Bad input to the recording commands: a clear message naming what was wrong, exit code 2,
nothing overwritten, no node started."""
import os

import pytest

from test_bag import _write
from umis_control.cli import main as umis_main


@pytest.fixture
def files(tmp_path):
    text = tmp_path / 'notes.mcap'
    text.write_text('not a recording')
    other = tmp_path / 'other.mcap'           # a valid MCAP without the graph's topics
    _write(other, n=50)
    data = other.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])
    keep = tmp_path / 'keep.csv'
    keep.write_text('precious')
    return {'text': str(text), 'other': str(other), 'cut': str(cut), 'keep': str(keep), 'dir': tmp_path}


def _run(capsys, argv):
    code = umis_main(argv)
    return code, capsys.readouterr().err


@pytest.mark.parametrize('command', ['analyze', 'export', 'replay', 'recover'])
def test_a_file_that_is_not_mcap(files, capsys, command):
    argv = [command, files['text']] + (['-o', str(files['dir'] / 'x.csv')] if command == 'export' else [])
    code, err = _run(capsys, argv)
    assert code == 2 and 'not an MCAP file' in err and 'notes.mcap' in err
    assert not os.path.exists(files['dir'] / 'x.csv')


@pytest.mark.parametrize('command', ['analyze', 'replay'])
def test_a_truncated_file_points_to_recover(files, capsys, command):
    code, err = _run(capsys, [command, files['cut']])
    assert code == 2 and 'truncated' in err and 'umis recover' in err


def test_a_recording_without_the_topics_the_analysis_needs(files, capsys):
    code, err = _run(capsys, ['analyze', files['other']])
    assert code == 2
    assert '/umis/controller/joint_states' in err and '/umis/trajectory/status' in err
    assert '/js' in err                                  # and what the file has instead


def test_unknown_topic_to_replay_starts_nothing(files, capsys):
    code, err = _run(capsys, ['replay', files['other'], '--topics', '/js', '/no/such/topic'])
    assert code == 2 and '/no/such/topic' in err and '/js' in err


def test_bad_replay_window_and_rate(files, capsys):
    code, err = _run(capsys, ['replay', files['other'], '--start', '100'])
    assert code == 2 and 'after the end' in err
    code, err = _run(capsys, ['replay', files['other'], '--rate', '-1'])
    assert code == 2 and 'rate' in err


def test_export_refuses_unknown_signals_and_existing_output(files, capsys):
    code, err = _run(capsys, ['export', files['other'], '-o', str(files['dir'] / 'a.csv'),
                              '--signals', 'position,torque_of_doom'])
    assert code == 2 and 'torque_of_doom' in err and 'effort' in err
    code, err = _run(capsys, ['export', files['other'], '-o', files['keep']])
    assert code == 2 and 'exists already' in err
    assert open(files['keep']).read() == 'precious'


def test_recover_and_record_never_overwrite(files, capsys):
    code, err = _run(capsys, ['recover', files['cut'], '-o', files['keep']])
    assert code == 2 and 'exists already' in err and open(files['keep']).read() == 'precious'
    code, err = _run(capsys, ['recover', files['cut'], '-o', files['cut']])
    assert code == 2 and 'must differ' in err
    size = os.path.getsize(files['other'])
    code, err = _run(capsys, ['record', '-o', files['other']])
    assert code == 2 and 'exists already' in err and os.path.getsize(files['other']) == size


def test_recover_reports_what_it_saved(files, capsys):
    code = umis_main(['recover', files['cut']])
    out = capsys.readouterr().out
    assert code == 0 and 'saved' in out and 'messages' in out and 'cut.recovered.mcap' in out


def test_replay_qos_keeps_latching_and_deepens_volatile_history():
    from umis_msgs_py.bag import qos
    from umis_sim.replay import publisher_policy
    latched = publisher_policy([qos.profile(1, 0, 1, 1)])
    assert (latched['durability'], latched['depth'], latched['reliability']) == ('transient_local', 10, 'reliable')
    hot = publisher_policy([qos.profile(1, 0, 2, 2)])
    assert (hot['durability'], hot['depth'], hot['reliability']) == ('volatile', 1000, 'best_effort')


def test_progress_bar_reaches_100_percent_once(capsys):
    from umis_control.cli_recording import ProgressBar
    bar = ProgressBar('reading x', enabled=True, width=10)
    for f in (0.0, 0.25, 0.25, 0.5, 1.0):
        bar(f)
    err = capsys.readouterr().err
    assert err.count('100%') == 1 and err.count(' 25%') == 1 and err.endswith('\n')
    quiet = ProgressBar('reading y', enabled=False)
    quiet(1.0)
    assert capsys.readouterr().err == ''


def test_columns_report_progress_per_chunk(tmp_path):
    from umis_msgs_py.bag.reader import Recording
    path = tmp_path / 'p.mcap'
    _write(path, n=400, chunk_size=8192)
    seen = []
    with Recording(str(path)) as rec:
        rec.columns(['/js'], progress=seen.append)
    assert len(seen) > 5 and seen == sorted(seen) and seen[-1] == 1.0


def test_analysis_refuses_a_topic_of_another_type(tmp_path, capsys):
    from umis_msgs_py.bag import qos
    from umis_msgs_py.bag.schema import message_definition
    from umis_msgs_py.bag.writer import RecordingWriter
    from rclpy.serialization import serialize_message
    from geometry_msgs.msg import PoseStamped
    from diagnostic_msgs.msg import DiagnosticArray
    path = tmp_path / 'wrong.mcap'
    w = RecordingWriter(str(path))
    kinds = {'/umis/controller/joint_states': (PoseStamped, 'geometry_msgs/msg/PoseStamped'),
             '/umis/controller/tracking_error': (PoseStamped, 'geometry_msgs/msg/PoseStamped'),
             '/umis/trajectory/tool_pose': (PoseStamped, 'geometry_msgs/msg/PoseStamped'),
             '/umis/trajectory/status': (DiagnosticArray, 'diagnostic_msgs/msg/DiagnosticArray')}
    for topic, (cls, t) in kinds.items():
        ch = w.add_channel(topic, t, message_definition(t), qos.dump_profiles([qos.profile(1, 10, 1, 2)]))
        w.write(ch, 0, 0, serialize_message(cls()))
    w.close()
    code, err = _run(capsys, ['analyze', str(path)])
    assert code == 2 and '/umis/controller/joint_states has type geometry_msgs/msg/PoseStamped' in err


def test_record_refuses_an_existing_report(files, capsys):
    code, err = _run(capsys, ['record', '-o', str(files['dir'] / 'new.mcap'), '--report', files['keep']])
    assert code == 2 and 'exists already' in err and open(files['keep']).read() == 'precious'
    assert not os.path.exists(files['dir'] / 'new.mcap')
