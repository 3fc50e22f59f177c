"""rclpy with Fast DDS imports, and a publisher/subscriber pair talks across two processes."""
import os
import subprocess
import sys

from conftest import ros_test_env
import pytest

pytestmark = pytest.mark.graph       # starts ROS processes

HELPER = os.path.join(os.path.dirname(__file__), 'ros_pubsub_helper.py')


def test_rclpy_uses_fast_dds():
    code = ('import rclpy; from rclpy.utilities import get_rmw_implementation_identifier as g; '
            'import sensor_msgs.msg, diagnostic_msgs.msg, trajectory_msgs.msg, std_srvs.srv; '
            'print(g())')
    out = subprocess.run([sys.executable, '-c', code], env=ros_test_env(), capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == 'rmw_fastrtps_cpp'


def test_publisher_subscriber_pair_across_processes():
    env = ros_test_env()
    listener = subprocess.Popen([sys.executable, HELPER, 'listener', '5', '30'], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    talker = subprocess.Popen([sys.executable, HELPER, 'talker', '0', '30'], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        out, err = listener.communicate(timeout=45)
        assert listener.returncode == 0, (out, err)
        assert 'received' in out
    finally:
        for proc in (talker, listener):
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=10)
