"""The seed's result tables from a run's signals (001 tables 9.1, 10.1, 10.2, 10.3, 10.4).

Inputs are arrays by controller cycle: the boards' measured joints, the tracking error
q_d - q, and the desired tool poses of the reference stream. As on the robot, tool errors
are the forward kinematics of the measured joints against the desired pose; Euler angles
are the seed's X-Y-Z angles, differences wrapped to (-pi, pi].
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from umis_control.model import euler_xyz_from_rotation, tool_pose
from umis_control.model.kinematics import rotation_error
from umis_control.model.description import package_data_path

__all__ = ['SEED', 'load_seed_results', 'seed_results_path', 'MoveTables', 'move_tables',
           'max_x_deviation', 'TOOL_COORDINATES']

TOOL_COORDINATES = ('phi', 'theta', 'psi', 'x', 'y', 'z')

def seed_results_path() -> Path:
    """The seed's result tables (001 tables 9.1, 10.1-10.4), shipped beside the UMIS
    description (``config/``, installed as ``share/umis/config/``)."""
    return package_data_path('config/umis_seed_results.yaml')


def load_seed_results(path=None) -> dict:
    """The seed's figures by table, as the file gives them (rad, m, percent)."""
    with open(path or seed_results_path(), encoding='utf-8') as f:
        return yaml.safe_load(f)


SEED = load_seed_results()


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _tool_coordinates(T) -> np.ndarray:
    phi, theta, psi = euler_xyz_from_rotation(T[:3, :3])
    return np.array([phi, theta, psi, T[0, 3], T[1, 3], T[2, 3]])


@dataclass
class MoveTables:
    initial: np.ndarray                 # joint positions at the start of the move (measured)
    final_desired: np.ndarray           # last reference sample
    variation: np.ndarray
    steady_state_error: np.ndarray      # q_d - q at the end of the record (table 10.1)
    relative_error_percent: np.ndarray  # |e_ss| / |variation| (table 10.1)
    max_joint_error: np.ndarray         # max |q_d - q| during the move (table 10.3)
    tool_steady_state_error: dict       # desired - measured at the end (table 10.2)
    max_tool_error: dict                # max |desired - measured| during the move (table 10.4)
    samples: int
    # the orientation error as one angle (rad): the rotation between the desired and measured
    # tool frames, beside the seed's Euler X-Y-Z differences (near theta = -pi/2 phi and psi
    # trade off: a small rotation can show as large, opposite phi and psi differences)
    rotation_steady_state_error: float = float('nan')
    max_rotation_error: float = float('nan')

    def as_dict(self) -> dict:
        out = {}
        for k, v in self.__dict__.items():
            out[k] = v.tolist() if isinstance(v, np.ndarray) else v
        return out


def move_tables(model, times, q_measured, error, ref_times, tool_desired,
                start_time: float, duration: float) -> MoveTables:
    """Tables 10.1-10.4 of one move. Times in s; the move is [start, start + duration]."""
    times = np.asarray(times, dtype=float)
    if times.size == 0 or ref_times is None or len(ref_times) == 0:
        raise ValueError('move tables: the record has no controller or reference samples')
    inside = (times >= start_time - 1e-9) & (times <= start_time + duration + 1e-9)
    if not inside.any():
        raise ValueError(f'move tables: no controller sample inside the move '
                         f'[{start_time:g}, {start_time + duration:g}] s')
    q_measured, error = np.asarray(q_measured), np.asarray(error)
    i0 = int(np.flatnonzero(inside)[0])
    initial = q_measured[i0] + error[i0]                   # the move starts at its setpoint
    desired_end = q_measured[-1] + error[-1]
    variation = desired_end - initial
    e_ss = error[-1]
    with np.errstate(divide='ignore', invalid='ignore'):
        relative = np.where(np.abs(variation) > 1e-12, 100 * np.abs(e_ss) / np.abs(variation), np.nan)
    max_joint = np.max(np.abs(error[inside]), axis=0)
    ref = {int(round(t * 1e9)): T for t, T in zip(ref_times, tool_desired)}
    tool_err, angles = [], []
    for t, q in zip(times[inside], q_measured[inside]):
        T_d = ref.get(int(round(t * 1e9)))
        if T_d is None:
            continue
        T_m = tool_pose(model, q)
        d = _tool_coordinates(T_d) - _tool_coordinates(T_m)
        d[:3] = _wrap(d[:3])
        tool_err.append(d)
        angles.append(rotation_error(T_d[:3, :3], T_m[:3, :3]))
    if not tool_err:
        raise ValueError('move tables: no reference tool pose matches a controller sample')
    tool_err = np.array(tool_err)
    T_end = tool_pose(model, desired_end)
    T_end_measured = tool_pose(model, q_measured[-1])
    d_end = _tool_coordinates(T_end) - _tool_coordinates(T_end_measured)
    d_end[:3] = _wrap(d_end[:3])
    return MoveTables(initial, desired_end, variation, e_ss, relative, max_joint,
                      dict(zip(TOOL_COORDINATES, d_end.tolist())),
                      dict(zip(TOOL_COORDINATES, np.max(np.abs(tool_err), axis=0).tolist())),
                      int(inside.sum()),
                      rotation_error(T_end[:3, :3], T_end_measured[:3, :3]), float(max(angles)))


def max_x_deviation(model, times, q, ref_times, tool_desired, start_time, duration) -> dict:
    """Table 9.1: the largest tool deviation along X (and in 3-D) during the move (m)."""
    ref = {int(round(t * 1e9)): T for t, T in zip(ref_times, tool_desired)}
    dev = []
    for t, qi in zip(times, q):
        if start_time - 1e-9 <= t <= start_time + duration + 1e-9:
            T_d = ref.get(int(round(t * 1e9)))
            if T_d is not None:
                dev.append(tool_pose(model, qi)[:3, 3] - T_d[:3, 3])
    if not dev:
        raise ValueError('table 9.1: no sample of the move to compare')
    dev = np.array(dev)
    return {'x': float(np.max(np.abs(dev[:, 0]))),
            'norm': float(np.max(np.linalg.norm(dev, axis=1))), 'samples': len(dev)}
