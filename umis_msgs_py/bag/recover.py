"""Rewrite a truncated recording (a killed recorder) into a valid, finished MCAP file.

A killed writer leaves no summary, footer or closing magic. The records before the cut are
intact: the header, the schemas and channels (flushed first), and every chunk closed before
the kill (the recorder closes one at least every second). They are read in file order until
the first incomplete record and written to a new file with its summary and indexes. The
input is never modified.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

from mcap.exceptions import McapError
from mcap.reader import StreamReader
from mcap.records import Channel, Header, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from .errors import ReaderError, WriterError
from .reader import check_mcap_magic

__all__ = ['recover', 'RecoveryReport', 'recovered_name']


@dataclass
class RecoveryReport:
    source: str
    output: str
    messages: int
    channels: int
    start_ns: int
    end_ns: int
    complete: bool           # the source was already a finished file
    stopped_at: str          # why reading stopped

    @property
    def duration(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9 if self.messages else 0.0


def recovered_name(path: str) -> str:
    stem, ext = os.path.splitext(path)
    return f'{stem}.recovered{ext or ".mcap"}'


def recover(path: str, output: str = '') -> RecoveryReport:
    """Rewrite ``path`` into ``output`` (default: ``<stem>.recovered.mcap``).

    ReaderError if ``path`` is not MCAP or holds not even its header; WriterError if the
    output exists, is the input, or cannot be created.
    """
    check_mcap_magic(path)
    output = output or recovered_name(path)
    if os.path.abspath(output) == os.path.abspath(path):
        raise WriterError(f'{output}: the output must differ from the input {path}')
    if os.path.exists(output):
        raise WriterError(f'{output}: exists already; nothing was overwritten (give another output)')
    schemas, channels, header = {}, {}, None
    count, start, end, complete, stopped = 0, None, None, False, 'end of file'
    try:
        dst = open(output, 'xb')
    except OSError as exc:
        raise WriterError(f'{output}: cannot be created ({exc.strerror or exc})') from None
    with open(path, 'rb') as src, dst:
        writer = None
        schema_ids, channel_ids = {}, {}
        try:
            for record in StreamReader(src, skip_magic=False, validate_crcs=True).records:
                if isinstance(record, Header):
                    header = record
                    writer = Writer(dst, compression=CompressionType.ZSTD)
                    writer.start(profile=record.profile, library=record.library or 'umis-recover')
                elif writer is None:
                    raise ReaderError(f'{path}: no header record at the start')
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                    if record.id not in schema_ids and record.id != 0:
                        schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
                elif isinstance(record, Channel):
                    channels[record.id] = record
                    if record.id not in channel_ids:
                        channel_ids[record.id] = writer.register_channel(
                            record.topic, record.message_encoding,
                            schema_ids.get(record.schema_id, 0), record.metadata)
                elif isinstance(record, Message):
                    cid = channel_ids.get(record.channel_id)
                    if cid is None:
                        continue
                    writer.add_message(cid, record.log_time, record.data, record.publish_time,
                                       record.sequence)
                    count += 1
                    start = record.log_time if start is None else min(start, record.log_time)
                    end = record.log_time if end is None else max(end, record.log_time)
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, record.metadata)
                elif type(record).__name__ == 'Footer':
                    complete = True
        except (McapError, EOFError, ValueError, KeyError, OSError, AssertionError) as exc:
            stopped = f'cut at an incomplete record ({type(exc).__name__}: {exc})'.strip()
        except Exception as exc:     # the mcap stream reader raises plain errors on a cut
            stopped = f'cut at an incomplete record ({type(exc).__name__}: {exc})'
        if writer is None or header is None:
            dst.close()
            os.unlink(output)
            raise ReaderError(f'{path}: not even the header could be read; nothing saved')
        writer.finish()
    return RecoveryReport(path, output, count, len(channel_ids), start or 0, end or 0,
                          complete, stopped)
