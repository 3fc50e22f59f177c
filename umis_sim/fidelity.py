"""The real robot's imperfections, as named options of the plant, the boards and the
controller (issue 15), without ROS.

Each option has a physical meaning and its neutral value is the ideal emulator; a profile of
the description (``fidelity:`` in ``config/umis.yaml``, each value's source under
``assumptions:``) names a set of them. :func:`apply` turns one into what the in-process loop
(:func:`umis_sim.closed_loop.run_closed_loop`) and the graph's nodes take: the plant's
options, each board's settings, the controller's description.

- ``friction_factor``: the arm's friction (Coulomb and viscous) as a multiple of the
  description's, which is what the controller's Coulomb compensation knows (section 10.2:
  the seed could not identify friction and compensated a catalogue figure); one number for
  every axis or a list, one per axis;
- ``model_error_percent``, ``model_error_seed``: the controller's masses and inertias off
  the arm's by a seeded draw in +-percent per link (the CAD model against the real arm: the
  seed's recommendations say CATIA left out the arm's cabling), the perturbation of the
  seed's simulation (section 9.2) applied to the controller instead of the plant;
- ``unmodelled_payload_mass``: kg at the tool that the plant carries and nobody models;
- ``board_phase_seed``: the two control boards are not synchronised (section 8, and the
  recommendations): each board's phase against the EtherCAT frame is drawn in
  0..periods_per_cycle - 1 servo periods (-1: synchronised); ``control_boards`` says which
  axes each board serves;
- ``torque_constant_error_percent``, ``torque_constant_seed``: each drive's torque is its
  command times 1 + u, u drawn in +-percent (the motor's torque constant against the
  nominal one the current set-point is computed with);
- ``current_loop_bandwidth``: Hz of the drives' current loop (first order; 0: ideal);
- ``encoder_counts_per_rev``: the joint encoders' counts per revolution (0: the
  description's); ``ideal_sensing``: the boards pass the true position and velocity (no
  quantisation, no ten-period velocity filter): the ablation's "sensing off";
- ``pid_response_time``: s, the independent-PID baseline's triple pole (0: the
  description's ``control.pid_response_time``), or with ``pid_position_gain`` its velocity
  loop's (a critically damped double pole); not an imperfection but the baseline's tuning,
  which the seed does not give;
- ``pid_position_gain``: 1/s, the independent PID as a drive's axis loop: a position P loop
  of this gain over a velocity PI loop, no velocity feed-forward (0: the PID of (7.18)).
  The structure the robot's PID row of table 10.3 shows: every axis's maximum error is
  0.15-0.18 s times its peak speed, whatever its inertia and friction (a following error).

The nodes take a profile by name (their ``fidelity`` parameter: the plant its friction and
payload, each board its own axis's drive, phase and encoder, the controller its model and
PID), from the same description; :func:`board_settings` and :func:`plant_settings` are
their parts.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from umis_control.model.description import RobotDescription
from umis_control.model.perturbation import perturb_description

__all__ = ['Imperfections', 'AppliedImperfections', 'profile', 'profile_names', 'apply',
           'EFFECTS', 'plant_settings', 'board_settings', 'controller_description']


@dataclass(frozen=True)
class Imperfections:
    friction_factor: object = 1.0      # a number, or a tuple of one per axis
    model_error_percent: float = 0.0
    model_error_seed: int = 0
    unmodelled_payload_mass: float = 0.0
    board_phase_seed: int = -1
    control_boards: tuple = ((1, 2, 3), (4, 5, 6))
    torque_constant_error_percent: float = 0.0
    torque_constant_seed: int = 0
    current_loop_bandwidth: float = 0.0
    encoder_counts_per_rev: int = 0
    pid_response_time: float = 0.0
    ideal_sensing: bool = False
    pid_position_gain: float = 0.0

    def __post_init__(self):
        if isinstance(self.friction_factor, (list, tuple)):
            object.__setattr__(self, 'friction_factor', tuple(self.friction_factor))
        checks = {
            'friction_factor': (0.0, 10.0), 'model_error_percent': (0.0, 99.0),
            'unmodelled_payload_mass': (0.0, 29.0),
            'torque_constant_error_percent': (0.0, 50.0),
            'current_loop_bandwidth': (0.0, 1.0e6), 'pid_response_time': (0.0, 10.0),
            'pid_position_gain': (0.0, 100.0)}
        for name, (low, high) in checks.items():
            v = getattr(self, name)
            for x in (v if isinstance(v, tuple) and name == 'friction_factor' else (v,)):
                if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) \
                        or not low <= x <= high:
                    raise ValueError(f'{name}: must be a number in {low:g}..{high:g}'
                                     + (' or a list of them' if name == 'friction_factor' else '')
                                     + f', got {v!r}')
        if self.friction_factor == ():
            raise ValueError('friction_factor: an empty list (one factor per axis, or a number)')
        if not isinstance(self.ideal_sensing, bool):
            raise ValueError(f'ideal_sensing: must be true or false, got {self.ideal_sensing!r}')
        for name in ('model_error_seed', 'board_phase_seed', 'torque_constant_seed',
                     'encoder_counts_per_rev'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int):
                raise ValueError(f'{name}: must be an integer, got {v!r}')
        if self.board_phase_seed < -1:
            raise ValueError(f'board_phase_seed: must be -1 (synchronised) or a seed >= 0, '
                             f'got {self.board_phase_seed}')
        if self.encoder_counts_per_rev < 0:
            raise ValueError(f'encoder_counts_per_rev: must be >= 0, got {self.encoder_counts_per_rev}')

    def without(self, effect: str) -> 'Imperfections':
        """These imperfections with one effect of :data:`EFFECTS` set back to ideal."""
        if effect not in EFFECTS:
            raise ValueError(f'effect: must be one of {", ".join(EFFECTS)}, got {effect!r}')
        ideal = Imperfections()
        return dataclasses.replace(self, **{k: _PERFECT.get(k, getattr(ideal, k))
                                            for k in EFFECTS[effect]})


# the effects an ablation switches off one at a time, and the options each one is
EFFECTS = {
    'friction': ('friction_factor',),
    'model_error': ('model_error_percent',),
    'unmodelled_payload': ('unmodelled_payload_mass',),
    'board_phases': ('board_phase_seed',),
    'torque_constant': ('torque_constant_error_percent',),
    'current_loop': ('current_loop_bandwidth',),
    'sensing': ('encoder_counts_per_rev', 'ideal_sensing'),
    # not an imperfection: the baseline's structure; off, the description's PID (7.18)
    'pid_cascade': ('pid_position_gain', 'pid_response_time'),
}
_PERFECT = {'ideal_sensing': True}       # an effect "off" where the ideal is not the default

_OPTIONS = {f.name for f in dataclasses.fields(Imperfections)}


def profile_names(description: RobotDescription) -> list:
    return [name for name, _ in description.fidelity]


def profile(description: RobotDescription, name: str) -> Imperfections:
    """The named profile of the description's ``fidelity:`` section; a bad one raises
    ValueError naming ``fidelity.NAME.OPTION`` and the file."""
    for n, options in description.fidelity:
        if n == name:
            values = {}
            for key, value in options:
                if key not in _OPTIONS:
                    raise ValueError(f'{description.source}: fidelity.{name}.{key}: unknown '
                                     f'option (known: {", ".join(sorted(_OPTIONS))})')
                if key == 'control_boards':
                    raise ValueError(f'{description.source}: fidelity.{name}.{key}: not '
                                     f'settable from the file yet')
                values[key] = value
            try:
                return Imperfections(**values)
            except ValueError as exc:
                raise ValueError(f'{description.source}: fidelity.{name}.{exc}') from None
    raise ValueError(f'{description.source}: fidelity: no profile named {name!r} (known: '
                     f'{", ".join(profile_names(description)) or "none"})')


@dataclass
class AppliedImperfections:
    """What the loop and the nodes take for a set of imperfections."""
    plant: dict                       # PlantOptions fields (friction_factor, payload_mass)
    boards: list                      # per axis: BoardConfig fields (torque_factor, ...)
    phase_offsets: list               # per axis: servo periods its board lags the frame
    controller_description: RobotDescription
    drawn: dict = field(default_factory=dict)   # what was drawn, for the report


def board_phases(imperfections: Imperfections, dof: int, periods_per_cycle: int) -> list:
    """Per axis, the phase (servo periods) of the control board that serves it: one draw per
    board in 0..periods_per_cycle - 1 (all 0 when synchronised)."""
    phases = [0] * dof
    if imperfections.board_phase_seed < 0:
        return phases
    rng = np.random.default_rng(imperfections.board_phase_seed)
    drawn = rng.integers(0, periods_per_cycle, len(imperfections.control_boards))
    for board, axes in zip(drawn, imperfections.control_boards):
        for axis in axes:
            if not 1 <= axis <= dof:
                raise ValueError(f'control_boards: axis {axis} is not 1..{dof}')
            phases[axis - 1] = int(board)
    return phases


def torque_factors(imperfections: Imperfections, dof: int) -> list:
    """Per axis, the drive's torque over its command: 1 + u, u uniform in +-percent."""
    p = imperfections.torque_constant_error_percent
    if p == 0.0:
        return [1.0] * dof
    rng = np.random.default_rng(imperfections.torque_constant_seed)
    return [float(1.0 + u / 100.0) for u in rng.uniform(-p, p, dof)]


