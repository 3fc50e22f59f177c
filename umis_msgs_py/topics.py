"""Topic and service names, QoS profiles and message helpers shared by the nodes.

Standard message types only (sensor_msgs, std_msgs, rosgraph_msgs, diagnostic_msgs,
std_srvs). Names are absolute, under the ``/umis`` namespace, except /clock and /diagnostics.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'
# plant -> boards: the encoder samples of one controller cycle (sensor_msgs/JointState)
PLANT_FRAME = '/umis/plant/encoder_frame'
# plant -> users: the arm's true state, once per controller cycle (sensor_msgs/JointState)
PLANT_JOINT_STATES = '/umis/plant/joint_states'
# controller -> boards: torque command per joint (sensor_msgs/JointState, names + effort)
EFFORT_COMMAND = '/umis/effort_command'


def board_namespace(axis: int) -> str:
    return f'/umis/joint_board_{axis}'


def board_state_topic(axis: int) -> str:
    """board -> controller: measured position, estimated velocity (sensor_msgs/JointState)."""
    return f'{board_namespace(axis)}/state'


def board_drive_topic(axis: int) -> str:
    """board -> plant: [brake, effort per servo period] (std_msgs/Float64MultiArray)."""
    return f'{board_namespace(axis)}/drive'


def board_reset_service(axis: int) -> str:
    return f'{board_namespace(axis)}/reset'


# Every hot topic: reliable, keep the last 10, volatile. Lockstep needs every message.
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)


def stamp_to_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def set_stamp(stamp, ns: int):
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)
