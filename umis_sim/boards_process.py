"""The nodes of a boards process (ROS shell): one board named after its axis, or every board
of the description on one executor, with the bus segment when asked (umis_sim.joint_board_node's
entry points build them here)."""
from __future__ import annotations

from rclpy.node import Node

from umis_control.model import DescriptionError, load_description
from umis_msgs_py.parameters import ParameterSchema
from umis_msgs_py.params import StartupError, declare_schema
from umis_sim.board_bus_node import BoardBus
from umis_sim.board_cycle import BOARD_PARAMETERS, BOARDS_PROCESS_PARAMETERS
from umis_sim.joint_board_node import JointBoardNode

__all__ = ['one_board', 'all_boards']


def one_board():
    # the node is named after its axis (joint_board_<axis>, as the launcher, the services and
    # the controller's diagnostics expect): read the parameter first
    probe = Node('joint_board', namespace='/umis', start_parameter_services=False)
    axis = declare_schema(probe, ParameterSchema(BOARD_PARAMETERS['axis'])).axis
    probe.destroy_node()
    if axis < 1:
        raise StartupError(f'parameter axis: must be 1..dof, got {axis} '
                           '(start one board with --ros-args -p axis:=N)')
    return [JointBoardNode(axis)]


def all_boards(drive_sink=None):
    """Every board on the bus; ``drive_sink``: wired to the plant in its process
    (:class:`umis_sim.board_bus_node.BoardBus`), the bus then required."""
    from rclpy.parameter import Parameter
    probe = Node('joint_boards', namespace='/umis', start_parameter_services=False)
    p = declare_schema(probe, BOARDS_PROCESS_PARAMETERS)
    probe.destroy_node()
    try:
        names = load_description(p.config or None).joint_names
    except DescriptionError as exc:
        raise StartupError(str(exc)) from None
    if drive_sink is not None and not p.bus:
        raise StartupError('parameter bus: boards wired to the plant (--with-boards) are on the '
                           'bus; bus:=false needs the boards in their own process')
    bus = BoardBus(names, p.periods_per_cycle, drive_sink) if p.bus else None
    nodes = [bus] if bus else []
    try:
        boards = [JointBoardNode(a, [Parameter('axis', value=a)], bus=bus)
                  for a in range(1, len(names) + 1)]
    except StartupError:
        for n in nodes:
            n.destroy_node()
        raise
    if bus is not None:
        bus.boards = boards
    return nodes + boards
