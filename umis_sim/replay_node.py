"""The replay node: republish a recording on its topics with its QoS, on sim time.

The recording's messages go out as raw CDR bytes on their topics, with the publishers' QoS
as recorded (latched topics stay latched), and /clock follows the log times, so nodes run
with ``use_sim_time`` see the run's time. Pacing: ``rate`` 1 real speed, 2 faster, 0 as
fast as possible (decided by :class:`umis_sim.replay.ReplayPacer`; this node only sleeps
and publishes). ``topics``, ``start`` and ``end`` pick what and which window.
"""
from __future__ import annotations

import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from umis_msgs_py import topics as T
from umis_msgs_py.bag import Recording, RecordingError
from umis_msgs_py.liveness import use_liveness_profile
from umis_msgs_py.message_types import message_class
from umis_msgs_py.params import StartupError, declare_schema
from umis_sim.replay import REPLAY_PARAMETERS, plan_replay, publisher_policy

__all__ = ['ReplayNode', 'main']


def _qos(policy: dict) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if policy['history'] == 'keep_all' else HistoryPolicy.KEEP_LAST,
        depth=policy['depth'],
        reliability=ReliabilityPolicy.BEST_EFFORT if policy['reliability'] == 'best_effort'
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if policy['durability'] == 'transient_local'
        else DurabilityPolicy.VOLATILE)


class ReplayNode(Node):
    def __init__(self, **kwargs):
        super().__init__('replay', namespace='/umis', **kwargs)
        p = declare_schema(self, REPLAY_PARAMETERS)
        path, topics, start, end = p.file, p.topics, p.start, p.end
        self.rate, self.publish_clock, self.delay = p.rate, p.clock, p.delay
        self.wait_subscribers, self.wait_timeout = p.wait_for_subscribers, p.wait_timeout
        self.clock_rate = p.clock_rate
        self.recording = None
        try:
            self.recording = Recording(path)
            self.plan = plan_replay(self.recording, topics, start or None,
                                    None if end < 0 else end, self.rate, self.publish_clock)
        except RecordingError as exc:
            if self.recording is not None:
                self.recording.close()
            raise StartupError(str(exc)) from None
        self.publishers_by_topic = {}
        for info in self.plan.topics:
            try:
                cls = message_class(info.type_name)
            except (ImportError, AttributeError, ValueError) as exc:
                self.get_logger().error(f'not replaying {info.topic}: type {info.type_name} unavailable ({exc})')
                continue
            self.publishers_by_topic[info.topic] = self.create_publisher(
                cls, info.topic, _qos(publisher_policy(info.qos)))
        if not self.publishers_by_topic:
            raise StartupError(f'{path}: none of the topics can be published here')
        self.pub_clock = self.create_publisher(Clock, T.CLOCK, T.CLOCK_QOS) if self.publish_clock else None
        self.counts = {t: 0 for t in self.publishers_by_topic}

    def run(self) -> dict:
        """Publish the window; returns the counts. Ends early if ROS shuts down."""
        if self.wait_subscribers:
            lonely = []
            deadline = time.monotonic() + self.wait_timeout
            while rclpy.ok() and time.monotonic() < deadline:
                waiting = dict(self.publishers_by_topic)
                if self.pub_clock is not None:
                    waiting[T.CLOCK] = self.pub_clock
                lonely = [t for t, p in waiting.items() if p.get_subscription_count() < 1]
                if not lonely:
                    break
                time.sleep(0.05)
            else:
                self.get_logger().warn(f'no subscriber on {", ".join(lonely)} after '
                                       f'{self.wait_timeout:g} s; replaying anyway')
        time.sleep(max(0.0, self.delay))
        clock = Clock()
        pacer = self.plan.pacer(clock=self.pub_clock is not None, clock_rate=self.clock_rate)
        pacer.start(time.monotonic())
        names = [i.topic for i in self.plan.topics if i.topic in self.publishers_by_topic]
        for info, log_time, _, data in self.recording.messages(names, self.plan.start_ns, self.plan.end_ns + 1):
            for step in pacer.steps(log_time):
                if not rclpy.ok():
                    break
                pause = pacer.wait(step.time_ns, time.monotonic())
                if pause > 0:
                    time.sleep(pause)
                if step.clock:
                    clock.clock.sec, clock.clock.nanosec = divmod(int(step.time_ns), 1_000_000_000)
                    self.pub_clock.publish(clock)
                if step.message:
                    self.publishers_by_topic[info.topic].publish(bytes(data))
                    self.counts[info.topic] += 1
            if not rclpy.ok():
                break
        wall = time.monotonic() - pacer.wall0
        total = sum(self.counts.values())
        span = (self.plan.end_ns - self.plan.start_ns) * 1e-9
        print(f'replay: published {total} messages on {len(self.counts)} topics, '
              f'{span:.3f} s of the recording in {wall:.3f} s', file=sys.stderr, flush=True)
        time.sleep(0.2)                 # let reliable subscribers take the last messages
        return {'published': total, 'topics': dict(self.counts), 'wall_seconds': wall,
                'recording_seconds': span}


def main(args=None) -> int:
    use_liveness_profile()            # before the participant exists
    rclpy.init(args=args)
    node = None
    try:
        node = ReplayNode()
        node.run()
    except StartupError as exc:
        print(f'replay: cannot start: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            if node.recording is not None:
                node.recording.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
