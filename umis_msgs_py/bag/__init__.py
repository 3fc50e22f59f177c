"""Recordings as rosbag2-compatible MCAP files, without ROS imports.

- :mod:`.schema`: message definitions and type hashes from the installed ``.msg`` files.
- :mod:`.qos`: QoS profiles as rosbag2 writes them (``offered_qos_profiles``).
- :mod:`.cdr`: a CDR decoder driven by the definition text stored in the file.
- :mod:`.writer`: the recorder's file writer (zstd chunks, flush policy, splits, counts).
- :mod:`.reader`: open and check a recording, iterate it, read topics as columns (fast).
- :mod:`.recover`: rewrite a truncated recording into a valid one.
"""
from .errors import RecordingError

__all__ = ['RecordingError']
