"""The trajectory node: goals in, a checked plan, the reference streamed on sim time.

    ros2 run umis trajectory

Goals (standard messages): a joint trajectory (``JointTrajectory``: joint names, points with
positions and ``time_from_start``; several points are via points), a tool pose
(``PoseStamped`` in ``base_link``, reached in ``pose_duration`` s), a Cartesian trajectory
(``MultiDOFJointTrajectory``: one transform per point, the tool poses with their times), or
the name of a move of the config (``String``). Every goal is planned and checked in full
before anything moves (umis_control.trajectory); a rejected goal changes nothing and the
status topic and the log say why. An accepted move starts a few cycles later from the
controller's current setpoint; its samples (q, qd, qdd, and the desired tool pose) are
published ``lead_cycles`` ahead of sim time, each stamped with the instant it is for.

``first_goal_at`` (lockstep, set by ``umis up``): the stream stops at that sim instant until
the first goal has come, and that goal starts on the next cycle: a scripted run starts its
move at the same sim instant whatever the load, so two runs record the same data. A move
whose controller or plant leaves the graph (process ended) ends "aborted", naming it.
"""
from __future__ import annotations

import json
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory

from umis_control.control.supervisor import Event, Mode
from umis_control.model import DescriptionError, load_description
from umis_control.model.payload import with_payload
from umis_control.model.robot import RobotModel
from umis_control.trajectory import (GoalRejected, check_trajectory, plan_cartesian_move,
                                     plan_joint_move, plan_named_move)
from umis_msgs_py import topics
from umis_msgs_py.liveness import CHECK_PERIOD
from umis_msgs_py.params import StartupError, declare
from umis_msgs_py.runner import spin_node


