"""The controller node's parameters, its start-up and its status report, without ROS.

:data:`CONTROLLER_PARAMETERS` is the node's schema; :func:`build_controller` turns validated
parameters and the robot description into a warmed-up :class:`ControllerCycle` (a bad law
or gains name fails here, at start-up, not at the first cycle); :func:`status_report` is
what the controller says of a cycle on its status topic.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from umis_msgs_py.parameters import MODES, Parameter, ParameterSchema

from . import FRICTION_COMPENSATIONS, GAINS, LAWS, Event, FrictionVelocity, Mode, build_law, choice_values
from .cycle import ControllerCycle
from .supervisor import Tolerances
from .tool_point import ToolPoint

__all__ = ['CONTROLLER_PARAMETERS', 'Controller', 'build_controller', 'status_report', 'warm_up']

CONTROLLER_PARAMETERS = ParameterSchema(
    Parameter('config', '', 'robot description YAML (empty: the shipped UMIS file)'),
    Parameter('law', 'computed_torque', f'control law: {", ".join(LAWS)}', choices=LAWS),
    Parameter('gains', 'hand_tuned', f'PD gains: {", ".join(GAINS)} (config control section)',
              choices=GAINS),
    Parameter('friction_compensation', 'coulomb',
              f'friction term F of the law: {", ".join(FRICTION_COMPENSATIONS)}',
              choices=tuple(FRICTION_COMPENSATIONS)),
    Parameter('friction_velocity', 'desired', 'velocity whose sign F uses: '
              f'{", ".join(choice_values(FrictionVelocity))}', choices=choice_values(FrictionVelocity)),
    Parameter('mode', 'lockstep', "'lockstep' (wait for due reference samples) or 'realtime'",
              choices=MODES),
    Parameter('max_data_age', 0.0, 'sim seconds; older board data stops a move (0: from the config)',
              low=0.0),
    Parameter('payload_mass', 0.0, 'kg at the tool point, known to the model (the law)', low=0.0),
    Parameter('fidelity', '', "a profile of the description's fidelity: section (the emulated "
              "robot's imperfections): the model's masses and inertias off the arm's and the PID "
              "baseline's settings from it ('': the description as it is)"),
)


@dataclass
class Controller:
    cycle: ControllerCycle
    model: object                # the RobotModel the law uses (with the known payload)
    status_every: int            # cycles between two status reports (1 s)
    summary: str                 # one line for the log at start


def build_controller(p, description) -> Controller:
    """The controller's cycle from validated parameters ``p`` and the description; raises
    ValueError (or KeyError) naming what is wrong."""
    from umis_control.model import gravity_torque, tool_pose
    from umis_control.model.payload import with_payload
    from umis_control.model.robot import RobotModel
    if p.fidelity:                    # the controller's part of the profile (its model error)
        from umis_sim.fidelity import controller_description
        description = controller_description(description, p.fidelity)
    model = RobotModel.from_description(with_payload(description, p.payload_mass))
    period = 1.0 / description.control.rate

    def make_law(q_start):
        return build_law(model, p.law, p.gains, period, p.friction_compensation,
                         p.friction_velocity, q_start=q_start)
    q0 = np.array(description.pose(description.poses[0][0])) if description.poses \
        else 0.5 * (model.lower_limits + model.upper_limits)
    warm = make_law(q0)
    # warm up (compiled kernels load on their first call): the first real cycle is on time,
    # which real-time mode's 10 ms watchdog needs
    zero = np.zeros(model.dof)
    warm.torque(q0, zero, q0, zero, zero)
    tool_pose(model, q0)
    gravity_torque(model, q0)
    tool_point = ToolPoint(model)               # tool_pose(model, q)[:3, 3], compiled
    tool_point.pose(q0)

    def make_cycle():
        return ControllerCycle(
            model, make_law, period=period,
            max_data_age=p.max_data_age or description.control.max_data_age,
            lockstep=p.mode == 'lockstep', tolerances=Tolerances.from_settings(description.control),
            encoder_resolution=[2 * np.pi / j.drive.encoder_counts_per_rev for j in description.joints],
            tool_position=tool_point, gravity=lambda x: gravity_torque(model, x))
    warm_up(make_cycle(), q0, period)           # the cycle's kernels too, on a throwaway copy
    cycle = make_cycle()
    return Controller(cycle, model, int(round(description.control.rate)),
                      f'{p.law} ({p.gains} gains, friction compensation {p.friction_compensation}) '
                      f'at {description.control.rate:g} Hz')


def warm_up(cycle: ControllerCycle, q0, period: float):
    """Two cycles of a throwaway ``cycle`` holding at ``q0`` with a one-sample move: every
    compiled step of the cycle is loaded (reference test, plausibility, path check, law)."""
    from .supervisor import ReferenceSample
    q0 = np.asarray(q0, dtype=float)
    zero = np.zeros(q0.shape)
    period_ns = int(round(period * 1e9))
    for k in range(2):
        t = k * period_ns
        cycle.take_reference(t, ReferenceSample(t * 1e-9, q0.copy(), zero, zero, 2 * period, 'warm-up'))
        cycle.take_reports(t, [(a + 1, float(x), 0.0) for a, x in enumerate(q0)])


# the events that end a move: their status carries the move's largest errors
MOVE_ENDS = (Event.FINISHED, Event.ABORTED, Event.STOPPED, Event.HALTED)


def status_report(cycle: ControllerCycle, result, law: str, gains: str):
    """(level, message, values, log): the status of a cycle. ``level`` is 'ok', 'warn' or
    'error'; ``values`` the (key, value) pairs; ``log`` (level, text) or None."""
    kind = result.event_kind
    level = ('error' if result.mode is Mode.STOPPED else
             'warn' if kind in (Event.ABORTED, Event.DRIFTING) else 'ok')
    goal = cycle.goal_ids.get(result.move_id, '')
    which = f'move {result.move_id}' + (f', goal {goal}' if goal else '')
    if kind is Event.STOPPED:
        log = ('error', f'move stopped, holding: {result.event_reason}')
    elif kind in (Event.ABORTED, Event.DRIFTING):
        log = ('warn', f'{result.event} ({which})')
    elif kind is not None:
        log = ('info', f'{result.event} ({which})')
    else:
        log = None
    sup = cycle.supervisor
    values = [('mode', str(result.mode)), ('event', result.event),
              ('event_kind', str(kind) if kind is not None else ''),
              ('event_reason', result.event_reason), ('move_id', result.move_id),
              ('law', law), ('gains', gains), ('reason', sup.stop_reason),
              ('implausible_samples', json.dumps(cycle.encoder_check.rejected.tolist())),
              ('hold_position', json.dumps([float(x) for x in sup.hold_position])),
              ('goal_id', goal)]
    if kind in MOVE_ENDS and result.move_id and sup.move_max_error is not None:
        values += [('move_max_joint_error', json.dumps([float(x) for x in sup.move_max_error])),
                   ('move_max_tool_deviation', repr(float(sup.move_max_tool)))]
    return level, result.event or str(result.mode), values, log
