"""The errors of the recording tools: one base, a subclass per side; messages name the file,
topic or type and say what to do.

Catch :class:`RecordingError` for "any recording problem"; catch a subclass to tell them apart:

- :class:`ReaderError`: a recording cannot be opened, read or decoded (missing, not MCAP,
  truncated, damaged, a closed :class:`~umis_msgs_py.bag.reader.Recording`).
- :class:`WriterError`: a recording cannot be written (bad options, an existing output, a
  closed :class:`~umis_msgs_py.bag.writer.RecordingWriter`, a split part that cannot open).
- :class:`DefinitionError`: a message type is unknown here or its ``.msg`` definition cannot
  be parsed (the schema side, shared by writing and reading).
"""

__all__ = ['RecordingError', 'ReaderError', 'WriterError', 'DefinitionError']


class RecordingError(Exception):
    """A recording cannot be written, read or used as asked; the message says why."""


class ReaderError(RecordingError):
    """A recording cannot be opened, read or decoded; the message names the file."""


class WriterError(RecordingError):
    """A recording cannot be written; the message names the file or the option."""


class DefinitionError(RecordingError):
    """A message type is unknown or its definition text cannot be parsed; names the type."""
