"""Topic and service names of the graph (no ROS imports: the analysis tools use them too).

Names are absolute, under the ``/umis`` namespace, except /clock and /diagnostics.
"""
from __future__ import annotations

CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'
# plant -> boards: the encoder samples of one controller cycle (sensor_msgs/JointState)
PLANT_FRAME = '/umis/plant/encoder_frame'
# plant -> users: the arm's true state, once per controller cycle (sensor_msgs/JointState)
PLANT_JOINT_STATES = '/umis/plant/joint_states'
# controller -> boards: torque command per joint (sensor_msgs/JointState, names + effort)
EFFORT_COMMAND = '/umis/effort_command'

# trajectory node: goals in, the reference stream and the status out
JOINT_GOAL = '/umis/trajectory/joint_goal'            # trajectory_msgs/JointTrajectory
POSE_GOAL = '/umis/trajectory/pose_goal'              # geometry_msgs/PoseStamped
CARTESIAN_GOAL = '/umis/trajectory/cartesian_goal'    # trajectory_msgs/MultiDOFJointTrajectory
NAMED_GOAL = '/umis/trajectory/named_goal'            # std_msgs/String: a move of the config
# the goal-request protocol (std_msgs/String, one JSON object with a client-chosen goal_id;
# reliable, transient local, keep last 100: umis_control.trajectory.goal_request)
GOAL_REQUEST = '/umis/trajectory/goal'
# the sample at header.stamp (points[0]) and the move's last point (points[1]); no points:
# no move at header.stamp (lockstep: the controller's cycle waits until the stream covers it)
REFERENCE = '/umis/trajectory/reference'              # trajectory_msgs/JointTrajectory
REFERENCE_TOOL_POSE = '/umis/trajectory/tool_pose'    # geometry_msgs/PoseStamped, desired
TRAJECTORY_STATUS = '/umis/trajectory/status'         # diagnostic_msgs/DiagnosticArray

# controller: what it measured (from the boards), its error, the tool pose, its status
CONTROLLER_JOINT_STATES = '/umis/controller/joint_states'     # JointState, effort = command
CONTROLLER_TRACKING_ERROR = '/umis/controller/tracking_error' # JointState: q_d - q, qd_d - qd
CONTROLLER_TOOL_POSE = '/umis/controller/tool_pose'           # geometry_msgs/PoseStamped
CONTROLLER_STATUS = '/umis/controller/status'                 # diagnostic_msgs/DiagnosticArray

# the boards of one process as one EtherCAT segment: one frame per cycle each way
# boards -> controller: every joint's measured position, estimated velocity, applied effort
BOARDS_STATE = '/umis/joint_boards/state'             # sensor_msgs/JointState
# boards -> plant: per axis [brake, effort per servo period], axis-major (layout.dim[0]: axes)
BOARDS_DRIVE = '/umis/joint_boards/drive'             # std_msgs/Float64MultiArray

# recorder -> plant (lockstep): the sim time up to which every periodic topic has been
# received (rosgraph_msgs/Clock); the plant does not run ahead of it by more than a few cycles
RECORDER_PROGRESS = '/umis/recorder/progress'

BASE_FRAME = 'base_link'


def board_namespace(axis: int) -> str:
    return f'/umis/joint_board_{axis}'


def board_state_topic(axis: int) -> str:
    """board -> controller: measured position, estimated velocity (sensor_msgs/JointState)."""
    return f'{board_namespace(axis)}/state'


def board_drive_topic(axis: int) -> str:
    """board -> plant: [brake, effort per servo period] (std_msgs/Float64MultiArray)."""
    return f'{board_namespace(axis)}/drive'


def board_status_topic(axis: int) -> str:
    """board -> controller: the board's own state and fault (diagnostic_msgs/DiagnosticArray,
    the same status as on /diagnostics; the controller takes board faults only from here,
    where the publisher is checked)."""
    return f'{board_namespace(axis)}/status'


def board_reset_service(axis: int) -> str:
    return f'{board_namespace(axis)}/reset'


def board_fault_service(axis: int) -> str:
    """std_srvs/Trigger: put the board in fault (a drive-fault drill)."""
    return f'{board_namespace(axis)}/inject_fault'
