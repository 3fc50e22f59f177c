"""The bag package's contract without a graph: which error each failure raises, the reader and
writer as context managers with their closed state, and the one ``.msg`` parser checked
against the message classes' own field lists."""
import re
import subprocess
import sys

import pytest

from umis_msgs_py.bag import (DefinitionError, ReaderError, Recording, RecordingError,
                              RecordingWriter, WriterError, qos)
from umis_msgs_py.bag import cdr, msgdef, schema
from umis_msgs_py.bag.cdr import Decoder
from umis_msgs_py.bag.msgdef import Field, parse_definitions, parse_fields
from umis_msgs_py.bag.recover import recover
from umis_msgs_py.bag.schema import definition_file, field_types, message_definition, type_hash
from umis_msgs_py.message_types import message_class

STRING = 'std_msgs/msg/String'
QOS = qos.dump_profiles([qos.profile(1, 10, 1, 2)])
# what the project records: its own topics' types and the graph's /rosout and /parameter_events
RECORDED = ['sensor_msgs/msg/JointState', 'geometry_msgs/msg/PoseStamped',
            'diagnostic_msgs/msg/DiagnosticArray', 'trajectory_msgs/msg/JointTrajectory',
            'trajectory_msgs/msg/MultiDOFJointTrajectory', 'std_msgs/msg/Float64MultiArray',
            STRING, 'rosgraph_msgs/msg/Clock', 'rcl_interfaces/msg/Log',
            'rcl_interfaces/msg/ParameterEvent']


def _cdr_string(text: str) -> bytes:
    """A std_msgs/String in little-endian CDR (no rclpy needed)."""
    raw = text.encode() + b'\0'
    return b'\x00\x01\x00\x00' + len(raw).to_bytes(4, 'little') + raw


def _small(path, n=5, definition=None):
    with RecordingWriter(str(path)) as w:
        ch = w.add_channel('/s', STRING, definition or message_definition(STRING), QOS)
        for i in range(n):
            w.write(ch, 1000 * i, 1000 * i, _cdr_string(f'm{i}'))
    return w


# --- the error classes -------------------------------------------------------------------
def test_one_base_and_a_subclass_per_side():
    for cls in (ReaderError, WriterError, DefinitionError):
        assert issubclass(cls, RecordingError) and cls is not RecordingError
    assert not issubclass(ReaderError, WriterError) and not issubclass(WriterError, ReaderError)


def test_bad_and_truncated_files_raise_reader_errors_naming_the_file(tmp_path):
    notes = tmp_path / 'notes.mcap'
    notes.write_text('hello')
    with pytest.raises(ReaderError, match=re.escape(f'{notes}: not an MCAP file')):
        Recording(str(notes))
    with pytest.raises(ReaderError, match='no such file'):
        Recording(str(tmp_path / 'missing.mcap'))
    with pytest.raises(ReaderError, match='is a directory'):
        Recording(str(tmp_path))
    good = tmp_path / 'good.mcap'
    _small(good)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(good.read_bytes()[:-40])
    with pytest.raises(ReaderError, match=re.escape(f'{cut}: truncated')):
        Recording(str(cut))
    with pytest.raises(ReaderError, match='not an MCAP file'):
        recover(str(notes))


def test_writer_failures_raise_writer_errors(tmp_path):
    with pytest.raises(WriterError, match='compression'):
        RecordingWriter(str(tmp_path / 'a.mcap'), compression='gzip')
    with pytest.raises(WriterError, match='split size'):
        RecordingWriter(str(tmp_path / 'a.mcap'), split_size=-1)
    with pytest.raises(WriterError, match='does not exist'):
        RecordingWriter(str(tmp_path / 'nodir' / 'a.mcap'))
    good = tmp_path / 'good.mcap'
    _small(good)
    with pytest.raises(WriterError, match='exists already'):
        RecordingWriter(str(good))
    with pytest.raises(WriterError, match='must differ from the input'):
        recover(str(good), str(good))
    with pytest.raises(WriterError, match='cannot be created'):
        recover(str(good), str(tmp_path / 'nodir' / 'out.mcap'))


