"""Analysis time of a 10-minute recording of the whole graph (target: under 30 s).

    python bench/bench_analysis.py [--runs 3] [--minutes 10] [--keep FILE]

1. Records the reference move on the live graph (every topic, the recorder of `umis up`).
2. Tiles it into a recording of ``--minutes`` of sim time: every topic at its real rate and
   size, header stamps and log times shifted per copy, each copy's move its own goal.
3. Times what `umis analyze` does (read the five topics as columns, tables 10.1-10.4 and the
   true deviation of every move), median of runs; reference in the same run: a plain
   iteration over every message of the file with the mcap reader (no decoding).
"""
import argparse
import os
import statistics
import struct
import sys
import tempfile
import time

from rclpy.serialization import deserialize_message, serialize_message

from umis_control.analysis.recording import analyze_run, load_run
from umis_control.launcher import GraphOptions
from umis_control.model import load_model
from umis_control.run import run_move
from umis_msgs_py.bag.cdr import Decoder
from umis_msgs_py.bag.reader import Recording
from umis_msgs_py.bag.writer import RecordingWriter

_TIME = struct.Struct('<iI')


def tile(source: str, target: str, minutes: float) -> int:
    from diagnostic_msgs.msg import DiagnosticArray
    with Recording(source) as rec:
        msgs = list(rec.messages())
        infos = rec.topics
        span = rec.end_ns - rec.start_ns
    period = 2_500_000
    segment = (span // period + 2) * period
    copies = int(minutes * 60e9 // segment) + 1
    stamped = set()              # types whose first field is a Header or a Time: bytes 4..12
    for t, i in infos.items():
        fields = Decoder(i.type_name, i.definition).types[i.type_name]
        if fields and fields[0][1] in ('std_msgs/msg/Header', 'builtin_interfaces/msg/Time'):
            stamped.add(t)
    w = RecordingWriter(target)
    chans = {t: w.add_channel(t, i.type_name, i.definition, rec_qos(i), i.type_hash) for t, i in infos.items()}
    n = 0
    for k in range(copies):
        shift = k * segment
        for info, log_time, _, data in msgs:
            topic = info.topic
            if topic == '/umis/trajectory/status' or topic == '/umis/controller/status':
                msg = deserialize_message(bytes(data), DiagnosticArray)
                sec, nsec = divmod(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec + shift, 10**9)
                msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
                for st in msg.status:
                    for kv in st.values:
                        if kv.key == 'start_time':
                            kv.value = f'{float(kv.value) + shift * 1e-9:.4f}'
                        elif kv.key in ('goal_id', 'move_id'):
                            kv.value = f'{kv.value}-{k}'
                data = serialize_message(msg)
            elif topic in stamped and len(data) >= 12:
                sec, nsec = _TIME.unpack_from(data, 4)
                b = bytearray(data)
                _TIME.pack_into(b, 4, *divmod(sec * 10**9 + nsec + shift, 10**9))
                data = bytes(b)
            w.write(chans[topic], log_time + shift, log_time + shift, data)
            n += 1
    w.close()
    return n


def rec_qos(info):
    from umis_msgs_py.bag import qos
    return qos.dump_profiles(info.qos)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--runs', type=int, default=3)
    p.add_argument('--minutes', type=float, default=10.0)
    p.add_argument('--keep', default='', help='keep the tiled recording here')
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        source = os.path.join(tmp, 'reference.mcap')
        r = run_move(GraphOptions(record=source), 'reference')
        if r['state'] != 'succeeded':
            print(f'the reference move {r["state"]}: {r["reason"]}', file=sys.stderr)
            return 1
        target = a.keep or os.path.join(tmp, 'ten_minutes.mcap')
        t0 = time.perf_counter()
        n = tile(source, target, a.minutes)
        build = time.perf_counter() - t0
        with Recording(target) as rec:
            duration, topics = rec.duration, len(rec.topics)
        size = os.path.getsize(target) / 1e6
        print(f'analysis benchmark: {duration / 60:.1f} min of sim time, {n} messages on {topics} topics, '
              f'{size:.0f} MB (built in {build:.0f} s), {a.runs} runs')
        model = load_model()
        times, iterate, moves = [], [], 0
        for _ in range(a.runs):
            t0 = time.perf_counter()
            with Recording(target) as rec:
                count = sum(1 for _ in rec.messages())
            iterate.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            run = load_run(target)
            result = analyze_run(model, run)
            times.append(time.perf_counter() - t0)
            moves = sum(1 for m in result if 'tables' in m)
        med, ref = statistics.median(times), statistics.median(iterate)
        print(f'  umis analyze (read + tables of {moves} moves): median {med:.1f} s '
              f'({min(times):.1f}..{max(times):.1f}); target < 30 s')
        print(f'  reference, mcap reader iterating all {count} messages undecoded: median {ref:.1f} s; '
              f'ratio analyze/iterate {med / ref:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
