"""The one error type of the recording tools: its message names the file, topic or type."""


class RecordingError(Exception):
    """A recording cannot be written, read or used as asked; the message says why."""