def test_unknown_types_and_bad_definitions_raise_definition_errors(tmp_path):
    with pytest.raises(DefinitionError, match='nosuch_msgs/msg/Thing'):
        message_definition('nosuch_msgs/msg/Thing')
    with pytest.raises(DefinitionError, match="expected the form 'pkg/msg/Type'"):
        definition_file('JointState')
    with pytest.raises(DefinitionError, match=r"pkg/msg/T: cannot read the field line 'int32'"):
        parse_definitions('pkg/msg/T', 'int32\n')
    with pytest.raises(DefinitionError, match='lacks the nested type pkg/msg/Missing'):
        parse_definitions('pkg/msg/T', 'Missing m\n')
    with pytest.raises(DefinitionError, match='section 1 lacks its MSG: line'):
        parse_definitions('pkg/msg/T', f'int32 a\n{msgdef.SEPARATOR}\nint32 b\n')
    with pytest.raises(DefinitionError, match='cannot read the array type'):
        parse_fields('int32[N] a', 'pkg')
    with pytest.raises(DefinitionError):
        Decoder('pkg/msg/T', 'Missing m\n')
    # a file whose stored definition is bad: the error names the file and the topic
    path = tmp_path / 'bad_def.mcap'
    _small(path, definition='Missing m\n')
    with Recording(str(path)) as rec:
        with pytest.raises(DefinitionError, match=re.escape(f'{path}: topic /s: {STRING}: the '
                                                            f'definition lacks the nested type')):
            rec.decoded('/s')


def test_bytes_that_do_not_match_raise_reader_errors_naming_the_file(tmp_path):
    dec = Decoder(STRING, message_definition(STRING))
    with pytest.raises(ReaderError, match='shorter than its 4-byte CDR header'):
        dec.decode(b'\x00')
    with pytest.raises(ReaderError, match='only little-endian'):
        dec.decode(b'\x00\x00\x00\x00')
    path = tmp_path / 'bad_data.mcap'
    with RecordingWriter(str(path)) as w:
        ch = w.add_channel('/s', STRING, message_definition(STRING), QOS)
        w.write(ch, 0, 0, b'\x00\x01\x00\x00\xff\x00\x00\x00ab')    # a string past the end
    with Recording(str(path)) as rec:
        with pytest.raises(ReaderError, match=re.escape(f'{path}: topic /s: {STRING}')):
            rec.decoded('/s')


def test_bad_qos_metadata_is_a_reader_error_naming_the_topic(tmp_path):
    path = tmp_path / 'qos.mcap'
    with RecordingWriter(str(path)) as w:
        w.add_channel('/s', STRING, message_definition(STRING), '[oops: {')
    with pytest.raises(ReaderError, match=re.escape(f'{path}: topic /s: offered_qos_profiles')):
        Recording(str(path))


# --- context managers and the closed state -----------------------------------------------
def test_writer_as_context_manager_finishes_the_file_and_refuses_use_after(tmp_path):
    path = tmp_path / 'cm.mcap'
    w = _small(path, n=3)
    assert w.closed
    with Recording(str(path)) as rec:
        assert rec.message_count == 3 and not rec.closed
        assert [d['data'] for _, d in rec.decoded('/s')] == ['m0', 'm1', 'm2']
    ch = w.channels['/s']
    with pytest.raises(WriterError, match=re.escape(f'{path}: the writer was closed; cannot write on /s')):
        w.write(ch, 5000, 5000, _cdr_string('late'))
    with pytest.raises(WriterError, match='was closed; cannot add the topic /t'):
        w.add_channel('/t', STRING, message_definition(STRING), QOS)
    with pytest.raises(WriterError, match='was closed'):
        with w:
            pass
    before = path.read_bytes()
    w.flush()                                   # harmless: the recorder's timer may outlive it
    assert w.close() == [str(path)] == w.close()
    assert path.read_bytes() == before


def test_writer_block_that_raises_still_leaves_a_finished_file(tmp_path):
    path = tmp_path / 'raised.mcap'
    with pytest.raises(KeyError):
        with RecordingWriter(str(path)) as w:
            ch = w.add_channel('/s', STRING, message_definition(STRING), QOS)
            w.write(ch, 0, 0, _cdr_string('kept'))
            raise KeyError('the caller failed')
    assert w.closed
    with Recording(str(path)) as rec:
        assert rec.message_count == 1


