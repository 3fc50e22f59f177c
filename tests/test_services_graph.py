"""A board's services answer every call: 100 concurrent reset calls, 100 replies."""
import os
import subprocess
import sys
import time

import pytest

from conftest import ros_test_env

pytestmark = pytest.mark.graph       # starts a board process

BIN = os.path.dirname(sys.executable)


def test_a_hundred_concurrent_resets_all_get_their_reply():
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_srvs.srv import Trigger
    from umis_control.launcher import _ros_args
    from umis_msgs_py import topics
    from umis_msgs_py.isolation import isolated_environment
    # a domain of its own: this process's participant meets only the board (one destroyed in
    # the test session's process while another test's participants were being discovered on
    # the shared test domain once never returned: Fast DDS's set_listener)
    env, lease = isolated_environment(ros_test_env())
    board = subprocess.Popen([os.path.join(BIN, 'joint_board'), *_ros_args({'axis': 2})], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    context = Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']))
    try:
        node = Node('service_test', context=context, start_parameter_services=False)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        fault = node.create_client(Trigger, topics.board_fault_service(2), qos_profile=topics.SERVICE_QOS)
        reset = node.create_client(Trigger, topics.board_reset_service(2), qos_profile=topics.SERVICE_QOS)
        assert fault.wait_for_service(timeout_sec=30) and reset.wait_for_service(timeout_sec=30)
        # ready here is not matched on the board's side yet: its reply writer waits 100 ms for
        # this reply reader, then drops the reply (rmw_fastrtps; CI lost the first one so)
        settle = time.monotonic() + 1.0
        while time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.05)
        future = fault.call_async(Trigger.Request())
        executor.spin_until_future_complete(future, timeout_sec=30)
        assert future.result().success
        futures = [reset.call_async(Trigger.Request()) for _ in range(100)]
        deadline = time.monotonic() + 60                # a liveness bound, not a figure
        while not all(f.done() for f in futures) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        answered = [f.result() for f in futures if f.done()]
        assert len(answered) == 100, f'{len(answered)} of 100 calls answered'
        assert sum(r.success for r in answered) == 1            # the first clears the fault
        assert all('not in fault' in r.message for r in answered if not r.success)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        board.terminate()
        try:
            board.wait(timeout=20)
        except subprocess.TimeoutExpired:
            board.kill()
            board.wait(timeout=10)
        lease.release()
    assert 'Traceback' not in board.stderr.read()
