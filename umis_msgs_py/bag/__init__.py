"""Recordings as rosbag2-compatible MCAP files, without ROS imports.

- :mod:`.errors`: :class:`RecordingError` and its subclasses :class:`ReaderError`,
  :class:`WriterError`, :class:`DefinitionError`.
- :mod:`.msgdef`: the one parser of ``.msg`` definition text (fields, nested types).
- :mod:`.schema`: message definitions and type hashes from the installed ``.msg`` files.
- :mod:`.qos`: QoS profiles as rosbag2 writes them (``offered_qos_profiles``).
- :mod:`.cdr`: a CDR decoder driven by the definition text stored in the file.
- :mod:`.writer`: the recorder's file writer (zstd chunks, flush policy, splits, counts).
- :mod:`.reader`: open and check a recording, iterate it, read topics as columns (fast).
- :mod:`.recover`: rewrite a truncated recording into a valid one.

``from umis_msgs_py.bag import Recording, RecordingWriter`` works; the two (and numpy and
mcap with them) are imported on first use, so importing the package for its errors stays
light::

    with RecordingWriter('run.mcap') as w:
        ...
    with Recording('run.mcap') as rec:
        ...
"""
from .errors import DefinitionError, ReaderError, RecordingError, WriterError

__all__ = ['RecordingError', 'ReaderError', 'WriterError', 'DefinitionError',
           'Recording', 'TopicInfo', 'RecordingWriter']

_LAZY = {'Recording': '.reader', 'TopicInfo': '.reader', 'RecordingWriter': '.writer'}


def __getattr__(name):
    """The reader's and the writer's classes on first use (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    from importlib import import_module
    value = getattr(import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
