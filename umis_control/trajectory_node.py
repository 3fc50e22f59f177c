"""The trajectory node: goals in, a checked plan, the reference streamed on sim time.

    ros2 run umis trajectory

Goals: requests of the goal-request protocol on ``/umis/trajectory/goal`` (JSON with the
client's ``goal_id``: umis_control.trajectory.goal_request), or standard messages: a joint trajectory (``JointTrajectory``; several points are via
points), a tool pose (``PoseStamped`` in ``base_link``, reached in ``pose_duration`` s), a
Cartesian trajectory (``MultiDOFJointTrajectory``: one transform per point, the tool), or the
name of a move of the config (``String``). The logic (planning and checking a goal, the
lockstep gate ``first_goal_at``, the stream's coverage ``lead_cycles`` ahead of sim time, the
peers' liveness) is umis_control.trajectory.stream, without ROS; this shell parses the
messages, calls it, and publishes what it returns.
"""
from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory

from umis_control.model import DescriptionError, load_description
from umis_control.model.payload import with_payload
from umis_control.model.robot import RobotModel
from umis_control.trajectory import GoalRejected
from umis_control.trajectory.stream import (TRAJECTORY_PARAMETERS, Idle, Level, Log, ReferenceStream,
                                            Sample, check_frame)
from umis_msgs_py import topics
from umis_msgs_py.liveness import CHECK_PERIOD
from umis_msgs_py.params import StartupError, declare_schema
from umis_msgs_py.runner import spin_node

# a peer is on the graph while the topic it publishes has a publisher
PEER_TOPICS = {'controller': topics.EFFORT_COMMAND, 'plant': topics.CLOCK}


