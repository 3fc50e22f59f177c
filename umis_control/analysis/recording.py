"""A run's signals from its MCAP recording, and the seed's tables for each move in it.

Reads, in one pass over the file, what the controller measured (its joint states: board
positions, velocities, commanded torques), its tracking error, the reference tool poses of
the trajectory node, the plant's true joint states (if recorded) and the trajectory status
(where each move starts, how long it lasts, how it ended). Times are the messages' header
stamps (sim time), not the log times. No ROS imports: the CDR is decoded from the
definitions stored in the file.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from umis_msgs_py import names as topics
from umis_msgs_py.bag import RecordingError
from umis_msgs_py.bag.reader import Recording

from .tables import max_x_deviation, move_tables

__all__ = ['RunSignals', 'Move', 'load_run', 'analyze_run', 'REQUIRED_TOPICS', 'quaternions_to_matrices']

REQUIRED_TOPICS = (topics.CONTROLLER_JOINT_STATES, topics.CONTROLLER_TRACKING_ERROR,
                   topics.REFERENCE_TOOL_POSE, topics.TRAJECTORY_STATUS)
EXPECTED_TYPES = {topics.CONTROLLER_JOINT_STATES: 'sensor_msgs/msg/JointState',
                  topics.CONTROLLER_TRACKING_ERROR: 'sensor_msgs/msg/JointState',
                  topics.PLANT_JOINT_STATES: 'sensor_msgs/msg/JointState',
                  topics.REFERENCE_TOOL_POSE: 'geometry_msgs/msg/PoseStamped',
                  topics.CONTROLLER_TOOL_POSE: 'geometry_msgs/msg/PoseStamped',
                  topics.TRAJECTORY_STATUS: 'diagnostic_msgs/msg/DiagnosticArray'}


@dataclass
class Move:
    goal_id: str
    start_time: float
    duration: float
    state: str                # succeeded, aborted, or running (the file ends first)
    reason: str
    info: dict = field(default_factory=dict)

    @property
    def end_time(self) -> float:
        return self.start_time + self.duration


@dataclass
class RunSignals:
    path: str
    joint_names: list
    times: np.ndarray              # controller cycles (s)
    q_measured: np.ndarray         # board positions the controller used
    qd_measured: np.ndarray        # board velocity estimates
    effort: np.ndarray             # commanded torques (N m)
    error: np.ndarray              # q_d - q
    error_rate: np.ndarray         # qd_d - qd
    ref_times: np.ndarray
    tool_desired: np.ndarray       # (M, 4, 4)
    true_times: np.ndarray = None  # plant (if recorded)
    q_true: np.ndarray = None
    tool_measured_times: np.ndarray = None
    tool_measured: np.ndarray = None
    moves: list = field(default_factory=list)
    duration: float = 0.0

    @property
    def q_desired(self) -> np.ndarray:
        return self.q_measured + self.error

    def window(self, move: Move, following=None):
        """Indices of the controller samples from the move's start to the next move (or the end)."""
        end = following.start_time if following is not None else np.inf
        return np.flatnonzero((self.times >= move.start_time - 1e-9) & (self.times < end - 1e-9))

    def true_at_controller_times(self):
        """The plant's state at the controller's instants (None without plant data)."""
        if self.q_true is None:
            return None, None
        ct = np.round(self.times * 1e9).astype(np.int64)
        tt = np.round(self.true_times * 1e9).astype(np.int64)
        _, k, j = np.intersect1d(ct, tt, return_indices=True)
        if len(k) == 0:
            return None, None
        return self.times[k], self.q_true[j]


