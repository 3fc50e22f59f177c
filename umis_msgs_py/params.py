"""Parameter declaration with descriptions, read once at start-up (the ROS side of
umis_msgs_py.parameters)."""
from __future__ import annotations

import re

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

from umis_msgs_py.parameters import ParameterError, ParameterSchema


class StartupError(Exception):
    """A node's parameters or configuration are invalid: it refuses to start."""


def declare(node, name: str, default, description: str, read_only: bool = True):
    """Declare a parameter with its description and return its value."""
    node.declare_parameter(name, default, ParameterDescriptor(description=description,
                                                              read_only=read_only))
    return node.get_parameter(name).value


def descriptor(p) -> ParameterDescriptor:
    """A schema entry as ROS describes it (``ros2 param describe``): the description, the
    choices in words, a closed numeric range when both bounds are set."""
    d = ParameterDescriptor(description=p.description, read_only=True,
                            additional_constraints=p.constraints())
    if p.low is not None and p.high is not None and not isinstance(p.default, bool):
        if isinstance(p.default, int):
            d.integer_range = [IntegerRange(from_value=int(p.low), to_value=int(p.high), step=1)]
        elif isinstance(p.default, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(p.low),
                                                         to_value=float(p.high), step=0.0)]
    return d


def declare_schema(node, schema: ParameterSchema, **defaults):
    """Declare every parameter of ``schema`` (``defaults``: per-instance defaults, e.g. a
    board's axis), then validate them once: a bad value raises :class:`StartupError` naming
    the parameter, before the node does anything."""
    values = {}
    for p in schema:
        default = defaults.get(p.name, p.default)
        try:
            node.declare_parameter(p.name, default, descriptor(p))
        except InvalidParameterTypeException:
            raise StartupError(f'parameter {p.name}: expected a {type(p.default).__name__} '
                               f'({p.description})') from None
        except InvalidParameterValueException as exc:
            got = re.search(r'value \((.*?)\) for parameter', str(exc))
            raise StartupError(f'parameter {p.name}: expected {p.constraints()}, got '
                               f'{got.group(1) if got else "a value out of range"}') from None
        values[p.name] = node.get_parameter(p.name).value
    try:
        return schema.validate(values)
    except ParameterError as exc:
        raise StartupError(str(exc)) from None
