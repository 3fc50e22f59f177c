"""Parameter declaration with descriptions, read once at start-up."""
from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor


def declare(node, name: str, default, description: str, read_only: bool = True):
    """Declare a parameter with its description and return its value."""
    node.declare_parameter(name, default, ParameterDescriptor(description=description,
                                                              read_only=read_only))
    return node.get_parameter(name).value


class StartupError(Exception):
    """A node's parameters or configuration are invalid: it refuses to start."""
