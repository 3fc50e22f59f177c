"""Trajectory generation without ROS (001 chapter 6): quintics, Cartesian paths, checks."""
from .cartesian import (CartesianPath, bounded_deviation_knots, joint_samples,
                        rotation_from_vector, rotation_vector, track_ik)
from .plan import (GoalRejected, Trajectory, check_trajectory, line_deviation,
                   plan_cartesian_move, plan_joint_move, plan_named_move)
from .polynomial import PiecewiseQuintic, Quintic, quintic_coefficients, via_point_rates

__all__ = ['Quintic', 'PiecewiseQuintic', 'quintic_coefficients', 'via_point_rates',
           'CartesianPath', 'joint_samples', 'track_ik', 'bounded_deviation_knots',
           'rotation_vector', 'rotation_from_vector', 'Trajectory', 'GoalRejected',
           'plan_joint_move', 'plan_cartesian_move', 'plan_named_move', 'check_trajectory', 'line_deviation']
