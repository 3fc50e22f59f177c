"""PNG figures of a run, the way seed 001 shows them (matplotlib, no screen needed).

- ``axis_<i>.png`` (fig. 10.2-10.7): desired and measured position, commanded torque and
  tracking error of one axis.
- ``tool_position.png`` (fig. 10.8) and ``tool_orientation.png`` (fig. 10.9): desired and
  measured tool coordinates (X Y Z; the seed's Euler X-Y-Z angles).
- ``path_3d.png`` (fig. 9.6): the tool's path against the desired line.
"""
from __future__ import annotations

import os

import numpy as np

from umis_control.model import euler_xyz_from_rotation, tool_pose

__all__ = ['write_plots']


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _euler(Ts) -> np.ndarray:
    return np.array([euler_xyz_from_rotation(T[:3, :3]) for T in Ts])


def _three_panels(plt, t_des, desired, t_meas, measured, labels, title, path) -> str:
    """Desired (solid) against measured (dashed), one panel per coordinate."""
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for j, label in enumerate(labels):
        if len(t_des):
            ax[j].plot(t_des, desired[:, j], label='desired')
        ax[j].plot(t_meas, measured[:, j], '--', label='measured')
        ax[j].set_ylabel(label)
        ax[j].legend()
    ax[-1].set_xlabel('time (s)')
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def write_plots(model, run, directory: str, move=None, label: str = '') -> list:
    """Write the figures of ``move`` (default: the whole run) into ``directory``; their paths."""
    plt = _pyplot()
    os.makedirs(directory, exist_ok=True)
    t0, t1 = (move.start_time - 0.25, move.end_time + 0.75) if move is not None else (-np.inf, np.inf)
    sel = (run.times >= t0) & (run.times <= t1)
    if not sel.any():
        raise ValueError(f'plots: no controller sample between {t0:g} and {t1:g} s')
    t = run.times[sel]
    q, qdes, tau, err = run.q_measured[sel], run.q_desired[sel], run.effort[sel], run.error[sel]
    names = run.joint_names or [f'joint_{i + 1}' for i in range(q.shape[1])]
    title = f' ({label})' if label else ''
    paths = []
    for i in range(q.shape[1]):
        fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
        ax[0].plot(t, qdes[:, i], label='desired')
        ax[0].plot(t, q[:, i], '--', label='measured')
        ax[0].set_ylabel('position (rad)')
        ax[0].legend()
        ax[1].plot(t, tau[:, i])
        ax[1].set_ylabel('commanded torque (N m)')
        ax[2].plot(t, err[:, i])
        ax[2].set_ylabel('tracking error (rad)')
        ax[2].set_xlabel('time (s)')
        fig.suptitle(f'axis {i + 1} ({names[i]}){title}')
        fig.tight_layout()
        paths.append(os.path.join(directory, f'axis_{i + 1}.png'))
        fig.savefig(paths[-1], dpi=90)
        plt.close(fig)
    # tool: desired (reference stream) and measured (FK of the measured joints)
    ref = {int(round(x * 1e9)): T for x, T in zip(run.ref_times, run.tool_desired)}
    keys = [k for k, x in enumerate(t) if int(round(x * 1e9)) in ref]
    T_meas = np.array([tool_pose(model, qi) for qi in q])
    tt = t[keys] if keys else np.zeros(0)
    T_des = np.array([ref[int(round(t[k] * 1e9))] for k in keys]) if keys else np.zeros((0, 4, 4))
    paths.append(_three_panels(plt, tt, T_des[:, :3, 3], t, T_meas[:, :3, 3], ('x (m)', 'y (m)', 'z (m)'),
                               f'tool position{title}', os.path.join(directory, 'tool_position.png')))
    e_des = _euler(T_des) if len(tt) else np.zeros((0, 3))
    paths.append(_three_panels(plt, tt, e_des, t, _euler(T_meas), ('phi (rad)', 'theta (rad)', 'psi (rad)'),
                               f'tool orientation, Euler X-Y-Z{title}',
                               os.path.join(directory, 'tool_orientation.png')))
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection='3d')
    if len(tt):
        ax.plot(T_des[:, 0, 3], T_des[:, 1, 3], T_des[:, 2, 3], label='desired line')
    ax.plot(T_meas[:, 0, 3], T_meas[:, 1, 3], T_meas[:, 2, 3], '--', label='measured')
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.set_zlabel('z (m)')
    ax.legend()
    ax.set_title(f'tool path{title}')
    paths.append(os.path.join(directory, 'path_3d.png'))
    fig.savefig(paths[-1], dpi=90)
    plt.close(fig)
    return paths
