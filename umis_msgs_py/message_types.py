"""Message classes by type name, for the ROS shells that handle types found at run time.

``message_class('sensor_msgs/msg/JointState')`` imports ``sensor_msgs.msg`` and returns its
``JointState``. No ROS import here: the message package is imported on the call only.
"""
from __future__ import annotations

import importlib

__all__ = ['message_class']


def message_class(type_name: str):
    """The Python class of ``type_name`` ('pkg/msg/Type').

    ValueError if the name is not of three parts; ImportError if the package is not
    installed; AttributeError if it has no such type.
    """
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
