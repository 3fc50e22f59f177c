"""Run as a script by test_ros_smoke: a talker or a listener on /umis_smoke (JointState)."""
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import JointState


def main(role: str, count: int, timeout: float) -> int:
    rclpy.init()
    node = rclpy.create_node(f'umis_smoke_{role}')
    received = []
    try:
        if role == 'talker':
            pub = node.create_publisher(JointState, '/umis_smoke', 10)
            msg = JointState(name=[f'joint_{i}' for i in range(1, 7)])
            deadline = time.monotonic() + timeout
            k = 0
            while time.monotonic() < deadline:
                msg.position = [float(k)] * 6
                pub.publish(msg)
                k += 1
                rclpy.spin_once(node, timeout_sec=0.05)
            return 0
        node.create_subscription(JointState, '/umis_smoke',
                                 lambda m: received.append(m.position[0]), 10)
        deadline = time.monotonic() + timeout
        while len(received) < count and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        print(f'received {len(received)}', flush=True)
        return 0 if len(received) >= count and received == sorted(received) else 1
    except (KeyboardInterrupt, ExternalShutdownException):
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main(sys.argv[1], int(sys.argv[2]), float(sys.argv[3])))
