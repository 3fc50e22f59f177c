"""What the publisher check costs per message (umis_msgs_py.trust in a node shell).

    python bench/bench_trust.py [--calls 20000] [--runs 5]

In one process, on a run-private domain (localhost): a node with a subscription and the
topic's one publisher. Times, per call: the check as the shells do it per message
(the subscription's matched-publisher count + ``PublisherCheck.update``, the count
unchanged), the graph's count (``count_publishers``, which the shells do not use per message:
it resolves the topic name each call), the full listing
(``get_publishers_info_by_topic``, done only when the count changes), and as the reference
the publication of one effort command (a JointState of six joints). Prints the medians of
``--runs`` runs and the ratios against the reference.
"""
import argparse
import os
import statistics
import time


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--calls', type=int, default=20000)
    p.add_argument('--runs', type=int, default=5)
    a = p.parse_args()
    from umis_msgs_py.isolation import isolated_environment
    env, lease = isolated_environment(dict(os.environ), None, None)
    os.environ.update(env)
    import rclpy
    from sensor_msgs.msg import JointState
    from umis_msgs_py import topics
    from umis_msgs_py.trust import PublisherCheck, expected_publishers, node_name
    rclpy.init(domain_id=int(env['ROS_DOMAIN_ID']))
    try:
        node = rclpy.create_node('controller', namespace='/umis')
        pub = node.create_publisher(JointState, topics.EFFORT_COMMAND, topics.CONTROL_QOS)
        sub = node.create_subscription(JointState, topics.EFFORT_COMMAND, lambda m: None, topics.CONTROL_QOS)
        msg = JointState(name=[f'joint_{i}' for i in range(1, 7)], effort=[1.0] * 6)
        check = PublisherCheck(topics.EFFORT_COMMAND, expected_publishers(topics.EFFORT_COMMAND, 6))

        def listing():
            return [node_name(i.node_namespace, i.node_name)
                    for i in node.get_publishers_info_by_topic(topics.EFFORT_COMMAND)]

        def per_message():
            check.update(sub.get_publisher_count(), listing)

        def graph_count():
            node.count_publishers(topics.EFFORT_COMMAND)

        def timed(fn, n):
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            return (time.perf_counter() - t0) / n * 1e6
        end = time.monotonic() + 5.0               # the publisher matched by the subscription
        while sub.get_publisher_count() < 1 and time.monotonic() < end:
            time.sleep(0.01)
        per_message()
        assert check.count == 1 and not check.refused, (check.count, check.refused)
        rows = {'check per message (matched count, unchanged)': [],
                "the graph's count instead (count_publishers)": [], 'full listing (on a change)': [],
                'reference: publish one effort command': []}
        for _ in range(a.runs):
            rows['check per message (matched count, unchanged)'].append(timed(per_message, a.calls))
            rows["the graph's count instead (count_publishers)"].append(timed(graph_count, a.calls))
            rows['full listing (on a change)'].append(timed(listing, a.calls // 10))
            rows['reference: publish one effort command'].append(timed(lambda: pub.publish(msg), a.calls))
        ref = statistics.median(rows['reference: publish one effort command'])
        print(f'{a.runs} runs of {a.calls} calls (median us per call, ratio to the reference):')
        for name, values in rows.items():
            med = statistics.median(values)
            print(f'  {name:42s} {med:8.2f} us  x{med / ref:.2f}')
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
        lease.release()


if __name__ == '__main__':
    main()
