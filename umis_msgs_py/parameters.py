"""Declarative parameter schemas of the nodes, without ROS (as joint_trajectory_controller's).

A node's parameters are one :class:`ParameterSchema`: name, default (which fixes the type),
description, and the constraints (``choices``, a closed range ``low``..``high``, a ``check``
returning an error text). The ROS shell (:func:`umis_msgs_py.params.declare_schema`) turns
each entry into a declared parameter whose ``ParameterDescriptor`` carries the description,
the range and the choices, then calls :meth:`ParameterSchema.validate` once, at start-up: a
bad value stops the node before it publishes anything, naming the parameter, what it accepts
and what it got. Tests validate a schema directly, without a node.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, Callable, Optional, Tuple

__all__ = ['Parameter', 'ParameterSchema', 'ParameterError', 'MODES']

MODES = ('lockstep', 'realtime')


class ParameterError(ValueError):
    """A parameter's value is outside what its schema accepts."""


@dataclass(frozen=True)
class Parameter:
    name: str
    default: Any
    description: str
    choices: Tuple = ()
    low: Optional[float] = None          # closed range, in the parameter's unit
    high: Optional[float] = None
    check: Optional[Callable[[Any], Optional[str]]] = None   # returns an error text or None

    def constraints(self) -> str:
        """The constraints in words (the descriptor's ``additional_constraints``)."""
        parts = []
        if self.choices:
            parts.append('one of ' + ', '.join(map(str, self.choices)))
        if self.low is not None and self.high is not None:
            parts.append(f'{self.low}..{self.high}')
        elif self.low is not None:
            parts.append(f'>= {self.low}')
        elif self.high is not None:
            parts.append(f'<= {self.high}')
        return '; '.join(parts)

    def error(self, value) -> Optional[str]:
        """Why ``value`` is not acceptable, or None."""
        if self.choices and value not in self.choices:
            return f'expected one of {", ".join(map(str, self.choices))}, got {value!r}'
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if isinstance(value, float) and math.isnan(value):
                return 'got NaN'
            if self.low is not None and value < self.low:
                return f'must be >= {self.low}, got {value!r}'
            if self.high is not None and value > self.high:
                return f'must be <= {self.high}, got {value!r}'
        if self.check is not None:
            return self.check(value)
        return None


class ParameterSchema:
    """A node's parameters, in declaration order."""

    def __init__(self, *parameters: Parameter):
        names = [p.name for p in parameters]
        if len(set(names)) != len(names):
            raise ValueError(f'parameter schema: a name is declared twice: {names}')
        self.parameters = parameters

    def __iter__(self):
        return iter(self.parameters)

    def __getitem__(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    def defaults(self) -> dict:
        return {p.name: p.default for p in self.parameters}

    def validate(self, values: dict) -> SimpleNamespace:
        """The values as attributes, every constraint checked; the first bad value raises
        :class:`ParameterError` naming the parameter."""
        unknown = set(values) - {p.name for p in self.parameters}
        if unknown:
            raise ParameterError(f'unknown parameter(s): {", ".join(sorted(unknown))}')
        out = {}
        for p in self.parameters:
            value = values.get(p.name, p.default)
            why = p.error(value)
            if why:
                raise ParameterError(f'parameter {p.name}: {why}')
            out[p.name] = value
        return SimpleNamespace(**out)
