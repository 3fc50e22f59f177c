"""The recorder's file writer: rosbag2-compatible MCAP, crash-safe, optionally split.

- Header profile ``ros2``; one schema per type (``ros2msg``, full definition); one channel
  per topic (``cdr``, metadata ``offered_qos_profiles`` and ``topic_type_hash``).
- zstd chunks (768 KiB like rosbag2), chunk and message indexes and statistics in the
  summary when the file is finished.
- Crash safety: the header is flushed at once; :meth:`flush` closes the chunk in progress
  and writes it out. The recorder calls it at least once a second, so a SIGKILL loses at
  most that second (``umis recover`` rewrites such a file). Schemas and channels travel in
  the chunks (the mcap writer's way): a channel reaches the disk with the first flushed chunk
  after it was added, so a topic that never had a message flushed leaves no trace.
- Splits: a new file when the current one passes ``split_size`` bytes or ``split_duration``
  seconds of log time; every file carries all schemas and channels known at its start.
- Never overwrites: an existing output file is an error before anything is written.
- ``with RecordingWriter(path) as w:`` finishes the file when the block ends (an error in it
  included). Writing to a closed writer raises WriterError; closing or flushing it again is
  harmless (the recorder's flush timer may outlive a split part that failed to open).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

from mcap.writer import CompressionType, Writer

from .errors import RecordingError, WriterError

__all__ = ['RecordingWriter', 'ChannelInfo', 'split_name', 'PROFILE', 'LIBRARY']

PROFILE = 'ros2'
LIBRARY = 'umis-recorder'
CHUNK_SIZE = 768 * 1024
_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4, 'none': CompressionType.NONE}


@dataclass
class ChannelInfo:
    topic: str
    type_name: str
    definition: str
    offered_qos_profiles: str
    type_hash: str
    ids: dict = field(default_factory=dict)        # file index -> channel id
    written: int = 0


def split_name(path: str, index: int) -> str:
    """``run.mcap`` -> ``run_0.mcap``, ``run_1.mcap``... (rosbag2's naming)."""
    stem, ext = os.path.splitext(path)
    return f'{stem}_{index}{ext or ".mcap"}'


class RecordingWriter:
    """Write one recording (or its split parts) at ``path``.

    ``compression``: 'zstd', 'lz4' or 'none'; ``chunk_size`` bytes per chunk; ``split_size``
    bytes and ``split_duration`` seconds of log time per part (0: no split).
    """

    def __init__(self, path: str, compression: str = 'zstd', chunk_size: int = CHUNK_SIZE,
                 split_size: int = 0, split_duration: float = 0.0):
        if compression not in _COMPRESSION:
            raise WriterError(f"compression: expected one of {sorted(_COMPRESSION)}, got {compression!r}")
        if split_size < 0 or split_duration < 0:
            raise WriterError('split size and duration must be >= 0 (0: no split)')
        self.path = path
        self.compression = _COMPRESSION[compression]
        self.chunk_size = int(chunk_size)
        self.split_size = int(split_size)
        self.split_duration_ns = int(split_duration * 1e9)
        self.splitting = bool(self.split_size or self.split_duration_ns)
        first = split_name(path, 0) if self.splitting else path
        if os.path.exists(first):
            raise WriterError(f'{first}: exists already; choose another output (nothing was overwritten)')
        if self.splitting:
            import glob
            stem, ext = os.path.splitext(path)
            taken = sorted(glob.glob(f'{glob.escape(stem)}_[0-9]*{ext or ".mcap"}'))
            if taken:
                raise WriterError(f'{taken[0]}: a split part exists already; choose another output '
                                  f'(nothing was overwritten)')
        parent = os.path.dirname(os.path.abspath(first))
        if not os.path.isdir(parent):
            raise WriterError(f'{first}: the directory {parent} does not exist')
        self.files = []                 # every file written (paths)
        self.channels = {}              # topic -> ChannelInfo
        self._schemas = {}              # (file index, type) -> schema id
        self._stream = None
        self._writer = None
        self._index = -1
        self._file_start_ns = None
        self.closed = False
        self._open_next()

    # --- files ---------------------------------------------------------------------------
    def _open_next(self):
        self._index += 1
        path = split_name(self.path, self._index) if self.splitting else self.path
        if os.path.exists(path):
            raise WriterError(f'{path}: exists already (nothing was overwritten)')
        try:
            self._stream = open(path, 'xb')
        except OSError as exc:
            raise WriterError(f'{path}: cannot be created ({exc.strerror or exc})') from None
        self._writer = Writer(self._stream, chunk_size=self.chunk_size, compression=self.compression)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self.files.append(path)
        self._file_start_ns = None
        for info in self.channels.values():
            self._register(info)
        self._writer.flush()

    def _register(self, info: ChannelInfo):
        key = (self._index, info.type_name)
        if key not in self._schemas:
            self._schemas[key] = self._writer.register_schema(
                name=info.type_name, encoding='ros2msg', data=info.definition.encode())
        metadata = {'offered_qos_profiles': info.offered_qos_profiles}
        if info.type_hash:
            metadata['topic_type_hash'] = info.type_hash
        info.ids[self._index] = self._writer.register_channel(
            topic=info.topic, message_encoding='cdr', schema_id=self._schemas[key], metadata=metadata)

    def _finish_current(self, metadata=None):
        if metadata:
            for name, values in metadata.items():
                self._writer.add_metadata(name, {k: str(v) for k, v in values.items()})
        self._writer.finish()
        self._stream.close()

    # --- API -----------------------------------------------------------------------------
    def _closed_error(self, what: str) -> WriterError:
        return WriterError(f'{self.path}: the writer was closed; cannot {what} '
                           f'(open a new RecordingWriter for more)')

    def __enter__(self):
        if self.closed:
            raise self._closed_error('enter a with block')
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def add_channel(self, topic: str, type_name: str, definition: str, offered_qos_profiles: str,
                    type_hash: str = '') -> ChannelInfo:
        """The channel of ``topic`` (added once; again: the same ChannelInfo)."""
        if self.closed:
            raise self._closed_error(f'add the topic {topic}')
        if not definition.strip():
            raise WriterError(f'{topic}: empty message definition for {type_name}')
        if topic in self.channels:
            return self.channels[topic]
        info = ChannelInfo(topic, type_name, definition, offered_qos_profiles, type_hash)
        self.channels[topic] = info
        self._register(info)
        self._writer.flush()                    # the channel reaches the disk before its data
        return info

    def write(self, info: ChannelInfo, log_time: int, publish_time: int, data, sequence: int = 0):
        """One message; times in ns (log time: the recording's clock)."""
        if self.closed:
            raise self._closed_error(f'write on {info.topic}')
        if self.splitting:
            if self._file_start_ns is None:
                self._file_start_ns = log_time
            elif self.split_duration_ns and log_time - self._file_start_ns >= self.split_duration_ns:
                self._rotate()
                self._file_start_ns = log_time
            elif self.split_size and self._stream.tell() >= self.split_size:
                self._rotate()                       # to within one chunk of the size asked
                self._file_start_ns = log_time
        self._writer.add_message(info.ids[self._index], log_time, data, publish_time,
                                 sequence & 0xFFFFFFFF)
        info.written += 1

    def _rotate(self):
        self._finish_current()
        try:
            self._open_next()
        except (RecordingError, OSError) as exc:
            self.closed = True                  # the finished parts stay valid
            raise WriterError(f'{self.path}: cannot open the next split part: {exc}') from None

    def flush(self):
        """Close the chunk in progress and push everything to the OS (crash safety); after
        close: nothing to do."""
        if not self.closed:
            self._writer.flush()

    def close(self, metadata: dict = None) -> list:
        """Finish the file (summary, indexes, statistics); ``metadata``: {name: {key: value}}.

        Returns every file written; closing again only returns them."""
        if not self.closed:
            self._finish_current(metadata)
            self.closed = True
        return list(self.files)
