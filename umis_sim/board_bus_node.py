"""The boards of one process as one EtherCAT segment: the ROS shell of umis_sim.board_bus."""
from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from umis_msgs_py import topics
from umis_msgs_py.liveness import CHECK_PERIOD
from umis_msgs_py.trust import node_name
from umis_sim.board_bus import BusSegment

__all__ = ['BoardBus']


class BoardBus(Node):
    """The boards of one process as one EtherCAT segment (node ``/umis/joint_boards``): the
    combined topics (:data:`topics.BOARDS_STATE`, :data:`topics.BOARDS_DRIVE`) of
    :class:`umis_sim.board_bus.BusSegment`."""

    def __init__(self, joint_names, periods: int, drive_sink=None, **kwargs):
        """``drive_sink(cycle, data)``: boards wired to the plant in its process (the plant node's
        ``--with-boards``): the plant's frame comes by a call to :meth:`on_frame`, not the
        topic, and each combined drive goes to the sink as well as on its topic (observers)."""
        super().__init__('joint_boards', namespace='/umis', **kwargs)
        self.boards = []
        self.drive_sink = drive_sink
        dof = len(joint_names)
        self.segment = BusSegment(dof)
        self.state_msg = JointState(name=list(joint_names))
        self.drive_msg = Float64MultiArray()
        self.drive_msg.layout.dim = [
            MultiArrayDimension(label='axes', size=dof, stride=dof * (periods + 1)),
            MultiArrayDimension(label='brake, efforts', size=periods + 1, stride=periods + 1)]
        self.pub_state = self.create_publisher(JointState, topics.BOARDS_STATE, topics.CONTROL_QOS)
        self.pub_drive = self.create_publisher(Float64MultiArray, topics.BOARDS_DRIVE, topics.CONTROL_QOS)
        # the frame wired by a call (drive_sink): no frame topic to trust
        wired = drive_sink is not None
        self.subs = {t: self.create_subscription(JointState, t, cb, topics.CONTROL_QOS)
                     for t, cb in ((topics.PLANT_FRAME, self.on_frame), (topics.EFFORT_COMMAND, self.on_command))
                     if not (wired and t == topics.PLANT_FRAME)}
        self.create_timer(CHECK_PERIOD, self.check_trust)

    def on_frame(self, msg):
        # once for all boards; wired to the plant (a call, no topic): -1, nothing to check
        sub = self.subs.get(topics.PLANT_FRAME)
        publishers = sub.get_publisher_count() if sub is not None else -1
        self.segment.begin_frame()
        try:
            for b in self.boards:
                b.on_frame(msg, publishers)
        finally:
            reports, drive = self.segment.end_frame()
        if reports is not None:
            self.state_msg.header.stamp = msg.header.stamp
            self.state_msg.position = [x[0] for x in reports]
            self.state_msg.velocity = [x[1] for x in reports]
            self.state_msg.effort = [x[2] for x in reports]
            self.pub_state.publish(self.state_msg)
        self._publish_drive(drive)

    def on_command(self, msg):
        publishers = self.subs[topics.EFFORT_COMMAND].get_publisher_count()  # once for all boards
        for b in self.boards:
            b.on_command(msg, publishers)

    def check_trust(self):
        """The liveness timer's pass: every board lists its inputs' publishers again."""
        for topic, sub in self.subs.items():
            count = sub.get_publisher_count()
            if count <= 0:
                continue
            names = [node_name(i.node_namespace, i.node_name) for i in self.get_publishers_info_by_topic(topic)]
            for b in self.boards:
                b.check_trust(topic, count, force=True, listing=lambda: names)

    def report(self, axis, position, velocity, effort):
        self.segment.report(axis, position, velocity, effort)

    def drive(self, axis, cycle, data):
        self._publish_drive(self.segment.drive(axis, cycle, data))

    def _publish_drive(self, drive):
        if drive is not None:
            self.drive_msg.layout.data_offset, self.drive_msg.data = drive
            if self.drive_sink is not None:
                self.drive_sink(*drive)
            self.pub_drive.publish(self.drive_msg)
