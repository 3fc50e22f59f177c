"""The whole UMIS graph for full ROS 2 installs: ros2 launch umis umis.launch.py

Arguments: config (robot YAML, empty: shipped), law, gains, mode (lockstep|realtime),
ideal_sensing, move (a named move of the config, sent once the graph holds; empty: none).
The same graph as `umis up`, which also works without ros2 launch (PyPI installs).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, TimerAction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description():
    args = {name: LaunchConfiguration(name) for name in
            ('config', 'law', 'gains', 'mode', 'ideal_sensing', 'move')}
    common = {'config': args['config'], 'mode': args['mode']}
    return LaunchDescription([
        DeclareLaunchArgument('config', default_value=''),
        DeclareLaunchArgument('law', default_value='computed_torque'),
        DeclareLaunchArgument('gains', default_value='hand_tuned'),
        DeclareLaunchArgument('mode', default_value='lockstep'),
        DeclareLaunchArgument('ideal_sensing', default_value='false'),
        DeclareLaunchArgument('move', default_value=''),
        Node(package='umis', executable='joint_boards', output='screen',
             parameters=[dict(common, ideal_sensing=args['ideal_sensing'])]),
        Node(package='umis', executable='controller', output='screen',
             parameters=[dict(common, law=args['law'], gains=args['gains'])]),
        Node(package='umis', executable='trajectory', output='screen',
             parameters=[{'config': args['config']}]),
        Node(package='umis', executable='plant', output='screen',
             parameters=[dict(common, required_publishers=['/umis/effort_command',
                                                           '/umis/trajectory/reference'])]),
        TimerAction(period=5.0, actions=[ExecuteProcess(
            cmd=['ros2', 'topic', 'pub', '--once', '/umis/trajectory/named_goal',
                 'std_msgs/msg/String', PythonExpression(["\"{data: '", args['move'], "'}\""])],
            condition=IfCondition(PythonExpression(["'", args['move'], "' != ''"])))]),
    ])