def test_reader_refuses_messages_after_close_but_keeps_its_summary(tmp_path):
    path = tmp_path / 'r.mcap'
    _small(path, n=4)
    with Recording(str(path)) as rec:
        pass
    assert rec.closed
    assert rec.message_count == 4 and set(rec.topics) == {'/s'}
    for use in (lambda: rec.messages(), lambda: rec.decoded('/s'), lambda: rec.columns(['/s'])):
        with pytest.raises(ReaderError, match=re.escape(f'{path}: the recording was closed')):
            use()
    with pytest.raises(ReaderError, match='was closed'):
        with rec:
            pass
    rec.close()                                 # twice: harmless


def test_package_exports_and_stays_light():
    import umis_msgs_py.bag as bag
    assert {'Recording', 'RecordingWriter', 'RecordingError', 'ReaderError', 'WriterError',
            'DefinitionError'} <= set(bag.__all__)
    code = ('import sys\nimport umis_msgs_py.bag as b\n'
            'heavy = [m for m in ("numpy", "mcap", "rclpy", "yaml") if m in sys.modules]\n'
            'assert not heavy, heavy\n'
            'from umis_msgs_py.bag import Recording, RecordingWriter\n'
            'assert Recording.__module__ == "umis_msgs_py.bag.reader"\n'
            'assert "rclpy" not in sys.modules\nprint("ok")\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == 'ok', out.stderr[-2000:]
    with pytest.raises(AttributeError):
        bag.NoSuchThing


# --- one parser ----------------------------------------------------------------------------
_IDL = {'double': 'float64', 'float': 'float32', 'boolean': 'bool', 'octet': 'byte'}


def _from_idl(text: str):
    """(type, array) of a rosidl field type ('sequence<double>', 'int32[3]', 'pkg/Type')."""
    array = None
    m = re.fullmatch(r'sequence<(.+?)(?:, \d+)?>', text)
    if m:
        text, array = m.group(1), -1
    else:
        m = re.fullmatch(r'(.+)\[(\d+)\]', text)
        if m:
            text, array = m.group(1), int(m.group(2))
    text = _IDL.get(re.sub(r'<\d+>$', '', text), re.sub(r'<\d+>$', '', text))
    if '/' in text:
        pkg, name = text.split('/')
        text = f'{pkg}/msg/{name}'
    return text, array


def test_the_writer_and_the_decoder_share_one_parser():
    assert cdr.parse_definitions is msgdef.parse_definitions
    assert schema.PRIMITIVE_TYPES is msgdef.PRIMITIVE_TYPES and schema.SEPARATOR is msgdef.SEPARATOR
    text = 'Header header\nint32 A=1\nstring<=5 NAME = "x"  # constant\nfloat64[3] p\nbyte[] raw\n' \
           'geometry_msgs/Pose[<=2] poses\nTime t\n'
    assert parse_fields(text, 'pkg') == [
        Field('header', 'std_msgs/msg/Header', None), Field('p', 'float64', 3), Field('raw', 'byte', -1),
        Field('poses', 'geometry_msgs/msg/Pose', -1), Field('t', 'pkg/msg/Time', None)]
    assert field_types(text, 'pkg') == ['std_msgs/msg/Header', 'geometry_msgs/msg/Pose', 'pkg/msg/Time']


@pytest.mark.parametrize('type_name', RECORDED)
def test_one_parser_gives_the_message_classes_field_layout(type_name):
    definition = message_definition(type_name)
    types = parse_definitions(type_name, definition)
    # the definition written holds the root and exactly the types its fields reach
    reached, todo = set(), [type_name]
    while todo:
        t = todo.pop()
        if t not in reached:
            reached.add(t)
            todo += field_types(definition_file(t).read_text(), t.split('/')[0])
    assert set(types) == reached
    for t, fields in types.items():
        # the same fields as the generated class (names, types, array kinds, in order)
        idl = message_class(t).get_fields_and_field_types()
        ours = [(f.name, 'uint8' if f.type == 'char' else f.type, f.array) for f in fields]
        assert ours == [(n,) + _from_idl(v) for n, v in idl.items()], t
        # and the same nested types as the writer collects from the installed .msg
        assert msgdef.complex_types(fields) == field_types(definition_file(t).read_text(),
                                                           t.split('/')[0]), t
    assert type_hash(type_name).startswith('RIHS01_')