def friction_factors(imperfections: Imperfections, dof: int):
    """The plant's friction_factor: the number, or a tuple of ``dof`` (a list of another
    length raises ValueError naming it)."""
    f = imperfections.friction_factor
    if not isinstance(f, tuple):
        return float(f)
    if len(f) != dof:
        raise ValueError(f'friction_factor: one factor per axis ({dof}), got {len(f)}: {list(f)}')
    return tuple(float(x) for x in f)


def plant_settings(description: RobotDescription, name: str) -> dict:
    """The plant node's part of profile ``name``: PlantOptions fields (friction_factor,
    payload_mass: the unmodelled payload, kg)."""
    return apply(description, profile(description, name)).plant


def board_settings(description: RobotDescription, name: str, axis: int,
                   periods_per_cycle: int) -> dict:
    """One board's part of profile ``name``: BoardConfig fields (torque_factor,
    current_loop_bandwidth, counts_per_rev, phase_offset, ideal_sensing) for ``axis``."""
    im = profile(description, name)
    a = apply(description, im, periods_per_cycle)
    return dict(a.boards[axis - 1], phase_offset=a.phase_offsets[axis - 1],
                ideal_sensing=im.ideal_sensing)


def controller_description(description: RobotDescription, name: str) -> RobotDescription:
    """The controller node's part of profile ``name``: the arm as its model knows it (the
    model error) with the PID baseline's settings."""
    return apply(description, profile(description, name)).controller_description


