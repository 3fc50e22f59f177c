"""Topic and service names, QoS profiles and message helpers shared by the nodes.

Standard message types only (sensor_msgs, std_msgs, rosgraph_msgs, diagnostic_msgs,
std_srvs). Names are absolute, under the ``/umis`` namespace, except /clock and /diagnostics.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .names import *  # noqa: F401,F403  (the names live in a module without ROS imports)
from .names import board_namespace, board_state_topic, board_drive_topic  # noqa: F401

# Every hot topic: reliable, keep the last 10, volatile. Lockstep needs every message.
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# the reference stream: a burst of samples (a real-time lead of 40 cycles after a late turn)
# must not overflow the reader's history
REFERENCE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
# topics users and recorders watch: deeper history so a busy subscriber loses nothing
OBSERVED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
# status topics: late subscribers get the last few (transient local)
STATUS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
# the goal-request topic: a request published before the trajectory node is up (or before
# discovery has matched) is delivered when it comes; the node acts on each goal id once
GOAL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
# services: every call queued and answered (the default depth of 10 dropped most of 100
# concurrent reset calls without a reply)
SERVICE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)


def stamp_to_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def set_stamp(stamp, ns: int):
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


def set_pose(pose, T):
    """Fill a geometry_msgs/Pose from a 4x4 transform (quaternion x y z w)."""
    import numpy as np
    R = T[:3, :3]
    w = 0.5 * np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2]))
    x = 0.5 * np.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2]))
    y = 0.5 * np.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2]))
    z = 0.5 * np.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2]))
    x = np.copysign(x, R[2, 1] - R[1, 2])
    y = np.copysign(y, R[0, 2] - R[2, 0])
    z = np.copysign(z, R[1, 0] - R[0, 1])
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in T[:3, 3])
    pose.orientation.x, pose.orientation.y = float(x), float(y)
    pose.orientation.z, pose.orientation.w = float(z), float(w)


def pose_to_matrix(position, orientation):
    """4x4 transform from a position and a unit quaternion (x y z w, normalised here once
    checked to be within 1e-3 of unit norm).

    Raises ValueError for a non-finite value or a quaternion that is not a unit one.
    """
    import numpy as np
    p = np.array([position.x, position.y, position.z], dtype=float)
    q = np.array([orientation.x, orientation.y, orientation.z, orientation.w], dtype=float)
    if not (np.isfinite(p).all() and np.isfinite(q).all()):
        raise ValueError('pose: position and orientation must be finite')
    with np.errstate(over='ignore'):
        norm = np.linalg.norm(q)
    if not abs(norm - 1.0) <= 1e-3:
        raise ValueError(f'pose: the orientation quaternion has norm {norm:.6g}, expected a unit '
                         'quaternion (within 1e-3)')
    x, y, z, w = q / norm
    T = np.eye(4)
    T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    T[:3, 3] = p
    return T


def duration_to_s(d) -> float:
    """A Duration in s; ValueError for a negative one or nanosec >= 1e9 (not a Duration)."""
    if int(d.sec) < 0 or not 0 <= int(d.nanosec) < 1_000_000_000:
        raise ValueError(f'duration: sec {d.sec}, nanosec {d.nanosec}: expected sec >= 0 and '
                         'nanosec below 1e9')
    return int(d.sec) + int(d.nanosec) * 1e-9


def set_duration(d, seconds: float):
    ns = int(round(seconds * 1e9))
    d.sec, d.nanosec = divmod(ns, 1_000_000_000)


def level_of(status) -> int:
    """A DiagnosticStatus level as an int (rclpy gives the byte constants as bytes)."""
    lv = status.level
    return int.from_bytes(lv, 'little') if isinstance(lv, (bytes, bytearray)) else int(lv)


LEVEL_ERROR = 2
