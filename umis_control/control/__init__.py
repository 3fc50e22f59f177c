"""The control PC's side without ROS (001 chapter 7): gains, control laws, the cycle logic."""
from .gains import (Gains, hand_tuned_gains, natural_frequency_gains, response_time_factor,
                    response_time_gains, response_time_pid_gains)
from .laws import FRICTION_COMPENSATIONS, ComputedTorque, ControlLaw, IndependentPID
from .supervisor import CycleResult, Event, Mode, ReferenceSample, Supervisor

__all__ = ['Gains', 'hand_tuned_gains', 'natural_frequency_gains', 'response_time_gains',
           'response_time_pid_gains', 'response_time_factor', 'ControlLaw', 'ComputedTorque',
           'IndependentPID', 'FRICTION_COMPENSATIONS', 'Supervisor', 'ReferenceSample',
           'CycleResult', 'build_law', 'LAWS', 'GAINS', 'Mode', 'Event']

# the choices, named once: the controller node's parameters, the CLI and build_law use these
LAWS = ('computed_torque', 'computed_torque_pid', 'independent_pid')
GAINS = ('hand_tuned', 'natural_frequency', 'response_time')


def build_law(model, law: str, gains: str, period: float, friction: str = 'coulomb',
              friction_velocity: str = 'desired', q_start=None):
    """A control law by name, its gains from the description's control settings.

    ``law``: 'computed_torque', 'computed_torque_pid' or 'independent_pid'; ``gains``:
    'hand_tuned', 'natural_frequency' or 'response_time' (PD part; the PID laws take their
    integral from the triple pole of ``pid_response_time``). The independent PID scales by
    M_ii(q_start).
    """
    import numpy as np
    from umis_control.model import mass_matrix
    c = model.description.control
    dof = model.dof
    if law == 'independent_pid':
        g = response_time_pid_gains(c.pid_response_time, dof)
        if q_start is None:
            raise ValueError('independent_pid: needs the start configuration (inertia M_ii)')
        inertia = np.diag(mass_matrix(model, q_start)).copy()
        return IndependentPID(model, g, period, inertia,
                              integral_limit=c.integral_limit * inertia)
    if gains == 'hand_tuned':
        g = hand_tuned_gains(c.hand_tuned_kp, c.hand_tuned_kv, dof=dof)
    elif gains == 'natural_frequency':
        g = natural_frequency_gains(c.natural_frequency, dof=dof)
    elif gains == 'response_time':
        g = response_time_gains(c.response_time, dof)
    else:
        raise ValueError(f'gains: expected one of {", ".join(GAINS)}, got {gains!r}')
    if law == 'computed_torque_pid':
        pid = response_time_pid_gains(c.pid_response_time, dof)
        g = Gains(g.kp, g.kv, pid.ki, g.method + '+integral')
    elif law != 'computed_torque':
        raise ValueError(f'law: expected one of {", ".join(LAWS)}, got {law!r}')
    return ComputedTorque(model, g, period, friction, friction_velocity,
                          integral_limit=c.integral_limit)
