"""The whole UMIS graph for full ROS 2 installs: ros2 launch umis umis.launch.py

Arguments: config (robot YAML, empty: shipped), law, gains, mode (lockstep|realtime),
ideal_sensing, move (a named move of the config, sent once the graph runs; empty: none),
record (an MCAP file: the recorder runs and sim time waits for it; empty: no recorder),
network (false: localhost-only discovery, the default; true: the subnet), fidelity (a profile
of the config's fidelity: section, the emulated robot's imperfections; empty: the ideal emulator).

The nodes and their parameters come from the graph specification that `umis up` starts too
(umis_control.graph_spec): the two cannot drift apart. Every node loads the package's Fast DDS
liveness profile (a dead process leaves the graph within 3 s). With a move, the plant starts
at the move's start pose and, in lockstep, the reference stream waits at 0.5 s of sim time
for the goal, so the move starts at 0.5025 s whatever the machine's load.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction, SetEnvironmentVariable, TimerAction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

ARGUMENTS = {'config': '', 'law': 'computed_torque', 'gains': 'hand_tuned', 'mode': 'lockstep',
             'ideal_sensing': 'false', 'move': '', 'record': '', 'network': 'false', 'fidelity': ''}


def options_from(values: dict):
    """GraphOptions from the launch arguments (strings), as `umis up` builds them."""
    from umis_control.graph_spec import GraphOptions
    from umis_control.model import load_description
    move = values['move']
    start = None
    if move:
        named = load_description(values['config'] or None).move(move)   # KeyError names the moves
        start = tuple(named.start) if named.start is not None else None
    return GraphOptions(config=values['config'], law=values['law'], gains=values['gains'],
                        mode=values['mode'], record=values['record'], initial_positions=start,
                        ideal_sensing=values['ideal_sensing'].lower() in ('true', '1'),
                        first_goal_at=0.5 if move else 0.0, fidelity=values['fidelity'])


def _graph(context, *_):
    import os
    from umis_control.graph_spec import graph_nodes
    from umis_msgs_py import names
    from umis_msgs_py.liveness import PROFILE, PROFILE_VARIABLE
    values = {k: LaunchConfiguration(k).perform(context) for k in ARGUMENTS}
    network = values['network'].lower() in ('true', '1')
    actions = [SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET' if network else 'LOCALHOST')]
    if PROFILE_VARIABLE not in os.environ:
        actions.append(SetEnvironmentVariable(PROFILE_VARIABLE, PROFILE))
    for spec in graph_nodes(options_from(values)):
        actions.append(Node(package='umis', executable=spec.executable, output='screen',
                            parameters=[spec.params]))
    if values['move']:       # waits for the trajectory node's subscription; sim time waits for it
        actions.append(TimerAction(period=2.0, actions=[ExecuteProcess(cmd=[
            'ros2', 'topic', 'pub', '--once', '--wait-matching-subscriptions', '1',
            names.NAMED_GOAL, 'std_msgs/msg/String', f"{{data: '{values['move']}'}}"])]))
    return actions


def generate_launch_description():
    return LaunchDescription([DeclareLaunchArgument(k, default_value=v) for k, v in ARGUMENTS.items()]
                             + [OpaqueFunction(function=_graph)])
