"""The compiled planning and checks give the numbers of the per-sample Python they replaced.

The graph's lockstep recordings are compared bit for bit with the in-process loop, and plans
feed both, so the planned arrays must not move by a bit: against golden hashes of the plans
the pure-Python code made (d05aa6d) for every named move of the config, and against the
Python kept as reference (``joint_samples_reference``, the per-sample loops below) on
random goals, rejections included.
"""
import dataclasses
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import JOINTS_3_91
from umis_control.model import (forward_kinematics, friction_torque, inverse_dynamics,
                                load_description, singularity_measures, tool_pose)
from umis_control.model.robot import RobotModel
from umis_control.trajectory import (CartesianPath, GoalRejected, PiecewiseQuintic,
                                     check_trajectory, joint_samples, plan_joint_move,
                                     plan_named_move, rotation_from_vector)
from umis_control.trajectory.cartesian import joint_samples_reference

PERIOD = 0.0025
GOLDEN = Path(__file__).parent / 'data' / 'plan_hashes.json'   # made by the code of d05aa6d


def _digest(traj, peaks) -> str:
    h = hashlib.sha256()
    for a in (traj.times, traj.positions, traj.velocities, traj.accelerations, traj.tool_poses):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    for k in ('peak_velocity', 'peak_torque', 'min_arm_measure', 'min_wrist_measure'):
        h.update(np.asarray(peaks[k], dtype=float).tobytes())
    h.update(repr(sorted((k, float(v) if isinstance(v, float) else v)
                         for k, v in traj.info.items())).encode())
    return h.hexdigest()


def test_every_named_move_plans_and_checks_as_before(model):
    golden = json.loads(GOLDEN.read_text())
    assert sorted(golden) == sorted(m.name for m in model.description.moves)
    for move in model.description.moves:
        traj = plan_named_move(model, move, move.start, PERIOD)
        assert _digest(traj, check_trajectory(model, traj)) == golden[move.name], move.name


def _same_samples(a, b):
    for f in ('times', 'positions', 'velocities', 'accelerations', 'poses'):
        assert getattr(a, f).tobytes() == getattr(b, f).tobytes(), f
    assert a.fallback_samples == b.fallback_samples


def _outcome(fn, *args):
    try:
        return fn(*args)
    except Exception as exc:            # the same failure, the same message
        return type(exc).__name__, str(exc)


def test_cartesian_sampling_equals_the_python_loop_on_random_paths(model):
    rng = np.random.default_rng(1215)
    T0 = tool_pose(model, JOINTS_3_91)
    failures = 0
    for i in range(24):
        poses, T = [T0], T0
        for _ in range(1 + i % 3):          # 1 to 3 segments, turning and moving
            T = T.copy()
            T[:3, 3] += rng.uniform(-0.15, 0.15, 3) * (3.0 if i % 8 == 7 else 1.0)
            T[:3, :3] = T[:3, :3] @ rotation_from_vector(rng.uniform(-0.6, 0.6, 3))
            poses.append(T)
        if i % 6 == 5:                      # a half turn: the log map's branch near pi
            poses[-1] = poses[-1].copy()
            poses[-1][:3, :3] = T0[:3, :3] @ rotation_from_vector([0.0, 0.0, math.pi - 1e-7])
        path = CartesianPath(poses, np.arange(len(poses)) * 0.5)
        grid = np.linspace(-0.01, path.duration + 0.01, 101)
        assert path.poses_at(grid).tobytes() == np.array([path.evaluate(t)[0]
                                                          for t in grid]).tobytes()
        want = _outcome(joint_samples_reference, model, path, JOINTS_3_91, PERIOD)
        got = _outcome(joint_samples, model, path, JOINTS_3_91, PERIOD)
        if isinstance(want, tuple):
            failures += 1
            assert got == want
        else:
            _same_samples(got, want)
    assert failures < 24


def test_cartesian_sampling_with_the_fallback_near_a_singularity():
    d = load_description()
    wide = RobotModel.from_description(dataclasses.replace(
        d, singularity=dataclasses.replace(d.singularity, wrist_det_min=0.49)))
    T0 = forward_kinematics(wide, JOINTS_3_91)[-1]
    T1 = forward_kinematics(wide, JOINTS_3_91 + np.array([0, 0, 0, 0, 0.05, 0]))[-1]
    path = CartesianPath([T0, T1], [0.0, 1.0])
    got = joint_samples(wide, path, JOINTS_3_91, PERIOD)
    assert len(got.fallback_samples) > 10
    _same_samples(got, joint_samples_reference(wide, path, JOINTS_3_91, PERIOD))


def _plan_joint_reference(model, q_start, targets, times):
    """plan_joint_move's sampling as it was: spline.evaluate and tool_pose per sample."""
    t = np.concatenate([[0.0], times])
    spline = PiecewiseQuintic(t, np.vstack([q_start] + list(targets)))
    grid = np.arange(int(round(t[-1] / PERIOD)) + 1) * PERIOD
    q, qd, qdd = (np.array(x) for x in zip(*(spline.evaluate(s) for s in grid)))
    return q, qd, qdd, np.array([tool_pose(model, qi) for qi in q])


