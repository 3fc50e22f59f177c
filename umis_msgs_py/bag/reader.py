"""Open and check a recording; iterate its messages; read whole topics as columns.

:class:`Recording` refuses, with a message naming the file, anything that is not a finished
MCAP file: a file of another kind, a truncated one (killed recorder: ``umis recover``), or
one without a summary. :meth:`Recording.columns` reads several topics in one pass over the
chunks, through their message indexes, and decodes same-layout messages with NumPy.
"""
from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass, field

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader

from .cdr import Decoder
from .errors import ReaderError, RecordingError
from .qos import load_profiles

__all__ = ['Recording', 'TopicInfo', 'MAGIC', 'check_mcap_magic', 'check_summary_crc']

MAGIC = b'\x89MCAP0\r\n'
_CHUNK_HEAD = struct.Struct('<BQQQQI')          # opcode, length, start, end, size, crc
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
_MESSAGE_HEAD = 1 + 8 + 2 + 4 + 8 + 8           # opcode, length, channel, sequence, times
_FOOTER = struct.Struct('<BQQQI')               # opcode, length, summary start, offsets start, crc


def check_mcap_magic(path: str) -> int:
    """The file's size in bytes; ReaderError if it is missing or does not start as MCAP."""
    if not os.path.exists(path):          # a blank name quoted, to be seen ('', ' ')
        raise ReaderError(f'{path if str(path).strip() == str(path) != "" else repr(str(path))}: no such file')
    if os.path.isdir(path):
        raise ReaderError(f'{path}: is a directory; give the .mcap file')
    try:
        size = os.path.getsize(path)
        with open(path, 'rb') as f:
            head = f.read(8)
    except OSError as exc:
        raise ReaderError(f'{path}: cannot be read ({exc.strerror or exc})') from None
    if head != MAGIC:
        raise ReaderError(f'{path}: not an MCAP file (it starts with {head[:8]!r})')
    return size


def check_summary_crc(f, size: int, path: str):
    """ReaderError unless the footer is sound and the summary section passes the footer's CRC
    (topics, schemas, counts, chunk indexes: a damaged summary would make a reader look for
    other messages than the file holds). A file without a summary or CRC passes."""
    f.seek(size - 8 - _FOOTER.size)
    opcode, length, summary_start, _, crc = _FOOTER.unpack(f.read(_FOOTER.size))
    if opcode != 0x02 or length != 20:
        raise ReaderError(f'{path}: no valid footer record before the closing magic; '
                          f'`umis recover {path}` rewrites it')
    if summary_start == 0 or crc == 0:
        return
    if not 0 < summary_start < size - 8 - 4:
        raise ReaderError(f'{path}: the footer points the summary at byte {summary_start}, '
                          'outside the file')
    f.seek(summary_start)
    if zlib.crc32(f.read(size - 8 - 4 - summary_start)) != crc:
        raise ReaderError(f'{path}: the summary section fails its CRC (damaged topics, counts or '
                          f'indexes); `umis recover {path}` rebuilds it from the data')


@dataclass
class TopicInfo:
    topic: str
    type_name: str
    definition: str
    qos: list
    type_hash: str
    channel_id: int
    message_count: int
    metadata: dict = field(default_factory=dict)


