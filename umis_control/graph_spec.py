"""The graph, specified once (no ROS imports): which nodes, from which module, with which
parameters, in which order. ``umis up`` (umis_control.launcher.Graph) starts these as
processes; ``launch/umis.launch.py`` makes the same nodes launch_ros actions. A change of the
graph is a change here, and both follow.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

__all__ = ['GraphOptions', 'NodeSpec', 'graph_nodes', 'expected_node_names', 'recorded_topics',
           'RECORDER_LAG_CYCLES', 'REALTIME_LEAD_CYCLES', 'REALTIME_PRIORITY', 'REALTIME_NICE']

REALTIME_PRIORITY = 20     # real time: SCHED_RR for the loop's processes (as on an RT kernel),
REALTIME_NICE = -10        # or, without the right to, a lower nice value
REALTIME_LEAD_CYCLES = 40  # real time: the reference stream runs 0.1 s ahead
RECORDER_LAG_CYCLES = 3     # lockstep: cycle k starts once the recorder holds cycle k - 3


def recorded_topics(dof: int, bus: bool = True) -> list:
    """Every topic the graph publishes: the recorder must hold them before time starts."""
    from umis_msgs_py import names as t
    out = [t.CLOCK, t.PLANT_FRAME, t.PLANT_JOINT_STATES, t.EFFORT_COMMAND, t.REFERENCE,
           t.REFERENCE_TOOL_POSE, t.TRAJECTORY_STATUS, t.CONTROLLER_JOINT_STATES,
           t.CONTROLLER_TRACKING_ERROR, t.CONTROLLER_TOOL_POSE, t.CONTROLLER_STATUS]
    if bus:
        out += [t.BOARDS_STATE, t.BOARDS_DRIVE]
    else:
        for axis in range(1, dof + 1):
            out += [t.board_state_topic(axis), t.board_drive_topic(axis)]
    return out


@dataclass
class GraphOptions:
    config: str = ''
    law: str = 'computed_torque'
    gains: str = 'hand_tuned'
    friction_compensation: str = 'coulomb'
    mode: str = 'lockstep'
    friction: bool = True
    gravity: bool = True
    payload_mass: float = 0.0        # kg at the tool: the plant carries it, the controller and planner know it
    unmodelled_payload_mass: float = 0.0   # kg the plant carries that nobody is told of (robustness)
    perturbation_percent: float = 0.0
    perturbation_seed: int = 0
    ideal_sensing: bool = False
    separate_boards: bool = False
    boards_with_plant: bool = False  # the boards in the plant's process (wired to it; the bus on DDS)
    initial_positions: Optional[tuple] = None
    extra_board_params: dict = field(default_factory=dict)
    extra_plant_params: dict = field(default_factory=dict)
    log_dir: str = ''
    record: str = ''                 # MCAP file of the run ('' : no recorder)
    record_params: dict = field(default_factory=dict)
    first_goal_at: float = 0.5       # lockstep: sim s the stream waits at for the first goal
    domain: Optional[int] = None     # ROS domain (None: a free one, or UMIS_DOMAIN_ID)
    network: Optional[bool] = None   # discovery beyond localhost (None: UMIS_NETWORK)




@dataclass(frozen=True)
class NodeSpec:
    name: str                       # the process's name (its log file); its node(s) in /umis
    module: str                     # python -m MODULE
    executable: str                 # ros2 run umis EXECUTABLE (the console script)
    params: dict
    module_args: tuple = ()         # arguments before --ros-args with python -m
    realtime_class: bool = False    # real time: in the kernel's real-time class (the loop)


def _dof(options) -> int:
    from umis_control.model import load_description
    return load_description(options.config or None).dof


def graph_nodes(o: GraphOptions, recorder_report: str = '') -> list:
    """The nodes of the graph, in start order (the plant last: time starts once all are up)."""
    from umis_msgs_py import names as topics
    lockstep = o.mode == 'lockstep'
    common = {'config': o.config} if o.config else {}
    plant = dict(common, mode=o.mode, friction=o.friction, gravity=o.gravity,
                 payload_mass=float(o.payload_mass + o.unmodelled_payload_mass),
                 perturbation_percent=float(o.perturbation_percent),
                 perturbation_seed=int(o.perturbation_seed),
                 required_publishers=[topics.EFFORT_COMMAND, topics.REFERENCE])
    if o.initial_positions is not None:
        plant['initial_positions'] = list(o.initial_positions)
    plant.update(o.extra_plant_params)
    boards = dict(common, mode=o.mode, ideal_sensing=o.ideal_sensing, wait_for_controller=True,
                  **o.extra_board_params)
    nodes = []
    if o.record:
        recorder = dict(output=o.record, use_sim_time=True, **o.record_params)
        if recorder_report:
            recorder['report'] = recorder_report
        nodes.append(NodeSpec('recorder', 'umis_sim.recorder_node', 'recorder', recorder))
        if lockstep:                    # the graph never runs ahead of what it has received
            plant['recorder_lag_cycles'] = RECORDER_LAG_CYCLES
        plant.update(required_subscriber_node='recorder',
                     required_subscriber_topics=recorded_topics(
                         _dof(o), not o.separate_boards and o.extra_board_params.get('bus', True)))
    if o.boards_with_plant and (o.separate_boards or not o.extra_board_params.get('bus', True)):
        raise ValueError('boards with the plant are on the bus: not with separate boards or bus:=false')
    if o.boards_with_plant:
        pass                            # started with the plant (below)
    elif o.separate_boards:
        for axis in range(1, _dof(o) + 1):
            nodes.append(NodeSpec(f'joint_board_{axis}', 'umis_sim.joint_board_node', 'joint_board',
                                  dict(boards, axis=axis), realtime_class=True))
    else:
        nodes.append(NodeSpec('joint_boards', 'umis_sim.joint_board_node', 'joint_boards', boards,
                              ('--all',), realtime_class=True))
    nodes.append(NodeSpec('controller', 'umis_control.controller_node', 'controller',
                          dict(common, law=o.law, gains=o.gains, mode=o.mode,
                               friction_compensation=o.friction_compensation,
                               payload_mass=float(o.payload_mass)), realtime_class=True))
    # not in the real-time class: the trajectory node's planning (a second of CPU) would push
    # the class past the kernel's 95% budget, which then suspends the whole loop; in real time
    # it streams REALTIME_LEAD_CYCLES ahead instead, so that a late turn costs nothing
    nodes.append(NodeSpec('trajectory', 'umis_control.trajectory_node', 'trajectory',
                          dict(common, first_goal_at=float(o.first_goal_at) if lockstep else 0.0,
                               payload_mass=float(o.payload_mass),
                               **({} if lockstep else {'lead_cycles': REALTIME_LEAD_CYCLES}))))
    if o.boards_with_plant:             # one process: the boards' parameters beside the plant's
        shared = {k for k in boards if k in plant and boards[k] != plant[k]}
        if shared:
            raise ValueError(f'boards with the plant: parameters {sorted(shared)} differ between '
                             'the plant and the boards')
        nodes.append(NodeSpec('plant', 'umis_sim.plant_node', 'plant_with_boards', dict(boards, **plant),
                              ('--with-boards',), realtime_class=True))
    else:
        nodes.append(NodeSpec('plant', 'umis_sim.plant_node', 'plant', plant, realtime_class=True))
    return nodes


def expected_node_names(o: GraphOptions) -> list:
    """The ROS node names (in /umis) a running graph of these options has."""
    names = ['plant', 'controller', 'trajectory'] + [f'joint_board_{a}' for a in range(1, _dof(o) + 1)]
    return names + (['recorder'] if o.record else [])