class TrajectoryNode(Node):
    def __init__(self, **kwargs):
        super().__init__('trajectory', namespace='/umis', **kwargs)
        config = declare(self, 'config', '', 'robot description YAML (empty: the shipped UMIS file)')
        self.cartesian_method = declare(self, 'cartesian_method', 'ik',
                                        "pose goals: 'ik' (every sample) or 'bounded_deviation'")
        self.tolerance = declare(self, 'bounded_deviation_tolerance', 1e-4, 'm, bounded-deviation epsilon')
        self.pose_duration = declare(self, 'pose_duration', 4.0, 's, duration of a PoseStamped goal')
        self.lead = declare(self, 'lead_cycles', 4, 'controller cycles a sample is published ahead of its time')
        self.check_singularities = declare(self, 'check_singularities', True,
                                           'reject moves that come within the singularity margins')
        payload = declare(self, 'payload_mass', 0.0, 'kg at the tool point: the torque checks of a goal carry it')
        first_goal_at = declare(self, 'first_goal_at', 0.0,
                                'lockstep: the stream stops at this sim time (s) until the first goal '
                                'has come, which then starts on the next cycle (0: off)')
        if self.cartesian_method not in ('ik', 'bounded_deviation'):
            raise StartupError(f"parameter cartesian_method: expected 'ik' or 'bounded_deviation', "
                               f"got {self.cartesian_method!r}")
        if not self.pose_duration > 0 or not self.tolerance > 0 or self.lead < 1:
            raise StartupError('parameters pose_duration, bounded_deviation_tolerance must be > 0 '
                               'and lead_cycles >= 1')
        try:
            self.description = load_description(config or None)
            self.model = RobotModel.from_description(with_payload(self.description, payload))
        except (DescriptionError, ValueError) as exc:
            raise StartupError(str(exc)) from None
        self.joint_names = self.description.joint_names
        self.period = 1.0 / self.description.control.rate
        self.period_ns = int(round(self.period * 1e9))
        self.now_ns = None                 # last /clock
        self.setpoint = None               # controller's hold position (its status)
        self.controller_mode = 'unknown'
        self.move = None                   # (trajectory, start ns, goal id)
        self.next_index = 0
        self.goal_count = 0
        self.ref = JointTrajectory(joint_names=list(self.joint_names))
        self.ref.points = [JointTrajectoryPoint(), JointTrajectoryPoint()]
        self.idle_ref = JointTrajectory(joint_names=list(self.joint_names))   # no points: no move
        self.covered_ns = None          # the latest instant the stream has covered
        self.gate_ns = int(round(first_goal_at * 1e9 / self.period_ns)) * self.period_ns \
            if first_goal_at > 0 else None   # closed until the first goal comes
        self.peers_seen = set()         # 'controller', 'plant': seen on the graph once
        self._gate_announced = False
        self.tool_msg = PoseStamped()
        self.tool_msg.header.frame_id = topics.BASE_FRAME
        self.pub_ref = self.create_publisher(JointTrajectory, topics.REFERENCE, topics.REFERENCE_QOS)
        self.pub_tool = self.create_publisher(PoseStamped, topics.REFERENCE_TOOL_POSE, topics.OBSERVED_QOS)
        self.pub_status = self.create_publisher(DiagnosticArray, topics.TRAJECTORY_STATUS, topics.STATUS_QOS)
        self.create_subscription(Clock, topics.CLOCK, self.on_clock, topics.CLOCK_QOS)
        self.create_subscription(DiagnosticArray, topics.CONTROLLER_STATUS, self.on_controller_status,
                                 topics.STATUS_QOS)
        self.create_subscription(JointTrajectory, topics.JOINT_GOAL, self.on_joint_goal, 10)
        self.create_subscription(PoseStamped, topics.POSE_GOAL, self.on_pose_goal, 10)
        self.create_subscription(MultiDOFJointTrajectory, topics.CARTESIAN_GOAL, self.on_cartesian_goal, 10)
        self.create_subscription(String, topics.NAMED_GOAL, self.on_named_goal, 10)
        self.create_timer(CHECK_PERIOD * 5, self.check_peers)
        self.status('idle', DiagnosticStatus.OK, '')

    # --- liveness of the peers (the middleware's graph, a wall-clock check) -------------
    def check_peers(self):
        peers = {'controller': (topics.EFFORT_COMMAND, 'the boards brake on their watchdog'),
                 'plant': (topics.CLOCK, 'sim time stopped')}
        for name, (topic, consequence) in peers.items():
            if self.count_publishers(topic) > 0:
                self.peers_seen.add(name)
                continue
            if name not in self.peers_seen:
                continue
            self.peers_seen.discard(name)
            when = f' at t = {self.now_ns * 1e-9:.4f} s' if self.now_ns is not None else ''
            reason = f'the {name} left the graph (process ended){when}; {consequence}'
            self.get_logger().error(reason)
            if self.move is not None:
                goal_id = self.move[2]
                self.move = None
                self.status('aborted', DiagnosticStatus.ERROR, reason, goal_id=goal_id)
            else:
                self.status('idle', DiagnosticStatus.ERROR, reason)

    # --- state of the arm ----------------------------------------------------------------
    def on_controller_status(self, msg: DiagnosticArray):
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            self.controller_mode = values.get('mode', self.controller_mode)
            if 'hold_position' in values:      # the setpoint a new move starts from
                try:
                    self.setpoint = np.array(json.loads(values['hold_position']), dtype=float)
                except ValueError:
                    pass
            kind, reason = values.get('event_kind', ''), values.get('event_reason', '')
            if self.move is None or self.move[1] is None:
                continue
            goal_id, ours = self.move[2], values.get('move_id') == str(self.move[1])
            if kind == Event.FINISHED and ours:
                self.move = None
                self.status('succeeded', DiagnosticStatus.OK, '', goal_id=goal_id)
            elif kind == Event.STOPPED:
                self.move = None
                self.status('aborted', DiagnosticStatus.ERROR, reason, goal_id=goal_id)
            elif kind == Event.ABORTED and ours:
                self.move = None               # outside its tolerances: the controller holds
                self.status('aborted', DiagnosticStatus.ERROR, reason, goal_id=goal_id)

    # --- goals ---------------------------------------------------------------------------
    def _start_state(self):
        if self.now_ns is None or self.setpoint is None:
            raise GoalRejected('the graph is not running yet (no /clock or no controller state)')
        if self.move is not None:
            raise GoalRejected(f'a move is active (goal {self.move[2]}); wait for its end')
        if self.controller_mode == Mode.STOPPED:
            raise GoalRejected('the controller has stopped after a fault; reset the boards first')
        return self.setpoint.copy()

    def _handle(self, kind: str, plan):
        self.goal_count += 1
        goal_id = f'{kind}-{self.goal_count}'
        gate, self.gate_ns = self.gate_ns, None   # the first goal, accepted or not, opens the gate
        try:
            q0 = self._start_state()
            trajectory = plan(q0)
            peaks = check_trajectory(self.model, trajectory, self.check_singularities)
        except (GoalRejected, ValueError, KeyError) as exc:
            reason = str(exc).strip('"\'')
            self.get_logger().error(f'goal {goal_id} rejected: {reason}')
            self.status('rejected', DiagnosticStatus.ERROR, reason, goal_id=goal_id)
            if gate is not None and self.now_ns is not None:
                self.mark_idle()
            return
        # planning took wall time while sim time ran on: the start is set at the next /clock,
        # or, the first goal behind a closed gate, on the cycle after the gate
        self.move = (trajectory, None, goal_id)
        self.next_index = 0
        self._accepted_info = (peaks, {k: v for k, v in trajectory.info.items()
                                       if not isinstance(v, np.ndarray)})
        if gate is not None:
            self._schedule(gate + self.period_ns)
            self.stream()

    def _schedule(self, start=None):
        trajectory, _, goal_id = self.move
        if start is None:
            start = (self.now_ns // self.period_ns + self.lead + 1) * self.period_ns
            if self.covered_ns is not None:
                start = max(start, self.covered_ns + self.period_ns)
        self.move = (trajectory, start, goal_id)
        peaks, info = self._accepted_info
        self.get_logger().info(f'goal {goal_id} accepted: {trajectory.kind} move of '
                               f'{trajectory.duration:g} s from t = {start * 1e-9:.4f} s {info}')
        self.status('accepted', DiagnosticStatus.OK, '', goal_id=goal_id,
                    start_time=f'{start * 1e-9:.4f}', duration=f'{trajectory.duration:g}',
                    kind=trajectory.kind, peak_torque=np.round(peaks['peak_torque'], 1).tolist(),
                    **info)

    def on_joint_goal(self, msg: JointTrajectory):
        def plan(q0):
            names = list(msg.joint_names)
            if sorted(names) != sorted(self.joint_names):
                raise GoalRejected(f'joint goal: joint_names {names} must be exactly {self.joint_names}')
            order = [names.index(n) for n in self.joint_names]
            if not msg.points:
                raise GoalRejected('joint goal: no points')
            targets, times = [], []
            for i, p in enumerate(msg.points):
                if len(p.positions) != len(names):
                    raise GoalRejected(f'joint goal: point {i} has {len(p.positions)} positions, '
                                       f'expected {len(names)}')
                targets.append([p.positions[j] for j in order])
                times.append(topics.duration_to_s(p.time_from_start))
            return plan_joint_move(self.model, q0, targets, self._on_grid(times), self.period)
        self._handle('joint', plan)

    def on_pose_goal(self, msg: PoseStamped):
        def plan(q0):
            self._check_frame(msg.header.frame_id)
            T = topics.pose_to_matrix(msg.pose.position, msg.pose.orientation)
            return plan_cartesian_move(self.model, q0, [T], [self._on_grid([self.pose_duration])[0]],
                                       self.period, self.cartesian_method, self.tolerance)
        self._handle('pose', plan)

    def on_cartesian_goal(self, msg: MultiDOFJointTrajectory):
        def plan(q0):
            self._check_frame(msg.header.frame_id)
            if not msg.points:
                raise GoalRejected('Cartesian goal: no points')
            poses, times = [], []
            for i, p in enumerate(msg.points):
                if len(p.transforms) != 1:
                    raise GoalRejected(f'Cartesian goal: point {i} needs exactly one transform '
                                       f'(the tool), got {len(p.transforms)}')
                tr = p.transforms[0]
                poses.append(topics.pose_to_matrix(tr.translation, tr.rotation))
                times.append(topics.duration_to_s(p.time_from_start))
            method = self.cartesian_method if len(poses) == 1 else 'ik'
            return plan_cartesian_move(self.model, q0, poses, self._on_grid(times), self.period,
                                       method, self.tolerance)
        self._handle('cartesian', plan)

    def on_named_goal(self, msg: String):
        def plan(q0):
            move = self.description.move(msg.data.strip())
            return plan_named_move(self.model, move, q0, self.period)
        self._handle(f'named:{msg.data.strip()}', plan)

    def _check_frame(self, frame: str):
        if frame not in ('', topics.BASE_FRAME):
            raise GoalRejected(f"frame_id {frame!r}: poses must be given in '{topics.BASE_FRAME}'")

    def _on_grid(self, times):
        """Round times up to the controller period (a move ends on a cycle)."""
        return [np.ceil(t / self.period - 1e-6) * self.period for t in times]

    # --- streaming -----------------------------------------------------------------------
    def on_clock(self, msg: Clock):
        self.now_ns = topics.stamp_to_ns(msg.clock)
        self.stream()
        self.mark_idle()

    def mark_idle(self, up_to=None):
        """An empty reference ("no move at t") for every instant up to the horizon (or
        ``up_to``) that no sample covers: the controller's lockstep cycle waits until the
        stream reaches it. A closed gate (``first_goal_at``) caps the horizon."""
        horizon = self.now_ns + self.lead * self.period_ns if up_to is None else up_to
        if self.gate_ns is not None:
            horizon = min(horizon, self.gate_ns)
        t = self.now_ns if self.covered_ns is None else self.covered_ns + self.period_ns
        while t <= horizon:
            topics.set_stamp(self.idle_ref.header.stamp, t)
            self.pub_ref.publish(self.idle_ref)
            t += self.period_ns
        self.covered_ns = horizon if self.covered_ns is None else max(self.covered_ns, horizon)
        if self.gate_ns is not None and self.covered_ns >= self.gate_ns and not self._gate_announced:
            self._gate_announced = True    # latched: a launcher that missed the last clocks knows
            self.status('waiting', DiagnosticStatus.OK,
                        f'for the first goal: the stream waits at t = {self.gate_ns * 1e-9:.4f} s')

    def stream(self):
        if self.move is None or self.now_ns is None:
            return
        if self.move[1] is None:
            self._schedule()
        trajectory, start, goal_id = self.move
        horizon = self.now_ns + self.lead * self.period_ns
        end = trajectory.positions[-1]
        last = self.ref.points[1]
        last.positions, last.velocities = end.tolist(), trajectory.velocities[-1].tolist()
        last.accelerations = trajectory.accelerations[-1].tolist()
        topics.set_duration(last.time_from_start, trajectory.duration)
        while self.next_index < len(trajectory):
            t = start + self.next_index * self.period_ns
            if t > horizon:
                break
            if self.next_index == 0:
                self.mark_idle(t - self.period_ns)    # the stream stays contiguous up to the start
            k = self.next_index
            p = self.ref.points[0]
            p.positions = trajectory.positions[k].tolist()
            p.velocities = trajectory.velocities[k].tolist()
            p.accelerations = trajectory.accelerations[k].tolist()
            topics.set_duration(p.time_from_start, trajectory.times[k])
            topics.set_stamp(self.ref.header.stamp, t)
            self.pub_ref.publish(self.ref)
            self.covered_ns = t if self.covered_ns is None else max(self.covered_ns, t)
            self.tool_msg.header.stamp = self.ref.header.stamp
            topics.set_pose(self.tool_msg.pose, trajectory.tool_poses[k])
            self.pub_tool.publish(self.tool_msg)
            if k == 0:
                self.status('executing', DiagnosticStatus.OK, '', goal_id=goal_id)
            self.next_index += 1

    def status(self, state: str, level, reason: str, **values):
        arr = DiagnosticArray()
        if self.now_ns is not None:
            topics.set_stamp(arr.header.stamp, self.now_ns)
        st = DiagnosticStatus(level=level, name='umis/trajectory', hardware_id='control_pc',
                              message=f'{state}: {reason}' if reason else state)
        st.values = [KeyValue(key='state', value=state), KeyValue(key='reason', value=reason)] + \
            [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr.status = [st]
        self.pub_status.publish(arr)


def main(args=None):
    return spin_node(TrajectoryNode, 'trajectory', args=args)


if __name__ == '__main__':
    sys.exit(main())
