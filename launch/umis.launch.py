"""The whole UMIS graph for full ROS 2 installs: ros2 launch umis umis.launch.py

Arguments: config (robot YAML, empty: shipped), law, gains, mode (lockstep|realtime),
ideal_sensing, move (a named move of the config, sent once the graph holds; empty: none),
record (an MCAP file: the recorder runs and sim time waits for it; empty: no recorder),
network (false: localhost-only discovery, the default; true: the subnet). Every node loads
the package's Fast DDS liveness profile (a dead process leaves the graph within 3 s). In
lockstep the reference stream waits at 0.5 s of sim time for the first goal, so the move
starts at 0.5025 s whatever the machine's load. The same graph as `umis up`, which also works
without ros2 launch (PyPI installs).
"""
from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, ExecuteProcess, OpaqueFunction,
                            SetEnvironmentVariable, TimerAction)
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def _plant(context, *_):
    """The plant; with a recorder, time starts once it subscribes to every graph topic."""
    from umis_control.launcher import recorded_topics
    from umis_control.model import load_description
    config = LaunchConfiguration('config').perform(context)
    record = LaunchConfiguration('record').perform(context)
    params = {'config': config, 'mode': LaunchConfiguration('mode').perform(context),
              'required_publishers': ['/umis/effort_command', '/umis/trajectory/reference']}
    if record:
        from umis_control.launcher import RECORDER_LAG_CYCLES
        params.update(required_subscriber_node='recorder',
                      required_subscriber_topics=recorded_topics(load_description(config or None).dof))
        if params['mode'] == 'lockstep':
            params['recorder_lag_cycles'] = RECORDER_LAG_CYCLES
    return [Node(package='umis', executable='plant', output='screen', parameters=[params])]


def _environment(context, *_):
    """Localhost-only discovery unless network:=true; the liveness profile."""
    from umis_msgs_py.liveness import PROFILE, PROFILE_VARIABLE
    import os
    network = LaunchConfiguration('network').perform(context).lower() in ('true', '1')
    actions = [SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET' if network else 'LOCALHOST')]
    if PROFILE_VARIABLE not in os.environ:
        actions.append(SetEnvironmentVariable(PROFILE_VARIABLE, PROFILE))
    return actions


def generate_launch_description():
    args = {name: LaunchConfiguration(name) for name in
            ('config', 'law', 'gains', 'mode', 'ideal_sensing', 'move', 'record', 'network')}
    common = {'config': args['config'], 'mode': args['mode']}
    return LaunchDescription([
        DeclareLaunchArgument('config', default_value=''),
        DeclareLaunchArgument('law', default_value='computed_torque'),
        DeclareLaunchArgument('gains', default_value='hand_tuned'),
        DeclareLaunchArgument('mode', default_value='lockstep'),
        DeclareLaunchArgument('ideal_sensing', default_value='false'),
        DeclareLaunchArgument('move', default_value=''),
        DeclareLaunchArgument('record', default_value=''),
        DeclareLaunchArgument('network', default_value='false'),
        OpaqueFunction(function=_environment),
        Node(package='umis', executable='recorder', output='screen',
             parameters=[{'output': args['record'], 'use_sim_time': True}],
             condition=IfCondition(PythonExpression(["'", args['record'], "' != ''"]))),
        Node(package='umis', executable='joint_boards', output='screen',
             parameters=[dict(common, ideal_sensing=args['ideal_sensing'], wait_for_controller=True)]),
        Node(package='umis', executable='controller', output='screen',
             parameters=[dict(common, law=args['law'], gains=args['gains'])]),
        Node(package='umis', executable='trajectory', output='screen',
             parameters=[{'config': args['config'], 'first_goal_at': PythonExpression(
                 ["0.5 if '", args['mode'], "' == 'lockstep' and '", args['move'], "' != '' else 0.0"])}]),
        OpaqueFunction(function=_plant),
        TimerAction(period=5.0, actions=[ExecuteProcess(
            cmd=['ros2', 'topic', 'pub', '--once', '/umis/trajectory/named_goal',
                 'std_msgs/msg/String', PythonExpression(["\"{data: '", args['move'], "'}\""])],
            condition=IfCondition(PythonExpression(["'", args['move'], "' != ''"])))]),
    ])
