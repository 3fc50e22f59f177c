"""The recorder's sustained message rate without loss.

    python bench/bench_recorder.py [--runs 3] [--seconds 5]

A publisher process sends JointState messages (six named joints, as the graph's) on eight
topics at a fixed total rate; the recorder node (as `umis record` runs it) records them.
Loss = published - written. Each rate is run ``--runs`` times (medians); the highest rate
with no loss in any run is the sustained rate. Reference in the same run: the whole graph's
own message rate at real time (a recorded reference move: messages / sim second).
"""
import argparse
import json
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
PUBLISHER = r'''
import sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
rate, seconds, n_topics = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
rclpy.init()
node = rclpy.create_node('bench_publisher')
qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200, reliability=ReliabilityPolicy.RELIABLE)
pubs = [node.create_publisher(JointState, f'/bench/topic_{i}', qos) for i in range(n_topics)]
msg = JointState(name=[f'joint_{i}' for i in range(1, 7)], position=[0.1] * 6, velocity=[0.2] * 6, effort=[0.3] * 6)
deadline = time.monotonic() + 30
while time.monotonic() < deadline and min(p.get_subscription_count() for p in pubs) < 1:
    time.sleep(0.05)
time.sleep(1.0)
sent, t0 = 0, time.monotonic()
while True:
    now = time.monotonic() - t0
    if now >= seconds:
        break
    due = int(now * rate)
    while sent < due:
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(sent, 1000)
        pubs[sent % n_topics].publish(msg)
        sent += 1
    time.sleep(0.0005)
print(sent, time.monotonic() - t0, flush=True)
time.sleep(1.0)
node.destroy_node()
rclpy.try_shutdown()
'''


def env():
    e = dict(os.environ)
    e['ROS_DOMAIN_ID'] = str(random.randint(100, 199))
    e['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    e['ROS_LOCALHOST_ONLY'] = '1'
    e['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
    return e


def one(rate, seconds, n_topics, tmp, k):
    e = env()
    out, report = os.path.join(tmp, f'b{k}.mcap'), os.path.join(tmp, f'b{k}.json')
    log = open(os.path.join(tmp, f'b{k}.log'), 'w')
    rec = subprocess.Popen([sys.executable, '-m', 'umis_sim.recorder_node', '--ros-args', '-p', f'output:={out}',
                            '-p', 'pattern:=^/bench/', '-p', f'report:={report}', '-p', 'use_sim_time:=false'],
                           env=e, stdout=log, stderr=subprocess.STDOUT)
    try:
        pub = subprocess.run([sys.executable, '-c', PUBLISHER, str(rate), str(seconds), str(n_topics)],
                             env=e, capture_output=True, text=True, timeout=seconds + 60)
        sent, wall = pub.stdout.split()
        time.sleep(0.5)
    finally:
        rec.send_signal(signal.SIGINT)
        rec.wait(timeout=30)
        log.close()
    with open(report) as f:
        counts = json.load(f)
    return int(sent), counts['written'], int(sent) / float(wall)


def graph_rate(tmp):
    from umis_control.launcher import GraphOptions
    from umis_control.run import run_move
    from umis_msgs_py.bag.reader import Recording
    path = os.path.join(tmp, 'graph.mcap')
    r = run_move(GraphOptions(record=path), 'reference')
    with Recording(path) as rec:
        return rec.message_count / rec.duration, r['real_time_factor']


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--runs', type=int, default=3)
    p.add_argument('--seconds', type=float, default=5.0)
    p.add_argument('--topics', type=int, default=8)
    p.add_argument('--rates', type=float, nargs='+', default=[4000, 8000, 16000, 24000, 32000, 40000])
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        need, rtf = graph_rate(tmp)
        print(f'recorder benchmark: JointState (6 joints) on {a.topics} topics, {a.seconds:g} s per run, '
              f'{a.runs} runs per rate')
        print(f'  reference: the whole graph publishes {need:.0f} msg/s of sim time '
              f'(recorded at real-time factor {rtf:.2f})')
        sustained = 0.0
        k = 0
        for rate in a.rates:
            losses, achieved = [], []
            for _ in range(a.runs):
                sent, written, got_rate = one(rate, a.seconds, a.topics, tmp, k)
                k += 1
                losses.append(sent - written)
                achieved.append(got_rate)
            print(f'  {rate:7.0f} msg/s asked, {statistics.median(achieved):7.0f} sent: lost median '
                  f'{statistics.median(losses):.0f}, max {max(losses)} of {sent}')
            if max(losses) == 0:
                sustained = max(sustained, statistics.median(achieved))
        print(f'  sustained without loss: {sustained:.0f} msg/s, x{sustained / need:.1f} the graph\'s rate')
    return 0


if __name__ == '__main__':
    sys.exit(main())
