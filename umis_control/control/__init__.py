"""The control PC's side without ROS (001 chapter 7): gains, control laws, the cycle logic."""
from .choices import FrictionCompensation, FrictionVelocity, GainsMethod, choice_values, parse_choice
from .gains import (Gains, gains_from_settings, hand_tuned_gains, natural_frequency_gains,
                    response_time_factor, response_time_gains, response_time_pid_gains)
from .laws import (FRICTION_COMPENSATIONS, ComputedTorque, ComputedTorquePID, ControlLaw,
                   IndependentPID)
from .registry import LAW_REGISTRY, LawOptions, LawRegistry, register_law
from .supervisor import CycleResult, Event, Mode, ReferenceSample, Supervisor

__all__ = ['Gains', 'hand_tuned_gains', 'natural_frequency_gains', 'response_time_gains',
           'response_time_pid_gains', 'response_time_factor', 'gains_from_settings',
           'ControlLaw', 'ComputedTorque', 'ComputedTorquePID', 'IndependentPID',
           'GainsMethod', 'FrictionCompensation', 'FrictionVelocity', 'parse_choice',
           'LawOptions', 'LawRegistry', 'LAW_REGISTRY', 'register_law',
           'FRICTION_COMPENSATIONS', 'Supervisor', 'ReferenceSample',
           'CycleResult', 'build_law', 'LAWS', 'GAINS', 'Mode', 'Event']

# the choices as strings, named once: the controller node's parameters and the CLI use these
LAWS = LAW_REGISTRY.names()     # the laws registered when the package is imported
GAINS = choice_values(GainsMethod)


def build_law(model, law, gains, period: float, friction=FrictionCompensation.COULOMB,
              friction_velocity=FrictionVelocity.DESIRED, q_start=None) -> ControlLaw:
    """A registered control law by name, its gains from the description's control settings.

    ``law``: a name of the registry (``LAWS``); ``gains``, ``friction``,
    ``friction_velocity``: a :class:`GainsMethod`, :class:`FrictionCompensation`,
    :class:`FrictionVelocity` or its string. The PID laws take their integral from the triple
    pole of ``pid_response_time``; the independent PID scales by M_ii(q_start).
    """
    law_class = LAW_REGISTRY.law_class(law)
    options = LawOptions(gains=parse_choice(GainsMethod, gains, 'gains'), period=period,
                         friction=parse_choice(FrictionCompensation, friction,
                                               'friction compensation'),
                         friction_velocity=parse_choice(FrictionVelocity, friction_velocity,
                                                        'friction velocity'),
                         q_start=q_start)
    return law_class.build(model, options)