def apply(description: RobotDescription, imperfections: Imperfections,
          periods_per_cycle: int = 5) -> AppliedImperfections:
    """The plant's options, the boards' settings and the controller's description."""
    im = imperfections
    n = description.dof
    controller = perturb_description(description, im.model_error_percent, im.model_error_seed)
    if im.pid_response_time > 0 or im.pid_position_gain > 0:
        controller = dataclasses.replace(controller, control=dataclasses.replace(
            controller.control, pid_response_time=float(im.pid_response_time
                                                         or controller.control.pid_response_time),
            pid_position_gain=float(im.pid_position_gain)))
    factors = torque_factors(im, n)
    boards = [{'torque_factor': factors[i], 'current_loop_bandwidth': float(im.current_loop_bandwidth),
               'counts_per_rev': int(im.encoder_counts_per_rev)} for i in range(n)]
    phases = board_phases(im, n, periods_per_cycle)
    plant = {'friction_factor': friction_factors(im, n),
             'payload_mass': float(im.unmodelled_payload_mass)}
    return AppliedImperfections(plant, boards, phases, controller,
                                {'torque_factors': factors, 'board_phases': phases})


def run_move(description: RobotDescription, imperfections: Imperfections, law: str, *,
             move: str = 'reference', friction_compensation: str = 'coulomb',
             gains: str = 'hand_tuned', settle_after: float = 0.5):
    """One named move in process (:func:`umis_sim.closed_loop.run_closed_loop`) on the
    emulated robot with these imperfections: (the run, its tables 10.1-10.4 as a dict, what
    was drawn)."""
    from umis_control.analysis import move_tables
    from umis_control.model import RobotModel
    from umis_control.trajectory import plan_named_move
    from .closed_loop import run_closed_loop
    from .plant import PlantOptions
    model = RobotModel.from_description(description)
    named = description.move(move)
    start = named.start if named.start is not None else 0.5 * (model.lower_limits + model.upper_limits)
    period = 1.0 / description.control.rate
    trajectory = plan_named_move(model, named, start, period)
    a = apply(description, imperfections, int(round(period / PlantOptionsStep)))
    options = PlantOptions(initial_positions=tuple(start), **a.plant)
    run = run_closed_loop(description, trajectory, plant_options=options, law=law, gains=gains,
                          friction_compensation=friction_compensation, settle_after=settle_after,
                          ideal_sensing=imperfections.ideal_sensing,
                          phase_offsets=a.phase_offsets, board_settings=a.boards,
                          controller_description=a.controller_description)
    ref_times = run.times[run.tracking]
    tables = move_tables(model, run.times, run.q_measured, run.q_desired - run.q_measured,
                         ref_times, trajectory.tool_poses, float(ref_times[0]),
                         trajectory.duration).as_dict()
    return run, tables, a.drawn


PlantOptionsStep = 0.0005     # s, the plant's servo period (PlantOptions.time_step)
