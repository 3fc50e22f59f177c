"""Rewrite a truncated or damaged recording into a valid, finished MCAP file.

A killed writer leaves no summary, footer or closing magic. The records before the cut are
intact: the header, the schemas and channels (flushed first), and every chunk closed before
the kill (the recorder closes one at least every second). They are read in file order until
the first incomplete record (a damaged record between chunks is passed over to the next chunk
that reads whole and passes its CRC) and written to a new file with its summary and indexes.

A finished file whose summary passes its CRC is read through the summary's chunk index
instead: every chunk at its offset, checked against its CRC, whatever the message indexes
between them hold (a damaged index loses nothing); a damaged chunk is reported and passed
over. The input is never modified.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

from mcap.reader import StreamReader, make_reader
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, Writer

from .errors import ReaderError, WriterError
from .reader import MAGIC, check_mcap_magic, check_summary_crc

__all__ = ['recover', 'RecoveryReport', 'recovered_name']


@dataclass
class RecoveryReport:
    source: str
    output: str
    messages: int
    channels: int
    start_ns: int
    end_ns: int
    complete: bool           # the source was a finished file and nothing of it was lost
    stopped_at: str          # why reading stopped ('end of file' when nothing was cut)
    skipped: list = field(default_factory=list)   # (from, to) byte spans of damage passed over

    @property
    def duration(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9 if self.messages else 0.0


def recovered_name(path: str) -> str:
    stem, ext = os.path.splitext(path)
    return f'{stem}.recovered{ext or ".mcap"}'


class _Copy:
    """The records read, written to the output as they come (ids remapped, once each)."""

    def __init__(self, dst, header: Header):
        self.writer = Writer(dst, compression=CompressionType.ZSTD)
        self.writer.start(profile=header.profile, library=header.library or 'umis-recover')
        self.schema_ids, self.channel_ids = {}, {}
        self.count, self.start, self.end = 0, None, None

    def take(self, record):
        w = self.writer
        if isinstance(record, Schema):
            if record.id not in self.schema_ids and record.id != 0:
                self.schema_ids[record.id] = w.register_schema(record.name, record.encoding, record.data)
        elif isinstance(record, Channel):
            if record.id not in self.channel_ids:
                self.channel_ids[record.id] = w.register_channel(
                    record.topic, record.message_encoding, self.schema_ids.get(record.schema_id, 0),
                    record.metadata)
        elif isinstance(record, Message):
            cid = self.channel_ids.get(record.channel_id)
            if cid is None:
                return
            w.add_message(cid, record.log_time, record.data, record.publish_time, record.sequence)
            self.count += 1
            self.start = record.log_time if self.start is None else min(self.start, record.log_time)
            self.end = record.log_time if self.end is None else max(self.end, record.log_time)
        elif isinstance(record, Metadata):
            w.add_metadata(record.name, record.metadata)


def recover(path: str, output: str = '') -> RecoveryReport:
    """Rewrite ``path`` into ``output`` (default: ``<stem>.recovered.mcap``).

    ReaderError if ``path`` is not MCAP or holds not even its header; WriterError if the
    output exists, is the input, or cannot be created.
    """
    size = check_mcap_magic(path)
    output = output or recovered_name(path)
    if os.path.abspath(output) == os.path.abspath(path):
        raise WriterError(f'{output}: the output must differ from the input {path}')
    if os.path.exists(output):
        raise WriterError(f'{output}: exists already; nothing was overwritten (give another output)')
    try:
        dst = open(output, 'xb')
    except OSError as exc:
        raise WriterError(f'{output}: cannot be created ({exc.strerror or exc})') from None
    with open(path, 'rb') as src, dst:
        summary = _sound_summary(src, size, path)
        if summary is not None:
            copy, complete, stopped, skipped = _through_summary(src, summary, dst)
        else:
            copy, complete, stopped, skipped = _in_file_order(src, dst, path)
        if copy is None:
            dst.close()
            os.unlink(output)
            raise ReaderError(f'{path}: not even the header could be read; nothing saved')
        copy.writer.finish()
    return RecoveryReport(path, output, copy.count, len(copy.channel_ids), copy.start or 0,
                          copy.end or 0, complete and not skipped, stopped, skipped)


def _sound_summary(src, size, path):
    """(header, summary, metadata) of a finished file whose summary passes its CRC, or None."""
    src.seek(max(0, size - 8))
    if size < 16 or src.read(8) != MAGIC:
        return None
    try:
        check_summary_crc(src, size, path)
        src.seek(0)
        reader = make_reader(src, validate_crcs=True)
        header, summary = reader.get_header(), reader.get_summary()
        metadata = list(reader.iter_metadata())
    except Exception:                 # any damage: read in file order instead
        return None
    if summary is None or not summary.chunk_indexes:
        return None
    return header, summary, metadata


def _through_summary(src, sound, dst):
    header, summary, metadata = sound
    copy = _Copy(dst, header)
    for record in list(summary.schemas.values()) + list(summary.channels.values()):
        copy.take(record)
    skipped = []
    for c in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        src.seek(c.chunk_start_offset)
        try:
            chunk = next(iter(StreamReader(src, skip_magic=True, emit_chunks=True).records))
            if not isinstance(chunk, Chunk):
                raise ValueError('not a chunk record')
            records = breakup_chunk(chunk, validate_crc=True)
        except Exception:
            skipped.append((c.chunk_start_offset, c.chunk_start_offset + c.chunk_length))
            continue
        for record in records:
            copy.take(record)
    for m in metadata:
        copy.take(m)
    return copy, True, 'end of file', skipped


def _in_file_order(src, dst, path):
    copy, complete, stopped, skipped = None, False, 'end of file', []
    position, first = 0, True
    while True:
        src.seek(position)
        last_good = position
        problem = ''
        try:
            for record in StreamReader(src, skip_magic=not first, validate_crcs=True).records:
                first = False
                if isinstance(record, Header):
                    copy = _Copy(dst, record)
                elif copy is None:
                    raise ReaderError(f'{path}: no header record at the start')
                elif type(record).__name__ == 'Footer':
                    complete = True
                else:
                    copy.take(record)
                last_good = src.tell()
            break
        except Exception as exc:     # the mcap stream reader raises plain errors on a cut
            problem = f'{type(exc).__name__}: {exc}'.strip()
        if copy is None:
            break
        # a damaged record between chunks: go on at the next chunk that reads whole and passes
        # its CRC; a cut file has none after the cut, and stops here
        resume = _next_chunk(src, last_good + 1)
        if resume is None:
            stopped = f'cut at an incomplete record ({problem})'
            break
        skipped.append((last_good, resume))
        position = resume
    return copy, complete, stopped, skipped


def _next_chunk(src, offset: int, window: int = 1 << 20):
    """The offset of the first chunk record at or after ``offset`` that reads whole and
    passes its CRC, or None."""
    src.seek(0, os.SEEK_END)
    size = src.tell()
    at = offset
    while at < size:
        src.seek(at)
        block = src.read(window)
        k = block.find(b'\x06')
        if k < 0:
            at += len(block)
            continue
        candidate = at + k
        src.seek(candidate)
        try:
            chunk = next(iter(StreamReader(src, skip_magic=True, emit_chunks=True).records))
            if isinstance(chunk, Chunk):
                breakup_chunk(chunk, validate_crc=True)
                return candidate
        except Exception:
            pass
        at = candidate + 1
    return None
