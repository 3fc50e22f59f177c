"""The named choices of the control laws, as enums validated once (no strings compared later).

Each enum's values are the strings of the controller node's parameters and the CLI's options;
:func:`parse_choice` turns such a string (or a member) into the member, or raises a
ValueError naming the bad value and the valid ones.
"""
from __future__ import annotations

from enum import StrEnum
from typing import TypeVar

__all__ = ['GainsMethod', 'FrictionCompensation', 'FrictionVelocity', 'parse_choice',
           'choice_values']

E = TypeVar('E', bound=StrEnum)


class GainsMethod(StrEnum):
    """How the PD gains of tau' are chosen (001 §7.3.1, §9.3.2); values from config `control`."""
    HAND_TUNED = 'hand_tuned'                 # (9.6), (9.7): control.hand_tuned
    NATURAL_FREQUENCY = 'natural_frequency'   # method 1 (7.10): control.natural_frequency
    RESPONSE_TIME = 'response_time'           # method 2 (7.17): control.response_time


class FrictionCompensation(StrEnum):
    """The friction term F of the computed-torque law (7.3)."""
    NONE = 'none'           # the seed's simulation (§9.3)
    COULOMB = 'coulomb'     # the robot (§10.2), eq. (5.18)
    FULL = 'full'           # Coulomb and viscous, eq. (5.19)


class FrictionVelocity(StrEnum):
    """Whose velocity gives the friction term its sign and size."""
    DESIRED = 'desired'     # the reference's qd_d
    MEASURED = 'measured'   # the boards' qd


def choice_values(enum: type[E]) -> tuple:
    """The members' values, in order: the choices a parameter or an option offers."""
    return tuple(member.value for member in enum)


def parse_choice(enum: type[E], value, what: str) -> E:
    """``value`` (a member or its string) as a member of ``enum``; ValueError naming the choices."""
    try:
        return enum(value)
    except ValueError:
        raise ValueError(f'{what}: expected one of {", ".join(choice_values(enum))}, '
                         f'got {value!r}') from None