class TrajectoryNode(Node):
    def __init__(self, **kwargs):
        super().__init__('trajectory', namespace='/umis', **kwargs)
        p = declare_schema(self, TRAJECTORY_PARAMETERS)
        try:
            description = load_description(p.config or None)
            model = RobotModel.from_description(with_payload(description, p.payload_mass))
        except (DescriptionError, ValueError) as exc:
            raise StartupError(str(exc)) from None
        self.core = ReferenceStream(description, model, p)
        self.ref = JointTrajectory(joint_names=list(description.joint_names))
        self.ref.points = [JointTrajectoryPoint(), JointTrajectoryPoint()]     # the sample, the end
        self.idle_ref = JointTrajectory(joint_names=list(description.joint_names))   # no move at t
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
        self.create_subscription(String, topics.GOAL_REQUEST, self.on_goal_request, topics.GOAL_QOS)
        self.create_timer(CHECK_PERIOD * 5, self.check_peers)
        self.publish(self.core.initial_status())

    # --- inputs: messages to core calls ------------------------------------------------
    def on_clock(self, msg: Clock):
        if not self.core.ready:           # start-up: is a predecessor's stream still listed?
            self.publish(self.core.note_reference_publishers(self.count_publishers(topics.REFERENCE)))
            # ... and has our publisher matched every reader the graph lists on the topic?
            self.publish(self.core.note_reference_match(self.pub_ref.get_subscription_count(),
                                                        self.count_subscribers(topics.REFERENCE)))
        self.publish(self.core.take_clock(topics.stamp_to_ns(msg.clock)))

    def on_controller_status(self, msg: DiagnosticArray):
        for st in msg.status:
            self.publish(self.core.take_controller_status({kv.key: kv.value for kv in st.values},
                                                          topics.stamp_to_ns(msg.header.stamp)))

    def check_peers(self):
        """Which peers are on the graph (the middleware's answer, a wall-clock check)."""
        self.publish(self.core.check_peers({name: self.count_publishers(topic) > 0
                                            for name, topic in PEER_TOPICS.items()}))
        self.publish(self.core.note_reference_publishers(self.count_publishers(topics.REFERENCE),
                                                         checked=True))
        if not self.core.ready:
            self.publish(self.core.note_reference_match(self.pub_ref.get_subscription_count(),
                                                        self.count_subscribers(topics.REFERENCE),
                                                        checked=True))

    def on_joint_goal(self, msg: JointTrajectory):
        def plan(q0):                    # a bad Duration is the goal's rejection, not a crash
            times = [topics.duration_to_s(p.time_from_start) for p in msg.points]
            return self.core.plan_joint(q0, msg.joint_names, [list(p.positions) for p in msg.points], times)
        self.publish(self.core.take_goal('joint', plan))

    def on_pose_goal(self, msg: PoseStamped):
        def plan(q0):
            check_frame(msg.header.frame_id)
            return self.core.plan_pose(q0, topics.pose_to_matrix(msg.pose.position, msg.pose.orientation))
        self.publish(self.core.take_goal('pose', plan))

    def on_cartesian_goal(self, msg: MultiDOFJointTrajectory):
        def plan(q0):
            check_frame(msg.header.frame_id)
            poses = []
            for i, p in enumerate(msg.points):
                if len(p.transforms) != 1:
                    raise GoalRejected(f'Cartesian goal: point {i} needs exactly one transform '
                                       f'(the tool), got {len(p.transforms)}')
                poses.append(topics.pose_to_matrix(p.transforms[0].translation, p.transforms[0].rotation))
            times = [topics.duration_to_s(p.time_from_start) for p in msg.points]
            return self.core.plan_cartesian(q0, poses, times)
        self.publish(self.core.take_goal('cartesian', plan))

    def on_named_goal(self, msg: String):
        name = msg.data.strip(' \t\r\n')       # exact: no Unicode look-alike spaces dropped
        self.publish(self.core.take_goal(f'named:{name}', lambda q0: self.core.plan_named(q0, name)))

    def on_goal_request(self, msg: String):
        """The goal-request protocol: JSON with the client's goal_id (the core checks it)."""
        self.publish(self.core.take_request(msg.data))

    # --- outputs: core records to messages ------------------------------------------------
    def publish(self, records):
        for r in records:
            if isinstance(r, Idle):
                topics.set_stamp(self.idle_ref.header.stamp, r.t_ns)
                self.pub_ref.publish(self.idle_ref)
            elif isinstance(r, Sample):
                self._publish_sample(r)
            elif isinstance(r, Log) and r.level is Level.ERROR:   # one call site per severity (rclpy)
                self.get_logger().error(r.text)
            elif isinstance(r, Log):
                self.get_logger().info(r.text)
            else:
                self._publish_status(r)

    def _publish_sample(self, sample: Sample):
        """The sample and the move's end (the controller knows the move by them)."""
        trajectory, k = sample.trajectory, sample.index
        for point, i in zip(self.ref.points, (k, -1)):
            point.positions = trajectory.positions[i].tolist()
            point.velocities = trajectory.velocities[i].tolist()
            point.accelerations = trajectory.accelerations[i].tolist()
            topics.set_duration(point.time_from_start, trajectory.times[i])
        topics.set_stamp(self.ref.header.stamp, sample.t_ns)
        self.pub_ref.publish(self.ref)
        self.tool_msg.header.stamp = self.ref.header.stamp
        topics.set_pose(self.tool_msg.pose, trajectory.tool_poses[k])
        self.pub_tool.publish(self.tool_msg)

    def _publish_status(self, status):
        arr = DiagnosticArray()
        if status.t_ns is not None:
            topics.set_stamp(arr.header.stamp, status.t_ns)
        state = str(status.state)
        level = DiagnosticStatus.ERROR if status.level is Level.ERROR else DiagnosticStatus.OK
        st = DiagnosticStatus(level=level, name='umis/trajectory', hardware_id='control_pc',
                              message=f'{state}: {status.reason}' if status.reason else state)
        st.values = [KeyValue(key='state', value=state), KeyValue(key='reason', value=status.reason)] + \
            [KeyValue(key=k, value=v) for k, v in status.values.items()]
        arr.status = [st]
        self.pub_status.publish(arr)


def main(args=None):
    return spin_node(TrajectoryNode, 'trajectory', args=args)


if __name__ == '__main__':
    sys.exit(main())