def _check_reference(model, traj):
    """check_trajectory as it was: sample by sample (the message of the first failure)."""
    names, lo, hi = model.joint_names, model.lower_limits, model.upper_limits
    for k, q in enumerate(traj.positions):
        bad = np.flatnonzero((q < lo - 1e-9) | (q > hi + 1e-9))
        if bad.size:
            j = int(bad[0])
            raise GoalRejected(
                f'outside the joint limits: {names[j]} reaches {q[j]:.4f} rad at '
                f't = {traj.times[k]:.4f} s (DH limits {lo[j]:.4f}..{hi[j]:.4f} rad)')
    peak_v = np.max(np.abs(traj.velocities), axis=0)
    over = np.flatnonzero(peak_v > model.velocity_limits)
    if over.size:
        j = int(over[0])
        k = int(np.argmax(np.abs(traj.velocities[:, j])))
        raise GoalRejected(f'too fast: {names[j]} at {peak_v[j]:.4f} rad/s at t = '
                           f'{traj.times[k]:.4f} s (limit {model.velocity_limits[j]:.4f} rad/s)')
    limits = model.description.singularity
    worst_arm = worst_wrist = np.inf
    for k, q in enumerate(traj.positions):
        m = singularity_measures(model, q)
        worst_arm, worst_wrist = min(worst_arm, abs(m.arm)), min(worst_wrist, abs(m.wrist))
        if abs(m.wrist) < limits.wrist_det_min or abs(m.arm) < limits.arm_det_min:
            kind = 'wrist' if abs(m.wrist) < limits.wrist_det_min else 'shoulder/elbow'
            raise GoalRejected(
                f'too close to a {kind} singularity at t = {traj.times[k]:.4f} s '
                f'(|det J11| = {abs(m.arm):.3g} m^3, |det J22| = {abs(m.wrist):.3g}; '
                f'margins {limits.arm_det_min:g}, {limits.wrist_det_min:g})')
    peak_tau = np.zeros(model.dof)
    for k in range(len(traj)):
        tau = inverse_dynamics(model, traj.positions[k], traj.velocities[k],
                               traj.accelerations[k]) + friction_torque(model, traj.velocities[k])
        peak_tau = np.maximum(peak_tau, np.abs(tau))
        over = np.flatnonzero(np.abs(tau) > model.effort_limits)
        if over.size:
            j = int(over[0])
            limit = model.effort_limits[j]
            raise GoalRejected(f'torque limit: {names[j]} needs {tau[j]:.1f} N*m at '
                               f't = {traj.times[k]:.4f} s (limit {limit:.1f} N*m)')
    return {'peak_velocity': peak_v, 'peak_torque': peak_tau,
            'min_arm_measure': worst_arm, 'min_wrist_measure': worst_wrist}


def _same_check(model, traj):
    want = _outcome(_check_reference, model, traj)
    got = _outcome(check_trajectory, model, traj)
    if isinstance(want, tuple):
        assert got == want
        return want[1]
    assert sorted(got) == sorted(want)
    for k in want:
        assert np.asarray(got[k]).tobytes() == np.asarray(want[k]).tobytes(), k
        assert type(got[k]) is type(want[k]) or isinstance(want[k], np.ndarray), k
    return 'accepted'


def test_joint_moves_and_their_checks_equal_the_python_loops_on_random_goals(model):
    rng = np.random.default_rng(2009)
    verdicts = set()
    lo, hi = model.lower_limits, model.upper_limits
    for i in range(30):
        n_points = 1 + i % 3
        q0 = rng.uniform(lo + 0.3, hi - 0.3)
        targets = [q0 + rng.uniform(-0.6, 0.6, 6) * (2.0 if i % 5 == 4 else 1.0)
                   for _ in range(n_points)]
        times = np.cumsum(rng.choice([1.0, 2.5, 4.0], n_points))
        traj = plan_joint_move(model, q0, targets, times, PERIOD)
        want = _plan_joint_reference(model, q0, targets, times)
        for got, ref in zip((traj.positions, traj.velocities, traj.accelerations,
                             traj.tool_poses), want):
            assert got.tobytes() == ref.tobytes()
        verdicts.add(_same_check(model, traj).split(':')[0])
    # the named moves pass; a move to the stretched elbow (det J11 -> 0) is refused alike
    for move in model.description.moves:
        _same_check(model, plan_named_move(model, move, move.start, PERIOD))
    q_sing = np.array(JOINTS_3_91)
    q_sing[2] = 1.5                         # theta_3 near pi/2: the elbow stretched
    verdict = _same_check(model, plan_joint_move(model, JOINTS_3_91, [q_sing], [8.0], PERIOD))
    assert 'singularity' in verdict
    assert {'accepted', 'outside the joint limits'} <= verdicts


@pytest.mark.parametrize('times', [[1.0], [0.7, 2.0, 2.6]])
def test_evaluate_many_is_evaluate_at_every_time(times):
    rng = np.random.default_rng(3)
    t = np.concatenate([[0.0], times])
    spline = PiecewiseQuintic(t, rng.standard_normal((len(t), 4)))
    grid = np.linspace(-0.1, t[-1] + 0.1, 777)
    many = spline.evaluate_many(grid)
    for k, s in enumerate(grid):
        for whole, one in zip(many, spline.evaluate(s)):
            assert whole[k].tobytes() == one.tobytes()
