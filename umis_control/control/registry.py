"""The registry of control laws: a name, the class that builds that law.

A law is one class: it declares its ``name`` and a ``build(model, options)`` class method,
and one line, ``@register_law``, enters it here. :func:`umis_control.control.build_law`
looks the name up; the node's and the CLI's choices (``LAWS``) are the registered names.
"""
from __future__ import annotations

from typing import NamedTuple, Optional

import numpy as np

from .choices import FrictionCompensation, FrictionVelocity, GainsMethod

__all__ = ['LawOptions', 'LawRegistry', 'LAW_REGISTRY', 'register_law']


class LawOptions(NamedTuple):
    """What every law's builder gets besides the model: choices validated once, the period."""
    gains: GainsMethod                        # PD gains, from the description's control section
    period: float                             # s, the control period
    friction: FrictionCompensation            # the friction term F (7.3)
    friction_velocity: FrictionVelocity       # whose velocity F uses
    q_start: Optional[np.ndarray] = None      # rad, the configuration a run starts from


class LawRegistry:
    """Names -> law classes, in the order they were registered."""

    def __init__(self):
        self._laws = {}

    def register(self, law_class):
        """Enter ``law_class`` under its ``name`` (usable as a class decorator); returns it."""
        name = getattr(law_class, 'name', None)
        if not isinstance(name, str) or not name:
            raise TypeError(f'control law {law_class.__name__}: needs a class attribute `name`')
        if name in self._laws:
            raise ValueError(f'control law {name!r} is registered already '
                             f'(by {self._laws[name].__name__})')
        if not callable(getattr(law_class, 'build', None)):
            raise TypeError(f'control law {name!r}: needs a class method build(model, options)')
        self._laws[name] = law_class
        return law_class

    def unregister(self, name: str):
        self._laws.pop(str(name), None)

    def names(self) -> tuple:
        return tuple(self._laws)

    def law_class(self, name) -> type:
        try:
            return self._laws[name]
        except (KeyError, TypeError):
            raise ValueError(f'law: expected one of {", ".join(self._laws)}, got {name!r}') from None

    def build(self, model, name, options: LawOptions):
        return self.law_class(name).build(model, options)


LAW_REGISTRY = LawRegistry()
register_law = LAW_REGISTRY.register