def quaternions_to_matrices(position: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
    """(n, 4, 4) transforms from (n, 3) positions and (n, 4) quaternions x y z w."""
    q = quaternion / np.linalg.norm(quaternion, axis=1, keepdims=True)
    x, y, z, w = q.T
    T = np.zeros((len(q), 4, 4))
    T[:, 0, 0] = 1 - 2 * (y * y + z * z)
    T[:, 0, 1] = 2 * (x * y - z * w)
    T[:, 0, 2] = 2 * (x * z + y * w)
    T[:, 1, 0] = 2 * (x * y + z * w)
    T[:, 1, 1] = 1 - 2 * (x * x + z * z)
    T[:, 1, 2] = 2 * (y * z - x * w)
    T[:, 2, 0] = 2 * (x * z - y * w)
    T[:, 2, 1] = 2 * (y * z + x * w)
    T[:, 2, 2] = 1 - 2 * (x * x + y * y)
    T[:, :3, 3] = position
    T[:, 3, 3] = 1.0
    return T


def _stamps(cols) -> np.ndarray:
    return cols['header.stamp.sec'].astype(np.int64) * 1_000_000_000 + cols['header.stamp.nanosec'].astype(np.int64)


def _poses(cols):
    p = np.stack([cols[f'pose.position.{k}'] for k in 'xyz'], axis=1)
    q = np.stack([cols[f'pose.orientation.{k}'] for k in 'xyzw'], axis=1)
    return quaternions_to_matrices(p, q)


def _moves(recording: Recording) -> list:
    moves, by_goal = [], {}
    for _, msg in recording.decoded(topics.TRAJECTORY_STATUS):
        for st in msg['status']:
            v = {kv['key']: kv['value'] for kv in st['values']}
            state, goal = v.get('state', ''), v.get('goal_id', '')
            if state == 'accepted':
                try:
                    m = Move(goal, float(v['start_time']), float(v['duration']), 'running', '', v)
                except (KeyError, ValueError):
                    continue
                moves.append(m)
                by_goal[goal] = m
            elif state in ('succeeded', 'aborted') and goal in by_goal:
                by_goal[goal].state, by_goal[goal].reason = state, v.get('reason', '')
    return moves


def _common_stamps(a_ns, b_ns):
    """Indices into a and b of the stamps both have (first occurrence of each)."""
    _, ia, ib = np.intersect1d(a_ns, b_ns, assume_unique=False, return_indices=True)
    return ia, ib


def load_run(path: str, progress=None) -> RunSignals:
    """The signals of a recorded run. RecordingError names the file and what is missing."""
    with Recording(path) as rec:
        rec.require(REQUIRED_TOPICS, 'the analysis of a move')
        for topic, expected in EXPECTED_TYPES.items():
            info = rec.topics.get(topic)
            if info is not None and info.type_name != expected:
                raise RecordingError(f'{path}: topic {topic} has type {info.type_name}; the analysis '
                                     f'needs {expected}')
        wanted = [topics.CONTROLLER_JOINT_STATES, topics.CONTROLLER_TRACKING_ERROR,
                  topics.REFERENCE_TOOL_POSE]
        optional = [t for t in (topics.PLANT_JOINT_STATES, topics.CONTROLLER_TOOL_POSE)
                    if t in rec.topics and rec.topics[t].message_count]
        cols = rec.columns(wanted + optional, progress)
        moves = _moves(rec)
        first = rec.decoder(topics.CONTROLLER_JOINT_STATES)
        names = None
        for _, _, _, data in rec.messages([topics.CONTROLLER_JOINT_STATES]):
            names = first.decode(data)['name']
            break
        duration = rec.duration
    js, err = cols[topics.CONTROLLER_JOINT_STATES], cols[topics.CONTROLLER_TRACKING_ERROR]
    for key in ('position', 'velocity', 'effort'):
        if js.get(key) is None or js[key].ndim != 2 or js[key].shape[1] == 0:
            raise RecordingError(f'{path}: {topics.CONTROLLER_JOINT_STATES} has no {key} values')
    ia, ib = _common_stamps(_stamps(js), _stamps(err))
    if len(ia) == 0:
        raise RecordingError(f'{path}: no controller cycle has both joint states and tracking error')
    t = _stamps(js)[ia]
    order = np.argsort(t, kind='stable')
    ia, ib, t = ia[order], ib[order], t[order]
    ref = cols[topics.REFERENCE_TOOL_POSE]
    ref_t = _stamps(ref)
    ro = np.argsort(ref_t, kind='stable')
    run = RunSignals(path, names or [], t * 1e-9, js['position'][ia], js['velocity'][ia],
                     js['effort'][ia], err['position'][ib], err['velocity'][ib],
                     ref_t[ro] * 1e-9, _poses(ref)[ro], moves=moves, duration=duration)
    if topics.PLANT_JOINT_STATES in cols:
        pj = cols[topics.PLANT_JOINT_STATES]
        pt = _stamps(pj)
        po = np.argsort(pt, kind='stable')
        run.true_times, run.q_true = pt[po] * 1e-9, pj['position'][po]
    if topics.CONTROLLER_TOOL_POSE in cols:
        tp = cols[topics.CONTROLLER_TOOL_POSE]
        tt = _stamps(tp)
        to = np.argsort(tt, kind='stable')
        run.tool_measured_times, run.tool_measured = tt[to] * 1e-9, _poses(tp)[to]
    return run


def analyze_run(model, run: RunSignals) -> list:
    """Tables 10.1-10.4 (and the true deviation of table 9.1) for every move of the run.

    Each move's record runs from its start to the next move's start or the end of the file:
    the steady-state errors are its last sample, as the seed measured at rest. Each move
    sees only its own slice of the reference stream and of the plant's states (linear in
    the length of the file).
    """
    out = []
    t_true, q_true = run.true_at_controller_times()
    for i, move in enumerate(run.moves):
        following = run.moves[i + 1] if i + 1 < len(run.moves) else None
        idx = run.window(move, following)
        entry = {'goal_id': move.goal_id, 'state': move.state, 'reason': move.reason,
                 'start_time': move.start_time, 'duration': move.duration, 'samples': int(len(idx))}
        if len(idx) == 0:
            entry['error'] = 'no controller sample inside the move'
            out.append(entry)
            continue
        lo, hi = np.searchsorted(run.ref_times, [move.start_time - 1e-6, move.end_time + 1e-6])
        ref_times, tool_desired = run.ref_times[lo:hi], run.tool_desired[lo:hi]
        try:
            tables = move_tables(model, run.times[idx], run.q_measured[idx], run.error[idx],
                                 ref_times, tool_desired, move.start_time, move.duration)
            entry['tables'] = tables.as_dict()
        except ValueError as exc:
            entry['error'] = str(exc)
        if q_true is not None:
            sel = (t_true >= move.start_time - 1e-9) & (t_true <= move.end_time + 1e-9)
            if sel.any() and len(ref_times):
                entry['true_deviation'] = max_x_deviation(model, t_true[sel], q_true[sel], ref_times,
                                                          tool_desired, move.start_time, move.duration)
        out.append(entry)
    return out
