"""The robot model, without ROS: description, kinematics, inverse kinematics, Jacobian, dynamics.

    >>> from umis_control.model import load_model, tool_pose
    >>> model = load_model()            # config/umis.yaml
    >>> T = tool_pose(model, model.description.pose('reference_start'))   # 4x4, base frame
"""
from .description import RobotDescription, load_description, default_description_path
from .dynamics import (DynamicsWorkspace, base_acceleration, coriolis_centrifugal,
                       forward_dynamics, friction_torque, friction_torque_unchecked,
                       gravity_torque, inverse_dynamics, inverse_dynamics_many, kinetic_energy,
                       mass_matrix, potential_energy)
from .errors import (DescriptionError, JointLimitError, KinematicsError, ModelError,
                     NotDecoupledError, SingularityError, UnreachablePoseError)
from .inverse_kinematics import IKSolution, inverse_kinematics, nearest_solution, solve_ik
from .jacobian import (check_singularity, geometric_jacobian, jacobian_dot_qd, jacobian_from_frames,
                       joint_accelerations_from_twist, joint_rates_from_twist,
                       singularity_measures, singularity_measures_many)
from .kinematics import (Frame, ToolPose, euler_xyz_from_rotation, flange_pose,
                         forward_kinematics, frame_index, frame_pose, pose_from_xyz_euler,
                         pose_to_xyz_euler, rotation_from_euler_xyz, tool_pose, tool_poses,
                         wrist_center)
from .robot import RobotModel, check_joint_vector, load_model
from .description_records import ArmKind, DHConvention
from .coupled_chain import serial_coordinates, violated_stops
from .parallelogram_ik import ShoulderSolution, shoulder_solutions, wrist_solutions

__all__ = [
    'RobotDescription', 'load_description', 'default_description_path', 'RobotModel',
    'load_model', 'check_joint_vector',
    'forward_kinematics', 'Frame', 'frame_index', 'frame_pose', 'flange_pose', 'tool_pose',
    'tool_poses',
    'wrist_center', 'ToolPose',
    'euler_xyz_from_rotation', 'rotation_from_euler_xyz', 'pose_from_xyz_euler',
    'pose_to_xyz_euler',
    'IKSolution', 'inverse_kinematics', 'nearest_solution', 'solve_ik',
    'geometric_jacobian', 'jacobian_from_frames', 'jacobian_dot_qd', 'joint_rates_from_twist',
    'joint_accelerations_from_twist', 'singularity_measures', 'singularity_measures_many',
    'check_singularity',
    'inverse_dynamics', 'inverse_dynamics_many', 'mass_matrix', 'coriolis_centrifugal',
    'gravity_torque',
    'friction_torque', 'friction_torque_unchecked', 'forward_dynamics', 'kinetic_energy',
    'potential_energy', 'base_acceleration', 'DynamicsWorkspace',
    'ModelError', 'DescriptionError', 'KinematicsError', 'UnreachablePoseError',
    'JointLimitError', 'SingularityError', 'NotDecoupledError',
    'ArmKind', 'DHConvention', 'serial_coordinates', 'violated_stops', 'ShoulderSolution',
    'shoulder_solutions', 'wrist_solutions',
]