class Recording:
    """A finished MCAP recording: ``with Recording(path) as rec:`` (or call :meth:`close`).

    The summary (topics, counts, times, metadata) stays readable after close; reading
    messages from a closed recording raises ReaderError. Closing twice is harmless.
    """

    def __init__(self, path: str):
        self.path = str(path)
        self.size = check_mcap_magic(self.path)
        try:
            with open(self.path, 'rb') as f:
                f.seek(max(0, self.size - 8))
                tail = f.read(8)
            self._file = open(self.path, 'rb')
        except OSError as exc:
            raise ReaderError(f'{self.path}: cannot be read ({exc.strerror or exc})') from None
        if self.size < 16 or tail != MAGIC:
            self._file.close()
            raise ReaderError(f'{self.path}: truncated (no footer): the recorder was killed or '
                              f'is still writing; `umis recover {self.path}` saves what it holds')
        self._decoders = {}
        try:
            self._check_summary_crc()
            self._file.seek(0)
        except RecordingError:
            self._file.close()
            raise
        try:
            self._reader = make_reader(self._file, validate_crcs=True)   # chunk CRCs on iteration
            self.header = self._reader.get_header()
            self.summary = self._reader.get_summary()
        except (McapError, struct.error, ValueError, EOFError) as exc:
            self._file.close()
            raise ReaderError(f'{self.path}: not a readable MCAP file ({exc})') from None
        if self.summary is None:
            self._file.close()
            raise ReaderError(f'{self.path}: no summary section; `umis recover {self.path}` rewrites it')
        try:
            self._load_summary()
        except RecordingError:
            self._file.close()
            raise

    def _check_summary_crc(self):
        check_summary_crc(self._file, self.size, self.path)

    def _load_summary(self):
        self.profile = self.header.profile
        stats = self.summary.statistics
        counts = stats.channel_message_counts if stats else {}
        self.topics = {}
        for cid, ch in self.summary.channels.items():
            schema = self.summary.schemas.get(ch.schema_id)
            if schema is None:
                continue
            where = f'{self.path}: topic {ch.topic}'
            self.topics[ch.topic] = TopicInfo(
                ch.topic, schema.name, schema.data.decode('utf-8', 'replace'),
                load_profiles(ch.metadata.get('offered_qos_profiles', ''), where),
                ch.metadata.get('topic_type_hash', ''), cid, int(counts.get(cid, 0)), dict(ch.metadata))
        self.message_count = int(stats.message_count) if stats else 0
        self.start_ns = int(stats.message_start_time) if stats else 0
        self.end_ns = int(stats.message_end_time) if stats else 0
        self.metadata = {}
        try:
            for m in self._reader.iter_metadata():
                self.metadata[m.name] = dict(m.metadata)
        except (McapError, struct.error, ValueError):
            pass

    @property
    def closed(self) -> bool:
        return self._file.closed

    def close(self):
        """Close the file (again: nothing happens)."""
        self._file.close()

    def _check_open(self):
        if self._file.closed:
            raise ReaderError(f'{self.path}: the recording was closed; read its messages inside '
                              f'the `with Recording(...)` block or before close()')

    def __enter__(self):
        self._check_open()
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    @property
    def duration(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9

    def require(self, topics, purpose: str = ''):
        """ReaderError naming every topic of ``topics`` the file lacks (or has no data on)."""
        missing = [t for t in topics if t not in self.topics or self.topics[t].message_count == 0]
        if missing:
            what = f' for {purpose}' if purpose else ''
            raise ReaderError(f'{self.path}: no messages on {", ".join(missing)}{what} '
                              f'(the file has: {", ".join(sorted(self.topics)) or "no topics"})')

    def decoder(self, topic: str) -> Decoder:
        if topic not in self._decoders:
            info = self.topics.get(topic)
            if info is None:
                raise ReaderError(f'{self.path}: no topic {topic}')
            try:
                self._decoders[topic] = Decoder(info.type_name, info.definition)
            except RecordingError as exc:
                raise type(exc)(f'{self.path}: topic {topic}: {exc}') from None
        return self._decoders[topic]

    # --- iteration -----------------------------------------------------------------------
    def messages(self, topics=None, start_ns=None, end_ns=None):
        """An iterator of (TopicInfo, log_time ns, publish_time ns, data bytes) in log-time
        order, of ``topics`` (None: all) with ``start_ns <= log_time < end_ns``."""
        self._check_open()
        return self._messages(topics, start_ns, end_ns)

    def _messages(self, topics, start_ns, end_ns):
        by_id = {info.channel_id: info for info in self.topics.values()}
        try:
            for _, channel, message in self._reader.iter_messages(
                    topics=list(topics) if topics is not None else None,
                    starting_at=start_ns, ending_before=end_ns, log_time_order=True):
                info = by_id.get(channel.id)
                if info is not None:
                    yield info, message.log_time, message.publish_time, message.data
        except (McapError, struct.error, ValueError, EOFError) as exc:
            raise ReaderError(f'{self.path}: damaged data ({exc})') from None

    def decoded(self, topic: str):
        """[(log_time, decoded dict)] of one topic (for the few status messages)."""
        dec = self.decoder(topic)
        raw = [(t, data) for _, t, _, data in self.messages([topic])]
        try:
            return [(t, dec.decode(data)) for t, data in raw]
        except RecordingError as exc:
            raise type(exc)(f'{self.path}: topic {topic}: {exc}') from None

    # --- columns -------------------------------------------------------------------------
    def columns(self, topics, progress=None) -> dict:
        """{topic: {'log_time': (n,), field path: (n,) or (n, k)}} in one pass over the file.

        ``progress(fraction)`` is called as chunks are read.
        """
        self._check_open()
        topics = list(topics)
        for t in topics:
            self.decoder(t)
        wanted = {self.topics[t].channel_id: t for t in topics}
        parts = {cid: [] for cid in wanted}           # (log_times, rows) per chunk
        chunks = sorted(self.summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        if not chunks or any(not c.message_index_offsets and c.message_index_length == 0 for c in chunks):
            self._columns_by_iteration(wanted, parts, progress)
        else:
            done = 0
            total = sum(c.chunk_length for c in chunks) or 1
            for c in chunks:
                if any(cid in c.message_index_offsets for cid in wanted):
                    self._read_chunk(c, wanted, parts)
                done += c.chunk_length
                if progress is not None:
                    progress(done / total)
            self._check_index_counts(wanted, parts)
        out = {}
        for cid, topic in wanted.items():
            out[topic] = self._assemble(topic, parts[cid])
        return out

    def _read_chunk(self, c, wanted, parts):
        try:
            self._read_chunk_unchecked(c, wanted, parts)
        except RecordingError:
            raise
        except Exception as exc:      # zstd, index, struct, memory errors of a damaged file
            raise ReaderError(f'{self.path}: a damaged chunk at byte {c.chunk_start_offset} '
                              f'({type(exc).__name__}: {exc})') from None

    def _read_chunk_unchecked(self, c, wanted, parts):
        if c.chunk_start_offset + c.chunk_length + c.message_index_length > self.size:
            raise ReaderError(f'{self.path}: the chunk at byte {c.chunk_start_offset} runs past '
                              f'the end of the file')
        f = self._file
        f.seek(c.chunk_start_offset)
        raw = f.read(c.chunk_length + c.message_index_length)
        try:
            _, _, _, _, size, _ = _CHUNK_HEAD.unpack_from(raw, 0)
            pos = _CHUNK_HEAD.size
            n = _U32.unpack_from(raw, pos)[0]
            compression = raw[pos + 4:pos + 4 + n].decode()
            pos += 4 + n
            records_len = _U64.unpack_from(raw, pos)[0]
            pos += 8
            records = raw[pos:pos + records_len]
        except struct.error as exc:
            raise ReaderError(f'{self.path}: a damaged chunk at byte {c.chunk_start_offset} ({exc})') from None
        if compression == 'zstd':
            import zstandard
            records = zstandard.ZstdDecompressor().decompress(records, max_output_size=size)
        elif compression == 'lz4':
            import lz4.frame
            records = lz4.frame.decompress(records)
        elif compression:
            raise ReaderError(f'{self.path}: unknown chunk compression {compression!r}')
        crc = _CHUNK_HEAD.unpack_from(raw, 0)[5]
        if crc and zlib.crc32(records) != crc:
            raise ReaderError(f'{self.path}: the chunk at byte {c.chunk_start_offset} fails its CRC')
        data = np.frombuffer(records, dtype=np.uint8)
        for cid in wanted:
            off = c.message_index_offsets.get(cid)
            if off is None:
                continue
            rel = off - c.chunk_start_offset
            # message index record: opcode, length, channel id (u16), entries length (u32)
            entries_len = _U32.unpack_from(raw, rel + 1 + 8 + 2)[0]
            start = rel + 1 + 8 + 2 + 4
            entries = np.frombuffer(raw, dtype='<u8', count=entries_len // 8, offset=start).reshape(-1, 2)
            log_times, offsets = entries[:, 0].astype(np.int64), entries[:, 1].astype(np.int64)
            if len(offsets) and (offsets.min() < 0 or offsets.max() + _MESSAGE_HEAD > len(data)):
                raise ReaderError(f'{self.path}: a message index of the chunk at byte '
                                  f'{c.chunk_start_offset} points outside it')
            self._check_index_entries(c, cid, data, offsets, log_times)
            lengths = np.zeros(len(offsets), dtype=np.int64)
            for k in range(8):
                lengths |= data[offsets + 1 + k].astype(np.int64) << (8 * k)
            data_len = lengths - (_MESSAGE_HEAD - 9)
            if len(offsets) and (data_len.min() < 0 or (offsets + _MESSAGE_HEAD + data_len).max() > len(data)):
                raise ReaderError(f'{self.path}: a message of the chunk at byte '
                                  f'{c.chunk_start_offset} runs past it')
            for L in np.unique(data_len):
                sel = data_len == L
                idx = offsets[sel, None] + _MESSAGE_HEAD + np.arange(L)
                parts[cid].append((log_times[sel], data[idx]))

    def _check_index_entries(self, c, cid, data, offsets, log_times):
        """Each entry of a message index must point at a Message record of its channel with
        its log time; else the index is damaged and reading through it would silently give a
        subset (or other bytes) of the topic."""
        if not len(offsets):
            return
        def u(at, width):
            out = np.zeros(len(at), dtype=np.uint64)
            for k in range(width):
                out |= data[at + k].astype(np.uint64) << np.uint64(8 * k)
            return out
        bad = ((data[offsets] != 0x05) | (u(offsets + 9, 2) != cid)
               | (u(offsets + 15, 8) != log_times.astype(np.uint64)))
        if bad.any():
            k = int(np.argmax(bad))
            raise ReaderError(
                f'{self.path}: the message index of channel {cid} ({self._topic_of(cid)}) in the '
                f'chunk at byte {c.chunk_start_offset} is damaged: {int(bad.sum())} of '
                f'{len(offsets)} entries (the first: entry {k}) do not point at a message of '
                f'that channel and time; `umis recover {self.path}` rebuilds the indexes from '
                f'the data')

    def _topic_of(self, cid) -> str:
        return next((t for t, info in self.topics.items() if info.channel_id == cid), '?')

    def _check_index_counts(self, wanted, parts):
        """The entries read for each topic must number the summary's message count."""
        for cid, topic in wanted.items():
            got = sum(len(times) for times, _ in parts[cid])
            expected = self.topics[topic].message_count
            if self.summary.statistics is not None and got != expected:
                raise ReaderError(
                    f'{self.path}: {topic}: the message indexes list {got} messages, the summary '
                    f'{expected}: a damaged index or summary; `umis recover {self.path}` '
                    f'rebuilds both from the data')

    def _columns_by_iteration(self, wanted, parts, progress):
        groups = {cid: {} for cid in wanted}
        for info, t, _, data in self.messages([wanted[c] for c in wanted]):
            g = groups[info.channel_id].setdefault(len(data), ([], []))
            g[0].append(t)
            g[1].append(data)
        for cid, by_len in groups.items():
            for L, (times, datas) in by_len.items():
                rows = np.frombuffer(b''.join(datas), dtype=np.uint8).reshape(len(datas), L)
                parts[cid].append((np.array(times, dtype=np.int64), rows))
        if progress is not None:
            progress(1.0)

    def _assemble(self, topic, chunks) -> dict:
        dec = self.decoder(topic)
        by_len = {}
        for times, rows in chunks:
            by_len.setdefault(rows.shape[1], []).append((times, rows))
        if not by_len:
            return {'log_time': np.zeros(0, dtype=np.int64)}
        pieces = []
        for L, items in by_len.items():
            times = np.concatenate([t for t, _ in items])
            rows = np.concatenate([r for _, r in items])
            try:
                cols = dec.columns(rows)
            except RecordingError as exc:
                raise type(exc)(f'{self.path}: topic {topic}: {exc}') from None
            cols.pop('_first')
            pieces.append((times, cols))
        times = np.concatenate([t for t, _ in pieces])
        keys = set(pieces[0][1])
        for _, cols in pieces[1:]:
            keys &= set(cols)
        out = {}
        for k in keys:
            arrs = [cols[k] for _, cols in pieces]
            if len({a.shape[1:] for a in arrs}) != 1:
                raise ReaderError(f'{self.path}: {topic} field {k} changes size during the recording')
            out[k] = np.concatenate(arrs)
        order = np.argsort(times, kind='stable')
        out = {k: v[order] for k, v in out.items()}
        out['log_time'] = times[order]
        return out
